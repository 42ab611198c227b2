//! The effective-field interface: one [`FieldTerm`] per physical ingredient, and
//! [`EffectiveField`], their sum built "set, then add" (mumax3's habit).
//!
//! A term is described by a spec value holding physics only ([`ZeemanSpec`],
//! [`ExchangeSpec`], [`DemagSpec`]) and bound to a mesh by `build(&Mesh)`, so a term
//! is never half-initialised. Fields are in A/m, energies in J, the magnetisation is
//! the unit vector m with the saturation magnetisation Ms (A/m) passed alongside.
//! How an energy follows from a field is in [`super::term`].

use super::demag::DemagSpec;
use super::exchange::ExchangeSpec;
use super::mesh::{Mesh, VectorField};
use super::parallel::Threads;
use super::term::FieldTerm;
use super::zeeman::ZeemanSpec;
use crate::Result;

/// The spec of any field term, for configs: `build` binds it to a mesh.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum TermSpec {
    /// A uniform applied field.
    Zeeman(ZeemanSpec),
    /// Heisenberg exchange.
    Exchange(ExchangeSpec),
    /// The magnetostatic (demag) field.
    Demag(DemagSpec),
}

impl TermSpec {
    /// The term bound to `mesh`.
    ///
    /// # Errors
    /// The term's own validation error (see each spec's `build`).
    pub fn build(&self, mesh: &Mesh) -> Result<Box<dyn FieldTerm>> {
        Ok(match self {
            TermSpec::Zeeman(s) => Box::new(s.build(mesh)?) as Box<dyn FieldTerm>,
            TermSpec::Exchange(s) => Box::new(s.build(mesh)?),
            TermSpec::Demag(s) => Box::new(s.build(mesh)?),
        })
    }
}

/// The effective field: the sum of its terms, built "set, then add".
///
/// The first non-zero term sets the output buffer and every later term adds into it,
/// so there are no temporaries per term.
pub struct EffectiveField {
    mesh: Mesh,
    terms: Vec<Box<dyn FieldTerm>>,
}

impl EffectiveField {
    /// An effective field on `mesh` with no terms yet (its field is zero).
    pub fn new(mesh: &Mesh) -> Self {
        EffectiveField {
            mesh: *mesh,
            terms: Vec::new(),
        }
    }

    /// The terms of `specs`, each bound to `mesh`.
    ///
    /// # Errors
    /// The first term's validation error.
    pub fn from_specs(mesh: &Mesh, specs: &[TermSpec]) -> Result<Self> {
        let mut f = Self::new(mesh);
        for s in specs {
            f.push(s.build(mesh)?);
        }
        Ok(f)
    }

    /// Adds a term (bound to the same mesh).
    pub fn push(&mut self, term: Box<dyn FieldTerm>) {
        self.terms.push(term);
    }

    /// Convenience for the paper's film: Zeeman, exchange and demag on `mesh`.
    ///
    /// # Errors
    /// As the three specs' `build`.
    pub fn zeeman_exchange_demag(mesh: &Mesh, mu0_h: [f64; 3], aex: f64) -> Result<Self> {
        let mut f = Self::new(mesh);
        f.push(Box::new(ZeemanSpec { mu0_h }.build(mesh)?));
        f.push(Box::new(ExchangeSpec { aex }.build(mesh)?));
        f.push(Box::new(DemagSpec {}.build(mesh)?));
        Ok(f)
    }

    /// The mesh the terms are bound to.
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }

    /// Runs later evaluations of every term on `threads` ([`FieldTerm::set_threads`]).
    pub fn set_threads(&mut self, threads: &Threads) {
        for t in &mut self.terms {
            t.set_threads(threads);
        }
    }

    /// Names of the terms, in order (the energy table's columns).
    pub fn names(&self) -> Vec<&'static str> {
        self.terms.iter().map(|t| t.name()).collect()
    }

    /// Writes the total field H (A/m) of `m` into `h`: the first non-zero term sets,
    /// the rest add. With no non-zero term `h` is zeroed.
    ///
    /// # Panics
    /// When `m` or `h` does not have one vector per cell of the mesh.
    pub fn set_field(&mut self, m: &VectorField, ms: f64, h: &mut VectorField) {
        assert_eq!(
            m.len(),
            self.mesh.len(),
            "effective field: m has the wrong length"
        );
        assert_eq!(
            h.len(),
            self.mesh.len(),
            "effective field: h has the wrong length"
        );
        let mut first = true;
        for t in self.terms.iter_mut().filter(|t| !t.is_zero()) {
            if first {
                t.set_field(m, ms, h);
                first = false;
            } else {
                t.add_field(m, ms, h);
            }
        }
        if first {
            h.set_zero();
        }
    }

    /// Energy of each term in J, in the order of [`EffectiveField::names`].
    ///
    /// # Panics
    /// As [`EffectiveField::set_field`].
    pub fn energies(&mut self, m: &VectorField, ms: f64) -> Vec<f64> {
        let dv = self.mesh.cell_volume();
        self.terms
            .iter_mut()
            .map(|t| {
                if t.is_zero() {
                    0.0
                } else {
                    t.energy(m, ms, dv)
                }
            })
            .collect()
    }

    /// Energy of each term in J as [`EffectiveField::energies`], through a shared
    /// reference ([`FieldTerm::shared_energy`]); `None` when a term cannot evaluate it so.
    ///
    /// # Panics
    /// As [`EffectiveField::set_field`].
    pub fn shared_energies(&self, m: &VectorField, ms: f64) -> Option<Vec<f64>> {
        let dv = self.mesh.cell_volume();
        self.terms
            .iter()
            .map(|t| {
                if t.is_zero() {
                    Some(0.0)
                } else {
                    t.shared_energy(m, ms, dv)
                }
            })
            .collect()
    }

    /// Total energy in J.
    ///
    /// # Panics
    /// As [`EffectiveField::set_field`].
    pub fn total_energy(&mut self, m: &VectorField, ms: f64) -> f64 {
        self.energies(m, ms).iter().sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mesh() -> Mesh {
        Mesh::new(8, 6, 1, 5e-9, 5e-9, 4e-9).unwrap()
    }

    fn tilted(mesh: &Mesh) -> VectorField {
        let mut m = VectorField::from_fn(mesh.len(), |i| {
            let (ix, iy, _) = mesh.coords(i);
            [0.3 * (ix as f64).sin(), 0.2 * (iy as f64).cos(), 1.0]
        });
        m.normalise().unwrap();
        m
    }

    #[test]
    fn set_then_add_equals_the_sum_of_the_terms() {
        let mesh = mesh();
        let m = tilted(&mesh);
        let ms = 1e6;
        let mut total =
            EffectiveField::zeeman_exchange_demag(&mesh, [0.0, 0.1, 1.5], 23.5e-12).unwrap();
        assert_eq!(total.names(), ["zeeman", "exchange", "demag"]);
        let mut h = VectorField::uniform(mesh.len(), [7.0, 7.0, 7.0]); // garbage is overwritten
        total.set_field(&m, ms, &mut h);
        let mut sum = VectorField::for_mesh(&mesh);
        for spec in [
            TermSpec::Zeeman(ZeemanSpec {
                mu0_h: [0.0, 0.1, 1.5],
            }),
            TermSpec::Exchange(ExchangeSpec { aex: 23.5e-12 }),
            TermSpec::Demag(DemagSpec {}),
        ] {
            spec.build(&mesh).unwrap().add_field(&m, ms, &mut sum);
        }
        assert!(h.max_rel_diff(&sum) < 1e-14, "{}", h.max_rel_diff(&sum));
        let e = total.energies(&m, ms);
        assert!(e.iter().all(|e| e.is_finite()));
        assert_eq!(total.shared_energies(&m, ms).as_ref(), Some(&e));
        assert!((total.total_energy(&m, ms) - e.iter().sum::<f64>()).abs() < 1e-30);
    }

    #[test]
    fn zero_terms_are_skipped_and_no_terms_give_zero() {
        let mesh = mesh();
        let m = tilted(&mesh);
        let mut h = VectorField::uniform(mesh.len(), [1.0, 2.0, 3.0]);
        EffectiveField::new(&mesh).set_field(&m, 1e6, &mut h);
        assert_eq!(h.max_norm(), 0.0);
        let mut f =
            EffectiveField::from_specs(&mesh, &[TermSpec::Zeeman(ZeemanSpec { mu0_h: [0.0; 3] })])
                .unwrap();
        h.set_uniform([1.0, 2.0, 3.0]);
        f.set_field(&m, 1e6, &mut h);
        assert_eq!(h.max_norm(), 0.0);
        assert_eq!(f.energies(&m, 1e6), [0.0]);
    }

    #[test]
    fn specs_read_from_toml_reject_unknown_keys() {
        #[derive(serde::Deserialize)]
        struct Cfg {
            terms: Vec<TermSpec>,
        }
        let ok: Cfg = toml::from_str(
            "[[terms]]\nzeeman = { mu0_h = [0.0, 0.0, 1.5] }\n[[terms]]\nexchange = { aex = 2e-11 }\n[[terms]]\ndemag = {}\n",
        )
        .unwrap();
        assert_eq!(ok.terms.len(), 3);
        assert!(
            toml::from_str::<Cfg>("[[terms]]\nexchange = { aex = 2e-11, bogus = 1 }\n").is_err()
        );
    }
}
