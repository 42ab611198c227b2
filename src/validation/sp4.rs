//! muMAG standard problem 4 against the reference traces.

use crate::Result;
use crate::micromag::{EffectiveField, Integrator, Llg, Mesh, ParamsSpec, Solver, VectorField};
use crate::physics::MU0;
use serde::Serialize;

/// The reference traces of standard problem 4, field 1 (OOMMF, RKF54, 2.5 nm cells):
/// rows of `t (s) <mx> <my> <mz>`.
pub const SP4_REFERENCE: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/data/sp4/sp4_field1_oommf_rkf54_2.5nm.txt"
));

/// The parsed [`SP4_REFERENCE`].
///
/// # Errors
/// A row that does not hold four numbers.
pub fn sp4_reference() -> Result<Vec<[f64; 4]>> {
    SP4_REFERENCE
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let v: Vec<f64> = l
                .split_whitespace()
                .map(str::parse)
                .collect::<std::result::Result<_, _>>()
                .map_err(|e| crate::Error::format("sp4 reference", e))?;
            match v[..] {
                [t, x, y, z, ..] => Ok([t, x, y, z]),
                _ => Err(crate::Error::format(
                    "sp4 reference",
                    format!("short row: {l}"),
                )),
            }
        })
        .collect()
}

/// First time at which `<mx>` changes sign from + to -, linearly interpolated (NaN if never).
pub fn first_mx_crossing(trace: &[[f64; 4]]) -> f64 {
    for w in trace.windows(2) {
        if w[0][1] > 0.0 && w[1][1] <= 0.0 {
            return w[0][0] + (w[1][0] - w[0][0]) * w[0][1] / (w[0][1] - w[1][1]);
        }
    }
    f64::NAN
}

/// Figures of muMAG standard problem 4, field 1, against the OOMMF trace.
#[derive(Debug, Clone, Serialize)]
pub struct Sp4Check {
    /// RMS difference of `<mx>`, `<my>`, `<mz>` over the reference's 1000 times.
    pub rms_mx: f64,
    /// RMS difference of `<my>`.
    pub rms_my: f64,
    /// RMS difference of `<mz>`.
    pub rms_mz: f64,
    /// Largest |difference| per component.
    pub max_diff: [f64; 3],
    /// First + to - zero crossing of `<mx>`, ours and the reference's, in ns.
    pub crossing_ns: f64,
    /// The reference's first + to - zero crossing of `<mx>`, ns.
    pub ref_crossing_ns: f64,
    /// The relaxed s-state `<m>`.
    pub s_state: [f64; 3],
    /// `<m>` at 1 ns.
    pub m_final: [f64; 3],
    /// Cell size in m (square cells in x and y, 3 nm thick).
    pub cell_m: f64,
    /// RK45 steps accepted over the run.
    pub steps: u64,
    /// RK45 steps rejected over the run.
    pub rejected: u64,
    /// Wall time of the run, s.
    pub wall_s: f64,
}

fn sp4_field(mesh: &Mesh, b: [f64; 3]) -> Result<EffectiveField> {
    EffectiveField::zeeman_exchange_demag(mesh, b, 1.3e-11)
}

/// Runs standard problem 4, field 1, on `nx` x `nx / 4` x 1 cells (100 for 5 nm cells):
/// s-state from a saturating field along [1, 1, 1] (alpha = 1) relaxed at zero field until
/// max |dm/dt| < 1e7 rad/s, then B = (-24.6, 4.3, 0) mT with alpha = 0.02, Dormand-Prince
/// RK45 at the default tolerance, `<m>` sampled at the reference's 1000 times.
///
/// # Errors
/// Construction or step failures, and a relaxation that does not converge.
pub fn sp4_check(nx: usize) -> Result<Sp4Check> {
    let start = std::time::Instant::now();
    let cell = 500e-9 / nx as f64;
    let mesh = Mesh::new(nx, nx / 4, 1, cell, cell, 3e-9)?;
    let ms = 8e5;
    let gamma = 2.211e5 / MU0;
    let s3 = 1.0 / 3f64.sqrt();
    let params = ParamsSpec::uniform(ms, 1.0, gamma).build(&mesh)?;
    let llg = Llg::new(sp4_field(&mesh, [s3, s3, s3])?, params, None)?;
    let m0 = VectorField::uniform(mesh.len(), [s3, s3, s3]);
    let mut solver = Solver::new(llg, m0, Integrator::rk45())?;
    solver.relax(1e7, 20e-12, 1e-9)?;
    solver.llg_mut().set_field(sp4_field(&mesh, [0.0; 3])?)?;
    let torque = solver.relax(1e7, 50e-12, 5e-9)?;
    if torque > 2e7 {
        return Err(crate::Error::numerical(
            "sp4 relaxation",
            format!("max |dm/dt| {torque:e} rad/s after 5 ns"),
        ));
    }
    let s_state = solver.m().average();
    solver.llg_mut().params_mut().set_uniform_alpha(0.02)?;
    solver
        .llg_mut()
        .set_field(sp4_field(&mesh, [-24.6e-3, 4.3e-3, 0.0])?)?;
    solver.set_time(0.0);
    let before = solver.counts();
    let reference = sp4_reference()?;
    let mut trace = Vec::with_capacity(reference.len());
    for r in &reference {
        solver.advance(r[0] - solver.time())?;
        let m = solver.m().average();
        trace.push([solver.time(), m[0], m[1], m[2]]);
    }
    let mut rms = [0.0; 3];
    let mut worst = [0.0_f64; 3];
    for (a, r) in trace.iter().zip(&reference) {
        for c in 0..3 {
            let d = a[c + 1] - r[c + 1];
            rms[c] += d * d;
            worst[c] = worst[c].max(d.abs());
        }
    }
    let rms = rms.map(|s| (s / reference.len() as f64).sqrt());
    let after = solver.counts();
    let last = trace[trace.len() - 1];
    Ok(Sp4Check {
        rms_mx: rms[0],
        rms_my: rms[1],
        rms_mz: rms[2],
        max_diff: worst,
        crossing_ns: first_mx_crossing(&trace) * 1e9,
        ref_crossing_ns: first_mx_crossing(&reference) * 1e9,
        s_state,
        m_final: [last[1], last[2], last[3]],
        cell_m: cell,
        steps: after.accepted - before.accepted,
        rejected: after.rejected - before.rejected,
        wall_s: start.elapsed().as_secs_f64(),
    })
}
