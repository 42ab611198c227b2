//! The response-function device: m_i(t) = sum_j int G_ij(t - s) sigma_j(s) ds (DESIGN §4),
//! with sigma_j = J_j / j0 piecewise constant over each theta slot, so that at the end of
//! slot n, m_i = sum_j sum_l K_ij\[l\] sigma_j[n - l] with the exact slot integrals K.
//!
//! The contacts sit on a ring, so K_ij depends only on (j - i) mod Np: the coupling is
//! circulant and a DFT over the contact index diagonalises it. Each spatial mode q is then
//! one scalar convolution with K~_q\[l\] = sum_d K_d\[l\] e^{2 pi i d q / Np}, run by
//! [`PartitionedConvolution`] at a per-slot cost independent of the elapsed history.
//!
//! Truncation: the history is cut after the last slot whose |K| exceeds `rel_cutoff`
//! (default 1e-9) of the largest slot integral; [`ResponseDevice::tail_rel_l1`] estimates
//! the dropped L1 mass of the kernels (~4e-7 at the defaults, L ~ 1000 slots), which bounds the relative
//! error of every output.
//!
//! m_z follows from the second-order relation m_z = 1 - (m_x^2 + m_y^2) / 2.

use super::convolution::PartitionedConvolution;
use super::kernels::{KernelKind, PairKernel, SlotKernels, slot_kernels};
use crate::device::{ContactStates, Device, validate_segment};
use crate::geometry::ContactRing;
use crate::physics::Material;
use crate::{Error, Result};
use num_complex::Complex64 as C64;
use std::f64::consts::PI;

/// Everything that defines a response-function device, in SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct ResponseSpec {
    /// Film and drive.
    pub material: Material,
    /// Contacts.
    pub ring: ContactRing,
    /// Slot duration theta in s.
    pub theta: f64,
    /// Response function.
    pub kernel: KernelKind,
    /// Fig. 4c variant: G_ij = 0 for i != j.
    pub isolated: bool,
    /// History cut-off on |K| relative to its largest slot integral.
    pub rel_cutoff: f64,
    /// Upper bound on the history length in slots.
    pub max_history_slots: usize,
}

impl ResponseSpec {
    /// The paper's defaults with the given ring and slot duration.
    pub fn new(ring: ContactRing, theta: f64, kernel: KernelKind) -> Self {
        ResponseSpec {
            material: Material::default(),
            ring,
            theta,
            kernel,
            isolated: false,
            rel_cutoff: 1e-9,
            max_history_slots: 1 << 16,
        }
    }

    /// Checks every field.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the first bad field.
    pub fn validate(&self) -> Result<()> {
        self.material.validate()?;
        crate::device::validate_theta(self.theta)?;
        if let KernelKind::Gaussian { speed, width } = self.kernel {
            if !(speed.is_finite() && speed > 0.0) {
                return Err(Error::invalid("speed", speed, "a finite speed > 0 m/s"));
            }
            if !(width.is_finite() && width > 0.0) {
                return Err(Error::invalid("width", width, "a finite width > 0 s"));
            }
        }
        // The farthest wave front must arrive inside the history the device keeps.
        let far = self.ring.distance_by_offset(self.ring.n_contacts / 2);
        let cap_s = self.max_history_slots as f64 * self.theta;
        let (reach, field, value) = match self.kernel {
            KernelKind::Gaussian { speed, width } => (far / speed + 8.0 * width, "speed", speed),
            KernelKind::Dipole => (far / self.material.group_velocity(), "r0", self.ring.r0),
            KernelKind::Exchange => (0.0, "r0", self.ring.r0),
        };
        if reach > cap_s {
            return Err(Error::invalid(
                field,
                value,
                &format!(
                    "a kernel whose farthest front ({reach:e} s) arrives within the kept history \
                     ({} slots x theta = {cap_s:e} s)",
                    self.max_history_slots
                ),
            ));
        }
        if !(self.rel_cutoff > 0.0 && self.rel_cutoff < 1.0) {
            return Err(Error::invalid(
                "rel_cutoff",
                self.rel_cutoff,
                "0 < rel_cutoff < 1",
            ));
        }
        if self.max_history_slots == 0 || self.max_history_slots > 1 << 22 {
            return Err(Error::invalid(
                "max_history_slots",
                self.max_history_slots,
                "1 ..= 4194304 slots",
            ));
        }
        Ok(())
    }

    /// The slot integrals of each distance class (reduced units).
    ///
    /// # Errors
    /// Invalid spec or quadrature failure.
    pub fn slot_kernels(&self) -> Result<SlotKernels> {
        self.validate()?;
        let m = &self.material;
        let l0 = m.exchange_length();
        let tau0 = m.tau0();
        let (distances, _) = self.ring.distance_classes();
        let used: Vec<f64> = if self.isolated { vec![0.0] } else { distances };
        let classes: Vec<PairKernel> = used
            .iter()
            .map(|&r| {
                let (centre, width) = match self.kernel {
                    KernelKind::Gaussian { speed, width } => (r / speed / tau0, width / tau0),
                    _ => (0.0, 1.0),
                };
                PairKernel::new(
                    self.kernel,
                    m.reduced_field(),
                    m.alpha,
                    self.ring.radius / l0,
                    r / l0,
                    m.thickness / l0,
                    centre,
                    width,
                )
            })
            .collect();
        slot_kernels(
            &classes,
            used,
            self.theta / tau0,
            self.rel_cutoff,
            self.max_history_slots,
        )
    }
}

/// The response-function backend of [`Device`].
pub struct ResponseDevice {
    spec: ResponseSpec,
    np: usize,
    /// 1 / j0: reduced drive per A/m^2.
    sigma_per_current: f64,
    /// w[a * np + b] = e^{2 pi i a b / np}.
    twiddle: Vec<C64>,
    /// conj_re/_im[j * np + q]: conj(w[j * np + q]) (the forward transform, q inside).
    conj_re: Vec<f64>,
    conj_im: Vec<f64>,
    /// back_re/_im[q * np + i]: w[i * np + q] (the inverse transform, i inside).
    back_re: Vec<f64>,
    back_im: Vec<f64>,
    conv: PartitionedConvolution,
    /// Time-domain kernel of each spatial mode (for the batch path).
    mode_kernels: Vec<Vec<C64>>,
    /// Spectra of `mode_kernels` at the last batch FFT size.
    batch_spectra: Option<(usize, Vec<Vec<C64>>)>,
    history_slots: usize,
    tail_rel_l1: f64,
    capped: bool,
    slots: u64,
    modes_in: Vec<C64>,
    modes_out: Vec<C64>,
    /// Whether a long segment from rest may take the batch FFT path.
    fast_paths: bool,
}

impl ResponseDevice {
    /// Builds the device: computes the slot integrals and their spectra once.
    ///
    /// # Errors
    /// Invalid spec or quadrature failure.
    pub fn new(spec: ResponseSpec) -> Result<Self> {
        let kernels = spec.slot_kernels()?;
        let np = spec.ring.n_contacts;
        let (_, class_of_offset) = spec.ring.distance_classes();
        let twiddle: Vec<C64> = (0..np * np)
            .map(|k| {
                C64::from_polar(
                    1.0,
                    2.0 * PI * ((k / np) * (k % np) % np) as f64 / np as f64,
                )
            })
            .collect();
        // K~_q = sum_d K_{class(d)} w^{d q}; modes q and np - q share a kernel.
        let len = kernels.len();
        let n_unique = np / 2 + 1;
        let mode_kernels: Vec<Vec<C64>> = (0..n_unique)
            .map(|q| {
                (0..len)
                    .map(|l| {
                        if spec.isolated {
                            kernels.taps[0][l]
                        } else {
                            (0..np)
                                .map(|d| kernels.taps[class_of_offset[d]][l] * twiddle[d * np + q])
                                .sum()
                        }
                    })
                    .collect()
            })
            .collect();
        let kernel_of = (0..np).map(|q| q.min(np - q)).collect();
        let conv = PartitionedConvolution::growing(&mode_kernels, kernel_of, 32);
        let conj_re = twiddle.iter().map(|w| w.conj().re).collect();
        let conj_im = twiddle.iter().map(|w| w.conj().im).collect();
        let back = |q_i: usize| twiddle[(q_i % np) * np + q_i / np];
        let back_re = (0..np * np).map(|k| back(k).re).collect();
        let back_im = (0..np * np).map(|k| back(k).im).collect();
        Ok(ResponseDevice {
            conj_re,
            conj_im,
            back_re,
            back_im,
            mode_kernels,
            batch_spectra: None,
            sigma_per_current: 1.0 / spec.material.current_unit(),
            np,
            twiddle,
            conv,
            history_slots: len,
            tail_rel_l1: kernels.tail_rel_l1,
            capped: kernels.capped,
            slots: 0,
            modes_in: vec![C64::new(0.0, 0.0); np],
            modes_out: vec![C64::new(0.0, 0.0); np],
            fast_paths: true,
            spec,
        })
    }

    /// The spec the device was built from.
    pub fn spec(&self) -> &ResponseSpec {
        &self.spec
    }

    /// History length L in slots.
    pub fn history_slots(&self) -> usize {
        self.history_slots
    }

    /// Estimated relative L1 mass of the kernel tail dropped by the truncation.
    pub fn tail_rel_l1(&self) -> f64 {
        self.tail_rel_l1
    }

    /// Whether the history hit `max_history_slots` before the cut-off.
    pub fn history_capped(&self) -> bool {
        self.capped
    }
}

/// Smallest n >= `min` whose only prime factors are 2, 3 and 5 (fast mixed-radix FFTs,
/// up to ~1.5x less work than the next power of two).
fn smooth_size(min: usize) -> usize {
    let mut n = min.max(1);
    loop {
        let mut m = n;
        for p in [2, 3, 5] {
            while m.is_multiple_of(p) {
                m /= p;
            }
        }
        if m == 1 {
            return n;
        }
        n += 1;
    }
}

/// Segments at least this long, fed to a device at rest, take the batch FFT path.
const BATCH_MIN_SLOTS: usize = 4096;

impl ResponseDevice {
    /// Spatial modes x~_q of every slot: modes[q][s].
    fn modes_of(&self, currents: &[f64], n_slots: usize) -> Vec<Vec<C64>> {
        let np = self.np;
        let mut modes = vec![vec![C64::new(0.0, 0.0); n_slots]; np];
        for s in 0..n_slots {
            let row = &currents[s * np..(s + 1) * np];
            for (q, mode) in modes.iter_mut().enumerate() {
                let mut acc = C64::new(0.0, 0.0);
                for (j, &cur) in row.iter().enumerate() {
                    acc += self.twiddle[j * np + q].conj() * (cur * self.sigma_per_current);
                }
                mode[s] = acc;
            }
        }
        modes
    }

    /// Open-loop segment from rest: one long FFT convolution per spatial mode, then the
    /// streaming state is rebuilt by replaying the last L + B slots (the kernel has no taps
    /// beyond L, so older inputs cannot reach future outputs). Equal to streaming up to
    /// round-off; ~6x faster for long series.
    fn process_batch(&mut self, currents: &[f64], n_slots: usize, out: &mut ContactStates) {
        let np = self.np;
        let mut modes = self.modes_of(currents, n_slots);
        let size = smooth_size(n_slots + self.history_slots);
        let mut planner = rustfft::FftPlanner::new();
        let fft = planner.plan_fft_forward(size);
        let ifft = planner.plan_fft_inverse(size);
        let mut scratch = vec![
            C64::new(0.0, 0.0);
            fft.get_inplace_scratch_len()
                .max(ifft.get_inplace_scratch_len())
        ];
        if self.batch_spectra.as_ref().map(|(n, _)| *n) != Some(size) {
            let spectra = self
                .mode_kernels
                .iter()
                .map(|k| {
                    let mut buf = vec![C64::new(0.0, 0.0); size];
                    for (b, v) in buf.iter_mut().zip(k) {
                        *b = v / size as f64;
                    }
                    fft.process_with_scratch(&mut buf, &mut scratch);
                    buf
                })
                .collect();
            self.batch_spectra = Some((size, spectra));
        }
        let Some((_, spectra)) = &self.batch_spectra else {
            return;
        };
        let mut buf = vec![C64::new(0.0, 0.0); size];
        let mut outs = vec![vec![C64::new(0.0, 0.0); n_slots]; np];
        for q in 0..np {
            buf[..n_slots].copy_from_slice(&modes[q]);
            buf[n_slots..].fill(C64::new(0.0, 0.0));
            fft.process_with_scratch(&mut buf, &mut scratch);
            for (b, k) in buf.iter_mut().zip(&spectra[q.min(np - q)]) {
                *b *= k;
            }
            ifft.process_with_scratch(&mut buf, &mut scratch);
            outs[q].copy_from_slice(&buf[..n_slots]);
        }
        let inv_np = 1.0 / np as f64;
        for s in 0..n_slots {
            for i in 0..np {
                let mut m = C64::new(0.0, 0.0);
                for (q, o) in outs.iter().enumerate() {
                    m += self.twiddle[i * np + q] * o[s];
                }
                m *= inv_np;
                let k = s * np + i;
                out.mx[k] = m.re;
                out.my[k] = m.im;
                out.mz[k] = 1.0 - 0.5 * m.norm_sqr();
            }
        }
        self.conv.reset();
        let replay = (self.history_slots + 64).min(n_slots);
        let mut x = vec![C64::new(0.0, 0.0); np];
        for s in n_slots - replay..n_slots {
            for q in 0..np {
                x[q] = modes[q][s];
            }
            self.conv.push(&x, &mut self.modes_out);
        }
        modes.clear();
    }
}

impl ResponseDevice {
    /// [`Self::stream`] compiled for AVX: the same operations in the same order (no fused
    /// multiply-add), so the same bits, on wider registers.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    fn stream_avx(&mut self, currents: &[f64], n_slots: usize, out: &mut ContactStates) {
        self.stream(currents, n_slots, out);
    }

    /// Streams `n_slots` slots: [`Self::stream_fixed`] for the usual ring sizes, whose
    /// transforms the compiler lays out in registers, else [`Self::stream_any`].
    #[inline(always)]
    fn stream(&mut self, currents: &[f64], n_slots: usize, out: &mut ContactStates) {
        match self.np {
            4 => self.stream_fixed::<4>(currents, n_slots, out),
            8 => self.stream_fixed::<8>(currents, n_slots, out),
            16 => self.stream_fixed::<16>(currents, n_slots, out),
            _ => self.stream_any(currents, n_slots, out),
        }
    }

    /// [`Self::stream_any`] for `np == N`: the same operations in the same order, on
    /// arrays of a size known here, so the same bits.
    #[inline(always)]
    fn stream_fixed<const N: usize>(
        &mut self,
        currents: &[f64],
        n_slots: usize,
        out: &mut ContactStates,
    ) {
        let inv_np = 1.0 / N as f64;
        let mut conj_re = [[0.0; N]; N];
        let mut conj_im = [[0.0; N]; N];
        let mut back_re = [[0.0; N]; N];
        let mut back_im = [[0.0; N]; N];
        for a in 0..N {
            for b in 0..N {
                conj_re[a][b] = self.conj_re[a * N + b];
                conj_im[a][b] = self.conj_im[a * N + b];
                back_re[a][b] = self.back_re[a * N + b];
                back_im[a][b] = self.back_im[a * N + b];
            }
        }
        let slots = currents.chunks_exact(N).take(n_slots);
        let outs = out
            .mx
            .chunks_exact_mut(N)
            .zip(out.my.chunks_exact_mut(N))
            .zip(out.mz.chunks_exact_mut(N));
        let mut modes_in = [C64::new(0.0, 0.0); N];
        let mut modes_out = [C64::new(0.0, 0.0); N];
        for (row, ((mx, my), mz)) in slots.zip(outs) {
            let (mut in_re, mut in_im) = ([0.0; N], [0.0; N]);
            for j in 0..N {
                let x = row[j] * self.sigma_per_current;
                for q in 0..N {
                    in_re[q] += conj_re[j][q] * x;
                    in_im[q] += conj_im[j][q] * x;
                }
            }
            for q in 0..N {
                modes_in[q] = C64::new(in_re[q], in_im[q]);
            }
            self.conv.push(&modes_in, &mut modes_out);
            let (mut m_re, mut m_im) = ([0.0; N], [0.0; N]);
            for q in 0..N {
                let y = modes_out[q];
                for i in 0..N {
                    m_re[i] += back_re[q][i] * y.re - back_im[q][i] * y.im;
                    m_im[i] += back_re[q][i] * y.im + back_im[q][i] * y.re;
                }
            }
            for i in 0..N {
                let (re, im) = (m_re[i] * inv_np, m_im[i] * inv_np);
                mx[i] = re;
                my[i] = im;
                mz[i] = 1.0 - 0.5 * (re * re + im * im);
            }
        }
    }

    /// Streams `n_slots` slots one at a time: spatial modes in, the convolution, contacts
    /// out.
    #[inline(always)]
    fn stream_any(&mut self, currents: &[f64], n_slots: usize, out: &mut ContactStates) {
        let np = self.np;
        let inv_np = 1.0 / np as f64;
        let (mut in_re, mut in_im) = (vec![0.0; np], vec![0.0; np]);
        let (mut m_re, mut m_im) = (vec![0.0; np], vec![0.0; np]);
        for s in 0..n_slots {
            let row = &currents[s * np..(s + 1) * np];
            // x~_q = sum_j sigma_j w^{-j q}: the loop over q inside, each sum still over j
            // in order (the same arithmetic as one q at a time).
            in_re.fill(0.0);
            in_im.fill(0.0);
            for (j, &cur) in row.iter().enumerate() {
                let x = cur * self.sigma_per_current;
                let (wr, wi) = (&self.conj_re[j * np..][..np], &self.conj_im[j * np..][..np]);
                for q in 0..np {
                    in_re[q] += wr[q] * x;
                    in_im[q] += wi[q] * x;
                }
            }
            for q in 0..np {
                self.modes_in[q] = C64::new(in_re[q], in_im[q]);
            }
            self.conv.push(&self.modes_in, &mut self.modes_out);
            // m_i = sum_q w^{i q} y~_q / np, the loop over i inside.
            m_re.fill(0.0);
            m_im.fill(0.0);
            for (q, y) in self.modes_out.iter().enumerate() {
                let (wr, wi) = (&self.back_re[q * np..][..np], &self.back_im[q * np..][..np]);
                for i in 0..np {
                    m_re[i] += wr[i] * y.re - wi[i] * y.im;
                    m_im[i] += wr[i] * y.im + wi[i] * y.re;
                }
            }
            for i in 0..np {
                let (re, im) = (m_re[i] * inv_np, m_im[i] * inv_np);
                let k = s * np + i;
                out.mx[k] = re;
                out.my[k] = im;
                out.mz[k] = 1.0 - 0.5 * (re * re + im * im);
            }
        }
    }
}

impl Device for ResponseDevice {
    fn n_contacts(&self) -> usize {
        self.np
    }

    fn slot_duration(&self) -> f64 {
        self.spec.theta
    }

    fn backend(&self) -> &'static str {
        "response"
    }

    fn process(&mut self, currents: &[f64], out: &mut ContactStates) -> Result<()> {
        let n_slots = validate_segment(currents, self.np)?;
        let np = self.np;
        out.n_contacts = np;
        out.resize(n_slots);
        if self.fast_paths && self.slots == 0 && n_slots >= BATCH_MIN_SLOTS {
            self.process_batch(currents, n_slots, out);
            self.slots += n_slots as u64;
            return Ok(());
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: the processor supports AVX (checked just above).
            unsafe { self.stream_avx(currents, n_slots, out) };
        } else {
            self.stream(currents, n_slots, out);
        }
        #[cfg(not(target_arch = "x86_64"))]
        self.stream(currents, n_slots, out);
        self.slots += n_slots as u64;
        Ok(())
    }

    fn set_fast_paths(&mut self, allowed: bool) {
        self.fast_paths = allowed;
    }

    fn reset(&mut self) {
        self.conv.reset();
        self.slots = 0;
    }

    fn simulated_time(&self) -> f64 {
        self.slots as f64 * self.spec.theta
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small_spec(isolated: bool) -> ResponseSpec {
        let ring = ContactRing::new(4, 150e-9, 20e-9).unwrap();
        let mut s = ResponseSpec::new(ring, 0.2e-9, KernelKind::Dipole);
        s.isolated = isolated;
        s.material.alpha = 5e-3; // short history keeps the direct sum cheap
        s
    }

    /// The circulant/FFT device equals the direct sum over contacts, slots and taps.
    #[test]
    fn device_equals_direct_sum() {
        for isolated in [false, true] {
            let spec = small_spec(isolated);
            let k = spec.slot_kernels().unwrap();
            let mut dev = ResponseDevice::new(spec.clone()).unwrap();
            let np = 4;
            let slots = 400;
            let mut seed = 3u64;
            let currents: Vec<f64> = (0..slots * np)
                .map(|_| {
                    seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
                    ((seed >> 11) as f64 / (1u64 << 53) as f64) * 3e11
                })
                .collect();
            let mut out = ContactStates::new(np);
            // Feed in uneven segments: the result must not depend on the split.
            let mut got = ContactStates::new(np);
            let mut at = 0;
            for seg in [7usize, 1, 64, 128, 200] {
                dev.process(&currents[at * np..(at + seg) * np], &mut out)
                    .unwrap();
                got.mx.extend_from_slice(&out.mx);
                got.my.extend_from_slice(&out.my);
                got.mz.extend_from_slice(&out.mz);
                at += seg;
            }
            let j0 = spec.material.current_unit();
            let (_, class) = spec.ring.distance_classes();
            let mut worst = 0.0_f64;
            let mut scale = 0.0_f64;
            for s in 0..slots {
                for i in 0..np {
                    let mut m = C64::new(0.0, 0.0);
                    for j in 0..np {
                        let d = (j + np - i) % np;
                        if isolated && d != 0 {
                            continue;
                        }
                        let taps = &k.taps[if isolated { 0 } else { class[d] }];
                        for (l, tap) in taps.iter().enumerate().take(s + 1) {
                            m += tap * (currents[(s - l) * np + j] / j0);
                        }
                    }
                    let g = C64::new(got.mx[s * np + i], got.my[s * np + i]);
                    worst = worst.max((g - m).norm());
                    scale = scale.max(m.norm());
                    let mz = 1.0 - 0.5 * m.norm_sqr();
                    assert!((got.mz[s * np + i] - mz).abs() < 1e-14);
                }
            }
            assert!(
                worst < 1e-12 * scale,
                "isolated {isolated}: worst {worst:e} of {scale:e}"
            );
        }
    }

    /// A long segment from rest (batch FFT path) then short ones (streaming) equals
    /// streaming throughout.
    #[test]
    fn batch_path_equals_streaming() {
        let spec = small_spec(false);
        let np = 4;
        let slots = BATCH_MIN_SLOTS + 300;
        let currents: Vec<f64> = (0..slots * np)
            .map(|k| ((k * 7919) % 1000) as f64 * 3e8)
            .collect();
        let mut a = ResponseDevice::new(spec.clone()).unwrap();
        let mut b = ResponseDevice::new(spec).unwrap();
        let mut oa = ContactStates::new(np);
        let mut ob = ContactStates::new(np);
        let split = BATCH_MIN_SLOTS + 100;
        a.process(&currents[..split * np], &mut oa).unwrap();
        let mut streamed = ContactStates::new(np);
        for s in 0..split {
            b.process(&currents[s * np..(s + 1) * np], &mut ob).unwrap();
            streamed.mx.extend_from_slice(&ob.mx);
        }
        let scale = streamed.mx.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        for (x, y) in oa.mx.iter().zip(&streamed.mx) {
            assert!((x - y).abs() < 1e-12 * scale, "{x} vs {y}");
        }
        a.process(&currents[split * np..], &mut oa).unwrap();
        b.process(&currents[split * np..], &mut ob).unwrap();
        for (x, y) in oa.mx.iter().zip(&ob.mx) {
            assert!((x - y).abs() < 1e-12 * scale, "after the batch: {x} vs {y}");
        }
    }

    /// The transforms written for a known ring size do the general ones' arithmetic in
    /// the same order: the same bits, for every size that has them.
    #[test]
    fn fixed_size_transforms_equal_the_general_ones_to_the_bit() {
        for np in [4, 8, 16] {
            let ring = ContactRing::new(np, 40e-9 * np as f64, 20e-9).unwrap();
            let mut spec = ResponseSpec::new(ring, 0.2e-9, KernelKind::Dipole);
            spec.material.alpha = 5e-3;
            let mut fixed = ResponseDevice::new(spec.clone()).unwrap();
            let mut any = ResponseDevice::new(spec).unwrap();
            let slots = 300;
            let currents: Vec<f64> = (0..slots * np)
                .map(|k| ((k * 7919) % 1000) as f64 * 3e8)
                .collect();
            let (mut a, mut b) = (ContactStates::new(np), ContactStates::new(np));
            for seg in currents.chunks(np * 8) {
                let n = seg.len() / np;
                a.resize(n);
                b.resize(n);
                fixed.stream(seg, n, &mut a);
                any.stream_any(seg, n, &mut b);
                for (x, y) in [(&a.mx, &b.mx), (&a.my, &b.my), (&a.mz, &b.mz)] {
                    let bits = |v: &Vec<f64>| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(x), bits(y), "np {np}");
                }
            }
            assert!(a.mx.iter().any(|&v| v != 0.0));
        }
    }

    #[test]
    fn bad_segments_are_rejected_and_state_is_kept() {
        let mut dev = ResponseDevice::new(small_spec(false)).unwrap();
        let mut out = ContactStates::new(4);
        assert!(dev.process(&[1.0; 5], &mut out).is_err());
        let e = dev
            .process(&[1.0, f64::NAN, 0.0, 0.0], &mut out)
            .unwrap_err()
            .to_string();
        assert!(e.contains("contact 1"), "{e}");
        assert_eq!(dev.simulated_time(), 0.0);
    }

    #[test]
    fn default_history_is_about_1000_slots_with_a_small_tail() {
        // A 1e-9 cut-off on |K| keeps ~1000 slots (200 ns) at the defaults; the reference
        // implementation kept 931 with a tail of 6.4e-7.
        let ring = ContactRing::new(8, 250e-9, 20e-9).unwrap();
        let dev = ResponseDevice::new(ResponseSpec::new(ring, 0.2e-9, KernelKind::Dipole)).unwrap();
        let l = dev.history_slots();
        assert!((931..1200).contains(&l), "history {l} slots");
        assert!(dev.tail_rel_l1() < 1e-6, "tail {}", dev.tail_rel_l1());
        assert!(!dev.history_capped());
    }

    #[test]
    fn a_kernel_whose_tail_does_not_fit_the_history_is_refused() {
        // alpha -> 0: the near-singular dipole front dominates the relative cut-off, and the
        // undamped t^-2 body beyond it holds more mass than the kept slots.
        for alpha in [1e-25, 1e-100] {
            let ring = ContactRing::new(8, 250e-9, 20e-9).unwrap();
            let mut s = ResponseSpec::new(ring, 0.2e-9, KernelKind::Dipole);
            s.material.alpha = alpha;
            let e = ResponseDevice::new(s).err().expect("refused").to_string();
            assert!(
                e.contains("alpha") && e.contains("bound 1e-4") && e.contains("65536 slots"),
                "{e}"
            );
        }
    }
}
