//! `swrc physics ...`: the micromagnetic solver's validation cases (DESIGN §2), each a
//! function returning its figures, printed by the CLI and checked by tests at small size.

use crate::Result;
use crate::micromag::{
    AbsorbingEdges, DemagKernel, DemagSpec, EffectiveField, FieldTerm, Integrator, Llg, Mesh,
    ParamsSpec, Region, Solver, SpinTorqueSpec, Threads, VectorField, cell_tensor,
    demag_field_brute,
};
use crate::physics::{GAMMA_LL, MU0};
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
/// (3 forward + 3 inverse real transforms of the padded grid, on as many threads), and of
/// the whole effective field (Zeeman + exchange + demag); medians (and minima) of `runs`.
#[derive(Debug, Clone, Serialize)]
pub struct DemagTiming {
    pub cells: usize,
    pub field_eval_s: f64,
    pub fft_only_s: f64,
    pub ratio: f64,
    pub effective_field_eval_s: f64,
    /// Fastest of the runs (least disturbed by other load on the machine).
    pub field_eval_min_s: f64,
    pub fft_only_min_s: f64,
    pub threads: usize,
}

/// Wall time of one call of `f`.
fn time_once(f: &mut dyn FnMut()) -> f64 {
    let t0 = std::time::Instant::now();
    f();
    t0.elapsed().as_secs_f64()
}

/// Median and minimum of `t`.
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
                c.t[0].push(a);
                c.t[1].push(b);
                c.t[2].push(e);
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

/// The OOMMF reference trace of standard problem 4, field 1 (2.5 nm cells, rkf54), embedded
/// at compile time from `tests/data/sp4/`: rows `[t (s), <mx>, <my>, <mz>]`.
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
                .map(|s| s.parse::<f64>())
                .collect::<std::result::Result<_, _>>()
                .map_err(|e| crate::Error::numerical("sp4 reference", e))?;
            if v.len() < 4 {
                return Err(crate::Error::numerical(
                    "sp4 reference",
                    format!("short row: {l}"),
                ));
            }
            Ok([v[0], v[1], v[2], v[3]])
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
    pub rms_my: f64,
    pub rms_mz: f64,
    /// Largest |difference| per component.
    pub max_diff: [f64; 3],
    /// First + to - zero crossing of `<mx>`, ours and the reference's, in ns.
    pub crossing_ns: f64,
    pub ref_crossing_ns: f64,
    /// The relaxed s-state `<m>`.
    pub s_state: [f64; 3],
    /// `<m>` at 1 ns.
    pub m_final: [f64; 3],
    /// Cell size in m (square cells in x and y, 3 nm thick).
    pub cell_m: f64,
    pub steps: u64,
    pub rejected: u64,
    pub wall_s: f64,
    /// `[t (s), <mx>, <my>, <mz>]` at the reference's times (left out of the JSON).
    #[serde(skip)]
    pub trace: Vec<[f64; 4]>,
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
        trace,
    })
}

/// The paper's film constants (DESIGN §2).
pub const FILM_MS: f64 = 1e6;
pub const FILM_AEX: f64 = 23.5e-12;
pub const FILM_ALPHA: f64 = 5e-4;
pub const FILM_B0: f64 = 1.5;
pub const FILM_D: f64 = 4e-9;
/// Contact radius a and the critical current density jc = 2e-4 A / (pi a^2).
pub const CONTACT_RADIUS: f64 = 20e-9;
pub fn contact_jc() -> f64 {
    2e-4 / (std::f64::consts::PI * CONTACT_RADIUS * CONTACT_RADIUS)
}

/// Small-k group velocity of forward-volume waves, gamma mu0 Ms d / 4 (m/s).
pub fn fvmsw_vg0() -> f64 {
    GAMMA_LL * MU0 * FILM_MS * FILM_D / 4.0
}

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
    pub sigma: f64,
    pub duration: f64,
    /// A second drive at larger k (a separate run from the same relaxed state): with two
    /// carriers the measured velocities are extrapolated linearly to k = 0.
    pub second: Option<Carrier>,
    /// Relaxation at alpha = 1 before the drives (s).
    pub relax: f64,
    /// RK4 step (s) and sampling interval (s, a multiple of dt).
    pub dt: f64,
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
    pub carrier: Carrier,
    pub carrier_ghz: f64,
    pub k0_per_nm: f64,
    /// Peak of the drive's envelope, t0 (s, since the end of the relaxation).
    pub pulse_centre_s: f64,
    /// Envelope-peak time at each detector minus t0.
    pub delays_s: [f64; 2],
    /// Envelope-peak times and envelope amplitudes.
    pub peak_s: [f64; 2],
    pub peak_amplitude: [f64; 2],
    /// t2 - t1 from the cross-correlation of the two envelopes.
    pub delay_xcorr_s: f64,
    /// (R2 - R1) / (t2 - t1) from the envelope peaks, and from the cross-correlation.
    pub velocity_m_per_s: f64,
    pub velocity_xcorr_m_per_s: f64,
    /// Power-weighted mean frequency of each detector's band-limited signal, and the
    /// wavenumber with that frequency on the analytic dispersion.
    pub centroid_ghz: [f64; 2],
    pub k_centroid_per_nm: [f64; 2],
    /// Analytic group velocity d omega / dk at the mean of the two centroid wavenumbers
    /// (the band that arrives: the 2D density of states weights the drive's band
    /// towards larger k) ...
    pub expected_vg_m_per_s: f64,
    /// ... and at the drive's k0.
    pub vg_k0_m_per_s: f64,
    /// (velocity - expected) / expected.
    pub rel_err: f64,
    pub wall_s: f64,
    /// `[t, envelope det 1, envelope det 2]` (left out of the JSON).
    #[serde(skip)]
    pub trace: Vec<[f64; 3]>,
}

/// Figures of the propagation check. The top-level delays and velocities are the main
/// drive's; `packets` lists every drive.
#[derive(Debug, Clone, Serialize)]
pub struct ContactsCheck {
    pub setup: ContactsSetup,
    /// Peak |j| of the drives (= jc), A/m^2.
    pub current_density: f64,
    pub distances_m: [f64; 2],
    pub k0_per_nm: f64,
    pub carrier_ghz: f64,
    pub delays_s: [f64; 2],
    pub peak_s: [f64; 2],
    pub peak_amplitude: [f64; 2],
    pub velocity_m_per_s: f64,
    pub velocity_xcorr_m_per_s: f64,
    pub k_centroid_per_nm: f64,
    pub expected_vg_m_per_s: f64,
    pub vg_k0_m_per_s: f64,
    pub rel_err: f64,
    /// With two drives: the line through the two (centroid k, velocity) points at k = 0,
    /// and the same extrapolation of the analytic v_g at those k (its own bias).
    pub v0_extrapolated_m_per_s: Option<f64>,
    pub v0_extrapolated_theory_m_per_s: Option<f64>,
    /// gamma mu0 Ms d / 4, the k -> 0 limit.
    pub vg_theory_m_per_s: f64,
    pub packets: Vec<PacketFigures>,
    pub wall_s: f64,
    /// The main drive's velocity from the envelope peaks and from the cross-correlation
    /// (aliases, left out of the JSON).
    #[serde(skip)]
    pub speed_m_per_s: f64,
    #[serde(skip)]
    pub speed_peaks_m_per_s: f64,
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

/// Field terms and per-cell parameters of the paper's film on `mesh`, with absorbing
/// edges of `absorbing` m rising to alpha 0.5.
fn paper_film(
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
fn parabola_vertex(a: f64, b: f64, c: f64) -> f64 {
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
        speed_m_per_s: p.velocity_m_per_s,
        speed_peaks_m_per_s: p.velocity_xcorr_m_per_s,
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

/// Set-up of the dispersion check.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct DispersionSetup {
    /// Cells along x (propagation) and y (width).
    pub nx: usize,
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
    pub dt: f64,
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
    pub k_per_nm: f64,
    pub f_ghz: f64,
    pub f_theory_ghz: f64,
    pub rel_err: f64,
}

/// Figures of the dispersion check.
#[derive(Debug, Clone, Serialize)]
pub struct DispersionCheck {
    pub setup: DispersionSetup,
    pub points: Vec<DispersionPoint>,
    /// max |f - f_theory| / f_theory over k <= 0.05 nm^-1 (f_theory with the FD exchange
    /// symbol at the run's cell size).
    pub max_rel_err: f64,
    /// Linear coefficient (times 2 pi) of a quadratic fit f = f0 + a k + b k^2 to the
    /// measured points with k in [k_fit_min, k_fit_max], in m/s ...
    pub vg_m_per_s: f64,
    /// ... and the same fit applied to the analytic curve at the same k, and v_g(0).
    pub vg_fit_of_theory_m_per_s: f64,
    pub vg_theory_m_per_s: f64,
    pub k_fit_per_nm: [f64; 2],
    /// Uniform-mode (k -> 0 extrapolated) frequency of the fit, GHz.
    pub f0_fit_ghz: f64,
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
        let den = ym - 2.0 * y0 + yp;
        let shift = if den.abs() > 0.0 {
            0.5 * (ym - yp) / den
        } else {
            0.0
        };
        let f = (best as f64 + shift.clamp(-1.0, 1.0)) * df;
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

/// Timing of the full device: the paper's 200 x 200 x 1 film with all field terms,
/// absorbing edges and Slonczewski STT at 8 contacts (radius a, circle R0 = 250 nm).
#[derive(Debug, Clone, Serialize)]
pub struct StepTiming {
    /// Median wall time of one torque evaluation (effective field + LL + STT).
    pub torque_eval_s: f64,
    /// Median (and minimum) wall time of one RK4 step (4 torque evaluations), dt = 0.5 ps,
    /// all contacts at jc.
    pub rk4_step_s: f64,
    pub rk4_step_min_s: f64,
    /// 0.5 ps / rk4_step_s, in simulated ns per wall second.
    pub sim_ns_per_wall_s_rk4: f64,
    /// RK45 at the default tolerance, random current pattern j = 2 jc U B per contact and
    /// theta slot (U ~ Uniform(0, 0.5), B in {0, 1}), theta = 0.2 ns; timed over the slots
    /// after the first (controller warm-up).
    pub sim_ns_per_wall_s_rk45: f64,
    pub rk45_timed_ns: f64,
    pub rk45_steps_per_ns: f64,
    pub rk45_rejected: u64,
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
