//! Heisenberg exchange: `H_ex = (2 Aex / (mu0 Ms)) Laplacian(m)`, in A/m.
//!
//! The Laplacian is the 6-neighbour finite difference with the cell sizes of each
//! axis, `sum_a (m[i + e_a] + m[i - e_a] - 2 m[i]) / d_a^2`, and free (Neumann)
//! boundaries as in mumax3: a missing neighbour is replaced by the cell itself, so it
//! contributes nothing. An axis with a single cell contributes nothing at all.
//!
//! The field is linear in m, so the energy is `E = -mu0/2 Ms sum m . H_ex dV`, which
//! equals the discrete `Aex dV sum_bonds |m_i - m_j|^2 / d^2` over neighbour pairs.
//! A plane wave `m_x = eps cos(k x)` along a grid axis sees
//! `H_x = -(2 Aex / (mu0 Ms)) (2/dx sin(k dx / 2))^2 m_x`: the discrete k^2 of the
//! dispersion check (DESIGN §2).

use super::mesh::{Mesh, VectorField};
use super::parallel::{Threads, split3};
use super::term::{EnergyKind, FieldTerm, energy_of_field};
use crate::physics::MU0;
use crate::{Error, Result};

/// Physics of the exchange term: the exchange stiffness.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExchangeSpec {
    /// Exchange stiffness Aex in J/m (the paper: 23.5e-12); 0 switches the term off.
    pub aex: f64,
}

impl ExchangeSpec {
    /// The term on `mesh`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `aex` when it is negative or not finite.
    pub fn build(&self, mesh: &Mesh) -> Result<Exchange> {
        if !(self.aex.is_finite() && self.aex >= 0.0) {
            return Err(Error::invalid("aex", self.aex, "a finite value >= 0 J/m"));
        }
        Ok(Exchange {
            aex: self.aex,
            mesh: *mesh,
            threads: Threads::single(),
        })
    }
}

/// The exchange term bound to a mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct Exchange {
    aex: f64,
    mesh: Mesh,
    threads: Threads,
}

impl Exchange {
    /// The exchange stiffness Aex in J/m.
    pub fn aex(&self) -> f64 {
        self.aex
    }
}

impl FieldTerm for Exchange {
    fn name(&self) -> &'static str {
        "exchange"
    }

    fn energy_kind(&self) -> EnergyKind {
        EnergyKind::SelfInteraction
    }

    fn add_field(&mut self, m: &VectorField, ms: f64, h: &mut VectorField) {
        let n = self.mesh.len();
        assert_eq!(m.len(), n, "exchange: m has the wrong length");
        assert_eq!(h.len(), n, "exchange: h has the wrong length");
        if self.aex == 0.0 {
            return;
        }
        let w = self.weights(ms);
        let [nx, ny, nz] = self.mesh.counts();
        let t = self.threads.count();
        let mc = m.components();
        let parts = split3(h.components_mut(), nx, ny * nz, t);
        self.threads.for_each(parts, |(rows, hc)| {
            for (c, hc) in hc.into_iter().enumerate() {
                add_laplacian(&self.mesh, w, mc[c], hc, rows.clone());
            }
        });
    }

    /// The field on one thread: every row is computed as in [`FieldTerm::add_field`].
    fn shared_energy(&self, m: &VectorField, ms: f64, cell_volume: f64) -> Option<f64> {
        let n = self.mesh.len();
        assert_eq!(m.len(), n, "exchange: m has the wrong length");
        if self.aex == 0.0 {
            return Some(0.0);
        }
        let w = self.weights(ms);
        let [_, ny, nz] = self.mesh.counts();
        let mut h = VectorField::zeros(n);
        for (mc, hc) in m.components().into_iter().zip(h.components_mut()) {
            add_laplacian(&self.mesh, w, mc, hc, 0..ny * nz);
        }
        Some(energy_of_field(self.energy_kind(), m, &h, ms, cell_volume))
    }

    fn set_threads(&mut self, threads: &Threads) {
        self.threads = threads.clone();
    }

    fn is_zero(&self) -> bool {
        self.aex == 0.0
    }
}

impl Exchange {
    /// The weights `2 Aex / (mu0 Ms d_a^2)` of the three second differences.
    fn weights(&self, ms: f64) -> [f64; 3] {
        let pre = 2.0 * self.aex / (MU0 * ms);
        let [dx, dy, dz] = self.mesh.cell_size();
        [pre / (dx * dx), pre / (dy * dy), pre / (dz * dz)]
    }
}

/// `h += w_x D_xx m + w_y D_yy m + w_z D_zz m` for one component on the x rows `rows`
/// (row index `z ny + y`; `h` holds just those rows), with the 3-point second
/// differences `D_aa m = m[i + e_a] + m[i - e_a] - 2 m[i]` and Neumann ends.
///
/// Rows along x are swept with the y and z neighbour rows resolved once per row, so
/// the inner loop has no branches except at the two ends.
fn add_laplacian(mesh: &Mesh, w: [f64; 3], m: &[f64], h: &mut [f64], rows: std::ops::Range<usize>) {
    let [nx, ny, nz] = mesh.counts();
    let [wx, wy, wz] = w;
    let first = rows.start;
    for r in rows {
        let (iz, iy) = (r / ny, r % ny);
        let row = r * nx;
        // Neighbour rows; a missing one is the row itself (Neumann boundary).
        let ym = if iy > 0 { row - nx } else { row };
        let yp = if iy + 1 < ny { row + nx } else { row };
        let zm = if iz > 0 { row - nx * ny } else { row };
        let zp = if iz + 1 < nz { row + nx * ny } else { row };
        let mr = &m[row..row + nx];
        let (mym, myp) = (&m[ym..ym + nx], &m[yp..yp + nx]);
        let (mzm, mzp) = (&m[zm..zm + nx], &m[zp..zp + nx]);
        let hr = &mut h[(r - first) * nx..(r - first + 1) * nx];
        for ix in 0..nx {
            let c = mr[ix];
            let xm = if ix > 0 { mr[ix - 1] } else { c };
            let xp = if ix + 1 < nx { mr[ix + 1] } else { c };
            hr[ix] += wx * (xm + xp - 2.0 * c)
                + wy * (mym[ix] + myp[ix] - 2.0 * c)
                + wz * (mzm[ix] + mzp[ix] - 2.0 * c);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const A: f64 = 23.5e-12;
    const MS: f64 = 1e6;

    #[test]
    fn uniform_magnetisation_has_no_exchange_field() {
        let mesh = Mesh::new(7, 5, 3, 5e-9, 4e-9, 3e-9).unwrap();
        let mut ex = ExchangeSpec { aex: A }.build(&mesh).unwrap();
        let m = VectorField::uniform(mesh.len(), [0.6, 0.0, 0.8]);
        let mut h = VectorField::for_mesh(&mesh);
        ex.add_field(&m, MS, &mut h);
        assert_eq!(h.max_norm(), 0.0);
        assert_eq!(ex.energy(&m, MS, mesh.cell_volume()), 0.0);
    }

    #[test]
    fn plane_wave_sees_the_discrete_k_squared() {
        let (n, dx) = (256, 5e-9);
        let mesh = Mesh::new(n, 1, 1, dx, 5e-9, 4e-9).unwrap();
        let (eps, k) = (1e-3, 2.0 * std::f64::consts::PI / (37.0 * dx));
        let x = |i: usize| i as f64 * dx;
        let m = VectorField::from_fn(n, |i| {
            let mx = eps * (k * x(i)).cos();
            [mx, 0.0, (1.0 - mx * mx).sqrt()]
        });
        let mut ex = ExchangeSpec { aex: A }.build(&mesh).unwrap();
        let mut h = VectorField::for_mesh(&mesh);
        ex.add_field(&m, MS, &mut h);
        let k2 = (2.0 / dx * (k * dx / 2.0).sin()).powi(2);
        let pre = 2.0 * A / (MU0 * MS);
        let scale = pre * k2 * eps;
        let mut worst = 0.0_f64;
        for i in 1..n - 1 {
            let expect = -pre * k2 * m.x[i];
            worst = worst.max((h.x[i] - expect).abs() / scale);
        }
        assert!(worst < 1e-12, "relative error {worst:e}");
        // At the free ends the missing neighbour is the cell itself.
        let end = pre / (dx * dx) * (m.x[1] - m.x[0]);
        assert!((h.x[0] - end).abs() < 1e-12 * scale);
    }

    #[test]
    fn per_axis_cell_sizes_and_energy_equals_the_bond_sum() {
        let mesh = Mesh::new(5, 4, 3, 5e-9, 3e-9, 2e-9).unwrap();
        let mut m = VectorField::from_fn(mesh.len(), |i| {
            let (ix, iy, iz) = mesh.coords(i);
            let (a, b, c) = (ix as f64, iy as f64, iz as f64);
            [
                (0.7 * a + 0.3 * c).sin(),
                (0.5 * b - 0.2 * a).cos(),
                1.0 + 0.1 * c,
            ]
        });
        m.normalise().unwrap();
        let mut ex = ExchangeSpec { aex: A }.build(&mesh).unwrap();
        // Independent reference: the bond energy Aex dV sum |m_i - m_j|^2 / d^2.
        let [nx, ny, nz] = mesh.counts();
        let d = mesh.cell_size();
        let mut bonds = 0.0;
        for i in 0..mesh.len() {
            let (ix, iy, iz) = mesh.coords(i);
            let nb = [
                (ix + 1 < nx).then(|| mesh.index(ix + 1, iy, iz)),
                (iy + 1 < ny).then(|| mesh.index(ix, iy + 1, iz)),
                (iz + 1 < nz).then(|| mesh.index(ix, iy, iz + 1)),
            ];
            for (a, j) in nb.into_iter().enumerate() {
                if let Some(j) = j {
                    let (p, q) = (m.get(i), m.get(j));
                    let d2: f64 = (0..3).map(|c| (p[c] - q[c]).powi(2)).sum();
                    bonds += d2 / (d[a] * d[a]);
                }
            }
        }
        let e_ref = A * mesh.cell_volume() * bonds;
        let e = ex.energy(&m, MS, mesh.cell_volume());
        assert!((e - e_ref).abs() < 1e-12 * e_ref, "{e} vs {e_ref}");
        assert!(e > 0.0);
        // The shared evaluation on one thread equals the term's own on several.
        ex.set_threads(&Threads::new(2).unwrap());
        let e2 = ex.energy(&m, MS, mesh.cell_volume());
        assert_eq!(ex.shared_energy(&m, MS, mesh.cell_volume()), Some(e2));
        assert_eq!(e2, e);
    }

    #[test]
    fn zero_stiffness_is_assured_zero_and_negative_is_rejected() {
        let mesh = Mesh::new(2, 2, 1, 1e-9, 1e-9, 1e-9).unwrap();
        assert!(ExchangeSpec { aex: 0.0 }.build(&mesh).unwrap().is_zero());
        let e = ExchangeSpec { aex: -1.0 }
            .build(&mesh)
            .unwrap_err()
            .to_string();
        assert!(e.contains("aex"), "{e}");
    }
}
