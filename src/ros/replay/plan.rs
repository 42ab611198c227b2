//! What a replay publishes: the picked and remapped topics, and their messages decoded in
//! `log_time` order, held or (a file already in order) read again as they are published.

use crate::launch::ros_args::validate_topic_name;
use crate::recording::{AnyMessage, MessageType, Recording};
use crate::{Error, Result};
use std::collections::BTreeMap;

/// One published topic of a replay.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ReplayTopic {
    /// The name it is published under (after remaps).
    pub topic: String,
    /// The recorded topics published on it (one, unless remaps merge topics).
    pub recorded: Vec<String>,
    pub message_type: MessageType,
    pub messages: u64,
}

/// One message to publish.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct PlannedMessage {
    /// Index into [`ReplayPlan::topics`].
    pub topic: usize,
    /// Time the message was logged, ns since the epoch.
    pub log_time: u64,
    pub message: AnyMessage,
}

/// What a replay publishes, decoded and in order.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct ReplayPlan {
    /// The topics published, in the order the recorded topics were picked.
    pub topics: Vec<ReplayTopic>,
    /// Messages sorted by `log_time` (stable: ties keep the file order). Empty where
    /// [`ReplayPlan::survey`] found them in order in the file: they are read as published.
    pub messages: Vec<PlannedMessage>,
    /// The remaps applied, `from -> to`.
    pub remaps: BTreeMap<String, String>,
    /// Messages to publish (held in `messages` or not).
    pub count: u64,
    /// `log_time` of the first and the last message to publish.
    pub log_times: Option<(u64, u64)>,
    /// The index into `topics` of each replayed recorded topic.
    index_of: BTreeMap<String, usize>,
}

/// Parses a `--remap from:=to` rule: two absolute, valid topic names.
///
/// # Errors
/// [`Error::InvalidParameter`] naming the rule and what is wrong with it.
pub(crate) fn parse_remap(rule: &str) -> Result<(String, String)> {
    const FORM: &str = "from:=to with absolute topic names, e.g. /spinwave/signal:=/other/signal";
    let Some((from, to)) = rule.split_once(":=") else {
        return Err(Error::invalid("--remap", format!("'{rule}'"), FORM));
    };
    for name in [from, to] {
        if !name.starts_with('/') {
            return Err(Error::invalid(
                "--remap",
                format!("'{rule}'"),
                &format!("{FORM} ('{name}' is not absolute)"),
            ));
        }
        validate_topic_name(name).map_err(|e| Error::format(&format!("--remap {rule}"), e))?;
    }
    Ok((from.to_string(), to.to_string()))
}

impl ReplayPlan {
    /// Picks the topics (`selected`, or every recorded topic when empty), applies the remaps
    /// and decodes every message of the picked topics, holding them all.
    ///
    /// # Errors
    /// A topic or remap that names no recorded topic (the error lists them), remaps that put
    /// two types on one topic, a payload that does not decode, or a damaged file.
    pub fn build(
        rec: &Recording,
        selected: &[String],
        remaps: &[(String, String)],
    ) -> Result<Self> {
        Self::read(rec, selected, remaps, true)
    }

    /// As [`ReplayPlan::build`], holding no message where the file has them in `log_time`
    /// order (each is decoded and counted, then dropped; [`ReplayPlan::messages_from`]
    /// reads them again as they are published).
    ///
    /// # Errors
    /// As [`ReplayPlan::build`].
    pub fn survey(
        rec: &Recording,
        selected: &[String],
        remaps: &[(String, String)],
    ) -> Result<Self> {
        Self::read(rec, selected, remaps, false)
    }

    /// Decodes and counts the messages of the picked topics, holding them (sorted) when
    /// `hold` is set or the file has them out of `log_time` order.
    fn read(
        rec: &Recording,
        selected: &[String],
        remaps: &[(String, String)],
        hold: bool,
    ) -> Result<Self> {
        let mut plan = Self::topics_of(rec, selected, remaps)?;
        let mut counts = vec![0u64; plan.topics.len()];
        let (mut messages, mut log_times, mut in_order) = (Vec::new(), None::<(u64, u64)>, true);
        plan.each_message(rec, |pm| {
            let t = pm.log_time;
            counts[pm.topic] += 1;
            // While the file is in order, the latest time so far is the previous one.
            in_order &= log_times.is_none_or(|(_, last)| last <= t);
            log_times = Some(log_times.map_or((t, t), |(a, b)| (a.min(t), b.max(t))));
            if hold {
                messages.push(pm);
            }
            Ok(())
        })?;
        if !(hold || in_order) {
            return Self::build(rec, selected, remaps);
        }
        messages.sort_by_key(|m| m.log_time);
        for (t, n) in plan.topics.iter_mut().zip(counts) {
            t.messages = n;
        }
        plan.count = plan.topics.iter().map(|t| t.messages).sum();
        plan.log_times = log_times;
        plan.messages = messages;
        Ok(plan)
    }

    /// The messages to publish, in order: the held ones, or (a plan of
    /// [`ReplayPlan::survey`] that holds none) read from `rec` a chunk at a time by a
    /// reading thread, a bounded queue ahead of the publisher.
    pub fn messages_from(
        &mut self,
        rec: Recording,
    ) -> Box<dyn Iterator<Item = Result<PlannedMessage>>> {
        if !self.messages.is_empty() || self.count == 0 {
            return Box::new(std::mem::take(&mut self.messages).into_iter().map(Ok));
        }
        let (tx, rx) = std::sync::mpsc::sync_channel(1024);
        let plan = ReplayPlan {
            messages: Vec::new(),
            ..self.clone()
        };
        std::thread::spawn(move || {
            let sent = plan.each_message(&rec, |pm| {
                // A closed queue: the replay stopped; so does the reading.
                tx.send(Ok(pm))
                    .map_err(|_| Error::format("replay", "the publisher stopped"))
            });
            if let Err(e) = sent {
                let _ = tx.send(Err(e));
            }
        });
        Box::new(rx.into_iter())
    }

    /// Decodes every message of the plan's topics, in file order, into `f`.
    ///
    /// # Errors
    /// A payload that does not decode, a damaged file, or what `f` returns.
    fn each_message(
        &self,
        rec: &Recording,
        mut f: impl FnMut(PlannedMessage) -> Result<()>,
    ) -> Result<()> {
        let what = format!("recording {}", rec.path.display());
        let mut ordinal = 0u64;
        rec.for_each(|m| {
            ordinal += 1;
            let Some(&i) = self.index_of.get(&m.channel.topic) else {
                return Ok(());
            };
            let message = self.topics[i].message_type.decode(m.data).map_err(|e| {
                Error::format(
                    &format!("{what} topic {}", m.channel.topic),
                    format!(
                        "message {ordinal} of the file (sequence {}, log_time {}): {e}",
                        m.sequence, m.log_time
                    ),
                )
            })?;
            f(PlannedMessage {
                topic: i,
                log_time: m.log_time,
                message,
            })
        })
    }

    /// The plan's topics, remaps and index, without messages.
    fn topics_of(
        rec: &Recording,
        selected: &[String],
        remaps: &[(String, String)],
    ) -> Result<Self> {
        let what = format!("recording {}", rec.path.display());
        // Recorded topics and their types; a topic on several channels must keep its type.
        let mut recorded: BTreeMap<String, MessageType> = BTreeMap::new();
        for c in rec.scan.channels.values() {
            let ty = rec.channel_type(c)?;
            if let Some(old) = recorded.insert(c.topic.clone(), ty)
                && old != ty
            {
                return Err(Error::format(
                    &what,
                    format!(
                        "topic {} is recorded on channels of two types ({} and {})",
                        c.topic,
                        old.schema_name(),
                        ty.schema_name()
                    ),
                ));
            }
        }
        let listing = || {
            if recorded.is_empty() {
                "the recording has no topics".to_string()
            } else {
                format!(
                    "recorded topics: {}",
                    recorded.keys().cloned().collect::<Vec<_>>().join(", ")
                )
            }
        };
        let mut picked: Vec<String> = Vec::new();
        if selected.is_empty() {
            picked.extend(recorded.keys().cloned());
        } else {
            for t in selected {
                if !recorded.contains_key(t) {
                    return Err(Error::invalid(
                        "--topics",
                        t,
                        &format!("a topic of the recording ({})", listing()),
                    ));
                }
                if !picked.contains(t) {
                    picked.push(t.clone());
                }
            }
        }
        let mut remap_of: BTreeMap<String, String> = BTreeMap::new();
        for (from, to) in remaps {
            if !picked.contains(from) {
                return Err(Error::invalid(
                    "--remap",
                    format!("{from}:={to}"),
                    &format!(
                        "a rule whose left side is a replayed topic ({})",
                        if selected.is_empty() {
                            listing()
                        } else {
                            format!("replayed topics: {}", picked.join(", "))
                        }
                    ),
                ));
            }
            if remap_of.insert(from.clone(), to.clone()).is_some() {
                return Err(Error::invalid(
                    "--remap",
                    format!("{from}:={to}"),
                    &format!("one rule per topic ({from} is remapped twice)"),
                ));
            }
        }
        // Published topics, in the order the recorded topics were picked.
        let mut topics: Vec<ReplayTopic> = Vec::new();
        let mut index_of: BTreeMap<String, usize> = BTreeMap::new();
        for t in &picked {
            let ty = recorded[t];
            let out = remap_of.get(t).cloned().unwrap_or_else(|| t.clone());
            match topics.iter_mut().position(|o| o.topic == out) {
                Some(i) => {
                    if topics[i].message_type != ty {
                        return Err(Error::format(
                            "--remap",
                            format!(
                                "{t} ({}) and {} ({}) would both be published on {out}",
                                ty.schema_name(),
                                topics[i].recorded.join(", "),
                                topics[i].message_type.schema_name()
                            ),
                        ));
                    }
                    topics[i].recorded.push(t.clone());
                    index_of.insert(t.clone(), i);
                }
                None => {
                    index_of.insert(t.clone(), topics.len());
                    topics.push(ReplayTopic {
                        topic: out,
                        recorded: vec![t.clone()],
                        message_type: ty,
                        messages: 0,
                    });
                }
            }
        }
        Ok(ReplayPlan {
            topics,
            remaps: remap_of,
            index_of,
            ..Default::default()
        })
    }

    /// Recorded time from the first to the last message, in seconds.
    pub fn recorded_s(&self) -> f64 {
        self.log_times
            .map_or(0.0, |(a, b)| b.saturating_sub(a) as f64 * 1e-9)
    }

    /// The flow-control credits `--max` may follow: for every published `<ns>/signal` of
    /// type Signal whose `<ns>/readout_status` is not itself replayed, that status topic and
    /// the indexes of the topics it gates (`<ns>/signal` and, if replayed, `<ns>/target`).
    pub fn credit_gates(&self) -> Vec<(String, Vec<usize>)> {
        let mut gates = Vec::new();
        for t in &self.topics {
            let (Some(ns), MessageType::Signal) = (t.topic.strip_suffix("/signal"), t.message_type)
            else {
                continue;
            };
            let status = format!("{ns}/readout_status");
            if self.topics.iter().any(|o| o.topic == status) {
                // We would be hearing our own replayed statuses.
                continue;
            }
            let gated = self
                .topics
                .iter()
                .enumerate()
                .filter(|(_, o)| {
                    o.message_type == MessageType::Signal
                        && (o.topic == format!("{ns}/signal") || o.topic == format!("{ns}/target"))
                })
                .map(|(i, _)| i)
                .collect();
            gates.push((status, gated));
        }
        gates
    }
}
