//! Time-multiplexing masks (DESIGN §3): each physical node i has its own tau-periodic binary
//! mask B_i\[k\], constant over each theta slot k = 0..Nv-1.

use crate::{Error, Result};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The two mask alphabets of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MaskValues {
    /// {0, 1}: MC, IPC and NARMA10.
    ZeroOne,
    /// {-1, 1}: Lorenz.
    PlusMinusOne,
}

/// A binary mask, `values[k * np + i]` = B_i\[k\] (`[slot][contact]`).
#[derive(Debug, Clone, PartialEq)]
pub struct Mask {
    n_contacts: usize,
    n_virtual: usize,
    values: Vec<f64>,
}

impl Mask {
    /// Draws a mask with i.i.d. equiprobable entries from ChaCha8 seeded with `seed`
    /// (same seed, same mask on every platform). `stream` separates independent masks
    /// drawn from one seed (Lorenz uses streams 0, 1, 2 for A1, A2, A3).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] when `np` or `nv` is 0 or above 1024.
    pub fn random(
        np: usize,
        nv: usize,
        values: MaskValues,
        seed: u64,
        stream: u64,
    ) -> Result<Self> {
        if np == 0 || np > 1024 {
            return Err(Error::invalid("np", np, "1 <= np <= 1024"));
        }
        if nv == 0 || nv > 1024 {
            return Err(Error::invalid("nv", nv, "1 <= nv <= 1024"));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        let (lo, hi) = match values {
            MaskValues::ZeroOne => (0.0, 1.0),
            MaskValues::PlusMinusOne => (-1.0, 1.0),
        };
        let values = (0..np * nv)
            .map(|_| if rng.random::<bool>() { hi } else { lo })
            .collect();
        Ok(Mask {
            n_contacts: np,
            n_virtual: nv,
            values,
        })
    }

    /// A mask from explicit values `[slot][contact]`.
    ///
    /// # Errors
    /// [`Error::Shape`] when `values.len() != np * nv`, [`Error::NonFinite`] for NaN/inf.
    pub fn from_values(np: usize, nv: usize, values: Vec<f64>) -> Result<Self> {
        if np == 0 || nv == 0 || values.len() != np * nv {
            return Err(Error::shape(
                "mask",
                format!("{np} x {nv} values"),
                values.len(),
            ));
        }
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFinite {
                what: "mask".into(),
                index: i.to_string(),
                value: values[i],
            });
        }
        Ok(Mask {
            n_contacts: np,
            n_virtual: nv,
            values,
        })
    }

    /// Number of physical nodes Np.
    pub fn n_contacts(&self) -> usize {
        self.n_contacts
    }

    /// Number of virtual nodes (slots per input step) Nv.
    pub fn n_virtual(&self) -> usize {
        self.n_virtual
    }

    /// B_i\[k\].
    pub fn get(&self, slot: usize, contact: usize) -> f64 {
        self.values[slot * self.n_contacts + contact]
    }

    /// All values, `[slot][contact]`.
    pub fn values(&self) -> &[f64] {
        &self.values
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn masks_are_reproducible_from_the_seed() {
        let a = Mask::random(8, 8, MaskValues::ZeroOne, 42, 0).unwrap();
        let b = Mask::random(8, 8, MaskValues::ZeroOne, 42, 0).unwrap();
        let c = Mask::random(8, 8, MaskValues::ZeroOne, 43, 0).unwrap();
        let d = Mask::random(8, 8, MaskValues::ZeroOne, 42, 1).unwrap();
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_ne!(a, d);
        assert!(a.values().iter().all(|&v| v == 0.0 || v == 1.0));
        let ones = a.values().iter().filter(|&&v| v == 1.0).count();
        assert!((16..=48).contains(&ones), "{ones} ones of 64");
        let pm = Mask::random(8, 8, MaskValues::PlusMinusOne, 42, 0).unwrap();
        assert!(pm.values().iter().all(|&v| v == -1.0 || v == 1.0));
    }

    #[test]
    fn bad_masks_are_rejected() {
        assert!(Mask::random(0, 8, MaskValues::ZeroOne, 1, 0).is_err());
        assert!(Mask::from_values(2, 2, vec![1.0; 3]).is_err());
        assert!(Mask::from_values(2, 1, vec![1.0, f64::NAN]).is_err());
    }
}
