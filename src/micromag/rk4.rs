//! The classical fixed-step Runge-Kutta method of order 4 (mumax3's `rk4.go`).
//!
//! Four torque evaluations per step, no error estimate: the step size is the
//! solver's fixed dt (shortened only to land on the end of a run). Intermediate
//! stages are not renormalised (that would cost the method its formal order); the
//! solver renormalises |m| after each step.

use super::mesh::VectorField;
use super::stepper::{Stepper, lincomb_on};
use super::torque::Llg;

/// RK4 with its scratch stages (allocated once, at construction).
#[derive(Debug, Clone)]
pub struct Rk4 {
    k: [VectorField; 4],
    tmp: VectorField,
}

impl Rk4 {
    /// An RK4 stepper for fields of `n` cells.
    pub fn new(n: usize) -> Self {
        Rk4 {
            k: std::array::from_fn(|_| VectorField::zeros(n)),
            tmp: VectorField::zeros(n),
        }
    }
}

impl Stepper for Rk4 {
    fn name(&self) -> &'static str {
        "rk4"
    }

    fn error_order(&self) -> Option<u32> {
        None
    }

    fn try_step(
        &mut self,
        llg: &mut Llg,
        m: &VectorField,
        h: f64,
        out: &mut VectorField,
    ) -> Option<f64> {
        let [k1, k2, k3, k4] = &mut self.k;
        let tmp = &mut self.tmp;
        let threads = llg.threads().clone();
        llg.torque(m, k1);
        lincomb_on(&threads, tmp, m, &[(0.5 * h, &*k1)]);
        llg.torque(tmp, k2);
        lincomb_on(&threads, tmp, m, &[(0.5 * h, &*k2)]);
        llg.torque(tmp, k3);
        lincomb_on(&threads, tmp, m, &[(h, &*k3)]);
        llg.torque(tmp, k4);
        let s = h / 6.0;
        lincomb_on(
            &threads,
            out,
            m,
            &[(s, &*k1), (2.0 * s, &*k2), (2.0 * s, &*k3), (s, &*k4)],
        );
        None
    }

    fn accept(&mut self) {}

    fn reset(&mut self) {}
}
