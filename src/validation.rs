//! `swrc physics ...`: the micromagnetic solver's validation cases (DESIGN §2), each a
//! function returning its figures, printed by the CLI and checked by tests at small size.

use crate::Result;
use crate::micromag::{
    DemagKernel, DemagSpec, FieldTerm, Mesh, VectorField, cell_tensor, demag_field_brute,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// Figures of the demag check.
#[derive(Debug, Clone, Serialize)]
pub struct DemagCheck {
    /// Self-demag factors of a cubic cell (exactly 1/3 each).
    pub cube_nxx: f64,
    pub cube_nyy: f64,
    pub cube_nzz: f64,
    /// H_z / Ms at the central cell of an `film_cells` x `film_cells` x 1 film of 5 nm x 5 nm
    /// x 4 nm cells magnetised along +z (-> -1 for a large thin film).
    pub film_center_hz_over_ms: f64,
    pub film_cells: usize,
    /// max |H_fft - H_brute| / max |H_brute| on a random 16 x 16 x 1 configuration.
    pub fft_vs_brute_rel: f64,
}

/// Runs the demag check on a `film_cells`-wide film (200 for the paper's film).
///
/// # Errors
/// Mesh or kernel construction failures.
pub fn demag_check(film_cells: usize) -> Result<DemagCheck> {
    let cube = cell_tensor([0, 0, 0], [5e-9, 5e-9, 5e-9]);
    let ms = 1e6;
    let film = Mesh::new(film_cells, film_cells, 1, 5e-9, 5e-9, 4e-9)?;
    let mut m = VectorField::zeros(film.len());
    m.set_uniform([0.0, 0.0, 1.0]);
    let mut h = VectorField::zeros(film.len());
    DemagSpec {}.build(&film)?.set_field(&m, ms, &mut h);
    let centre = film.index(film_cells / 2, film_cells / 2, 0);
    let small = Mesh::new(16, 16, 1, 5e-9, 5e-9, 4e-9)?;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut r = VectorField::zeros(small.len());
    for i in 0..small.len() {
        r.x[i] = rng.random::<f64>() - 0.5;
        r.y[i] = rng.random::<f64>() - 0.5;
        r.z[i] = rng.random::<f64>() - 0.5;
    }
    r.normalise()?;
    let kernel = DemagKernel::new(&small)?;
    let mut fast = VectorField::zeros(small.len());
    let mut scratch = kernel.scratch();
    kernel.set_field(&r, ms, &mut fast, &mut scratch);
    let brute = demag_field_brute(&small, &r, ms)?;
    let mut diff = 0.0_f64;
    let mut scale = 0.0_f64;
    for i in 0..small.len() {
        let d = ((fast.x[i] - brute.x[i]).powi(2)
            + (fast.y[i] - brute.y[i]).powi(2)
            + (fast.z[i] - brute.z[i]).powi(2))
        .sqrt();
        let n = (brute.x[i].powi(2) + brute.y[i].powi(2) + brute.z[i].powi(2)).sqrt();
        diff = diff.max(d);
        scale = scale.max(n);
    }
    Ok(DemagCheck {
        cube_nxx: cube.xx,
        cube_nyy: cube.yy,
        cube_nzz: cube.zz,
        film_center_hz_over_ms: h.z[centre] / ms,
        film_cells,
        fft_vs_brute_rel: diff / scale,
    })
}

/// Timing of one demag field evaluation of an `n` x `n` x 1 film against the FFTs alone
/// (3 forward + 3 inverse real transforms of the padded grid), medians of `runs`.
#[derive(Debug, Clone, Serialize)]
pub struct DemagTiming {
    pub cells: usize,
    pub field_eval_s: f64,
    pub fft_only_s: f64,
    pub ratio: f64,
    pub threads: usize,
}

/// Measures [`DemagTiming`].
///
/// # Errors
/// Mesh or kernel construction failures.
pub fn demag_timing(n: usize, runs: usize) -> Result<DemagTiming> {
    let mesh = Mesh::new(n, n, 1, 5e-9, 5e-9, 4e-9)?;
    let kernel = DemagKernel::new(&mesh)?;
    let mut m = VectorField::zeros(mesh.len());
    m.set_uniform([0.6, 0.0, 0.8]);
    let mut h = VectorField::zeros(mesh.len());
    let mut scratch = kernel.scratch();
    let mut fft_only = crate::micromag::FftOnlyReference::new(kernel.clone());
    let median = |f: &mut dyn FnMut()| {
        let mut t: Vec<f64> = (0..runs.max(1))
            .map(|_| {
                let t0 = std::time::Instant::now();
                f();
                t0.elapsed().as_secs_f64()
            })
            .collect();
        t.sort_by(f64::total_cmp);
        t[t.len() / 2]
    };
    let field_eval_s = median(&mut || kernel.set_field(&m, 1e6, &mut h, &mut scratch));
    let fft_only_s = median(&mut || fft_only.run());
    Ok(DemagTiming {
        cells: n * n,
        field_eval_s,
        fft_only_s,
        ratio: field_eval_s / fft_only_s,
        threads: 1,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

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
