//! The demag tensor of uniformly magnetised rectangular cells (Newell, Williams and
//! Dunlop, J. Geophys. Res. 98, 9551 (1993)), as OOMMF computes it.
//!
//! `N(r)` is the cell-averaged field of a source cell at offset `r` from a target cell
//! of the same size: `<H>_target = -N(r) M_source`. It is symmetric (`N_ij = N_ji`),
//! its diagonal is even in every coordinate and `N_xy`, `N_xz`, `N_yz` are odd in
//! the two coordinates they name. The self term `N(0)` is the demag tensor of one
//! cell, with trace 1.
//!
//! # Near cells: the exact formulas
//! `N_xx = (1 / (4 pi dx dy dz)) sum_{i,j,k in {-1,0,1}} w_i w_j w_k f(X + i dx, Y + j dy, Z + k dz)`
//! with `w = (-1, 2, -1)` (a triple second difference) and Newell's `f`; `N_xy` is
//! the same sum over Newell's `g`. `N_yy`, `N_zz`, `N_xz`, `N_yz` permute the axes.
//!
//! # Far cells: the asymptotic expansion
//! The 27-term second difference cancels: `f` is of order `R^3` while the result is of
//! order `dV^2 / R^3`, so in f64 the exact formula loses digits fast with distance
//! (measured: about 1e-11 of the entry's size at 3 cell diagonals, 1e-9 at 8, 1e-5 at
//! 30). Beyond [`ASYMPTOTIC_RATIO`] = 3 cell diagonals the tensor is computed instead
//! from the moment expansion of the exact integral,
//! `N_ij(r) = -(dV / 4 pi) E[d_i d_j (1/|r + s|)]`, where `s` is the difference of two
//! points uniform in a cell (each component triangular on `[-d_a, d_a]`, even moments
//! `2 d^n / ((n+1)(n+2))`), Taylor-expanded about `r`. The Cartesian Taylor
//! coefficients of `1/r` come from the Duan-Krasny recurrence, in units of the cell
//! diagonal. The series converges for `|r|` beyond one diagonal; the order is chosen
//! per offset so that the truncation (about `0.1 ratio^-(order+2)`) stays below 1e-13
//! of the entry: order 24 at the crossover, 8 at 30 diagonals, 6 beyond ~100.
//!
//! # Accuracy
//! Relative to the largest diagonal entry at the same offset, from a comparison with
//! an order-24 expansion over distances and directions (the test
//! `asymptotic_and_exact_agree_at_the_crossover` keeps the crossover in check): at most
//! about 1e-11 for near-cubic cells such as the paper's 5 x 5 x 4 nm, at most about
//! 3e-10 for cells of aspect ratio 5, and about 1e-13 or better beyond the crossover.
//! The self term is exact to rounding (trace 1 to 1e-15, and it matches Aharoni's
//! closed form for a prism). OOMMF splits the work between exact formulas and an
//! asymptotic expansion in the same way; mumax3 integrates the kernel numerically.

use super::mesh::Mesh;
use crate::{Error, Result};
use std::f64::consts::PI;

/// Crossover from the exact formulas to the asymptotic expansion, in cell diagonals
/// `sqrt(dx^2 + dy^2 + dz^2)`: offsets with `|r| > ASYMPTOTIC_RATIO * diagonal` use
/// the expansion.
pub const ASYMPTOTIC_RATIO: f64 = 3.0;

/// Highest total order of the moments the asymptotic expansion can keep (even).
pub const MAX_ASYMPTOTIC_ORDER: usize = 24;

/// A symmetric 3x3 tensor (dimensionless demag factors).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SymTensor {
    /// N_xx.
    pub xx: f64,
    /// N_yy.
    pub yy: f64,
    /// N_zz.
    pub zz: f64,
    /// N_xy = N_yx.
    pub xy: f64,
    /// N_xz = N_zx.
    pub xz: f64,
    /// N_yz = N_zy.
    pub yz: f64,
}

impl SymTensor {
    /// `N_xx + N_yy + N_zz`.
    pub fn trace(&self) -> f64 {
        self.xx + self.yy + self.zz
    }

    /// The product `N v`.
    pub fn apply(&self, v: [f64; 3]) -> [f64; 3] {
        [
            self.xx * v[0] + self.xy * v[1] + self.xz * v[2],
            self.xy * v[0] + self.yy * v[1] + self.yz * v[2],
            self.xz * v[0] + self.yz * v[1] + self.zz * v[2],
        ]
    }

    /// The tensor of the offset `(-X, -Y, -Z)`'s mirror images: the tensor at offset
    /// `(sx X, sy Y, sz Z)` given the one at `(X, Y, Z)`, with `s` = +-1 per axis.
    pub fn mirrored(&self, sx: f64, sy: f64, sz: f64) -> SymTensor {
        SymTensor {
            xy: self.xy * sx * sy,
            xz: self.xz * sx * sz,
            yz: self.yz * sy * sz,
            ..*self
        }
    }

    fn add(&mut self, o: &SymTensor, s: f64) {
        self.xx += s * o.xx;
        self.yy += s * o.yy;
        self.zz += s * o.zz;
        self.xy += s * o.xy;
        self.xz += s * o.xz;
        self.yz += s * o.yz;
    }
}

/// Newell's `f(x, y, z)` (even in each argument), the kernel of the diagonal terms.
pub fn newell_f(x: f64, y: f64, z: f64) -> f64 {
    let (x, y, z) = (x.abs(), y.abs(), z.abs());
    let (x2, y2, z2) = (x * x, y * y, z * z);
    let r2 = x2 + y2 + z2;
    if r2 <= 0.0 {
        return 0.0;
    }
    let r = r2.sqrt();
    let mut p = [0.0; 4];
    p[0] = 2.0 * (2.0 * x2 - y2 - z2) * r;
    if x * y * z > 0.0 {
        p[1] = -12.0 * x * y * z * (y * z).atan2(x * r);
    }
    let xz2 = x2 + z2;
    if y > 0.0 && xz2 > 0.0 {
        // 3 y (z^2 - x^2) ln((y + R)^2 / (x^2 + z^2)) = 6 y (z^2 - x^2) asinh(y / sqrt(x^2 + z^2))
        p[2] = 6.0 * y * (z2 - x2) * (y / xz2.sqrt()).asinh();
    }
    let xy2 = x2 + y2;
    if z > 0.0 && xy2 > 0.0 {
        p[3] = 6.0 * z * (y2 - x2) * (z / xy2.sqrt()).asinh();
    }
    accurate_sum(&mut p) / 12.0
}

/// Newell's `g(x, y, z)` (odd in x and y, even in z), the kernel of the off-diagonal
/// terms.
pub fn newell_g(x: f64, y: f64, z: f64) -> f64 {
    let sign = if (x < 0.0) != (y < 0.0) { -1.0 } else { 1.0 };
    let (x, y, z) = (x.abs(), y.abs(), z.abs());
    let (x2, y2, z2) = (x * x, y * y, z * z);
    let r2 = x2 + y2 + z2;
    if r2 <= 0.0 {
        return 0.0;
    }
    let r = r2.sqrt();
    let mut p = [0.0; 7];
    p[0] = -2.0 * x * y * r;
    if z > 0.0 {
        p[1] = -z * z2 * (x * y).atan2(z * r);
        if y > 0.0 {
            p[2] = -3.0 * z * y2 * (x * z).atan2(y * r);
        }
        if x > 0.0 {
            p[3] = -3.0 * z * x2 * (y * z).atan2(x * r);
        }
        let (xy2, yz2, xz2) = (x2 + y2, y2 + z2, x2 + z2);
        if xy2 > 0.0 {
            p[4] = 6.0 * x * y * z * (z / xy2.sqrt()).asinh();
        }
        if yz2 > 0.0 {
            p[5] = y * (3.0 * z2 - y2) * (x / yz2.sqrt()).asinh();
        }
        if xz2 > 0.0 {
            p[6] = x * (3.0 * z2 - x2) * (y / xz2.sqrt()).asinh();
        }
    } else {
        if y > 0.0 {
            p[5] = -y * y2 * (x / y).asinh();
        }
        if x > 0.0 {
            p[6] = -x * x2 * (y / x).asinh();
        }
    }
    sign * accurate_sum(&mut p) / 6.0
}

/// Sum with the terms ordered by magnitude and Neumaier's compensation (OOMMF's
/// `AccurateSum`), so that the sum adds no error beyond that of the terms.
fn accurate_sum(p: &mut [f64]) -> f64 {
    p.sort_unstable_by(|a, b| a.abs().total_cmp(&b.abs()));
    let (mut s, mut c) = (0.0_f64, 0.0_f64);
    for &v in p.iter() {
        let t = s + v;
        c += if s.abs() >= v.abs() {
            (s - t) + v
        } else {
            (v - t) + s
        };
        s = t;
    }
    s + c
}

const W: [f64; 3] = [-1.0, 2.0, -1.0];

/// The weighted second difference over the 27 neighbouring corner offsets of `f`
/// (Newell's f for `4 pi dV N_xx`, g for `4 pi dV N_xy`), for integer offsets `o` cells
/// and cell sizes `d`; summed with [`accurate_sum`] against the heavy cancellation.
fn second_difference(f: fn(f64, f64, f64) -> f64, o: [i64; 3], d: [f64; 3]) -> f64 {
    let mut v = [0.0; 27];
    let mut n = 0;
    for (i, wi) in W.iter().enumerate() {
        let x = (o[0] + i as i64 - 1) as f64 * d[0];
        for (j, wj) in W.iter().enumerate() {
            let y = (o[1] + j as i64 - 1) as f64 * d[1];
            for (k, wk) in W.iter().enumerate() {
                let z = (o[2] + k as i64 - 1) as f64 * d[2];
                v[n] = wi * wj * wk * f(x, y, z);
                n += 1;
            }
        }
    }
    accurate_sum(&mut v)
}

/// `4 pi dV N_xx`; N_yy and N_zz come from permuted arguments.
fn sda00(o: [i64; 3], d: [f64; 3]) -> f64 {
    second_difference(newell_f, o, d)
}

/// `4 pi dV N_xy`.
fn sda01(o: [i64; 3], d: [f64; 3]) -> f64 {
    second_difference(newell_g, o, d)
}

/// The tensor by Newell's exact formulas, for an offset of `o` cells between two cells
/// of size `d` (m). Accurate to about 1e-15 for near cells; see the module docs for
/// the loss of digits at large offsets.
pub fn newell_tensor_exact(o: [i64; 3], d: [f64; 3]) -> SymTensor {
    let s = 1.0 / (4.0 * PI * d[0] * d[1] * d[2]);
    let [x, y, z] = o;
    let [dx, dy, dz] = d;
    let mut t = SymTensor {
        xx: s * sda00([x, y, z], [dx, dy, dz]),
        yy: s * sda00([y, x, z], [dy, dx, dz]),
        zz: s * sda00([z, y, x], [dz, dy, dx]),
        xy: s * sda01([x, y, z], [dx, dy, dz]),
        xz: s * sda01([x, z, y], [dx, dz, dy]),
        yz: s * sda01([y, z, x], [dy, dz, dx]),
    };
    // Exact zeros by symmetry (the sums would give +-1e-17 instead).
    if x == 0 || y == 0 {
        t.xy = 0.0;
    }
    if x == 0 || z == 0 {
        t.xz = 0.0;
    }
    if y == 0 || z == 0 {
        t.yz = 0.0;
    }
    t
}

/// The tensor by the moment expansion of the module docs truncated at total moment
/// order `order` (rounded down to even, at most [`MAX_ASYMPTOTIC_ORDER`]), for an
/// offset `r` (m) between two cells of size `d` (m). Converges when `|r|` exceeds the
/// cell diagonal; the truncation error is roughly `0.1 (diagonal / |r|)^(order + 2)`.
pub fn newell_tensor_asymptotic(r: [f64; 3], d: [f64; 3], order: usize) -> SymTensor {
    let order = order.min(MAX_ASYMPTOTIC_ORDER) & !1;
    // N is dimensionless and scale-free: work in units of the cell diagonal, so that
    // high powers of |r| neither overflow nor underflow.
    let diag = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    let r = r.map(|v| v / diag);
    let d = d.map(|v| v / diag);
    let tmax = order + 2;
    let ts = tmax + 1;
    let at = |kx: usize, ky: usize, kz: usize| (kx * ts + ky) * ts + kz;
    // a_k = (-1)^|k| / k! D^k (1/|r|) by the Duan-Krasny recurrence
    // n |r|^2 a_k = (2n - 1) sum_i r_i a_{k - e_i} - (n - 1) sum_i a_{k - 2 e_i}.
    let mut a = vec![0.0_f64; ts * ts * ts];
    let r2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    a[0] = 1.0 / r2.sqrt();
    for n in 1..=tmax {
        let nf = n as f64;
        for kx in 0..=n {
            for ky in 0..=n - kx {
                let kz = n - kx - ky;
                let k = [kx, ky, kz];
                let mut s1 = 0.0;
                let mut s2 = 0.0;
                for i in 0..3 {
                    if k[i] >= 1 {
                        let mut q = k;
                        q[i] -= 1;
                        s1 += r[i] * a[at(q[0], q[1], q[2])];
                        if k[i] >= 2 {
                            q[i] -= 1;
                            s2 += a[at(q[0], q[1], q[2])];
                        }
                    }
                }
                a[at(kx, ky, kz)] = ((2.0 * nf - 1.0) * s1 - (nf - 1.0) * s2) / (nf * r2);
            }
        }
    }
    // Even moments of the triangular distribution on [-d, d]: 2 d^n / ((n+1)(n+2)).
    let mut mu = [[0.0_f64; MAX_ASYMPTOTIC_ORDER + 1]; 3];
    for (axis, m) in mu.iter_mut().enumerate() {
        for (n, v) in m.iter_mut().enumerate().step_by(2) {
            let nf = n as f64;
            *v = 2.0 * d[axis].powi(n as i32) / ((nf + 1.0) * (nf + 2.0));
        }
    }
    // N_ij = -(dV / 4 pi) sum_{k even, |k| <= P} mu(k) (k + e_i + e_j)! / k! a_{k + e_i + e_j},
    // summed from the highest order down (smallest terms first).
    let mut t = SymTensor::default();
    for ord in (0..=order).rev().step_by(2) {
        for kx in (0..=ord).step_by(2) {
            for ky in (0..=ord - kx).step_by(2) {
                let kz = ord - kx - ky;
                let w = mu[0][kx] * mu[1][ky] * mu[2][kz];
                let (fx, fy, fz) = (kx as f64, ky as f64, kz as f64);
                let term = SymTensor {
                    xx: (fx + 1.0) * (fx + 2.0) * a[at(kx + 2, ky, kz)],
                    yy: (fy + 1.0) * (fy + 2.0) * a[at(kx, ky + 2, kz)],
                    zz: (fz + 1.0) * (fz + 2.0) * a[at(kx, ky, kz + 2)],
                    xy: (fx + 1.0) * (fy + 1.0) * a[at(kx + 1, ky + 1, kz)],
                    xz: (fx + 1.0) * (fz + 1.0) * a[at(kx + 1, ky, kz + 1)],
                    yz: (fy + 1.0) * (fz + 1.0) * a[at(kx, ky + 1, kz + 1)],
                };
                t.add(&term, w);
            }
        }
    }
    let mut out = SymTensor::default();
    out.add(&t, -(d[0] * d[1] * d[2]) / (4.0 * PI));
    out
}

/// The expansion order used at `ratio = |r| / diagonal`: the smallest even order whose
/// estimated truncation `0.1 ratio^-(order + 2)` is below 1e-14, at most
/// [`MAX_ASYMPTOTIC_ORDER`].
fn asymptotic_order(ratio: f64) -> usize {
    let need = ((1e-13_f64).ln() / (1.0 / ratio).ln()).ceil() as usize;
    let order = need.saturating_sub(2).next_multiple_of(2);
    order.clamp(4, MAX_ASYMPTOTIC_ORDER)
}

/// The demag tensor for an offset of `o` cells between two cells of size `d` (m):
/// the exact formulas up to [`ASYMPTOTIC_RATIO`] cell diagonals, the asymptotic
/// expansion beyond (see the module docs for the accuracy).
pub fn cell_tensor(o: [i64; 3], d: [f64; 3]) -> SymTensor {
    let r = [o[0] as f64 * d[0], o[1] as f64 * d[1], o[2] as f64 * d[2]];
    let r2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    let diag2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    if r2 > ASYMPTOTIC_RATIO * ASYMPTOTIC_RATIO * diag2 {
        let mut t = newell_tensor_asymptotic(r, d, asymptotic_order((r2 / diag2).sqrt()));
        // Exact zeros by symmetry.
        if o[0] == 0 || o[1] == 0 {
            t.xy = 0.0;
        }
        if o[0] == 0 || o[2] == 0 {
            t.xz = 0.0;
        }
        if o[1] == 0 || o[2] == 0 {
            t.yz = 0.0;
        }
        t
    } else {
        newell_tensor_exact(o, d)
    }
}

/// The demag tensor of every cell offset of a mesh: `N(ix, iy, iz)` for offsets
/// `0 <= ix < nx` (and likewise y, z) is stored; negative offsets follow by symmetry.
#[derive(Debug, Clone)]
pub struct DemagTensor {
    mesh: Mesh,
    data: Vec<SymTensor>,
}

impl DemagTensor {
    /// The tensor table of `mesh` (`nx ny nz` evaluations of [`cell_tensor`]).
    ///
    /// # Errors
    /// [`Error::Numerical`] when an entry is not finite (which would be a bug).
    pub fn new(mesh: &Mesh) -> Result<Self> {
        let [nx, ny, nz] = mesh.counts();
        let d = mesh.cell_size();
        let mut data = Vec::with_capacity(mesh.len());
        for iz in 0..nz {
            for iy in 0..ny {
                for ix in 0..nx {
                    let t = cell_tensor([ix as i64, iy as i64, iz as i64], d);
                    let all = [t.xx, t.yy, t.zz, t.xy, t.xz, t.yz];
                    if all.iter().any(|v| !v.is_finite()) {
                        return Err(Error::numerical(
                            "demag tensor",
                            format!("non-finite entry at offset ({ix}, {iy}, {iz}): {t:?}"),
                        ));
                    }
                    data.push(t);
                }
            }
        }
        Ok(DemagTensor { mesh: *mesh, data })
    }

    /// The mesh of the table.
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }

    /// The tensor at a non-negative offset.
    ///
    /// # Panics
    /// When an offset is out of range.
    pub fn at_positive(&self, ix: usize, iy: usize, iz: usize) -> SymTensor {
        self.data[self.mesh.index(ix, iy, iz)]
    }

    /// The tensor at a signed offset of cells (target minus source), `|o_a| < n_a`.
    ///
    /// # Panics
    /// When an offset is out of range.
    pub fn at(&self, ox: i64, oy: i64, oz: i64) -> SymTensor {
        let s = |v: i64| if v < 0 { -1.0 } else { 1.0 };
        let t = self.data[self.mesh.index(
            ox.unsigned_abs() as usize,
            oy.unsigned_abs() as usize,
            oz.unsigned_abs() as usize,
        )];
        t.mirrored(s(ox), s(oy), s(oz))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Aharoni's closed form for the demag factor N_zz of a prism of half-sides
    /// a, b, c (J. Appl. Phys. 83, 3432 (1998)): an independent check of the self term.
    fn aharoni_nzz(a: f64, b: f64, c: f64) -> f64 {
        let r = (a * a + b * b + c * c).sqrt();
        let ab = (a * a + b * b).sqrt();
        let bc = (b * b + c * c).sqrt();
        let ac = (a * a + c * c).sqrt();
        let s = (b * b - c * c) / (2.0 * b * c) * ((r - a) / (r + a)).ln()
            + (a * a - c * c) / (2.0 * a * c) * ((r - b) / (r + b)).ln()
            + b / (2.0 * c) * ((ab + a) / (ab - a)).ln()
            + a / (2.0 * c) * ((ab + b) / (ab - b)).ln()
            + c / (2.0 * a) * ((bc - b) / (bc + b)).ln()
            + c / (2.0 * b) * ((ac - a) / (ac + a)).ln()
            + 2.0 * (a * b / (c * r)).atan()
            + (a.powi(3) + b.powi(3) - 2.0 * c.powi(3)) / (3.0 * a * b * c)
            + (a * a + b * b - 2.0 * c * c) / (3.0 * a * b * c) * r
            + c / (a * b) * (ac + bc)
            - (ab.powi(3) + bc.powi(3) + ac.powi(3)) / (3.0 * a * b * c);
        s / PI
    }

    #[test]
    fn self_tensor_of_a_cube_is_one_third() {
        let t = cell_tensor([0, 0, 0], [5e-9, 5e-9, 5e-9]);
        for v in [t.xx, t.yy, t.zz] {
            assert!((v - 1.0 / 3.0).abs() < 1e-6, "{t:?}");
        }
        assert!((t.trace() - 1.0).abs() < 1e-14);
        assert_eq!([t.xy, t.xz, t.yz], [0.0; 3]);
    }

    #[test]
    fn self_tensor_of_any_box_has_unit_trace_and_matches_aharoni() {
        for d in [
            [5e-9, 5e-9, 4e-9],
            [1.0, 2.0, 3.0],
            [10.0, 10.0, 0.1],
            [0.1, 0.2, 7.0],
            [2.5e-9, 2.5e-9, 3e-9],
        ] {
            let t = cell_tensor([0, 0, 0], d);
            assert!(
                (t.trace() - 1.0).abs() < 1e-10,
                "{d:?}: trace {}",
                t.trace()
            );
            let nzz = aharoni_nzz(d[0] / 2.0, d[1] / 2.0, d[2] / 2.0);
            let nxx = aharoni_nzz(d[1] / 2.0, d[2] / 2.0, d[0] / 2.0);
            assert!((t.zz - nzz).abs() < 1e-12, "{d:?}: {} vs {nzz}", t.zz);
            assert!((t.xx - nxx).abs() < 1e-12, "{d:?}: {} vs {nxx}", t.xx);
        }
    }

    #[test]
    fn tensor_is_symmetric_under_axis_swaps_and_mirrors() {
        let d = [5e-9, 3e-9, 4e-9];
        for o in [[1, 2, 0], [2, 1, 3], [3, -1, 2], [0, 4, 1], [30, 7, 2]] {
            let t = cell_tensor(o, d);
            // N_xy computed with the x and y axes swapped is N_yx: the same number.
            let s = cell_tensor([o[1], o[0], o[2]], [d[1], d[0], d[2]]);
            // Swapping axes reorders the exact formula's arithmetic: equal to its rounding
            // (module docs), relative to the entries' scale at this offset.
            let scale = t.xx.abs().max(t.yy.abs()).max(t.zz.abs());
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-11 * scale;
            assert!(close(t.xy, s.xy), "{o:?}: {} vs {}", t.xy, s.xy);
            assert!(close(t.xx, s.yy) && close(t.yy, s.xx) && close(t.zz, s.zz));
            assert!(close(t.xz, s.yz) && close(t.yz, s.xz));
            // Reciprocity N(r) = N(-r), and the parities of the off-diagonal terms.
            let m = cell_tensor([-o[0], -o[1], -o[2]], d);
            assert!(close(t.xx, m.xx) && close(t.xy, m.xy) && close(t.xz, m.xz));
            let mx = cell_tensor([-o[0], o[1], o[2]], d);
            assert!(close(t.xy, -mx.xy) && close(t.xz, -mx.xz) && close(t.yz, mx.yz));
        }
    }

    #[test]
    fn far_tensor_approaches_the_point_dipole() {
        let d = [5e-9, 5e-9, 4e-9];
        let o = [400, 300, 0];
        let t = newell_tensor_exact([4, 3, 0], d); // sanity: same sign pattern near
        assert!(t.xx < 0.0 && t.zz > 0.0);
        let a = cell_tensor(o, d);
        let r = [o[0] as f64 * d[0], o[1] as f64 * d[1], 0.0];
        let rn = (r[0] * r[0] + r[1] * r[1]).sqrt();
        let v = d[0] * d[1] * d[2];
        let dip_xx = -v / (4.0 * PI) * (3.0 * r[0] * r[0] - rn * rn) / rn.powi(5);
        let dip_xy = -v / (4.0 * PI) * 3.0 * r[0] * r[1] / rn.powi(5);
        assert!((a.xx / dip_xx - 1.0).abs() < 1e-4, "{} vs {dip_xx}", a.xx);
        assert!((a.xy / dip_xy - 1.0).abs() < 1e-4);
    }

    #[test]
    fn asymptotic_and_exact_agree_at_the_crossover() {
        for d in [
            [5e-9, 5e-9, 4e-9],
            [1.0, 1.0, 1.0],
            [1.0, 1.0, 0.2],
            [1.0, 0.5, 2.0_f64],
        ] {
            let diag = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            for dir in [
                [1.0, 0.0, 0.0],
                [0.6, 0.8, 0.0],
                [0.48, 0.6, 0.64],
                [0.0, 0.0, 1.0],
            ] {
                // Integer offset near the crossover distance along `dir`.
                let o: [i64; 3] = std::array::from_fn(|a| {
                    (dir[a] * ASYMPTOTIC_RATIO * diag / d[a]).round() as i64
                });
                let e = newell_tensor_exact(o, d);
                let r: [f64; 3] = std::array::from_fn(|a| o[a] as f64 * d[a]);
                let ratio = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt() / diag;
                let s = newell_tensor_asymptotic(r, d, asymptotic_order(ratio));
                let scale = [e.xx, e.yy, e.zz]
                    .iter()
                    .fold(0.0_f64, |m, v| m.max(v.abs()));
                let diff = [
                    e.xx - s.xx,
                    e.yy - s.yy,
                    e.zz - s.zz,
                    e.xy - s.xy,
                    e.xz - s.xz,
                    e.yz - s.yz,
                ]
                .iter()
                .fold(0.0_f64, |m, v| m.max(v.abs()));
                let tol = if d == [1.0, 1.0, 0.2] { 1e-9 } else { 1e-10 };
                assert!(
                    diff < tol * scale,
                    "cell {d:?} offset {o:?}: rel diff {:e}",
                    diff / scale
                );
            }
        }
    }

    #[test]
    fn table_mirrors_negative_offsets() {
        let mesh = Mesh::new(4, 3, 2, 5e-9, 5e-9, 4e-9).unwrap();
        let tab = DemagTensor::new(&mesh).unwrap();
        let d = mesh.cell_size();
        for o in [[-3, 2, 1], [2, -2, -1], [-1, -1, 0], [0, 0, 0]] {
            let a = tab.at(o[0], o[1], o[2]);
            let b = cell_tensor(o, d);
            for (p, q) in [(a.xx, b.xx), (a.xy, b.xy), (a.xz, b.xz), (a.yz, b.yz)] {
                assert!(
                    (p - q).abs() <= 1e-14 * (p.abs() + q.abs()) + 1e-300,
                    "{o:?}"
                );
            }
        }
    }
}
