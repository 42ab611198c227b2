//! The reservoir protocol: masks, multiplexing, features and readouts (DESIGN §3).
//!
//! [`Reservoir`] drives any [`Device`]: input U_n is held for Nv slots of duration theta;
//! contact i receives j = 2 jc B_i\[k\] U_n in slot k ([`encoder`]); the device's m at the end
//! of each slot becomes one feature row per step ([`features`]).
pub mod encoder;
pub mod features;
pub mod mask;
pub mod readout;
pub mod rls;
pub mod standardise;

use crate::device::{ContactStates, Device};
use crate::{Error, Result};
use encoder::{Encoder, InputScale};
use features::FeatureKind;
use nalgebra::DMatrix;

/// A device, its input encoder and the feature map.
pub struct Reservoir {
    device: Box<dyn Device>,
    encoder: Encoder,
    features: FeatureKind,
    states: ContactStates,
    currents: Vec<f64>,
}

impl Reservoir {
    /// Wraps `device` with an encoder of one mask per input variable (Np = the device's).
    ///
    /// # Errors
    /// [`Error::Shape`] when the masks do not match the device.
    pub fn new(device: Box<dyn Device>, encoder: Encoder, features: FeatureKind) -> Result<Self> {
        let np = device.n_contacts();
        if encoder.n_contacts() != np {
            return Err(Error::shape(
                "mask",
                format!("{np} contacts x {} slots", encoder.n_virtual()),
                format!("{} x {}", encoder.n_contacts(), encoder.n_virtual()),
            ));
        }
        Ok(Reservoir {
            states: ContactStates::new(np),
            device,
            encoder,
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
        self.encoder.n_virtual()
    }

    /// The device.
    pub fn device(&self) -> &dyn Device {
        self.device.as_ref()
    }

    /// Mutable access to the device (reset, status).
    pub fn device_mut(&mut self) -> &mut dyn Device {
        self.device.as_mut()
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
        let mut step_states = ContactStates::new(np);
        step_states.resize(nv);
        for (c, chunk) in u.chunks(16_384).enumerate() {
            self.currents.clear();
            self.currents.resize(chunk.len() * per_step, 0.0);
            for (t, &un) in chunk.iter().enumerate() {
                let j = &mut self.currents[t * per_step..(t + 1) * per_step];
                self.encoder.encode(&[un], InputScale::IDENTITY, j)?;
            }
            self.device.process(&self.currents, &mut self.states)?;
            for t in 0..chunk.len() {
                let r = t * per_step..(t + 1) * per_step;
                step_states.mx.copy_from_slice(&self.states.mx[r.clone()]);
                step_states.my.copy_from_slice(&self.states.my[r.clone()]);
                step_states.mz.copy_from_slice(&self.states.mz[r]);
                self.features.extract(&step_states, &mut row)?;
                x.row_mut(c * 16_384 + t).copy_from_slice(&row);
            }
        }
        Ok(x)
    }
}
