//! Checkpoints of a run's devices (`swrc run --checkpoint`, `--resume`).
//!
//! A run is deterministic given its settings: every input, mask and target — the run's
//! random numbers — is regenerated from the seed, so a resumed run recomputes them and
//! asks its devices for exactly the currents the interrupted run asked for. The only state
//! worth saving is the devices': what each returned so far and, for the device in use,
//! its dynamical state ([`Device::save_state`]). [`checkpointing`] wraps every device of
//! a run in a journal that records, per device, every slot's outputs (m_x, m_y, m_z), the
//! reset calls and a running SHA-256 of the currents it was given. The protocol's
//! position is the journal's length: a resumed run answers its devices' calls from the
//! journal without calling them while it lasts, checks there that the currents were the
//! same, restores the device's state and goes on live. Segments are split into chunks of
//! `every` input steps, so that a checkpoint falls on every multiple of `every` steps of
//! each device (the `llg` backend advances slot by slot: the split changes no bit).
//!
//! # File layout (version 1, little-endian)
//! The magic `SWRCCKPT`, the version (u32), the run's fingerprint (u64 length, UTF-8),
//! slots per input step and `every` (u64), the index of the device whose state is saved
//! and the number of journals (u64); per journal the contact count, the number of events
//! and the events (u8 tag: 0 slots, then their count as u64; 1 a reset), the number of
//! slots, their m_x, m_y and m_z (`[slot][contact]` f64 each) and the SHA-256 of the
//! currents (32 bytes); the device's state (u64 length, bytes); last a CRC32 of
//! everything before it. The file is replaced atomically (written to `FILE.tmp`, synced,
//! renamed): an interrupted write leaves the previous checkpoint.

mod bytes;
mod file;
mod fingerprint;

pub(crate) use bytes::{ByteReader, ByteWriter};
pub use file::{CheckpointOptions, MAX_CHECKPOINT_BYTES};
use file::{Event, Journal, read_checkpoint, write_checkpoint};

use crate::device::{ContactStates, Device, DeviceWrap, FilmView, validate_segment};
use crate::{Error, Result};
use sha2::{Digest, Sha256};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

/// The wrapper that checkpoints (and resumes) every device a run builds.
///
/// # Errors
/// An unreadable or foreign resume file; `every` = 0 with a file to save; zero slots per
/// step.
pub fn checkpointing(opts: CheckpointOptions) -> Result<Box<DeviceWrap>> {
    if opts.slots_per_step == 0 {
        return Err(Error::invalid("slots_per_step", 0, "at least 1"));
    }
    let chunk_slots = if opts.save.is_some() {
        if opts.every == 0 {
            return Err(Error::invalid(
                "--checkpoint-every",
                0,
                "at least 1 input step",
            ));
        }
        let slots = opts.every.checked_mul(opts.slots_per_step as u64);
        Some(slots.ok_or_else(|| {
            Error::invalid(
                "--checkpoint-every",
                opts.every,
                "fewer input steps than 2^64 slots",
            )
        })?)
    } else {
        None
    };
    let (journals, resume) = match &opts.resume {
        Some(path) => {
            let cp = read_checkpoint(path, &opts)?;
            (cp.journals, Some((path.clone(), cp.device, cp.state)))
        }
        None => (Vec::new(), None),
    };
    let run = Arc::new(Mutex::new(Run {
        loaded: journals.len(),
        journals,
        resume,
        opts,
        chunk_slots,
    }));
    Ok(Box::new(move |index, inner| wrap(&run, index, inner)))
}

/// The state the devices of one run share.
struct Run {
    /// One journal per device built so far (and, resuming, those of the checkpoint).
    journals: Vec<Journal>,
    /// Journals read from the resumed checkpoint: devices `0..loaded` are replayed.
    loaded: usize,
    /// The resumed checkpoint: its file, and the device whose state it holds.
    resume: Option<(PathBuf, usize, Vec<u8>)>,
    opts: CheckpointOptions,
    /// Slots between checkpoints; `None`: no file to save.
    chunk_slots: Option<u64>,
}

/// Which flag asked for the journal, for errors.
fn flag(opts: &CheckpointOptions) -> &'static str {
    if opts.save.is_some() {
        "--checkpoint"
    } else {
        "--resume"
    }
}

fn lock(run: &Mutex<Run>) -> Result<std::sync::MutexGuard<'_, Run>> {
    run.lock()
        .map_err(|_| Error::numerical("checkpoint", "a device of the run panicked"))
}

fn wrap(run: &Arc<Mutex<Run>>, index: usize, inner: Box<dyn Device>) -> Result<Box<dyn Device>> {
    let mut r = lock(run)?;
    if inner.save_state().is_none() {
        return Err(Error::invalid(
            flag(&r.opts),
            inner.backend(),
            "a backend that saves its state (--backend llg)",
        ));
    }
    let np = inner.n_contacts();
    let (file, saved) = match &r.resume {
        Some((p, k, _)) => (p.clone(), *k),
        None => (PathBuf::new(), 0),
    };
    let (mode, state) = if index < r.loaded {
        let have = r.journals[index].n_contacts;
        if have != np {
            return Err(Error::format(
                &format!("checkpoint {}", file.display()),
                format!("device {index} has {have} contacts there: this run's has {np}"),
            ));
        }
        let state = match &r.resume {
            Some((_, _, state)) if index == saved => Some(state.clone()),
            _ => None,
        };
        (Mode::Replay(Cursor::default()), state)
    } else {
        while r.journals.len() <= index {
            r.journals.push(Journal::new(np));
        }
        // A device index built again starts its journal over.
        r.journals[index] = Journal::new(np);
        (Mode::Live, None)
    };
    let chunk_slots = r.chunk_slots;
    drop(r);
    let mut dev = Journaled {
        inner,
        index,
        run: run.clone(),
        np,
        chunk_slots,
        hasher: Sha256::new(),
        mode,
        state,
        file,
        slots_total: 0,
        slots_since_reset: 0,
        diverged: None,
    };
    dev.finish_replay_if_done()?;
    Ok(Box::new(dev))
}

/// Where a replay stands in its journal.
#[derive(Debug, Clone, Copy, Default)]
struct Cursor {
    event: usize,
    /// Slots of the current event already answered.
    in_event: u64,
    /// Slots answered.
    slot: usize,
}

#[derive(Debug, Clone, Copy)]
enum Mode {
    /// Answering from the journal.
    Replay(Cursor),
    /// Passing calls to the device (and journalling them when checkpoints are saved).
    Live,
    /// The journal of a device with no saved state is used up: nothing can follow.
    Ended,
}

/// A device of a checkpointed run.
struct Journaled {
    inner: Box<dyn Device>,
    index: usize,
    run: Arc<Mutex<Run>>,
    np: usize,
    chunk_slots: Option<u64>,
    hasher: Sha256,
    mode: Mode,
    /// The state to restore at the end of the replay (the checkpoint's device).
    state: Option<Vec<u8>>,
    /// The resumed checkpoint, for errors.
    file: PathBuf,
    /// Slots given to this device, replayed and live.
    slots_total: u64,
    slots_since_reset: u64,
    /// Why the run left the journal at a reset, for the next call to report.
    diverged: Option<Error>,
}

impl Journaled {
    fn resume_error(&self, detail: impl std::fmt::Display) -> Error {
        Error::format(&format!("checkpoint {}", self.file.display()), detail)
    }

    /// Ends a replay whose journal is used up: checks the currents, restores the saved
    /// state (or, without one, ends the device's run).
    fn finish_replay_if_done(&mut self) -> Result<()> {
        let Mode::Replay(c) = self.mode else {
            return Ok(());
        };
        let r = lock(&self.run)?;
        let journal = &r.journals[self.index];
        if c.event < journal.events.len() {
            return Ok(());
        }
        let want = journal.currents;
        let slots = journal.n_slots();
        drop(r);
        let got: [u8; 32] = self.hasher.clone().finalize().into();
        if got != want {
            return Err(self.resume_error(format!(
                "device {} was given other currents in its first {slots} slots than in the \
                 checkpointed run: the input differs",
                self.index
            )));
        }
        self.mode = match self.state.take() {
            Some(state) => {
                if let Err(e) = self.inner.restore_state(&state) {
                    return Err(self.resume_error(format!("device {}'s state: {e}", self.index)));
                }
                Mode::Live
            }
            None => Mode::Ended,
        };
        Ok(())
    }

    /// Answers slots from the journal into `out` from slot `s` on; returns the next slot.
    fn replay(&mut self, currents: &[f64], out: &mut ContactStates, mut s: usize) -> Result<usize> {
        let n_slots = out.n_slots();
        while s < n_slots {
            let Mode::Replay(mut c) = self.mode else {
                break;
            };
            let r = lock(&self.run)?;
            let journal = &r.journals[self.index];
            let Some(&event) = journal.events.get(c.event) else {
                drop(r);
                self.finish_replay_if_done()?;
                continue;
            };
            let Event::Slots(k) = event else {
                let at = c.slot;
                drop(r);
                return Err(self.resume_error(format!(
                    "device {} was reset after {at} slots in the checkpointed run, but not \
                     in this one: the run differs",
                    self.index
                )));
            };
            let take = ((k - c.in_event) as usize).min(n_slots - s);
            let (from, to) = (c.slot * self.np, s * self.np);
            let len = take * self.np;
            out.mx[to..to + len].copy_from_slice(&journal.mx[from..from + len]);
            out.my[to..to + len].copy_from_slice(&journal.my[from..from + len]);
            out.mz[to..to + len].copy_from_slice(&journal.mz[from..from + len]);
            drop(r);
            hash_currents(&mut self.hasher, &currents[to..to + len]);
            c.slot += take;
            c.in_event += take as u64;
            if c.in_event == k {
                c.event += 1;
                c.in_event = 0;
            }
            self.mode = Mode::Replay(c);
            self.slots_total += take as u64;
            self.slots_since_reset += take as u64;
            s += take;
            self.finish_replay_if_done()?;
        }
        Ok(s)
    }

    /// Processes slots `s..` live, in chunks that end on checkpoint boundaries.
    fn live(&mut self, currents: &[f64], out: &mut ContactStates, mut s: usize) -> Result<()> {
        let n_slots = out.n_slots();
        let np = self.np;
        let mut part = ContactStates::new(np);
        while s < n_slots {
            let left = (n_slots - s) as u64;
            let take = match self.chunk_slots {
                Some(b) => left.min(b - self.slots_total % b),
                None => left,
            } as usize;
            let seg = &currents[s * np..(s + take) * np];
            self.inner.process(seg, &mut part)?;
            let to = s * np;
            out.mx[to..to + take * np].copy_from_slice(&part.mx);
            out.my[to..to + take * np].copy_from_slice(&part.my);
            out.mz[to..to + take * np].copy_from_slice(&part.mz);
            hash_currents(&mut self.hasher, seg);
            self.slots_total += take as u64;
            self.slots_since_reset += take as u64;
            s += take;
            if let Some(b) = self.chunk_slots {
                let mut r = lock(&self.run)?;
                let journal = &mut r.journals[self.index];
                journal.push_slots(&part);
                journal.currents = self.hasher.clone().finalize().into();
                if self.slots_total.is_multiple_of(b) {
                    let state = self.inner.save_state().ok_or_else(|| {
                        Error::invalid(
                            "--checkpoint",
                            self.inner.backend(),
                            "a backend that saves its state (--backend llg)",
                        )
                    })?;
                    write_checkpoint(&r.opts, &r.journals, self.index, &state)?;
                }
            }
        }
        Ok(())
    }
}

fn hash_currents(h: &mut Sha256, currents: &[f64]) {
    for v in currents {
        h.update(v.to_le_bytes());
    }
}

impl Device for Journaled {
    fn n_contacts(&self) -> usize {
        self.np
    }

    fn slot_duration(&self) -> f64 {
        self.inner.slot_duration()
    }

    fn backend(&self) -> &'static str {
        self.inner.backend()
    }

    fn process(&mut self, currents: &[f64], out: &mut ContactStates) -> Result<()> {
        if let Some(e) = self.diverged.take() {
            return Err(e);
        }
        let n_slots = validate_segment(currents, self.np)?;
        out.n_contacts = self.np;
        out.resize(n_slots);
        let s = self.replay(currents, out, 0)?;
        match self.mode {
            Mode::Replay(_) => Ok(()),
            Mode::Live => self.live(currents, out, s),
            Mode::Ended if s == n_slots => Ok(()),
            Mode::Ended => Err(self.resume_error(format!(
                "device {} gets more than the {} slots its journal holds, and the checkpoint \
                 has no state of it to continue from: the run differs",
                self.index, self.slots_total
            ))),
        }
    }

    fn reset(&mut self) {
        self.slots_since_reset = 0;
        match self.mode {
            Mode::Replay(mut c) => {
                let next = lock(&self.run)
                    .ok()
                    .and_then(|r| r.journals[self.index].events.get(c.event).copied());
                if next == Some(Event::Reset) {
                    c.event += 1;
                    self.mode = Mode::Replay(c);
                    if let Err(e) = self.finish_replay_if_done() {
                        self.diverged = Some(e);
                    }
                } else {
                    self.diverged = Some(self.resume_error(format!(
                        "device {} is reset after {} slots, where the checkpointed run did not \
                         reset it: the run differs",
                        self.index, c.slot
                    )));
                }
            }
            Mode::Live => {
                self.inner.reset();
                if self.chunk_slots.is_some()
                    && let Ok(mut r) = lock(&self.run)
                {
                    r.journals[self.index].events.push(Event::Reset);
                }
            }
            // A device whose journal is used up takes no more input: nothing to undo.
            Mode::Ended => {}
        }
    }

    fn simulated_time(&self) -> f64 {
        match self.mode {
            Mode::Live => self.inner.simulated_time(),
            Mode::Replay(_) | Mode::Ended => {
                self.slots_since_reset as f64 * self.inner.slot_duration()
            }
        }
    }

    fn set_fast_paths(&mut self, allowed: bool) {
        self.inner.set_fast_paths(allowed);
    }

    fn cost_report(&self) -> Option<String> {
        self.inner.cost_report()
    }

    fn save_state(&self) -> Option<Vec<u8>> {
        match self.mode {
            Mode::Live => self.inner.save_state(),
            Mode::Replay(_) | Mode::Ended => None,
        }
    }

    fn restore_state(&mut self, state: &[u8]) -> Result<()> {
        match self.mode {
            Mode::Live => self.inner.restore_state(state),
            Mode::Replay(_) | Mode::Ended => Err(self.resume_error(format!(
                "device {} is answered from the journal: it has no live state to restore",
                self.index
            ))),
        }
    }

    /// The film while the device runs live; `None` while it is answered from the journal
    /// (the film there is not the run's).
    fn film(&self) -> Option<FilmView<'_>> {
        match self.mode {
            Mode::Live => self.inner.film(),
            Mode::Replay(_) | Mode::Ended => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;
    use std::sync::atomic::{AtomicU64, Ordering};

    /// A device with memory: each slot's output depends on every current before it.
    struct Toy {
        x: f64,
        slots: u64,
        /// Slots processed live, over every Toy sharing it.
        live: Arc<AtomicU64>,
        saves: bool,
    }

    impl Toy {
        fn boxed(live: &Arc<AtomicU64>) -> Box<dyn Device> {
            Box::new(Toy {
                x: 0.0,
                slots: 0,
                live: live.clone(),
                saves: true,
            })
        }
    }

    impl Device for Toy {
        fn n_contacts(&self) -> usize {
            2
        }
        fn slot_duration(&self) -> f64 {
            1e-10
        }
        fn backend(&self) -> &'static str {
            "toy"
        }
        fn process(&mut self, currents: &[f64], out: &mut ContactStates) -> Result<()> {
            let n = validate_segment(currents, 2)?;
            out.n_contacts = 2;
            out.resize(n);
            for s in 0..n {
                self.x =
                    0.9 * self.x + 0.1 * (currents[2 * s] - currents[2 * s + 1]) + self.x.sin();
                self.slots += 1;
                for c in 0..2 {
                    out.mx[2 * s + c] = self.x + c as f64;
                    out.my[2 * s + c] = self.x * self.x;
                    out.mz[2 * s + c] = self.slots as f64;
                }
            }
            self.live.fetch_add(n as u64, Ordering::Relaxed);
            Ok(())
        }
        fn reset(&mut self) {
            self.x = 0.0;
            self.slots = 0;
        }
        fn simulated_time(&self) -> f64 {
            self.slots as f64 * 1e-10
        }
        fn save_state(&self) -> Option<Vec<u8>> {
            self.saves.then(|| {
                let mut v = self.x.to_le_bytes().to_vec();
                v.extend_from_slice(&self.slots.to_le_bytes());
                v
            })
        }
        fn restore_state(&mut self, state: &[u8]) -> Result<()> {
            let (x, s) = state.split_at(8);
            self.x = f64::from_le_bytes(x.try_into().unwrap());
            self.slots = u64::from_le_bytes(s.try_into().unwrap());
            Ok(())
        }
    }

    /// What a driver asks of its devices: segment lengths in slots, `0` for a reset.
    const CALLS: &[usize] = &[0, 2, 2, 6, 2, 0, 4, 2, 10, 2, 2];

    fn currents(call: usize, slots: usize, shift: f64) -> Vec<f64> {
        (0..2 * slots)
            .map(|i| ((call * 31 + i * 7) % 11) as f64 * 0.1 + shift)
            .collect()
    }

    /// Drives `dev` through `calls`; returns the outputs and the simulated times.
    fn drive(
        dev: &mut dyn Device,
        calls: &[usize],
        shift: f64,
    ) -> Result<Vec<(ContactStates, f64)>> {
        let mut seen = Vec::new();
        for (i, &n) in calls.iter().enumerate() {
            let mut out = ContactStates::new(2);
            if n == 0 {
                dev.reset();
            } else {
                dev.process(&currents(i, n, shift), &mut out)?;
            }
            seen.push((out, dev.simulated_time()));
        }
        Ok(seen)
    }

    fn opts(dir: &Path, save: bool, resume: bool) -> CheckpointOptions {
        CheckpointOptions {
            save: save.then(|| dir.join("run.ckpt")),
            every: 3,
            resume: resume.then(|| dir.join("run.ckpt")),
            slots_per_step: 2,
            fingerprint: r#"{"seed": 1, "theta": 2e-10, "task": "narma10"}"#.to_string(),
        }
    }

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("swrc-ckpt-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn journalled_runs_and_resumed_runs_equal_the_plain_run() {
        let d = dir("equal");
        let live = Arc::new(AtomicU64::new(0));
        let plain = drive(Toy::boxed(&live).as_mut(), CALLS, 0.0).unwrap();
        let wrap = checkpointing(opts(&d, true, false)).unwrap();
        let mut dev = wrap(0, Toy::boxed(&live)).unwrap();
        assert_eq!(drive(dev.as_mut(), CALLS, 0.0).unwrap(), plain);
        assert!(d.join("run.ckpt").exists() && !d.join("run.ckpt.tmp").exists());
        // Interrupted after 4 calls (10 slots): the last checkpoint is at 6 slots, inside
        // the 6-slot call; resuming replays 6 slots and splits that call.
        let wrap = checkpointing(opts(&d, true, false)).unwrap();
        let mut dev = wrap(0, Toy::boxed(&live)).unwrap();
        drive(dev.as_mut(), &CALLS[..4], 0.0).unwrap();
        drop(dev);
        live.store(0, Ordering::Relaxed);
        let wrap = checkpointing(opts(&d, true, true)).unwrap();
        let mut dev = wrap(0, Toy::boxed(&live)).unwrap();
        assert_eq!(drive(dev.as_mut(), CALLS, 0.0).unwrap(), plain);
        let total: usize = CALLS.iter().sum();
        assert_eq!(live.load(Ordering::Relaxed), (total - 6) as u64);
        // The checkpoints written after the resume resume as well.
        let wrap = checkpointing(opts(&d, false, true)).unwrap();
        let mut dev = wrap(0, Toy::boxed(&live)).unwrap();
        assert_eq!(drive(dev.as_mut(), CALLS, 0.0).unwrap(), plain);
        std::fs::remove_dir_all(&d).ok();
    }

    #[test]
    fn the_devices_of_a_run_share_one_checkpoint() {
        let d = dir("devices");
        let live = Arc::new(AtomicU64::new(0));
        let plain: Vec<_> = (0..3)
            .map(|i| drive(Toy::boxed(&live).as_mut(), CALLS, i as f64).unwrap())
            .collect();
        // Interrupted in the second device's fourth call.
        let wrap = checkpointing(opts(&d, true, false)).unwrap();
        drive(wrap(0, Toy::boxed(&live)).unwrap().as_mut(), CALLS, 0.0).unwrap();
        drive(
            wrap(1, Toy::boxed(&live)).unwrap().as_mut(),
            &CALLS[..4],
            1.0,
        )
        .unwrap();
        live.store(0, Ordering::Relaxed);
        let wrap = checkpointing(opts(&d, false, true)).unwrap();
        for (i, want) in plain.iter().enumerate() {
            let mut dev = wrap(i, Toy::boxed(&live)).unwrap();
            assert_eq!(
                &drive(dev.as_mut(), CALLS, i as f64).unwrap(),
                want,
                "device {i}"
            );
        }
        let total: u64 = CALLS.iter().sum::<usize>() as u64;
        // Device 0 is answered from the journal, device 1 from its checkpoint at 6 slots.
        assert_eq!(live.load(Ordering::Relaxed), total - 6 + total);
        std::fs::remove_dir_all(&d).ok();
    }

    #[test]
    fn other_runs_inputs_and_damaged_files_are_refused() {
        let d = dir("refused");
        let live = Arc::new(AtomicU64::new(0));
        let wrap = checkpointing(opts(&d, true, false)).unwrap();
        drive(
            wrap(0, Toy::boxed(&live)).unwrap().as_mut(),
            &CALLS[..5],
            0.0,
        )
        .unwrap();
        let file = d.join("run.ckpt");
        let name = file.display().to_string();
        // Other settings: the differing key is named.
        let mut other = opts(&d, false, true);
        other.fingerprint = r#"{"seed": 2, "theta": 2e-10, "task": "narma10"}"#.to_string();
        let e = checkpointing(other).err().unwrap().to_string();
        assert!(
            e.contains(&name) && e.contains("another run") && e.contains("seed: 1 there, 2 here"),
            "{e}"
        );
        let mut other = opts(&d, false, true);
        other.fingerprint = "narma10\nseed 2".to_string();
        let e = checkpointing(other).err().unwrap().to_string();
        assert!(e.contains("line 1"), "{e}");
        // Labelled JSON lines are compared key by key.
        let lines = |seed: u64, task: &str| {
            format!("config {{\"seed\": {seed}, \"np\": 8}}\ntask {task}\ninput sha256 ab")
        };
        let mut o = opts(&d, true, false);
        o.save = Some(d.join("labelled.ckpt"));
        o.fingerprint = lines(1, "narma10");
        let wrap = checkpointing(o).unwrap();
        drive(
            wrap(0, Toy::boxed(&live)).unwrap().as_mut(),
            &CALLS[..4],
            0.0,
        )
        .unwrap();
        let mut o = opts(&d, false, false);
        o.resume = Some(d.join("labelled.ckpt"));
        o.fingerprint = lines(2, "mc");
        let e = checkpointing(o).err().unwrap().to_string();
        assert!(
            e.contains("seed: 1 there, 2 here")
                && e.contains(r#"line 2: "task narma10" there, "task mc" here"#),
            "{e}"
        );
        let mut other = opts(&d, false, true);
        other.slots_per_step = 4;
        assert!(
            checkpointing(other)
                .err()
                .unwrap()
                .to_string()
                .contains("slots per input step")
        );
        // Other currents: refused where the journal ends.
        let wrap = checkpointing(opts(&d, false, true)).unwrap();
        let mut dev = wrap(0, Toy::boxed(&live)).unwrap();
        let e = drive(dev.as_mut(), CALLS, 0.5).unwrap_err().to_string();
        assert!(e.contains(&name) && e.contains("other currents"), "{e}");
        // A reset where the run had none, and a missing one.
        let mut dev = wrap(0, Toy::boxed(&live)).unwrap();
        let e = drive(dev.as_mut(), &[0, 2, 0, 2], 0.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("did not reset"), "{e}");
        let mut dev = wrap(0, Toy::boxed(&live)).unwrap();
        let e = drive(dev.as_mut(), &[2, 2], 0.0).unwrap_err().to_string();
        assert!(e.contains("but not in this one"), "{e}");
        // Truncated, flipped, foreign, empty.
        let bytes = std::fs::read(&file).unwrap();
        let bad = d.join("bad.ckpt");
        let resume = |content: &[u8]| {
            std::fs::write(&bad, content).unwrap();
            let mut o = opts(&d, false, false);
            o.resume = Some(bad.clone());
            checkpointing(o).err().unwrap().to_string()
        };
        let bad_name = bad.display().to_string();
        let e = resume(&bytes[..bytes.len() / 2]);
        assert!(
            e.contains(&bad_name) && e.contains("truncated or corrupted"),
            "{e}"
        );
        let mut flipped = bytes.clone();
        flipped[bytes.len() / 3] ^= 1;
        assert!(resume(&flipped).contains("CRC32 mismatch"));
        assert!(resume(b"PK\x03\x04 not a checkpoint").contains("not a swrc checkpoint"));
        assert!(resume(b"").contains("too short"));
        let mut o = opts(&d, false, true);
        o.resume = Some(d.join("missing.ckpt"));
        assert!(
            checkpointing(o)
                .err()
                .unwrap()
                .to_string()
                .contains("missing.ckpt")
        );
        std::fs::remove_dir_all(&d).ok();
    }

    #[test]
    fn devices_without_a_state_and_bad_options_are_refused() {
        let d = dir("options");
        let live = Arc::new(AtomicU64::new(0));
        let wrap = checkpointing(opts(&d, true, false)).unwrap();
        let toy = Box::new(Toy {
            x: 0.0,
            slots: 0,
            live,
            saves: false,
        });
        let e = wrap(0, toy).err().unwrap().to_string();
        assert!(e.contains("--checkpoint") && e.contains("toy"), "{e}");
        let mut o = opts(&d, true, false);
        o.every = 0;
        assert!(
            checkpointing(o)
                .err()
                .unwrap()
                .to_string()
                .contains("--checkpoint-every")
        );
        std::fs::remove_dir_all(&d).ok();
    }
}
