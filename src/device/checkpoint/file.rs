//! The checkpoint file: written atomically, read back with every field checked.

use super::bytes::{ByteReader, ByteWriter};
use super::fingerprint::fingerprint_difference;
use crate::device::ContactStates;
use crate::{Error, Result};
use sha2::{Digest, Sha256};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Where and how often to checkpoint, and what to resume from.
#[derive(Debug, Clone, Default)]
pub struct CheckpointOptions {
    /// The checkpoint file written every `every` input steps (atomically replaced).
    pub save: Option<PathBuf>,
    /// Input steps between checkpoints.
    pub every: u64,
    /// A checkpoint to resume from.
    pub resume: Option<PathBuf>,
    /// Slots per input step (Nv): the device sees slots, checkpoints count steps.
    pub slots_per_step: usize,
    /// What the run is (settings, task, input): a checkpoint resumes only the same run.
    pub fingerprint: String,
}

/// Largest checkpoint file read, in bytes (16 GiB; a paper-size NARMA10 run's is ~20 MB).
pub const MAX_CHECKPOINT_BYTES: u64 = 16 << 30;

pub(super) const MAGIC: &[u8; 8] = b"SWRCCKPT";
pub(super) const VERSION: u32 = 1;
pub(super) const TAG_SLOTS: u8 = 0;
pub(super) const TAG_RESET: u8 = 1;

/// What one device did: its events and outputs, and the hash of its currents.
#[derive(Debug, Clone, Default, PartialEq)]
pub(super) struct Journal {
    pub(super) n_contacts: usize,
    pub(super) events: Vec<Event>,
    /// Outputs of every slot, `[slot][contact]`.
    pub(super) mx: Vec<f64>,
    pub(super) my: Vec<f64>,
    pub(super) mz: Vec<f64>,
    /// SHA-256 of every current the device was given (f64 little-endian).
    pub(super) currents: [u8; 32],
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Event {
    Slots(u64),
    Reset,
}

impl Journal {
    pub(super) fn new(n_contacts: usize) -> Self {
        Journal {
            n_contacts,
            currents: Sha256::new().finalize().into(),
            ..Default::default()
        }
    }

    pub(super) fn n_slots(&self) -> usize {
        self.mx.len().checked_div(self.n_contacts).unwrap_or(0)
    }

    pub(super) fn push_slots(&mut self, out: &ContactStates) {
        let n = out.n_slots() as u64;
        if n == 0 {
            return;
        }
        match self.events.last_mut() {
            Some(Event::Slots(k)) => *k += n,
            _ => self.events.push(Event::Slots(n)),
        }
        self.mx.extend_from_slice(&out.mx);
        self.my.extend_from_slice(&out.my);
        self.mz.extend_from_slice(&out.mz);
    }
}

/// Writes the checkpoint of a run (`opts`, the `journals` of its devices so far) after
/// device `index` saved `state`, atomically.
pub(super) fn write_checkpoint(
    opts: &CheckpointOptions,
    journals: &[Journal],
    index: usize,
    state: &[u8],
) -> Result<()> {
    let Some(path) = &opts.save else {
        return Ok(());
    };
    let journals = &journals[..=index];
    let size: usize = journals.iter().map(|j| 64 + 24 * j.mx.len()).sum();
    let mut w = ByteWriter::with_capacity(128 + opts.fingerprint.len() + size + state.len());
    w.bytes(MAGIC);
    w.u32(VERSION);
    w.u64(opts.fingerprint.len() as u64);
    w.bytes(opts.fingerprint.as_bytes());
    w.u64(opts.slots_per_step as u64);
    w.u64(opts.every);
    w.u64(index as u64);
    w.u64(journals.len() as u64);
    for j in journals {
        w.u64(j.n_contacts as u64);
        w.u64(j.events.len() as u64);
        for e in &j.events {
            match *e {
                Event::Slots(k) => {
                    w.u8(TAG_SLOTS);
                    w.u64(k);
                }
                Event::Reset => w.u8(TAG_RESET),
            }
        }
        w.u64(j.n_slots() as u64);
        w.f64s(&j.mx);
        w.f64s(&j.my);
        w.f64s(&j.mz);
        w.bytes(&j.currents);
    }
    w.u64(state.len() as u64);
    w.bytes(state);
    write_atomically(path, &w.finish_with_crc())
}

/// Writes `bytes` to `FILE.tmp`, syncs it and renames it over `path`.
fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    let io = |p: &Path| {
        let p = p.to_path_buf();
        move |source| Error::Io { path: p, source }
    };
    let mut f = std::fs::File::create(&tmp).map_err(io(&tmp))?;
    f.write_all(bytes).map_err(io(&tmp))?;
    f.sync_all().map_err(io(&tmp))?;
    drop(f);
    std::fs::rename(&tmp, path).map_err(io(path))?;
    // The rename itself is durable once the directory is synced.
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

/// A checkpoint read back: the journals, the device whose state it holds, the state.
pub(super) struct Checkpoint {
    pub(super) journals: Vec<Journal>,
    pub(super) device: usize,
    pub(super) state: Vec<u8>,
}

/// Reads and checks the checkpoint `path` for the run `opts` describes.
pub(super) fn read_checkpoint(path: &Path, opts: &CheckpointOptions) -> Result<Checkpoint> {
    let bytes = crate::input_file::read_bytes(path, "checkpoint", MAX_CHECKPOINT_BYTES)?;
    let what = format!("checkpoint {}", path.display());
    let mut r = ByteReader::open(&bytes, &what, MAGIC, "a swrc checkpoint")?;
    let version = r.u32("version")?;
    if version != VERSION {
        return Err(r.error(format!(
            "version {version}: expected {VERSION} (written by another swrc)"
        )));
    }
    let len = r.len(1, "fingerprint length")?;
    let fingerprint = String::from_utf8_lossy(r.bytes(len, "fingerprint")?).into_owned();
    if fingerprint != opts.fingerprint {
        return Err(r.error(format!(
            "is of another run: {}",
            fingerprint_difference(&fingerprint, &opts.fingerprint)
        )));
    }
    let nv = r.u64("slots per step")?;
    if nv != opts.slots_per_step as u64 {
        return Err(r.error(format!(
            "has {nv} slots per input step: this run has {}",
            opts.slots_per_step
        )));
    }
    let _every = r.u64("checkpoint interval")?;
    let device = r.u64("device index")?;
    // A journal is at least its contact, event and slot counts and its hash.
    let n = r.len(56, "journal count")?;
    if n as u64 != device.saturating_add(1) {
        return Err(r.error(format!(
            "holds {n} journals for the state of device {device}: expected {}",
            device.saturating_add(1)
        )));
    }
    let mut journals = Vec::with_capacity(n);
    for d in 0..n {
        let np = r.u64("contacts")?;
        if np == 0 || np > 1 << 20 {
            return Err(r.error(format!("device {d} has {np} contacts")));
        }
        let np = np as usize;
        let n_events = r.len(1, "event count")?;
        let mut events = Vec::with_capacity(n_events);
        let mut slots = 0u64;
        for _ in 0..n_events {
            match r.u8("event")? {
                TAG_SLOTS => {
                    let k = r.u64("slot count")?;
                    slots = slots.saturating_add(k);
                    events.push(Event::Slots(k));
                }
                TAG_RESET => events.push(Event::Reset),
                t => return Err(r.error(format!("device {d}: event tag {t}: expected 0 or 1"))),
            }
        }
        let n_slots = r.u64("slot total")?;
        if n_slots != slots {
            return Err(r.error(format!(
                "device {d}: {n_slots} slots, but its events add up to {slots}"
            )));
        }
        let values = usize::try_from(n_slots)
            .ok()
            .and_then(|s| s.checked_mul(np))
            .ok_or_else(|| r.error(format!("device {d}: {n_slots} slots")))?;
        let mx = r.f64s(values, "m_x")?;
        let my = r.f64s(values, "m_y")?;
        let mz = r.f64s(values, "m_z")?;
        let currents = r
            .bytes(32, "currents hash")?
            .try_into()
            .map_err(|_| r.error("currents hash"))?;
        journals.push(Journal {
            n_contacts: np,
            events,
            mx,
            my,
            mz,
            currents,
        });
    }
    let len = r.len(1, "state length")?;
    let state = r.bytes(len, "device state")?.to_vec();
    r.end()?;
    let device = device as usize;
    if journals[device].n_slots() == 0 {
        return Err(r.error(format!("device {device}'s journal is empty")));
    }
    Ok(Checkpoint {
        journals,
        device,
        state,
    })
}
