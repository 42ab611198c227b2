//! The paper's response functions G_ij(t) (Methods, `green.function`) and their exact
//! integrals over the theta slots of a piecewise-constant input.
//!
//! Everything here is in the theory's reduced units: time in tau0 = 1/(gamma mu0 Ms),
//! length in the exchange length l0, field in Ms. With p = alpha + i and the reduced field
//! h = H0/Ms - 1, the kernels are (prefactors as printed, so G_ii(0) = 1/(2 pi)):
//!
//! * exchange, `Giiexchange`: (1/2pi) e^{-h p t} (1 - e^{-a^2 / (4 p t)})
//! * exchange, `Gijexchange`: (a^2/2pi) e^{-h p t} e^{-R^2 / (4 p t)} / (2 p t)
//! * dipole, `Giidipole`: (1/2pi) e^{-h p t} (s - 1)/s, s = sqrt(1 + a^2 / (q p t)^2), q = d/4
//! * dipole, `Gijdipole`: (a^2/2pi) e^{-h p t} / ((q p t)^2 (1 + R^2/(q p t)^2)^{3/2})
//! * Gaussian, `Greenfunction.Gaussian`: exp(-(t - R/v)^2 / (2 w^2)) (real)
//!
//! The dipole kernels have a near-singular front at t = R / q (the wave arriving at speed
//! q = d/4, i.e. gamma mu0 Ms d / 4 in SI) whose width is ~alpha t: point sampling misses it,
//! so each slot integral K\[l\] = int_{l theta}^{(l+1) theta} G(t) dt is computed by adaptive
//! Gauss-Kronrod quadrature with the front as a breakpoint. The exchange kernels oscillate
//! without bound as t -> 0 (phase R^2/(4t)); on [0, 1] they are integrated in u = 1/t, where
//! the oscillation is uniform, with the tail beyond u = U taken by integration by parts.

use super::quadrature::{Tolerance, integrate};
use crate::{Error, Result};
use num_complex::Complex64 as C64;
use std::f64::consts::PI;
use std::sync::atomic::{AtomicUsize, Ordering as AtomicOrdering};

/// Which response function the device uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum KernelKind {
    /// Exchange-dominated propagation (`Giiexchange`, `Gijexchange`).
    Exchange,
    /// Dipole-dominated forward-volume waves (`Giidipole`, `Gijdipole`): the default.
    Dipole,
    /// A Gaussian pulse travelling at `speed` (m/s) with time width `width` (s).
    Gaussian {
        /// Propagation speed of the pulse, m/s.
        speed: f64,
        /// Time width of the pulse, s.
        width: f64,
    },
}

impl KernelKind {
    /// The name used on the command line and in outputs.
    pub fn name(&self) -> &'static str {
        match self {
            KernelKind::Exchange => "exchange",
            KernelKind::Dipole => "dipole",
            KernelKind::Gaussian { .. } => "gaussian",
        }
    }
}

/// One response function G(t) between two contacts a distance `r` apart (reduced units).
#[derive(Debug, Clone, Copy)]
pub struct PairKernel {
    kind: KernelKind,
    /// h p = h (alpha + i).
    hp: C64,
    p: C64,
    /// Contact radius a / l0.
    a: f64,
    /// Distance R / l0.
    r: f64,
    /// Dipole front speed q = d / (4 l0) in l0 per tau0.
    q: f64,
    /// Gaussian centre R/v and width w, in tau0.
    centre: f64,
    width: f64,
}

impl PairKernel {
    /// A kernel in reduced units: `h` reduced field, `alpha` damping, `a`, `r` and `d`
    /// contact radius, distance and thickness in l0; for the Gaussian, `centre` and `width`
    /// in tau0.
    pub fn new(
        kind: KernelKind,
        h: f64,
        alpha: f64,
        a: f64,
        r: f64,
        d: f64,
        centre: f64,
        width: f64,
    ) -> Self {
        let p = C64::new(alpha, 1.0);
        PairKernel {
            kind,
            hp: p * h,
            p,
            a,
            r,
            q: d / 4.0,
            centre,
            width,
        }
    }

    fn is_self(&self) -> bool {
        self.r == 0.0
    }

    /// G(t) at reduced time t >= 0 (the limits at t = 0 are returned at t = 0).
    pub fn eval(&self, t: f64) -> C64 {
        match self.kind {
            KernelKind::Gaussian { .. } => {
                let x = (t - self.centre) / self.width;
                C64::new((-0.5 * x * x).exp(), 0.0)
            }
            _ if t <= 0.0 => {
                if self.is_self() {
                    C64::new(1.0 / (2.0 * PI), 0.0)
                } else {
                    C64::new(0.0, 0.0)
                }
            }
            KernelKind::Exchange => {
                let decay = (-self.hp * t).exp();
                let pt = self.p * t;
                if self.is_self() {
                    decay * (1.0 - (-(self.a * self.a) / (4.0 * pt)).exp()) / (2.0 * PI)
                } else {
                    decay * (-(self.r * self.r) / (4.0 * pt)).exp() * (self.a * self.a)
                        / (2.0 * PI * 2.0 * pt)
                }
            }
            KernelKind::Dipole => {
                let decay = (-self.hp * t).exp();
                let z = self.p * (self.q * t);
                let z2 = z * z;
                if self.is_self() {
                    // (s - 1)/s with s - 1 = x/(s + 1): no cancellation once x = a^2/z^2 << 1.
                    let x = self.a * self.a / z2;
                    let s = principal_sqrt(1.0 + x);
                    decay * x / ((s + 1.0) * s) / (2.0 * PI)
                } else {
                    let w = 1.0 + self.r * self.r / z2;
                    // w^{3/2} on the principal branch: w sqrt(w) = exp(1.5 Log w). Im w < 0
                    // for every t > 0 (alpha > 0), so the branch is continuous in t.
                    decay * (self.a * self.a) / (2.0 * PI * z2 * w * principal_sqrt(w))
                }
            }
        }
    }

    /// Times where G is near-singular or peaked (breakpoints for the quadrature).
    fn fronts(&self) -> Vec<f64> {
        match self.kind {
            KernelKind::Dipole => {
                let reach = if self.is_self() { self.a } else { self.r };
                vec![reach / self.q]
            }
            KernelKind::Gaussian { .. } => {
                let c = self.centre;
                let w = self.width;
                vec![c - 8.0 * w, c - 2.0 * w, c, c + 2.0 * w, c + 8.0 * w]
            }
            KernelKind::Exchange => vec![],
        }
    }

    /// int_{t0}^{t1} G(t) dt, exact to ~1e-11 relative (adaptive quadrature).
    ///
    /// # Errors
    /// [`Error::Numerical`] if the quadrature cannot meet its tolerance.
    pub fn integral(&self, t0: f64, t1: f64) -> Result<C64> {
        if t1 <= t0 {
            return Ok(C64::new(0.0, 0.0));
        }
        match self.kind {
            KernelKind::Exchange => self.exchange_integral(t0, t1),
            _ => {
                // About one precession period per initial panel (15 points resolve it to
                // round-off); the bisection refines wherever the estimate asks for it.
                let panels = 1 + ((t1 - t0) * self.hp.im.abs() / (2.0 * PI)).ceil() as usize;
                self.quad(
                    &|t| self.eval(t),
                    (t0, t1),
                    &self.fronts(),
                    panels,
                    (t0, t1),
                )
            }
        }
    }

    /// Adaptive quadrature of `f` over [a, b] in the integration variable (t, or u = 1/t
    /// for the exchange head); `slot` is the t-interval, for the error message.
    fn quad<F: Fn(f64) -> C64>(
        &self,
        f: &F,
        (a, b): (f64, f64),
        brk: &[f64],
        panels: usize,
        slot: (f64, f64),
    ) -> Result<C64> {
        let tol = Tolerance {
            abs: 1e-15,
            rel: 1e-11,
            // Room to refine beyond the initial panels, however many oscillations they cover.
            max_pieces: panels + 50_000,
        };
        let q = integrate(f, a, b, brk, panels, tol);
        // Accept what is accurate relative to the slot's value or, for slots whose integral
        // nearly cancels, relative to the kernel scale (|G| <= O(1) per tau0) over the slot.
        let accept = (1e-9 * q.value.norm()).max(1e-12 * (slot.1 - slot.0));
        if !q.converged && q.error > accept {
            return Err(Error::numerical(
                "response kernel slot integral",
                format!(
                    "{} kernel, R = {:.3} l0, slot t in [{}, {}] tau0: error estimate {:e} for value {:e}",
                    self.kind.name(),
                    self.r,
                    slot.0,
                    slot.1,
                    q.error,
                    q.value.norm(),
                ),
            ));
        }
        Ok(q.value)
    }

    /// Exchange kernels are written as A e^{-h p t} e^{-c/t} t^{-n} (+ for G_ii the plain
    /// decay (1/2pi) e^{-h p t}, integrated in closed form).
    fn exchange_integral(&self, t0: f64, t1: f64) -> Result<C64> {
        let (amp, c, n, plain) = if self.is_self() {
            let plain = ((-self.hp * t0).exp() - (-self.hp * t1).exp()) / self.hp / (2.0 * PI);
            (
                C64::new(-1.0 / (2.0 * PI), 0.0),
                self.a * self.a / (4.0 * self.p),
                0,
                plain,
            )
        } else {
            (
                self.a * self.a / (4.0 * PI * self.p),
                self.r * self.r / (4.0 * self.p),
                1,
                C64::new(0.0, 0.0),
            )
        };
        let hp = self.hp;
        let f = move |t: f64| -> C64 {
            if t <= 0.0 {
                return C64::new(0.0, 0.0);
            }
            amp * (-hp * t - c / t).exp() * t.powi(-n)
        };
        let t_split = 1.0_f64.min(t1);
        let mut total = plain;
        if t1 > t_split.max(t0) {
            let a = t0.max(t_split);
            // Phase of e^{-c/t}: |Im c| / t; count its turns to seed the panels.
            let turns = c.im.abs() * (1.0 / a - 1.0 / t1) / (2.0 * PI)
                + (t1 - a) * hp.im.abs() / (2.0 * PI);
            total += self.quad(
                &f,
                (a, t1),
                &[],
                2 + (2.0 * turns).ceil() as usize,
                (t0, t1),
            )?;
        }
        if t0 < t_split {
            total += self.exchange_head(amp, c, n, t0, t_split)?;
        }
        Ok(total)
    }

    /// int_{t0}^{t1} A e^{-h p t - c/t} t^{-n} dt for t1 <= 1, in u = 1/t:
    /// int_{1/t1}^{1/t0} A e^{-h p/u - c u} u^{n-2} du (t0 = 0: up to infinity).
    fn exchange_head(&self, amp: C64, c: C64, n: i32, t0: f64, t1: f64) -> Result<C64> {
        let hp = self.hp;
        let m = n - 2;
        let g = move |u: f64| -> C64 { amp * (-hp / u).exp() * u.powi(m) };
        let f = move |u: f64| -> C64 { g(u) * (-c * u).exp() };
        let u0 = 1.0 / t1;
        // Beyond U the integrand is e^{-c u} times a slowly varying g: integrate by parts.
        let u_far = if c.re > 0.0 {
            (46.0 / c.re).min(2000.0)
        } else {
            2000.0
        };
        let u1 = if t0 > 0.0 {
            (1.0 / t0).min(u_far.max(u0))
        } else {
            u_far.max(u0)
        };
        let turns = (u1 - u0) * c.im.abs() / (2.0 * PI);
        let mut total = self.quad(
            &f,
            (u0, u1),
            &[],
            2 + (1.5 * turns).ceil() as usize,
            (t0, t1),
        )?;
        if t0 == 0.0 || 1.0 / t0 > u1 {
            let big_u = u1;
            let gu = g(big_u);
            let r1 = hp / (big_u * big_u) + m as f64 / big_u;
            let d1 = gu * r1;
            let d2 = gu * (r1 * r1 - 2.0 * hp / big_u.powi(3) - m as f64 / (big_u * big_u));
            let tail = (-c * big_u).exp() * (gu / c + d1 / (c * c) + d2 / (c * c * c));
            total += tail;
            if t0 > 0.0 {
                // Remove the part beyond 1/t0 (negligible in practice; kept for exactness).
                let big_v = 1.0 / t0;
                let gv = g(big_v);
                let r1 = hp / (big_v * big_v) + m as f64 / big_v;
                total -= (-c * big_v).exp() * (gv / c + gv * r1 / (c * c));
            }
        }
        Ok(total)
    }
}

/// Slot integrals of every distance class, truncated where they become negligible.
#[derive(Debug, Clone)]
pub struct SlotKernels {
    /// Distance of each class, in m (class 0 is the contact itself).
    pub distances: Vec<f64>,
    /// taps\[c\]\[l\] = int_{l theta}^{(l+1) theta} G_c(t) dt, reduced units (tau0).
    pub taps: Vec<Vec<C64>>,
    /// Relative cut-off on |K| that set the history length.
    pub rel_cutoff: f64,
    /// Estimated L1 mass of the truncated tail, relative to the kept L1 mass.
    pub tail_rel_l1: f64,
    /// True when the history hit `max_slots` before the cut-off.
    pub capped: bool,
}

impl SlotKernels {
    /// History length in slots.
    pub fn len(&self) -> usize {
        self.taps.first().map_or(0, Vec::len)
    }

    /// True when there are no taps.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The principal square root, in the algebraic form (|z|, then real square roots):
/// the same branch as `C64::sqrt` (cut along the negative real axis), without its polar
/// detour through atan2, sin and cos, which made up a third of the kernels' set-up time;
/// no cancellation on either half-plane.
fn principal_sqrt(z: C64) -> C64 {
    let (x, y) = (z.re, z.im);
    if x == 0.0 && y == 0.0 {
        return C64::new(0.0, y);
    }
    // |z| without hypot's care where squaring cannot overflow or underflow.
    let big = x.abs().max(y.abs());
    let r = if big > 1e-150 && big < 1e150 {
        (x * x + y * y).sqrt()
    } else {
        x.hypot(y)
    };
    if x >= 0.0 {
        let t = (0.5 * (r + x)).sqrt();
        C64::new(t, y / (2.0 * t))
    } else {
        let t = (0.5 * (r - x)).sqrt();
        C64::new(y.abs() / (2.0 * t), t.copysign(y))
    }
}

/// Threads of the kernel set-up (0: the default, two).
static SETUP_THREADS: AtomicUsize = AtomicUsize::new(0);

/// Sets how many threads compute the slot integrals (0 restores the default, two); the
/// taps are the same for every count. Benchmarks use it for their 1-thread figures.
pub fn set_setup_threads(threads: usize) {
    SETUP_THREADS.store(threads.min(64), AtomicOrdering::Relaxed);
}

/// Threads of the kernel set-up: [`set_setup_threads`], or two.
pub fn setup_threads() -> usize {
    match SETUP_THREADS.load(AtomicOrdering::Relaxed) {
        0 => 2,
        n => n,
    }
}

/// Computes the slot integrals for the given pair kernels (one per class), slot length
/// `theta` (tau0), keeping slots until every class has stayed below `rel_cutoff` times the
/// largest |K| for 16 slots past the last front, or until `max_slots`.
///
/// # Errors
/// Propagates quadrature failures.
pub fn slot_kernels(
    classes: &[PairKernel],
    distances: Vec<f64>,
    theta: f64,
    rel_cutoff: f64,
    max_slots: usize,
) -> Result<SlotKernels> {
    const RUN: usize = 16;
    let last_front = classes
        .iter()
        .flat_map(|k| k.fronts())
        .fold(0.0_f64, f64::max);
    let mut taps: Vec<Vec<C64>> = vec![Vec::new(); classes.len()];
    let mut largest = 0.0_f64;
    let mut quiet = 0usize;
    let mut l = 0usize;
    let mut capped = false;
    // Slots are computed in chunks, the (class, slot) integrals of a chunk dealt out in
    // turn to the set-up threads: they are independent, so the taps do not depend on the
    // thread count, and this is most of a device's set-up time.
    const CHUNK: usize = 64;
    let threads = setup_threads();
    'outer: loop {
        let jobs = classes.len() * CHUNK;
        let integral = |job: usize| {
            let (c, j) = (job / CHUNK, l + job % CHUNK);
            classes[c].integral(j as f64 * theta, (j + 1) as f64 * theta)
        };
        let mut values: Vec<Result<C64>> = if threads <= 1 {
            (0..jobs).map(integral).collect()
        } else {
            let parts: Vec<Vec<Result<C64>>> = std::thread::scope(|s| {
                let handles: Vec<_> = (0..threads)
                    .map(|t| s.spawn(move || (t..jobs).step_by(threads).map(integral).collect()))
                    .collect();
                handles
                    .into_iter()
                    .map(|h| {
                        h.join().unwrap_or_else(|_| {
                            vec![Err(Error::numerical("slot integral", "worker panicked"))]
                        })
                    })
                    .collect()
            });
            let mut out = Vec::with_capacity(jobs);
            let mut iters: Vec<_> = parts.into_iter().map(Vec::into_iter).collect();
            for job in 0..jobs {
                match iters[job % threads].next() {
                    Some(v) => out.push(v),
                    None => out.push(Err(Error::numerical("slot integral", "worker panicked"))),
                }
            }
            out
        };
        let chunk: Vec<Result<Vec<C64>>> = (0..classes.len())
            .map(|_| values.drain(..CHUNK).collect())
            .collect();
        let chunk: Vec<Vec<C64>> = chunk.into_iter().collect::<Result<_>>()?;
        for j in 0..CHUNK {
            let t0 = l as f64 * theta;
            let mut slot_max = 0.0_f64;
            for (c, values) in chunk.iter().enumerate() {
                let v = values[j];
                slot_max = slot_max.max(v.norm());
                taps[c].push(v);
            }
            largest = largest.max(slot_max);
            l += 1;
            if t0 > last_front && slot_max < rel_cutoff * largest {
                quiet += 1;
                if quiet >= RUN {
                    break 'outer;
                }
            } else {
                quiet = 0;
            }
            if l >= max_slots {
                capped = true;
                break 'outer;
            }
        }
    }
    let keep = if capped { l } else { l - RUN };
    for t in &mut taps {
        t.truncate(keep.max(1));
    }
    // The cut-off is relative to the largest slot, which a near-singular front can make
    // huge (alpha -> 0): then the slowly decaying body falls under the cut-off within a
    // few slots while most of the kernel's mass lies beyond. So the history also grows
    // until the estimated dropped mass is within MAX_TAIL_REL_L1, and a kernel that
    // would need more than `max_slots` for that is refused.
    let mut tail_rel_l1 = tail_estimate(classes, &taps, theta);
    while tail_rel_l1 > MAX_TAIL_REL_L1 && !capped {
        let have = taps[0].len();
        let Some(need) = slots_for_tail(classes, &taps, theta, max_slots) else {
            return Err(tail_error(classes, &taps, theta, max_slots, tail_rel_l1));
        };
        let target = need.max(have + CHUNK).min(max_slots);
        let more = extend_taps(classes, &mut taps, theta, have, target)?;
        capped = more >= max_slots;
        tail_rel_l1 = tail_estimate(classes, &taps, theta);
    }
    if tail_rel_l1 > MAX_TAIL_REL_L1 {
        return Err(tail_error(classes, &taps, theta, max_slots, tail_rel_l1));
    }
    Ok(SlotKernels {
        distances,
        taps,
        rel_cutoff,
        tail_rel_l1,
        capped,
    })
}

/// Largest estimated L1 mass of the dropped kernel tail relative to the kept mass: it
/// bounds the relative error of every output that the truncation causes.
pub const MAX_TAIL_REL_L1: f64 = 1e-4;

/// Slot integrals `from..to` of every class appended to `taps`; returns the new length.
fn extend_taps(
    classes: &[PairKernel],
    taps: &mut [Vec<C64>],
    theta: f64,
    from: usize,
    to: usize,
) -> Result<usize> {
    for (k, t) in classes.iter().zip(taps.iter_mut()) {
        for j in from..to {
            t.push(k.integral(j as f64 * theta, (j + 1) as f64 * theta)?);
        }
    }
    Ok(to)
}

/// The error for a kernel whose tail does not fit in `max_slots`.
fn tail_error(
    classes: &[PairKernel],
    taps: &[Vec<C64>],
    theta: f64,
    max_slots: usize,
    tail_rel_l1: f64,
) -> Error {
    let at_cap = tail_at(classes, taps, theta, max_slots);
    let alpha = classes.first().map_or(f64::NAN, |k| k.p.re);
    Error::invalid(
        "alpha",
        format!("{alpha:e}"),
        &format!(
            "a damping whose response kernel fits the kept history: cutting it after {} \
             slots drops {tail_rel_l1:.2e} of its L1 mass (bound {MAX_TAIL_REL_L1:e}), and \
             even {max_slots} slots (max_history_slots) would drop {at_cap:.2e}; raise alpha \
             or theta (docs/LIMITS.md)",
            taps.first().map_or(0, Vec::len)
        ),
    )
}

/// Envelope of the late kernel of class `k` whose kept taps are `t`: the exponent n of
/// |G| ~ C e^{-alpha h t} t^{-n} (2 dipole, 1 exchange; `None` for the Gaussian, which
/// ends after its last front), the largest |K| of the last slots, and the decay per slot.
fn envelope(k: &PairKernel, t: &[C64], theta: f64) -> Option<(f64, f64, f64)> {
    let n = match k.kind {
        KernelKind::Dipole => 2.0,
        KernelKind::Exchange => 1.0,
        KernelKind::Gaussian { .. } => return None,
    };
    let last = t[t.len().saturating_sub(RUN_ENVELOPE)..]
        .iter()
        .map(|v| v.norm())
        .fold(0.0, f64::max);
    Some((n, last, k.hp.re * theta))
}

/// Estimated tail mass beyond `len` slots relative to the kept mass, extrapolating each
/// class's envelope from its kept taps (the kept mass is not extrapolated: this
/// overestimates for `len` beyond the taps, so it is safe for sizing).
fn tail_at(classes: &[PairKernel], taps: &[Vec<C64>], theta: f64, len: usize) -> f64 {
    let mut kept = 0.0;
    let mut tail = 0.0;
    for (k, t) in classes.iter().zip(taps) {
        kept += t.iter().map(|v| v.norm()).sum::<f64>();
        let Some((n, last, decay)) = envelope(k, t, theta) else {
            continue;
        };
        let t0 = t.len() as f64 - 0.5;
        let t1 = (len.max(t.len()) as f64) - 0.5;
        let at = last * (t0 / t1).powf(n) * (-decay * (t1 - t0)).exp();
        tail += envelope_tail(at, t1, n, decay);
    }
    if kept > 0.0 { tail / kept } else { 0.0 }
}

/// Tail L1 mass beyond the kept slots relative to the kept mass, from the late-time
/// envelope |G| ~ C e^{-alpha h t} t^{-n} (n = 2 dipole, 1 exchange) fitted to the last slots.
fn tail_estimate(classes: &[PairKernel], taps: &[Vec<C64>], theta: f64) -> f64 {
    tail_at(classes, taps, theta, 0)
}

/// sum_{j >= 1} a (T/(T+j))^n e^{-d j} <= a int_0^inf (T/(T+x))^n e^{-d x} dx
/// = a T e^{dT} E_n(dT) (the summand decreases in j): an upper bound, infinite for an
/// undamped 1/t envelope.
fn envelope_tail(a: f64, big_t: f64, n: f64, d: f64) -> f64 {
    if a == 0.0 {
        return 0.0;
    }
    a * big_t * scaled_expint(n as u32, d * big_t)
}

/// e^x E_n(x) for n >= 1, x >= 0 (E_n the exponential integral; series for x <= 1,
/// continued fraction beyond, as in Numerical Recipes' `expint`).
fn scaled_expint(n: u32, x: f64) -> f64 {
    const EULER: f64 = 0.577_215_664_901_532_9;
    const EPS: f64 = 1e-15;
    if x <= 0.0 || !x.is_finite() {
        return if x <= 0.0 && n > 1 {
            1.0 / (n - 1) as f64
        } else if x <= 0.0 {
            f64::INFINITY
        } else {
            0.0
        };
    }
    let nm1 = n as i64 - 1;
    if x > 1.0 {
        let mut b = x + n as f64;
        let mut c = 1.0 / 1e-300;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..10_000 {
            let an = -(i as f64) * (nm1 as f64 + i as f64);
            b += 2.0;
            d = 1.0 / (an * d + b);
            c = b + an / c;
            let del = c * d;
            h *= del;
            if (del - 1.0).abs() < EPS {
                break;
            }
        }
        return h;
    }
    let mut ans = if nm1 != 0 {
        1.0 / nm1 as f64
    } else {
        -x.ln() - EULER
    };
    let mut fact = 1.0;
    for i in 1..1000_i64 {
        fact *= -x / i as f64;
        let del = if i != nm1 {
            -fact / (i - nm1) as f64
        } else {
            let psi = -EULER + (1..=nm1).map(|k| 1.0 / k as f64).sum::<f64>();
            fact * (-x.ln() + psi)
        };
        ans += del;
        if del.abs() < ans.abs() * EPS {
            break;
        }
    }
    ans * x.exp()
}

/// Smallest history length (<= `max_slots`) whose estimated tail is within
/// [`MAX_TAIL_REL_L1`], `None` when even `max_slots` is not enough.
fn slots_for_tail(
    classes: &[PairKernel],
    taps: &[Vec<C64>],
    theta: f64,
    max_slots: usize,
) -> Option<usize> {
    let have = taps.first().map_or(0, Vec::len);
    if tail_at(classes, taps, theta, max_slots) > MAX_TAIL_REL_L1 {
        return None;
    }
    let (mut lo, mut hi) = (have, max_slots);
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if tail_at(classes, taps, theta, mid) > MAX_TAIL_REL_L1 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(hi)
}

const RUN_ENVELOPE: usize = 8;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::Material;

    fn default_kernel(kind: KernelKind, r_nm: f64) -> PairKernel {
        let m = Material::default();
        let l0 = m.exchange_length();
        PairKernel::new(
            kind,
            m.reduced_field(),
            m.alpha,
            20e-9 / l0,
            r_nm * 1e-9 / l0,
            m.thickness / l0,
            0.0,
            1.0,
        )
    }

    /// The set-up deals its integrals to threads; the taps must not depend on how many.
    #[test]
    fn taps_do_not_depend_on_the_thread_count() {
        let classes: Vec<PairKernel> = [0.0, 100.0, 190.0]
            .iter()
            .map(|&r| default_kernel(KernelKind::Dipole, r))
            .collect();
        let theta = 0.2e-9 / Material::default().tau0();
        let taps = |threads: usize| {
            set_setup_threads(threads);
            let k = slot_kernels(&classes, vec![0.0, 1.0, 2.0], theta, 1e-6, 1 << 16).unwrap();
            set_setup_threads(0);
            k.taps
        };
        let bits = |t: Vec<Vec<C64>>| -> Vec<(u64, u64)> {
            t.iter()
                .flatten()
                .map(|v| (v.re.to_bits(), v.im.to_bits()))
                .collect()
        };
        let one = bits(taps(1));
        assert!(one.len() > 3 * 64, "{} taps", one.len());
        assert_eq!(one, bits(taps(2)));
        assert_eq!(one, bits(taps(3)));
    }

    #[test]
    fn scaled_expint_matches_the_exponential_integral() {
        // E_n(x) by quadrature of int_0^1 e^{-x/u} u^{n-2} du (midpoint, 2e5 points).
        for (n, x, en) in [
            (1, 0.1, 1.822_923_958_420_269),
            (1, 1.0, 0.219_383_934_395_521),
            (1, 5.0, 0.001_148_295_591_247),
            (2, 0.5, 0.326_643_862_324_241),
            (2, 1.0, 0.148_495_506_775_536),
            (2, 3.0, 0.010_641_925_085_117),
        ] {
            let got = scaled_expint(n, x) * (-x).exp();
            assert!(
                (got - en).abs() < 1e-9 * en,
                "E_{n}({x}) = {got}, want {en}"
            );
        }
        assert_eq!(scaled_expint(2, 0.0), 1.0);
        assert!(scaled_expint(1, 0.0).is_infinite());
    }

    #[test]
    fn envelope_tail_bounds_the_sum_it_stands_for() {
        for (n, d) in [(2.0, 1e-3), (2.0, 0.0), (1.0, 1e-2), (1.0, 1e-5)] {
            let (a, big_t) = (3.0, 100.0);
            let sum: f64 = (1..20_000_000)
                .map(|j| a * (big_t / (big_t + j as f64)).powf(n) * (-d * j as f64).exp())
                .sum();
            let bound = envelope_tail(a, big_t, n, d);
            // An upper bound, by less than the first term (plus the sum's own cut at 2e7).
            let cut = 1e-4 * sum;
            assert!(
                bound >= sum - cut && bound <= sum + a + cut,
                "n {n} d {d}: {bound} vs {sum}"
            );
        }
    }

    #[test]
    fn limits_as_printed() {
        for kind in [KernelKind::Dipole, KernelKind::Exchange] {
            let g = default_kernel(kind, 0.0);
            let g0 = g.eval(1e-9);
            assert!(
                (g0 - C64::new(1.0 / (2.0 * PI), 0.0)).norm() < 1e-6,
                "{kind:?} G_ii(0) = {g0}"
            );
            let gij = default_kernel(kind, 191.3).eval(1e-9);
            assert!(gij.norm() < 1e-6, "{kind:?} G_ij(0) = {gij}");
            // decay at long times (1e6 tau0 ~ 4.5 us)
            assert!(default_kernel(kind, 0.0).eval(1e6).norm() < 1e-12);
            assert!(default_kernel(kind, 191.3).eval(1e6).norm() < 1e-12);
        }
    }
}
