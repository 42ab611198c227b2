//! Material, field and contact parameters in SI units, shared by both device models.
//!
//! Defaults are the paper's (DESIGN §2): a Co2MnSi film 4 nm thick, Ms = 1000 kA/m,
//! Aex = 23.5 pJ/m, alpha = 5e-4, mu0 H0 = 1.5 T along +z, gamma = mumax3's GammaLL.

use crate::{Error, Result};

/// Vacuum permeability in T m / A (the pre-2019 exact value, as mumax3 uses).
pub const MU0: f64 = 4.0e-7 * std::f64::consts::PI;
/// Reduced Planck constant in J s.
pub const HBAR: f64 = 1.054_571_817e-34;
/// Elementary charge in C.
pub const QE: f64 = 1.602_176_634e-19;
/// mumax3's gyromagnetic ratio GammaLL in rad / (s T).
pub const GAMMA_LL: f64 = 1.7595e11;

/// The magnetic film and its drive, in SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct Material {
    /// Saturation magnetisation Ms in A/m.
    pub ms: f64,
    /// Exchange stiffness Aex in J/m.
    pub aex: f64,
    /// Gilbert damping alpha (dimensionless).
    pub alpha: f64,
    /// External field mu0 H0 along +z in T.
    pub mu0_h0: f64,
    /// Gyromagnetic ratio in rad / (s T).
    pub gamma: f64,
    /// Film thickness d in m.
    pub thickness: f64,
    /// Spin polarisation P of the injected current.
    pub polarization: f64,
}

impl Default for Material {
    fn default() -> Self {
        Material {
            ms: 1.0e6,
            aex: 23.5e-12,
            alpha: 5e-4,
            mu0_h0: 1.5,
            gamma: GAMMA_LL,
            thickness: 4e-9,
            polarization: 1.0,
        }
    }
}

impl Material {
    /// Checks every field; the error names the field, its value and the allowed range.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for the first field out of range.
    pub fn validate(&self) -> Result<()> {
        positive("ms", self.ms)?;
        positive("aex", self.aex)?;
        if !(self.alpha.is_finite() && self.alpha > 0.0 && self.alpha <= 1.0) {
            return Err(Error::invalid("alpha", self.alpha, "0 < alpha <= 1"));
        }
        if !(self.mu0_h0.is_finite() && self.mu0_h0 > MU0 * self.ms) {
            return Err(Error::invalid(
                "mu0_h0",
                self.mu0_h0,
                &format!(
                    "a field above the thin-film demag field mu0 Ms = {:.4} T, so that m = e_z is stable",
                    MU0 * self.ms
                ),
            ));
        }
        positive("gamma", self.gamma)?;
        positive("thickness", self.thickness)?;
        if !(self.polarization.is_finite() && self.polarization > 0.0 && self.polarization <= 1.0) {
            return Err(Error::invalid(
                "polarization",
                self.polarization,
                "0 < polarization <= 1",
            ));
        }
        Ok(())
    }

    /// Time unit of the theory, tau0 = 1 / (gamma mu0 Ms), in s (~4.52 ps by default).
    pub fn tau0(&self) -> f64 {
        1.0 / (self.gamma * MU0 * self.ms)
    }

    /// Exchange length l0 = sqrt(2 Aex / (mu0 Ms^2)), in m (~6.12 nm by default).
    pub fn exchange_length(&self) -> f64 {
        (2.0 * self.aex / (MU0 * self.ms * self.ms)).sqrt()
    }

    /// Reduced field h~ = H0 / Ms - 1: external field minus the thin-film demag field.
    pub fn reduced_field(&self) -> f64 {
        self.mu0_h0 / (MU0 * self.ms) - 1.0
    }

    /// Unit of current density of the theory, j0 = 4 Ms^2 e d mu0 / (hbar P), in A/m^2.
    ///
    /// The paper prints j0 with an extra factor pi a^2, which makes it a current, not a
    /// current density; the reduced drive sigma = J / j0 of `LLG.th` needs the density form.
    pub fn current_unit(&self) -> f64 {
        4.0 * self.ms * self.ms * QE * self.thickness * MU0 / (HBAR * self.polarization)
    }

    /// Forward-volume group velocity at k -> 0, gamma mu0 Ms d / 4, in m/s (~221 m/s).
    pub fn group_velocity(&self) -> f64 {
        self.gamma * MU0 * self.ms * self.thickness / 4.0
    }
}

fn positive(field: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(field, v, "a finite value > 0"))
    }
}

/// The paper's reference current density jc = 2e-4 A / (pi a^2) for contact radius `a` (m).
pub fn reference_current_density(radius: f64) -> f64 {
    2e-4 / (std::f64::consts::PI * radius * radius)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reduced_units_match_the_design_values() {
        let m = Material::default();
        assert!((m.tau0() - 4.5227e-12).abs() < 1e-15, "tau0 {}", m.tau0());
        assert!((m.exchange_length() - 6.1156e-9).abs() < 1e-12);
        assert!((m.reduced_field() - 0.193662).abs() < 1e-6);
        assert!((m.thickness / m.exchange_length() - 0.654).abs() < 1e-3);
        assert!((m.group_velocity() - 221.105).abs() < 1e-2);
    }

    #[test]
    fn drive_per_unit_input_matches_the_reference_kernels() {
        // response_kernels/*.json: sigma_per_u = 2 jc / j0 = 0.01042043976952228.
        let m = Material::default();
        let s = 2.0 * reference_current_density(20e-9) / m.current_unit();
        assert!(
            (s - 0.010_420_439_769_522_28).abs() < 1e-12,
            "sigma per U {s}"
        );
    }

    #[test]
    fn validation_names_the_field() {
        let mut m = Material::default();
        m.alpha = -1.0;
        let e = m.validate().unwrap_err().to_string();
        assert!(e.contains("alpha") && e.contains("-1"), "{e}");
        let mut m = Material::default();
        m.mu0_h0 = 1.0;
        assert!(m.validate().unwrap_err().to_string().contains("mu0_h0"));
    }
}
