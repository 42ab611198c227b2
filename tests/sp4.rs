//! muMAG standard problem 4, field 1, against the OOMMF reference trace
//! (`tests/data/sp4/`, from `../shared/reference/sp4/`).
//!
//! Mesh 100 x 25 x 1 cells of 5 x 5 x 3 nm, Ms = 8e5 A/m, A = 1.3e-11 J/m,
//! gamma = 2.211e5 / mu0 rad/(s T) (OOMMF's gamma_G). The s-state: m = (1, 1, 1) in a
//! saturating field along [1, 1, 1] with high damping, then the field removed and m
//! relaxed at zero field (alpha = 1) until max |dm/dt| < 1e7 rad/s (6e-5 gamma mu0 Ms). Field 1, B = (-24.6, 4.3, 0) mT, with alpha =
//! 0.02 and Dormand-Prince RK45 at its default tolerance; <m> every ps for 1 ns.
//! Pass: RMS difference < 0.01 per component and the first zero crossing of <mx>
//! within 5 ps of the reference's.

use swrc::micromag::{
    DemagSpec, EffectiveField, ExchangeSpec, Integrator, Llg, Mesh, ParamsSpec, Solver,
    VectorField, ZeemanSpec,
};
use swrc::physics::MU0;

const MS: f64 = 8e5;
const AEX: f64 = 1.3e-11;

fn field(mesh: &Mesh, b: [f64; 3]) -> EffectiveField {
    let mut f = EffectiveField::new(mesh);
    f.push(Box::new(ZeemanSpec { mu0_h: b }.build(mesh).unwrap()));
    f.push(Box::new(ExchangeSpec { aex: AEX }.build(mesh).unwrap()));
    f.push(Box::new(DemagSpec {}.build(mesh).unwrap()));
    f
}

fn reference() -> Vec<[f64; 4]> {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/sp4/sp4_field1_oommf_rkf54_2.5nm.txt"
    );
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let v: Vec<f64> = l.split_whitespace().map(|s| s.parse().unwrap()).collect();
            [v[0], v[1], v[2], v[3]]
        })
        .collect()
}

/// First time at which `mx` changes sign from + to -, linearly interpolated.
fn first_crossing(trace: &[[f64; 4]]) -> f64 {
    for w in trace.windows(2) {
        if w[0][1] > 0.0 && w[1][1] <= 0.0 {
            return w[0][0] + (w[1][0] - w[0][0]) * w[0][1] / (w[0][1] - w[1][1]);
        }
    }
    f64::NAN
}

#[test]
fn standard_problem_4_field_1_matches_oommf() {
    let start = std::time::Instant::now();
    let mesh = Mesh::new(100, 25, 1, 5e-9, 5e-9, 3e-9).unwrap();
    let gamma = 2.211e5 / MU0;
    let s3 = 1.0 / 3f64.sqrt();
    // Stage 1: saturate along [1, 1, 1] with high damping.
    let params = ParamsSpec::uniform(MS, 1.0, gamma).build(&mesh).unwrap();
    let llg = Llg::new(field(&mesh, [s3, s3, s3]), params, None).unwrap();
    let m0 = VectorField::uniform(mesh.len(), [s3, s3, s3]);
    let mut solver = Solver::new(llg, m0, Integrator::rk45()).unwrap();
    solver.relax(1e7, 20e-12, 1e-9).unwrap();
    // Stage 2: remove the field, relax to the s-state.
    solver.llg_mut().set_field(field(&mesh, [0.0; 3])).unwrap();
    let torque = solver.relax(1e7, 50e-12, 5e-9).unwrap();
    let relaxed = solver.m().average();
    let relax_s = start.elapsed().as_secs_f64();
    eprintln!(
        "sp4 s-state <m> = ({:.6}, {:.6}, {:.6}) after {:.2} ns, max |dm/dt| {torque:.1e} rad/s, {:?}, {relax_s:.1} s",
        relaxed[0],
        relaxed[1],
        relaxed[2],
        solver.time() * 1e9,
        solver.counts()
    );
    assert!(
        torque < 2e7,
        "relaxation did not converge: max |dm/dt| {torque:e}"
    );
    assert!(
        (relaxed[0] - 0.967).abs() < 0.01
            && (relaxed[1] - 0.125).abs() < 0.01
            && relaxed[2].abs() < 1e-3,
        "not the s-state: {relaxed:?}"
    );

    // Field 1.
    solver
        .llg_mut()
        .params_mut()
        .set_uniform_alpha(0.02)
        .unwrap();
    solver
        .llg_mut()
        .set_field(field(&mesh, [-24.6e-3, 4.3e-3, 0.0]))
        .unwrap();
    solver.set_time(0.0);
    let before = solver.counts();
    let reference = reference();
    assert_eq!(reference.len(), 1000);
    let mut trace = Vec::with_capacity(reference.len());
    for r in &reference {
        solver.advance(r[0] - solver.time()).unwrap();
        let m = solver.m().average();
        trace.push([solver.time(), m[0], m[1], m[2]]);
    }
    let mut rms = [0.0; 3];
    let mut worst = [0.0_f64; 3];
    for (a, r) in trace.iter().zip(&reference) {
        assert!((a[0] - r[0]).abs() < 1e-18);
        for c in 0..3 {
            let d = a[c + 1] - r[c + 1];
            rms[c] += d * d;
            worst[c] = worst[c].max(d.abs());
        }
    }
    let rms = rms.map(|s| (s / reference.len() as f64).sqrt());
    let t_cross = first_crossing(&trace);
    let t_ref = first_crossing(&reference);
    let after = solver.counts();
    eprintln!(
        "sp4 field 1: RMS (mx, my, mz) = ({:.4}, {:.4}, {:.4}), max |diff| = ({:.4}, {:.4}, {:.4}); \
         first <mx> zero crossing {:.4} ns vs reference {:.4} ns; <m>(1 ns) = ({:.5}, {:.5}, {:.5}); \
         {} steps, {} rejected, {} evaluations; total {:.1} s",
        rms[0],
        rms[1],
        rms[2],
        worst[0],
        worst[1],
        worst[2],
        t_cross * 1e9,
        t_ref * 1e9,
        trace[999][1],
        trace[999][2],
        trace[999][3],
        after.accepted - before.accepted,
        after.rejected - before.rejected,
        after.evaluations - before.evaluations,
        start.elapsed().as_secs_f64()
    );
    for (c, rms) in rms.iter().enumerate() {
        assert!(*rms < 0.01, "RMS difference of component {c}: {rms}");
    }
    assert!(
        (t_cross - t_ref).abs() < 5e-12,
        "crossing {t_cross:e} s vs {t_ref:e} s"
    );
    assert!((0.138e-9..0.1395e-9).contains(&t_ref));
}
