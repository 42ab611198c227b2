//! Per-cell material parameters and regions of the mesh.
//!
//! - [`CellParams`]: the saturation magnetisation Ms (uniform), the gyromagnetic ratio
//!   and the Gilbert damping alpha *per cell*, built from a [`ParamsSpec`] by
//!   `build(&Mesh)`. The per-cell damping carries the absorbing edges.
//! - [`AbsorbingEdges`]: alpha rises quadratically from the bulk value to `alpha_max`
//!   over the outer `width` of the film in x and y (Venkat et al. 2018 style), so that
//!   spin waves leaving the contact region are damped before they reach the edges and
//!   do not come back. With `s = max(0, (width - e) / width)`, where `e` is the distance
//!   of the cell centre from the nearest film edge in x or y, the damping is
//!   `alpha = alpha_bulk + (alpha_max - alpha_bulk) s^2`: it is the bulk value with a
//!   continuous first derivative at the inner boundary of the layer and rises to almost
//!   `alpha_max` in the outermost cells (whose centres sit half a cell inside the edge).
//! - [`Region`]: a list of cells, e.g. a contact cylinder (centre `(x, y)` relative to
//!   the film centre, radius a, full thickness): the cells whose centres lie within
//!   the radius, in every layer. [`Region::average`] is the probe: the mean of a
//!   vector field (the magnetisation m) over the region's cells.
//!
//! Units are SI: m, A/m, rad/(s T).

use super::mesh::{Mesh, VectorField};
use crate::physics::GAMMA_LL;
use crate::{Error, Result};

/// The absorbing-edge damping profile (quadratic).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AbsorbingEdges {
    /// Width of the absorbing layer at each edge in x and y, in m (DESIGN §2: ~100 nm).
    /// 0 switches the layer off.
    pub width: f64,
    /// Damping at the film edge (DESIGN §2: ~0.5 to 1).
    pub alpha_max: f64,
}

impl Default for AbsorbingEdges {
    /// The paper-scale default: 100 nm rising to alpha = 0.5.
    fn default() -> Self {
        AbsorbingEdges {
            width: 100e-9,
            alpha_max: 0.5,
        }
    }
}

impl AbsorbingEdges {
    /// Checks the profile on its own and against `mesh` and the bulk damping.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `width` when it is negative, not finite or
    /// more than half the film's smaller side, and `alpha_max` when it is not finite,
    /// below `alpha_bulk` or above 10.
    pub fn validate(&self, mesh: &Mesh, alpha_bulk: f64) -> Result<()> {
        let [lx, ly, _] = mesh.world_size();
        let half = 0.5 * lx.min(ly);
        if !(self.width.is_finite() && self.width >= 0.0 && self.width <= half) {
            return Err(Error::invalid(
                "absorbing_edges.width",
                self.width,
                &format!(
                    "a finite width in m with 0 <= width <= half the film's smaller side ({half:e} m)"
                ),
            ));
        }
        if !(self.alpha_max.is_finite() && self.alpha_max >= alpha_bulk && self.alpha_max <= 10.0) {
            return Err(Error::invalid(
                "absorbing_edges.alpha_max",
                self.alpha_max,
                &format!("a finite damping with alpha_bulk ({alpha_bulk}) <= alpha_max <= 10"),
            ));
        }
        Ok(())
    }

    /// The damping at distance `edge_distance` (m) from the nearest edge, for bulk
    /// damping `alpha_bulk`: `alpha_bulk + (alpha_max - alpha_bulk) s^2` with
    /// `s = max(0, (width - edge_distance) / width)`.
    pub fn alpha_at(&self, alpha_bulk: f64, edge_distance: f64) -> f64 {
        if self.width <= 0.0 || edge_distance >= self.width {
            return alpha_bulk;
        }
        let s = ((self.width - edge_distance) / self.width).clamp(0.0, 1.0);
        alpha_bulk + (self.alpha_max - alpha_bulk) * s * s
    }
}

/// Physics of the per-cell parameters, bound to a mesh by [`ParamsSpec::build`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParamsSpec {
    /// Saturation magnetisation Ms in A/m (uniform).
    pub ms: f64,
    /// Bulk Gilbert damping alpha.
    pub alpha: f64,
    /// Gyromagnetic ratio in rad/(s T) (mumax3's GammaLL by default).
    #[serde(default = "default_gamma")]
    pub gamma: f64,
    /// The absorbing edges, if any.
    #[serde(default)]
    pub absorbing_edges: Option<AbsorbingEdges>,
}

fn default_gamma() -> f64 {
    GAMMA_LL
}

impl ParamsSpec {
    /// Uniform parameters without absorbing edges.
    pub fn uniform(ms: f64, alpha: f64, gamma: f64) -> Self {
        ParamsSpec {
            ms,
            alpha,
            gamma,
            absorbing_edges: None,
        }
    }

    /// The parameters on `mesh`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `ms` or `gamma` when not a finite value > 0,
    /// `alpha` when not finite or outside `0 <= alpha <= 10`, and the absorbing-edge
    /// fields as [`AbsorbingEdges::validate`].
    pub fn build(&self, mesh: &Mesh) -> Result<CellParams> {
        if !(self.ms.is_finite() && self.ms > 0.0) {
            return Err(Error::invalid("ms", self.ms, "a finite value > 0 A/m"));
        }
        if !(self.gamma.is_finite() && self.gamma > 0.0) {
            return Err(Error::invalid(
                "gamma",
                self.gamma,
                "a finite value > 0 rad/(s T)",
            ));
        }
        if !(self.alpha.is_finite() && (0.0..=10.0).contains(&self.alpha)) {
            return Err(Error::invalid("alpha", self.alpha, "0 <= alpha <= 10"));
        }
        let mut alpha = vec![self.alpha; mesh.len()];
        if let Some(edges) = &self.absorbing_edges {
            edges.validate(mesh, self.alpha)?;
            let [lx, ly, _] = mesh.world_size();
            for (i, a) in alpha.iter_mut().enumerate() {
                let [x, y, _] = mesh.cell_centre(i);
                let e = (0.5 * lx - x.abs()).min(0.5 * ly - y.abs());
                *a = edges.alpha_at(self.alpha, e);
            }
        }
        Ok(CellParams {
            mesh: *mesh,
            ms: self.ms,
            gamma: self.gamma,
            alpha,
        })
    }
}

/// Per-cell parameters bound to a mesh: Ms (uniform), gamma, alpha per cell.
#[derive(Debug, Clone, PartialEq)]
pub struct CellParams {
    mesh: Mesh,
    ms: f64,
    gamma: f64,
    alpha: Vec<f64>,
}

impl CellParams {
    /// The mesh the parameters belong to.
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }

    /// Saturation magnetisation Ms in A/m.
    pub fn ms(&self) -> f64 {
        self.ms
    }

    /// Gyromagnetic ratio in rad/(s T).
    pub fn gamma(&self) -> f64 {
        self.gamma
    }

    /// Damping of every cell, in cell order.
    pub fn alpha(&self) -> &[f64] {
        &self.alpha
    }

    /// Sets the damping of every cell to `alpha` (e.g. a high-damping relaxation
    /// stage), discarding the absorbing profile.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `alpha` when outside `0 <= alpha <= 10`.
    pub fn set_uniform_alpha(&mut self, alpha: f64) -> Result<()> {
        if !(alpha.is_finite() && (0.0..=10.0).contains(&alpha)) {
            return Err(Error::invalid("alpha", alpha, "0 <= alpha <= 10"));
        }
        self.alpha.fill(alpha);
        Ok(())
    }

    /// Replaces the per-cell damping.
    ///
    /// # Errors
    /// [`Error::Shape`] when `alpha` does not have one value per cell and
    /// [`Error::InvalidParameter`] when a value is outside `0 <= alpha <= 10`.
    pub fn set_alpha(&mut self, alpha: &[f64]) -> Result<()> {
        if alpha.len() != self.alpha.len() {
            return Err(Error::shape("alpha", self.alpha.len(), alpha.len()));
        }
        if let Some((i, a)) = alpha
            .iter()
            .enumerate()
            .find(|(_, a)| !(a.is_finite() && (0.0..=10.0).contains(*a)))
        {
            return Err(Error::invalid(
                &format!("alpha[{i}]"),
                a,
                "0 <= alpha <= 10",
            ));
        }
        self.alpha.copy_from_slice(alpha);
        Ok(())
    }
}

/// A set of cells of one mesh (a contact, a probe area, the whole film).
#[derive(Debug, Clone, PartialEq)]
pub struct Region {
    n_cells_mesh: usize,
    cells: Vec<usize>,
}

impl Region {
    /// Every cell of `mesh`.
    pub fn all(mesh: &Mesh) -> Self {
        Region {
            n_cells_mesh: mesh.len(),
            cells: (0..mesh.len()).collect(),
        }
    }

    /// A contact cylinder through the full thickness: the cells whose centres satisfy
    /// `(x - cx)^2 + (y - cy)^2 <= radius^2`, with `centre = (cx, cy)` in m relative to
    /// the film centre.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `centre` when not finite, `radius` when not a
    /// finite value > 0, and `contact` when the cylinder contains no cell centre (it is
    /// outside the film or smaller than a cell).
    pub fn cylinder(mesh: &Mesh, centre: (f64, f64), radius: f64) -> Result<Self> {
        if !(centre.0.is_finite() && centre.1.is_finite()) {
            return Err(Error::invalid(
                "centre",
                format!("{centre:?}"),
                "finite coordinates in m",
            ));
        }
        if !(radius.is_finite() && radius > 0.0) {
            return Err(Error::invalid("radius", radius, "a finite value > 0 m"));
        }
        let r2 = radius * radius;
        let cells: Vec<usize> = (0..mesh.len())
            .filter(|&i| {
                let [x, y, _] = mesh.cell_centre(i);
                let (dx, dy) = (x - centre.0, y - centre.1);
                dx * dx + dy * dy <= r2 * (1.0 + 1e-12)
            })
            .collect();
        if cells.is_empty() {
            return Err(Error::invalid(
                "contact",
                format!(
                    "centre ({:e}, {:e}) m, radius {radius:e} m",
                    centre.0, centre.1
                ),
                "a cylinder that contains at least one cell centre of the film",
            ));
        }
        Ok(Region {
            n_cells_mesh: mesh.len(),
            cells,
        })
    }

    /// A region of the given cell indices (sorted, duplicates removed).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `cells` when empty or an index is out of range.
    pub fn from_cells(mesh: &Mesh, mut cells: Vec<usize>) -> Result<Self> {
        cells.sort_unstable();
        cells.dedup();
        match cells.last() {
            None => Err(Error::invalid("cells", "[]", "at least one cell")),
            Some(&i) if i >= mesh.len() => Err(Error::invalid(
                "cells",
                i,
                &format!("cell indices < {}", mesh.len()),
            )),
            _ => Ok(Region {
                n_cells_mesh: mesh.len(),
                cells,
            }),
        }
    }

    /// The cell indices, ascending.
    pub fn cells(&self) -> &[usize] {
        &self.cells
    }

    /// Number of cells (never 0).
    pub fn len(&self) -> usize {
        self.cells.len()
    }

    /// Always false: a region has at least one cell.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The probe: the mean of `field` over the region's cells (for m, `<m>` of the
    /// contact, dimensionless).
    ///
    /// # Panics
    /// When `field` is not a field of the region's mesh.
    pub fn average(&self, field: &VectorField) -> [f64; 3] {
        assert_eq!(
            field.len(),
            self.n_cells_mesh,
            "region average: the field has the wrong length"
        );
        let mut s = [0.0; 3];
        for &i in &self.cells {
            s[0] += field.x[i];
            s[1] += field.y[i];
            s[2] += field.z[i];
        }
        let n = self.cells.len() as f64;
        s.map(|v| v / n)
    }

    /// Writes `value` into `per_cell` at the region's cells (e.g. a contact's current
    /// density into the per-cell J array).
    ///
    /// # Panics
    /// When `per_cell` does not have one value per cell of the region's mesh.
    pub fn fill(&self, per_cell: &mut [f64], value: f64) {
        assert_eq!(
            per_cell.len(),
            self.n_cells_mesh,
            "region fill: wrong length"
        );
        for &i in &self.cells {
            per_cell[i] = value;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn film() -> Mesh {
        Mesh::new(40, 20, 1, 5e-9, 5e-9, 4e-9).unwrap()
    }

    #[test]
    fn absorbing_profile_is_quadratic_and_bulk_inside() {
        let mesh = film();
        let spec = ParamsSpec {
            ms: 1e6,
            alpha: 1e-3,
            gamma: GAMMA_LL,
            absorbing_edges: Some(AbsorbingEdges {
                width: 20e-9,
                alpha_max: 0.5,
            }),
        };
        let p = spec.build(&mesh).unwrap();
        let a = p.alpha();
        // Interior cells (>= 20 nm from every edge) keep the bulk value.
        let centre = mesh.index(20, 10, 0);
        assert_eq!(a[centre], 1e-3);
        // Outermost column: centre 2.5 nm from the edge, s = 17.5/20.
        let s: f64 = 17.5 / 20.0;
        let want = 1e-3 + (0.5 - 1e-3) * s * s;
        assert!((a[mesh.index(0, 10, 0)] - want).abs() < 1e-15);
        assert!((a[mesh.index(39, 10, 0)] - want).abs() < 1e-15);
        assert!((a[mesh.index(20, 0, 0)] - want).abs() < 1e-15);
        // Corner: the nearer edge counts (same distance here).
        assert!((a[mesh.index(0, 0, 0)] - want).abs() < 1e-15);
        // Monotonic towards the edge along a row.
        for ix in 0..4 {
            assert!(a[mesh.index(ix, 10, 0)] > a[mesh.index(ix + 1, 10, 0)]);
        }
        assert_eq!(a[mesh.index(4, 10, 0)], 1e-3);
        assert!(a.iter().all(|&v| (1e-3..=0.5).contains(&v)));
    }

    #[test]
    fn bad_parameters_are_named() {
        let mesh = film();
        let mut spec = ParamsSpec::uniform(1e6, 1e-3, GAMMA_LL);
        spec.absorbing_edges = Some(AbsorbingEdges {
            width: 60e-9,
            alpha_max: 0.5,
        });
        let e = spec.build(&mesh).unwrap_err().to_string();
        assert!(e.contains("width"), "{e}");
        spec.absorbing_edges = Some(AbsorbingEdges {
            width: 10e-9,
            alpha_max: 1e-4,
        });
        let e = spec.build(&mesh).unwrap_err().to_string();
        assert!(e.contains("alpha_max"), "{e}");
        let e = ParamsSpec::uniform(-1.0, 0.1, GAMMA_LL)
            .build(&mesh)
            .unwrap_err()
            .to_string();
        assert!(e.contains("ms"), "{e}");
        let e = ParamsSpec::uniform(1e6, f64::NAN, GAMMA_LL)
            .build(&mesh)
            .unwrap_err()
            .to_string();
        assert!(e.contains("alpha"), "{e}");
    }

    #[test]
    fn cylinder_holds_the_cells_within_the_radius_and_probe_averages() {
        let mesh = Mesh::new(40, 40, 2, 5e-9, 5e-9, 2e-9).unwrap();
        let r = Region::cylinder(&mesh, (0.0, 0.0), 10e-9).unwrap();
        // Cell centres at +-2.5, +-7.5 nm: those with x^2 + y^2 <= 100 nm^2:
        // (2.5,2.5),(2.5,7.5),(7.5,2.5) and sign flips: 12 per layer, 2 layers.
        assert_eq!(r.len(), 24);
        for &i in r.cells() {
            let [x, y, _] = mesh.cell_centre(i);
            assert!(x * x + y * y <= 1e-16 * (1.0 + 1e-9));
        }
        let m = VectorField::from_fn(mesh.len(), |i| {
            if r.cells().contains(&i) {
                [0.0, 0.0, 1.0]
            } else {
                [1.0, 0.0, 0.0]
            }
        });
        assert_eq!(r.average(&m), [0.0, 0.0, 1.0]);
        let off = Region::cylinder(&mesh, (50e-9, -30e-9), 6e-9).unwrap();
        for &i in off.cells() {
            let [x, y, _] = mesh.cell_centre(i);
            assert!(((x - 50e-9).powi(2) + (y + 30e-9).powi(2)).sqrt() <= 6e-9 + 1e-18);
        }
        assert!(Region::cylinder(&mesh, (1e-6, 0.0), 10e-9).is_err());
        assert!(Region::cylinder(&mesh, (0.0, 0.0), -1.0).is_err());
        let mut j = vec![0.0; mesh.len()];
        r.fill(&mut j, 3.0);
        assert_eq!(j.iter().sum::<f64>(), 72.0);
        assert_eq!(Region::all(&mesh).average(&m)[2], 24.0 / mesh.len() as f64);
    }
}
