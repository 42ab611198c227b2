//! The protocol against an in-process device: the offline drivers (`swrc run narma10`,
//! `swrc run lorenz`) run the readout node's state machine this way, so their figures are
//! the live graph's by construction.

use crate::device::{ContactStates, Device};
use crate::protocol::data::{Output, ReadoutReport};
use crate::protocol::stream::Protocol;
use crate::{Error, Result};
use std::collections::{BTreeMap, VecDeque};

/// Hands every `(input, target)` step to `protocol`, then answers each current it asks for
/// with `device` (fresh: the reset before step 0 is already done) until the schedule ends.
///
/// # Errors
/// Device, feature or solver failures; [`Error::Numerical`] naming `task` when the run
/// failed or did not finish (the protocol's reason or its last rejection).
pub fn run_local<'a>(
    task: &str,
    protocol: &mut Protocol,
    device: &mut dyn Device,
    steps: impl IntoIterator<Item = (&'a [f64], &'a [f64])>,
) -> Result<ReadoutReport> {
    run_local_keeping(task, protocol, device, steps, None)
}

/// [`run_local`], also keeping in `rows` the feature row of every step the device was
/// driven for, by step: the protocol's feature map applied to the same states, so the rows
/// are those the readout sees.
///
/// # Errors
/// As [`run_local`].
pub fn run_local_keeping<'a>(
    task: &str,
    protocol: &mut Protocol,
    device: &mut dyn Device,
    steps: impl IntoIterator<Item = (&'a [f64], &'a [f64])>,
    mut rows: Option<&mut BTreeMap<u64, Vec<f64>>>,
) -> Result<ReadoutReport> {
    let mut queue = VecDeque::new();
    for (n, (input, target)) in steps.into_iter().enumerate() {
        queue.extend(protocol.on_target(n as u64, target)?);
        queue.extend(protocol.on_signal(n as u64, input)?);
    }
    let np = protocol.config().np;
    let mut states = ContactStates::new(np);
    while let Some(o) = queue.pop_front() {
        let Output::Current {
            step,
            reset,
            current_density,
        } = o
        else {
            continue;
        };
        if reset && step > 0 {
            device.reset();
        }
        device.process(&current_density, &mut states)?;
        if let Some(rows) = rows.as_deref_mut() {
            let features = protocol.config().readout;
            let mut row = vec![0.0; features.count(np, states.n_slots())];
            features.extract(&states, &mut row)?;
            rows.insert(step, row);
        }
        let m = [
            states.mx.as_slice(),
            states.my.as_slice(),
            states.mz.as_slice(),
        ];
        queue.extend(protocol.on_readout(step, np as u32, m)?);
    }
    let report = protocol.report();
    match (&report.error, protocol.is_done()) {
        (None, true) => Ok(report),
        (error, _) => Err(Error::numerical(
            task,
            error
                .clone()
                .unwrap_or_else(|| protocol.status.last_rejection.clone()),
        )),
    }
}
