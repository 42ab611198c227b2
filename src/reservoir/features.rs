//! Readout features from one input step's contact states (DESIGN §3).
//!
//! The reservoir state X_n holds m at every contact at the end of every theta slot of step
//! n, ordered contact-major as in the paper's `readout.mx.virtual`: index i * Nv + k.
//! Means are subtracted by the readouts, not here.

use crate::device::ContactStates;
use crate::named::named_enum;
use crate::{Error, Result};

named_enum! {
    /// Which magnetisation components make the feature vector.
    pub enum FeatureKind for "readout" {
        /// m_x: Np Nv features.
        Linear = "linear",
        /// m_x and m_x^2 (`nonl.readout`): 2 Np Nv features. The paper's default.
        Quadratic = "quadratic",
        /// m_x and m_z (Supplementary `sec.mumaxmxmz`): 2 Np Nv features.
        Xz = "xz",
    }
}

impl FeatureKind {
    /// Feature count for Np contacts and Nv virtual nodes.
    pub fn count(&self, np: usize, nv: usize) -> usize {
        match self {
            FeatureKind::Linear => np * nv,
            _ => 2 * np * nv,
        }
    }

    /// Writes the features of one step (`states` holds exactly Nv slots) into `row`.
    ///
    /// # Errors
    /// [`Error::Shape`] when `row` does not have [`FeatureKind::count`] entries.
    pub fn extract(&self, states: &ContactStates, row: &mut [f64]) -> Result<()> {
        let np = states.n_contacts;
        let nv = states.n_slots();
        let n = np * nv;
        if row.len() != self.count(np, nv) {
            return Err(Error::shape("feature row", self.count(np, nv), row.len()));
        }
        for i in 0..np {
            for k in 0..nv {
                let src = k * np + i;
                let dst = i * nv + k;
                let mx = states.mx[src];
                row[dst] = mx;
                match self {
                    FeatureKind::Linear => {}
                    FeatureKind::Quadratic => row[n + dst] = mx * mx,
                    FeatureKind::Xz => row[n + dst] = states.mz[src],
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_is_contact_major() {
        let s = ContactStates {
            n_contacts: 2,
            mx: vec![1.0, 2.0, 3.0, 4.0], // slot 0: (1, 2), slot 1: (3, 4)
            my: vec![0.0; 4],
            mz: vec![0.5, 0.6, 0.7, 0.8],
        };
        let mut row = vec![0.0; 8];
        FeatureKind::Quadratic.extract(&s, &mut row).unwrap();
        assert_eq!(row, vec![1.0, 3.0, 2.0, 4.0, 1.0, 9.0, 4.0, 16.0]);
        FeatureKind::Xz.extract(&s, &mut row).unwrap();
        assert_eq!(&row[4..], &[0.5, 0.7, 0.6, 0.8]);
        let mut short = vec![0.0; 4];
        FeatureKind::Linear.extract(&s, &mut short).unwrap();
        assert_eq!(short, vec![1.0, 3.0, 2.0, 4.0]);
        assert!(FeatureKind::Quadratic.extract(&s, &mut short).is_err());
        assert!(
            FeatureKind::parse("cubic")
                .unwrap_err()
                .to_string()
                .contains("readout")
        );
    }
}
