//! The reservoir protocol: masks, multiplexing, features and readouts (DESIGN §3).
//!
//! [`Reservoir`] drives any [`Device`]: input U_n is held for Nv slots of duration theta;
//! contact i receives j = 2 jc B_i[k] U_n in slot k; the device's m at the end of each slot
//! becomes one feature row per step.
pub mod features;
pub mod mask;
pub mod readout;

use crate::device::{ContactStates, Device};
use crate::{Error, Result};
use features::FeatureKind;
use mask::Mask;
use nalgebra::DMatrix;

/// A device, its masks and the feature map.
pub struct Reservoir {
    device: Box<dyn Device>,
    /// One mask per input variable.
    masks: Vec<Mask>,
    /// Current density per unit of masked input: 2 jc, A/m^2.
    current_per_input: f64,
    features: FeatureKind,
    states: ContactStates,
    currents: Vec<f64>,
}

impl Reservoir {
    /// Wraps `device` with one mask per input variable (all Np x Nv, Np = the device's).
    ///
    /// # Errors
    /// [`Error::Shape`] when a mask does not match the device or there is no mask.
    pub fn new(
        device: Box<dyn Device>,
        masks: Vec<Mask>,
        current_per_input: f64,
        features: FeatureKind,
    ) -> Result<Self> {
        let np = device.n_contacts();
        let Some(first) = masks.first() else {
            return Err(Error::shape("masks", "at least one mask", 0));
        };
        let nv = first.n_virtual();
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
        Ok(Reservoir {
            states: ContactStates::new(np),
            device,
            masks,
            current_per_input,
            features,
            currents: Vec::new(),
        })
    }

    /// Features per step.
    pub fn n_features(&self) -> usize {
        self.features
            .count(self.device.n_contacts(), self.n_virtual())
    }

    /// Virtual nodes per step Nv.
    pub fn n_virtual(&self) -> usize {
        self.masks[0].n_virtual()
    }

    /// The device.
    pub fn device(&self) -> &dyn Device {
        self.device.as_ref()
    }

    /// Mutable access to the device (reset, status).
    pub fn device_mut(&mut self) -> &mut dyn Device {
        self.device.as_mut()
    }

    /// The masks.
    pub fn masks(&self) -> &[Mask] {
        &self.masks
    }

    /// Masked input of contact i in slot k for one step: sum_l B^(l)_i[k] u_l.
    pub fn masked_input(&self, inputs: &[f64], slot: usize, contact: usize) -> f64 {
        self.masks
            .iter()
            .zip(inputs)
            .map(|(m, u)| m.get(slot, contact) * u)
            .sum()
    }

    /// Feeds one step with an already masked input `u_tilde[k * np + i]` (`[slot][contact]`,
    /// dimensionless, the paper's U~) and writes the features into `row`.
    ///
    /// # Errors
    /// Shape errors, non-finite inputs, device failures.
    pub fn step_masked(&mut self, u_tilde: &[f64], row: &mut [f64]) -> Result<()> {
        let np = self.device.n_contacts();
        let nv = self.n_virtual();
        if u_tilde.len() != np * nv {
            return Err(Error::shape("masked input", np * nv, u_tilde.len()));
        }
        self.currents.clear();
        self.currents
            .extend(u_tilde.iter().map(|u| u * self.current_per_input));
        self.device.process(&self.currents, &mut self.states)?;
        self.features.extract(&self.states, row)
    }

    /// Runs a scalar input series through the first mask and returns the T x N features.
    ///
    /// The whole series goes to the device in segments of up to 16384 steps, so that
    /// backends can use their open-loop fast paths.
    ///
    /// # Errors
    /// Non-finite inputs, device failures.
    pub fn run_scalar(&mut self, u: &[f64]) -> Result<DMatrix<f64>> {
        if let Some(t) = u.iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFinite {
                what: "input".into(),
                index: format!("step {t}"),
                value: u[t],
            });
        }
        let np = self.device.n_contacts();
        let nv = self.n_virtual();
        let n = self.n_features();
        let per_step = np * nv;
        let mut x = DMatrix::zeros(u.len(), n);
        let mut row = vec![0.0; n];
        let mask = self.masks[0].values().to_vec();
        let mut step_states = ContactStates::new(np);
        step_states.resize(nv);
        for (c, chunk) in u.chunks(16_384).enumerate() {
            self.currents.clear();
            for &un in chunk {
                self.currents
                    .extend(mask.iter().map(|b| b * un * self.current_per_input));
            }
            self.device.process(&self.currents, &mut self.states)?;
            for t in 0..chunk.len() {
                let r = t * per_step..(t + 1) * per_step;
                step_states.mx.copy_from_slice(&self.states.mx[r.clone()]);
                step_states.my.copy_from_slice(&self.states.my[r.clone()]);
                step_states.mz.copy_from_slice(&self.states.mz[r]);
                self.features.extract(&step_states, &mut row)?;
                let global = c * 16_384 + t;
                for (j, v) in row.iter().enumerate() {
                    x[(global, j)] = *v;
                }
            }
        }
        Ok(x)
    }
}
