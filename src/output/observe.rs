//! A device wrapper that shows every slot of every device a run builds to observers (the
//! [`super::table`], the film [`super::snapshots`]).
//!
//! A device with a film (`llg`) is driven one slot at a time, so that the film can be read
//! at the end of each: it advances slot by slot anyway, so its outputs do not change by a
//! bit. Other devices take each segment whole (their open-loop fast paths and rounding stay
//! as they are) and observers see the states they return. Time and slot numbers count over
//! the whole run: a run that builds several devices (Lorenz: one per trajectory) continues
//! the count on each.

use crate::Result;
use crate::device::{ContactStates, Device, DeviceWrap, FilmView, validate_segment};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};

/// One slot as observers see it, at its end.
#[derive(Debug, Clone, Copy)]
pub struct Slot<'a> {
    /// Slots of the run before this one.
    pub index: u64,
    /// Simulated time of the run at the slot's end, s.
    pub time: f64,
    /// Current density of each contact during the slot, A/m^2.
    pub currents: &'a [f64],
    /// m_x at each contact at the slot's end.
    pub mx: &'a [f64],
    /// m_y at each contact.
    pub my: &'a [f64],
    /// m_z at each contact.
    pub mz: &'a [f64],
    /// The film at the slot's end (`llg`); `None` for backends without one.
    pub film: Option<FilmView<'a>>,
}

/// What sees the slots of a run.
pub trait SlotObserver: Send {
    /// The run built its `index`-th device (0, 1, ...), at run time `time` (s); `device`
    /// is in its state before its first slot.
    ///
    /// # Errors
    /// The observer cannot work with this device, or cannot write.
    fn begin(&mut self, index: usize, device: &dyn Device, time: f64) -> Result<()>;
    /// A slot ended.
    ///
    /// # Errors
    /// The observer cannot write.
    fn slot(&mut self, slot: &Slot<'_>) -> Result<()>;
    /// A call of [`Device::process`] ended: write out what is buffered.
    ///
    /// # Errors
    /// The observer cannot write.
    fn flush(&mut self) -> Result<()>;
}

/// An observer shared by the wrapper and its owner (who reads its counts afterwards).
pub type SharedObserver = Arc<Mutex<dyn SlotObserver>>;

/// The wrapper that shows each slot of every device of the run to `observers`, in order.
pub fn observing(observers: Vec<SharedObserver>) -> Box<DeviceWrap> {
    let slots = Arc::new(AtomicU64::new(0));
    Box::new(move |index, inner| {
        let time = slots.load(Ordering::Relaxed) as f64 * inner.slot_duration();
        for o in &observers {
            lock(o).begin(index, inner.as_ref(), time)?;
        }
        Ok(Box::new(Observed {
            one: ContactStates::new(inner.n_contacts()),
            inner,
            observers: observers.clone(),
            slots: slots.clone(),
        }))
    })
}

/// The observer, whatever a panicking holder left (observers keep no invariants a panic
/// could break halfway that matter more than the data they hold).
fn lock(o: &SharedObserver) -> MutexGuard<'_, dyn SlotObserver + 'static> {
    o.lock().unwrap_or_else(|e| e.into_inner())
}

/// A device whose slots are shown to observers.
struct Observed {
    inner: Box<dyn Device>,
    observers: Vec<SharedObserver>,
    /// Slots of the run so far, shared by its devices.
    slots: Arc<AtomicU64>,
    /// One slot's states (film devices are driven slot by slot).
    one: ContactStates,
}

impl Observed {
    fn show(&self, slot: Slot<'_>) -> Result<()> {
        self.observers.iter().try_for_each(|o| lock(o).slot(&slot))
    }

    /// The next slot's number and end time; counts it.
    fn tick(&self) -> (u64, f64) {
        let index = self.slots.fetch_add(1, Ordering::Relaxed);
        (index, (index + 1) as f64 * self.inner.slot_duration())
    }
}

impl Device for Observed {
    fn n_contacts(&self) -> usize {
        self.inner.n_contacts()
    }

    fn slot_duration(&self) -> f64 {
        self.inner.slot_duration()
    }

    fn backend(&self) -> &'static str {
        self.inner.backend()
    }

    fn process(&mut self, currents: &[f64], out: &mut ContactStates) -> Result<()> {
        let np = self.inner.n_contacts();
        if self.inner.film().is_some() {
            let n_slots = validate_segment(currents, np)?;
            out.n_contacts = np;
            out.resize(n_slots);
            for s in 0..n_slots {
                let row = &currents[s * np..(s + 1) * np];
                self.inner.process(row, &mut self.one)?;
                let at = s * np..(s + 1) * np;
                out.mx[at.clone()].copy_from_slice(&self.one.mx);
                out.my[at.clone()].copy_from_slice(&self.one.my);
                out.mz[at].copy_from_slice(&self.one.mz);
                let (index, time) = self.tick();
                self.show(Slot {
                    index,
                    time,
                    currents: row,
                    mx: &self.one.mx,
                    my: &self.one.my,
                    mz: &self.one.mz,
                    film: self.inner.film(),
                })?;
            }
        } else {
            self.inner.process(currents, out)?;
            for s in 0..out.n_slots() {
                let at = s * np..(s + 1) * np;
                let (index, time) = self.tick();
                self.show(Slot {
                    index,
                    time,
                    currents: &currents[at.clone()],
                    mx: &out.mx[at.clone()],
                    my: &out.my[at.clone()],
                    mz: &out.mz[at],
                    film: None,
                })?;
            }
        }
        self.observers.iter().try_for_each(|o| lock(o).flush())
    }

    fn reset(&mut self) {
        self.inner.reset();
    }

    fn simulated_time(&self) -> f64 {
        self.inner.simulated_time()
    }

    fn set_fast_paths(&mut self, allowed: bool) {
        self.inner.set_fast_paths(allowed);
    }

    fn cost_report(&self) -> Option<String> {
        self.inner.cost_report()
    }

    fn save_state(&self) -> Option<Vec<u8>> {
        self.inner.save_state()
    }

    fn restore_state(&mut self, state: &[u8]) -> Result<()> {
        self.inner.restore_state(state)
    }

    fn film(&self) -> Option<FilmView<'_>> {
        self.inner.film()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::RunConfig;
    use crate::response::device::ResponseDevice;

    /// Keeps what it is shown.
    #[derive(Default)]
    struct Log {
        begun: Vec<(usize, f64)>,
        slots: Vec<(u64, f64, Vec<f64>, Vec<f64>)>,
        flushes: usize,
    }

    impl SlotObserver for Log {
        fn begin(&mut self, index: usize, _: &dyn Device, time: f64) -> Result<()> {
            self.begun.push((index, time));
            Ok(())
        }
        fn slot(&mut self, s: &Slot<'_>) -> Result<()> {
            assert!(s.film.is_none());
            self.slots
                .push((s.index, s.time, s.currents.to_vec(), s.mx.to_vec()));
            Ok(())
        }
        fn flush(&mut self) -> Result<()> {
            self.flushes += 1;
            Ok(())
        }
    }

    #[test]
    fn every_slot_of_every_device_is_shown_and_the_outputs_are_the_inner_ones() {
        let cfg = RunConfig {
            np: 2,
            ..Default::default()
        };
        let device = || -> Box<dyn Device> {
            Box::new(ResponseDevice::new(cfg.response_spec().unwrap()).unwrap())
        };
        let log = Arc::new(Mutex::new(Log::default()));
        let wrap = observing(vec![log.clone()]);
        let currents: Vec<f64> = (0..6).map(|i| 1e10 * i as f64).collect();
        let (mut plain, mut seen) = (ContactStates::new(2), ContactStates::new(2));
        device().process(&currents, &mut plain).unwrap();
        let mut d = wrap(0, device()).unwrap();
        d.process(&currents, &mut seen).unwrap();
        assert_eq!(seen, plain);
        let mut second = wrap(1, device()).unwrap();
        second.process(&currents[..2], &mut seen).unwrap();
        let log = log.lock().unwrap();
        let theta = cfg.theta;
        assert_eq!(log.begun, [(0, 0.0), (1, 3.0 * theta)]);
        assert_eq!(log.slots.len(), 4);
        assert_eq!(log.slots[2].0, 2);
        assert_eq!(log.slots[2].1, 3.0 * theta);
        assert_eq!(log.slots[2].2, currents[4..6]);
        assert_eq!(log.slots[2].3, plain.mx[4..6]);
        assert_eq!(log.slots[3].1, 4.0 * theta);
        assert_eq!(log.flushes, 2);
    }
}
