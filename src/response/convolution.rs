//! Streaming convolution of complex channels with long kernels: a zero-latency direct head
//! for the first H taps plus partitioned FFT convolution (overlap-add with a
//! frequency-domain delay line) for the rest.
//!
//! The partitions are uniform (blocks of H, [`PartitionedConvolution::routed`]) or grow
//! along the kernel ([`PartitionedConvolution::growing`]): blocks of H for taps [H, 4H),
//! of 4H for [4H, 16H), and so on, the last size taking the rest, as in Gardner's
//! non-uniform partitioned convolution. Each level's delay line then reads a few
//! partitions per slot instead of L/H, which is what a long kernel's cost is made of.
//! Either way the per-slot cost does not grow with the number of slots already
//! processed, and outputs are exact up to floating-point round-off (no truncation beyond
//! the kernel's own length L).
//!
//! Every output's sums run in a fixed order (the levels' block outputs from the smallest
//! partitions up, then head taps by lag; within a level, routes then partitions as
//! given), whatever the memory layout: the loops over independent channels and bins are
//! the ones laid out for vector units, so the figures do not depend on it.

use num_complex::Complex64 as C64;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

/// Channels of the direct head summed side by side (independent accumulators).
const LANES: usize = 8;
const _: () = assert!(
    LANES.is_multiple_of(4),
    "LANES is a whole number of AVX registers"
);
/// Frequency bins of the delay-line sum kept in registers across partitions.
const BINS: usize = 8;
const _: () = assert!(
    BINS.is_multiple_of(4),
    "BINS is a whole number of AVX registers"
);
/// Ratio of one level's block to the previous one's, in [`PartitionedConvolution::growing`].
const GROWTH: usize = 4;
/// A level of [`PartitionedConvolution::growing`] takes every remaining tap when that
/// needs at most this many of its partitions: a further level would read fewer bins per
/// slot but add two transforms per channel and block, which cost more on the device's
/// kernels (1088 taps, head 32: 3 x 32 then 8 x 128 beat 3 x 32, 3 x 128, 2 x 512).
const LAST_LEVEL_PARTS: usize = 8;

/// Whether the processor has AVX.
fn has_avx() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::arch::is_x86_feature_detected!("avx");
    #[cfg(not(target_arch = "x86_64"))]
    false
}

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
/// slot at a time: each input's block spectrum is computed once per level and each
/// output is transformed back once per level, however many routes share them.
pub struct PartitionedConvolution {
    /// Head length H: taps [0, H) are summed directly.
    block: usize,
    inputs: usize,
    outputs: usize,
    routes: Vec<Route>,
    /// The routes into each output, in the order given.
    by_output: Vec<Vec<Route>>,
    /// Whether the first H taps are summed here (else the caller adds them).
    direct_head: bool,
    /// Whether route c is input c -> output c for every channel and the head is direct:
    /// then the head runs [`LANES`] channels side by side.
    lanes: bool,
    /// Row length of the time-major arrays: `inputs` rounded up to [`LANES`].
    width: usize,
    /// head[k][l], l < H: the direct taps of kernel k (empty without a direct head).
    head: Vec<Vec<C64>>,
    /// head_re/_im[l * width + c]: tap l of channel c's kernel (the lanes layout).
    head_re: Vec<f64>,
    head_im: Vec<f64>,
    /// hist_re/_im[t * width + i], t < 2H: previous head block then the current one of
    /// input i (time-major, so that one lag of every channel is contiguous).
    hist_re: Vec<f64>,
    hist_im: Vec<f64>,
    /// Position in the current head block.
    pos: usize,
    /// The FFT partitions, smallest blocks first.
    levels: Vec<Level>,
    /// Whether the processor has AVX (wider lanes for the same lane-wise arithmetic).
    avx: bool,
}

/// Taps [B, end) of every kernel in partitions of B, each applied by FFT_{2B} to an input
/// block as soon as that block is complete (so partition 1, taps [B, 2B), meets the block
/// just finished, and the output block it starts is due next).
struct Level {
    block: usize,
    /// Number of partitions: taps [(p+1)B, (p+2)B) for p < parts.
    parts: usize,
    /// spectra_re/_im[k][(p * 2B) + bin]: FFT_{2B} of partition p of kernel k (with the
    /// inverse FFT's 1/2B), real and imaginary parts apart so that the
    /// multiply-accumulate vectorises.
    spectra_re: Vec<Vec<f64>>,
    spectra_im: Vec<Vec<f64>>,
    /// The current block of each input.
    input: Vec<Vec<C64>>,
    /// fdl_re/_im[i][(slot * 2B) + bin]: ring of the last `parts` block spectra of input i.
    fdl_re: Vec<Vec<f64>>,
    fdl_im: Vec<Vec<f64>>,
    fdl_head: usize,
    /// Ring slot of partition p's input block at the current block end.
    slot_of: Vec<usize>,
    /// Output of each output for the current block and the overflow into the next.
    cur: Vec<Vec<C64>>,
    next: Vec<Vec<C64>>,
    pos: usize,
    fft: Arc<dyn Fft<f64>>,
    ifft: Arc<dyn Fft<f64>>,
    buf: Vec<C64>,
    acc: Vec<C64>,
    scratch: Vec<C64>,
}

impl PartitionedConvolution {
    /// `kernel_of.len()` independent channels: channel c is y_c = k_{kernel_of\[c\]} * x_c,
    /// in uniform partitions. Kernels may have any length >= 1; `block` (>= 1) is the
    /// direct-head / partition size.
    pub fn new(kernels: &[Vec<C64>], kernel_of: Vec<usize>, block: usize) -> Self {
        let n = kernel_of.len();
        Self::build(kernels, own_routes(&kernel_of), n, n, block, true, false)
    }

    /// [`PartitionedConvolution::new`] with partitions that grow along the kernel: a
    /// direct head of `head` (>= 1) taps, then blocks of `head`, 4 `head`, 16 `head`, ...
    /// For a kernel of L taps this costs O(H + log L) per slot and channel instead of
    /// O(H + L/H).
    pub fn growing(kernels: &[Vec<C64>], kernel_of: Vec<usize>, head: usize) -> Self {
        let n = kernel_of.len();
        Self::build(kernels, own_routes(&kernel_of), n, n, head, true, true)
    }

    /// Convolutions of `inputs` inputs into `outputs` outputs along `routes` (each route's
    /// input, output and kernel index in range), in uniform partitions of `block`. Without
    /// `direct_head` the first `block` taps of every kernel are left out: the caller adds
    /// them (e.g. with real arithmetic for real inputs).
    pub fn routed(
        kernels: &[Vec<C64>],
        routes: Vec<Route>,
        inputs: usize,
        outputs: usize,
        block: usize,
        direct_head: bool,
    ) -> Self {
        Self::build(kernels, routes, inputs, outputs, block, direct_head, false)
    }

    fn build(
        kernels: &[Vec<C64>],
        routes: Vec<Route>,
        inputs: usize,
        outputs: usize,
        block: usize,
        direct_head: bool,
        grow: bool,
    ) -> Self {
        let block = block.max(1);
        let len = kernels.iter().map(Vec::len).max().unwrap_or(1).max(1);
        let avx = has_avx();
        let head: Vec<Vec<C64>> = kernels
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
        let lanes = direct_head
            && inputs == outputs
            && routes.len() == inputs
            && routes
                .iter()
                .enumerate()
                .all(|(c, r)| r.input == c && r.output == c);
        let width = inputs.div_ceil(LANES).max(1) * LANES;
        let (mut head_re, mut head_im) = (Vec::new(), Vec::new());
        if lanes {
            head_re = vec![0.0; block * width];
            head_im = vec![0.0; block * width];
            for (c, r) in routes.iter().enumerate() {
                for (l, tap) in head[r.kernel].iter().enumerate() {
                    head_re[l * width + c] = tap.re;
                    head_im[l * width + c] = tap.im;
                }
            }
        }
        let mut levels = Vec::new();
        let mut b = block;
        while b < len {
            let last = !grow || len.saturating_sub(b).div_ceil(b) <= LAST_LEVEL_PARTS;
            let end = if last { len } else { GROWTH * b };
            levels.push(Level::new(kernels, b, end, inputs, outputs));
            if last {
                break;
            }
            b = end;
        }
        let by_output = (0..outputs)
            .map(|o| routes.iter().copied().filter(|r| r.output == o).collect())
            .collect();
        PartitionedConvolution {
            block,
            inputs,
            outputs,
            routes,
            by_output,
            direct_head,
            lanes,
            width,
            head,
            head_re,
            head_im,
            hist_re: vec![0.0; 2 * block * width],
            hist_im: vec![0.0; 2 * block * width],
            pos: 0,
            levels,
            avx,
        }
    }

    /// Number of inputs (for [`PartitionedConvolution::new`]: of channels).
    pub fn channels(&self) -> usize {
        self.inputs
    }

    /// Block size of each FFT level, smallest first (one size for uniform partitions).
    pub fn level_blocks(&self) -> Vec<usize> {
        self.levels.iter().map(|l| l.block).collect()
    }

    /// Clears the history (state as after construction).
    pub fn reset(&mut self) {
        for level in &mut self.levels {
            level.reset();
        }
        self.hist_re.fill(0.0);
        self.hist_im.fill(0.0);
        self.pos = 0;
    }

    /// Feeds one slot: `x[i]` is input i, `y[o]` receives output o. The slices must have
    /// `inputs` and `outputs` entries (checked by the caller).
    pub fn push(&mut self, x: &[C64], y: &mut [C64]) {
        let b = self.block;
        let w = self.width;
        let at = b + self.pos;
        let row = at * w;
        for (i, &v) in x.iter().enumerate().take(self.inputs) {
            self.hist_re[row + i] = v.re;
            self.hist_im[row + i] = v.im;
        }
        for (o, y) in y.iter_mut().enumerate().take(self.outputs) {
            let mut levels = self.levels.iter();
            let mut s = levels
                .next()
                .map_or(C64::new(0.0, 0.0), |l| l.cur[o][l.pos]);
            for l in levels {
                s += l.cur[o][l.pos];
            }
            *y = s;
        }
        if self.lanes {
            #[cfg(target_arch = "x86_64")]
            if self.avx {
                // SAFETY: the processor supports AVX (checked at construction).
                unsafe { self.head_lanes_avx(y) };
            } else {
                self.head_lanes(y);
            }
            #[cfg(not(target_arch = "x86_64"))]
            self.head_lanes(y);
        } else if self.direct_head {
            for r in &self.routes {
                let h = &self.head[r.kernel];
                // hist[at - l] for l = 0..H-1 reaches back into the previous block.
                let mut s = y[r.output];
                for (l, tap) in h.iter().enumerate() {
                    let k = (at - l) * w + r.input;
                    s += tap * C64::new(self.hist_re[k], self.hist_im[k]);
                }
                y[r.output] = s;
            }
        }
        for level in &mut self.levels {
            level.push(x, &self.by_output, self.avx);
        }
        self.pos += 1;
        if self.pos == b {
            self.pos = 0;
            self.hist_re.copy_within(b * w..2 * b * w, 0);
            self.hist_im.copy_within(b * w..2 * b * w, 0);
        }
    }

    /// [`Self::head_lanes`] in AVX operations, four channels a register: per channel the
    /// same products, differences and sums in the same order, so the same bits.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    fn head_lanes_avx(&self, y: &mut [C64]) {
        use std::arch::x86_64::{
            __m256d, _mm256_add_pd, _mm256_loadu_pd, _mm256_mul_pd, _mm256_storeu_pd, _mm256_sub_pd,
        };
        #[target_feature(enable = "avx")]
        fn load(v: &[f64; LANES], g: usize) -> __m256d {
            // SAFETY: v[4 * g..4 * g + 4] is in bounds for g < REGS.
            unsafe { _mm256_loadu_pd(v[4 * g..][..4].as_ptr()) }
        }
        fn window(v: &[f64], at: usize) -> Option<&[f64; LANES]> {
            v.get(at..at + LANES)?.try_into().ok()
        }
        const REGS: usize = LANES / 4;
        let b = self.block;
        let w = self.width;
        let at = b + self.pos;
        for c0 in (0..self.inputs).step_by(LANES) {
            let live = LANES.min(self.inputs - c0);
            let (mut sr, mut si) = ([0.0; LANES], [0.0; LANES]);
            for k in 0..live {
                sr[k] = y[c0 + k].re;
                si[k] = y[c0 + k].im;
            }
            let mut ar: [__m256d; REGS] = std::array::from_fn(|g| load(&sr, g));
            let mut ai: [__m256d; REGS] = std::array::from_fn(|g| load(&si, g));
            for l in 0..b {
                let t = (at - l) * w + c0;
                let h = l * w + c0;
                let (Some(xr), Some(xi), Some(kr), Some(ki)) = (
                    window(&self.hist_re, t),
                    window(&self.hist_im, t),
                    window(&self.head_re, h),
                    window(&self.head_im, h),
                ) else {
                    continue;
                };
                for g in 0..REGS {
                    let (xr, xi, kr, ki) = (load(xr, g), load(xi, g), load(kr, g), load(ki, g));
                    let re = _mm256_sub_pd(_mm256_mul_pd(kr, xr), _mm256_mul_pd(ki, xi));
                    let im = _mm256_add_pd(_mm256_mul_pd(kr, xi), _mm256_mul_pd(ki, xr));
                    ar[g] = _mm256_add_pd(ar[g], re);
                    ai[g] = _mm256_add_pd(ai[g], im);
                }
            }
            for g in 0..REGS {
                // SAFETY: sr/si[4 * g..4 * g + 4] is in bounds for g < REGS.
                unsafe {
                    _mm256_storeu_pd(sr[4 * g..][..4].as_mut_ptr(), ar[g]);
                    _mm256_storeu_pd(si[4 * g..][..4].as_mut_ptr(), ai[g]);
                }
            }
            for k in 0..live {
                y[c0 + k] = C64::new(sr[k], si[k]);
            }
        }
    }

    /// The direct head of channels that each feed their own output, [`LANES`] at a time;
    /// each channel's sum runs over the lags in order, as a plain loop would.
    #[inline(always)]
    fn head_lanes(&self, y: &mut [C64]) {
        let b = self.block;
        let w = self.width;
        let at = b + self.pos;
        for c0 in (0..self.inputs).step_by(LANES) {
            let live = LANES.min(self.inputs - c0);
            let mut sr = [0.0; LANES];
            let mut si = [0.0; LANES];
            for k in 0..live {
                sr[k] = y[c0 + k].re;
                si[k] = y[c0 + k].im;
            }
            for l in 0..b {
                let t = (at - l) * w + c0;
                let h = l * w + c0;
                let (Ok(xr), Ok(xi), Ok(kr), Ok(ki)) = (
                    <&[f64; LANES]>::try_from(&self.hist_re[t..t + LANES]),
                    <&[f64; LANES]>::try_from(&self.hist_im[t..t + LANES]),
                    <&[f64; LANES]>::try_from(&self.head_re[h..h + LANES]),
                    <&[f64; LANES]>::try_from(&self.head_im[h..h + LANES]),
                ) else {
                    continue;
                };
                for k in 0..LANES {
                    // tap * x in num-complex's order, then the sum.
                    sr[k] += kr[k] * xr[k] - ki[k] * xi[k];
                    si[k] += kr[k] * xi[k] + ki[k] * xr[k];
                }
            }
            for k in 0..live {
                y[c0 + k] = C64::new(sr[k], si[k]);
            }
        }
    }
}

/// Route c: input c -> output c with kernel `kernel_of[c]`.
fn own_routes(kernel_of: &[usize]) -> Vec<Route> {
    kernel_of
        .iter()
        .enumerate()
        .map(|(c, &kernel)| Route {
            input: c,
            output: c,
            kernel,
        })
        .collect()
}

impl Level {
    /// Taps [block, end) of `kernels` in partitions of `block` (`end > block`).
    fn new(kernels: &[Vec<C64>], block: usize, end: usize, inputs: usize, outputs: usize) -> Self {
        let parts = end.saturating_sub(block).div_ceil(block).max(1);
        let n = 2 * block;
        let mut planner = FftPlanner::new();
        let fft = planner.plan_fft_forward(n);
        let ifft = planner.plan_fft_inverse(n);
        let scratch_len = fft
            .get_inplace_scratch_len()
            .max(ifft.get_inplace_scratch_len());
        let mut scratch = vec![C64::new(0.0, 0.0); scratch_len];
        let spectra: Vec<Vec<C64>> = kernels
            .iter()
            .map(|k| {
                let mut s = vec![C64::new(0.0, 0.0); parts * n];
                for p in 0..parts {
                    let seg = &mut s[p * n..(p + 1) * n];
                    let lo = (p + 1) * block;
                    for (m, v) in seg.iter_mut().take(block).enumerate() {
                        if lo + m >= end {
                            break;
                        }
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
        Level {
            block,
            parts,
            spectra_re: spectra
                .iter()
                .map(|s| s.iter().map(|c| c.re).collect())
                .collect(),
            spectra_im: spectra
                .iter()
                .map(|s| s.iter().map(|c| c.im).collect())
                .collect(),
            input: zeros(inputs, block),
            fdl_re: real_zeros(inputs, parts * n),
            fdl_im: real_zeros(inputs, parts * n),
            fdl_head: 0,
            slot_of: vec![0; parts],
            cur: zeros(outputs, block),
            next: zeros(outputs, block),
            pos: 0,
            fft,
            ifft,
            buf: vec![C64::new(0.0, 0.0); n],
            acc: vec![C64::new(0.0, 0.0); n],
            scratch,
        }
    }

    fn reset(&mut self) {
        for v in self
            .cur
            .iter_mut()
            .chain(&mut self.next)
            .chain(&mut self.input)
        {
            v.fill(C64::new(0.0, 0.0));
        }
        for v in self.fdl_re.iter_mut().chain(&mut self.fdl_im) {
            v.fill(0.0);
        }
        self.pos = 0;
        self.fdl_head = 0;
    }

    /// Adds one slot's inputs to the current block; a complete block goes into the delay
    /// line and makes the next output block.
    fn push(&mut self, x: &[C64], by_output: &[Vec<Route>], avx: bool) {
        for (block, &v) in self.input.iter_mut().zip(x) {
            block[self.pos] = v;
        }
        self.pos += 1;
        if self.pos == self.block {
            self.end_block(by_output, avx);
        }
    }

    fn end_block(&mut self, by_output: &[Vec<Route>], avx: bool) {
        let b = self.block;
        self.pos = 0;
        self.fdl_head = (self.fdl_head + 1) % self.parts;
        let slot = self.fdl_head * 2 * b;
        for (i, block) in self.input.iter().enumerate() {
            // Spectrum of the block just completed goes into the delay line.
            self.buf[..b].copy_from_slice(block);
            self.buf[b..].fill(C64::new(0.0, 0.0));
            self.fft
                .process_with_scratch(&mut self.buf, &mut self.scratch);
            let re = &mut self.fdl_re[i][slot..][..2 * b];
            let im = &mut self.fdl_im[i][slot..][..2 * b];
            for ((re, im), v) in re.iter_mut().zip(im.iter_mut()).zip(&self.buf) {
                *re = v.re;
                *im = v.im;
            }
        }
        for (p, s) in self.slot_of.iter_mut().enumerate() {
            *s = (self.fdl_head + self.parts - p) % self.parts;
        }
        for (o, routes) in by_output.iter().enumerate() {
            // Output block m + 1: sum over routes and p of K_p X_{m - p}, p = 1..parts.
            let mut acc = std::mem::take(&mut self.acc);
            self.delay_line_sum(routes, &mut acc, avx);
            self.acc = acc;
            self.ifft
                .process_with_scratch(&mut self.acc, &mut self.scratch);
            let (now, later) = self.acc.split_at(b);
            let (cur, next) = (&mut self.cur[o], &mut self.next[o]);
            for ((c, n), a) in cur.iter_mut().zip(next.iter_mut()).zip(now) {
                *c = *n + *a;
            }
            next.copy_from_slice(later);
        }
    }

    /// The delay-line sum of the routes into one output, of every bin into `acc`, in AVX
    /// operations where `avx` says the processor has them (lane-wise arithmetic only, so
    /// the sums do not depend on it).
    fn delay_line_sum(&self, routes: &[Route], acc: &mut [C64], avx: bool) {
        #[cfg(target_arch = "x86_64")]
        if avx {
            // SAFETY: the processor supports AVX (checked by the convolution's constructor).
            unsafe { self.delay_line_sum_avx(routes, acc) };
            return;
        }
        self.delay_line_sum_body(routes, acc);
    }

    /// The delay-line sum in AVX operations: [`Self::mac_avx`] for each block of bins.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    fn delay_line_sum_avx(&self, routes: &[Route], acc: &mut [C64]) {
        self.delay_line_sum_by(routes, acc, |j0| self.mac_avx(routes, j0));
    }

    #[inline(always)]
    fn delay_line_sum_body(&self, routes: &[Route], acc: &mut [C64]) {
        self.delay_line_sum_by(routes, acc, |j0| self.mac::<BINS>(routes, j0));
    }

    /// Every bin of the delay-line sum of `routes` (those into one output) into `acc`: blocks of [`BINS`] bins from
    /// `bins`, the remainder one at a time.
    #[inline(always)]
    fn delay_line_sum_by(
        &self,
        routes: &[Route],
        acc: &mut [C64],
        bins: impl Fn(usize) -> ([f64; BINS], [f64; BINS]),
    ) {
        let n = 2 * self.block;
        let mut j0 = 0;
        while j0 + BINS <= n {
            let (re, im) = bins(j0);
            for k in 0..BINS {
                acc[j0 + k] = C64::new(re[k], im[k]);
            }
            j0 += BINS;
        }
        for j in j0..n {
            let (re, im) = self.mac::<1>(routes, j);
            acc[j] = C64::new(re[0], im[0]);
        }
    }

    /// [`Self::mac`] of [`BINS`] bins written in AVX operations, four bins a register: the
    /// same products, differences and sums per bin in the same order (no fused
    /// multiply-add), so the same bits; the compiler alone pairs re/im in 128-bit halves.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    fn mac_avx(&self, routes: &[Route], j0: usize) -> ([f64; BINS], [f64; BINS]) {
        use std::arch::x86_64::{
            __m256d, _mm256_add_pd, _mm256_loadu_pd, _mm256_mul_pd, _mm256_setzero_pd,
            _mm256_storeu_pd, _mm256_sub_pd,
        };
        #[target_feature(enable = "avx")]
        fn load(v: &[f64; BINS], half: usize) -> __m256d {
            // SAFETY: v[4 * half..4 * half + 4] is in bounds for half < BINS / 4.
            unsafe { _mm256_loadu_pd(v[4 * half..][..4].as_ptr()) }
        }
        fn window(v: &[f64], at: usize) -> Option<&[f64; BINS]> {
            v.get(at..at + BINS)?.try_into().ok()
        }
        let n = 2 * self.block;
        let mut ar = [_mm256_setzero_pd(); BINS / 4];
        let mut ai = [_mm256_setzero_pd(); BINS / 4];
        for r in routes {
            let (spec_re, spec_im) = (&self.spectra_re[r.kernel], &self.spectra_im[r.kernel]);
            let (fdl_re, fdl_im) = (&self.fdl_re[r.input], &self.fdl_im[r.input]);
            for (p, &slot) in self.slot_of.iter().enumerate() {
                let (ks, xs) = (p * n + j0, slot * n + j0);
                let (Some(a), Some(b), Some(c), Some(d)) = (
                    window(spec_re, ks),
                    window(spec_im, ks),
                    window(fdl_re, xs),
                    window(fdl_im, xs),
                ) else {
                    continue;
                };
                for h in 0..BINS / 4 {
                    let (a, b, c, d) = (load(a, h), load(b, h), load(c, h), load(d, h));
                    let re = _mm256_sub_pd(_mm256_mul_pd(a, c), _mm256_mul_pd(b, d));
                    let im = _mm256_add_pd(_mm256_mul_pd(a, d), _mm256_mul_pd(b, c));
                    ar[h] = _mm256_add_pd(ar[h], re);
                    ai[h] = _mm256_add_pd(ai[h], im);
                }
            }
        }
        let (mut re, mut im) = ([0.0; BINS], [0.0; BINS]);
        for h in 0..BINS / 4 {
            // SAFETY: re/im[4 * h..4 * h + 4] is in bounds for h < BINS / 4.
            unsafe {
                _mm256_storeu_pd(re[4 * h..][..4].as_mut_ptr(), ar[h]);
                _mm256_storeu_pd(im[4 * h..][..4].as_mut_ptr(), ai[h]);
            }
        }
        (re, im)
    }

    /// Bins `j0..j0 + W` of the delay-line sum of `routes`, over its routes then the
    /// partitions in order, in registers.
    #[inline(always)]
    fn mac<const W: usize>(&self, routes: &[Route], j0: usize) -> ([f64; W], [f64; W]) {
        let n = 2 * self.block;
        let mut ar = [0.0; W];
        let mut ai = [0.0; W];
        fn window<const W: usize>(v: &[f64], at: usize) -> Option<&[f64; W]> {
            v.get(at..at + W)?.try_into().ok()
        }
        for r in routes {
            let (spec_re, spec_im) = (&self.spectra_re[r.kernel], &self.spectra_im[r.kernel]);
            let (fdl_re, fdl_im) = (&self.fdl_re[r.input], &self.fdl_im[r.input]);
            for (p, &slot) in self.slot_of.iter().enumerate() {
                let (ks, xs) = (p * n + j0, slot * n + j0);
                let (Some(a), Some(b), Some(c), Some(d)) = (
                    window::<W>(spec_re, ks),
                    window::<W>(spec_im, ks),
                    window::<W>(fdl_re, xs),
                    window::<W>(fdl_im, xs),
                ) else {
                    continue;
                };
                // The complex product and sum in num-complex's order.
                for k in 0..W {
                    ar[k] += a[k] * c[k] - b[k] * d[k];
                    ai[k] += a[k] * d[k] + b[k] * c[k];
                }
            }
        }
        (ar, ai)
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

    /// Two random kernels of `len` taps.
    fn random_kernels(seed: &mut u64, len: usize) -> Vec<Vec<C64>> {
        (0..2)
            .map(|_| (0..len).map(|_| C64::new(lcg(seed), lcg(seed))).collect())
            .collect()
    }

    /// Largest deviation of `conv` (channels 0, 1, 2 on kernels 0, 1, 1) from the direct
    /// sum over `steps` random slots.
    fn worst_against_direct(
        conv: &mut PartitionedConvolution,
        kernels: &[Vec<C64>],
        steps: usize,
        seed: &mut u64,
    ) -> f64 {
        let kernel_of = [0, 1, 1];
        let xs: Vec<Vec<C64>> = (0..steps)
            .map(|_| (0..3).map(|_| C64::new(lcg(seed), lcg(seed))).collect())
            .collect();
        let mut y = vec![C64::new(0.0, 0.0); 3];
        let mut worst = 0.0_f64;
        for s in 0..steps {
            conv.push(&xs[s], &mut y);
            for c in 0..3 {
                let mut direct = C64::new(0.0, 0.0);
                for (l, tap) in kernels[kernel_of[c]].iter().enumerate().take(s + 1) {
                    direct += tap * xs[s - l][c];
                }
                worst = worst.max((direct - y[c]).norm());
            }
        }
        worst
    }

    #[test]
    fn equals_the_direct_sum() {
        let mut seed = 7;
        for (len, block) in [(1, 4), (5, 8), (37, 4), (100, 8), (64, 16), (3, 1)] {
            let kernels = random_kernels(&mut seed, len);
            let mut conv = PartitionedConvolution::new(&kernels, vec![0, 1, 1], block);
            let worst = worst_against_direct(&mut conv, &kernels, 300, &mut seed);
            assert!(worst < 1e-12, "len {len} block {block}: worst {worst:e}");
        }
    }

    /// Growing partitions (head, 3 x head, then 4x larger blocks) equal the direct sum for
    /// kernels that end inside the head, inside a level, on a level's edge and past it.
    #[test]
    fn growing_partitions_equal_the_direct_sum() {
        let mut seed = 5;
        let cases = [
            (3, 4),
            (4, 4),
            (15, 4),
            (16, 4),
            (17, 4),
            (70, 4),
            (300, 4),
            (41, 2),
        ];
        for (len, head) in cases {
            let kernels = random_kernels(&mut seed, len);
            let mut conv = PartitionedConvolution::growing(&kernels, vec![0, 1, 1], head);
            let blocks = conv.level_blocks();
            assert!(
                blocks.windows(2).all(|w| w[1] == GROWTH * w[0]),
                "{blocks:?}"
            );
            let worst = worst_against_direct(&mut conv, &kernels, 700, &mut seed);
            assert!(
                worst < 1e-12,
                "len {len} head {head} {blocks:?}: worst {worst:e}"
            );
        }
        // The device's kernels: a head of 32, 3 blocks of 32, then blocks of 128.
        let k = vec![vec![C64::new(1.0, 0.0); 1088]];
        let conv = PartitionedConvolution::growing(&k, vec![0], 32);
        assert_eq!(conv.level_blocks(), [32, 128]);
        assert_eq!(conv.levels[1].parts, 8);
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

    /// The AVX path is the plain one compiled for wider registers: the same operations in
    /// the same order, so the same bits (on a processor without AVX both runs are plain).
    #[test]
    fn avx_and_plain_paths_agree_to_the_bit() {
        let mut seed = 3;
        let kernels: Vec<Vec<C64>> = (0..12)
            .map(|k| {
                (0..(70 + 9 * k))
                    .map(|_| C64::new(lcg(&mut seed), lcg(&mut seed)))
                    .collect()
            })
            .collect();
        // Every channel its own kernel; then channels q and 12 - q sharing one, as a
        // device's spatial modes do.
        let own: Vec<usize> = (0..12).collect();
        let shared: Vec<usize> = (0..12).map(|q: usize| q.min(12 - q)).collect();
        for (kernel_of, grow) in [
            (own.clone(), false),
            (shared.clone(), false),
            (shared, true),
        ] {
            let make = |kernel_of: Vec<usize>| {
                if grow {
                    PartitionedConvolution::growing(&kernels, kernel_of, 4)
                } else {
                    PartitionedConvolution::new(&kernels, kernel_of, 16)
                }
            };
            let mut fast = make(kernel_of.clone());
            let mut plain = make(kernel_of);
            plain.avx = false;
            let (mut a, mut b) = (vec![C64::new(0.0, 0.0); 12], vec![C64::new(0.0, 0.0); 12]);
            for _ in 0..400 {
                let x: Vec<C64> = (0..12)
                    .map(|_| C64::new(lcg(&mut seed), lcg(&mut seed)))
                    .collect();
                fast.push(&x, &mut a);
                plain.push(&x, &mut b);
                for (p, q) in a.iter().zip(&b) {
                    assert_eq!(p.re.to_bits(), q.re.to_bits());
                    assert_eq!(p.im.to_bits(), q.im.to_bits());
                }
            }
        }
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
