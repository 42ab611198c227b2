//! `swrc calibrate`: measures an `llg` film's step responses, one source contact at a time
//! (DESIGN §4, `kernel`).
//!
//! Each job builds the relaxed film, switches on a current step of `amplitude_jc * jc` at
//! one contact and samples m at every contact each `sample_dt` (the device's slot). The
//! step response per unit jc is S_ij(t) = (m_i(t) - m_i(0)) / amplitude_jc.
//!
//! - **Settling.** A source runs in windows of `window`; it stops when the L1 mass of its
//!   kernel (sum of |S(t + dt) - S(t)| over contacts, x and y) in the last window falls below
//!   `settle` of its largest window, or at `max_duration`. The tail beyond the end is cut
//!   (S held constant); its mass is estimated by geometric extrapolation from the last two
//!   windows and recorded (`tail_rel_l1`).
//! - **Symmetry.** With the fixed layer along x, the film's only exact symmetry is the
//!   180-degree rotation about its centre (the square mesh and an even ring map onto
//!   themselves, p -> -p, i.e. J -> -J, and (m_x, m_y) -> -(m_x, m_y)); so S_{i+h, j+h} =
//!   S_ij with h = Np / 2, and only sources 0 .. h-1 are driven. 90-degree rotations turn p
//!   into e_y and mirrors flip m_z: neither holds. Source h is also driven over a short window
//!   and compared with its image (`symmetry_check`).
//! - **Linearity.** Source 0 is driven over a short window at other amplitudes (by default
//!   0.5x, 2x and 1 jc, the largest current of the protocol) and compared per unit jc.
//! - **Restartable.** Each finished job is written to `<out>.parts/<job>.npz`, tagged with the
//!   film and calibration settings; a rerun with the same settings reuses it.

use super::file::{
    Calibration, FilmSpec, KernelFile, LinearityPoint, SymmetryCheck, integrator_fields,
};
use super::npz;
use crate::device::{ContactStates, Device};
use crate::error::KernelError;
use crate::micromag::device::{LlgDevice, LlgSpec};
use crate::physics::reference_current_density;
use crate::{Error, Result};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::time::Instant;

/// Settings of a calibration.
#[derive(Debug, Clone)]
pub struct CalibrateOptions {
    /// The film; `theta` is ignored (the sampling interval is `sample_dt`).
    pub llg: LlgSpec,
    /// Sampling interval, s.
    pub sample_dt: f64,
    /// Step current in units of jc.
    pub amplitude_jc: f64,
    /// Operating point: a constant current at every contact, in units of jc, under which
    /// the film is settled before the step (0: the relaxed film). A bias breaks the C2
    /// symmetry (it maps +bias to -bias), so every source is driven.
    pub bias_jc: f64,
    /// Settling threshold: a source stops when the L1 mass of its kernel over the last
    /// `window` falls below this fraction of its largest window (module docs).
    pub settle: f64,
    /// Window of the settling test, s.
    pub window: f64,
    /// Longest simulated duration of one source, s, settled or not.
    pub max_duration: f64,
    /// Window of the symmetry and linearity checks, s (0: no checks).
    pub check_window: f64,
    /// Amplitudes of the linearity check, in jc.
    pub linearity_amplitudes: Vec<f64>,
    /// Worker threads (one job each).
    pub threads: usize,
    /// Directory of the per-job results (restart), `None`: none kept.
    pub parts_dir: Option<PathBuf>,
    /// Report progress to the installed observer ([`crate::progress`]).
    pub progress: bool,
}

impl CalibrateOptions {
    /// Defaults for the film `llg`: 25 ps sampling, 0.25 jc steps, settle 1e-3 over 2.5 ns
    /// windows, at most 60 ns, 2.5 ns checks at 0.5x, 2x and 1 jc.
    pub fn new(llg: LlgSpec) -> Self {
        CalibrateOptions {
            llg,
            sample_dt: 25e-12,
            amplitude_jc: 0.25,
            bias_jc: 0.0,
            settle: 1e-3,
            window: 2.5e-9,
            max_duration: 60e-9,
            check_window: 2.5e-9,
            linearity_amplitudes: vec![0.125, 0.5, 1.0],
            threads: std::thread::available_parallelism().map_or(1, |n| n.get().min(2)),
            parts_dir: None,
            progress: true,
        }
    }

    /// Checks the settings.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the first bad one.
    pub fn validate(&self) -> Result<()> {
        let pos = |name: &str, v: f64, allowed: &str| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::invalid(name, v, allowed))
            }
        };
        if !(self.sample_dt.is_finite() && (1e-12..=1e-9).contains(&self.sample_dt)) {
            return Err(Error::invalid(
                "sample_dt",
                self.sample_dt,
                "1e-12 s <= sample_dt <= 1e-9 s",
            ));
        }
        let mut llg = self.llg.clone();
        llg.theta = self.sample_dt;
        llg.validate()?;
        pos(
            "amplitude",
            self.amplitude_jc,
            "a step current > 0 (units of jc)",
        )?;
        if !(self.bias_jc.is_finite() && self.bias_jc.abs() <= 2.0) {
            return Err(Error::invalid(
                "bias",
                self.bias_jc,
                "a constant current per contact, -2 <= bias <= 2 (units of jc)",
            ));
        }
        for &a in &self.linearity_amplitudes {
            pos("linearity", a, "amplitudes > 0 (units of jc)")?;
        }
        if !(self.settle > 0.0 && self.settle < 1.0) {
            return Err(Error::invalid("settle", self.settle, "0 < settle < 1"));
        }
        if !(self.window.is_finite() && self.window >= 2.0 * self.sample_dt) {
            return Err(Error::invalid(
                "window",
                self.window,
                "a window of at least 2 samples",
            ));
        }
        if !(self.max_duration.is_finite()
            && self.max_duration >= self.window
            && self.max_duration <= 1e-6)
        {
            return Err(Error::invalid(
                "max_duration",
                self.max_duration,
                "window <= max_duration <= 1e-6 s",
            ));
        }
        if !(self.check_window.is_finite() && self.check_window >= 0.0) {
            return Err(Error::invalid(
                "check_window",
                self.check_window,
                "a window >= 0 s (0: no checks)",
            ));
        }
        if self.threads == 0 || self.threads > 64 {
            return Err(Error::invalid("threads", self.threads, "1 ..= 64"));
        }
        Ok(())
    }
}

/// One unit of work: a step at `source` of `amplitude_jc`, for `duration` or until settled.
#[derive(Debug, Clone)]
struct Job {
    name: String,
    source: usize,
    amplitude_jc: f64,
    /// Settles early (the main sources) or runs the fixed window (checks).
    settles: bool,
    max_samples: usize,
}

/// A finished job: m0 `[3][Np]` and per-sample deltas `[3][Np][n]` per unit jc.
#[derive(Debug, Clone)]
struct JobResult {
    m0: Vec<f64>,
    samples: usize,
    /// `delta[(c * np + i) * samples + k]`.
    delta: Vec<f64>,
    tail_rel_l1: f64,
}

/// The settings a job's result depends on, as the tag of its part file.
fn part_tag(opts: &CalibrateOptions, job: &Job) -> String {
    let (integ, max_err, dt) = integrator_fields(&opts.llg.integrator);
    format!(
        "{}|{integ}|{max_err:?}|{dt:?}|{:e}|{:e}|{:e}|{:e}|{:e}|{:e}|{}|{}|{}|{:e}",
        serde_json::to_string(&FilmSpec::of(&opts.llg)).unwrap_or_default(),
        opts.llg.relax_time,
        opts.llg.relax_alpha,
        opts.sample_dt,
        job.amplitude_jc,
        opts.settle,
        opts.window,
        job.source,
        job.settles,
        job.max_samples,
        opts.bias_jc,
    )
}

fn load_part(path: &Path, tag: &str, np: usize) -> Option<JobResult> {
    let mut arrays = npz::load_tagged(path, tag)?;
    let (shape, delta) = arrays.remove("delta")?;
    let (_, m0) = arrays.remove("m0")?;
    let tail = arrays.remove("tail").and_then(|(_, d)| d.first().copied());
    (shape.len() == 3 && shape[0] == 3 && shape[1] == np && m0.len() == 3 * np).then(|| JobResult {
        m0,
        samples: shape[2],
        delta,
        tail_rel_l1: tail.unwrap_or(f64::INFINITY),
    })
}

fn save_part(path: &Path, tag: &str, np: usize, r: &JobResult) -> Result<()> {
    npz::save_tagged(
        path,
        tag,
        vec![
            ("m0", vec![3, np], r.m0.clone()),
            ("delta", vec![3, np, r.samples], r.delta.clone()),
            ("tail", vec![1], vec![r.tail_rel_l1]),
        ],
    )
}

/// Progress shared by the workers: simulated samples done out of the planned total,
/// reported to the application's observer ([`crate::progress`]).
struct Progress {
    total: AtomicU64,
    handle: crate::progress::Handle,
}

impl Progress {
    fn new(total: u64, enabled: bool) -> Self {
        let handle = if enabled {
            let mut spec = crate::progress::TaskSpec::new("calibrate", "planned samples", total);
            spec.as_percent = true;
            spec.lines_without_terminal = true;
            crate::progress::start(spec)
        } else {
            crate::progress::Handle::hidden()
        };
        Progress {
            total: AtomicU64::new(total),
            handle,
        }
    }

    /// A job settled early: its unrun samples leave the plan.
    fn shrink(&self, n: u64) {
        let total = self.total.fetch_sub(n, Ordering::Relaxed).saturating_sub(n);
        self.handle.set_total(total);
    }
}

/// L1 mass of the kernel in samples `[a, b)` of the step-response `rows`.
fn window_mass(rows: &[Vec<f64>], a: usize, b: usize) -> f64 {
    let mut s = 0.0;
    for row in rows {
        for k in a.max(1)..b.min(row.len()) {
            s += (row[k] - row[k - 1]).abs();
        }
        if a == 0 && !row.is_empty() {
            s += row[0].abs();
        }
    }
    s
}

fn run_job(opts: &CalibrateOptions, job: &Job, progress: &Progress) -> Result<JobResult> {
    let mut llg = opts.llg.clone();
    llg.theta = opts.sample_dt;
    llg.progress = false;
    llg.slots_per_step = 1;
    let np = llg.ring.n_contacts;
    let mut dev = LlgDevice::new(llg)?;
    let jc = reference_current_density(opts.llg.ring.radius);
    let bias = opts.bias_jc * jc;
    if opts.bias_jc != 0.0 {
        dev.settle_under(&vec![bias; np])?;
    }
    let means = dev.contact_means();
    let m0: Vec<f64> = (0..3)
        .flat_map(|c| means.iter().map(move |v| v[c]))
        .collect();
    let window = ((opts.window / opts.sample_dt).round() as usize).max(2);
    let chunk = window.min(job.max_samples);
    let mut row = vec![bias; np];
    row[job.source] += job.amplitude_jc * jc;
    let currents: Vec<f64> = row.iter().copied().cycle().take(chunk * np).collect();
    let mut out = ContactStates::new(np);
    // The delta array `[3][np][n]` as rows: component c of contact i is `rows[c * np + i]`.
    let mut rows = vec![Vec::new(); 3 * np];
    let mut masses: Vec<f64> = Vec::new();
    let mut samples = 0;
    while samples < job.max_samples {
        let n = chunk.min(job.max_samples - samples);
        dev.process(&currents[..n * np], &mut out)?;
        for s in 0..n {
            for i in 0..np {
                let k = s * np + i;
                let v = [out.mx[k], out.my[k], out.mz[k]];
                for c in 0..3 {
                    rows[c * np + i].push((v[c] - m0[c * np + i]) / job.amplitude_jc);
                }
            }
        }
        samples += n;
        progress.handle.inc(n as u64);
        if job.settles {
            // The x and y rows.
            masses.push(window_mass(&rows[..2 * np], samples - n, samples));
            let peak = masses.iter().fold(0.0_f64, |a, &b| a.max(b));
            if masses.len() >= 2 && *masses.last().unwrap_or(&0.0) < opts.settle * peak {
                progress.shrink((job.max_samples - samples) as u64);
                break;
            }
        }
    }
    let delta = rows.concat();
    let total: f64 = masses.iter().sum();
    let tail_rel_l1 = match masses.as_slice() {
        [.., a, b] if *a > 0.0 && b < a && total > 0.0 => {
            let r = b / a;
            b * r / (1.0 - r) / total
        }
        [.., _, _] => f64::INFINITY,
        _ => 0.0,
    };
    Ok(JobResult {
        m0,
        samples,
        delta,
        tail_rel_l1,
    })
}

/// RMS of `a - b` over RMS of `b`, components x and y, the first `n` samples of both.
fn rel_rms(a: &JobResult, b: &JobResult, np: usize, n: usize) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for c in 0..2 {
        for i in 0..np {
            for k in 0..n {
                let x = a.delta[(c * np + i) * a.samples + k];
                let y = b.delta[(c * np + i) * b.samples + k];
                num += (x - y) * (x - y);
                den += y * y;
            }
        }
    }
    if den > 0.0 {
        (num / den).sqrt()
    } else {
        f64::NAN
    }
}

/// Runs the calibration and assembles the kernel file.
///
/// # Errors
/// Invalid options, solver failures, part-file I/O.
pub fn calibrate(opts: &CalibrateOptions) -> Result<KernelFile> {
    opts.validate()?;
    let started = Instant::now();
    let np = opts.llg.ring.n_contacts;
    let c2 = np.is_multiple_of(2) && np >= 2 && opts.bias_jc == 0.0;
    let h = if c2 { np / 2 } else { np };
    let max_samples = (opts.max_duration / opts.sample_dt).round() as usize;
    let check_samples = (opts.check_window / opts.sample_dt).round() as usize;
    // The main sources settle; the checks run their fixed window.
    let job = |name: String, source, amplitude_jc, settles| Job {
        name,
        source,
        amplitude_jc,
        settles,
        max_samples: if settles { max_samples } else { check_samples },
    };
    let mut jobs: Vec<Job> = (0..h)
        .map(|j| job(format!("source{j}"), j, opts.amplitude_jc, true))
        .collect();
    if check_samples > 0 {
        if c2 {
            jobs.push(job(format!("check-source{h}"), h, opts.amplitude_jc, false));
        }
        for &a in &opts.linearity_amplitudes {
            jobs.push(job(format!("linearity-{a:e}jc"), 0, a, false));
        }
    }
    if let Some(dir) = &opts.parts_dir {
        std::fs::create_dir_all(dir).map_err(|source| Error::Io {
            path: dir.to_path_buf(),
            source,
        })?;
    }
    let part = |job: &Job| {
        let dir = opts.parts_dir.as_ref()?;
        Some((dir.join(format!("{}.npz", job.name)), part_tag(opts, job)))
    };
    let mut results: Vec<Option<JobResult>> = jobs
        .iter()
        .map(|job| part(job).and_then(|(path, tag)| load_part(&path, &tag, np)))
        .collect();
    let todo: Vec<usize> = (0..jobs.len()).filter(|&k| results[k].is_none()).collect();
    let planned: u64 = todo.iter().map(|&k| jobs[k].max_samples as u64).sum();
    let progress = Progress::new(planned, opts.progress);
    for (job, _) in jobs.iter().zip(&results).filter(|(_, r)| r.is_some()) {
        let line = format!("calibrate: {} reused from the parts directory", job.name);
        progress.handle.note(&line);
    }
    let done = run_queue(opts.threads, todo.len(), |at| {
        let job = &jobs[todo[at]];
        let t0 = Instant::now();
        // A failed part write stays an I/O error; only the simulation's is the job's.
        let r = run_job(opts, job, &progress).map_err(|e| {
            let (job, source) = (job.name.clone(), Box::new(e));
            Error::from(KernelError::Job { job, source })
        })?;
        if let Some((path, tag)) = part(job) {
            save_part(&path, &tag, np, &r)?;
        }
        progress.handle.note(&format!(
            "calibrate: {} done: {:.2} ns simulated in {:.0} s",
            job.name,
            r.samples as f64 * opts.sample_dt * 1e9,
            t0.elapsed().as_secs_f64()
        ));
        Ok(r)
    });
    drop(progress);
    for (k, r) in todo.into_iter().zip(done?) {
        results[k] = r;
    }
    let results: Vec<JobResult> = results
        .into_iter()
        .collect::<Option<Vec<_>>>()
        .ok_or(KernelError::NoResult)?;
    assemble(
        opts,
        &jobs,
        &results,
        started.elapsed().as_secs_f64(),
        c2,
        h,
    )
}

/// Runs `job(k)` for every k in `0..n` on up to `threads` workers that take the jobs in
/// order; after a failure no job starts, and the first failure is returned. A job whose
/// worker left no result is `None`.
///
/// # Errors
/// The first job's error.
pub(crate) fn run_queue<T: Send>(
    threads: usize,
    n: usize,
    job: impl Fn(usize) -> Result<T> + Sync,
) -> Result<Vec<Option<T>>> {
    let results: Vec<Mutex<Option<T>>> = (0..n).map(|_| Mutex::new(None)).collect();
    let next = AtomicUsize::new(0);
    let first_error: Mutex<Option<Error>> = Mutex::new(None);
    std::thread::scope(|scope| {
        for _ in 0..threads.min(n).max(1) {
            scope.spawn(|| {
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    if k >= n || first_error.lock().map(|e| e.is_some()).unwrap_or(true) {
                        break;
                    }
                    match job(k) {
                        Ok(r) => {
                            if let Ok(mut slot) = results[k].lock() {
                                *slot = Some(r);
                            }
                        }
                        Err(e) => {
                            if let Ok(mut slot) = first_error.lock() {
                                slot.get_or_insert(e);
                            }
                        }
                    }
                }
            });
        }
    });
    if let Some(e) = first_error.into_inner().ok().flatten() {
        return Err(e);
    }
    Ok(results
        .into_iter()
        .map(|m| m.into_inner().ok().flatten())
        .collect())
}

fn assemble(
    opts: &CalibrateOptions,
    jobs: &[Job],
    results: &[JobResult],
    wall_s: f64,
    c2: bool,
    h: usize,
) -> Result<KernelFile> {
    let np = opts.llg.ring.n_contacts;
    let t = results[..h].iter().map(|r| r.samples).max().unwrap_or(1);
    let mut step = vec![0.0; 3 * np * np * t];
    // Contact k's image under the 180-degree rotation.
    let image = |k: usize| (k + h) % np;
    for (j, r) in results[..h].iter().enumerate() {
        for c in 0..3 {
            for i in 0..np {
                let src = &r.delta[(c * np + i) * r.samples..(c * np + i + 1) * r.samples];
                let last = *src.last().unwrap_or(&0.0);
                for k in 0..t {
                    let v = src.get(k).copied().unwrap_or(last);
                    step[((c * np + i) * np + j) * t + k] = v;
                    if c2 {
                        // J -> -J and (m_x, m_y) -> -(m_x, m_y): S^{x,y} keeps its sign;
                        // m_z is even in both.
                        step[((c * np + image(i)) * np + image(j)) * t + k] = v;
                    }
                }
            }
        }
    }
    let m0 = results[0].m0.clone();
    let mut symmetry_check = None;
    let mut linearity = Vec::new();
    for (job, r) in jobs.iter().zip(results).skip(h) {
        let n = r.samples;
        if job.name.starts_with("check-") {
            // The mapped source h, built like a measured result for the comparison.
            let mut mapped = JobResult {
                m0: Vec::new(),
                samples: n,
                delta: vec![0.0; 3 * np * n],
                tail_rel_l1: 0.0,
            };
            for c in 0..3 {
                for i in 0..np {
                    for k in 0..n.min(t) {
                        mapped.delta[(c * np + i) * n + k] =
                            step[((c * np + i) * np + job.source) * t + k];
                    }
                }
            }
            symmetry_check = Some(SymmetryCheck {
                source: job.source,
                mapped_from: image(job.source),
                window_s: n as f64 * opts.sample_dt,
                rel_rms: rel_rms(&mapped, r, np, n.min(t)),
            });
        } else {
            linearity.push(LinearityPoint {
                amplitude_jc: job.amplitude_jc,
                source: 0,
                window_s: n as f64 * opts.sample_dt,
                rel_rms: rel_rms(r, &results[0], np, n.min(results[0].samples)),
            });
        }
    }
    let (integrator, max_err, dt) = integrator_fields(&opts.llg.integrator);
    let calibration = Calibration {
        integrator,
        max_err,
        dt,
        relax_time: opts.llg.relax_time,
        relax_alpha: opts.llg.relax_alpha,
        sample_dt: opts.sample_dt,
        n_samples: t,
        amplitude_jc: opts.amplitude_jc,
        bias_jc: opts.bias_jc,
        jc: reference_current_density(opts.llg.ring.radius),
        sources_measured: (0..h).collect(),
        symmetry: if c2 { "c2".into() } else { "none".into() },
        symmetry_check,
        linearity,
        settle: opts.settle,
        window_s: opts.window,
        max_duration_s: opts.max_duration,
        duration_s: results[..h]
            .iter()
            .map(|r| r.samples as f64 * opts.sample_dt)
            .collect(),
        tail_rel_l1: results[..h]
            .iter()
            .map(|r| r.tail_rel_l1)
            .fold(0.0, f64::max),
        wall_s,
        threads: opts.threads,
        swrc_version: env!("CARGO_PKG_VERSION").into(),
    };
    Ok(KernelFile::new(
        FilmSpec::of(&opts.llg),
        calibration,
        m0,
        step,
    ))
}
