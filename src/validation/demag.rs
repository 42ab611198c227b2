//! The demag check: the Newell tensor and the FFT convolution against closed forms and a
//! brute-force sum.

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
    /// Nyy of the cubic cell.
    pub cube_nyy: f64,
    /// Nzz of the cubic cell.
    pub cube_nzz: f64,
    /// H_z / Ms at the central cell of an `film_cells` x `film_cells` x 1 film of 5 nm x 5 nm
    /// x 4 nm cells magnetised along +z (-> -1 for a large thin film).
    pub film_center_hz_over_ms: f64,
    /// Cells per side of the film of `film_center_hz_over_ms`.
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
