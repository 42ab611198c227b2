//! The adaptive Dormand-Prince RK5(4) method with FSAL (mumax3's `rk45dp.go`,
//! mumax3's default solver).
//!
//! Six new torque evaluations per accepted step: the seventh stage is the derivative at
//! the 5th-order solution and is reused as the first stage of the next step ("first
//! same as last"). The error estimate is mumax3's: the largest vector norm, over
//! the cells, of the difference between the 5th- and 4th-order solutions,
//! `err = h max_i |sum_s (b_s - b*_s) k_s(i)|` (dimensionless, a change of m). The
//! step controller is the solver's ([`super::solver`]). The 5th-order solution is
//! propagated. Intermediate stages are not renormalised.
//!
//! The cached first stage is invalid whenever m or the right-hand side changes
//! outside a step (a new current density, a new field): the solver calls
//! [`Stepper::reset`] then. Between steps it is the only state: a checkpoint keeps it
//! ([`Stepper::cached_stage`]), since the derivative at the renormalised m would differ
//! in the last bits.

use super::mesh::VectorField;
use super::stepper::{Stepper, lincomb_on, max_vec_norm_lincomb_on};
use super::torque::Llg;

// Butcher tableau of Dormand & Prince (1980), RK5(4)7FM.
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
/// 5th-order weights (also row 7 of the tableau).
const B1: f64 = 35.0 / 384.0;
const B3: f64 = 500.0 / 1113.0;
const B4: f64 = 125.0 / 192.0;
const B5: f64 = -2187.0 / 6784.0;
const B6: f64 = 11.0 / 84.0;
/// 4th-order (embedded) weights.
const BS1: f64 = 5179.0 / 57600.0;
const BS3: f64 = 7571.0 / 16695.0;
const BS4: f64 = 393.0 / 640.0;
const BS5: f64 = -92097.0 / 339200.0;
const BS6: f64 = 187.0 / 2100.0;
const BS7: f64 = 1.0 / 40.0;

/// Dormand-Prince RK45 with its scratch stages (allocated once, at construction).
#[derive(Debug, Clone)]
pub struct Rk45 {
    /// Stages k1 ... k7.
    k: [VectorField; 7],
    tmp: VectorField,
    /// Whether `k[0]` holds the derivative at the current m (FSAL).
    k1_valid: bool,
}

impl Rk45 {
    /// A Dormand-Prince stepper for fields of `n` cells.
    pub fn new(n: usize) -> Self {
        Rk45 {
            k: std::array::from_fn(|_| VectorField::zeros(n)),
            tmp: VectorField::zeros(n),
            k1_valid: false,
        }
    }
}

impl Stepper for Rk45 {
    fn name(&self) -> &'static str {
        "rk45"
    }

    fn error_order(&self) -> Option<u32> {
        Some(5)
    }

    fn try_step(
        &mut self,
        llg: &mut Llg,
        m: &VectorField,
        h: f64,
        out: &mut VectorField,
    ) -> Option<f64> {
        let [k1, k2, k3, k4, k5, k6, k7] = &mut self.k;
        let tmp = &mut self.tmp;
        let threads = llg.threads().clone();
        if !self.k1_valid {
            llg.torque(m, k1);
            self.k1_valid = true;
        }
        lincomb_on(&threads, tmp, m, &[(A21 * h, &*k1)]);
        llg.torque(tmp, k2);
        lincomb_on(&threads, tmp, m, &[(A31 * h, &*k1), (A32 * h, &*k2)]);
        llg.torque(tmp, k3);
        lincomb_on(
            &threads,
            tmp,
            m,
            &[(A41 * h, &*k1), (A42 * h, &*k2), (A43 * h, &*k3)],
        );
        llg.torque(tmp, k4);
        lincomb_on(
            &threads,
            tmp,
            m,
            &[
                (A51 * h, &*k1),
                (A52 * h, &*k2),
                (A53 * h, &*k3),
                (A54 * h, &*k4),
            ],
        );
        llg.torque(tmp, k5);
        lincomb_on(
            &threads,
            tmp,
            m,
            &[
                (A61 * h, &*k1),
                (A62 * h, &*k2),
                (A63 * h, &*k3),
                (A64 * h, &*k4),
                (A65 * h, &*k5),
            ],
        );
        llg.torque(tmp, k6);
        lincomb_on(
            &threads,
            out,
            m,
            &[
                (B1 * h, &*k1),
                (B3 * h, &*k3),
                (B4 * h, &*k4),
                (B5 * h, &*k5),
                (B6 * h, &*k6),
            ],
        );
        llg.torque(out, k7);
        let err = h * max_vec_norm_lincomb_on(
            &threads,
            &[
                (B1 - BS1, &*k1),
                (B3 - BS3, &*k3),
                (B4 - BS4, &*k4),
                (B5 - BS5, &*k5),
                (B6 - BS6, &*k6),
                (-BS7, &*k7),
            ],
        );
        Some(err)
    }

    fn accept(&mut self) {
        // FSAL: the last stage is the first of the next step.
        let (first, rest) = self.k.split_at_mut(1);
        std::mem::swap(&mut first[0], &mut rest[5]);
        self.k1_valid = true;
    }

    fn reset(&mut self) {
        self.k1_valid = false;
    }

    fn cached_stage(&self) -> Option<&VectorField> {
        self.k1_valid.then_some(&self.k[0])
    }

    fn restore_cached_stage(&mut self, stage: Option<&VectorField>) {
        match stage {
            Some(k1) if k1.len() == self.k[0].len() => {
                self.k[0].copy_from(k1);
                self.k1_valid = true;
            }
            _ => self.k1_valid = false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tableau_is_consistent() {
        // Row sums equal the nodes c = (1/5, 3/10, 4/5, 8/9, 1); both weight sets sum to 1.
        let rows = [
            (A21, 1.0 / 5.0),
            (A31 + A32, 3.0 / 10.0),
            (A41 + A42 + A43, 4.0 / 5.0),
            (A51 + A52 + A53 + A54, 8.0 / 9.0),
            (A61 + A62 + A63 + A64 + A65, 1.0),
        ];
        for (s, c) in rows {
            assert!((s - c).abs() < 1e-14, "{s} vs {c}");
        }
        assert!((B1 + B3 + B4 + B5 + B6 - 1.0).abs() < 1e-14);
        assert!((BS1 + BS3 + BS4 + BS5 + BS6 + BS7 - 1.0).abs() < 1e-14);
        // Order conditions sum b c = 1/2 and sum b c^2 = 1/3 for both.
        let c = [0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0];
        let b = [B1, 0.0, B3, B4, B5, B6, 0.0];
        let bs = [BS1, 0.0, BS3, BS4, BS5, BS6, BS7];
        for w in [b, bs] {
            let s1: f64 = w.iter().zip(c).map(|(w, c)| w * c).sum();
            let s2: f64 = w.iter().zip(c).map(|(w, c)| w * c * c).sum();
            let s3: f64 = w.iter().zip(c).map(|(w, c)| w * c * c * c).sum();
            assert!((s1 - 0.5).abs() < 1e-14 && (s2 - 1.0 / 3.0).abs() < 1e-14);
            assert!((s3 - 0.25).abs() < 1e-14);
        }
    }
}
