//! Streaming convolution of complex channels with long kernels: a zero-latency direct head
//! for the first B taps plus uniformly partitioned FFT convolution (overlap-add with a
//! frequency-domain delay line) for the rest.
//!
//! The per-slot cost is O(B + P) per channel with P = L/B partitions, and does not grow
//! with the number of slots already processed. Outputs are exact up to floating-point
//! round-off (no truncation beyond the kernel's own length L).

use num_complex::Complex64 as C64;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

/// One routed convolution: output `output` += kernel `kernel` * input `input`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Route {
    /// Index of the input channel read.
    pub input: usize,
    /// Index of the output channel added to.
    pub output: usize,
    /// Index of the kernel applied.
    pub kernel: usize,
}

/// Complex convolutions y_o = sum over the routes into o of k_route * x_route.input, one
/// slot at a time: each input's block spectrum is computed once and each output is
/// transformed back once, however many routes share them.
pub struct PartitionedConvolution {
    block: usize,
    inputs: usize,
    outputs: usize,
    /// Number of FFT partitions (taps [B, L) split into blocks of B).
    parts: usize,
    routes: Vec<Route>,
    /// head[k][l], l < B: the direct taps of kernel k.
    head: Vec<Vec<C64>>,
    /// spectra_re/_im[k][(p * 2B) + bin]: FFT_{2B} of taps [(p+1)B, (p+2)B) of kernel k,
    /// real and imaginary parts apart so that the multiply-accumulate vectorises.
    spectra_re: Vec<Vec<f64>>,
    spectra_im: Vec<Vec<f64>>,
    /// hist[i][0..2B]: previous block then the current one of input i (time domain).
    hist: Vec<Vec<C64>>,
    /// fdl_re/_im[i][(slot * 2B) + bin]: ring of the last `parts` block spectra of input i.
    fdl_re: Vec<Vec<f64>>,
    fdl_im: Vec<Vec<f64>>,
    fdl_head: usize,
    /// FFT-path output of each output for the current block and the overflow into the next.
    cur: Vec<Vec<C64>>,
    next: Vec<Vec<C64>>,
    pos: usize,
    fft: Arc<dyn Fft<f64>>,
    ifft: Arc<dyn Fft<f64>>,
    buf: Vec<C64>,
    acc: Vec<C64>,
    acc_re: Vec<f64>,
    acc_im: Vec<f64>,
    scratch: Vec<C64>,
}

impl PartitionedConvolution {
    /// `kernel_of.len()` independent channels: channel c is y_c = k_{kernel_of\[c\]} * x_c.
    /// Kernels may have any length >= 1; `block` (>= 1) is the direct-head / partition size.
    pub fn new(kernels: &[Vec<C64>], kernel_of: Vec<usize>, block: usize) -> Self {
        let routes: Vec<Route> = kernel_of
            .iter()
            .enumerate()
            .map(|(c, &kernel)| Route {
                input: c,
                output: c,
                kernel,
            })
            .collect();
        let n = routes.len();
        Self::routed(kernels, routes, n, n, block, true)
    }

    /// Convolutions of `inputs` inputs into `outputs` outputs along `routes` (each route's
    /// input, output and kernel index in range). Without `direct_head` the first `block`
    /// taps of every kernel are left out: the caller adds them (e.g. with real arithmetic
    /// for real inputs).
    pub fn routed(
        kernels: &[Vec<C64>],
        routes: Vec<Route>,
        inputs: usize,
        outputs: usize,
        block: usize,
        direct_head: bool,
    ) -> Self {
        let block = block.max(1);
        let len = kernels.iter().map(Vec::len).max().unwrap_or(1).max(1);
        let parts = len.saturating_sub(block).div_ceil(block);
        let n = 2 * block;
        let mut planner = FftPlanner::new();
        let fft = planner.plan_fft_forward(n);
        let ifft = planner.plan_fft_inverse(n);
        let scratch_len = fft
            .get_inplace_scratch_len()
            .max(ifft.get_inplace_scratch_len());
        let mut scratch = vec![C64::new(0.0, 0.0); scratch_len];
        let head = kernels
            .iter()
            .map(|k| {
                if !direct_head {
                    return Vec::new();
                }
                let mut h = k[..k.len().min(block)].to_vec();
                h.resize(block, C64::new(0.0, 0.0));
                h
            })
            .collect();
        let spectra: Vec<Vec<C64>> = kernels
            .iter()
            .map(|k| {
                let mut s = vec![C64::new(0.0, 0.0); parts * n];
                for p in 0..parts {
                    let seg = &mut s[p * n..(p + 1) * n];
                    let lo = (p + 1) * block;
                    for (m, v) in seg.iter_mut().take(block).enumerate() {
                        if let Some(&tap) = k.get(lo + m) {
                            // Fold the 1/N of the inverse FFT into the kernel spectrum.
                            *v = tap / n as f64;
                        }
                    }
                    fft.process_with_scratch(seg, &mut scratch);
                }
                s
            })
            .collect();
        let zeros = |count: usize, len: usize| vec![vec![C64::new(0.0, 0.0); len]; count];
        let real_zeros = |count: usize, len: usize| vec![vec![0.0; len]; count];
        PartitionedConvolution {
            block,
            inputs,
            outputs,
            parts,
            routes,
            head,
            spectra_re: spectra
                .iter()
                .map(|s| s.iter().map(|c| c.re).collect())
                .collect(),
            spectra_im: spectra
                .iter()
                .map(|s| s.iter().map(|c| c.im).collect())
                .collect(),
            hist: zeros(inputs, n),
            fdl_re: real_zeros(inputs, parts.max(1) * n),
            fdl_im: real_zeros(inputs, parts.max(1) * n),
            fdl_head: 0,
            cur: zeros(outputs, block),
            next: zeros(outputs, block),
            pos: 0,
            fft,
            ifft,
            buf: vec![C64::new(0.0, 0.0); n],
            acc: vec![C64::new(0.0, 0.0); n],
            acc_re: vec![0.0; n],
            acc_im: vec![0.0; n],
            scratch,
        }
    }

    /// Number of inputs (for [`PartitionedConvolution::new`]: of channels).
    pub fn channels(&self) -> usize {
        self.inputs
    }

    /// Clears the history (state as after construction).
    pub fn reset(&mut self) {
        for v in self
            .hist
            .iter_mut()
            .chain(&mut self.cur)
            .chain(&mut self.next)
        {
            v.fill(C64::new(0.0, 0.0));
        }
        for v in self.fdl_re.iter_mut().chain(&mut self.fdl_im) {
            v.fill(0.0);
        }
        self.pos = 0;
        self.fdl_head = 0;
    }

    /// Feeds one slot: `x[i]` is input i, `y[o]` receives output o. The slices must have
    /// `inputs` and `outputs` entries (checked by the caller).
    pub fn push(&mut self, x: &[C64], y: &mut [C64]) {
        let b = self.block;
        let at = b + self.pos;
        for (hist, &v) in self.hist.iter_mut().zip(x) {
            hist[at] = v;
        }
        for (o, cur) in y.iter_mut().zip(&self.cur) {
            *o = cur[self.pos];
        }
        for r in &self.routes {
            let h = &self.head[r.kernel];
            // hist[at - l] for l = 0..B-1 reaches back into the previous block.
            let window = &self.hist[r.input][at + 1 - b..=at];
            let mut s = y[r.output];
            for (tap, v) in h.iter().zip(window.iter().rev()) {
                s += tap * v;
            }
            y[r.output] = s;
        }
        self.pos += 1;
        if self.pos == b {
            self.end_block();
        }
    }

    fn end_block(&mut self) {
        let b = self.block;
        let n = 2 * b;
        self.pos = 0;
        if self.parts == 0 {
            for hist in &mut self.hist {
                hist.copy_within(b..n, 0);
            }
            return;
        }
        self.fdl_head = (self.fdl_head + 1) % self.parts;
        for i in 0..self.inputs {
            // Spectrum of the block just completed goes into the delay line.
            self.buf[..b].copy_from_slice(&self.hist[i][b..n]);
            self.buf[b..].fill(C64::new(0.0, 0.0));
            self.fft
                .process_with_scratch(&mut self.buf, &mut self.scratch);
            let slot = self.fdl_head * n;
            for (m, v) in self.buf.iter().enumerate() {
                self.fdl_re[i][slot + m] = v.re;
                self.fdl_im[i][slot + m] = v.im;
            }
            self.hist[i].copy_within(b..n, 0);
        }
        for o in 0..self.outputs {
            // Output block m = b + 1: sum over routes and p of K_p X_{m - p}, p = 1..parts.
            self.acc_re.fill(0.0);
            self.acc_im.fill(0.0);
            for r in self.routes.iter().filter(|r| r.output == o) {
                let (spec_re, spec_im) = (&self.spectra_re[r.kernel], &self.spectra_im[r.kernel]);
                let (fdl_re, fdl_im) = (&self.fdl_re[r.input], &self.fdl_im[r.input]);
                for p in 0..self.parts {
                    let slot = (self.fdl_head + self.parts - p) % self.parts;
                    let (kr, ki) = (&spec_re[p * n..(p + 1) * n], &spec_im[p * n..(p + 1) * n]);
                    let xr = &fdl_re[slot * n..(slot + 1) * n];
                    let xi = &fdl_im[slot * n..(slot + 1) * n];
                    // The complex product and sum in num-complex's order, so the results
                    // do not depend on the layout.
                    let acc = self.acc_re.iter_mut().zip(self.acc_im.iter_mut());
                    let terms = kr.iter().zip(ki).zip(xr.iter().zip(xi));
                    for ((ar, ai), ((&a, &b), (&c, &d))) in acc.zip(terms) {
                        *ar += a * c - b * d;
                        *ai += a * d + b * c;
                    }
                }
            }
            for (a, (&re, &im)) in self
                .acc
                .iter_mut()
                .zip(self.acc_re.iter().zip(&self.acc_im))
            {
                *a = C64::new(re, im);
            }
            self.ifft
                .process_with_scratch(&mut self.acc, &mut self.scratch);
            for m in 0..b {
                self.cur[o][m] = self.next[o][m] + self.acc[m];
                self.next[o][m] = self.acc[b + m];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*seed >> 11) as f64) / ((1u64 << 53) as f64) - 0.5
    }

    #[test]
    fn equals_the_direct_sum() {
        let mut seed = 7;
        for (len, block) in [(1, 4), (5, 8), (37, 4), (100, 8), (64, 16), (3, 1)] {
            let kernels: Vec<Vec<C64>> = (0..2)
                .map(|_| {
                    (0..len)
                        .map(|_| C64::new(lcg(&mut seed), lcg(&mut seed)))
                        .collect()
                })
                .collect();
            let kernel_of = vec![0, 1, 1];
            let mut conv = PartitionedConvolution::new(&kernels, kernel_of.clone(), block);
            let steps = 300;
            let xs: Vec<Vec<C64>> = (0..steps)
                .map(|_| {
                    (0..3)
                        .map(|_| C64::new(lcg(&mut seed), lcg(&mut seed)))
                        .collect()
                })
                .collect();
            let mut y = vec![C64::new(0.0, 0.0); 3];
            let mut worst = 0.0_f64;
            for s in 0..steps {
                conv.push(&xs[s], &mut y);
                for c in 0..3 {
                    let k = &kernels[kernel_of[c]];
                    let mut direct = C64::new(0.0, 0.0);
                    for (l, tap) in k.iter().enumerate() {
                        if l <= s {
                            direct += tap * xs[s - l][c];
                        }
                    }
                    worst = worst.max((direct - y[c]).norm());
                }
            }
            assert!(worst < 1e-12, "len {len} block {block}: worst {worst:e}");
        }
    }

    #[test]
    fn routed_equals_the_direct_sum() {
        let mut seed = 11;
        let kernels: Vec<Vec<C64>> = (0..3)
            .map(|k| {
                (0..40 + 13 * k)
                    .map(|_| C64::new(lcg(&mut seed), lcg(&mut seed)))
                    .collect()
            })
            .collect();
        let routes = vec![
            Route {
                input: 0,
                output: 0,
                kernel: 0,
            },
            Route {
                input: 1,
                output: 0,
                kernel: 1,
            },
            Route {
                input: 1,
                output: 1,
                kernel: 2,
            },
            Route {
                input: 0,
                output: 1,
                kernel: 0,
            },
        ];
        let mut conv = PartitionedConvolution::routed(&kernels, routes.clone(), 2, 2, 8, true);
        let steps = 200;
        let xs: Vec<[C64; 2]> = (0..steps)
            .map(|_| {
                [
                    C64::new(lcg(&mut seed), 0.0),
                    C64::new(lcg(&mut seed), lcg(&mut seed)),
                ]
            })
            .collect();
        let mut y = [C64::new(0.0, 0.0); 2];
        let mut worst = 0.0_f64;
        for s in 0..steps {
            conv.push(&xs[s], &mut y);
            let mut direct = [C64::new(0.0, 0.0); 2];
            for r in &routes {
                for (l, tap) in kernels[r.kernel].iter().enumerate().take(s + 1) {
                    direct[r.output] += tap * xs[s - l][r.input];
                }
            }
            for o in 0..2 {
                worst = worst.max((direct[o] - y[o]).norm());
            }
        }
        assert!(worst < 1e-12, "worst {worst:e}");
    }

    #[test]
    fn reset_restarts_from_rest() {
        let k = vec![vec![C64::new(1.0, 0.0); 20]];
        let mut conv = PartitionedConvolution::new(&k, vec![0], 4);
        let mut y = [C64::new(0.0, 0.0)];
        for _ in 0..13 {
            conv.push(&[C64::new(1.0, 0.0)], &mut y);
        }
        conv.reset();
        conv.push(&[C64::new(2.0, 0.0)], &mut y);
        assert!((y[0] - C64::new(2.0, 0.0)).norm() < 1e-14);
    }
}
