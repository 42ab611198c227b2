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
//! padding rows are zero and skipped), then, one `kx` plane at a time so the data stays
//! in cache, complex FFTs along y (and z), the 3x3 product with the kernel, the inverse
//! transforms along z and y, and finally inverse real FFTs of only the `ny nz` rows
//! that hold cells. For a single layer (`nz = 1`) `N_xz = N_yz = 0` and there is no z
//! transform: the 2D fast path with 3 forward and 3 inverse 2D real FFTs, pruned of
//! the all-zero rows. All buffers live in a caller-owned [`DemagScratch`], so the
//! step loop never allocates.
//!
//! Cost (single thread, release build, measured on the project's 2-core machine):
//! 2.9 ms per field of the 200 x 200 x 1 film against 2.7 ms for the FFTs alone
//! ([`FftOnlyReference`]: 3 forward + 3 inverse unpruned 2D real FFTs of the 400 x 400
//! grid), a ratio of 1.09; 1.2 for a 64 x 64 x 8 mesh.
//!
//! [`demag_field_brute`] is the O(N^2) direct sum with the same tensor: the slow
//! reference the FFT path is checked against (mumax3's `conv_selftest`); they agree
//! to about 1e-15 relative.

use super::field::{EnergyKind, FieldTerm};
use super::mesh::{Mesh, VectorField};
use super::newell::{DemagTensor, SymTensor};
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
fn padded_len(n: usize) -> usize {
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

/// Scratch buffers of one demag evaluation, owned by the caller (one per solver or
/// thread) so that the evaluation never allocates. Make one with
/// [`DemagKernel::scratch`].
pub struct DemagScratch {
    /// Spectra of m_x, m_y, m_z (then of H), layout `[kx][kz][ky]`.
    spec: [Vec<Complex64>; 3],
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
                    z_transform(&mut spec, kx, pz, py, &mut line, &*p.fft_z, &mut scratch);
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

    /// Fresh scratch buffers for this kernel (the only allocation of an evaluation).
    pub fn scratch(&self) -> DemagScratch {
        let [px, py, pz] = self.padded;
        let n = self.kx_len * py * pz;
        let p = Plans {
            r2c: self.r2c.clone(),
            c2r: self.c2r.clone(),
            fft_y: self.fft_y.clone(),
            ifft_y: self.ifft_y.clone(),
            fft_z: self.fft_z.clone(),
            ifft_z: self.ifft_z.clone(),
        };
        DemagScratch {
            spec: std::array::from_fn(|_| vec![Complex64::default(); n]),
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
        let [_, py, pz] = self.padded;
        assert!(
            s.spec[0].len() == self.kx_len * py * pz && s.row.len() == self.padded[0],
            "demag: scratch belongs to another kernel"
        );
        for (c, mc) in m.components().into_iter().enumerate() {
            self.forward_rows(mc, &mut s.spec[c], &mut s.row, &mut s.rowc, &mut s.fft);
        }
        for kx in 0..self.kx_len {
            self.plane(kx, -ms, s);
        }
        for (c, hc) in h.components_mut().into_iter().enumerate() {
            self.inverse_rows(
                &s.spec[c],
                hc,
                &mut s.row,
                &mut s.rowc,
                &mut s.fft,
                accumulate,
            );
        }
    }

    /// Real FFTs along x of the data rows of one component, written transposed into
    /// `spec[(kx * pz + z) * py + y]`. Only rows `y < ny, z < nz` are written.
    fn forward_rows(
        &self,
        mc: &[f64],
        spec: &mut [Complex64],
        row: &mut [f64],
        rowc: &mut [Complex64],
        fft: &mut [Complex64],
    ) {
        let [nx, ny, nz] = self.mesh.counts();
        let [_, py, pz] = self.padded;
        for z in 0..nz {
            for y in 0..ny {
                let src = &mc[(z * ny + y) * nx..(z * ny + y + 1) * nx];
                row[..nx].copy_from_slice(src);
                row[nx..].fill(0.0);
                // Lengths are right by construction: the transform cannot fail.
                let _ = self.r2c.process_with_scratch(row, rowc, fft);
                let mut idx = z * py + y;
                for v in rowc.iter() {
                    spec[idx] = *v;
                    idx += pz * py;
                }
            }
        }
    }

    /// One `kx` plane of all three components: the y (and z) transforms of the rows'
    /// spectra, the kernel product scaled by `s = -Ms`, and the inverse y (and z)
    /// transforms, while the plane is in cache.
    fn plane(&self, kx: usize, s: f64, sc: &mut DemagScratch) {
        let [_, ny, nz] = self.mesh.counts();
        let [_, py, pz] = self.padded;
        let len = pz * py;
        let range = kx * len..(kx + 1) * len;
        let [sx, sy, sz] = &mut sc.spec;
        for spec in [&mut *sx, &mut *sy, &mut *sz] {
            let plane = &mut spec[range.clone()];
            for z in 0..nz {
                plane[z * py + ny..(z + 1) * py].fill(Complex64::default());
            }
            plane[nz * py..].fill(Complex64::default());
            self.fft_y
                .process_with_scratch(&mut plane[..nz * py], &mut sc.fft);
            if pz > 1 {
                z_transform(spec, kx, pz, py, &mut sc.line, &*self.fft_z, &mut sc.fft);
            }
        }
        let (hx, hy, hz) = (
            &mut sx[range.clone()],
            &mut sy[range.clone()],
            &mut sz[range.clone()],
        );
        let kxx = &self.kxx[range.clone()];
        let kyy = &self.kyy[range.clone()];
        let kzz = &self.kzz[range.clone()];
        let kxy = &self.kxy[range.clone()];
        if self.kxz.is_empty() {
            for i in 0..len {
                let (a, b) = (hx[i], hy[i]);
                hx[i] = (a * kxx[i] + b * kxy[i]) * s;
                hy[i] = (a * kxy[i] + b * kyy[i]) * s;
                hz[i] *= kzz[i] * s;
            }
        } else {
            let kxz = &self.kxz[range.clone()];
            let kyz = &self.kyz[range.clone()];
            for i in 0..len {
                let (a, b, c) = (hx[i], hy[i], hz[i]);
                hx[i] = (a * kxx[i] + b * kxy[i] + c * kxz[i]) * s;
                hy[i] = (a * kxy[i] + b * kyy[i] + c * kyz[i]) * s;
                hz[i] = (a * kxz[i] + b * kyz[i] + c * kzz[i]) * s;
            }
        }
        for spec in [&mut *sx, &mut *sy, &mut *sz] {
            if pz > 1 {
                z_transform(spec, kx, pz, py, &mut sc.line, &*self.ifft_z, &mut sc.fft);
            }
            let plane = &mut spec[range.clone()];
            // Only the lines z < nz are read back by the inverse row transforms.
            self.ifft_y
                .process_with_scratch(&mut plane[..nz * py], &mut sc.fft);
        }
    }

    /// Inverse real FFTs along x of the rows holding cells, written (or added) into `h`.
    fn inverse_rows(
        &self,
        spec: &[Complex64],
        hc: &mut [f64],
        row: &mut [f64],
        rowc: &mut [Complex64],
        fft: &mut [Complex64],
        accumulate: bool,
    ) {
        let [nx, ny, nz] = self.mesh.counts();
        let [_, py, pz] = self.padded;
        let last = rowc.len() - 1;
        for z in 0..nz {
            for y in 0..ny {
                let mut idx = z * py + y;
                for v in rowc.iter_mut() {
                    *v = spec[idx];
                    idx += pz * py;
                }
                // The field is real: the DC and Nyquist terms are real up to rounding.
                rowc[0].im = 0.0;
                rowc[last].im = 0.0;
                let _ = self.c2r.process_with_scratch(rowc, row, fft);
                let dst = &mut hc[(z * ny + y) * nx..(z * ny + y + 1) * nx];
                if accumulate {
                    dst.iter_mut().zip(&row[..nx]).for_each(|(d, v)| *d += v);
                } else {
                    dst.copy_from_slice(&row[..nx]);
                }
            }
        }
    }
}

/// In-place FFT along z of every y line of plane `kx` (stride `py`, gathered into
/// `line`).
fn z_transform(
    spec: &mut [Complex64],
    kx: usize,
    pz: usize,
    py: usize,
    line: &mut [Complex64],
    fft: &dyn Fft<f64>,
    scratch: &mut [Complex64],
) {
    let plane = &mut spec[kx * pz * py..(kx + 1) * pz * py];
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
    /// per thread, may share one kernel).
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
/// [`DemagKernel::add_field`] is compared with (`swrc bench llg`: `fft_only_s`).
pub struct FftOnlyReference {
    kernel: Arc<DemagKernel>,
    real: Vec<f64>,
    spec: Vec<Complex64>,
    fft: Vec<Complex64>,
}

impl FftOnlyReference {
    /// Buffers for the transforms of `kernel`'s padded grid.
    pub fn new(kernel: Arc<DemagKernel>) -> Self {
        let [px, py, pz] = kernel.padded;
        let fft = kernel.scratch().fft;
        FftOnlyReference {
            real: vec![0.0; px * py * pz],
            spec: vec![Complex64::default(); kernel.kx_len * py * pz],
            fft,
            kernel,
        }
    }

    /// Runs the 3 + 3 transforms once.
    pub fn run(&mut self) {
        let k = &*self.kernel;
        let [px, _, pz] = k.padded;
        let kl = k.kx_len;
        for _ in 0..3 {
            for (row, out) in self
                .real
                .chunks_exact_mut(px)
                .zip(self.spec.chunks_exact_mut(kl))
            {
                let _ = k.r2c.process_with_scratch(row, out, &mut self.fft);
            }
            k.fft_y.process_with_scratch(&mut self.spec, &mut self.fft);
            if pz > 1 {
                k.fft_z.process_with_scratch(&mut self.spec, &mut self.fft);
            }
        }
        for _ in 0..3 {
            if pz > 1 {
                k.ifft_z.process_with_scratch(&mut self.spec, &mut self.fft);
            }
            k.ifft_y.process_with_scratch(&mut self.spec, &mut self.fft);
            for (out, row) in self
                .real
                .chunks_exact_mut(px)
                .zip(self.spec.chunks_exact_mut(kl))
            {
                row[0].im = 0.0;
                row[kl - 1].im = 0.0;
                let _ = k.c2r.process_with_scratch(row, out, &mut self.fft);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::micromag::field::dot_sum;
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
        assert!(d.energy(&a, MS, mesh.cell_volume()) > 0.0);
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
    fn brute_force_rejects_a_wrong_length() {
        let mesh = Mesh::new(2, 2, 1, 1e-9, 1e-9, 1e-9).unwrap();
        let e = demag_field_brute(&mesh, &VectorField::zeros(3), MS).unwrap_err();
        assert!(e.to_string().contains("magnetisation"), "{e}");
    }
}
