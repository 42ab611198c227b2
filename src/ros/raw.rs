//! Raw subscriptions: each sample's serialized payload as it arrived, never decoded, for a
//! recorder that logs what it receives (as rosbag2 and `mcap` do). Also the minimal CDR
//! walk that checks such a payload and finds its header stamp and step without building
//! the message.
//!
//! ros2-client's `Subscription<M>` always decodes with CDR into `M`, so a raw reader is a
//! RustDDS no-key reader with an adapter that copies the payload bytes: it is created on
//! the node's own participant (through its topic) and matched by DDS discovery like any
//! reader; it is not listed in the node's `ros_discovery_info` entities.

use crate::Result;
use crate::error::Error;
use crate::recording::MessageType;
use crate::recording::writer::MAX_MESSAGE_BYTES;
use crate::ros::node::RosNode;
use crate::wire::msgs::PACKAGE;
use ros2_client::dds::rustdds::no_key::{
    Decode, DefaultDecoder, DeserializerAdapter, SimpleDataReader,
};
use ros2_client::dds::rustdds::sample_limit::{SampleLimit, set_max_sample_size};
use ros2_client::dds::rustdds::{
    QosPolicies, RepresentationIdentifier, Subscriber, Timestamp, TopicDescription, mio1,
};
use ros2_client::{MessageTypeName, Name, QosProfile};
use std::sync::Arc;

/// One sample as it arrived: the 4-byte encapsulation header, then the body.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawSample {
    /// Encapsulation header and body.
    pub data: Vec<u8>,
}

/// The encodings a ROS 2 publisher of these types sends (XCDR1, either byte order).
const ENCODINGS: [RepresentationIdentifier; 2] = [
    RepresentationIdentifier::CDR_LE,
    RepresentationIdentifier::CDR_BE,
];

/// Never fails: a raw sample is checked by its consumer, which counts what it refuses.
#[derive(Debug)]
pub struct NoError;

impl std::fmt::Display for NoError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("raw decoding does not fail")
    }
}

impl std::error::Error for NoError {}

/// The adapter that makes a [`RawSample`] of a payload.
pub struct RawAdapter;

/// Its decoder: one copy of the payload behind a rebuilt encapsulation header.
#[derive(Debug, Clone, Copy)]
pub struct RawDecoder;

impl DeserializerAdapter<RawSample> for RawAdapter {
    type Error = NoError;
    type Decoded = RawSample;

    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        &ENCODINGS
    }

    fn transform_decoded(decoded: RawSample) -> RawSample {
        decoded
    }
}

impl DefaultDecoder<RawSample> for RawAdapter {
    type Decoder = RawDecoder;
    const DECODER: RawDecoder = RawDecoder;
}

impl<'de> Decode<'de, RawSample> for RawDecoder {
    type Error = NoError;

    /// RustDDS hands adapters the body and the representation identifier, not the two
    /// option bytes of the header: they are written as 0, which is what every XCDR1
    /// publisher of these types (RustDDS, rmw over Fast DDS or Cyclone) sends.
    fn decode_bytes(
        self,
        input: &'de [u8],
        encoding: RepresentationIdentifier,
    ) -> std::result::Result<RawSample, NoError> {
        let mut data = Vec::with_capacity(4 + input.len());
        data.extend_from_slice(&encoding.to_bytes());
        data.extend_from_slice(&[0, 0]);
        data.extend_from_slice(input);
        Ok(RawSample { data })
    }
}

/// A raw reader of one topic.
pub struct RawReader {
    reader: SimpleDataReader<RawSample, RawAdapter>,
    /// Kept for the reader's lifetime.
    _subscriber: Subscriber,
}

/// One taken sample: its payload and its times, ns since the Unix epoch.
#[derive(Debug)]
pub struct Taken {
    /// Encapsulation header and body.
    pub data: Vec<u8>,
    /// The sender's DDS source timestamp, if it gave a valid one.
    pub source_ns: Option<u64>,
    /// When this participant received it (RustDDS's receive instant).
    pub received_ns: Option<u64>,
}

impl RawReader {
    /// The next sample already received, if any; never waits. A sample RustDDS refuses
    /// (an encapsulation other than CDR_LE / CDR_BE) comes back as `Err` with its reason.
    /// It reads the reader's cache only.
    pub fn try_take(&self) -> std::result::Result<Option<Taken>, String> {
        match self.reader.try_take_one() {
            Ok(Some(dcc)) => {
                let source_ns = dcc.source_timestamp().and_then(timestamp_ns);
                let received_ns = timestamp_ns(dcc.receive_instant);
                Ok(Some(Taken {
                    data: dcc.into_value().data,
                    source_ns,
                    received_ns,
                }))
            }
            Ok(None) => Ok(None),
            Err(e) => Err(format!("{e:?}")),
        }
    }

    /// Empties the reader's wake-up channels. RustDDS writes one byte to a socket pair
    /// when a sample arrives and none is unread since the last drain, so a reader waiting
    /// on [`RawReader::register`] must drain before it takes, or no new wake-up comes.
    /// A reader that only polls its cache need not drain at all.
    pub fn drain_notifications(&self) {
        self.reader.drain_read_notifications();
    }

    /// Registers the reader's wake-up (readable, edge-triggered) with `registry`.
    ///
    /// # Errors
    /// The operating system refused the registration.
    pub fn register(&mut self, registry: &mio1::Registry, token: mio1::Token) -> Result<()> {
        registry
            .register(&mut self.reader, token, mio1::Interest::READABLE)
            .map_err(|e| Error::middleware("register reader", e.to_string()))
    }
}

/// Nanoseconds since the Unix epoch of a DDS timestamp (as ros2-client converts it), or
/// `None` for an invalid, infinite or zero one.
pub fn timestamp_ns(t: Timestamp) -> Option<u64> {
    if t == Timestamp::INVALID || t == Timestamp::INFINITE {
        return None;
    }
    let ticks = t.to_ticks();
    let (sec, frac) = (ticks >> 32, ticks & 0xFFFF_FFFF);
    let ns = sec * 1_000_000_000 + ((frac * 1_000_000_000) >> 32);
    (ns > 0).then_some(ns)
}

/// A raw reader of `topic` (as `node` names it) with type `ty`'s DDS type name, whose
/// samples over `max_bytes` are refused by the DDS reader before reassembly (counted by
/// the returned limit), as [`RosNode::capped_subscription`] does for typed ones.
///
/// # Errors
/// An invalid name or a middleware failure.
pub fn raw_subscription(
    node: &mut RosNode,
    topic: &str,
    ty: MessageType,
    qos: QosProfile,
    max_bytes: usize,
) -> Result<(RawReader, Arc<SampleLimit>)> {
    let fqn = node.resolve(topic)?;
    let (ns, base) = fqn.rsplit_once('/').unwrap_or(("", fqn.as_str()));
    let ns = if ns.is_empty() { "/" } else { ns };
    let name = Name::new(ns, base)
        .map_err(|e| Error::invalid("topic", &fqn, &format!("a valid ROS 2 topic name ({e:?})")))?;
    let t = node
        .node
        .create_topic(&name, MessageTypeName::new(PACKAGE, ty.short_name()), &qos)
        .map_err(|e| Error::middleware("create_topic", format!("{fqn}: {e:?}")))?;
    let dp = t.participant().ok_or_else(|| {
        Error::middleware(
            "raw subscription",
            format!("{fqn}: the participant is gone"),
        )
    })?;
    let policies = QosPolicies::from(qos);
    let subscriber = dp
        .create_subscriber(&policies)
        .map_err(|e| Error::middleware("create_subscriber", format!("{fqn}: {e:?}")))?;
    // Set before the reader exists, so no sample is ever taken uncapped.
    let limit = set_max_sample_size(&t.name(), max_bytes);
    let reader = subscriber
        .create_simple_datareader_no_key::<RawSample, RawAdapter>(&t, Some(policies))
        .map_err(|e| Error::middleware("create_datareader", format!("{fqn}: {e:?}")))?;
    Ok((
        RawReader {
            reader,
            _subscriber: subscriber,
        },
        limit,
    ))
}

/// What a recorder needs of a payload it has checked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Checked {
    /// The header stamp, ns since the Unix epoch (0 for a negative one).
    pub stamp_ns: u64,
    /// The step of a data message (Signal, CurrentWaveform, ContactReadout).
    pub step: Option<u64>,
}

/// Why a payload was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Malformed {
    /// Over [`MAX_MESSAGE_BYTES`].
    Oversize,
    /// Shorter than the encapsulation header, or a header other than CDR_LE / CDR_BE.
    Encapsulation,
    /// A body that does not decode as its type.
    Body,
}

/// A bounds-checked reader of an XCDR1 body; alignment counts from the body's start.
struct Cdr<'a> {
    body: &'a [u8],
    pos: usize,
    little: bool,
}

impl<'a> Cdr<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let end = self.pos.checked_add(n)?;
        let s = self.body.get(self.pos..end)?;
        self.pos = end;
        Some(s)
    }

    fn align(&mut self, a: usize) -> Option<()> {
        let pad = (a - self.pos % a) % a;
        self.take(pad).map(|_| ())
    }

    /// The next aligned N bytes, in little-endian order whatever the stream's.
    fn le_bytes<const N: usize>(&mut self) -> Option<[u8; N]> {
        self.align(N)?;
        let mut b: [u8; N] = self.take(N)?.try_into().ok()?;
        if !self.little {
            b.reverse();
        }
        Some(b)
    }

    fn u32(&mut self) -> Option<u32> {
        self.le_bytes().map(u32::from_le_bytes)
    }

    fn u64(&mut self) -> Option<u64> {
        self.le_bytes().map(u64::from_le_bytes)
    }

    fn bool(&mut self) -> Option<()> {
        matches!(self.take(1)?, [0 | 1]).then_some(())
    }

    /// A string: length (with the NUL) and UTF-8 bytes, as the CDR decoder takes it (a
    /// missing terminator is tolerated).
    fn string(&mut self) -> Option<()> {
        let n = self.u32()? as usize;
        let s = self.take(n)?;
        let s = s.strip_suffix(&[0]).unwrap_or(s);
        std::str::from_utf8(s).ok().map(|_| ())
    }

    /// A `float64[]`: count, then (aligned) the values, which any bits make valid.
    fn f64_seq(&mut self) -> Option<()> {
        let n = self.u32()? as usize;
        if n > 0 {
            self.align(8)?;
            self.take(n.checked_mul(8)?)?;
        }
        Some(())
    }

    /// `std_msgs/Header`: the stamp in ns.
    fn header(&mut self) -> Option<u64> {
        let sec = self.u32()? as i32;
        let nanosec = self.u32()?;
        self.string()?;
        Some(if sec < 0 {
            0
        } else {
            sec as u64 * 1_000_000_000 + u64::from(nanosec)
        })
    }
}

/// Checks a payload of type `ty` only as far as recording needs: its size, its
/// encapsulation header, and that its body decodes; returns its stamp and step. The data
/// types (sent every step) are walked without building the message (their arrays are
/// skipped, as any bits are a valid `float64`); the status types (a few a second) are
/// decoded in full. The body is never copied.
///
/// # Errors
/// The reason it was refused.
pub fn check_payload(ty: MessageType, data: &[u8]) -> std::result::Result<Checked, Malformed> {
    if data.len() as u64 > MAX_MESSAGE_BYTES {
        return Err(Malformed::Oversize);
    }
    let little = match data {
        [0x00, 0x01, _, _, ..] => true,
        [0x00, 0x00, _, _, ..] => false,
        _ => return Err(Malformed::Encapsulation),
    };
    let mut c = Cdr {
        body: &data[4..],
        pos: 0,
        little,
    };
    let walk = |c: &mut Cdr| -> Option<Checked> {
        let stamp_ns = c.header()?;
        let step = match ty {
            MessageType::Signal => {
                let step = c.u64()?;
                c.f64_seq()?;
                Some(step)
            }
            MessageType::CurrentWaveform => {
                let step = c.u64()?;
                c.bool()?;
                c.u64()?; // slot_duration
                c.u32()?; // contacts
                c.f64_seq()?;
                Some(step)
            }
            MessageType::ContactReadout => {
                let step = c.u64()?;
                c.u64()?; // sim_time
                c.u32()?; // contacts
                for _ in 0..3 {
                    c.f64_seq()?;
                }
                Some(step)
            }
            _ => None,
        };
        Some(Checked { stamp_ns, step })
    };
    let checked = walk(&mut c).ok_or(Malformed::Body)?;
    if !ty.is_data() && ty.decode(data).is_err() {
        return Err(Malformed::Body);
    }
    Ok(checked)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::msgs::{
        ContactReadout, CurrentWaveform, DeviceStatus, Header, Signal, Time, to_cdr,
    };

    fn header(frame: &str) -> Header {
        Header {
            stamp: Time {
                sec: 12,
                nanosec: 345,
            },
            frame_id: frame.into(),
        }
    }

    fn samples() -> Vec<(MessageType, Vec<u8>, Option<u64>)> {
        let signal = Signal {
            header: header("src"),
            step: 41,
            values: vec![0.25, -1.0],
        };
        let empty = Signal {
            header: header(""),
            step: 0,
            values: vec![],
        };
        let current = CurrentWaveform {
            header: header("readout_x"),
            step: 7,
            reset: true,
            slot_duration: 1e-9,
            contacts: 2,
            current_density: vec![1.0, 2.0, 3.0, 4.0],
        };
        let readout = ContactReadout {
            header: header("dev"),
            step: u64::MAX - 3,
            sim_time: 2e-9,
            contacts: 1,
            m_x: vec![0.1],
            m_y: vec![],
            m_z: vec![0.3, 0.4],
        };
        let status = DeviceStatus {
            header: header("dev"),
            backend: "response".into(),
            last_rejection: "none".into(),
            ..Default::default()
        };
        vec![
            (MessageType::Signal, to_cdr(&signal).unwrap(), Some(41)),
            (MessageType::Signal, to_cdr(&empty).unwrap(), Some(0)),
            (
                MessageType::CurrentWaveform,
                to_cdr(&current).unwrap(),
                Some(7),
            ),
            (
                MessageType::ContactReadout,
                to_cdr(&readout).unwrap(),
                Some(u64::MAX - 3),
            ),
            (MessageType::DeviceStatus, to_cdr(&status).unwrap(), None),
        ]
    }

    /// The walk finds the stamp and step, and refuses exactly the truncations the full
    /// decoder refuses, at every length.
    #[test]
    fn check_agrees_with_the_decoder() {
        for (ty, data, step) in samples() {
            let c = check_payload(ty, &data).unwrap();
            assert_eq!(c.step, step, "{ty:?}");
            assert_eq!(c.stamp_ns, 12_000_000_345);
            for n in 0..data.len() {
                let cut = &data[..n];
                let want = ty.decode(cut).is_ok();
                assert_eq!(check_payload(ty, cut).is_ok(), want, "{ty:?} cut at {n}");
            }
        }
    }

    #[test]
    fn check_refuses_bad_headers_bodies_and_sizes() {
        let (ty, mut data, _) = samples().swap_remove(0);
        assert_eq!(check_payload(ty, &data[..3]), Err(Malformed::Encapsulation));
        let mut pl = data.clone();
        pl[1] = 0x02; // PL_CDR_BE: not a ROS 2 message encoding
        assert_eq!(check_payload(ty, &pl), Err(Malformed::Encapsulation));
        // A frame_id that is not UTF-8, as the decoder refuses it.
        let mut bad = data.clone();
        bad[16] = 0xff;
        assert!(ty.decode(&bad).is_err());
        assert_eq!(check_payload(ty, &bad), Err(Malformed::Body));
        // An array count past the end.
        let n = data.len();
        data[n - 24] = 0xff;
        assert_eq!(check_payload(ty, &data), Err(Malformed::Body));
        let big = vec![0u8; MAX_MESSAGE_BYTES as usize + 1];
        assert_eq!(check_payload(ty, &big), Err(Malformed::Oversize));
        // A reset flag other than 0 / 1 does not decode.
        let (ty, mut cw, _) = samples().swap_remove(2);
        // header 4 | sec 4 | nanosec 4 | len 4 | "readout_x\0" 10 + pad 2 | step 8 | reset
        cw[36] = 2;
        assert!(ty.decode(&cw).is_err());
        assert_eq!(check_payload(ty, &cw), Err(Malformed::Body));
    }

    /// A big-endian payload (CDR_BE) is walked in its byte order.
    #[test]
    fn check_reads_big_endian() {
        let signal = Signal {
            header: header("be"),
            step: 0x0102_0304_0506_0708,
            values: vec![1.5],
        };
        let mut data = vec![0x00, 0x00, 0x00, 0x00];
        data.extend(cdr_encoding::to_vec::<_, byteorder::BigEndian>(&signal).unwrap());
        assert_eq!(
            crate::wire::msgs::from_cdr::<Signal>(&data).unwrap(),
            signal
        );
        let c = check_payload(MessageType::Signal, &data).unwrap();
        assert_eq!(c.step, Some(0x0102_0304_0506_0708));
        assert_eq!(c.stamp_ns, 12_000_000_345);
    }

    #[test]
    fn decoder_keeps_the_bytes_behind_their_header() {
        let s = RawDecoder
            .decode_bytes(&[9, 8, 7], RepresentationIdentifier::CDR_LE)
            .unwrap();
        assert_eq!(s.data, [0, 1, 0, 0, 9, 8, 7]);
        let s = RawDecoder
            .decode_bytes(&[], RepresentationIdentifier::CDR_BE)
            .unwrap();
        assert_eq!(s.data, [0, 0, 0, 0]);
        assert_eq!(timestamp_ns(Timestamp::INVALID), None);
        assert_eq!(
            timestamp_ns(Timestamp::from_ticks(3 << 32 | 1 << 31)),
            Some(3_500_000_000)
        );
    }
}
