//! The magnetostatic (demag) field, `H = -Ms sum_j N(r_i - r_j) m_j`, in A/m.
//!
//! `N` is the Newell tensor of [`super::newell`]: the exact cell-averaged field of
//! uniformly magnetised rectangular cells (asymptotic expansion beyond
//! [`super::newell::ASYMPTOTIC_RATIO`] cell diagonals, where the exact formula would
//! lose digits; see that module for the accuracy). Boundaries are open: the film is
//! surrounded by vacuum.
//!
//! # The FFT convolution
//! The sum is a convolution, evaluated by zero-padded real-to-complex FFTs (`realfft`
//! on `rustfft`) as mumax3 does. Each axis with `n > 1` cells is padded to the
//! smallest even 7-smooth length `>= 2n - 1` (which is `2n` for the paper's 200 cells:
//! 400), an axis with one cell is not padded (x is padded to 2, the shortest real
//! FFT). The kernel spectrum [`DemagKernel`] is computed once per mesh and shared by
//! `Arc` ([`DemagKernel::shared`] caches it process-wide); it is real, because the
//! diagonal components of `N` are even and the off-diagonal ones odd in two axes, so
//! it is stored as `f64` with the `1/(px py pz)` of the inverse transform folded in.
//!
//! One evaluation, per component: real FFTs of the `ny nz` data rows along x (the
//! padding rows are zero and skipped) into a row buffer, then, one `kx` plane at a time
//! so the data stays in cache, the plane gathered from the rows, complex FFTs along y
//! (and z), the 3x3 product with the kernel, the inverse transforms along z and y, and
//! finally inverse real FFTs of only the `ny nz` rows that hold cells. For a single
//! layer (`nz = 1`) `N_xz = N_yz = 0` and there is no z transform: the 2D fast path
//! with 3 forward and 3 inverse 2D real FFTs, pruned of the all-zero rows. All buffers
//! live in a caller-owned [`DemagScratch`], so the step loop never allocates.
//!
//! # Threads
//! A scratch made for several [`Threads`] ([`DemagKernel::scratch_with`]) splits each
//! of the three stages over them: the rows of the forward and of the inverse x
//! transforms, and the kx planes in between (each thread has its own row, line and FFT
//! buffers). Every value is computed by the same operations as on one thread, so the
//! field is bit-for-bit the same on any thread count.
//!
//! Cost (release build, on the project's shared 2-core machine; fastest of 200 runs, the
//! medians 10-50% higher with other load): 2.5-2.7 ms per field of the 200 x 200 x 1 film
//! on one thread against 2.4 ms for the FFTs alone ([`FftOnlyReference`]: 3 forward + 3
//! inverse unpruned 2D real FFTs of the 400 x 400 grid), 1.4-1.7 ms against 1.4-1.5 ms
//! on two threads: a ratio of 1.0-1.1 either way. `swrc bench llg` measures it.
//!
//! [`demag_field_brute`] is the O(N^2) direct sum with the same tensor: the slow
//! reference the FFT path is checked against (mumax3's `conv_selftest`); they agree
//! to about 1e-15 relative.

use super::mesh::{Mesh, VectorField};
use super::newell::{DemagTensor, SymTensor};
use super::parallel::{Threads, split1, split3};
use super::term::{EnergyKind, FieldTerm, energy_of_field};
use crate::{Error, Result};
use num_complex::Complex64;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use rustfft::{Fft, FftPlanner};
use std::sync::{Arc, Mutex, Weak};

/// Physics of the demag term: none (the geometry comes from the mesh, Ms from the
/// caller).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DemagSpec {}

impl DemagSpec {
    /// The term on `mesh`, with the kernel from the process-wide cache
    /// ([`DemagKernel::shared`]).
    ///
    /// # Errors
    /// As [`DemagKernel::new`].
    pub fn build(&self, mesh: &Mesh) -> Result<Demag> {
        Ok(Demag::new(DemagKernel::shared(mesh)?))
    }
}

/// The largest padded grid, in complex spectrum entries per component (2^28: 4 GB per
/// component), beyond which [`DemagKernel::new`] refuses the mesh.
const MAX_SPECTRUM: usize = 1 << 28;

/// The smallest even 7-smooth length `>= 2n - 1`, or 1 for `n = 1`.
pub(crate) fn padded_len(n: usize) -> usize {
    if n == 1 {
        return 1;
    }
    let smooth = |mut m: usize| {
        for p in [2, 3, 5, 7] {
            while m.is_multiple_of(p) {
                m /= p;
            }
        }
        m == 1
    };
    let mut m = 2 * n - 1 + 1; // even and >= 2n - 1
    while !smooth(m) {
        m += 2;
    }
    m
}

/// The Fourier-space demag kernel of one mesh, immutable and shareable across threads
/// and solvers by `Arc`.
pub struct DemagKernel {
    mesh: Mesh,
    /// Padded grid `[px, py, pz]`.
    padded: [usize; 3],
    /// Complex length of the x transform, `px / 2 + 1`.
    kx_len: usize,
    /// Real kernel spectra, layout `[kx][kz][ky]` (ky fastest), scaled by
    /// `1 / (px py pz)`. `kxz` and `kyz` are empty for a single layer.
    kxx: Vec<f64>,
    kyy: Vec<f64>,
    kzz: Vec<f64>,
    kxy: Vec<f64>,
    kxz: Vec<f64>,
    kyz: Vec<f64>,
    r2c: Arc<dyn RealToComplex<f64>>,
    c2r: Arc<dyn ComplexToReal<f64>>,
    fft_y: Arc<dyn Fft<f64>>,
    ifft_y: Arc<dyn Fft<f64>>,
    fft_z: Arc<dyn Fft<f64>>,
    ifft_z: Arc<dyn Fft<f64>>,
}

impl std::fmt::Debug for DemagKernel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DemagKernel")
            .field("mesh", &self.mesh)
            .field("padded", &self.padded)
            .finish_non_exhaustive()
    }
}

/// Scratch buffers of one demag evaluation, owned by the caller (one per solver) so that
/// the evaluation never allocates, and the threads it runs on. Make one with
/// [`DemagKernel::scratch`] or [`DemagKernel::scratch_with`].
pub struct DemagScratch {
    /// x transforms of the data rows of m_x, m_y, m_z, row-major `[z][y][kx]`.
    rows: [Vec<Complex64>; 3],
    /// Spectra of m_x, m_y, m_z (then of H), layout `[kx][kz][ky]`.
    spec: [Vec<Complex64>; 3],
    /// Per-thread buffers, one per thread of `threads`.
    work: Vec<Workspace>,
    threads: Threads,
}

impl DemagScratch {
    /// The threads an evaluation with this scratch runs on.
    pub fn threads(&self) -> &Threads {
        &self.threads
    }
}

/// The buffers of one thread.
struct Workspace {
    /// One real row of the padded grid (px).
    row: Vec<f64>,
    /// One complex row (px / 2 + 1).
    rowc: Vec<Complex64>,
    /// One z line (pz), for the strided z transforms.
    line: Vec<Complex64>,
    /// FFT scratch, long enough for every transform of the kernel.
    fft: Vec<Complex64>,
}

struct Plans {
    r2c: Arc<dyn RealToComplex<f64>>,
    c2r: Arc<dyn ComplexToReal<f64>>,
    fft_y: Arc<dyn Fft<f64>>,
    ifft_y: Arc<dyn Fft<f64>>,
    fft_z: Arc<dyn Fft<f64>>,
    ifft_z: Arc<dyn Fft<f64>>,
}

fn plans(padded: [usize; 3]) -> Plans {
    let mut rp = RealFftPlanner::<f64>::new();
    let mut cp = FftPlanner::<f64>::new();
    Plans {
        r2c: rp.plan_fft_forward(padded[0]),
        c2r: rp.plan_fft_inverse(padded[0]),
        fft_y: cp.plan_fft_forward(padded[1]),
        ifft_y: cp.plan_fft_inverse(padded[1]),
        fft_z: cp.plan_fft_forward(padded[2]),
        ifft_z: cp.plan_fft_inverse(padded[2]),
    }
}

fn scratch_len(p: &Plans) -> usize {
    [
        p.r2c.get_scratch_len(),
        p.c2r.get_scratch_len(),
        p.fft_y.get_inplace_scratch_len(),
        p.ifft_y.get_inplace_scratch_len(),
        p.fft_z.get_inplace_scratch_len(),
        p.ifft_z.get_inplace_scratch_len(),
    ]
    .into_iter()
    .max()
    .unwrap_or(0)
}

/// Process-wide cache of kernels by mesh; entries die with their last user.
static CACHE: Mutex<Vec<(Mesh, Weak<DemagKernel>)>> = Mutex::new(Vec::new());

impl DemagKernel {
    /// The kernel of `mesh`: the Newell tensor of every offset, wrapped onto the padded
    /// grid and transformed. For the paper's 200 x 200 x 1 film this takes about 60 ms
    /// (some 20 field evaluations); share it with [`DemagKernel::shared`].
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `mesh` when the padded grid is too large, and
    /// [`Error::Numerical`] if the tensor or its spectrum is not finite or not real
    /// (which would be a bug).
    pub fn new(mesh: &Mesh) -> Result<Arc<Self>> {
        let [nx, ny, nz] = mesh.counts();
        let padded = [padded_len(nx).max(2), padded_len(ny), padded_len(nz)];
        let [px, py, pz] = padded;
        let kx_len = px / 2 + 1;
        let spec_len = kx_len
            .checked_mul(py)
            .and_then(|v| v.checked_mul(pz))
            .filter(|&v| v <= MAX_SPECTRUM)
            .ok_or_else(|| {
                Error::invalid(
                    "mesh",
                    format!("{nx} x {ny} x {nz}"),
                    "a mesh whose zero-padded demag grid has at most 2^28 spectral entries",
                )
            })?;
        let tensor = DemagTensor::new(mesh)?;
        let p = plans(padded);
        let single = mesh.is_single_layer();
        let mut scratch = vec![Complex64::default(); scratch_len(&p)];
        let mut spec = vec![Complex64::default(); spec_len];
        let mut real = vec![0.0; px * py * pz];
        let scale = 1.0 / (px * py * pz) as f64;
        let comps: &[fn(&SymTensor) -> f64] = if single {
            &[|t| t.xx, |t| t.yy, |t| t.zz, |t| t.xy]
        } else {
            &[|t| t.xx, |t| t.yy, |t| t.zz, |t| t.xy, |t| t.xz, |t| t.yz]
        };
        let mut out = Vec::with_capacity(comps.len());
        let wrap = |o: i64, p: usize| o.rem_euclid(p as i64) as usize;
        for get in comps {
            real.fill(0.0);
            for oz in -(nz as i64 - 1)..nz as i64 {
                for oy in -(ny as i64 - 1)..ny as i64 {
                    let base = (wrap(oz, pz) * py + wrap(oy, py)) * px;
                    for ox in -(nx as i64 - 1)..nx as i64 {
                        real[base + wrap(ox, px)] = get(&tensor.at(ox, oy, oz));
                    }
                }
            }
            // Full 3D transform: every row, every line.
            let mut rowc = vec![Complex64::default(); kx_len];
            for z in 0..pz {
                for y in 0..py {
                    let row = &mut real[(z * py + y) * px..(z * py + y + 1) * px];
                    p.r2c
                        .process_with_scratch(row, &mut rowc, &mut scratch)
                        .map_err(|e| Error::numerical("demag kernel FFT", e))?;
                    for (kx, v) in rowc.iter().enumerate() {
                        spec[(kx * pz + z) * py + y] = *v;
                    }
                }
            }
            p.fft_y.process_with_scratch(&mut spec, &mut scratch);
            if pz > 1 {
                let mut line = vec![Complex64::default(); pz];
                for kx in 0..kx_len {
                    let plane = &mut spec[kx * pz * py..(kx + 1) * pz * py];
                    z_transform(plane, py, &mut line, &*p.fft_z, &mut scratch);
                }
            }
            let max_re = spec.iter().fold(0.0_f64, |m, v| m.max(v.re.abs()));
            let max_im = spec.iter().fold(0.0_f64, |m, v| m.max(v.im.abs()));
            if !(max_re.is_finite() && max_im <= 1e-9 * max_re) {
                return Err(Error::numerical(
                    "demag kernel",
                    format!("spectrum not real: max |re| {max_re:e}, max |im| {max_im:e}"),
                ));
            }
            out.push(spec.iter().map(|v| v.re * scale).collect::<Vec<f64>>());
        }
        let mut it = out.into_iter();
        let mut next = || it.next().unwrap_or_default();
        Ok(Arc::new(DemagKernel {
            mesh: *mesh,
            padded,
            kx_len,
            kxx: next(),
            kyy: next(),
            kzz: next(),
            kxy: next(),
            kxz: next(),
            kyz: next(),
            r2c: p.r2c,
            c2r: p.c2r,
            fft_y: p.fft_y,
            ifft_y: p.ifft_y,
            fft_z: p.fft_z,
            ifft_z: p.ifft_z,
        }))
    }

    /// The kernel of `mesh` from a process-wide cache: built on first use, shared while
    /// any user holds it (sweeps over parameters on one mesh compute it once).
    ///
    /// # Errors
    /// As [`DemagKernel::new`].
    pub fn shared(mesh: &Mesh) -> Result<Arc<Self>> {
        let mut cache = CACHE.lock().unwrap_or_else(|e| e.into_inner());
        cache.retain(|(_, w)| w.strong_count() > 0);
        if let Some(k) = cache
            .iter()
            .find(|(m, _)| m == mesh)
            .and_then(|(_, w)| w.upgrade())
        {
            return Ok(k);
        }
        // Built under the lock, so that parallel builders of one mesh wait for it.
        let k = Self::new(mesh)?;
        cache.push((*mesh, Arc::downgrade(&k)));
        Ok(k)
    }

    /// The mesh of the kernel.
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }

    /// The padded FFT grid `[px, py, pz]`.
    pub fn padded(&self) -> [usize; 3] {
        self.padded
    }

    /// Fresh scratch buffers for this kernel, for one thread (the only allocation of an
    /// evaluation).
    pub fn scratch(&self) -> DemagScratch {
        self.scratch_with(&Threads::single())
    }

    /// Fresh scratch buffers for evaluations on `threads`.
    pub fn scratch_with(&self, threads: &Threads) -> DemagScratch {
        let [_, ny, nz] = self.mesh.counts();
        let [_, py, pz] = self.padded;
        let n = self.kx_len * py * pz;
        DemagScratch {
            rows: std::array::from_fn(|_| vec![Complex64::default(); ny * nz * self.kx_len]),
            spec: std::array::from_fn(|_| vec![Complex64::default(); n]),
            work: (0..threads.count()).map(|_| self.workspace()).collect(),
            threads: threads.clone(),
        }
    }

    fn workspace(&self) -> Workspace {
        let [px, _, pz] = self.padded;
        let p = Plans {
            r2c: self.r2c.clone(),
            c2r: self.c2r.clone(),
            fft_y: self.fft_y.clone(),
            ifft_y: self.ifft_y.clone(),
            fft_z: self.fft_z.clone(),
            ifft_z: self.ifft_z.clone(),
        };
        Workspace {
            row: vec![0.0; px],
            rowc: vec![Complex64::default(); self.kx_len],
            line: vec![Complex64::default(); pz],
            fft: vec![Complex64::default(); scratch_len(&p)],
        }
    }

    /// Adds the demag field (A/m) of `m` with saturation magnetisation `ms` (A/m) into `h`.
    ///
    /// # Panics
    /// When `m` or `h` does not have one vector per cell, or `scratch` was made by a
    /// kernel of another padded size.
    pub fn add_field(&self, m: &VectorField, ms: f64, h: &mut VectorField, s: &mut DemagScratch) {
        self.evaluate(m, ms, h, s, true);
    }

    /// Writes the demag field (A/m) of `m` into `h`, overwriting it.
    ///
    /// # Panics
    /// As [`DemagKernel::add_field`].
    pub fn set_field(&self, m: &VectorField, ms: f64, h: &mut VectorField, s: &mut DemagScratch) {
        self.evaluate(m, ms, h, s, false);
    }

    /// Three parallel sections: the x transforms of the data rows (rows split over the
    /// threads), the kx planes (planes split), the inverse x transforms (rows split).
    fn evaluate(
        &self,
        m: &VectorField,
        ms: f64,
        h: &mut VectorField,
        s: &mut DemagScratch,
        accumulate: bool,
    ) {
        let n = self.mesh.len();
        assert_eq!(m.len(), n, "demag: m has the wrong length");
        assert_eq!(h.len(), n, "demag: h has the wrong length");
        let [nx, ny, nz] = self.mesh.counts();
        let [px, py, pz] = self.padded;
        let kl = self.kx_len;
        assert!(
            s.spec[0].len() == kl * py * pz
                && s.rows[0].len() == ny * nz * kl
                && s.work.len() == s.threads.count()
                && s.work[0].row.len() == px,
            "demag: scratch belongs to another kernel"
        );
        let DemagScratch {
            rows,
            spec,
            work,
            threads,
        } = s;
        let t = threads.count();
        let nrows = ny * nz;
        let mc = m.components();
        let [r0, r1, r2] = rows;
        let parts = split3([&mut r0[..], &mut r1[..], &mut r2[..]], kl, nrows, t);
        threads.for_each(parts.zip(work.iter_mut()), |((range, out), w)| {
            for (c, o) in out.into_iter().enumerate() {
                self.forward_rows(mc[c], range.clone(), o, w);
            }
        });
        let rows = &*rows;
        let [s0, s1, s2] = spec;
        let parts = split3([&mut s0[..], &mut s1[..], &mut s2[..]], pz * py, kl, t);
        threads.for_each(parts.zip(work.iter_mut()), |((range, planes), w)| {
            self.planes(range, -ms, rows, planes, w);
        });
        let spec = &*spec;
        let parts = split3(h.components_mut(), nx, nrows, t);
        threads.for_each(parts.zip(work.iter_mut()), |((range, out), w)| {
            for (c, o) in out.into_iter().enumerate() {
                self.inverse_rows(&spec[c], range.clone(), o, w, accumulate);
            }
        });
    }

    /// Real FFTs along x of the data rows `range` (row index `z ny + y`) of one
    /// component, into `out` (`kx_len` per row).
    fn forward_rows(
        &self,
        mc: &[f64],
        range: std::ops::Range<usize>,
        out: &mut [Complex64],
        w: &mut Workspace,
    ) {
        let nx = self.mesh.nx();
        let kl = self.kx_len;
        for (r, o) in range.zip(out.chunks_exact_mut(kl)) {
            w.row[..nx].copy_from_slice(&mc[r * nx..(r + 1) * nx]);
            w.row[nx..].fill(0.0);
            // Lengths are right by construction: the transform cannot fail.
            let _ = self.r2c.process_with_scratch(&mut w.row, o, &mut w.fft);
        }
    }

    /// The kx planes `range` of all three components (`planes`: their spectra): the
    /// rows' spectra gathered into each plane, the y (and z) transforms, the kernel
    /// product scaled by `s = -Ms`, and the inverse y (and z) transforms, while the plane
    /// is in cache.
    fn planes(
        &self,
        range: std::ops::Range<usize>,
        s: f64,
        rows: &[Vec<Complex64>; 3],
        planes: [&mut [Complex64]; 3],
        w: &mut Workspace,
    ) {
        let [_, ny, nz] = self.mesh.counts();
        let [_, py, pz] = self.padded;
        let kl = self.kx_len;
        let len = pz * py;
        let [sx, sy, sz] = planes;
        for (local, kx) in range.enumerate() {
            let here = local * len..(local + 1) * len;
            for (c, spec) in [&mut *sx, &mut *sy, &mut *sz].into_iter().enumerate() {
                let plane = &mut spec[here.clone()];
                let src = &rows[c];
                for z in 0..nz {
                    let line = &mut plane[z * py..(z + 1) * py];
                    for (y, v) in line[..ny].iter_mut().enumerate() {
                        *v = src[(z * ny + y) * kl + kx];
                    }
                    line[ny..].fill(Complex64::default());
                }
                plane[nz * py..].fill(Complex64::default());
                self.fft_y
                    .process_with_scratch(&mut plane[..nz * py], &mut w.fft);
                if pz > 1 {
                    z_transform(plane, py, &mut w.line, &*self.fft_z, &mut w.fft);
                }
            }
            let k = kx * len..(kx + 1) * len;
            let (hx, hy, hz) = (
                &mut sx[here.clone()],
                &mut sy[here.clone()],
                &mut sz[here.clone()],
            );
            let kxx = &self.kxx[k.clone()];
            let kyy = &self.kyy[k.clone()];
            let kzz = &self.kzz[k.clone()];
            let kxy = &self.kxy[k.clone()];
            if self.kxz.is_empty() {
                for i in 0..len {
                    let (a, b) = (hx[i], hy[i]);
                    hx[i] = (a * kxx[i] + b * kxy[i]) * s;
                    hy[i] = (a * kxy[i] + b * kyy[i]) * s;
                    hz[i] *= kzz[i] * s;
                }
            } else {
                let kxz = &self.kxz[k.clone()];
                let kyz = &self.kyz[k.clone()];
                for i in 0..len {
                    let (a, b, c) = (hx[i], hy[i], hz[i]);
                    hx[i] = (a * kxx[i] + b * kxy[i] + c * kxz[i]) * s;
                    hy[i] = (a * kxy[i] + b * kyy[i] + c * kyz[i]) * s;
                    hz[i] = (a * kxz[i] + b * kyz[i] + c * kzz[i]) * s;
                }
            }
            for spec in [&mut *sx, &mut *sy, &mut *sz] {
                let plane = &mut spec[here.clone()];
                if pz > 1 {
                    z_transform(plane, py, &mut w.line, &*self.ifft_z, &mut w.fft);
                }
                // Only the lines z < nz are read back by the inverse row transforms.
                self.ifft_y
                    .process_with_scratch(&mut plane[..nz * py], &mut w.fft);
            }
        }
    }

    /// Inverse real FFTs along x of the rows `range` (row index `z ny + y`), written (or
    /// added) into `out`, the rows' part of one field component.
    fn inverse_rows(
        &self,
        spec: &[Complex64],
        range: std::ops::Range<usize>,
        out: &mut [f64],
        w: &mut Workspace,
        accumulate: bool,
    ) {
        let [nx, ny, _] = self.mesh.counts();
        let [_, py, pz] = self.padded;
        let last = w.rowc.len() - 1;
        for (r, dst) in range.zip(out.chunks_exact_mut(nx)) {
            let (z, y) = (r / ny, r % ny);
            let mut idx = z * py + y;
            for v in w.rowc.iter_mut() {
                *v = spec[idx];
                idx += pz * py;
            }
            // The field is real: the DC and Nyquist terms are real up to rounding.
            w.rowc[0].im = 0.0;
            w.rowc[last].im = 0.0;
            let _ = self
                .c2r
                .process_with_scratch(&mut w.rowc, &mut w.row, &mut w.fft);
            if accumulate {
                dst.iter_mut().zip(&w.row[..nx]).for_each(|(d, v)| *d += v);
            } else {
                dst.copy_from_slice(&w.row[..nx]);
            }
        }
    }
}

/// In-place FFT along z of every y line of one kx plane (stride `py`, gathered into
/// `line`).
fn z_transform(
    plane: &mut [Complex64],
    py: usize,
    line: &mut [Complex64],
    fft: &dyn Fft<f64>,
    scratch: &mut [Complex64],
) {
    for y in 0..py {
        for (z, v) in line.iter_mut().enumerate() {
            *v = plane[z * py + y];
        }
        fft.process_with_scratch(line, scratch);
        for (z, v) in line.iter().enumerate() {
            plane[z * py + y] = *v;
        }
    }
}

/// The demag term: a shared kernel and its own scratch.
pub struct Demag {
    kernel: Arc<DemagKernel>,
    scratch: DemagScratch,
}

impl Demag {
    /// The term evaluating `kernel`, with fresh scratch buffers (several terms, e.g. one
    /// per solver, may share one kernel).
    pub fn new(kernel: Arc<DemagKernel>) -> Self {
        let scratch = kernel.scratch();
        Demag { kernel, scratch }
    }

    /// The kernel (shareable).
    pub fn kernel(&self) -> &Arc<DemagKernel> {
        &self.kernel
    }
}

impl FieldTerm for Demag {
    fn name(&self) -> &'static str {
        "demag"
    }

    fn energy_kind(&self) -> EnergyKind {
        EnergyKind::SelfInteraction
    }

    fn add_field(&mut self, m: &VectorField, ms: f64, h: &mut VectorField) {
        self.kernel.add_field(m, ms, h, &mut self.scratch);
    }

    fn set_field(&mut self, m: &VectorField, ms: f64, h: &mut VectorField) {
        self.kernel.set_field(m, ms, h, &mut self.scratch);
    }

    /// Evaluates the field with fresh scratch buffers (the evaluation's one allocation).
    fn shared_energy(&self, m: &VectorField, ms: f64, cell_volume: f64) -> Option<f64> {
        let mut h = VectorField::zeros(m.len());
        self.kernel
            .set_field(m, ms, &mut h, &mut self.kernel.scratch());
        Some(energy_of_field(self.energy_kind(), m, &h, ms, cell_volume))
    }

    fn set_threads(&mut self, threads: &Threads) {
        if self.scratch.threads != *threads || self.scratch.work.len() != threads.count() {
            self.scratch = self.kernel.scratch_with(threads);
        } else {
            self.scratch.threads = threads.clone();
        }
    }
}

/// The demag field (A/m) by the direct O(N^2) sum `H_i = -Ms sum_j N(r_i - r_j) m_j`
/// with the same tensor as the FFT path: the reference it is checked against. Slow
/// (use meshes of up to a few thousand cells).
///
/// # Errors
/// [`Error::Shape`] when `m` does not have one vector per cell; as
/// [`DemagTensor::new`].
pub fn demag_field_brute(mesh: &Mesh, m: &VectorField, ms: f64) -> Result<VectorField> {
    if m.len() != mesh.len() {
        return Err(Error::shape("magnetisation", mesh.len(), m.len()));
    }
    let tensor = DemagTensor::new(mesh)?;
    let mut h = VectorField::for_mesh(mesh);
    for i in 0..mesh.len() {
        let (ix, iy, iz) = mesh.coords(i);
        let mut acc = [0.0; 3];
        for j in 0..mesh.len() {
            let (jx, jy, jz) = mesh.coords(j);
            let t = tensor.at(
                ix as i64 - jx as i64,
                iy as i64 - jy as i64,
                iz as i64 - jz as i64,
            );
            let v = t.apply(m.get(j));
            for c in 0..3 {
                acc[c] += v[c];
            }
        }
        h.set(i, acc.map(|v| -ms * v));
    }
    Ok(h)
}

/// The FFTs alone of one demag evaluation without pruning, transposes or products:
/// 3 forward and 3 inverse real-to-complex transforms of the full padded grid, with
/// the column transforms on contiguous data. The baseline the cost of
/// [`DemagKernel::add_field`] is compared with (`swrc bench llg`: `fft_only_s`). With
/// several threads, the rows and the columns are split over them as in the evaluation.
pub struct FftOnlyReference {
    kernel: Arc<DemagKernel>,
    real: Vec<f64>,
    spec: Vec<Complex64>,
    /// FFT scratch per thread.
    fft: Vec<Vec<Complex64>>,
    threads: Threads,
}

impl FftOnlyReference {
    /// Buffers for the transforms of `kernel`'s padded grid, on one thread.
    pub fn new(kernel: Arc<DemagKernel>) -> Self {
        Self::with_threads(kernel, &Threads::single())
    }

    /// Buffers for the transforms of `kernel`'s padded grid, on `threads`.
    pub fn with_threads(kernel: Arc<DemagKernel>, threads: &Threads) -> Self {
        let [px, py, pz] = kernel.padded;
        FftOnlyReference {
            real: vec![0.0; px * py * pz],
            spec: vec![Complex64::default(); kernel.kx_len * py * pz],
            fft: (0..threads.count())
                .map(|_| kernel.workspace().fft)
                .collect(),
            threads: threads.clone(),
            kernel,
        }
    }

    /// Runs the 3 + 3 transforms once.
    pub fn run(&mut self) {
        let k = &*self.kernel;
        let [px, py, pz] = k.padded;
        let kl = k.kx_len;
        let t = self.threads.count();
        let rows = py * pz;
        // Rows: r2c; columns: blocks of whole (ky, kz) planes, so that both the y and the
        // z transforms see contiguous lines of their length.
        let threads = &self.threads;
        let parts = split1(&mut self.real, px, rows, t)
            .zip(split1(&mut self.spec, kl, rows, t))
            .zip(self.fft.iter_mut());
        threads.for_each(parts, |(((_, real), (_, spec)), f)| {
            for _ in 0..3 {
                for (row, out) in real.chunks_exact_mut(px).zip(spec.chunks_exact_mut(kl)) {
                    let _ = k.r2c.process_with_scratch(row, out, f);
                }
            }
        });
        let parts = split1(&mut self.spec, py * pz, kl, t).zip(self.fft.iter_mut());
        threads.for_each(parts, |((_, spec), f)| {
            for _ in 0..3 {
                k.fft_y.process_with_scratch(spec, f);
                if pz > 1 {
                    k.fft_z.process_with_scratch(spec, f);
                }
            }
        });
        let parts = split1(&mut self.spec, py * pz, kl, t).zip(self.fft.iter_mut());
        threads.for_each(parts, |((_, spec), f)| {
            for _ in 0..3 {
                if pz > 1 {
                    k.ifft_z.process_with_scratch(spec, f);
                }
                k.ifft_y.process_with_scratch(spec, f);
            }
        });
        let parts = split1(&mut self.real, px, rows, t)
            .zip(split1(&mut self.spec, kl, rows, t))
            .zip(self.fft.iter_mut());
        threads.for_each(parts, |(((_, real), (_, spec)), f)| {
            for _ in 0..3 {
                for (out, row) in real.chunks_exact_mut(px).zip(spec.chunks_exact_mut(kl)) {
                    row[0].im = 0.0;
                    row[kl - 1].im = 0.0;
                    let _ = k.c2r.process_with_scratch(row, out, f);
                }
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::micromag::term::dot_sum;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const MS: f64 = 1e6;

    fn random_m(n: usize, seed: u64) -> VectorField {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut m = VectorField::from_fn(n, |_| {
            [
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            ]
        });
        m.normalise().unwrap();
        m
    }

    fn fft_field(mesh: &Mesh, m: &VectorField) -> VectorField {
        let mut d = DemagSpec {}.build(mesh).unwrap();
        let mut h = VectorField::uniform(mesh.len(), [1.0, 2.0, 3.0]);
        d.set_field(m, MS, &mut h);
        h
    }

    #[test]
    fn padded_lengths_are_even_smooth_and_long_enough() {
        assert_eq!(padded_len(1), 1);
        assert_eq!(padded_len(200), 400);
        assert_eq!(padded_len(16), 32);
        assert_eq!(padded_len(11), 24);
        assert_eq!(padded_len(97), 196);
        for n in 2..300 {
            let p = padded_len(n);
            assert!(
                p >= 2 * n - 1 && p.is_multiple_of(2) && p <= 2 * n + 2 * n / 4,
                "{n} -> {p}"
            );
        }
    }

    #[test]
    fn fft_equals_brute_force_on_a_random_film() {
        let mesh = Mesh::new(16, 16, 1, 5e-9, 5e-9, 4e-9).unwrap();
        let m = random_m(mesh.len(), 1);
        let fast = fft_field(&mesh, &m);
        let slow = demag_field_brute(&mesh, &m, MS).unwrap();
        let rel = fast.max_rel_diff(&slow);
        assert!(rel < 1e-10, "fft vs brute {rel:e}");
        assert!(slow.max_norm() > 0.1 * MS);
    }

    #[test]
    fn fft_equals_brute_force_in_3d_and_on_odd_shapes() {
        for (n, d) in [
            ([6, 5, 3], [5e-9, 4e-9, 3e-9]),
            ([1, 7, 4], [2e-9, 3e-9, 4e-9]),
            ([9, 1, 1], [3e-9, 3e-9, 3e-9]),
            ([1, 1, 1], [3e-9, 2e-9, 1e-9]),
            ([13, 11, 1], [5e-9, 5e-9, 4e-9]),
        ] {
            let mesh = Mesh::new(n[0], n[1], n[2], d[0], d[1], d[2]).unwrap();
            let m = random_m(mesh.len(), 2);
            let fast = fft_field(&mesh, &m);
            let slow = demag_field_brute(&mesh, &m, MS).unwrap();
            let rel = fast.max_rel_diff(&slow);
            assert!(rel < 1e-10, "{n:?}: fft vs brute {rel:e}");
        }
    }

    #[test]
    fn add_field_adds_and_set_field_overwrites() {
        let mesh = Mesh::new(8, 6, 2, 5e-9, 5e-9, 4e-9).unwrap();
        let m = random_m(mesh.len(), 3);
        let k = DemagKernel::shared(&mesh).unwrap();
        let mut s = k.scratch();
        let mut h1 = VectorField::for_mesh(&mesh);
        k.set_field(&m, MS, &mut h1, &mut s);
        let mut h2 = VectorField::uniform(mesh.len(), [5.0, -3.0, 1.0]);
        k.add_field(&m, MS, &mut h2, &mut s);
        // Repeated evaluations with the same scratch give the same field.
        let mut h3 = VectorField::for_mesh(&mesh);
        k.set_field(&m, MS, &mut h3, &mut s);
        assert_eq!(h1, h3);
        for i in 0..mesh.len() {
            assert!((h2.x[i] - 5.0 - h1.x[i]).abs() < 1e-9);
            assert!((h2.y[i] + 3.0 - h1.y[i]).abs() < 1e-9);
            assert!((h2.z[i] - 1.0 - h1.z[i]).abs() < 1e-9);
        }
        // The cache hands out the same kernel.
        assert!(Arc::ptr_eq(&k, &DemagKernel::shared(&mesh).unwrap()));
    }

    #[test]
    fn demag_operator_is_symmetric_and_its_energy_positive() {
        let mesh = Mesh::new(10, 7, 3, 5e-9, 4e-9, 3e-9).unwrap();
        let (a, b) = (random_m(mesh.len(), 4), random_m(mesh.len(), 5));
        let (ha, hb) = (fft_field(&mesh, &a), fft_field(&mesh, &b));
        let (ab, ba) = (dot_sum(&a, &hb), dot_sum(&b, &ha));
        assert!(
            (ab - ba).abs() < 1e-12 * ab.abs().max(ba.abs()),
            "{ab} vs {ba}"
        );
        let mut d = DemagSpec {}.build(&mesh).unwrap();
        let e = d.energy(&a, MS, mesh.cell_volume());
        assert!(e > 0.0);
        assert_eq!(d.shared_energy(&a, MS, mesh.cell_volume()), Some(e));
    }

    #[test]
    fn uniform_thin_film_along_its_normal_has_the_energy_mu0_ms2_v_over_2() {
        // 320 x 320 x 1 nm: N_zz = 1 - O(t / L ln(L / t)), about 0.99 here.
        let mesh = Mesh::new(64, 64, 1, 5e-9, 5e-9, 1e-9).unwrap();
        let m = VectorField::uniform(mesh.len(), [0.0, 0.0, 1.0]);
        let d = DemagSpec {}.build(&mesh).unwrap();
        let volume = mesh.len() as f64 * mesh.cell_volume();
        let infinite_film = 0.5 * crate::physics::MU0 * MS * MS * volume;
        let ratio = d.shared_energy(&m, MS, mesh.cell_volume()).unwrap() / infinite_film;
        assert!(
            (0.97..1.0).contains(&ratio),
            "E / (mu0 Ms^2 V / 2) = {ratio}"
        );
    }

    #[test]
    fn uniform_cube_of_cells_averages_to_minus_m_over_three() {
        for n in [4, 20] {
            let mesh = Mesh::new(n, n, n, 2e-9, 2e-9, 2e-9).unwrap();
            for dir in [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.48, 0.6, 0.64]] {
                let m = VectorField::uniform(mesh.len(), dir);
                let h = fft_field(&mesh, &m).average();
                for c in 0..3 {
                    let expect = -MS * dir[c] / 3.0;
                    assert!(
                        (h[c] - expect).abs() < 1e-9 * MS,
                        "n = {n}, m = {dir:?}: <H>/Ms = {:?}",
                        h.map(|v| v / MS)
                    );
                }
            }
        }
    }

    #[test]
    fn thin_film_out_of_plane_sees_minus_ms() {
        let mesh = Mesh::new(200, 200, 1, 5e-9, 5e-9, 4e-9).unwrap();
        let m = VectorField::uniform(mesh.len(), [0.0, 0.0, 1.0]);
        let h = fft_field(&mesh, &m);
        let centre = h.get(mesh.index(100, 100, 0));
        let hz = centre[2] / MS;
        assert!((hz + 1.0).abs() < 0.01, "centre Hz/Ms = {hz}");
        assert!(centre[0].abs() < 1e-9 * MS && centre[1].abs() < 1e-9 * MS);
        // Film average of Nzz rises towards 1 with the lateral size.
        let mut last = 0.0;
        for n in [25, 50, 100, 200] {
            let mesh = Mesh::new(n, n, 1, 5e-9, 5e-9, 4e-9).unwrap();
            let m = VectorField::uniform(mesh.len(), [0.0, 0.0, 1.0]);
            let nzz = -fft_field(&mesh, &m).average()[2] / MS;
            assert!(nzz > last && nzz < 1.0, "n = {n}: <Nzz> = {nzz}");
            last = nzz;
        }
        assert!(last > 0.97, "<Nzz> of the 1 um film = {last}");
    }

    #[test]
    fn threads_give_the_same_field_bit_for_bit() {
        for (n, d) in [
            ([13, 11, 1], [5e-9, 5e-9, 4e-9]),
            ([6, 5, 3], [5e-9, 4e-9, 3e-9]),
            ([1, 7, 4], [2e-9, 3e-9, 4e-9]),
        ] {
            let mesh = Mesh::new(n[0], n[1], n[2], d[0], d[1], d[2]).unwrap();
            let m = random_m(mesh.len(), 6);
            let k = DemagKernel::new(&mesh).unwrap();
            let mut one = VectorField::for_mesh(&mesh);
            k.set_field(&m, MS, &mut one, &mut k.scratch());
            for t in [2, 3, 8] {
                let threads = Threads::new(t).unwrap();
                let mut s = k.scratch_with(&threads);
                let mut h = VectorField::uniform(mesh.len(), [1.0, 2.0, 3.0]);
                k.set_field(&m, MS, &mut h, &mut s);
                assert_eq!(h, one, "{n:?} on {t} threads");
                k.add_field(&m, MS, &mut h, &mut s);
                let mut twice = one.clone();
                twice.add_scaled(1.0, &one);
                assert_eq!(h, twice, "{n:?} on {t} threads");
            }
            // The FFT-only baseline runs on several threads too.
            FftOnlyReference::with_threads(k.clone(), &Threads::new(2).unwrap()).run();
        }
    }

    #[test]
    fn brute_force_rejects_a_wrong_length() {
        let mesh = Mesh::new(2, 2, 1, 1e-9, 1e-9, 1e-9).unwrap();
        let e = demag_field_brute(&mesh, &VectorField::zeros(3), MS).unwrap_err();
        assert!(e.to_string().contains("magnetisation"), "{e}");
    }
}
