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
