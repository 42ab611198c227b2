//! The interface of one effective-field term ([`FieldTerm`]) and how its energy follows
//! from its field ([`EnergyKind`]).
//!
//! Energies of terms linear in m come from their field by default:
//! `E = -k mu0 Ms sum_i m_i . H_i dV`, with `k = 1/2` for self-interactions whose field
//! is linear in m (exchange, demag) and `k = 1` for fields that do not depend on m
//! (Zeeman). A term with a cheaper or independent formula overrides
//! [`FieldTerm::energy`]. These are mumax3's conventions (`E_exch`, `E_demag`:
//! `-1/2 dV sum M . B`; `E_Zeeman`: `-dV sum M . B_ext`; with M = Ms m and B = mu0 H), so
//! tables of both programs compare directly.

use super::mesh::VectorField;
use super::parallel::Threads;
use crate::physics::MU0;

/// How a term's energy follows from its field (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EnergyKind {
    /// The field is independent of m (an applied field): `E = -mu0 Ms sum m . H dV`.
    External,
    /// The field is linear in m (exchange, demag): `E = -mu0/2 Ms sum m . H dV`.
    SelfInteraction,
}

impl EnergyKind {
    /// The factor k of `E = -k mu0 Ms sum m . H dV`.
    pub fn factor(self) -> f64 {
        match self {
            EnergyKind::External => 1.0,
            EnergyKind::SelfInteraction => 0.5,
        }
    }
}

/// One contribution to the effective field, bound to a mesh (mumax3's quantities).
///
/// `add_field` cannot fail: the inputs are validated once when the term is built (the
/// mesh) and by the caller (m, Ms), so the step loop has no error paths. Terms own
/// their scratch space, so `add_field` takes `&mut self` and never allocates; `energy`
/// therefore takes `&mut self` too (its default evaluates the field).
pub trait FieldTerm: Send {
    /// Short name of the term, used for table columns: "zeeman", "exchange", "demag".
    fn name(&self) -> &'static str;

    /// How the energy follows from the field (used by the default [`FieldTerm::energy`]).
    fn energy_kind(&self) -> EnergyKind;

    /// Adds this term's field H (A/m) for magnetisation `m` (unit vectors) and
    /// saturation magnetisation `ms` (A/m) into `h`.
    ///
    /// # Panics
    /// When `m` or `h` does not have one vector per cell of the term's mesh.
    fn add_field(&mut self, m: &VectorField, ms: f64, h: &mut VectorField);

    /// Writes this term's field into `h`, overwriting it: the first term of a sum
    /// "sets", the others "add". The default zeroes `h` and adds; terms that can write
    /// directly override it.
    ///
    /// # Panics
    /// As [`FieldTerm::add_field`].
    fn set_field(&mut self, m: &VectorField, ms: f64, h: &mut VectorField) {
        h.set_zero();
        self.add_field(m, ms, h);
    }

    /// Energy of this term in J, with `cell_volume` in m^3.
    ///
    /// The default is `E = -k mu0 Ms sum_i m_i . H_i dV` with k from
    /// [`FieldTerm::energy_kind`]; it allocates a temporary field (energies are
    /// diagnostics, not part of the step loop).
    ///
    /// # Panics
    /// As [`FieldTerm::add_field`].
    fn energy(&mut self, m: &VectorField, ms: f64, cell_volume: f64) -> f64 {
        let mut h = VectorField::zeros(m.len());
        self.add_field(m, ms, &mut h);
        energy_of_field(self.energy_kind(), m, &h, ms, cell_volume)
    }

    /// [`FieldTerm::energy`] through a shared reference, with scratch space of its own:
    /// the energy of a film that a running solver holds, read between its steps (tables).
    /// `None` when the term cannot evaluate its field without its own scratch (the
    /// default); the crate's terms all can, and give [`FieldTerm::energy`]'s value.
    ///
    /// # Panics
    /// As [`FieldTerm::add_field`].
    fn shared_energy(&self, m: &VectorField, ms: f64, cell_volume: f64) -> Option<f64> {
        let _ = (m, ms, cell_volume);
        None
    }

    /// True when the term provably contributes nothing (mumax+'s "assured zero"), so
    /// that [`EffectiveField`](super::field::EffectiveField) can skip it.
    fn is_zero(&self) -> bool {
        false
    }

    /// Runs later evaluations on `threads` (terms whose cost is negligible ignore it).
    /// May allocate (per-thread scratch); the field does not depend on the thread count.
    fn set_threads(&mut self, threads: &Threads) {
        let _ = threads;
    }
}

/// `E = -k mu0 Ms sum_i m_i . H_i dV` of the field `h` of a term of `kind` (J).
///
/// # Panics
/// When the lengths of `m` and `h` differ.
pub fn energy_of_field(
    kind: EnergyKind,
    m: &VectorField,
    h: &VectorField,
    ms: f64,
    cell_volume: f64,
) -> f64 {
    -kind.factor() * MU0 * ms * cell_volume * dot_sum(m, h)
}

/// `sum_i a_i . b_i`.
///
/// # Panics
/// When the lengths differ.
pub fn dot_sum(a: &VectorField, b: &VectorField) -> f64 {
    assert_eq!(a.len(), b.len(), "dot_sum: lengths differ");
    let mut s = 0.0;
    for (ac, bc) in a.components().into_iter().zip(b.components()) {
        s += ac.iter().zip(bc).map(|(p, q)| p * q).sum::<f64>();
    }
    s
}
