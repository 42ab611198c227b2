//! The paper's film constants (DESIGN §2) and the analytic forward-volume spin-wave
//! dispersion of that film (`reference/dispersion.md`).

use crate::Result;
use crate::micromag::{AbsorbingEdges, EffectiveField, Mesh, ParamsSpec};
use crate::physics::{GAMMA_LL, MU0};

/// Saturation magnetisation Ms of the paper's film, A/m (DESIGN §2).
pub const FILM_MS: f64 = 1e6;
/// Exchange stiffness Aex of the paper's film, J/m.
pub const FILM_AEX: f64 = 23.5e-12;
/// Gilbert damping of the paper's film.
pub const FILM_ALPHA: f64 = 5e-4;
/// External field mu0 H0 along +z, T.
pub const FILM_B0: f64 = 1.5;
/// Film thickness d, m.
pub const FILM_D: f64 = 4e-9;
/// Contact radius a, m.
pub const CONTACT_RADIUS: f64 = 20e-9;
/// The critical current density jc = 2e-4 A / (pi a^2), A/m^2.
pub fn contact_jc() -> f64 {
    2e-4 / (std::f64::consts::PI * CONTACT_RADIUS * CONTACT_RADIUS)
}

/// Small-k group velocity of forward-volume waves, gamma mu0 Ms d / 4 (m/s).
pub fn fvmsw_vg0() -> f64 {
    GAMMA_LL * MU0 * FILM_MS * FILM_D / 4.0
}

/// Wavenumber (rad/m) with frequency `f` on the analytic dispersion, 0 below the band.
pub fn fvmsw_wavenumber(f: f64, dx: Option<f64>) -> f64 {
    if f <= fvmsw_frequency(0.0, dx) {
        return 0.0;
    }
    let (mut lo, mut hi) = (0.0, dx.map_or(1e9, |d| std::f64::consts::PI / d));
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if fvmsw_frequency(mid, dx) < f {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Analytic forward-volume dispersion of the film (Kalinikos-Slavin n = 0, m along z):
/// f(k) in Hz, with the 5-point-Laplacian exchange symbol for cell size `dx` (`None`: continuum).
pub fn fvmsw_frequency(k: f64, dx: Option<f64>) -> f64 {
    let dex = 2.0 * FILM_AEX / (MU0 * FILM_MS);
    let k2 = match dx {
        Some(dx) => (2.0 / dx * (0.5 * k * dx).sin()).powi(2),
        None => k * k,
    };
    let kd = k * FILM_D;
    let p = if kd < 1e-8 {
        0.5 * kd
    } else {
        1.0 - (1.0 - (-kd).exp()) / kd
    };
    let h = FILM_B0 / MU0 - FILM_MS + dex * k2;
    GAMMA_LL * MU0 * (h * (h + FILM_MS * p)).sqrt() / (2.0 * std::f64::consts::PI)
}

/// Analytic group velocity d omega / dk (m/s) by central difference.
pub fn fvmsw_group_velocity(k: f64, dx: Option<f64>) -> f64 {
    let e = 1e4;
    let lo = (k - e).max(0.0);
    2.0 * std::f64::consts::PI * (fvmsw_frequency(k + e, dx) - fvmsw_frequency(lo, dx))
        / (k + e - lo)
}

/// Field terms and per-cell parameters of the paper's film on `mesh`, with absorbing
/// edges of `absorbing` m rising to alpha 0.5.
pub fn paper_film(
    mesh: &Mesh,
    absorbing: f64,
) -> Result<(EffectiveField, crate::micromag::CellParams)> {
    let field = EffectiveField::zeeman_exchange_demag(mesh, [0.0, 0.0, FILM_B0], FILM_AEX)?;
    let mut spec = ParamsSpec::uniform(FILM_MS, FILM_ALPHA, GAMMA_LL);
    spec.absorbing_edges = Some(AbsorbingEdges {
        width: absorbing,
        alpha_max: 0.5,
    });
    Ok((field, spec.build(mesh)?))
}
