//! Pairing with one writer per topic. A node follows the first writer it hears on a
//! topic (its DDS writer GUID, as ros2-client's `MessageInfo::publisher_gid`) and counts,
//! logs once and never uses samples from any other writer: a second device, a device
//! restarted under a new identity, or a foreign publisher of flow-control credit.

use ros2_client::Gid;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// At most this many foreign writers are tracked one by one; more are only counted.
const MAX_TRACKED: usize = 64;

/// The writer's GUID as hex: participant prefix (24 digits) `.` entity id (8 digits).
pub fn gid_text(g: &Gid) -> String {
    let hex: String = g.as_bytes().iter().map(|b| format!("{b:02x}")).collect();
    if hex.len() > 24 {
        format!("{}.{}", &hex[..24], &hex[24..])
    } else {
        hex
    }
}

/// The participant part (GUID prefix) of a writer's GUID: every entity of one node
/// process shares it.
pub fn participant_of(g: &Gid) -> [u8; 12] {
    g.as_bytes()[..12].try_into().unwrap_or_default()
}

/// What [`Partner::check`] makes of a sample's writer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// The paired writer.
    Partner,
    /// The first writer heard: paired from now on.
    Paired,
    /// Another writer.
    Foreign {
        /// True on the first sample heard from this writer.
        first: bool,
    },
}

impl Verdict {
    /// Whether the sample may be used.
    pub fn usable(self) -> bool {
        !matches!(self, Verdict::Foreign { .. })
    }
}

/// One foreign writer: its GUID, the samples it sent and what it first said.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Foreign {
    /// The writer's DDS GUID, as text.
    pub guid: String,
    /// Samples received from it.
    pub samples: u64,
    /// A short description of its first sample (step, frame id, settings).
    pub first: String,
}

/// The writer a node pairs with on one topic.
#[derive(Debug, Default)]
pub struct Partner {
    partner: Option<Gid>,
    foreign: BTreeMap<Gid, Foreign>,
    untracked: u64,
}

impl Partner {
    /// Classifies a sample from writer `gid`; `describe` names the sample for a new
    /// foreign writer's record.
    pub fn check(&mut self, gid: Gid, describe: impl FnOnce() -> String) -> Verdict {
        match self.partner {
            None => {
                self.partner = Some(gid);
                Verdict::Paired
            }
            Some(p) if p == gid => Verdict::Partner,
            Some(_) => {
                if let Some(f) = self.foreign.get_mut(&gid) {
                    f.samples += 1;
                } else if self.foreign.len() >= MAX_TRACKED {
                    self.untracked += 1;
                } else {
                    self.foreign.insert(
                        gid,
                        Foreign {
                            guid: gid_text(&gid),
                            samples: 1,
                            first: describe(),
                        },
                    );
                    return Verdict::Foreign { first: true };
                }
                Verdict::Foreign { first: false }
            }
        }
    }

    /// The paired writer, once one was heard.
    pub fn partner(&self) -> Option<Gid> {
        self.partner
    }

    /// Samples from writers other than the partner.
    pub fn foreign_samples(&self) -> u64 {
        self.foreign.values().map(|f| f.samples).sum::<u64>() + self.untracked
    }

    /// The foreign writers heard, in GUID order.
    pub fn foreign(&self) -> Vec<Foreign> {
        self.foreign.values().cloned().collect()
    }
}

/// Flow-control credit from one partner, shared between the task that reads the status
/// topic and the loop that publishes.
#[derive(Debug, Default)]
pub struct Credit {
    /// Steps below this may be published (the partner's `accept_until`, capped).
    pub until: AtomicU64,
    /// Credits from other writers, ignored.
    pub foreign: AtomicU64,
    /// The writer whose credit is used, and the foreign ones heard.
    pub partner: Mutex<Partner>,
}

impl Credit {
    /// A credit that starts at `initial` steps.
    pub fn new(initial: u64) -> Arc<Self> {
        let c = Credit::default();
        c.until.store(initial, Ordering::SeqCst);
        Arc::new(c)
    }

    /// Takes a credit `accept_until` from `gid`, the partner having consumed `progress`
    /// steps: from the partner it raises the credit to at most `progress + window`, so a
    /// credit, however large, never lets a producer run more than its own window ahead.
    /// Returns the verdict; the caller logs a new foreign writer (only its GUID and sample
    /// count are kept).
    pub fn offer(&self, gid: Gid, accept_until: u64, progress: u64, window: u64) -> Verdict {
        let verdict = match self.partner.lock() {
            Ok(mut p) => p.check(gid, String::new),
            Err(_) => return Verdict::Foreign { first: false },
        };
        if verdict.usable() {
            let cap = accept_until.min(progress.saturating_add(window));
            self.until.fetch_max(cap, Ordering::SeqCst);
        } else {
            self.foreign.fetch_add(1, Ordering::Relaxed);
        }
        verdict
    }

    /// The current credit.
    pub fn get(&self) -> u64 {
        self.until.load(Ordering::SeqCst)
    }

    /// One line on the foreign writers heard (None if none).
    pub fn foreign_summary(&self) -> Option<String> {
        let f = self.partner.lock().ok()?.foreign();
        (!f.is_empty()).then(|| {
            f.iter()
                .map(|f| format!("{} ({} samples)", f.guid, f.samples))
                .collect::<Vec<_>>()
                .join(", ")
        })
    }
}
