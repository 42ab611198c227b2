//! Timings of the solver's hot paths (the demag field, whole device steps) for `swrc bench`.

use super::film::*;
use crate::Result;
use crate::micromag::{
    AbsorbingEdges, DemagKernel, EffectiveField, Integrator, Llg, Mesh, Region, Solver,
    SpinTorqueSpec, Threads, VectorField,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// Timing of one demag field evaluation of an `n` x `n` x 1 film against the FFTs alone
/// (3 forward + 3 inverse real transforms of the padded grid, on as many threads), and of
/// the whole effective field (Zeeman + exchange + demag); medians (and minima) of `runs`.
#[derive(Debug, Clone, Serialize)]
pub struct DemagTiming {
    /// Cells per side n of the film.
    pub cells: usize,
    /// Median wall time of one demag field evaluation, s.
    pub field_eval_s: f64,
    /// Median wall time of the FFTs alone, s.
    pub fft_only_s: f64,
    /// `field_eval_s / fft_only_s`.
    pub ratio: f64,
    /// Median wall time of one whole effective-field evaluation, s.
    pub effective_field_eval_s: f64,
    /// Fastest of the runs (least disturbed by other load on the machine).
    pub field_eval_min_s: f64,
    /// Fastest run of the FFTs alone, s.
    pub fft_only_min_s: f64,
    /// Threads the evaluations ran on.
    pub threads: usize,
}

fn time_once(f: &mut dyn FnMut()) -> f64 {
    let t0 = std::time::Instant::now();
    f();
    t0.elapsed().as_secs_f64()
}

fn median_min(t: &mut [f64]) -> (f64, f64) {
    t.sort_by(f64::total_cmp);
    (t[t.len() / 2], t[0])
}

/// Measures [`DemagTiming`] for each thread count of `threads`, the counts interleaved
/// run by run so that they see the same load on the machine.
///
/// # Errors
/// Mesh or kernel construction failures, and a thread count outside 1 ..= 32.
pub fn demag_timing(n: usize, runs: usize, threads: &[usize]) -> Result<Vec<DemagTiming>> {
    let mesh = Mesh::new(n, n, 1, 5e-9, 5e-9, 4e-9)?;
    let kernel = DemagKernel::new(&mesh)?;
    let mut m = VectorField::zeros(mesh.len());
    m.set_uniform([0.6, 0.0, 0.8]);
    let mut h = VectorField::zeros(mesh.len());
    struct Case {
        scratch: crate::micromag::DemagScratch,
        fft_only: crate::micromag::FftOnlyReference,
        total: EffectiveField,
        t: [Vec<f64>; 3],
    }
    let mut cases = threads
        .iter()
        .map(|&n| {
            let pool = Threads::new(n)?;
            let mut total =
                EffectiveField::zeeman_exchange_demag(&mesh, [0.0, 0.0, FILM_B0], FILM_AEX)?;
            total.set_threads(&pool);
            Ok(Case {
                scratch: kernel.scratch_with(&pool),
                fft_only: crate::micromag::FftOnlyReference::with_threads(kernel.clone(), &pool),
                total,
                t: Default::default(),
            })
        })
        .collect::<Result<Vec<_>>>()?;
    for run in 0..=runs.max(1) {
        for c in &mut cases {
            let a = time_once(&mut || kernel.set_field(&m, 1e6, &mut h, &mut c.scratch));
            let b = time_once(&mut || c.fft_only.run());
            let e = time_once(&mut || c.total.set_field(&m, 1e6, &mut h));
            // Run 0 warms up.
            if run > 0 {
                for (t, v) in c.t.iter_mut().zip([a, b, e]) {
                    t.push(v);
                }
            }
        }
    }
    Ok(cases
        .iter_mut()
        .zip(threads)
        .map(|(c, &threads)| {
            let (field_eval_s, field_eval_min_s) = median_min(&mut c.t[0]);
            let (fft_only_s, fft_only_min_s) = median_min(&mut c.t[1]);
            let (effective_field_eval_s, _) = median_min(&mut c.t[2]);
            DemagTiming {
                cells: n * n,
                field_eval_s,
                fft_only_s,
                ratio: field_eval_s / fft_only_s,
                effective_field_eval_s,
                field_eval_min_s,
                fft_only_min_s,
                threads,
            }
        })
        .collect())
}

/// Timing of the full device: the paper's 200 x 200 x 1 film with all field terms,
/// absorbing edges and Slonczewski STT at 8 contacts (radius a, circle R0 = 250 nm).
#[derive(Debug, Clone, Serialize)]
pub struct StepTiming {
    /// Median wall time of one torque evaluation (effective field + LL + STT).
    pub torque_eval_s: f64,
    /// Median (and minimum) wall time of one RK4 step (4 torque evaluations), dt = 0.5 ps,
    /// all contacts at jc.
    pub rk4_step_s: f64,
    /// Fastest RK4 step, s.
    pub rk4_step_min_s: f64,
    /// 0.5 ps / rk4_step_s, in simulated ns per wall second.
    pub sim_ns_per_wall_s_rk4: f64,
    /// RK45 at the default tolerance, random current pattern j = 2 jc U B per contact and
    /// theta slot (U ~ Uniform(0, 0.5), B in {0, 1}), theta = 0.2 ns; timed over the slots
    /// after the first (controller warm-up).
    pub sim_ns_per_wall_s_rk45: f64,
    /// Simulated time of the timed RK45 slots, ns.
    pub rk45_timed_ns: f64,
    /// Accepted RK45 steps per simulated ns.
    pub rk45_steps_per_ns: f64,
    /// RK45 steps rejected over the timed slots.
    pub rk45_rejected: u64,
    /// Threads the solver ran on.
    pub threads: usize,
}

/// Measures [`StepTiming`] for each thread count of `threads`: `runs` RK4 steps (median)
/// and `slots` theta slots of RK45, the counts interleaved step by step (slot by slot) so
/// that they see the same load on the machine.
///
/// # Errors
/// Construction or step failures, and a thread count outside 1 ..= 32.
pub fn step_timing(runs: usize, slots: usize, threads: &[usize]) -> Result<Vec<StepTiming>> {
    let n = 200;
    let mesh = Mesh::new(n, n, 1, 5e-9, 5e-9, FILM_D)?;
    let contacts = (0..8)
        .map(|i| {
            let phi = 2.0 * std::f64::consts::PI * i as f64 / 8.0;
            Region::cylinder(
                &mesh,
                (250e-9 * phi.cos(), 250e-9 * phi.sin()),
                CONTACT_RADIUS,
            )
        })
        .collect::<Result<Vec<_>>>()?;
    let build = |integrator: Integrator, threads: usize| -> Result<Solver> {
        let (field, params) = paper_film(&mesh, AbsorbingEdges::default().width)?;
        let stt = SpinTorqueSpec::default().build(&mesh)?;
        let mut llg = Llg::new(field, params, Some(stt))?;
        llg.set_threads(threads)?;
        let m0 = VectorField::uniform(mesh.len(), [0.0, 0.0, 1.0]);
        Solver::new(llg, m0, integrator)
    };
    let jc = contact_jc();
    let dt = 0.5e-12;
    let mut rk4 = threads
        .iter()
        .map(|&t| {
            let mut s = build(Integrator::Rk4 { dt }, t)?;
            if let Some(j) = s.llg_mut().current_density_mut() {
                for c in &contacts {
                    c.fill(j, jc);
                }
            }
            s.advance(dt)?;
            Ok(s)
        })
        .collect::<Result<Vec<_>>>()?;
    let mut dmdt = VectorField::for_mesh(&mesh);
    let mut torque_t = vec![Vec::new(); threads.len()];
    let mut step_t = vec![Vec::new(); threads.len()];
    for run in 0..=runs.max(1) {
        for (k, s) in rk4.iter_mut().enumerate() {
            let m = s.m().clone();
            let a = time_once(&mut || s.llg_mut().torque(&m, &mut dmdt));
            let t0 = std::time::Instant::now();
            s.advance(dt)?;
            let b = t0.elapsed().as_secs_f64();
            if run > 0 {
                torque_t[k].push(a);
                step_t[k].push(b);
            }
        }
    }
    drop(rk4);

    let mut rk45 = threads
        .iter()
        .map(|&t| build(Integrator::rk45(), t))
        .collect::<Result<Vec<_>>>()?;
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let theta = 0.2e-9;
    let mut timed = vec![0.0; threads.len()];
    let mut timed_ns = 0.0;
    let mut steps = vec![0; threads.len()];
    let mut rejected = vec![0; threads.len()];
    for slot in 0..slots.max(2) {
        let pattern: Vec<f64> = contacts
            .iter()
            .map(|_| {
                let u: f64 = 0.5 * rng.random::<f64>();
                let b = if rng.random::<bool>() { 1.0 } else { 0.0 };
                2.0 * jc * u * b
            })
            .collect();
        if slot > 0 {
            timed_ns += theta * 1e9;
        }
        for (k, s) in rk45.iter_mut().enumerate() {
            if let Some(j) = s.llg_mut().current_density_mut() {
                for (c, &v) in contacts.iter().zip(&pattern) {
                    c.fill(j, v);
                }
            }
            let before = s.counts();
            let t0 = std::time::Instant::now();
            s.advance(theta)?;
            if slot > 0 {
                timed[k] += t0.elapsed().as_secs_f64();
                let after = s.counts();
                steps[k] += after.accepted - before.accepted;
                rejected[k] += after.rejected - before.rejected;
            }
        }
    }
    Ok((0..threads.len())
        .map(|k| {
            let (torque_eval_s, _) = median_min(&mut torque_t[k]);
            let (rk4_step_s, rk4_step_min_s) = median_min(&mut step_t[k]);
            StepTiming {
                torque_eval_s,
                rk4_step_s,
                rk4_step_min_s,
                sim_ns_per_wall_s_rk4: dt * 1e9 / rk4_step_s,
                sim_ns_per_wall_s_rk45: timed_ns / timed[k],
                rk45_timed_ns: timed_ns,
                rk45_steps_per_ns: steps[k] as f64 / timed_ns,
                rk45_rejected: rejected[k],
                threads: threads[k],
            }
        })
        .collect())
}
