//! The finite-difference mesh and vector fields on it.
//!
//! A [`Mesh`] is a box of `nx x ny x nz` rectangular cells of size `dx x dy x dz` (m).
//! Cells are numbered with x fastest, then y, then z (mumax3's order):
//! `i = (iz * ny + iy) * nx + ix`. Cell centres are given relative to the centre of
//! the box, as mumax3 does and as [`crate::geometry`] places the contacts, so the film
//! centre is the origin.
//!
//! A [`VectorField`] holds one 3-vector per cell as a structure of arrays (`x`, `y`,
//! `z`, each `mesh.len()` long): the field terms and integrators sweep one component
//! at a time, and the FFT demag transforms one component array at a time.

use crate::{Error, Result};

/// The largest number of cells a mesh may have (2^24, about 16.8 million).
///
/// One vector field of that size takes 400 MB; the zero-padded demag buffers of a 3D
/// mesh take about 8 times more. The paper's film has 40 000 cells.
pub const MAX_CELLS: usize = 1 << 24;

/// A validated box of `nx x ny x nz` cells of size `dx x dy x dz` (m).
///
/// The fields are private so that a mesh is never invalid; read them with the
/// accessors. Construct with [`Mesh::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mesh {
    nx: usize,
    ny: usize,
    nz: usize,
    dx: f64,
    dy: f64,
    dz: f64,
}

impl Mesh {
    /// A mesh of `nx x ny x nz` cells, each `dx x dy x dz` metres.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `nx`, `ny`, `nz` when a count is 0, `cells`
    /// when the product exceeds [`MAX_CELLS`], and `dx`, `dy`, `dz` when a cell size is
    /// not a finite value > 0.
    pub fn new(nx: usize, ny: usize, nz: usize, dx: f64, dy: f64, dz: f64) -> Result<Self> {
        for (name, n) in [("nx", nx), ("ny", ny), ("nz", nz)] {
            if n == 0 {
                return Err(Error::invalid(name, n, "a cell count >= 1"));
            }
        }
        let cells = nx
            .checked_mul(ny)
            .and_then(|c| c.checked_mul(nz))
            .filter(|&c| c <= MAX_CELLS);
        if cells.is_none() {
            return Err(Error::invalid(
                "cells",
                format!("{nx} x {ny} x {nz}"),
                &format!("at most {MAX_CELLS} cells in all"),
            ));
        }
        for (name, d) in [("dx", dx), ("dy", dy), ("dz", dz)] {
            if !(d.is_finite() && d > 0.0) {
                return Err(Error::invalid(name, d, "a finite cell size > 0 m"));
            }
        }
        Ok(Mesh {
            nx,
            ny,
            nz,
            dx,
            dy,
            dz,
        })
    }

    /// Cells along x.
    pub fn nx(&self) -> usize {
        self.nx
    }

    /// Cells along y.
    pub fn ny(&self) -> usize {
        self.ny
    }

    /// Cells along z.
    pub fn nz(&self) -> usize {
        self.nz
    }

    /// Cell size along x, in m.
    pub fn dx(&self) -> f64 {
        self.dx
    }

    /// Cell size along y, in m.
    pub fn dy(&self) -> f64 {
        self.dy
    }

    /// Cell size along z, in m.
    pub fn dz(&self) -> f64 {
        self.dz
    }

    /// Cell counts `[nx, ny, nz]`.
    pub fn counts(&self) -> [usize; 3] {
        [self.nx, self.ny, self.nz]
    }

    /// Cell sizes `[dx, dy, dz]`, in m.
    pub fn cell_size(&self) -> [f64; 3] {
        [self.dx, self.dy, self.dz]
    }

    /// Number of cells, `nx * ny * nz` (never 0).
    pub fn len(&self) -> usize {
        self.nx * self.ny * self.nz
    }

    /// Always false: a mesh has at least one cell. (Present for clippy's `len` rule.)
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Volume of one cell, `dx dy dz`, in m^3.
    pub fn cell_volume(&self) -> f64 {
        self.dx * self.dy * self.dz
    }

    /// Size of the whole box `[nx dx, ny dy, nz dz]`, in m.
    pub fn world_size(&self) -> [f64; 3] {
        [
            self.nx as f64 * self.dx,
            self.ny as f64 * self.dy,
            self.nz as f64 * self.dz,
        ]
    }

    /// True when the mesh is one cell thick (the paper's film): the demag kernel then
    /// has only Nxx, Nyy, Nzz, Nxy and takes the 2D fast path.
    pub fn is_single_layer(&self) -> bool {
        self.nz == 1
    }

    /// Linear index of cell `(ix, iy, iz)`, x fastest.
    ///
    /// The indices must be in range (checked in debug builds only: this is on hot paths).
    #[inline]
    pub fn index(&self, ix: usize, iy: usize, iz: usize) -> usize {
        debug_assert!(ix < self.nx && iy < self.ny && iz < self.nz);
        (iz * self.ny + iy) * self.nx + ix
    }

    /// Cell indices `(ix, iy, iz)` of linear index `i` (the inverse of [`Mesh::index`]).
    #[inline]
    pub fn coords(&self, i: usize) -> (usize, usize, usize) {
        debug_assert!(i < self.len());
        let ix = i % self.nx;
        let iy = (i / self.nx) % self.ny;
        let iz = i / (self.nx * self.ny);
        (ix, iy, iz)
    }

    /// Centre of cell `(ix, iy, iz)` in m, relative to the centre of the box:
    /// `x = (ix - (nx - 1) / 2) dx`, and likewise for y and z.
    pub fn cell_centre_of(&self, ix: usize, iy: usize, iz: usize) -> [f64; 3] {
        let c = |i: usize, n: usize, d: f64| (i as f64 - 0.5 * (n as f64 - 1.0)) * d;
        [
            c(ix, self.nx, self.dx),
            c(iy, self.ny, self.dy),
            c(iz, self.nz, self.dz),
        ]
    }

    /// Centre of cell `i` in m, relative to the centre of the box.
    pub fn cell_centre(&self, i: usize) -> [f64; 3] {
        let (ix, iy, iz) = self.coords(i);
        self.cell_centre_of(ix, iy, iz)
    }
}

/// One 3-vector per cell, stored as a structure of arrays.
///
/// Units depend on the use: unit vectors for the magnetisation m, A/m for fields H.
/// The three arrays always have the same length.
#[derive(Debug, Clone, PartialEq)]
pub struct VectorField {
    /// x components.
    pub x: Vec<f64>,
    /// y components.
    pub y: Vec<f64>,
    /// z components.
    pub z: Vec<f64>,
}

impl VectorField {
    /// A field of `n` zero vectors.
    pub fn zeros(n: usize) -> Self {
        VectorField {
            x: vec![0.0; n],
            y: vec![0.0; n],
            z: vec![0.0; n],
        }
    }

    /// A field of zero vectors, one per cell of `mesh`.
    pub fn for_mesh(mesh: &Mesh) -> Self {
        Self::zeros(mesh.len())
    }

    /// A field of `n` copies of `v`.
    pub fn uniform(n: usize, v: [f64; 3]) -> Self {
        VectorField {
            x: vec![v[0]; n],
            y: vec![v[1]; n],
            z: vec![v[2]; n],
        }
    }

    /// A field with `f(i)` in cell `i`, for `i` in `0..n`.
    pub fn from_fn(n: usize, mut f: impl FnMut(usize) -> [f64; 3]) -> Self {
        let mut v = Self::zeros(n);
        for i in 0..n {
            v.set(i, f(i));
        }
        v
    }

    /// Number of vectors.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// True when the field holds no vectors.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// The vector in cell `i`.
    #[inline]
    pub fn get(&self, i: usize) -> [f64; 3] {
        [self.x[i], self.y[i], self.z[i]]
    }

    /// Sets the vector in cell `i`.
    #[inline]
    pub fn set(&mut self, i: usize, v: [f64; 3]) {
        self.x[i] = v[0];
        self.y[i] = v[1];
        self.z[i] = v[2];
    }

    /// The three component arrays, for loops that treat x, y, z alike.
    pub fn components(&self) -> [&[f64]; 3] {
        [&self.x, &self.y, &self.z]
    }

    /// The three component arrays, mutable.
    pub fn components_mut(&mut self) -> [&mut [f64]; 3] {
        [&mut self.x, &mut self.y, &mut self.z]
    }

    /// Sets every vector to `v` (no allocation).
    pub fn set_uniform(&mut self, v: [f64; 3]) {
        self.x.fill(v[0]);
        self.y.fill(v[1]);
        self.z.fill(v[2]);
    }

    /// Sets every vector to zero (no allocation).
    pub fn set_zero(&mut self) {
        self.set_uniform([0.0; 3]);
    }

    /// Copies `other` into `self` without allocating.
    ///
    /// # Panics
    /// When the lengths differ.
    pub fn copy_from(&mut self, other: &VectorField) {
        self.x.copy_from_slice(&other.x);
        self.y.copy_from_slice(&other.y);
        self.z.copy_from_slice(&other.z);
    }

    /// `self += a * other`, component-wise (the integrators' axpy).
    ///
    /// # Panics
    /// When the lengths differ.
    pub fn add_scaled(&mut self, a: f64, other: &VectorField) {
        assert_eq!(self.len(), other.len(), "add_scaled: lengths differ");
        for (s, o) in [
            (&mut self.x, &other.x),
            (&mut self.y, &other.y),
            (&mut self.z, &other.z),
        ] {
            for (s, o) in s.iter_mut().zip(o) {
                *s += a * o;
            }
        }
    }

    /// Scales every vector to unit length (|m| = 1), as the integrators do after a step.
    ///
    /// # Errors
    /// [`Error::NonFinite`] when a component is NaN or infinite and
    /// [`Error::Numerical`] when a vector has zero length; the field is then left
    /// partly normalised (cells before the offending one).
    pub fn normalise(&mut self) -> Result<()> {
        for i in 0..self.len() {
            let (x, y, z) = (self.x[i], self.y[i], self.z[i]);
            let n2 = x * x + y * y + z * z;
            if !n2.is_finite() {
                let value = [x, y, z].into_iter().find(|v| !v.is_finite()).unwrap_or(n2);
                return Err(Error::NonFinite {
                    what: "magnetisation".into(),
                    index: format!("cell {i}"),
                    value,
                });
            }
            if n2 == 0.0 {
                return Err(Error::numerical(
                    "normalise",
                    format!("cell {i} has |m| = 0, no direction to normalise to"),
                ));
            }
            let s = 1.0 / n2.sqrt();
            self.x[i] = x * s;
            self.y[i] = y * s;
            self.z[i] = z * s;
        }
        Ok(())
    }

    /// Largest deviation of the vector length from 1, `max_i | |v_i| - 1 |`
    /// (NaN when a component is NaN): the integrators' drift check.
    pub fn max_norm_deviation(&self) -> f64 {
        let mut worst = 0.0_f64;
        for i in 0..self.len() {
            let n = (self.x[i] * self.x[i] + self.y[i] * self.y[i] + self.z[i] * self.z[i]).sqrt();
            let d = (n - 1.0).abs();
            if d.is_nan() {
                return f64::NAN;
            }
            worst = worst.max(d);
        }
        worst
    }

    /// Largest vector length, `max_i |v_i|` (NaN when a component is NaN).
    pub fn max_norm(&self) -> f64 {
        let mut worst = 0.0_f64;
        for i in 0..self.len() {
            let n2 = self.x[i] * self.x[i] + self.y[i] * self.y[i] + self.z[i] * self.z[i];
            if n2.is_nan() {
                return f64::NAN;
            }
            worst = worst.max(n2);
        }
        worst.sqrt()
    }

    /// Mean vector over all cells (`[0, 0, 0]` for an empty field).
    pub fn average(&self) -> [f64; 3] {
        let n = self.len().max(1) as f64;
        let s = |v: &[f64]| v.iter().sum::<f64>() / n;
        [s(&self.x), s(&self.y), s(&self.z)]
    }

    /// `max_i |self_i - reference_i| / max_i |reference_i|`: the relative difference
    /// used to compare a fast path with its slow reference (e.g. FFT demag vs brute
    /// force). Infinite when the reference is zero and the fields differ; 0 when both
    /// are zero.
    ///
    /// # Panics
    /// When the lengths differ.
    pub fn max_rel_diff(&self, reference: &VectorField) -> f64 {
        assert_eq!(self.len(), reference.len(), "max_rel_diff: lengths differ");
        let mut diff = 0.0_f64;
        for i in 0..self.len() {
            let d = [
                self.x[i] - reference.x[i],
                self.y[i] - reference.y[i],
                self.z[i] - reference.z[i],
            ];
            diff = diff.max((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt());
        }
        let scale = reference.max_norm();
        if diff == 0.0 { 0.0 } else { diff / scale }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validation_names_the_bad_value() {
        assert!(Mesh::new(4, 4, 1, 5e-9, 5e-9, 4e-9).is_ok());
        let e = Mesh::new(0, 4, 1, 5e-9, 5e-9, 4e-9)
            .unwrap_err()
            .to_string();
        assert!(e.contains("nx"), "{e}");
        let e = Mesh::new(4, 4, 1, 5e-9, -1.0, 4e-9)
            .unwrap_err()
            .to_string();
        assert!(e.contains("dy") && e.contains("-1"), "{e}");
        let e = Mesh::new(4, 4, 1, 5e-9, 5e-9, f64::NAN)
            .unwrap_err()
            .to_string();
        assert!(e.contains("dz"), "{e}");
        let e = Mesh::new(1 << 13, 1 << 13, 1, 1e-9, 1e-9, 1e-9)
            .unwrap_err()
            .to_string();
        assert!(e.contains("cells"), "{e}");
        assert!(Mesh::new(usize::MAX, 2, 2, 1e-9, 1e-9, 1e-9).is_err());
    }

    #[test]
    fn index_and_coords_are_inverse_with_x_fastest() {
        let m = Mesh::new(3, 4, 5, 1.0, 2.0, 3.0).unwrap();
        assert_eq!(m.index(1, 0, 0), 1);
        assert_eq!(m.index(0, 1, 0), 3);
        assert_eq!(m.index(0, 0, 1), 12);
        for i in 0..m.len() {
            let (ix, iy, iz) = m.coords(i);
            assert_eq!(m.index(ix, iy, iz), i);
        }
    }

    #[test]
    fn cell_centres_are_relative_to_the_box_centre() {
        let m = Mesh::new(4, 3, 1, 2.0, 1.0, 5.0).unwrap();
        assert_eq!(m.cell_centre_of(0, 0, 0), [-3.0, -1.0, 0.0]);
        assert_eq!(m.cell_centre_of(3, 2, 0), [3.0, 1.0, 0.0]);
        assert_eq!(m.cell_centre(m.index(2, 1, 0)), [1.0, 0.0, 0.0]);
        assert_eq!(m.world_size(), [8.0, 3.0, 5.0]);
        assert_eq!(m.cell_volume(), 10.0);
    }

    #[test]
    fn normalise_and_deviation() {
        let mut v = VectorField::from_fn(5, |i| [i as f64 + 1.0, 1.0, -2.0]);
        assert!(v.max_norm_deviation() > 1.0);
        v.normalise().unwrap();
        assert!(v.max_norm_deviation() < 1e-15);
        v.set(2, [0.0; 3]);
        assert!(v.normalise().unwrap_err().to_string().contains("cell 2"));
        v.set(3, [f64::NAN, 0.0, 0.0]);
        v.set(2, [1.0, 0.0, 0.0]);
        assert!(v.normalise().unwrap_err().to_string().contains("cell 3"));
        assert!(v.max_norm_deviation().is_nan());
    }

    #[test]
    fn uniform_average_axpy_and_rel_diff() {
        let mut v = VectorField::zeros(4);
        v.set_uniform([0.0, 0.6, 0.8]);
        assert_eq!(v.average(), [0.0, 0.6, 0.8]);
        assert_eq!(v.max_norm_deviation(), 0.0);
        let mut w = v.clone();
        w.add_scaled(0.5, &v);
        assert!((w.z[3] - 1.2).abs() < 1e-15);
        assert!((w.max_rel_diff(&v) - 0.5).abs() < 1e-15);
        assert_eq!(v.max_rel_diff(&v), 0.0);
    }
}
