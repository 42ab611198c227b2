//! The torque dm/dt: Landau-Lifshitz precession and damping plus Slonczewski
//! spin-transfer torque, as mumax3 writes them (`engine/torque.go`,
//! `cuda/lltorque2.cu`, `cuda/slonczewski2.cu`).
//!
//! # Landau-Lifshitz torque
//! With `B = mu0 H_eff` (T) and the per-cell damping alpha,
//!
//! `dm/dt = -gamma / (1 + alpha^2) [ m x B + alpha m x (m x B) ]`   (rad/s, gamma in rad/(s T)).
//!
//! This is the Landau-Lifshitz form of the Gilbert equation. In a static field
//! `B = B e_z` a macrospin precesses *counter-clockwise* about +B seen from its tip
//! (`phi` grows: `dm_x/dt = -gamma' B m_y`, `dm_y/dt = +gamma' B m_x`) at
//! `omega = gamma B / (1 + alpha^2)`, and its polar angle relaxes as
//! `tan(theta/2) = tan(theta0/2) exp(-alpha omega t)`.
//!
//! # Slonczewski spin-transfer torque (mumax3's `slonczewski2.cu`)
//! For a current density J (A/m^2) along z through the free layer of thickness d,
//! fixed-layer polarisation p (unit vector), polarisation P, Slonczewski Lambda and
//! secondary term epsilon':
//!
//! - `beta = hbar J / (e Ms d)` (T),
//! - `epsilon = P Lambda^2 / ((Lambda^2 + 1) + (Lambda^2 - 1) (m . p))`,
//! - `dm/dt += gamma / (1 + alpha^2) [ beta (epsilon + alpha epsilon') m x (p x m)
//!   + beta (epsilon' - alpha epsilon) p x m ]`.
//!
//! (mumax3 computes `A = beta epsilon`, `B = beta epsilon'`, then adds
//! `gilb (A + alpha B) m x (p x m) + gilb (B - alpha A) p x m` to its torque in T, and
//! its solvers multiply the torque by GammaLL.) With the paper's P = 1, Lambda = 1,
//! epsilon' = 0 this is `gamma / (1 + alpha^2) (beta / 2) [ m x (p x m) - alpha p x m ]`
//! with `epsilon = 1/2` independent of m; the sign of epsilon' in the first bracket is
//! immaterial there.
//!
//! **Sign convention.** It is mumax3's: a positive J (mumax3's `J = vector(0, 0, J)`
//! with `J > 0`) gives the damping-like term `+beta epsilon m x (p x m)
//! = beta epsilon (p - (m . p) m)`, which turns m *towards* p; a negative J pushes m
//! away from p. The paper's film has p = e_x and m close to e_z, where J > 0 gives
//! `dm/dt = gamma/(1 + alpha^2) (beta / 2) (1, alpha, 0)` at m = e_z exactly (tested
//! below). The free-layer thickness d defaults to the film thickness (all layers).
//!
//! The current density is per cell ([`Llg::current_density_mut`]) and non-zero only
//! in contact cells; cells with J = 0 skip the term, as in mumax3.

use super::field::EffectiveField;
use super::mesh::{Mesh, VectorField};
use super::parallel::{Threads, split3};
use super::params::CellParams;
use crate::physics::{HBAR, MU0, QE};
use crate::{Error, Result};

/// `a x b`.
#[inline(always)]
pub fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `a . b`.
#[inline(always)]
pub fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The Landau-Lifshitz torque `-gamma/(1 + alpha^2) [m x B + alpha m x (m x B)]` in
/// rad/s, for `b` = mu0 H in T and `gamma` in rad/(s T).
#[inline(always)]
pub fn ll_torque(m: [f64; 3], b: [f64; 3], alpha: f64, gamma: f64) -> [f64; 3] {
    let g = -gamma / (1.0 + alpha * alpha);
    let mxb = cross(m, b);
    let mxmxb = cross(m, mxb);
    [
        g * (mxb[0] + alpha * mxmxb[0]),
        g * (mxb[1] + alpha * mxmxb[1]),
        g * (mxb[2] + alpha * mxmxb[2]),
    ]
}

/// Physics of the Slonczewski spin-transfer torque (mumax3's Pol, Lambda,
/// EpsilonPrime, FixedLayer, FreeLayerThickness).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpinTorqueSpec {
    /// Spin polarisation P (the paper: 1).
    pub polarization: f64,
    /// Slonczewski Lambda (the paper: 1).
    pub lambda: f64,
    /// Secondary spin-torque parameter epsilon' (the paper: 0).
    pub epsilon_prime: f64,
    /// Fixed-layer magnetisation p (normalised on build; the paper: e_x).
    pub fixed_layer: [f64; 3],
    /// Free-layer thickness d in m; `None` takes the film thickness `nz dz`.
    pub free_layer_thickness: Option<f64>,
}

impl Default for SpinTorqueSpec {
    /// The paper's: P = 1, Lambda = 1, epsilon' = 0, p = e_x, d = film thickness.
    fn default() -> Self {
        SpinTorqueSpec {
            polarization: 1.0,
            lambda: 1.0,
            epsilon_prime: 0.0,
            fixed_layer: [1.0, 0.0, 0.0],
            free_layer_thickness: None,
        }
    }
}

impl SpinTorqueSpec {
    /// The term on `mesh`, with J = 0 in every cell.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `polarization` (finite, `0 <= P <= 1`),
    /// `lambda` (finite, > 0), `epsilon_prime` (finite), `fixed_layer` (finite,
    /// non-zero) or `free_layer_thickness` (finite, > 0).
    pub fn build(&self, mesh: &Mesh) -> Result<SpinTorque> {
        if !(self.polarization.is_finite() && (0.0..=1.0).contains(&self.polarization)) {
            return Err(Error::invalid(
                "polarization",
                self.polarization,
                "0 <= polarization <= 1",
            ));
        }
        if !(self.lambda.is_finite() && self.lambda > 0.0) {
            return Err(Error::invalid("lambda", self.lambda, "a finite value > 0"));
        }
        if !self.epsilon_prime.is_finite() {
            return Err(Error::invalid(
                "epsilon_prime",
                self.epsilon_prime,
                "a finite value",
            ));
        }
        let n = dot(self.fixed_layer, self.fixed_layer).sqrt();
        if !(n.is_finite() && n > 0.0) {
            return Err(Error::invalid(
                "fixed_layer",
                format!("{:?}", self.fixed_layer),
                "a finite non-zero vector",
            ));
        }
        let d = self
            .free_layer_thickness
            .unwrap_or(mesh.nz() as f64 * mesh.dz());
        if !(d.is_finite() && d > 0.0) {
            return Err(Error::invalid(
                "free_layer_thickness",
                d,
                "a finite value > 0 m",
            ));
        }
        Ok(SpinTorque {
            p: self.fixed_layer.map(|c| c / n),
            polarization: self.polarization,
            lambda: self.lambda,
            epsilon_prime: self.epsilon_prime,
            thickness: d,
            j: vec![0.0; mesh.len()],
        })
    }
}

/// The Slonczewski torque bound to a mesh, with its per-cell current density.
#[derive(Debug, Clone, PartialEq)]
pub struct SpinTorque {
    p: [f64; 3],
    polarization: f64,
    lambda: f64,
    epsilon_prime: f64,
    thickness: f64,
    j: Vec<f64>,
}

impl SpinTorque {
    /// The fixed-layer direction p (unit vector).
    pub fn fixed_layer(&self) -> [f64; 3] {
        self.p
    }

    /// The free-layer thickness d in m.
    pub fn thickness(&self) -> f64 {
        self.thickness
    }

    /// The current density per cell, in A/m^2 (along z).
    pub fn current_density(&self) -> &[f64] {
        &self.j
    }

    /// The torque of this term in rad/s on a cell with magnetisation `m`, current
    /// density `j` (A/m^2), saturation magnetisation `ms` (A/m), damping `alpha` and
    /// gyromagnetic ratio `gamma` (rad/(s T)); zero when `j = 0`.
    #[inline(always)]
    pub fn torque(&self, m: [f64; 3], j: f64, ms: f64, alpha: f64, gamma: f64) -> [f64; 3] {
        if j == 0.0 {
            return [0.0; 3];
        }
        let p = self.p;
        let beta = (HBAR / QE) * j / (self.thickness * ms);
        let l2 = self.lambda * self.lambda;
        let eps = self.polarization * l2 / ((l2 + 1.0) + (l2 - 1.0) * dot(p, m));
        let a = beta * eps;
        let b = beta * self.epsilon_prime;
        let gilb = gamma / (1.0 + alpha * alpha);
        let f_mxpxm = gilb * (a + alpha * b);
        let f_pxm = gilb * (b - alpha * a);
        let pxm = cross(p, m);
        let mxpxm = cross(m, pxm);
        [
            f_mxpxm * mxpxm[0] + f_pxm * pxm[0],
            f_mxpxm * mxpxm[1] + f_pxm * pxm[1],
            f_mxpxm * mxpxm[2] + f_pxm * pxm[2],
        ]
    }
}

/// The right-hand side of the LLG equation on a mesh: effective field, per-cell
/// parameters, optional spin-transfer torque, and the scratch field H.
///
/// [`Llg::torque`] evaluates dm/dt (rad/s) without failing or allocating. The torque
/// does not depend on time explicitly: a time-dependent drive (the current density)
/// is piecewise constant and changed between calls to the solver.
pub struct Llg {
    mesh: Mesh,
    field: EffectiveField,
    params: CellParams,
    stt: Option<SpinTorque>,
    h: VectorField,
    evaluations: u64,
    threads: Threads,
}

impl std::fmt::Debug for Llg {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Llg")
            .field("mesh", &self.mesh)
            .field("terms", &self.field.names())
            .field("spin_torque", &self.stt.is_some())
            .finish_non_exhaustive()
    }
}

impl Llg {
    /// The LLG right-hand side of `field` and `params`, with spin torque if `stt` is
    /// given.
    ///
    /// # Errors
    /// [`Error::Shape`] naming `params` or `spin torque` when they belong to a mesh
    /// other than the field's.
    pub fn new(field: EffectiveField, params: CellParams, stt: Option<SpinTorque>) -> Result<Self> {
        let mesh = *field.mesh();
        if params.mesh() != &mesh {
            return Err(Error::shape(
                "params",
                format!("{:?}", mesh.counts()),
                format!("{:?}", params.mesh().counts()),
            ));
        }
        if let Some(s) = &stt
            && s.j.len() != mesh.len()
        {
            return Err(Error::shape("spin torque cells", mesh.len(), s.j.len()));
        }
        Ok(Llg {
            mesh,
            field,
            params,
            stt,
            h: VectorField::for_mesh(&mesh),
            evaluations: 0,
            threads: Threads::single(),
        })
    }

    /// Runs the field terms and the per-cell torque loops on `n` threads (default 1);
    /// dm/dt does not depend on it. Spawns the workers (`n - 1`) once, here.
    ///
    /// # Errors
    /// As [`Threads::new`].
    pub fn set_threads(&mut self, n: usize) -> Result<()> {
        if n != self.threads.count() {
            self.threads = Threads::new(n)?;
        }
        // Also reaches terms pushed since the last call.
        self.field.set_threads(&self.threads);
        Ok(())
    }

    /// The threads of the torque evaluation.
    pub fn threads(&self) -> &Threads {
        &self.threads
    }

    /// The mesh.
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }

    /// The effective field.
    pub fn field(&self) -> &EffectiveField {
        &self.field
    }

    /// The effective field, mutable (e.g. to push a term).
    pub fn field_mut(&mut self) -> &mut EffectiveField {
        &mut self.field
    }

    /// Replaces the effective field (e.g. to switch an applied field off).
    ///
    /// # Errors
    /// [`Error::Shape`] when it belongs to another mesh.
    pub fn set_field(&mut self, field: EffectiveField) -> Result<()> {
        if field.mesh() != &self.mesh {
            return Err(Error::shape(
                "effective field",
                format!("{:?}", self.mesh.counts()),
                format!("{:?}", field.mesh().counts()),
            ));
        }
        self.field = field;
        self.field.set_threads(&self.threads);
        Ok(())
    }

    /// The per-cell parameters.
    pub fn params(&self) -> &CellParams {
        &self.params
    }

    /// The per-cell parameters, mutable (e.g. a high-damping relaxation stage).
    pub fn params_mut(&mut self) -> &mut CellParams {
        &mut self.params
    }

    /// The spin-transfer torque term, if any.
    pub fn spin_torque(&self) -> Option<&SpinTorque> {
        self.stt.as_ref()
    }

    /// The per-cell current density J (A/m^2) to write the drive into, or `None`
    /// without a spin-torque term. Values must be finite (the solver's NaN check
    /// catches the consequences otherwise).
    pub fn current_density_mut(&mut self) -> Option<&mut [f64]> {
        self.stt.as_mut().map(|s| s.j.as_mut_slice())
    }

    /// Number of torque evaluations so far.
    pub fn evaluations(&self) -> u64 {
        self.evaluations
    }

    /// The effective field H (A/m) of the last torque evaluation.
    pub fn last_field(&self) -> &VectorField {
        &self.h
    }

    /// Writes dm/dt (rad/s) of `m` into `dmdt`.
    ///
    /// # Panics
    /// When `m` or `dmdt` does not have one vector per cell.
    pub fn torque(&mut self, m: &VectorField, dmdt: &mut VectorField) {
        let n = self.mesh.len();
        assert_eq!(m.len(), n, "torque: m has the wrong length");
        assert_eq!(dmdt.len(), n, "torque: dm/dt has the wrong length");
        self.evaluations += 1;
        let ms = self.params.ms();
        let gamma = self.params.gamma();
        self.field.set_field(m, ms, &mut self.h);
        let alpha = self.params.alpha();
        let (h, stt) = (&self.h, self.stt.as_ref());
        let parts = split3(dmdt.components_mut(), 1, n, self.threads.count());
        self.threads.for_each(parts, |(cells, [tx, ty, tz])| {
            let first = cells.start;
            for i in cells {
                let mi = [m.x[i], m.y[i], m.z[i]];
                let b = [MU0 * h.x[i], MU0 * h.y[i], MU0 * h.z[i]];
                let mut t = ll_torque(mi, b, alpha[i], gamma);
                if let Some(stt) = stt {
                    let j = stt.j[i];
                    if j != 0.0 {
                        let s = stt.torque(mi, j, ms, alpha[i], gamma);
                        t = [t[0] + s[0], t[1] + s[1], t[2] + s[2]];
                    }
                }
                let k = i - first;
                tx[k] = t[0];
                ty[k] = t[1];
                tz[k] = t[2];
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::micromag::{ParamsSpec, ZeemanSpec};
    use crate::physics::GAMMA_LL;

    #[test]
    fn ll_torque_precesses_counter_clockwise_and_damps_towards_b() {
        let b = [0.0, 0.0, 0.1];
        let t = ll_torque([1.0, 0.0, 0.0], b, 0.0, GAMMA_LL);
        // m = e_x in B e_z: dm/dt = -gamma m x B = -gamma (0, -B, 0) = +gamma B e_y.
        assert!((t[1] - GAMMA_LL * 0.1).abs() < 1e-6 && t[0] == 0.0 && t[2] == 0.0);
        let alpha = 0.1;
        let t = ll_torque([1.0, 0.0, 0.0], b, alpha, GAMMA_LL);
        let g = GAMMA_LL * 0.1 / (1.0 + alpha * alpha);
        assert!((t[1] - g).abs() < 1e-6 * g);
        assert!(
            (t[2] - alpha * g).abs() < 1e-6 * g,
            "damping pulls m towards +B"
        );
    }

    #[test]
    fn slonczewski_at_m_equals_ez_matches_the_hand_value() {
        // Single cell, no field: only the spin torque acts.
        let mesh = Mesh::new(1, 1, 1, 5e-9, 5e-9, 4e-9).unwrap();
        let (ms, alpha, j) = (1e6, 0.1, 1e11);
        let params = ParamsSpec::uniform(ms, alpha, GAMMA_LL)
            .build(&mesh)
            .unwrap();
        let stt = SpinTorqueSpec::default().build(&mesh).unwrap();
        assert_eq!(stt.thickness(), 4e-9);
        let mut llg = Llg::new(EffectiveField::new(&mesh), params, Some(stt)).unwrap();
        llg.current_density_mut().unwrap()[0] = j;
        let m = VectorField::uniform(1, [0.0, 0.0, 1.0]);
        let mut t = VectorField::zeros(1);
        llg.torque(&m, &mut t);
        // By hand: beta = hbar J / (e Ms d), epsilon = 1/2 (Lambda = 1, P = 1),
        // p x m = e_x x e_z = -e_y, m x (p x m) = e_z x (-e_y) = +e_x, so
        // dm/dt = gamma/(1+alpha^2) beta/2 [e_x - alpha (-e_y)] = g (1, alpha, 0).
        let beta = 1.054_571_817e-34 * 1e11 / (1.602_176_634e-19 * 1e6 * 4e-9);
        let g = 1.7595e11 / (1.0 + 0.01) * beta * 0.5;
        let got = t.get(0);
        assert!((got[0] - g).abs() < 1e-12 * g, "{got:?} vs {g}");
        assert!((got[1] - alpha * g).abs() < 1e-12 * g, "{got:?}");
        assert!(got[2].abs() < 1e-12 * g, "{got:?}");
        assert!(got[0] > 0.0, "J > 0 turns m towards p = +e_x");
        // Reversing J reverses the torque.
        llg.current_density_mut().unwrap()[0] = -j;
        llg.torque(&m, &mut t);
        assert!((t.x[0] + g).abs() < 1e-12 * g);
    }

    #[test]
    fn slonczewski_general_lambda_matches_the_vector_identity() {
        let mesh = Mesh::new(1, 1, 1, 5e-9, 5e-9, 4e-9).unwrap();
        let spec = SpinTorqueSpec {
            polarization: 0.6,
            lambda: 2.0,
            epsilon_prime: 0.05,
            fixed_layer: [2.0, 0.0, 0.0],
            free_layer_thickness: Some(3e-9),
        };
        let stt = spec.build(&mesh).unwrap();
        let m0 = [0.3, -0.2, 0.9];
        let nm = dot(m0, m0).sqrt();
        let m = m0.map(|c| c / nm);
        let (j, ms, alpha, gamma) = (2e11, 8e5, 0.02, GAMMA_LL);
        let t = stt.torque(m, j, ms, alpha, gamma);
        // m x (p x m) = p - (m . p) m; p x m by components, p = e_x.
        let mp = m[0];
        let mxpxm = [1.0 - mp * m[0], -mp * m[1], -mp * m[2]];
        let pxm = [0.0, -m[2], m[1]];
        let beta = HBAR * j / (QE * ms * 3e-9);
        let eps = 0.6 * 4.0 / (5.0 + 3.0 * mp);
        let g = gamma / (1.0 + alpha * alpha);
        for c in 0..3 {
            let want = g * beta * ((eps + alpha * 0.05) * mxpxm[c] + (0.05 - alpha * eps) * pxm[c]);
            assert!(
                (t[c] - want).abs() < 1e-12 * want.abs().max(1.0),
                "{c}: {} vs {want}",
                t[c]
            );
        }
        // The torque is perpendicular to m.
        assert!(dot(t, m).abs() < 1e-9 * dot(t, t).sqrt());
    }

    #[test]
    fn llg_rejects_parts_of_other_meshes() {
        let mesh = Mesh::new(4, 4, 1, 5e-9, 5e-9, 4e-9).unwrap();
        let other = Mesh::new(2, 4, 1, 5e-9, 5e-9, 4e-9).unwrap();
        let params = ParamsSpec::uniform(1e6, 0.1, GAMMA_LL)
            .build(&other)
            .unwrap();
        assert!(Llg::new(EffectiveField::new(&mesh), params, None).is_err());
        let params = ParamsSpec::uniform(1e6, 0.1, GAMMA_LL)
            .build(&mesh)
            .unwrap();
        let stt = SpinTorqueSpec::default().build(&other).unwrap();
        assert!(Llg::new(EffectiveField::new(&mesh), params.clone(), Some(stt)).is_err());
        let mut llg = Llg::new(EffectiveField::new(&mesh), params, None).unwrap();
        assert!(llg.current_density_mut().is_none());
        let mut f = EffectiveField::new(&other);
        f.push(Box::new(
            ZeemanSpec { mu0_h: [0.0; 3] }.build(&other).unwrap(),
        ));
        assert!(llg.set_field(f).is_err());
        assert!(
            SpinTorqueSpec {
                fixed_layer: [0.0; 3],
                ..Default::default()
            }
            .build(&mesh)
            .is_err()
        );
    }
}
