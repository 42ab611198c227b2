//! `swrc physics ...`: the micromagnetic solver's validation cases (DESIGN §2), each a
//! function returning its figures, printed by the CLI and checked by tests at small size.

pub mod contacts;
pub mod demag;
pub mod dispersion;
pub mod film;
pub mod kernel_check;
pub mod sp4;
pub mod timing;

pub use contacts::*;
pub use demag::*;
pub use dispersion::*;
pub use film::*;
pub use sp4::*;
pub use timing::*;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn analytic_dispersion_reproduces_the_reference_table() {
        for (k, f5, f10) in [
            (0.0, 6.8150, 6.8150),
            (0.01, 7.2855, 7.2855),
            (0.02, 7.9971, 7.9958),
            (0.05, 11.6198, 11.5684),
            (0.10, 22.5870, 21.7904),
        ] {
            assert!((fvmsw_frequency(k * 1e9, Some(5e-9)) * 1e-9 - f5).abs() < 1e-3);
            assert!((fvmsw_frequency(k * 1e9, Some(10e-9)) * 1e-9 - f10).abs() < 1e-3);
        }
        assert!((fvmsw_vg0() - 221.1).abs() < 0.5);
        assert!((fvmsw_group_velocity(0.05e9, None) - 1003.0).abs() < 5.0);
    }

    #[test]
    fn sp4_reference_is_embedded() {
        let r = sp4_reference().unwrap();
        assert_eq!(r.len(), 1000);
        assert!((first_mx_crossing(&r) - 0.1385e-9).abs() < 1e-12);
    }

    #[test]
    fn demag_check_at_small_size() {
        let c = demag_check(64).unwrap();
        for n in [c.cube_nxx, c.cube_nyy, c.cube_nzz] {
            assert!((n - 1.0 / 3.0).abs() < 1e-6);
        }
        // A 320 nm film is already close to the thin-film limit at its centre.
        assert!(c.film_center_hz_over_ms < -0.97 && c.film_center_hz_over_ms > -1.0);
        assert!(c.fft_vs_brute_rel < 1e-10);
    }
}
