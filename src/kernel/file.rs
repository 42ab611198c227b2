//! The kernel file: one `llg` film's measured step responses and everything needed to know
//! which film, and how well (docs/KERNELS.md, "File format").
//!
//! An `.npz` archive (numpy: `z = np.load(path)`) with three members:
//! - `step`, float64 `[3][Np][Np][T]`: `step[c, i, j, k]` is component c (x, y, z) of the
//!   change of m at contact i, `(k + 1) * sample_dt` after a current step at contact j,
//!   per unit `jc` of step current (the linear step response S_ij(t); S_ij(0) = 0);
//! - `m0`, float64 `[3][Np]`: the relaxed m at each contact, before any current;
//! - `spec`, a 0-d string: JSON with `format`, `film` (the physics that must match a run),
//!   `calibration` (how it was measured: integrator, tolerance, sampling, amplitude,
//!   symmetry, linearity, settling and the tail cut) and `content_hash`, the SHA-256 of the
//!   bytes of `m0` then `step` (`hashlib.sha256(z["m0"].tobytes() + z["step"].tobytes())`).

use super::npz::{self, Array};
use crate::Result;
use crate::error::kernel::FileProblem;
use crate::micromag::Integrator;
use crate::micromag::device::LlgSpec;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::path::Path;

/// Format tag of the `spec` JSON.
pub const FORMAT: &str = "swrc-kernels/1";
/// Largest kernel file read, in bytes.
pub const MAX_KERNEL_FILE_BYTES: u64 = 512 << 20;

/// The physics of the film: what a run must match to use a kernel file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FilmSpec {
    /// Saturation magnetisation Ms, A/m.
    pub ms: f64,
    /// Exchange stiffness Aex, J/m.
    pub aex: f64,
    /// Gilbert damping alpha (dimensionless).
    pub alpha: f64,
    /// External field mu0 H0 along +z, T.
    pub mu0_h0: f64,
    /// Gyromagnetic ratio, rad/(s T).
    pub gamma: f64,
    /// Film thickness, m.
    pub thickness: f64,
    /// Spin polarisation P of the injected current.
    pub polarization: f64,
    /// Cells per side N (the film is N x N x 1).
    pub mesh: usize,
    /// Cell size in x and y, m.
    pub cell: f64,
    /// Width of the absorbing layer at each edge, m (0: none).
    pub absorbing_width: f64,
    /// Damping at the film edge.
    pub absorbing_alpha: f64,
    /// Number of contacts Np.
    pub np: usize,
    /// Radius R0 of the circle of contact centres, m.
    pub r0: f64,
    /// Contact radius, m.
    pub contact_radius: f64,
}

impl FilmSpec {
    /// The film of an llg spec.
    pub fn of(llg: &LlgSpec) -> Self {
        let m = &llg.material;
        FilmSpec {
            ms: m.ms,
            aex: m.aex,
            alpha: m.alpha,
            mu0_h0: m.mu0_h0,
            gamma: m.gamma,
            thickness: m.thickness,
            polarization: m.polarization,
            mesh: llg.mesh,
            cell: llg.cell,
            absorbing_width: llg.absorbing.width,
            absorbing_alpha: llg.absorbing.alpha_max,
            np: llg.ring.n_contacts,
            r0: llg.ring.r0,
            contact_radius: llg.ring.radius,
        }
    }

    /// Fields that differ from `run` (relative tolerance 1e-9), as `key: file X, run Y`.
    pub fn differences(&self, run: &FilmSpec) -> Vec<String> {
        let mut out = Vec::new();
        for (key, a, b) in [("mesh", self.mesh, run.mesh), ("np", self.np, run.np)] {
            if a != b {
                out.push(format!("{key}: file {a}, run {b}"));
            }
        }
        for (key, a, b) in [
            ("ms", self.ms, run.ms),
            ("aex", self.aex, run.aex),
            ("alpha", self.alpha, run.alpha),
            ("mu0_h0", self.mu0_h0, run.mu0_h0),
            ("gamma", self.gamma, run.gamma),
            ("thickness", self.thickness, run.thickness),
            ("polarization", self.polarization, run.polarization),
            ("cell", self.cell, run.cell),
            ("absorbing_width", self.absorbing_width, run.absorbing_width),
            ("absorbing_alpha", self.absorbing_alpha, run.absorbing_alpha),
            ("r0", self.r0, run.r0),
            ("contact_radius", self.contact_radius, run.contact_radius),
        ] {
            if (a - b).abs() > 1e-9 * a.abs().max(b.abs()) {
                out.push(format!("{key}: file {a:e}, run {b:e}"));
            }
        }
        out
    }
}

/// One linearity point: the step response at another amplitude, against the calibration's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinearityPoint {
    /// Step current in units of jc.
    pub amplitude_jc: f64,
    /// Source contact driven.
    pub source: usize,
    /// Duration of the compared step responses, s.
    pub window_s: f64,
    /// RMS over contacts, components x and y and samples of (S_a - S) / RMS(S), both per
    /// unit jc.
    pub rel_rms: f64,
}

/// A source obtained by symmetry, measured as well to check the mapping.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SymmetryCheck {
    /// The source contact measured.
    pub source: usize,
    /// The measured source whose response the symmetry maps onto `source`.
    pub mapped_from: usize,
    /// Duration of the compared responses, s.
    pub window_s: f64,
    /// RMS of (measured - mapped) / RMS(measured), m_x and m_y of every contact.
    pub rel_rms: f64,
}

/// How a file was measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// `rk45` or `rk4`, with the RK45 tolerance `max_err` or the RK4 step `dt`.
    pub integrator: String,
    /// RK45 error tolerance per step (`rk45` only).
    pub max_err: Option<f64>,
    /// RK4 time step, s (`rk4` only).
    pub dt: Option<f64>,
    /// Relaxation before the step: duration (s) at uniform damping `relax_alpha`.
    pub relax_time: f64,
    /// Uniform damping during the relaxation.
    pub relax_alpha: f64,
    /// Sampling interval of `step`, s.
    pub sample_dt: f64,
    /// Number of samples T per kernel.
    pub n_samples: usize,
    /// Step current in units of jc.
    pub amplitude_jc: f64,
    /// Operating point: the constant current per contact (units of jc) the film was
    /// settled under before the step; `m0` is that state. 0 (and absent in older files):
    /// the relaxed film.
    #[serde(default)]
    pub bias_jc: f64,
    /// The unit current density jc, A/m^2.
    pub jc: f64,
    /// Sources driven; the others follow from `symmetry`.
    pub sources_measured: Vec<usize>,
    /// `c2` (180-degree rotation about the film centre: contact j -> j + Np/2, the only
    /// exact symmetry with the fixed layer along x) or `none`.
    pub symmetry: String,
    /// A source obtained by symmetry and measured too, to check the mapping (none when
    /// `symmetry` is `none` or checks were off).
    pub symmetry_check: Option<SymmetryCheck>,
    /// The linearity check: step responses at other amplitudes (empty when checks were off).
    pub linearity: Vec<LinearityPoint>,
    /// Settling: a source stops when the L1 mass of its kernel over the last `window_s`
    /// falls below `settle` of its largest window, or at `max_duration_s`.
    pub settle: f64,
    /// Window of the settling test, s.
    pub window_s: f64,
    /// Longest simulated duration of one source, s.
    pub max_duration_s: f64,
    /// Simulated duration of each measured source, s.
    pub duration_s: Vec<f64>,
    /// Estimated L1 mass beyond the end, relative to the whole kernel (worst source;
    /// geometric extrapolation from the last two windows; infinite if not decaying).
    pub tail_rel_l1: f64,
    /// Wall time of the calibration, s.
    pub wall_s: f64,
    /// Worker threads the calibration ran on.
    pub threads: usize,
    /// Version of swrc that wrote the file.
    pub swrc_version: String,
}

/// A kernel file in memory.
#[derive(Debug, Clone, PartialEq)]
pub struct KernelFile {
    /// The film the kernels were measured on.
    pub film: FilmSpec,
    /// How they were measured.
    pub calibration: Calibration,
    /// `[3][Np]`.
    pub m0: Vec<f64>,
    /// `[3][Np][Np][T]`.
    pub step: Vec<f64>,
    /// `sha256:` and 64 hex digits.
    pub content_hash: String,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SpecJson {
    format: String,
    film: FilmSpec,
    calibration: Calibration,
    content_hash: String,
}

/// The integrator's description for the file: name, tolerance, step.
pub(crate) fn integrator_fields(i: &Integrator) -> (String, Option<f64>, Option<f64>) {
    match i {
        Integrator::Rk4 { dt } => ("rk4".into(), None, Some(*dt)),
        Integrator::Rk45(s) => ("rk45".into(), Some(s.max_err), None),
    }
}

/// SHA-256 of the bytes of `m0` then `step` (little-endian float64).
pub fn content_hash(m0: &[f64], step: &[f64]) -> String {
    let mut h = Sha256::new();
    for v in m0.iter().chain(step) {
        h.update(v.to_le_bytes());
    }
    let d = h.finalize();
    let hex: String = d.iter().map(|b| format!("{b:02x}")).collect();
    format!("sha256:{hex}")
}

impl KernelFile {
    /// Assembles a file and computes its hash.
    pub fn new(film: FilmSpec, calibration: Calibration, m0: Vec<f64>, step: Vec<f64>) -> Self {
        let content_hash = content_hash(&m0, &step);
        KernelFile {
            film,
            calibration,
            m0,
            step,
            content_hash,
        }
    }

    /// Number of contacts.
    pub fn np(&self) -> usize {
        self.film.np
    }

    /// Number of samples T.
    pub fn n_samples(&self) -> usize {
        self.calibration.n_samples
    }

    /// S^c_ij at sample k (time (k + 1) sample_dt), per unit jc.
    pub fn step_at(&self, c: usize, i: usize, j: usize, k: usize) -> f64 {
        let np = self.np();
        self.step[((c * np + i) * np + j) * self.n_samples() + k]
    }

    /// S^c_ij(t) at t = q sample_dt (q = 0: 0); constant after the last sample.
    pub fn step_at_time_index(&self, c: usize, i: usize, j: usize, q: usize) -> f64 {
        if q == 0 {
            0.0
        } else {
            self.step_at(c, i, j, (q - 1).min(self.n_samples() - 1))
        }
    }

    /// The bytes of the `.npz` archive.
    pub fn to_npz(&self) -> Vec<u8> {
        let np = self.np();
        let t = self.n_samples();
        let spec = SpecJson {
            format: FORMAT.into(),
            film: self.film.clone(),
            calibration: self.calibration.clone(),
            content_hash: self.content_hash.clone(),
        };
        let spec = Array::Str(serde_json::to_string_pretty(&spec).unwrap_or_default());
        let step = Array::F64 {
            shape: vec![3, np, np, t],
            data: self.step.clone(),
        };
        let m0 = Array::F64 {
            shape: vec![3, np],
            data: self.m0.clone(),
        };
        npz::write(&[("spec", &spec), ("m0", &m0), ("step", &step)])
    }

    /// Writes the file (to a temporary name first, then renamed: never half a file).
    ///
    /// # Errors
    /// [`crate::Error::Io`].
    pub fn save(&self, path: &Path) -> Result<()> {
        npz::write_file(path, &self.to_npz())
    }

    /// Reads and checks a kernel file: format, shapes, finiteness and the content hash.
    ///
    /// # Errors
    /// [`crate::Error::Io`] or [`crate::Error::Format`] when it cannot be read, else
    /// [`crate::Error::Kernel`] naming it and what is wrong.
    pub fn load(path: &Path) -> Result<Self> {
        let bytes = crate::input_file::read_bytes(path, "kernel file", MAX_KERNEL_FILE_BYTES)?;
        Self::from_npz(&bytes, &format!("kernel file {}", path.display()))
    }

    /// Parses the bytes of a kernel file; `what` names it in errors.
    ///
    /// # Errors
    /// [`crate::Error::Kernel`] naming `what` and what is wrong.
    pub fn from_npz(bytes: &[u8], what: &str) -> Result<Self> {
        let members = npz::read(bytes, what)?;
        let get = |member: &'static str| {
            members
                .iter()
                .find(|(n, _)| n == member)
                .map(|(_, a)| a)
                .ok_or_else(|| FileProblem::NoMember(member).of(what))
        };
        let Array::Str(spec) = get("spec")? else {
            let (member, expected) = ("spec.npy", "a string");
            return Err(FileProblem::WrongType { member, expected }.of(what));
        };
        let spec: SpecJson =
            serde_json::from_str(spec).map_err(|e| FileProblem::SpecJson(e).of(what))?;
        if spec.format != FORMAT {
            return Err(FileProblem::Format {
                found: spec.format,
                expected: FORMAT,
            }
            .of(what));
        }
        let np = spec.film.np;
        let t = spec.calibration.n_samples;
        let array = |member: &'static str, expected: Vec<usize>| -> Result<Vec<f64>> {
            let problem = match get(member)? {
                Array::F64 { shape, data } if *shape == expected => {
                    match data.iter().position(|v| !v.is_finite()) {
                        None => return Ok(data.clone()),
                        Some(index) => FileProblem::NonFinite { member, index },
                    }
                }
                Array::F64 { shape, .. } => FileProblem::Shape {
                    member,
                    shape: shape.clone(),
                    expected,
                    np,
                    t,
                },
                Array::Str(_) => FileProblem::WrongType {
                    member,
                    expected: "float64",
                },
            };
            Err(problem.of(what))
        };
        if np == 0 || t == 0 {
            return Err(FileProblem::Empty.of(what));
        }
        let m0 = array("m0", vec![3, np])?;
        let step = array("step", vec![3, np, np, t])?;
        let hash = content_hash(&m0, &step);
        if hash != spec.content_hash {
            let (computed, recorded) = (hash, spec.content_hash);
            return Err(FileProblem::Hash { computed, recorded }.of(what));
        }
        let dt = spec.calibration.sample_dt;
        if !(dt.is_finite() && dt > 0.0) {
            return Err(FileProblem::SampleDt(dt).of(what));
        }
        Ok(KernelFile {
            film: spec.film,
            calibration: spec.calibration,
            m0,
            step,
            content_hash: hash,
        })
    }
}
