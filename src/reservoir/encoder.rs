//! The input side of the protocol (DESIGN §3): masks, time multiplexing and input scaling.
//!
//! Input step U_n (one value per input variable) is held for Nv slots; contact i receives
//! `u~ = s(sum_l B^(l)_i[k] u_l)` in slot k, `s` the step's [`InputScale`], as the current
//! density `j = 2 jc u~`. Every driver (the offline tasks, the readout node, `swrc eval`)
//! encodes through [`Encoder::encode`], so their currents are the same bits.

use crate::reservoir::mask::{Mask, MaskValues};
use crate::{Error, Result};

/// The affine map `u~ = (m - lo) * scale` applied to each masked input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputScale {
    /// Subtracted first.
    pub lo: f64,
    /// Then multiplied.
    pub scale: f64,
}

impl InputScale {
    /// No scaling (`lo = 0`, `scale = 1`: exact, every bit of the masked input kept).
    pub const IDENTITY: InputScale = InputScale {
        lo: 0.0,
        scale: 1.0,
    };

    /// The map of the range `[lo, hi]` onto `[0, width]`; `scale = 0` when the range is
    /// empty (see [`has_range`](Self::has_range)).
    pub fn onto(lo: f64, hi: f64, width: f64) -> Self {
        let scale = if hi > lo { width / (hi - lo) } else { 0.0 };
        InputScale { lo, scale }
    }

    /// Whether the range this map was made from had any width.
    pub fn has_range(&self) -> bool {
        self.scale > 0.0
    }

    /// `(m - lo) * scale`.
    pub fn apply(&self, m: f64) -> f64 {
        (m - self.lo) * self.scale
    }
}

/// The masks of each input variable and the current per unit of masked input.
#[derive(Debug, Clone)]
pub struct Encoder {
    masks: Vec<Mask>,
    /// Current density per unit of masked input: 2 jc, A/m^2.
    current_per_input: f64,
}

impl Encoder {
    /// One mask per input variable (all Np x Nv).
    ///
    /// # Errors
    /// [`Error::Shape`] without a mask or with masks of different shapes,
    /// [`Error::InvalidParameter`] for a negative or non-finite `current_per_input`.
    pub fn new(masks: Vec<Mask>, current_per_input: f64) -> Result<Self> {
        let Some(first) = masks.first() else {
            return Err(Error::shape("masks", "at least one mask", 0));
        };
        let (np, nv) = (first.n_contacts(), first.n_virtual());
        for m in &masks {
            if m.n_contacts() != np || m.n_virtual() != nv {
                return Err(Error::shape(
                    "mask",
                    format!("{np} contacts x {nv} slots"),
                    format!("{} x {}", m.n_contacts(), m.n_virtual()),
                ));
            }
        }
        if !(current_per_input.is_finite() && current_per_input >= 0.0) {
            return Err(Error::invalid(
                "current_per_input",
                current_per_input,
                "a finite value >= 0 A/m^2",
            ));
        }
        Ok(Encoder {
            masks,
            current_per_input,
        })
    }

    /// `n_masks` masks drawn from `seed` (ChaCha8 streams 0, 1, ...).
    ///
    /// # Errors
    /// As [`Mask::random`] and [`Encoder::new`].
    pub fn seeded(
        np: usize,
        nv: usize,
        values: MaskValues,
        seed: u64,
        n_masks: usize,
        current_per_input: f64,
    ) -> Result<Self> {
        let masks = (0..n_masks as u64)
            .map(|s| Mask::random(np, nv, values, seed, s))
            .collect::<Result<Vec<_>>>()?;
        Encoder::new(masks, current_per_input)
    }

    /// Contacts Np.
    pub fn n_contacts(&self) -> usize {
        self.masks[0].n_contacts()
    }

    /// Virtual nodes (slots per step) Nv.
    pub fn n_virtual(&self) -> usize {
        self.masks[0].n_virtual()
    }

    /// The masks, one per input variable.
    pub fn masks(&self) -> &[Mask] {
        &self.masks
    }

    /// Masked input of contact i in slot k: sum_l B^(l)_i\[k\] u_l, summed from the first
    /// term (one mask: exactly `B_i[k] u`).
    pub fn masked(&self, inputs: &[f64], slot: usize, contact: usize) -> f64 {
        let mut terms = self
            .masks
            .iter()
            .zip(inputs)
            .map(|(m, u)| m.get(slot, contact) * u);
        let first = terms.next().unwrap_or(0.0);
        terms.fold(first, |s, t| s + t)
    }

    /// The map of the masked inputs of `steps` onto `[0, width]` (the Lorenz input scaling:
    /// the range seen over the teacher-forced window).
    pub fn range_scale<'a>(
        &self,
        steps: impl IntoIterator<Item = &'a [f64]>,
        width: f64,
    ) -> InputScale {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for a in steps {
            for k in 0..self.n_virtual() {
                for i in 0..self.n_contacts() {
                    let v = self.masked(a, k, i);
                    lo = lo.min(v);
                    hi = hi.max(v);
                }
            }
        }
        InputScale::onto(lo, hi, width)
    }

    /// The current densities of one step, `currents[k * np + i]` (`[slot][contact]`):
    /// `scale(masked) * 2 jc`.
    ///
    /// # Errors
    /// [`Error::Shape`] when `currents` is not Np x Nv long.
    pub fn encode(&self, inputs: &[f64], scale: InputScale, currents: &mut [f64]) -> Result<()> {
        let (np, nv) = (self.n_contacts(), self.n_virtual());
        if currents.len() != np * nv {
            return Err(Error::shape("currents", np * nv, currents.len()));
        }
        for k in 0..nv {
            for i in 0..np {
                currents[k * np + i] =
                    scale.apply(self.masked(inputs, k, i)) * self.current_per_input;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_mask_encodes_b_u_jc_exactly() {
        let e = Encoder::seeded(4, 3, MaskValues::ZeroOne, 7, 1, 3.7e10).unwrap();
        let mut j = vec![0.0; 12];
        e.encode(&[0.3141], InputScale::IDENTITY, &mut j).unwrap();
        for (b, j) in e.masks()[0].values().iter().zip(&j) {
            assert_eq!(j.to_bits(), (b * 0.3141 * 3.7e10).to_bits());
        }
    }

    #[test]
    fn the_range_scale_maps_the_window_onto_its_width() {
        let e = Encoder::seeded(3, 2, MaskValues::PlusMinusOne, 1, 3, 1.0).unwrap();
        let steps = [[1.0, -2.0, 0.5], [0.1, 0.2, 0.3]];
        let s = e.range_scale(steps.iter().map(|a| a.as_slice()), 0.5);
        assert!(s.has_range());
        let mut j = vec![0.0; 6];
        for a in &steps {
            e.encode(a, s, &mut j).unwrap();
            assert!(j.iter().all(|v| (-1e-12..=0.5 + 1e-12).contains(v)));
        }
        assert!(!InputScale::onto(1.0, 1.0, 0.5).has_range());
        assert!(e.encode(&[1.0, 1.0, 1.0], s, &mut [0.0; 5]).is_err());
    }
}
