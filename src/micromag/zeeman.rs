//! The Zeeman term: a uniform applied field H0 (A/m), given as mu0 H0 in T like
//! mumax3's `B_ext`.
//!
//! Its field does not depend on m, so its energy is `E = -mu0 Ms sum_i m_i . H0 dV`
//! ([`EnergyKind::External`]).

use super::mesh::{Mesh, VectorField};
use super::term::{EnergyKind, FieldTerm};
use crate::physics::MU0;
use crate::{Error, Result};

/// Physics of the Zeeman term: the applied flux density mu0 H0, in T.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZeemanSpec {
    /// Applied field mu0 H0 `[x, y, z]` in T (the paper: `[0, 0, 1.5]`).
    pub mu0_h: [f64; 3],
}

impl ZeemanSpec {
    /// The term on `mesh`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `mu0_h` when a component is not finite.
    pub fn build(&self, mesh: &Mesh) -> Result<Zeeman> {
        if self.mu0_h.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid(
                "mu0_h",
                format!("{:?}", self.mu0_h),
                "three finite components in T",
            ));
        }
        Ok(Zeeman {
            h: self.mu0_h.map(|b| b / MU0),
            n: mesh.len(),
        })
    }
}

/// A uniform applied field bound to a mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct Zeeman {
    /// H0 in A/m.
    h: [f64; 3],
    n: usize,
}

impl Zeeman {
    /// The applied field H0 in A/m.
    pub fn field(&self) -> [f64; 3] {
        self.h
    }

    /// `-mu0 Ms dV H0 . sum_i m_i`.
    fn closed_form_energy(&self, m: &VectorField, ms: f64, cell_volume: f64) -> f64 {
        assert_eq!(m.len(), self.n, "zeeman: m has the wrong length");
        let sum: f64 = m
            .components()
            .into_iter()
            .zip(self.h)
            .map(|(c, v)| v * c.iter().sum::<f64>())
            .sum();
        -MU0 * ms * cell_volume * sum
    }
}

impl FieldTerm for Zeeman {
    fn name(&self) -> &'static str {
        "zeeman"
    }

    fn energy_kind(&self) -> EnergyKind {
        EnergyKind::External
    }

    fn add_field(&mut self, m: &VectorField, _ms: f64, h: &mut VectorField) {
        assert_eq!(m.len(), self.n, "zeeman: m has the wrong length");
        assert_eq!(h.len(), self.n, "zeeman: h has the wrong length");
        for (c, v) in h.components_mut().into_iter().zip(self.h) {
            if v != 0.0 {
                c.iter_mut().for_each(|x| *x += v);
            }
        }
    }

    fn set_field(&mut self, m: &VectorField, _ms: f64, h: &mut VectorField) {
        assert_eq!(m.len(), self.n, "zeeman: m has the wrong length");
        assert_eq!(h.len(), self.n, "zeeman: h has the wrong length");
        h.set_uniform(self.h);
    }

    /// `-mu0 Ms dV H0 . sum_i m_i`, without evaluating the field.
    fn energy(&mut self, m: &VectorField, ms: f64, cell_volume: f64) -> f64 {
        self.closed_form_energy(m, ms, cell_volume)
    }

    fn shared_energy(&self, m: &VectorField, ms: f64, cell_volume: f64) -> Option<f64> {
        Some(self.closed_form_energy(m, ms, cell_volume))
    }

    fn is_zero(&self) -> bool {
        self.h == [0.0; 3]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::micromag::term::dot_sum;

    #[test]
    fn field_and_energy_of_a_uniform_applied_field() {
        let mesh = Mesh::new(3, 2, 2, 1e-9, 2e-9, 3e-9).unwrap();
        let mut z = ZeemanSpec {
            mu0_h: [0.1, 0.0, 1.5],
        }
        .build(&mesh)
        .unwrap();
        let mut m = VectorField::uniform(mesh.len(), [0.6, 0.0, 0.8]);
        m.set(4, [0.0, 1.0, 0.0]);
        let mut h = VectorField::uniform(mesh.len(), [1.0, 1.0, 1.0]);
        z.add_field(&m, 1e6, &mut h);
        assert!((h.z[0] - (1.0 + 1.5 / MU0)).abs() < 1e-9);
        z.set_field(&m, 1e6, &mut h);
        assert_eq!(h.get(7), [0.1 / MU0, 0.0, 1.5 / MU0]);
        // The closed form equals the default field-based energy.
        let dv = mesh.cell_volume();
        let via_field = -MU0 * 1e6 * dv * dot_sum(&m, &h);
        let e = z.energy(&m, 1e6, dv);
        assert!(
            (e - via_field).abs() < 1e-12 * e.abs(),
            "{e} vs {via_field}"
        );
        assert!(e < 0.0);
        assert!(!z.is_zero());
        assert!(
            ZeemanSpec { mu0_h: [0.0; 3] }
                .build(&mesh)
                .unwrap()
                .is_zero()
        );
    }

    #[test]
    fn energy_of_a_uniform_film_along_the_field_is_minus_mu0_ms_h_v() {
        let mesh = Mesh::new(16, 16, 1, 5e-9, 5e-9, 1e-9).unwrap();
        let (ms, b) = (8.6e5, 1.5);
        let z = ZeemanSpec {
            mu0_h: [0.0, 0.0, b],
        }
        .build(&mesh)
        .unwrap();
        let m = VectorField::uniform(mesh.len(), [0.0, 0.0, 1.0]);
        let volume = mesh.len() as f64 * mesh.cell_volume();
        let analytic = -ms * b * volume;
        let e = z.shared_energy(&m, ms, mesh.cell_volume()).unwrap();
        assert!(
            (e - analytic).abs() < 1e-12 * analytic.abs(),
            "{e} vs {analytic}"
        );
        assert_eq!(e, z.clone().energy(&m, ms, mesh.cell_volume()));
    }

    #[test]
    fn rejects_non_finite_fields() {
        let mesh = Mesh::new(1, 1, 1, 1e-9, 1e-9, 1e-9).unwrap();
        let e = ZeemanSpec {
            mu0_h: [0.0, f64::NAN, 1.0],
        }
        .build(&mesh)
        .unwrap_err()
        .to_string();
        assert!(e.contains("mu0_h"), "{e}");
    }
}
