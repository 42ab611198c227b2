//! The dispersion check: the film's spin-wave spectrum against the analytic relation.

use super::contacts::parabola_vertex;
use super::film::*;
use crate::Result;
use crate::micromag::{Integrator, Llg, Mesh, Solver, VectorField};
use serde::Serialize;

/// Set-up of the dispersion check.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct DispersionSetup {
    /// Cells along x (propagation) and y (width).
    pub nx: usize,
    /// Cells along y (width).
    pub ny: usize,
    /// Cell size in x and y (m).
    pub cell: f64,
    /// Absorbing edge width (m), rising to alpha = 0.5.
    pub absorbing: f64,
    /// Cut-off wavenumber of the sinc line excitation (rad/m).
    pub k_cut: f64,
    /// Amplitude of the initial tilt towards x.
    pub amplitude: f64,
    /// Simulated time, RK4 step and sampling interval (s).
    pub duration: f64,
    /// RK4 step, s.
    pub dt: f64,
    /// Sampling interval, s.
    pub sample: f64,
}

impl Default for DispersionSetup {
    fn default() -> Self {
        DispersionSetup {
            nx: 512,
            ny: 128,
            cell: 10e-9,
            absorbing: 300e-9,
            k_cut: 0.08e9,
            amplitude: 0.02,
            duration: 4e-9,
            dt: 2e-12,
            sample: 10e-12,
        }
    }
}

/// One point of the measured dispersion.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct DispersionPoint {
    /// Wavenumber, rad/nm.
    pub k_per_nm: f64,
    /// Measured frequency at that wavenumber, GHz.
    pub f_ghz: f64,
    /// Analytic frequency (FD exchange symbol at the run's cell size), GHz.
    pub f_theory_ghz: f64,
    /// (f - f_theory) / f_theory.
    pub rel_err: f64,
}

/// Figures of the dispersion check.
#[derive(Debug, Clone, Serialize)]
pub struct DispersionCheck {
    /// The set-up the figures come from.
    pub setup: DispersionSetup,
    /// The measured dispersion, one point per wavenumber.
    pub points: Vec<DispersionPoint>,
    /// max |f - f_theory| / f_theory over k <= 0.05 nm^-1 (f_theory with the FD exchange
    /// symbol at the run's cell size).
    pub max_rel_err: f64,
    /// Linear coefficient (times 2 pi) of a quadratic fit f = f0 + a k + b k^2 to the
    /// measured points with k in [k_fit_min, k_fit_max], in m/s ...
    pub vg_m_per_s: f64,
    /// ... and the same fit applied to the analytic curve at the same k, and v_g(0).
    pub vg_fit_of_theory_m_per_s: f64,
    /// Analytic group velocity v_g(0), m/s.
    pub vg_theory_m_per_s: f64,
    /// Wavenumber range of the fit, `[k_fit_min, k_fit_max]`, rad/nm.
    pub k_fit_per_nm: [f64; 2],
    /// Uniform-mode (k -> 0 extrapolated) frequency of the fit, GHz.
    pub f0_fit_ghz: f64,
    /// Wall time of the check, s.
    pub wall_s: f64,
}

/// Least-squares quadratic fit, returns [c0, c1, c2].
fn quad_fit(x: &[f64], y: &[f64]) -> [f64; 3] {
    let mut a = nalgebra::Matrix3::<f64>::zeros();
    let mut b = nalgebra::Vector3::<f64>::zeros();
    for (&xi, &yi) in x.iter().zip(y) {
        let p = [1.0, xi, xi * xi];
        for r in 0..3 {
            for c in 0..3 {
                a[(r, c)] += p[r] * p[c];
            }
            b[r] += p[r] * yi;
        }
    }
    let s = a.lu().solve(&b).unwrap_or_else(nalgebra::Vector3::zeros);
    [s[0], s[1], s[2]]
}

/// Forward-volume dispersion from a simulation: a strip of the paper's film (long in x,
/// absorbing edges), m = e_z relaxed, then at t = 0 a line excitation along y through the
/// centre, m_x = amplitude sinc(k_cut x) (an impulse: flat spectrum for |k| < k_cut); RK4;
/// m_x along the centre line (mean of the 5 central rows) every `sample`; for each k a
/// direct spatial DFT over the undamped part of the line (Hann window), then the temporal
/// spectrum (zero-padded 8x, +-f folded) and its peak, refined by a parabola.
///
/// # Errors
/// Construction or step failures.
pub fn dispersion_check(setup: &DispersionSetup) -> Result<DispersionCheck> {
    use rustfft::{FftPlanner, num_complex::Complex};
    let start = std::time::Instant::now();
    let s = *setup;
    let mesh = Mesh::new(s.nx, s.ny, 1, s.cell, s.cell, FILM_D)?;
    let (field, params) = paper_film(&mesh, s.absorbing)?;
    let alpha = params.alpha().to_vec();
    let llg = Llg::new(field, params, None)?;
    let m0 = VectorField::uniform(mesh.len(), [0.0, 0.0, 1.0]);
    let mut solver = Solver::new(llg, m0, Integrator::Rk4 { dt: s.dt })?;
    // Static state (edge tilts) with high damping.
    solver.llg_mut().params_mut().set_uniform_alpha(1.0)?;
    solver.relax(1e7, 20e-12, 0.5e-9)?;
    solver.llg_mut().params_mut().set_alpha(&alpha)?;
    let mut m = solver.m().clone();
    for i in 0..mesh.len() {
        let [x, _, _] = mesh.cell_centre(i);
        let u = s.k_cut * x;
        let sinc = if u.abs() < 1e-12 { 1.0 } else { u.sin() / u };
        let v = m.get(i);
        m.set(i, [v[0] + s.amplitude * sinc, v[1], v[2]]);
    }
    m.normalise()?;
    let static_m = solver.m().clone();
    solver.set_m(&m)?;
    solver.set_time(0.0);
    let rows: Vec<usize> = (0..5).map(|r| s.ny / 2 - 2 + r).collect();
    let line = |m: &VectorField| -> Vec<f64> {
        (0..s.nx)
            .map(|ix| {
                rows.iter()
                    .map(|&iy| {
                        let i = mesh.index(ix, iy, 0);
                        m.x[i] - static_m.x[i]
                    })
                    .sum::<f64>()
                    / rows.len() as f64
            })
            .collect()
    };
    let nt = (s.duration / s.sample).round() as usize;
    let mut frames = Vec::with_capacity(nt);
    frames.push(line(solver.m()));
    for k in 1..nt {
        solver.advance(k as f64 * s.sample - solver.time())?;
        frames.push(line(solver.m()));
    }
    // Undamped part of the line, Hann window.
    let i0 = (s.absorbing / s.cell).ceil() as usize;
    let i1 = s.nx - i0;
    let nwin = i1 - i0;
    let xs: Vec<f64> = (i0..i1)
        .map(|ix| mesh.cell_centre_of(ix, 0, 0)[0])
        .collect();
    let win: Vec<f64> = (0..nwin)
        .map(|j| {
            (std::f64::consts::PI * (j as f64 + 0.5) / nwin as f64)
                .sin()
                .powi(2)
        })
        .collect();
    let nfft = (8 * nt).next_power_of_two();
    let fft = FftPlanner::<f64>::new().plan_fft_forward(nfft);
    let mut ks: Vec<f64> = (2..=25).map(|i| i as f64 * 0.002e9).collect();
    ks.extend([0.01e9, 0.02e9, 0.05e9]);
    ks.sort_by(f64::total_cmp);
    ks.dedup_by(|a, b| (*a - *b).abs() < 1.0);
    let df = 1.0 / (nfft as f64 * s.sample);
    let mut points = Vec::new();
    for &k in &ks {
        let (c, sn): (Vec<f64>, Vec<f64>) =
            xs.iter().map(|x| ((k * x).cos(), (k * x).sin())).unzip();
        let mut buf: Vec<Complex<f64>> = frames
            .iter()
            .map(|f| {
                let mut a = Complex::new(0.0, 0.0);
                for j in 0..nwin {
                    let v = f[i0 + j] * win[j];
                    a += Complex::new(v * c[j], -v * sn[j]);
                }
                a
            })
            .collect();
        buf.resize(nfft, Complex::new(0.0, 0.0));
        fft.process(&mut buf);
        let power = |b: usize| buf[b].norm_sqr() + buf[(nfft - b) % nfft].norm_sqr();
        let lo = (3e9 / df) as usize;
        let hi = ((0.45 / s.sample) / df) as usize;
        let Some(best) = (lo..hi).max_by(|&a, &b| power(a).total_cmp(&power(b))) else {
            continue;
        };
        let (ym, y0, yp) = (power(best - 1).ln(), power(best).ln(), power(best + 1).ln());
        let f = (best as f64 + parabola_vertex(ym, y0, yp)) * df;
        let ft = fvmsw_frequency(k, Some(s.cell));
        points.push(DispersionPoint {
            k_per_nm: k * 1e-9,
            f_ghz: f * 1e-9,
            f_theory_ghz: ft * 1e-9,
            rel_err: (f - ft) / ft,
        });
    }
    let max_rel_err = points
        .iter()
        .filter(|p| p.k_per_nm <= 0.05 + 1e-9)
        .map(|p| p.rel_err.abs())
        .fold(0.0, f64::max);
    let k_fit = [0.004, 0.02];
    let fit: Vec<&DispersionPoint> = points
        .iter()
        .filter(|p| p.k_per_nm >= k_fit[0] - 1e-9 && p.k_per_nm <= k_fit[1] + 1e-9)
        .collect();
    let kx: Vec<f64> = fit.iter().map(|p| p.k_per_nm * 1e9).collect();
    let fm: Vec<f64> = fit.iter().map(|p| p.f_ghz * 1e9).collect();
    let fth: Vec<f64> = fit.iter().map(|p| p.f_theory_ghz * 1e9).collect();
    let cm = quad_fit(&kx, &fm);
    let ct = quad_fit(&kx, &fth);
    let tau = 2.0 * std::f64::consts::PI;
    Ok(DispersionCheck {
        setup: s,
        points,
        max_rel_err,
        vg_m_per_s: tau * cm[1],
        vg_fit_of_theory_m_per_s: tau * ct[1],
        vg_theory_m_per_s: fvmsw_vg0(),
        k_fit_per_nm: k_fit,
        f0_fit_ghz: cm[0] * 1e-9,
        wall_s: start.elapsed().as_secs_f64(),
    })
}
