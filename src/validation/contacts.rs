//! The contacts check: a narrow-band packet driven at one contact of the paper's film,
//! measured at the others.

use super::film::*;
use crate::Result;
use crate::micromag::{Integrator, Llg, Mesh, Region, Solver, SpinTorqueSpec, VectorField};
use serde::Serialize;

/// One narrow-band drive of the propagation check: j(t) = jc g(t) cos(2 pi f0 (t - t0)),
/// a Gaussian envelope g of std `sigma` peaking at t0 = 3 sigma, f0 = f(k0).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Carrier {
    /// Carrier wavenumber k0 (rad/m): f0 is f(k0) of [`fvmsw_frequency`] at the cell size.
    pub k0: f64,
    /// Standard deviation of the envelope (s); the band is about 1 / (2 pi sigma) wide.
    pub sigma: f64,
    /// Simulated time of the run (s).
    pub duration: f64,
}

/// Set-up of the propagation check.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ContactsSetup {
    /// Cells per side of the square film.
    pub cells: usize,
    /// Cell size in x and y (m); the film is one 4 nm cell thick.
    pub cell: f64,
    /// Width of the absorbing edges (m), rising to alpha = 0.5.
    pub absorbing: f64,
    /// Source-detector distances (m), detectors on the x axis.
    pub distances: [f64; 2],
    /// Source x position relative to the film centre (m).
    pub source_x: f64,
    /// The main drive's carrier wavenumber (rad/m), envelope std (s) and simulated time
    /// (s), as in [`Carrier`].
    pub k0: f64,
    /// Envelope standard deviation of the main drive, s.
    pub sigma: f64,
    /// Simulated time of the main drive's run, s.
    pub duration: f64,
    /// A second drive at larger k (a separate run from the same relaxed state): with two
    /// carriers the measured velocities are extrapolated linearly to k = 0.
    pub second: Option<Carrier>,
    /// Relaxation at alpha = 1 before the drives (s).
    pub relax: f64,
    /// RK4 step (s) and sampling interval (s, a multiple of dt).
    pub dt: f64,
    /// Sampling interval of the detectors, s (a multiple of `dt`).
    pub sample: f64,
    /// Threads of the solver (the figures do not depend on it).
    pub threads: usize,
}

impl Default for ContactsSetup {
    /// A 2.56 um film of 10 nm cells, not the paper's 1 um of 5 nm cells: the packets at
    /// k0 = 0.005 and 0.01 nm^-1 have wavelengths of 1.3 and 0.63 um and need room and
    /// wide absorbers (the 5-point exchange symbol at 10 nm cells differs from the
    /// continuum by < 0.1% there).
    fn default() -> Self {
        ContactsSetup {
            cells: 256,
            cell: 10e-9,
            absorbing: 600e-9,
            distances: [150e-9, 250e-9],
            source_x: -125e-9,
            k0: 0.005e9,
            sigma: 1.0e-9,
            duration: 6.5e-9,
            second: Some(Carrier {
                k0: 0.01e9,
                sigma: 0.7e-9,
                duration: 4.5e-9,
            }),
            relax: 0.5e-9,
            dt: 2e-12,
            sample: 10e-12,
            threads: std::thread::available_parallelism().map_or(1, |n| n.get().min(2)),
        }
    }
}

impl ContactsSetup {
    /// The main drive.
    pub fn carrier(&self) -> Carrier {
        Carrier {
            k0: self.k0,
            sigma: self.sigma,
            duration: self.duration,
        }
    }
}

/// Figures of one drive of the propagation check.
#[derive(Debug, Clone, Serialize)]
pub struct PacketFigures {
    /// The drive.
    pub carrier: Carrier,
    /// Carrier frequency f0 = f(k0), GHz.
    pub carrier_ghz: f64,
    /// Carrier wavenumber k0, rad/nm.
    pub k0_per_nm: f64,
    /// Peak of the drive's envelope, t0 (s, since the end of the relaxation).
    pub pulse_centre_s: f64,
    /// Envelope-peak time at each detector minus t0.
    pub delays_s: [f64; 2],
    /// Envelope-peak times and envelope amplitudes.
    pub peak_s: [f64; 2],
    /// Envelope amplitude at its peak at each detector.
    pub peak_amplitude: [f64; 2],
    /// t2 - t1 from the cross-correlation of the two envelopes.
    pub delay_xcorr_s: f64,
    /// (R2 - R1) / (t2 - t1) from the envelope peaks, and from the cross-correlation.
    pub velocity_m_per_s: f64,
    /// (R2 - R1) / (t2 - t1) from the cross-correlation, m/s.
    pub velocity_xcorr_m_per_s: f64,
    /// Power-weighted mean frequency of each detector's band-limited signal, and the
    /// wavenumber with that frequency on the analytic dispersion.
    pub centroid_ghz: [f64; 2],
    /// Wavenumber with each detector's centroid frequency on the analytic dispersion, rad/nm.
    pub k_centroid_per_nm: [f64; 2],
    /// Analytic group velocity d omega / dk at the mean of the two centroid wavenumbers
    /// (the band that arrives: the 2D density of states weights the drive's band
    /// towards larger k) ...
    pub expected_vg_m_per_s: f64,
    /// ... and at the drive's k0.
    pub vg_k0_m_per_s: f64,
    /// (velocity - expected) / expected.
    pub rel_err: f64,
    /// Wall time of the drive's run, s.
    pub wall_s: f64,
    /// `[t, envelope det 1, envelope det 2]` (left out of the JSON).
    #[serde(skip)]
    pub trace: Vec<[f64; 3]>,
}

/// Figures of the propagation check. The top-level delays and velocities are the main
/// drive's; `packets` lists every drive.
#[derive(Debug, Clone, Serialize)]
pub struct ContactsCheck {
    /// The set-up the figures come from.
    pub setup: ContactsSetup,
    /// Peak |j| of the drives (= jc), A/m^2.
    pub current_density: f64,
    /// Source-detector distances, m.
    pub distances_m: [f64; 2],
    /// Main drive: carrier wavenumber k0, rad/nm.
    pub k0_per_nm: f64,
    /// Main drive: carrier frequency f0, GHz.
    pub carrier_ghz: f64,
    /// Main drive: envelope-peak time at each detector minus t0, s.
    pub delays_s: [f64; 2],
    /// Main drive: envelope-peak time at each detector, s.
    pub peak_s: [f64; 2],
    /// Main drive: envelope amplitude at its peak at each detector.
    pub peak_amplitude: [f64; 2],
    /// Main drive: (R2 - R1) / (t2 - t1) from the envelope peaks, m/s.
    pub velocity_m_per_s: f64,
    /// Main drive: (R2 - R1) / (t2 - t1) from the cross-correlation, m/s.
    pub velocity_xcorr_m_per_s: f64,
    /// Main drive: mean of the two detectors' centroid wavenumbers, rad/nm.
    pub k_centroid_per_nm: f64,
    /// Main drive: analytic group velocity at `k_centroid_per_nm`, m/s.
    pub expected_vg_m_per_s: f64,
    /// Main drive: analytic group velocity at k0, m/s.
    pub vg_k0_m_per_s: f64,
    /// Main drive: (velocity - expected) / expected.
    pub rel_err: f64,
    /// With two drives: the line through the two (centroid k, velocity) points at k = 0,
    /// and the same extrapolation of the analytic v_g at those k (its own bias).
    pub v0_extrapolated_m_per_s: Option<f64>,
    /// With two drives: the analytic v_g at the two centroid k, extrapolated the same way
    /// to k = 0, m/s.
    pub v0_extrapolated_theory_m_per_s: Option<f64>,
    /// gamma mu0 Ms d / 4, the k -> 0 limit.
    pub vg_theory_m_per_s: f64,
    /// The figures of every drive, the main one first.
    pub packets: Vec<PacketFigures>,
    /// Wall time of the whole check, s.
    pub wall_s: f64,
    /// The main drive's `[t, envelope det 1, envelope det 2]` (left out of the JSON).
    #[serde(skip)]
    pub trace: Vec<[f64; 3]>,
}

impl std::fmt::Display for ContactsCheck {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = &self.setup;
        writeln!(
            f,
            "contacts: {n} x {n} x 1 film of {cell:.0} nm cells ({side:.2} um, larger than the paper's for the long wavelengths), absorbing edges {abs:.0} nm, detectors at R = {r1:.0} and {r2:.0} nm from the source; RK4 dt = {dt} ps after {rel} ns relaxation at alpha = 1; {th} thread(s)",
            n = s.cells,
            cell = s.cell * 1e9,
            side = s.cells as f64 * s.cell * 1e6,
            abs = s.absorbing * 1e9,
            r1 = s.distances[0] * 1e9,
            r2 = s.distances[1] * 1e9,
            dt = s.dt * 1e12,
            rel = s.relax * 1e9,
            th = s.threads
        )?;
        writeln!(
            f,
            "  drive: j = jc g(t) cos(2 pi f0 (t - t0)), jc = {:.3e} A/m^2, Gaussian envelope g; probe: <m_x + i m_y> over the detector minus its relaxed value, demodulated at f0, low-passed (Gaussian, sigma/2); delay = envelope peak - t0",
            self.current_density
        )?;
        for p in &self.packets {
            writeln!(
                f,
                "  k0 = {:.4} nm^-1 (f0 = {:.3} GHz, sigma {:.0} ps, {:.1} ns run): delays {:.1} ps at {:.0} nm, {:.1} ps at {:.0} nm -> {:.0} m/s ({:.0} m/s by cross-correlation); arriving band at k = {:.4} nm^-1, v_g there {:.0} m/s (rel. error {:+.1}%), v_g(k0) = {:.0} m/s; {:.1} s",
                p.k0_per_nm,
                p.carrier_ghz,
                p.carrier.sigma * 1e12,
                p.carrier.duration * 1e9,
                p.delays_s[0] * 1e12,
                self.distances_m[0] * 1e9,
                p.delays_s[1] * 1e12,
                self.distances_m[1] * 1e9,
                p.velocity_m_per_s,
                p.velocity_xcorr_m_per_s,
                0.5 * (p.k_centroid_per_nm[0] + p.k_centroid_per_nm[1]),
                p.expected_vg_m_per_s,
                100.0 * p.rel_err,
                p.vg_k0_m_per_s,
                p.wall_s
            )?;
        }
        if let (Some(v), Some(t)) = (
            self.v0_extrapolated_m_per_s,
            self.v0_extrapolated_theory_m_per_s,
        ) {
            writeln!(
                f,
                "  linear extrapolation of the measured velocities to k = 0: {v:.0} m/s (the same extrapolation of the analytic v_g: {t:.0} m/s)"
            )?;
        }
        write!(
            f,
            "  v_g(k -> 0) = gamma mu0 Ms d / 4 = {:.0} m/s; wall {:.1} s",
            self.vg_theory_m_per_s, self.wall_s
        )
    }
}

type C64 = num_complex::Complex64;

/// Gaussian low-pass of a uniformly sampled signal (kernel std `width` samples, cut at
/// 4 std; samples outside the record count as zero).
fn gaussian_lowpass(x: &[C64], width: f64) -> Vec<C64> {
    let half = (4.0 * width).ceil() as isize;
    let kernel: Vec<f64> = (-half..=half)
        .map(|i| (-0.5 * (i as f64 / width).powi(2)).exp())
        .collect();
    let norm: f64 = kernel.iter().sum();
    let n = x.len() as isize;
    (0..n)
        .map(|i| {
            let mut acc = C64::new(0.0, 0.0);
            for (k, w) in kernel.iter().enumerate() {
                let j = i + k as isize - half;
                if (0..n).contains(&j) {
                    acc += x[j as usize] * *w;
                }
            }
            acc / norm
        })
        .collect()
}

/// Offset in [-1, 1] of the vertex of the parabola through `(-1, a), (0, b), (1, c)`.
pub(crate) fn parabola_vertex(a: f64, b: f64, c: f64) -> f64 {
    let den = a - 2.0 * b + c;
    if den.abs() > 0.0 {
        (0.5 * (a - c) / den).clamp(-1.0, 1.0)
    } else {
        0.0
    }
}

/// Index (fractional, parabola-refined) and value of the largest `v[i]` with `i` in
/// `range`; `None` when the maximum lies on the range's boundary (no peak inside).
fn interior_peak(v: &[f64], range: std::ops::Range<usize>) -> Option<(f64, f64)> {
    let (lo, hi) = (range.start.max(1), range.end.min(v.len() - 1));
    let best = (lo..hi).max_by(|&a, &b| v[a].total_cmp(&v[b]))?;
    if best == lo || best + 1 == hi {
        return None;
    }
    let s = parabola_vertex(v[best - 1], v[best], v[best + 1]);
    Some((best as f64 + s, v[best]))
}

/// The propagation check: delays of low-k spin-wave packets between two contacts on the
/// paper's film (m = e_z relaxed, 1.5 T, alpha = 5e-4, all field terms, Slonczewski STT
/// with p = e_x), RK4.
///
/// A step of the current excites every k up to ~1/a, and its first arrival is the fast
/// exchange-dominated front (v_g grows with k), not the small-k group velocity. So the
/// source is driven by narrow-band pulses ([`Carrier`]), one run per carrier from the
/// same relaxed state. Each detector's signal `<m_x + i m_y> - <m_x + i m_y>_relaxed`
/// (circular precession: one positive frequency) is demodulated at f0 and
/// Gaussian-low-passed, which also removes the quasi-static tilt that follows the
/// envelope without delay; the envelope peak gives the delay, the cross-correlation of
/// the two envelopes a second estimate of t2 - t1. The expected velocity is the analytic
/// group velocity at the band centroid of the signals.
///
/// # Errors
/// Construction or step failures; [`crate::Error::InvalidParameter`] naming `sample`
/// when it is not a multiple of `dt`, `k0` or `sigma` when not positive;
/// [`crate::Error::Numerical`] when an envelope has no peak inside the record; a thread
/// count outside 1 ..= 32.
pub fn contacts_check(setup: &ContactsSetup) -> Result<ContactsCheck> {
    let start = std::time::Instant::now();
    let s = *setup;
    let per_sample = (s.sample / s.dt).round() as usize;
    if per_sample == 0 || (per_sample as f64 * s.dt - s.sample).abs() > 1e-6 * s.sample {
        return Err(crate::Error::invalid(
            "sample",
            s.sample,
            "a positive multiple of dt",
        ));
    }
    let carriers: Vec<Carrier> = std::iter::once(s.carrier()).chain(s.second).collect();
    for c in &carriers {
        for (name, v) in [("k0", c.k0), ("sigma", c.sigma), ("duration", c.duration)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(crate::Error::invalid(name, v, "a finite value > 0"));
            }
        }
    }
    let mesh = Mesh::new(s.cells, s.cells, 1, s.cell, s.cell, FILM_D)?;
    let (field, params) = paper_film(&mesh, s.absorbing)?;
    let alpha = params.alpha().to_vec();
    let stt = SpinTorqueSpec::default().build(&mesh)?;
    let mut llg = Llg::new(field, params, Some(stt))?;
    llg.set_threads(s.threads)?;
    let source = Region::cylinder(&mesh, (s.source_x, 0.0), CONTACT_RADIUS)?;
    let det = [
        Region::cylinder(&mesh, (s.source_x + s.distances[0], 0.0), CONTACT_RADIUS)?,
        Region::cylinder(&mesh, (s.source_x + s.distances[1], 0.0), CONTACT_RADIUS)?,
    ];
    let m0 = VectorField::uniform(mesh.len(), [0.0, 0.0, 1.0]);
    let mut solver = Solver::new(llg, m0, Integrator::Rk4 { dt: s.dt })?;
    // Settle the edge tilts the demag field causes, so that only the drive excites waves.
    if s.relax > 0.0 {
        solver.llg_mut().params_mut().set_uniform_alpha(1.0)?;
        solver.relax(1e7, 20e-12, s.relax)?;
        solver.llg_mut().params_mut().set_alpha(&alpha)?;
    }
    let relaxed = solver.m().clone();
    let rest = [det[0].average(&relaxed), det[1].average(&relaxed)];
    let jc = contact_jc();
    let mut packets = Vec::with_capacity(carriers.len());
    for c in &carriers {
        let t_run = std::time::Instant::now();
        solver.set_m(&relaxed)?;
        solver.set_time(0.0);
        let f0 = fvmsw_frequency(c.k0, Some(s.cell));
        let w0 = 2.0 * std::f64::consts::PI * f0;
        let t0 = 3.0 * c.sigma;
        let drive = |t: f64| {
            let u = t - t0;
            jc * (-0.5 * (u / c.sigma).powi(2)).exp() * (w0 * u).cos()
        };
        let n = (c.duration / s.sample).round() as usize;
        // Baseband signals b_d(t) = psi_d(t) exp(-i w0 (t - t0)).
        let mut base = [Vec::with_capacity(n + 1), Vec::with_capacity(n + 1)];
        for b in &mut base {
            b.push(C64::new(0.0, 0.0));
        }
        let mut t = 0.0;
        for k in 1..=n {
            for _ in 0..per_sample {
                // Piecewise constant over the step, at the step's midpoint.
                let j = drive(t + 0.5 * s.dt);
                if let Some(jd) = solver.llg_mut().current_density_mut() {
                    source.fill(jd, j);
                }
                solver.advance(s.dt)?;
                t += s.dt;
            }
            let rot = C64::from_polar(1.0, -w0 * (k as f64 * s.sample - t0));
            for d in 0..2 {
                let m = det[d].average(solver.m());
                base[d].push(C64::new(m[0] - rest[d][0], m[1] - rest[d][1]) * rot);
            }
        }
        let mut p = packet_figures(&base, s, *c, f0, t0)?;
        p.wall_s = t_run.elapsed().as_secs_f64();
        packets.push(p);
    }
    let (v0, v0_theory) = match &packets[..] {
        [a, b, ..] => {
            let k = |p: &PacketFigures| 0.5 * (p.k_centroid_per_nm[0] + p.k_centroid_per_nm[1]);
            let at_zero = |va: f64, vb: f64| va - k(a) * (vb - va) / (k(b) - k(a));
            (
                Some(at_zero(a.velocity_m_per_s, b.velocity_m_per_s)),
                Some(at_zero(a.expected_vg_m_per_s, b.expected_vg_m_per_s)),
            )
        }
        _ => (None, None),
    };
    let p = &packets[0];
    Ok(ContactsCheck {
        setup: s,
        current_density: jc,
        distances_m: s.distances,
        k0_per_nm: p.k0_per_nm,
        carrier_ghz: p.carrier_ghz,
        delays_s: p.delays_s,
        peak_s: p.peak_s,
        peak_amplitude: p.peak_amplitude,
        velocity_m_per_s: p.velocity_m_per_s,
        velocity_xcorr_m_per_s: p.velocity_xcorr_m_per_s,
        k_centroid_per_nm: 0.5 * (p.k_centroid_per_nm[0] + p.k_centroid_per_nm[1]),
        expected_vg_m_per_s: p.expected_vg_m_per_s,
        vg_k0_m_per_s: p.vg_k0_m_per_s,
        rel_err: p.rel_err,
        v0_extrapolated_m_per_s: v0,
        v0_extrapolated_theory_m_per_s: v0_theory,
        vg_theory_m_per_s: fvmsw_vg0(),
        trace: p.trace.clone(),
        packets,
        wall_s: start.elapsed().as_secs_f64(),
    })
}

/// Envelopes, delays, velocities and band centroids of one drive from the detectors'
/// baseband signals `base` (sampled every `s.sample` from t = 0).
fn packet_figures(
    base: &[Vec<C64>; 2],
    s: ContactsSetup,
    c: Carrier,
    f0: f64,
    t0: f64,
) -> Result<PacketFigures> {
    let n = base[0].len() - 1;
    let width = 0.5 * c.sigma / s.sample;
    let env: Vec<Vec<C64>> = base.iter().map(|b| gaussian_lowpass(b, width)).collect();
    let mag: Vec<Vec<f64>> = env
        .iter()
        .map(|e| e.iter().map(|v| v.norm()).collect())
        .collect();
    // Peaks before the filter's edge zone at the end of the record.
    let search = 1..(n + 1).saturating_sub((2.0 * width).ceil() as usize);
    let mut delays = [f64::NAN; 2];
    let mut peaks = [f64::NAN; 2];
    let mut amps = [0.0; 2];
    let mut centroid = [f64::NAN; 2];
    for d in 0..2 {
        let (ip, a) = interior_peak(&mag[d], search.clone()).ok_or_else(|| {
            crate::Error::numerical(
                "contacts",
                format!(
                    "no envelope peak at R = {:e} m within {:e} s (k0 = {:e} rad/m): lengthen duration",
                    s.distances[d], c.duration, c.k0
                ),
            )
        })?;
        peaks[d] = ip * s.sample;
        amps[d] = a;
        delays[d] = peaks[d] - t0;
        // Mean frequency offset: Im(conj(e) de/dt) / |e|^2, power-weighted.
        let e = &env[d];
        let (mut num, mut den) = (0.0, 0.0);
        for k in 1..n {
            let de = (e[k + 1] - e[k - 1]) / (2.0 * s.sample);
            num += (e[k].conj() * de).im;
            den += e[k].norm_sqr();
        }
        centroid[d] = f0 + num / den / (2.0 * std::f64::consts::PI);
    }
    // Cross-correlation of the envelope magnitudes over lags 0 .. n/2.
    let xc: Vec<f64> = (0..=n / 2)
        .map(|lag| (0..=n - lag).map(|k| mag[0][k] * mag[1][k + lag]).sum())
        .collect();
    let delay_xcorr = interior_peak(&xc, 0..xc.len()).map_or(f64::NAN, |(l, _)| l * s.sample);
    let kc = centroid.map(|f| fvmsw_wavenumber(f, Some(s.cell)));
    let expected = fvmsw_group_velocity(0.5 * (kc[0] + kc[1]), Some(s.cell));
    let dr = s.distances[1] - s.distances[0];
    let velocity = dr / (delays[1] - delays[0]);
    Ok(PacketFigures {
        carrier: c,
        carrier_ghz: f0 * 1e-9,
        k0_per_nm: c.k0 * 1e-9,
        pulse_centre_s: t0,
        delays_s: delays,
        peak_s: peaks,
        peak_amplitude: amps,
        delay_xcorr_s: delay_xcorr,
        velocity_m_per_s: velocity,
        velocity_xcorr_m_per_s: dr / delay_xcorr,
        centroid_ghz: centroid.map(|f| f * 1e-9),
        k_centroid_per_nm: kc.map(|k| k * 1e-9),
        expected_vg_m_per_s: expected,
        vg_k0_m_per_s: fvmsw_group_velocity(c.k0, Some(s.cell)),
        rel_err: (velocity - expected) / expected,
        wall_s: 0.0,
        trace: (0..=n)
            .map(|k| [k as f64 * s.sample, mag[0][k], mag[1][k]])
            .collect(),
    })
}
