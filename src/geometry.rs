//! Contact geometry: Np nanocontacts equally spaced on a circle of radius R0 about the
//! film centre (DESIGN §2). Positions are relative to the centre, in metres.

use crate::{Error, Result};

/// Np cylindrical contacts of radius `radius` on a circle of radius `r0`.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactRing {
    /// Number of contacts Np.
    pub n_contacts: usize,
    /// Radius R0 of the circle of contact centres, in m.
    pub r0: f64,
    /// Contact radius a, in m.
    pub radius: f64,
}

impl ContactRing {
    /// A ring with validated parameters.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] when Np is 0 or above 64, R0 is negative or not finite,
    /// the radius is not positive, or neighbouring contacts overlap.
    pub fn new(n_contacts: usize, r0: f64, radius: f64) -> Result<Self> {
        if n_contacts == 0 || n_contacts > 64 {
            return Err(Error::invalid("np", n_contacts, "1 <= np <= 64"));
        }
        if !(radius.is_finite() && radius > 0.0) {
            return Err(Error::invalid(
                "contact_radius",
                radius,
                "a finite value > 0 m",
            ));
        }
        if !(r0.is_finite() && r0 >= 0.0) {
            return Err(Error::invalid("r0", r0, "a finite value >= 0 m"));
        }
        let ring = ContactRing {
            n_contacts,
            r0,
            radius,
        };
        if n_contacts > 1 && ring.distance_by_offset(1) < 2.0 * radius {
            return Err(Error::invalid(
                "r0",
                r0,
                &format!(
                    "a circle on which {n_contacts} contacts of radius {radius:e} m do not overlap \
                     (r0 >= {:e} m)",
                    radius / (std::f64::consts::PI / n_contacts as f64).sin()
                ),
            ));
        }
        Ok(ring)
    }

    /// Centre of contact `i` (counter-clockwise from +x), in m relative to the film centre.
    pub fn position(&self, i: usize) -> (f64, f64) {
        let phi = 2.0 * std::f64::consts::PI * i as f64 / self.n_contacts as f64;
        (self.r0 * phi.cos(), self.r0 * phi.sin())
    }

    /// Distance between contacts whose indices differ by `offset` (mod Np): 2 R0 sin(pi d / Np).
    pub fn distance_by_offset(&self, offset: usize) -> f64 {
        let d = offset % self.n_contacts;
        2.0 * self.r0 * (std::f64::consts::PI * d as f64 / self.n_contacts as f64).sin()
    }

    /// Distance R_ij between contacts i and j, in m.
    pub fn distance(&self, i: usize, j: usize) -> f64 {
        self.distance_by_offset((j + self.n_contacts - i % self.n_contacts) % self.n_contacts)
    }

    /// The distinct distances, ascending, with the offsets d = 0..Np-1 that map to each.
    ///
    /// On a ring R_ij depends only on (j - i) mod Np and offsets d and Np - d are equal,
    /// so there are floor(Np / 2) + 1 classes.
    pub fn distance_classes(&self) -> (Vec<f64>, Vec<usize>) {
        let n = self.n_contacts;
        let n_classes = n / 2 + 1;
        let distances = (0..n_classes).map(|d| self.distance_by_offset(d)).collect();
        let class_of_offset = (0..n).map(|d| d.min(n - d)).collect();
        (distances, class_of_offset)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances_of_the_default_ring() {
        let ring = ContactRing::new(8, 250e-9, 20e-9).unwrap();
        let (d, class) = ring.distance_classes();
        let expect = [
            0.0,
            191.341_716_182_544_87,
            353.553_390_593_273_6,
            461.939_766_255_643_4,
            500.0,
        ];
        for (a, b) in d.iter().zip(expect) {
            assert!((a * 1e9 - b).abs() < 1e-9, "{a} vs {b}");
        }
        assert_eq!(class, vec![0, 1, 2, 3, 4, 3, 2, 1]);
        let (x, y) = ring.position(2);
        assert!(x.abs() < 1e-20 && (y - 250e-9).abs() < 1e-20);
        for i in 0..8 {
            for j in 0..8 {
                let (xi, yi) = ring.position(i);
                let (xj, yj) = ring.position(j);
                let direct = ((xi - xj).powi(2) + (yi - yj).powi(2)).sqrt();
                assert!((ring.distance(i, j) - direct).abs() < 1e-18);
            }
        }
    }

    #[test]
    fn overlapping_or_bad_rings_are_rejected() {
        assert!(ContactRing::new(0, 250e-9, 20e-9).is_err());
        let e = ContactRing::new(8, 30e-9, 20e-9).unwrap_err().to_string();
        assert!(e.contains("r0") && e.contains("overlap"), "{e}");
        assert!(ContactRing::new(8, f64::NAN, 20e-9).is_err());
        assert!(ContactRing::new(1, 0.0, 20e-9).is_ok());
    }
}
