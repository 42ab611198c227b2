//! The film as [`crate::device::FilmView`] shows it.

use super::LlgDevice;
use crate::device::FilmView;

impl LlgDevice {
    /// The view [`crate::device::Device::film`] returns.
    pub(super) fn film_view(&self) -> FilmView<'_> {
        let llg = self.solver.llg();
        let mesh = llg.mesh();
        FilmView {
            nodes: mesh.counts(),
            cell: mesh.cell_size(),
            m: self.solver.m(),
            ms: llg.params().ms(),
            field: llg.field(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::LlgSpec;
    use super::*;
    use crate::device::{ContactStates, Device};
    use crate::geometry::ContactRing;

    #[test]
    fn the_view_is_the_solver_film_with_the_energies_of_its_terms() {
        let ring = ContactRing::new(2, 40e-9, 10e-9).unwrap();
        let mut spec = LlgSpec::new(ring, 0.025e-9);
        spec.mesh = 16;
        spec.cell = 10e-9;
        spec.absorbing.width = 20e-9;
        spec.relax_time = 0.05e-9;
        let mut d = LlgDevice::new(spec).unwrap();
        let mut out = ContactStates::new(2);
        d.process(&[1e11, 0.0], &mut out).unwrap();
        let view = d.film().unwrap();
        assert_eq!(view.nodes, [16, 16, 1]);
        assert_eq!(view.cell, [10e-9, 10e-9, d.spec().material.thickness]);
        assert!(std::ptr::eq(view.m, d.magnetisation()));
        assert_eq!(view.mean(), d.magnetisation().average());
        let e = view.energies().unwrap();
        let names: Vec<&str> = e.iter().map(|(n, _)| *n).collect();
        assert_eq!(names, ["zeeman", "exchange", "demag"]);
        // m is close to e_z: Zeeman energy negative, demag positive, exchange small but >= 0.
        assert!(e[0].1 < 0.0 && e[2].1 > 0.0 && e[1].1 >= 0.0, "{e:?}");
    }
}
