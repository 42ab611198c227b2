//! The `kernel` backend of [`Device`]: the llg film's measured linear response streamed
//! through the response backend's convolution engine (DESIGN §4).
//!
//! From the step responses S_ij(t) of a [`KernelFile`], the slot kernel for theta = p
//! sample_dt is K_ij\[l\] = S_ij((l + 1) theta) - S_ij(l theta), and at the end of slot n
//! m_i = m0_i + sum_j sum_l K_ij\[l\] sigma_j[n - l] with sigma_j = J_j / jc (m_x + i m_y as
//! one complex kernel), m_z = 1 - (m_x^2 + m_y^2) / 2 as in the response model.
//!
//! A file linearised about an operating point (`calibration.bias_jc = b`: the film settled
//! under b jc at every contact, `m0` that state) is driven by sigma_j = J_j / jc - b. So that
//! the device starts, like the film, at rest with no current, its history is filled with
//! sigma = -b at construction and reset (the bias switched on at t = 0).
//!
//! The square film is not circulant over the contacts, so the coupling is a general
//! Np x Np matrix of kernels. What symmetry holds is used: when K_{i+h, j+h} = K_ij
//! (h = Np / 2, the 180-degree rotation; calibrations record it), the sum and difference
//! modes sigma_j +- sigma_{j+h} decouple into two h x h blocks, Np^2 / 2 convolutions
//! instead of Np^2. `isolated` keeps K_ii only (Np convolutions). Slots are processed one
//! at a time, so the output does not depend on how the input is split into segments.

use super::file::KernelFile;
use crate::device::{ContactStates, Device, validate_segment};
use crate::response::convolution::{PartitionedConvolution, Route};
use crate::{Error, Result};
use num_complex::Complex64 as C64;
use std::sync::Arc;

/// Direct-head length and partition size of the convolution.
const BLOCK: usize = 32;

/// sum a[i] b[i] with four partial sums (independent chains the CPU can overlap).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    for (x, y) in a.chunks_exact(4).zip(b.chunks_exact(4)) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    let tail: f64 = a
        .chunks_exact(4)
        .remainder()
        .iter()
        .zip(b.chunks_exact(4).remainder())
        .map(|(x, y)| x * y)
        .sum();
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// Builds a kernel device.
#[derive(Debug, Clone)]
pub struct KernelSpec {
    /// The calibrated kernels the device convolves with.
    pub file: Arc<KernelFile>,
    /// Slot duration, s: a whole multiple of the file's sampling interval.
    pub theta: f64,
    /// G_ij = 0 for i != j (Fig. 4c).
    pub isolated: bool,
}

/// The kernel backend.
pub struct KernelDevice {
    spec: KernelSpec,
    np: usize,
    /// Whether modes are the C2 sum / difference combinations (else the contacts).
    c2: bool,
    n_routes: usize,
    /// Taps from [`BLOCK`] on: partitioned FFT convolution.
    conv: PartitionedConvolution,
    /// The first [`BLOCK`] taps, direct, in real arithmetic (the inputs are real):
    /// head_re/head_im[r * BLOCK + m] = K_r[BLOCK - 1 - m], route r into `head_out[r]`
    /// from `head_in[r]`.
    head_re: Vec<f64>,
    head_im: Vec<f64>,
    head_in: Vec<usize>,
    head_out: Vec<usize>,
    /// Per input mode, the last BLOCK inputs twice over (`hist[i][at]` and
    /// `hist[i][at + BLOCK]`), so the window ending at the newest is one slice.
    hist: Vec<Vec<f64>>,
    at: usize,
    inv_jc: f64,
    /// The file's operating point, units of jc.
    bias: f64,
    /// sigma of the current slot, per contact.
    sigma: Vec<f64>,
    history_slots: usize,
    slots: u64,
    modes_in: Vec<C64>,
    modes_out: Vec<C64>,
}

impl KernelDevice {
    /// Derives the slot kernels for `theta` and builds the engine.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `theta` when it is not a whole multiple of the
    /// file's sampling interval.
    pub fn new(spec: KernelSpec) -> Result<Self> {
        crate::device::validate_theta(spec.theta)?;
        let f = &spec.file;
        let dt = f.calibration.sample_dt;
        let ratio = spec.theta / dt;
        let p = ratio.round();
        if !(p >= 1.0 && (ratio - p).abs() <= 1e-6 * p) {
            return Err(Error::invalid(
                "theta",
                spec.theta,
                &format!("a whole multiple of the kernel file's sampling interval ({dt:e} s)"),
            ));
        }
        let p = p as usize;
        let np = f.np();
        let t = f.n_samples();
        let len = t.div_ceil(p);
        // K^c_ij[l] for c = x, y as complex taps.
        let pair = |i: usize, j: usize| -> Vec<C64> {
            (0..len)
                .map(|l| {
                    let d = |c| {
                        f.step_at_time_index(c, i, j, (l + 1) * p)
                            - f.step_at_time_index(c, i, j, l * p)
                    };
                    C64::new(d(0), d(1))
                })
                .collect()
        };
        let h = np / 2;
        let c2 = !spec.isolated
            && np.is_multiple_of(2)
            && np >= 2
            && (0..3).all(|c| {
                (0..np).all(|i| {
                    (0..np).all(|j| {
                        (0..t).all(|k| {
                            f.step_at(c, i, j, k) == f.step_at(c, (i + h) % np, (j + h) % np, k)
                        })
                    })
                })
            });
        let mut kernels = Vec::new();
        let mut routes = Vec::new();
        let mut route = |output: usize, input: usize| {
            let kernel = routes.len();
            routes.push(Route {
                input,
                output,
                kernel,
            });
        };
        if spec.isolated {
            for i in 0..np {
                kernels.push(pair(i, i));
                route(i, i);
            }
        } else if c2 {
            // Mode a (< h): sum of contacts a, a + h; mode h + a: their difference.
            for (sign, base) in [(1.0, 0), (-1.0, h)] {
                for a in 0..h {
                    for b in 0..h {
                        let k1 = pair(a, b);
                        let k2 = pair(a, b + h);
                        kernels.push(k1.iter().zip(&k2).map(|(u, v)| u + v * sign).collect());
                        route(base + a, base + b);
                    }
                }
            }
        } else {
            for i in 0..np {
                for j in 0..np {
                    kernels.push(pair(i, j));
                    route(i, j);
                }
            }
        }
        let n_routes = routes.len();
        let mut head_re = vec![0.0; n_routes * BLOCK];
        let mut head_im = vec![0.0; n_routes * BLOCK];
        for (r, k) in kernels.iter().enumerate() {
            for (l, tap) in k.iter().take(BLOCK).enumerate() {
                head_re[r * BLOCK + BLOCK - 1 - l] = tap.re;
                head_im[r * BLOCK + BLOCK - 1 - l] = tap.im;
            }
        }
        let head_in = routes.iter().map(|r| r.input).collect();
        let head_out = routes.iter().map(|r| r.output).collect();
        let conv = PartitionedConvolution::routed(&kernels, routes, np, np, BLOCK, false);
        let bias = f.calibration.bias_jc;
        let mut dev = KernelDevice {
            inv_jc: 1.0 / f.calibration.jc,
            bias,
            sigma: vec![0.0; np],
            np,
            c2,
            n_routes,
            conv,
            head_re,
            head_im,
            head_in,
            head_out,
            hist: vec![vec![0.0; 2 * BLOCK]; np],
            at: 0,
            history_slots: len,
            slots: 0,
            modes_in: vec![C64::new(0.0, 0.0); np],
            modes_out: vec![C64::new(0.0, 0.0); np],
            spec,
        };
        dev.prefill();
        Ok(dev)
    }

    /// The bias's history: sigma = -bias over the whole kernel length (module docs).
    fn prefill(&mut self) {
        if self.bias == 0.0 {
            return;
        }
        self.sigma.fill(-self.bias);
        for _ in 0..self.history_slots {
            self.advance();
        }
    }

    /// One slot of `self.sigma` through the engine: `modes_out` gets the response modes.
    fn advance(&mut self) {
        let h = self.np / 2;
        if self.c2 {
            for a in 0..h {
                let (u, v) = (self.sigma[a], self.sigma[a + h]);
                self.modes_in[a] = C64::new(u + v, 0.0);
                self.modes_in[h + a] = C64::new(u - v, 0.0);
            }
        } else {
            for (m, &s) in self.modes_in.iter_mut().zip(&self.sigma) {
                *m = C64::new(s, 0.0);
            }
        }
        self.conv.push(&self.modes_in, &mut self.modes_out);
        let at = self.at;
        for (h, m) in self.hist.iter_mut().zip(&self.modes_in) {
            h[at] = m.re;
            h[at + BLOCK] = m.re;
        }
        for r in 0..self.n_routes {
            let window = &self.hist[self.head_in[r]][at + 1..=at + BLOCK];
            let re = dot(&self.head_re[r * BLOCK..(r + 1) * BLOCK], window);
            let im = dot(&self.head_im[r * BLOCK..(r + 1) * BLOCK], window);
            self.modes_out[self.head_out[r]] += C64::new(re, im);
        }
        self.at = (at + 1) % BLOCK;
    }

    /// History length L in slots (the calibration's duration over theta).
    pub fn history_slots(&self) -> usize {
        self.history_slots
    }

    /// Number of scalar convolutions run per slot.
    pub fn n_convolutions(&self) -> usize {
        self.n_routes
    }

    /// The kernel file.
    pub fn file(&self) -> &KernelFile {
        &self.spec.file
    }
}

impl Device for KernelDevice {
    fn n_contacts(&self) -> usize {
        self.np
    }

    fn slot_duration(&self) -> f64 {
        self.spec.theta
    }

    fn backend(&self) -> &'static str {
        "kernel"
    }

    fn process(&mut self, currents: &[f64], out: &mut ContactStates) -> Result<()> {
        let n_slots = validate_segment(currents, self.np)?;
        let np = self.np;
        let h = np / 2;
        out.n_contacts = np;
        out.resize(n_slots);
        let file = Arc::clone(&self.spec.file);
        let m0 = &file.m0;
        for s in 0..n_slots {
            let row = &currents[s * np..(s + 1) * np];
            for (sigma, &j) in self.sigma.iter_mut().zip(row) {
                *sigma = j * self.inv_jc - self.bias;
            }
            self.advance();
            let mut write = |i: usize, m: C64| {
                let k = s * np + i;
                let (mx, my) = (m0[i] + m.re, m0[np + i] + m.im);
                out.mx[k] = mx;
                out.my[k] = my;
                out.mz[k] = 1.0 - 0.5 * (mx * mx + my * my);
            };
            if self.c2 {
                for a in 0..h {
                    let (p, q) = (self.modes_out[a], self.modes_out[h + a]);
                    write(a, (p + q) * 0.5);
                    write(a + h, (p - q) * 0.5);
                }
            } else {
                for i in 0..np {
                    write(i, self.modes_out[i]);
                }
            }
        }
        self.slots += n_slots as u64;
        Ok(())
    }

    fn reset(&mut self) {
        self.conv.reset();
        for h in &mut self.hist {
            h.fill(0.0);
        }
        self.at = 0;
        self.slots = 0;
        self.prefill();
    }

    fn simulated_time(&self) -> f64 {
        self.slots as f64 * self.spec.theta
    }
}
