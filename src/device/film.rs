//! A read-only view of a simulated film (the `llg` backend), for tables and snapshots.

use crate::micromag::field::EffectiveField;
use crate::micromag::mesh::VectorField;

/// The film's magnetisation on its finite-difference grid, and the field terms whose
/// energies it has.
#[derive(Clone, Copy)]
pub struct FilmView<'a> {
    /// Cells along x, y, z.
    pub nodes: [usize; 3],
    /// Cell size along x, y, z in m.
    pub cell: [f64; 3],
    /// Unit magnetisation, one vector per cell, x fastest.
    pub m: &'a VectorField,
    /// Saturation magnetisation Ms in A/m.
    pub ms: f64,
    /// The effective field's terms (Zeeman, exchange, demag).
    pub field: &'a EffectiveField,
}

impl std::fmt::Debug for FilmView<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FilmView")
            .field("nodes", &self.nodes)
            .field("cell", &self.cell)
            .field("ms", &self.ms)
            .field("terms", &self.field.names())
            .finish_non_exhaustive()
    }
}

impl FilmView<'_> {
    /// The mean of m over the film's cells.
    pub fn mean(&self) -> [f64; 3] {
        self.m.average()
    }

    /// Each field term's energy in J, by the term's name (`zeeman`, `exchange`, `demag`),
    /// in the order of the effective field; `None` when a term cannot be evaluated without
    /// the solver's own scratch ([`crate::micromag::term::FieldTerm::shared_energy`]).
    pub fn energies(&self) -> Option<Vec<(&'static str, f64)>> {
        let values = self.field.shared_energies(self.m, self.ms)?;
        Some(self.field.names().into_iter().zip(values).collect())
    }
}
