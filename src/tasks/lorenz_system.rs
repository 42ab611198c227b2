//! Lorenz-63 system: the chaotic attractor of the paper's prediction task.
//!
//! ```text
//! dx/dt = sigma (y - x),   dy/dt = x (rho - z) - y,   dz/dt = x y - beta z
//! ```
//!
//! with the classic parameters sigma = 10, rho = 28, beta = 8/3 (Lorenz 1963),
//! integrated with the classic fourth-order Runge-Kutta scheme at the paper's fixed
//! step `dt = 0.025` ([`DT`]). Its largest Lyapunov exponent is about 0.906
//! ([`LYAPUNOV_MAX`]); one Lyapunov time is `1 / 0.906 ~ 1.10` time units.
//!
//! ```
//! use swrc::tasks::lorenz_system::{integrate, random_initial_condition, LorenzParams, DT};
//! let x0 = random_initial_condition(3);
//! let traj = integrate(&LorenzParams::default(), x0, DT, 400);
//! assert_eq!(traj.len(), 401);
//! assert_eq!(traj[0], x0);
//! ```

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The paper's integration step (time units of the Lorenz equations).
pub const DT: f64 = 0.025;

/// Largest Lyapunov exponent of Lorenz-63 at the classic parameters (per time
/// unit), the value the paper uses to convert prediction times to Lyapunov times.
pub const LYAPUNOV_MAX: f64 = 0.906;

/// Length of the transient (time units) that [`random_initial_condition`]
/// integrates away so that the point it returns lies on the attractor.
pub const TRANSIENT_TIME: f64 = 50.0;

/// Parameters of the Lorenz-63 equations; `Default` gives the classic chaotic set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LorenzParams {
    /// Prandtl number (default 10).
    pub sigma: f64,
    /// Rayleigh number ratio (default 28).
    pub rho: f64,
    /// Geometric factor (default 8/3).
    pub beta: f64,
}

impl Default for LorenzParams {
    fn default() -> Self {
        Self {
            sigma: 10.0,
            rho: 28.0,
            beta: 8.0 / 3.0,
        }
    }
}

impl LorenzParams {
    /// Right-hand side of the equations at the state `v = (x, y, z)`.
    pub fn derivative(&self, v: [f64; 3]) -> [f64; 3] {
        let [x, y, z] = v;
        [
            self.sigma * (y - x),
            x * (self.rho - z) - y,
            x * y - self.beta * z,
        ]
    }
}

/// One classic RK4 step of length `dt` from `v`.
pub fn rk4_step(params: &LorenzParams, v: [f64; 3], dt: f64) -> [f64; 3] {
    let shift = |base: [f64; 3], k: [f64; 3], h: f64| {
        [base[0] + h * k[0], base[1] + h * k[1], base[2] + h * k[2]]
    };
    let k1 = params.derivative(v);
    let k2 = params.derivative(shift(v, k1, 0.5 * dt));
    let k3 = params.derivative(shift(v, k2, 0.5 * dt));
    let k4 = params.derivative(shift(v, k3, dt));
    let mut out = v;
    for i in 0..3 {
        out[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    out
}

/// Trajectory of `n_steps` fixed RK4 steps of length `dt` from `x0`.
///
/// Returns `n_steps + 1` points: `x0` first, then the state after each step, so
/// point `k` is the state at time `k * dt`. The integrator never fails; a
/// non-finite `x0` or `dt`, or a step so large that the scheme is unstable,
/// yields non-finite points, which the caller should check for. The paper's
/// step is [`DT`].
pub fn integrate(params: &LorenzParams, x0: [f64; 3], dt: f64, n_steps: usize) -> Vec<[f64; 3]> {
    let mut traj = Vec::with_capacity(n_steps + 1);
    let mut v = x0;
    traj.push(v);
    for _ in 0..n_steps {
        v = rk4_step(params, v, dt);
        traj.push(v);
    }
    traj
}

/// A seeded point on the classic attractor.
///
/// Starts at (1, 1, 1) plus a perturbation uniform in [-1, 1) per component drawn
/// from `ChaCha8Rng::seed_from_u64(seed)`, then integrates a transient of
/// [`TRANSIENT_TIME`] (50 time units, 2000 RK4 steps of [`DT`]) with the default
/// parameters and returns the final state. The same seed gives the same point;
/// different seeds give points spread over the attractor (the transient is about
/// 45 Lyapunov times, far longer than the memory of the start).
pub fn random_initial_condition(seed: u64) -> [f64; 3] {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut v = [1.0; 3];
    for c in &mut v {
        let r: f64 = rng.random();
        *c += 2.0 * r - 1.0;
    }
    let params = LorenzParams::default();
    let steps = (TRANSIENT_TIME / DT).round() as usize;
    for _ in 0..steps {
        v = rk4_step(&params, v, DT);
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    fn norm(v: [f64; 3]) -> f64 {
        (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
    }

    #[test]
    fn one_rk4_step_by_hand() {
        // From (1, 1, 1) with dt = 1/40, exact rational arithmetic gives
        //   k1 = (0, 26, -5/3)
        //   k2 = f(1, 1.325, 0.97916..)   = (3.25, 25.6958333.., -1.2861111..)
        //   k3 = f(1.0406.., 1.3212.., 0.98392..) = (2.8057291.., 26.7924065.., -1.2489247..)
        //   k4 = f(1.0701.., 1.6698.., 0.96877..) = (5.9966693.., 27.2574702.., -0.7964689..)
        //   x1 = x0 + dt/6 (k1 + 2 k2 + 2 k3 + k4)
        let p = LorenzParams::default();
        let v = rk4_step(&p, [1.0, 1.0, 1.0], DT);
        let expected = [1.075450532023112, 1.6593081252041169, 0.9686116362706064];
        for i in 0..3 {
            assert!((v[i] - expected[i]).abs() < 1e-14, "{i}: {}", v[i]);
        }
        let traj = integrate(&p, [1.0, 1.0, 1.0], DT, 1);
        assert_eq!(traj, vec![[1.0, 1.0, 1.0], v]);
    }

    #[test]
    fn fourth_order_convergence() {
        // Halving dt shrinks the error at t = 0.5 by about 2^4 (later times mix in
        // error cancellations that blur the observed order).
        let p = LorenzParams::default();
        let x0 = [1.0, 1.0, 1.0];
        let end = |dt: f64| {
            let n = (0.5 / dt).round() as usize;
            *integrate(&p, x0, dt, n).last().unwrap_or(&x0)
        };
        let fine = end(1.0 / 3200.0);
        let e1 = norm(std::array::from_fn(|i| end(0.01)[i] - fine[i]));
        let e2 = norm(std::array::from_fn(|i| end(0.005)[i] - fine[i]));
        let order = (e1 / e2).log2();
        assert!((order - 4.0).abs() < 0.3, "observed order {order}");
    }

    #[test]
    fn origin_attracts_for_rho_below_one() {
        // For rho < 1 the origin is the only fixed point and globally stable.
        let p = LorenzParams {
            rho: 0.5,
            ..LorenzParams::default()
        };
        let traj = integrate(&p, [5.0, -3.0, 10.0], DT, 2000);
        assert!(norm(traj[2000]) < 1e-6, "{:?}", traj[2000]);
        // Lyapunov function V = x^2/sigma + y^2 + z^2 decreases monotonically.
        let v = |s: [f64; 3]| s[0] * s[0] / p.sigma + s[1] * s[1] + s[2] * s[2];
        assert!(traj.windows(2).all(|w| v(w[1]) <= v(w[0])));
    }

    #[test]
    fn fixed_points_are_stationary() {
        let p = LorenzParams::default();
        let c = (p.beta * (p.rho - 1.0)).sqrt();
        for fp in [[c, c, p.rho - 1.0], [-c, -c, p.rho - 1.0], [0.0; 3]] {
            assert!(norm(p.derivative(fp)) < 1e-12);
            let end = integrate(&p, fp, DT, 10)[10];
            assert!(norm(std::array::from_fn(|i| end[i] - fp[i])) < 1e-10);
        }
    }

    #[test]
    fn initial_condition_on_attractor_and_seeded() {
        let a = random_initial_condition(11);
        assert_eq!(a, random_initial_condition(11));
        assert_ne!(a, random_initial_condition(12));
        // Bounding box of the classic attractor.
        let traj = integrate(&LorenzParams::default(), a, DT, 4000);
        for s in &traj {
            assert!(s[0].abs() < 25.0 && s[1].abs() < 30.0, "{s:?}");
            assert!(s[2] > 0.0 && s[2] < 55.0, "{s:?}");
        }
        // Points drift far from their start: chaos, not a fixed point or cycle.
        assert!(norm(a) > 1.0);
    }

    #[test]
    fn largest_lyapunov_exponent() {
        // Benettin: a reference and a companion trajectory d0 apart; after every
        // step, accumulate ln(d / d0) and rescale the companion back to d0.
        let p = LorenzParams::default();
        let d0 = 1e-8;
        let mut a = random_initial_condition(1);
        let mut b = [a[0] + d0, a[1], a[2]];
        let total_time = 2000.0;
        let n = (total_time / DT).round() as usize;
        let mut sum_log = 0.0;
        for _ in 0..n {
            a = rk4_step(&p, a, DT);
            b = rk4_step(&p, b, DT);
            let diff: [f64; 3] = std::array::from_fn(|i| b[i] - a[i]);
            let d = norm(diff);
            sum_log += (d / d0).ln();
            b = std::array::from_fn(|i| a[i] + diff[i] * d0 / d);
        }
        let lambda = sum_log / (n as f64 * DT);
        assert!(
            (lambda - LYAPUNOV_MAX).abs() < 0.05,
            "lambda_max = {lambda}"
        );
    }
}
