//! MCAP recordings as files (DESIGN §6, §8), without DDS: a synthetic recording written
//! with the recorder's writer is read back field for field by the library and by an
//! independent reader (Python `mcap` + `mcap-ros2-support`); damaged files (flipped bytes
//! in chunks and in the summary, truncated headers, a missing summary, foreign schemas,
//! files cut at many offsets, random byte flips) give errors that say what is wrong and
//! what could be read, never a panic; `recover` restores exactly the complete chunks; and
//! a file copied while its writer is still open holds everything before the last flush.
//!
//! The tests that use the independent reader are reported as ignored, with the reason, where
//! its Python modules are missing.

mod common;

use common::{MCAP_READER, python, trial};
use mcap::records::MessageHeader;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;
use swrc::error::RecordingError;
use swrc::recording::reader::{Recording, SummaryState, recover};
use swrc::recording::types::{AnyMessage, MessageType};
use swrc::recording::writer::Overwrite;
use swrc::recording::writer::{
    ChunkCompression, McapRecorder, OfferedQos, RecordOptions, WriteSummary,
};
use swrc::wire::msgs::{ContactReadout, Header, ReadoutStatus, Signal, Time, to_cdr};

/// 2023-11-14T22:13:20Z in ns: recorded times are ns since the Unix epoch.
const T0: u64 = 1_700_000_000_000_000_000;
const NP: usize = 4;
const SLOTS: usize = 3;
const META: &str = "swrc_run";

fn dir(test: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("recording_files-{test}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    d
}

fn header(ns: u64, frame: &str) -> Header {
    Header {
        stamp: Time::from_nanos(ns),
        frame_id: frame.into(),
    }
}

/// Values with awkward bit patterns: negative zero, subnormals, a NaN with a payload,
/// infinities; the round trip must keep every bit.
fn value(k: u64, i: usize) -> f64 {
    match (k as usize * 7 + i) % 23 {
        0 => -0.0,
        1 => f64::from_bits(1),
        2 => f64::from_bits(0x7ff8_0000_0000_1234),
        3 => f64::NEG_INFINITY,
        4 => f64::MIN_POSITIVE / 3.0,
        _ => ((k * 31 + i as u64) as f64 * 0.001).sin() * 1e-3,
    }
}

fn signal(k: u64) -> Signal {
    Signal {
        header: header(T0 + k * 1_000_000, "source"),
        step: k,
        values: vec![value(k, 0), value(k, 1)],
    }
}

fn readout(k: u64) -> ContactReadout {
    let m = NP * SLOTS;
    ContactReadout {
        header: header(T0 + k * 1_000_000 + 400_000, "device"),
        step: k,
        sim_time: k as f64 * 2.5e-9,
        contacts: NP as u32,
        m_x: (0..m).map(|i| value(k, i)).collect(),
        m_y: (0..m).map(|i| value(k + 1, i) * 0.5).collect(),
        m_z: (0..m).map(|i| 1.0 - value(k, i).abs()).collect(),
    }
}

fn status(k: u64) -> ReadoutStatus {
    ReadoutStatus {
        header: header(T0 + k * 1_000_000 + 700_000, "readout"),
        mode: "train".into(),
        signals: k + 1,
        encoded: k + 1,
        received: k,
        accept_until: k + 16,
        trained: k / 2,
        predicted: 0,
        rejected: 0,
        gaps: 0,
        last_rejection: String::new(),
        nrmse: if k == 0 { f64::NAN } else { 1.0 / k as f64 },
        vpt: f64::NAN,
        done: false,
    }
}

/// One written message, in file order.
#[derive(Debug, Clone, PartialEq)]
struct Sent {
    topic: &'static str,
    log_time: u64,
    publish_time: u64,
    data: Vec<u8>,
}

struct Synthetic {
    path: PathBuf,
    sent: Vec<Sent>,
    summary: WriteSummary,
}

const TOPICS: [(&str, MessageType); 3] = [
    ("/t/signal", MessageType::Signal),
    ("/t/readout", MessageType::ContactReadout),
    ("/t/readout_status", MessageType::ReadoutStatus),
];

fn run_metadata() -> BTreeMap<String, String> {
    BTreeMap::from([
        ("task".to_string(), "narma10".to_string()),
        ("config".to_string(), "{\"np\": 4}".to_string()),
    ])
}

/// `steps` steps of a signal and a readout each, and a readout status every 10 steps.
fn write_synthetic(path: &Path, compression: ChunkCompression, steps: u64) -> Synthetic {
    write_synthetic_with(path, compression, 4096, steps)
}

fn write_synthetic_with(
    path: &Path,
    compression: ChunkCompression,
    chunk_size: u64,
    steps: u64,
) -> Synthetic {
    let mut rec = McapRecorder::create(
        path,
        &RecordOptions {
            compression,
            chunk_size,
        },
    )
    .unwrap();
    let ch: Vec<u16> = TOPICS
        .iter()
        .map(|(t, ty)| rec.channel(t, *ty, OfferedQos::for_type(*ty)).unwrap())
        .collect();
    rec.write_metadata(META, run_metadata()).unwrap();
    let mut sent = Vec::new();
    let mut put = |rec: &mut McapRecorder, i: usize, stamp: &Header, data: Vec<u8>| {
        let publish_time = stamp.stamp.as_nanos();
        let log_time = publish_time + 50_000;
        rec.write(ch[i], log_time, publish_time, &data).unwrap();
        sent.push(Sent {
            topic: TOPICS[i].0,
            log_time,
            publish_time,
            data,
        });
    };
    for k in 0..steps {
        let s = signal(k);
        put(&mut rec, 0, &s.header, to_cdr(&s).unwrap());
        let r = readout(k);
        put(&mut rec, 1, &r.header, to_cdr(&r).unwrap());
        if k % 10 == 0 {
            let st = status(k);
            put(&mut rec, 2, &st.header, to_cdr(&st).unwrap());
        }
    }
    let summary = rec.finish().unwrap();
    Synthetic {
        path: path.to_path_buf(),
        sent,
        summary,
    }
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// Compares a decoded message with the one written, every float bit for bit.
fn assert_same(topic: &str, got: &AnyMessage, k: u64) {
    match (topic, got) {
        ("/t/signal", AnyMessage::Signal(m)) => {
            let w = signal(k);
            assert_eq!((&m.header, m.step), (&w.header, w.step));
            assert_eq!(bits(&m.values), bits(&w.values), "signal {k} values");
        }
        ("/t/readout", AnyMessage::ContactReadout(m)) => {
            let w = readout(k);
            assert_eq!(
                (&m.header, m.step, m.contacts, m.sim_time.to_bits()),
                (&w.header, w.step, w.contacts, w.sim_time.to_bits())
            );
            assert_eq!(bits(&m.m_x), bits(&w.m_x), "readout {k} m_x");
            assert_eq!(bits(&m.m_y), bits(&w.m_y), "readout {k} m_y");
            assert_eq!(bits(&m.m_z), bits(&w.m_z), "readout {k} m_z");
        }
        ("/t/readout_status", AnyMessage::ReadoutStatus(m)) => {
            let w = status(k);
            assert_eq!(m.nrmse.to_bits(), w.nrmse.to_bits());
            assert_eq!(m.vpt.to_bits(), w.vpt.to_bits());
            let (mut a, mut b) = (m.clone(), w.clone());
            (a.nrmse, a.vpt, b.nrmse, b.vpt) = (0.0, 0.0, 0.0, 0.0);
            assert_eq!(a, b);
        }
        _ => panic!("{topic}: unexpected message {got:?}"),
    }
}

/// Every message of a recording in file order: (topic, log, publish, data).
fn read_all(rec: &Recording) -> Vec<Sent> {
    let mut out = Vec::new();
    rec.for_each(|m| {
        let topic = TOPICS
            .iter()
            .find(|(t, _)| *t == m.channel.topic)
            .map_or("?", |(t, _)| t);
        out.push(Sent {
            topic,
            log_time: m.log_time,
            publish_time: m.publish_time,
            data: m.data.to_vec(),
        });
        Ok(())
    })
    .unwrap();
    out
}

/// The chunks of an uncut file as (start offset, end offset, messages), counted with the
/// mcap crate from the summary's chunk indexes (not with swrc's reader).
fn chunk_table(buf: &[u8]) -> Vec<(u64, u64, u64)> {
    let summary = mcap::Summary::read(buf).unwrap().expect("a summary");
    let mut out: Vec<(u64, u64, u64)> = summary
        .chunk_indexes
        .iter()
        .map(|ci| {
            let start = ci.chunk_start_offset as usize;
            let end = start + ci.chunk_length as usize;
            let len = u64::from_le_bytes(buf[start + 1..start + 9].try_into().unwrap()) as usize;
            assert_eq!(buf[start], 0x06, "chunk opcode at {start}");
            assert_eq!(start + 9 + len, end, "chunk length at {start}");
            let rec = mcap::read::parse_record(0x06, &buf[start + 9..end]).unwrap();
            let mcap::records::Record::Chunk { header, data } = rec else {
                panic!("not a chunk at {start}")
            };
            let n = mcap::read::ChunkReader::new(header, &data)
                .unwrap()
                .filter(|r| matches!(r, Ok(mcap::records::Record::Message { .. })))
                .count() as u64;
            (start as u64, end as u64, n)
        })
        .collect();
    out.sort_unstable();
    out
}

/// Messages in the chunks that end at or before `cut`.
fn complete_before(table: &[(u64, u64, u64)], cut: u64) -> u64 {
    table
        .iter()
        .filter(|(_, end, _)| *end <= cut)
        .map(|(_, _, n)| n)
        .sum()
}

/// The footer's summary_start of a complete file.
fn summary_start(buf: &[u8]) -> usize {
    let f = buf.len() - 8 - 29;
    assert_eq!(buf[f], 0x02, "footer opcode");
    u64::from_le_bytes(buf[f + 9..f + 17].try_into().unwrap()) as usize
}

fn open_err(path: &Path) -> String {
    match Recording::open(path) {
        Ok(r) => panic!(
            "{} opened although it is damaged: {}",
            path.display(),
            r.info()
        ),
        Err(e) => {
            eprintln!("{}: {e}", path.file_name().unwrap().to_string_lossy());
            e.to_string()
        }
    }
}

/// How an error says that `n` messages could be read.
fn msgs(n: impl std::fmt::Display) -> String {
    let n = n.to_string();
    format!("; {n} message{} on ", if n == "1" { "" } else { "s" })
}

fn assert_has(msg: &str, words: &[&str]) {
    for w in words {
        assert!(msg.contains(w), "'{w}' missing from: {msg}");
    }
}

/// `read_mcap.py FILE`: Ok(JSON) on exit 0, Err(stderr) on exit 1.
fn python_read(path: &Path) -> Result<serde_json::Value, String> {
    let py = python();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/read_mcap.py");
    let out = Command::new(&py)
        .arg(&script)
        .arg(path)
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .output()
        .unwrap_or_else(|e| {
            panic!(
                "cannot run `{py} {}`: {e}; set SWRC_PYTHON to a Python 3 with mcap and mcap-ros2-support",
                script.display()
            )
        });
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    match out.status.code() {
        Some(0) => {
            let s = String::from_utf8(out.stdout).unwrap();
            Ok(serde_json::from_str(&s)
                .unwrap_or_else(|e| panic!("read_mcap.py output is not JSON: {e}\n{s}")))
        }
        Some(1) => Err(stderr),
        Some(2) => panic!(
            "read_mcap.py cannot run: missing dependency; install: `{py} -m pip install mcap mcap-ros2-support pyyaml`\n{stderr}"
        ),
        _ => panic!("read_mcap.py failed ({}):\n{stderr}", out.status),
    }
}

fn round_trip_zstd_with_independent_reader() {
    let d = dir("round_trip");
    let steps = 1500;
    let w = write_synthetic(&d.join("rt.mcap"), ChunkCompression::Zstd, steps);
    let total = steps * 2 + steps.div_ceil(10);
    assert_eq!(w.sent.len() as u64, total);
    assert_eq!(w.summary.messages, total);
    let buf = fs::read(&w.path).unwrap();
    assert_eq!(w.summary.file_bytes, buf.len() as u64);
    assert_eq!(
        w.summary.payload_bytes,
        w.sent.iter().map(|s| s.data.len() as u64).sum::<u64>()
    );
    let table = chunk_table(&buf);
    assert!(
        table.len() > 50,
        "{} chunks: chunk_size not applied",
        table.len()
    );
    assert_eq!(w.summary.chunks, table.len() as u64, "WriteSummary.chunks");
    assert_eq!(table.iter().map(|c| c.2).sum::<u64>(), total);

    let rec = Recording::open(&w.path).unwrap();
    assert_eq!(rec.scan.messages, total);
    assert_eq!(rec.scan.chunks, table.len() as u64);
    assert_eq!(rec.scan.profile, "ros2");
    assert!(rec.scan.data_end && rec.scan.error.is_none());
    assert!(matches!(rec.summary, SummaryState::Present(_)));
    assert_eq!(rec.metadata(META), Some(&run_metadata()));
    assert!(rec.metadata("other").is_none());
    for (topic, ty) in TOPICS {
        let c = rec
            .scan
            .channels
            .values()
            .find(|c| c.topic == topic)
            .unwrap_or_else(|| panic!("{topic} missing"));
        assert_eq!(rec.channel_type(c).unwrap(), ty);
        assert_eq!(c.message_encoding, "cdr");
        assert_eq!(
            c.metadata["offered_qos_profiles"],
            OfferedQos::for_type(ty).yaml()
        );
        let want = match ty {
            MessageType::ReadoutStatus => steps.div_ceil(10),
            _ => steps,
        };
        assert_eq!(c.messages, want, "{topic}");
        let s = &rec.scan.schemas[&c.schema_id];
        assert_eq!(
            (s.name.as_str(), s.encoding.as_str()),
            (ty.schema_name().as_str(), "ros2msg")
        );
        assert_eq!(s.data, ty.schema_text().as_bytes());
    }

    // Every message, in file order, bit for bit, with its times and sequence numbers.
    let mut i = 0usize;
    let mut steps_seen: BTreeMap<&str, u64> = BTreeMap::new();
    rec.for_each(|m| {
        let s = &w.sent[i];
        assert_eq!(m.channel.topic, s.topic, "message {i}");
        assert_eq!((m.log_time, m.publish_time), (s.log_time, s.publish_time));
        assert_eq!(m.sequence as usize, i + 1, "sequence numbers count from 1");
        assert_eq!(m.data, s.data.as_slice(), "message {i} payload");
        let ty = m.message_type.expect("a known type");
        let got = ty.decode(m.data).unwrap();
        let k = match &got {
            AnyMessage::ReadoutStatus(st) => st.received,
            other => other.step().unwrap(),
        };
        if let Some(step) = got.step() {
            let next = steps_seen.entry(s.topic).or_insert(0);
            assert_eq!(step, *next, "{} steps in order", s.topic);
            *next += 1;
        }
        assert_same(s.topic, &got, k);
        i += 1;
        Ok(())
    })
    .unwrap();
    assert_eq!(i as u64, total);

    let info = rec.info();
    assert_eq!(info.messages, total);
    assert_eq!(info.chunks, table.len() as u64);
    assert_eq!(
        info.compression,
        BTreeMap::from([("zstd".to_string(), table.len() as u64)])
    );
    assert_eq!(info.profile, "ros2");
    assert_eq!(info.bytes, buf.len() as u64);
    assert_eq!(info.statistics_messages, Some(total));
    assert_eq!(info.summary, "present");
    assert_eq!(info.start_ns, Some(w.sent[0].log_time));
    assert_eq!(info.end_ns, Some(w.sent.last().unwrap().log_time));
    let span = (w.sent.last().unwrap().log_time - w.sent[0].log_time) as f64 * 1e-9;
    assert!((info.duration_s - span).abs() < 1e-9, "{}", info.duration_s);
    assert_eq!(info.metadata, vec![META.to_string()]);
    assert!(info.problem.is_none(), "{:?}", info.problem);
    assert_eq!(info.topics.len(), 3);
    assert!(info.topics.iter().all(|t| t.schema_ok));
    let text = info.to_string();
    assert_has(
        &text,
        &[
            "profile:     ros2",
            &format!("messages:    {total}"),
            "/t/readout",
            "spinwave_msgs/msg/ContactReadout",
            "summary:     present",
        ],
    );
    assert!(!text.contains("problem"), "{text}");
    let json = serde_json::to_value(&info).unwrap();
    assert_eq!(json["messages"], total);
    assert_eq!(json["topics"].as_array().unwrap().len(), 3);

    // The independent reader: Python mcap + mcap_ros2 decode every message from the
    // schema text alone.
    let py = python_read(&w.path).unwrap_or_else(|e| panic!("read_mcap.py rejects the file: {e}"));
    assert_eq!(py["profile"], "ros2");
    assert_eq!(py["messages"], total);
    assert_eq!(py["statistics_message_count"], total);
    assert_eq!(py["summary"], true);
    assert_eq!(
        py["log_time"],
        serde_json::json!([w.sent[0].log_time, w.sent.last().unwrap().log_time])
    );
    assert_eq!(py["log_time_epoch_ns"], true);
    assert_eq!(py["publish_time_epoch_ns"], true);
    assert_eq!(
        py["chunk_compression"],
        serde_json::json!({"zstd": table.len()})
    );
    assert_eq!(py["metadata"][META]["task"], "narma10");
    for (topic, ty) in TOPICS {
        let t = &py["topics"][topic];
        assert_eq!(t["schema_name"], ty.schema_name(), "{topic}");
        assert_eq!(t["schema_encoding"], "ros2msg", "{topic}");
        assert_eq!(t["message_encoding"], "cdr", "{topic}");
        let q = &t["offered_qos_profiles"];
        assert_eq!(q["present"], true, "{topic}");
        assert_eq!(q["ok"], true, "{topic}: {q}");
        if q["parsed"] == true {
            assert_eq!(
                q["profiles"][0]["reliability"], 1,
                "{topic}: RELIABLE as integer"
            );
            assert_eq!(
                q["profiles"][0]["history"], 1,
                "{topic}: KEEP_LAST as integer"
            );
        }
        match ty {
            MessageType::ReadoutStatus => {
                assert_eq!(t["count"], steps.div_ceil(10));
                assert!(t["first_step"].is_null());
            }
            _ => {
                assert_eq!(t["count"], steps, "{topic}");
                assert_eq!(t["first_step"], 0, "{topic}");
                assert_eq!(t["last_step"], steps - 1, "{topic}");
                assert_eq!(
                    t["steps_consecutive"], true,
                    "{topic}: {}",
                    t["first_break"]
                );
            }
        }
    }
    let m = NP * SLOTS;
    let arrays = &py["topics"]["/t/readout"]["arrays"];
    for f in ["m_x", "m_y", "m_z"] {
        assert_eq!(arrays[f], serde_json::json!([m, m]), "{f}: {arrays}");
    }
    assert_eq!(
        py["topics"]["/t/signal"]["arrays"]["values"],
        serde_json::json!([2, 2])
    );
}

fn round_trip_lz4_and_uncompressed() {
    let d = dir("lz4_none");
    for (c, name) in [
        (ChunkCompression::Lz4, "lz4"),
        (ChunkCompression::None, "none"),
    ] {
        let w = write_synthetic(&d.join(format!("{name}.mcap")), c, 300);
        let rec = Recording::open(&w.path).unwrap();
        let info = rec.info();
        assert_eq!(info.messages, w.sent.len() as u64, "{name}");
        assert_eq!(
            info.compression,
            BTreeMap::from([(name.to_string(), w.summary.chunks)]),
            "{name}"
        );
        assert!(info.chunks > 10, "{name}: {} chunks", info.chunks);
        assert_eq!(read_all(&rec), w.sent, "{name}: messages as written");
        let mut n = 0u64;
        rec.for_each(|m| {
            let got = m.message_type.unwrap().decode(m.data).unwrap();
            let k = match &got {
                AnyMessage::ReadoutStatus(st) => st.received,
                other => other.step().unwrap(),
            };
            assert_same(&m.channel.topic, &got, k);
            n += 1;
            Ok(())
        })
        .unwrap();
        assert_eq!(n, w.sent.len() as u64);
    }
}

fn writer_counts_chunks_as_it_goes() {
    let d = dir("chunk_count");
    let path = d.join("c.mcap");
    let mut rec = McapRecorder::create(
        &path,
        &RecordOptions {
            compression: ChunkCompression::Zstd,
            chunk_size: 2048,
        },
    )
    .unwrap();
    let a = rec
        .channel("/a", MessageType::Signal, OfferedQos::stream())
        .unwrap();
    assert_eq!(
        rec.channel("/a", MessageType::Signal, OfferedQos::stream())
            .unwrap(),
        a
    );
    assert!(
        rec.channel("/a", MessageType::ContactReadout, OfferedQos::stream())
            .is_err(),
        "a topic keeps its type"
    );
    for k in 0..500 {
        if k == 250 {
            rec.flush().unwrap();
            rec.write_metadata("mid", BTreeMap::new()).unwrap();
            rec.channel("/b", MessageType::ReadoutStatus, OfferedQos::status())
                .unwrap();
        }
        rec.write(a, T0 + k, T0 + k, &to_cdr(&signal(k)).unwrap())
            .unwrap();
    }
    assert_eq!(rec.messages(), 500);
    assert_eq!(rec.counts(), vec![("/a".into(), 500), ("/b".into(), 0)]);
    let before = rec.chunks();
    let s = rec.finish().unwrap();
    let table = chunk_table(&fs::read(&path).unwrap());
    assert_eq!(s.chunks, table.len() as u64);
    assert_eq!(
        before + 1,
        s.chunks,
        "chunks() counts the closed chunks exactly"
    );
    Recording::open(&path).unwrap();
}

fn bad_options_are_rejected() {
    let d = dir("bad_options");
    let e = McapRecorder::create(
        &d.join("x.mcap"),
        &RecordOptions {
            compression: ChunkCompression::Zstd,
            chunk_size: 10,
        },
    )
    .err()
    .expect("chunk_size 10 rejected")
    .to_string();
    assert_has(&e, &["chunk_size", "1024"]);
    assert!(ChunkCompression::parse("gzip").is_err());
    assert_eq!(
        ChunkCompression::parse("lz4").unwrap(),
        ChunkCompression::Lz4
    );
    let e = McapRecorder::create(&d.join("no/such/dir/x.mcap"), &RecordOptions::default())
        .err()
        .expect("unwritable path")
        .to_string();
    assert!(e.contains("no/such/dir"), "{e}");
}

fn flipped_bytes_inside_a_chunk() {
    let d = dir("flip_chunk");
    for (c, name) in [
        (ChunkCompression::Zstd, "zstd"),
        (ChunkCompression::None, "none"),
    ] {
        let w = write_synthetic(&d.join(format!("{name}.mcap")), c, 400);
        let buf = fs::read(&w.path).unwrap();
        let table = chunk_table(&buf);
        let k = table.len() / 2;
        let (start, end, lost) = table[k];
        let before: u64 = table[..k].iter().map(|c| c.2).sum();
        let after: u64 = table[k + 1..].iter().map(|c| c.2).sum();
        assert!(before > 0 && after > 0 && lost > 0);
        // The last bytes of a chunk record are its (compressed) records: for "none" a
        // float of the last message, which only the chunk CRC catches.
        let mut bad = buf.clone();
        bad[end as usize - 5] ^= 0x5a;
        bad[end as usize - 6] ^= 0x01;
        let p = d.join(format!("{name}-bad.mcap"));
        fs::write(&p, &bad).unwrap();
        let e = open_err(&p);
        assert_has(
            &e,
            &[
                &format!("damaged at byte {start}"),
                "chunk",
                &msgs(before + after),
                &format!("in {} complete chunks could be read", table.len() - 1),
                &format!("around the damaged bytes {start}..{}", table[k + 1].0),
                "recover",
            ],
        );
        // The error's fields are typed: the file and the damaged record's byte offset.
        match Recording::open(&p) {
            Err(swrc::Error::Recording(RecordingError::Damaged { path, offset, .. })) => {
                assert_eq!((path.as_path(), offset), (p.as_path(), start));
            }
            other => panic!("expected RecordingError::Damaged, got {:?}", other.err()),
        }
        let lenient = Recording::open_lenient(&p).unwrap();
        assert_eq!(lenient.scan.messages, before + after, "{name}");
        assert_eq!(lenient.scan.error.as_ref().unwrap().offset, start);
        assert!(lenient.info().problem.is_some());
        // What can be read is every chunk but the damaged one, as written; for_each says
        // where the damage is.
        let mut got = Vec::new();
        let e = lenient
            .for_each(|m| {
                got.push(m.data.to_vec());
                Ok(())
            })
            .unwrap_err()
            .to_string();
        assert!(e.contains("damaged at byte"), "{e}");
        let kept: Vec<Sent> = [
            &w.sent[..before as usize],
            &w.sent[(before + lost) as usize..],
        ]
        .concat();
        assert_eq!(got.len(), kept.len());
        assert!(got.iter().zip(&kept).all(|(a, b)| *a == b.data));

        let out = d.join(format!("{name}-recovered.mcap"));
        let r = recover(&p, &out, Overwrite::No).unwrap();
        assert_eq!(
            (r.messages, r.chunks, r.lossless),
            (before + after, table.len() as u64 - 1, false),
            "{name}"
        );
        assert_eq!(r.damaged.len(), 1, "{:?}", r.damaged);
        assert_eq!(
            (r.damaged[0].start, r.damaged[0].end, r.damaged[0].messages),
            (start, table[k + 1].0, Some(lost)),
            "{name}: the damaged chunk and its message indexes, up to the next chunk"
        );
        assert_eq!(r.lost_messages, Some(lost));
        assert_eq!(r.lost_bytes, table[k + 1].0 - start);
        let back = Recording::open(&out).unwrap();
        assert_eq!(read_all(&back), kept);
        assert_eq!(back.metadata(META), Some(&run_metadata()));

        if c == ChunkCompression::None {
            // The independent reader (chunk CRCs checked) refuses it too.
            let err = python_read(&p).expect_err("read_mcap.py reads a damaged chunk");
            assert!(err.contains("cannot read"), "{err}");
        }
    }
}

/// Damaged size fields of a chunk must give an error, not an allocation of their size.
fn damaged_chunk_sizes() {
    let d = dir("chunk_sizes");
    for (c, name) in [
        (ChunkCompression::Zstd, "zstd"),
        (ChunkCompression::Lz4, "lz4"),
        (ChunkCompression::None, "none"),
    ] {
        let w = write_synthetic(&d.join(format!("{name}.mcap")), c, 200);
        let buf = fs::read(&w.path).unwrap();
        let table = chunk_table(&buf);
        let k = table.len() / 3;
        let (start, _, _) = table[k];
        // Reading goes on after the damaged chunk: every other chunk's messages are read.
        let before: u64 = table.iter().map(|c| c.2).sum::<u64>() - table[k].2;
        let start = start as usize;
        // Chunk record: opcode 1, length 8, start time 8, end time 8, uncompressed size 8
        // (at +25), uncompressed CRC 4 (at +33), compression string, compressed size 8.
        let put = |b: &mut Vec<u8>, at: usize, v: &[u8]| b[at..at + v.len()].copy_from_slice(v);
        let size = u64::from_le_bytes(buf[start + 25..start + 33].try_into().unwrap());
        // (case, uncompressed size written into the header, a word of the error)
        let cases = [
            ("huge", 1u64 << 50, "chunk header says"),
            ("large", size << 12, "chunk"),
            ("one_more", size + 1, "damaged"),
            ("max", u64::MAX, "chunk header says"),
        ];
        for (case, value, word) in cases {
            let mut bad = buf.clone();
            put(&mut bad, start + 25, &value.to_le_bytes());
            let p = d.join(format!("{name}-{case}.mcap"));
            fs::write(&p, &bad).unwrap();
            let e = open_err(&p);
            assert_has(
                &e,
                &[&format!("damaged at byte {start}"), word, &msgs(before)],
            );
        }
        if c == ChunkCompression::None {
            // No chunk CRC (0: not computed) and the first record inside with a huge length.
            let mut bad = buf.clone();
            put(&mut bad, start + 33, &[0, 0, 0, 0]);
            let clen = u32::from_le_bytes(bad[start + 37..start + 41].try_into().unwrap()) as usize;
            let first = start + 41 + clen + 8;
            put(&mut bad, first + 1, &(1u64 << 44).to_le_bytes());
            let p = d.join("none-inner.mcap");
            fs::write(&p, &bad).unwrap();
            let e = open_err(&p);
            assert_has(
                &e,
                &[
                    &format!("damaged at byte {start}"),
                    "chunk is damaged",
                    &msgs(before),
                ],
            );
        }
    }
}

fn summary_that_disagrees_with_the_data() {
    let d = dir("summary_disagrees");
    let p = d.join("stats.mcap");
    raw_signals(
        &p,
        mcap::WriteOptions::new()
            .profile("ros2")
            .chunk_size(Some(2048))
            .calculate_summary_section_crc(false),
        100,
    );
    let mut buf = fs::read(&p).unwrap();
    // Walk the summary records to the Statistics record (opcode 0x0b); its first field is
    // the message count.
    let mut at = summary_start(&buf);
    while buf[at] != 0x0b {
        at += 9 + u64::from_le_bytes(buf[at + 1..at + 9].try_into().unwrap()) as usize;
    }
    buf[at + 9..at + 17].copy_from_slice(&101u64.to_le_bytes());
    fs::write(&p, &buf).unwrap();
    let e = open_err(&p);
    assert_has(
        &e,
        &["statistics count 101 messages", "holds 100", &msgs(100)],
    );
}

fn truncated_headers() {
    let d = dir("truncated_header");
    let w = write_synthetic(&d.join("good.mcap"), ChunkCompression::Zstd, 10);
    let buf = fs::read(&w.path).unwrap();
    let header_len = 9 + u64::from_le_bytes(buf[9..17].try_into().unwrap()) as usize;
    let cases: Vec<(&str, Vec<u8>, Vec<&str>)> = vec![
        (
            "empty",
            vec![],
            vec!["0 bytes", "not an MCAP file", "nothing could be read"],
        ),
        (
            "five",
            buf[..5].to_vec(),
            vec![
                "5 bytes",
                "magic",
                "not an MCAP file",
                "nothing could be read",
            ],
        ),
        (
            "magic",
            buf[..8].to_vec(),
            vec!["header record cannot be read", "nothing could be read"],
        ),
        (
            "half_header",
            buf[..8 + header_len / 2].to_vec(),
            vec![
                "header record cannot be read",
                "runs past the end of the file",
                "nothing could be read",
            ],
        ),
        (
            "header_record_head",
            buf[..8 + 5].to_vec(),
            vec![
                "header record cannot be read",
                "record header",
                "nothing could be read",
            ],
        ),
        (
            "not_mcap",
            b"# a text file, not a recording\n".to_vec(),
            vec!["MCAP magic", "not an MCAP file"],
        ),
        (
            "no_header_record",
            [&buf[..8], &buf[8 + header_len..]].concat(),
            vec!["first record", "not the header", "nothing could be read"],
        ),
    ];
    for (name, bytes, words) in cases {
        let p = d.join(format!("{name}.mcap"));
        fs::write(&p, &bytes).unwrap();
        let e = open_err(&p);
        assert_has(&e, &words);
        assert!(e.contains(&p.display().to_string()), "{e}: names the file");
        assert!(Recording::open_lenient(&p).is_err(), "{name}");
        assert!(
            recover(&p, &d.join(format!("{name}-out.mcap")), Overwrite::Yes).is_err(),
            "{name}"
        );
        assert!(python_read(&p).is_err(), "{name}: read_mcap.py exits 1");
    }
    let e = open_err(&d.join("missing.mcap"));
    assert!(e.contains("missing.mcap"), "{e}");
}

/// Writes `steps` signals with the raw mcap writer and `opts`.
fn raw_signals(path: &Path, opts: mcap::WriteOptions, steps: u64) -> Vec<Vec<u8>> {
    let mut w = opts
        .create(std::io::BufWriter::new(fs::File::create(path).unwrap()))
        .unwrap();
    let ty = MessageType::Signal;
    let sid = w
        .add_schema(&ty.schema_name(), "ros2msg", ty.schema_text().as_bytes())
        .unwrap();
    let md = BTreeMap::from([(
        "offered_qos_profiles".to_string(),
        OfferedQos::stream().yaml(),
    )]);
    let ch = w.add_channel(sid, "/raw/signal", "cdr", &md).unwrap();
    let mut sent = Vec::new();
    for k in 0..steps {
        let data = to_cdr(&signal(k)).unwrap();
        w.write_to_known_channel(
            &MessageHeader {
                channel_id: ch,
                sequence: k as u32,
                log_time: T0 + k,
                publish_time: T0 + k,
            },
            &data,
        )
        .unwrap();
        sent.push(data);
    }
    w.finish().unwrap();
    sent
}

fn lenient_payloads(rec: &Recording) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    rec.for_each(|m| {
        m.message_type.unwrap().decode(m.data).unwrap();
        out.push(m.data.to_vec());
        Ok(())
    })
    .unwrap();
    out
}

fn missing_summary() {
    let d = dir("missing_summary");
    // (1) A file written without summary records or summary offsets.
    let p = d.join("nosummary.mcap");
    let sent = raw_signals(
        &p,
        mcap::WriteOptions::new()
            .profile("ros2")
            .chunk_size(Some(2048))
            .emit_summary_records(false)
            .emit_summary_offsets(false),
        300,
    );
    let e = open_err(&p);
    assert_has(&e, &["no summary", &msgs(300), "recover"]);
    let rec = Recording::open_lenient(&p).unwrap();
    assert!(
        matches!(rec.summary, SummaryState::Missing(_)),
        "{:?}",
        rec.summary
    );
    assert!(rec.scan.error.is_none() && rec.scan.data_end);
    assert_eq!(rec.scan.messages, 300);
    assert_eq!(lenient_payloads(&rec), sent);
    assert!(rec.info().summary.starts_with("missing"));
    let out = d.join("nosummary-recovered.mcap");
    let r = recover(&p, &out, Overwrite::Yes).unwrap();
    assert_eq!((r.messages, r.lost_bytes), (300, 0));
    assert!(r.lossless && r.damaged.is_empty());
    let back = Recording::open(&out).unwrap();
    assert_eq!(lenient_payloads(&back), sent);

    // (2) A complete file cut right after its DataEnd record.
    let w = write_synthetic(&d.join("full.mcap"), ChunkCompression::Zstd, 200);
    let buf = fs::read(&w.path).unwrap();
    let s = summary_start(&buf);
    assert_eq!(buf[s - 13], 0x0f, "DataEnd just before the summary");
    let p = d.join("cut_after_data_end.mcap");
    fs::write(&p, &buf[..s]).unwrap();
    let e = open_err(&p);
    assert_has(
        &e,
        &[
            "no summary",
            "does not end with a footer",
            &msgs(w.sent.len()),
        ],
    );
    let rec = Recording::open_lenient(&p).unwrap();
    assert!(rec.scan.error.is_none() && rec.scan.data_end);
    assert_eq!(read_all(&rec), w.sent);
    // (3) Cut just before DataEnd: every chunk is there, the end record is not.
    let p = d.join("cut_before_data_end.mcap");
    fs::write(&p, &buf[..s - 13]).unwrap();
    let e = open_err(&p);
    assert_has(&e, &["no summary", &msgs(w.sent.len())]);
    let rec = Recording::open_lenient(&p).unwrap();
    assert!(!rec.scan.data_end);
    assert_eq!(read_all(&rec), w.sent);
}

/// A file with one Signal channel whose schema / encodings are given.
fn foreign(path: &Path, profile: &str, schema_name: &str, schema_text: &str, encoding: &str) {
    let mut w = mcap::WriteOptions::new()
        .profile(profile)
        .create(std::io::BufWriter::new(fs::File::create(path).unwrap()))
        .unwrap();
    let sid = w
        .add_schema(schema_name, "ros2msg", schema_text.as_bytes())
        .unwrap();
    let ch = w
        .add_channel(sid, "/x/signal", encoding, &BTreeMap::new())
        .unwrap();
    for k in 0..20u64 {
        w.write_to_known_channel(
            &MessageHeader {
                channel_id: ch,
                sequence: k as u32,
                log_time: T0 + k,
                publish_time: T0 + k,
            },
            &to_cdr(&signal(k)).unwrap(),
        )
        .unwrap();
    }
    w.finish().unwrap();
}

fn schemas_that_do_not_match() {
    let d = dir("schemas");
    let good = MessageType::Signal.schema_text();
    let signal_name = MessageType::Signal.schema_name();
    let wrong = good.replace("uint64 step", "uint32 step");
    assert_ne!(wrong, good);
    // (file, profile, schema name, schema text, message encoding, words of the error)
    type Case<'a> = (&'a str, &'a str, String, String, &'a str, Vec<&'a str>);
    let cases: Vec<Case> = vec![
        (
            "wrong_field",
            "ros2",
            signal_name.clone(),
            wrong,
            "cdr",
            vec!["/x/signal", "does not match", "uint32 step", "uint64 step"],
        ),
        (
            "unknown_type",
            "ros2",
            "spinwave_msgs/msg/Nope".into(),
            good.clone(),
            "cdr",
            vec![
                "/x/signal",
                "spinwave_msgs/msg/Nope",
                "not a spinwave_msgs type",
            ],
        ),
        (
            "foreign_package",
            "ros2",
            "std_msgs/msg/String".into(),
            "string data\n".into(),
            "cdr",
            vec!["std_msgs/msg/String", "not a spinwave_msgs type"],
        ),
        (
            "json_encoding",
            "ros2",
            signal_name.clone(),
            good.clone(),
            "json",
            vec!["/x/signal", "message encoding 'json'", "expected cdr"],
        ),
        (
            "other_profile",
            "",
            signal_name.clone(),
            good.clone(),
            "cdr",
            vec!["profile ''", "expected ros2"],
        ),
    ];
    for (name, profile, schema, text, enc, words) in cases {
        let p = d.join(format!("{name}.mcap"));
        foreign(&p, profile, &schema, &text, enc);
        let e = open_err(&p);
        assert_has(&e, &words);
        assert!(
            e.contains(&msgs(20)),
            "{name}: says what could be read: {e}"
        );
        let rec = Recording::open_lenient(&p).unwrap();
        assert_eq!(rec.scan.messages, 20, "{name}");
        let info = rec.info();
        assert!(info.problem.is_some(), "{name}");
        if profile == "ros2" {
            assert!(!info.topics[0].schema_ok, "{name}");
            assert!(
                info.to_string().contains("schema not this build's"),
                "{name}"
            );
        }
    }
}

fn flipped_bytes_in_the_summary_and_footer() {
    let d = dir("flip_summary");
    let w = write_synthetic(&d.join("good.mcap"), ChunkCompression::Zstd, 200);
    let n = w.sent.len();
    let buf = fs::read(&w.path).unwrap();
    let s = summary_start(&buf);
    let f = buf.len() - 8 - 29;
    let cases: Vec<(&str, usize, Vec<&str>)> = vec![
        (
            "summary_middle",
            s + (f - s) / 2,
            vec!["summary section CRC"],
        ),
        ("summary_first", s, vec!["summary section CRC"]),
        ("footer_summary_start", f + 9, vec!["summary"]),
        ("footer_crc", f + 25, vec!["summary section CRC"]),
        ("footer_opcode", f, vec!["footer"]),
        ("end_magic", buf.len() - 3, vec!["no summary", "footer"]),
        ("data_end_crc", s - 2, vec!["data section CRC"]),
        ("header_profile", 8 + 9 + 4, vec!["data section CRC"]),
    ];
    for (name, at, words) in cases {
        let mut bad = buf.clone();
        bad[at] ^= 0x10;
        let p = d.join(format!("{name}.mcap"));
        fs::write(&p, &bad).unwrap();
        let e = open_err(&p);
        assert_has(&e, &words);
        assert!(
            e.contains(&msgs(n)),
            "{name}: says all {n} messages could be read: {e}"
        );
        let rec = Recording::open_lenient(&p).unwrap();
        assert_eq!(rec.scan.messages, n as u64, "{name}");
        // recover writes a complete file with every message (checked per chunk CRC).
        let out = d.join(format!("{name}-recovered.mcap"));
        let r = recover(&p, &out, Overwrite::Yes).unwrap();
        assert_eq!(r.messages, n as u64, "{name}");
        let back = Recording::open_lenient(&out).unwrap();
        back.check().unwrap_or_else(|e| {
            assert!(name == "header_profile", "{name}: recovered file: {e}");
        });
        assert_eq!(read_all(&back), w.sent, "{name}");
    }
}

fn file_cut_at_many_offsets() {
    let d = dir("cuts");
    let w = write_synthetic(&d.join("good.mcap"), ChunkCompression::Zstd, 600);
    let buf = fs::read(&w.path).unwrap();
    let table = chunk_table(&buf);
    let len = buf.len() as u64;
    let mut cuts: Vec<u64> = (0..50).map(|i| len * i / 50).collect();
    // Right at, just before and just after some chunk ends, and near the end of the file.
    for &(_, end, _) in table.iter().step_by(7) {
        cuts.extend([end - 1, end, end + 1]);
    }
    cuts.extend([len - 1, len - 8, len - 37, 9, 8, 7]);
    cuts.sort_unstable();
    cuts.dedup();
    let mut last = 0u64;
    let mut checked_python = false;
    for cut in cuts {
        let p = d.join("cut.mcap");
        fs::write(&p, &buf[..cut as usize]).unwrap();
        let want = complete_before(&table, cut);
        let e = open_err(&p);
        let lenient = match Recording::open_lenient(&p) {
            Ok(r) => r,
            Err(e2) => {
                assert_eq!(want, 0, "cut {cut}: {e2}");
                assert!(e.contains("nothing could be read"), "cut {cut}: {e}");
                assert!(recover(&p, &d.join("cut-out.mcap"), Overwrite::Yes).is_err());
                continue;
            }
        };
        assert_eq!(
            lenient.scan.messages, want,
            "cut {cut}: messages of complete chunks"
        );
        assert!(
            lenient.scan.messages >= last,
            "cut {cut}: fewer messages than a shorter cut"
        );
        last = lenient.scan.messages;
        assert!(e.contains(&msgs(want)), "cut {cut}: {e}");
        assert!(lenient.scan.good_bytes <= cut);
        let out = d.join("cut-out.mcap");
        if want == 0 && !lenient.scan.damaged.is_empty() {
            // Nothing usable: an error, not an empty file.
            let e = recover(&p, &out, Overwrite::Yes).unwrap_err().to_string();
            assert!(e.contains("nothing could be recovered"), "cut {cut}: {e}");
            continue;
        }
        let r = recover(&p, &out, Overwrite::Yes).unwrap();
        assert_eq!(r.messages, want, "cut {cut}");
        let lost = if lenient.scan.data_end {
            0
        } else {
            cut - lenient.scan.good_bytes
        };
        assert_eq!(r.lost_bytes, lost, "cut {cut}");
        let back = Recording::open(&out)
            .unwrap_or_else(|e| panic!("cut {cut}: the recovered file does not open: {e}"));
        assert_eq!(back.scan.messages, want);
        assert_eq!(
            read_all(&back),
            w.sent[..want as usize].to_vec(),
            "cut {cut}"
        );
        if want > 0 {
            // The metadata record comes before the first message.
            assert_eq!(back.metadata(META), Some(&run_metadata()), "cut {cut}");
        }
        if !checked_python && want > 500 {
            checked_python = true;
            let err = python_read(&p).expect_err("read_mcap.py reads a cut file");
            assert!(err.contains("cannot read"), "{err}");
            let py = python_read(&out).unwrap();
            assert_eq!(py["messages"], want);
            assert_eq!(py["statistics_message_count"], want);
            assert!(
                py["topics"]["/t/signal"]["steps_consecutive"] == true,
                "{}",
                py["topics"]["/t/signal"]
            );
        }
    }
    assert!(checked_python);
    assert_eq!(last, complete_before(&table, len - 1));
}

fn random_byte_flips_never_panic() {
    let d = dir("fuzz");
    // SWRC_FUZZ_SCALE=N runs N times the trials (a longer local hunt).
    let scale: usize = std::env::var("SWRC_FUZZ_SCALE")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1);
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed_f11e);
    for (c, name, trials) in [
        (ChunkCompression::Zstd, "zstd", 200),
        (ChunkCompression::Lz4, "lz4", 100),
        (ChunkCompression::None, "none", 100),
    ] {
        let w = write_synthetic_with(&d.join(format!("{name}.mcap")), c, 2048, 120);
        let buf = fs::read(&w.path).unwrap();
        let p = d.join(format!("{name}-flipped.mcap"));
        let out = d.join(format!("{name}-flipped-out.mcap"));
        let (mut lenient_ok, mut recovered) = (0, 0);
        let trials = trials * scale;
        for trial in 0..trials {
            let mut bad = buf.clone();
            let flips = rng.random_range(1..=4usize);
            let mut at: Vec<usize> = (0..flips).map(|_| rng.random_range(0..bad.len())).collect();
            at.sort_unstable();
            at.dedup();
            for &i in &at {
                bad[i] ^= rng.random_range(1..=255u8);
            }
            fs::write(&p, &bad).unwrap();
            // Every byte of a file is under a CRC, a fixed field or the magic: a change is seen.
            if let Ok(r) = Recording::open(&p) {
                panic!(
                    "{name} trial {trial}: bytes {at:?} changed, yet it opens: {}",
                    r.info()
                );
            }
            if let Ok(rec) = Recording::open_lenient(&p) {
                lenient_ok += 1;
                let _ = rec.info().to_string();
                assert!(rec.scan.messages <= w.sent.len() as u64);
                // What the scan hands out comes from CRC-checked chunks: it decodes.
                let _ = rec.for_each(|m| {
                    if let Some(ty) = m.message_type
                        && rec.channel_type(m.channel).is_ok()
                    {
                        ty.decode(m.data).unwrap_or_else(|e| {
                            panic!(
                                "{name} trial {trial}: bytes {at:?}: a delivered message fails: {e}"
                            )
                        });
                    }
                    Ok(())
                });
            }
            if let Ok(r) = recover(&p, &out, Overwrite::Yes) {
                recovered += 1;
                let back = Recording::open_lenient(&out).unwrap();
                assert!(
                    back.scan.error.is_none(),
                    "{name} trial {trial}: {:?}",
                    back.scan.error
                );
                assert!(matches!(back.summary, SummaryState::Present(_)));
                assert_eq!(back.scan.messages, r.messages, "{name} trial {trial}");
            }
        }
        assert!(
            lenient_ok > trials / 2 && recovered > trials / 2,
            "{name}: {lenient_ok} {recovered}"
        );
    }
}

fn copy_of_an_open_file_recovers_up_to_the_last_flush() {
    let d = dir("sigkill");
    for (chunk_size, name) in [(1 << 20, "large_chunks"), (2048, "small_chunks")] {
        let path = d.join(format!("{name}.mcap"));
        let mut rec = McapRecorder::create(
            &path,
            &RecordOptions {
                compression: ChunkCompression::Zstd,
                chunk_size,
            },
        )
        .unwrap();
        let ch = rec
            .channel(
                "/k/readout",
                MessageType::ContactReadout,
                OfferedQos::stream(),
            )
            .unwrap();
        rec.write_metadata(META, run_metadata()).unwrap();
        let mut sent = Vec::new();
        let mut flushed = 0usize;
        for k in 0..1000u64 {
            let data = to_cdr(&readout(k)).unwrap();
            rec.write(ch, T0 + k * 1000, T0 + k * 1000, &data).unwrap();
            sent.push(data);
            if k % 128 == 127 {
                rec.flush().unwrap();
                flushed = sent.len();
            }
        }
        // The writer is still open (as if killed now): copy what is on disk.
        let copy = d.join(format!("{name}-copy.mcap"));
        fs::copy(&path, &copy).unwrap();
        let e = open_err(&copy);
        assert!(e.contains("recover"), "{e}");
        let out = d.join(format!("{name}-recovered.mcap"));
        let r = recover(&copy, &out, Overwrite::Yes).unwrap();
        assert!(
            r.messages as usize >= flushed,
            "{name}: {} recovered, {flushed} flushed",
            r.messages
        );
        if chunk_size == 1 << 20 {
            // Nothing is pushed to the OS between flushes: exactly the flushed messages.
            assert_eq!(r.messages as usize, flushed, "{name}");
        }
        let back = Recording::open(&out).unwrap();
        assert_eq!(back.metadata(META), Some(&run_metadata()));
        assert_eq!(
            lenient_payloads(&back),
            sent[..r.messages as usize].to_vec(),
            "{name}: the recovered messages are the first ones written"
        );
        let s = rec.finish().unwrap();
        assert_eq!(s.messages, 1000);
        assert_eq!(Recording::open(&path).unwrap().scan.messages, 1000);
    }
}

fn independent_reader_reports_step_breaks() {
    let d = dir("step_breaks");
    let path = d.join("gaps.mcap");
    let mut rec = McapRecorder::create(&path, &RecordOptions::default()).unwrap();
    let ch = rec
        .channel("/g/signal", MessageType::Signal, OfferedQos::stream())
        .unwrap();
    for k in [0u64, 1, 2, 5, 6, 6] {
        rec.write(ch, T0 + k, T0 + k, &to_cdr(&signal(k)).unwrap())
            .unwrap();
    }
    rec.finish().unwrap();
    let py = python_read(&path).unwrap();
    let t = &py["topics"]["/g/signal"];
    assert_eq!(t["count"], 6);
    assert_eq!(
        (t["first_step"].clone(), t["last_step"].clone()),
        (0.into(), 6.into())
    );
    assert_eq!(t["steps_consecutive"], false);
    assert_eq!(
        t["first_break"],
        serde_json::json!({"after": 2, "got": 5, "message": 4})
    );
    assert_eq!(py["chunk_compression"], serde_json::json!({"zstd": 1}));
}

/// `swrc info` and `swrc recover` (src/main.rs).
mod cli {
    use super::*;

    pub(super) fn swrc(args: &[&str]) -> (i32, String, String) {
        let out = Command::new(env!("CARGO_BIN_EXE_swrc"))
            .args(args)
            .output()
            .unwrap();
        (
            out.status.code().unwrap_or(-1),
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    }

    pub(super) fn last_json(stdout: &str) -> serde_json::Value {
        let line = stdout.lines().last().unwrap_or("");
        serde_json::from_str(line)
            .unwrap_or_else(|e| panic!("last line is not JSON: {e}\n{stdout}"))
    }

    pub(super) fn info_and_recover() {
        let d = dir("cli");
        let w = write_synthetic(&d.join("good.mcap"), ChunkCompression::Zstd, 300);
        let n = w.sent.len();
        let good = w.path.to_str().unwrap();

        let (code, out, err) = swrc(&["info", good]);
        assert_eq!(code, 0, "{err}");
        assert_has(
            &out,
            &[
                "profile:     ros2",
                &format!("messages:    {n}"),
                "/t/readout",
                "spinwave_msgs/msg/ContactReadout",
                "zstd",
            ],
        );
        let (code, out, err) = swrc(&["info", good, "--json"]);
        assert_eq!(code, 0, "{err}");
        let j = last_json(&out);
        assert_eq!(j["messages"], n);
        assert_eq!(j["profile"], "ros2");
        assert!(j["problem"].is_null());
        assert_eq!(j["topics"].as_array().unwrap().len(), 3);

        // A file cut short: what could be read on stdout, the error on stderr, exit 1.
        let buf = fs::read(&w.path).unwrap();
        let table = chunk_table(&buf);
        let cut = (table[table.len() / 2].1 + 20) as usize;
        let want = complete_before(&table, cut as u64);
        let cut_path = d.join("cut.mcap");
        fs::write(&cut_path, &buf[..cut]).unwrap();
        let cut_s = cut_path.to_str().unwrap();
        let (code, out, err) = swrc(&["info", cut_s, "--json"]);
        assert_eq!(code, 1, "{out}\n{err}");
        assert!(err.starts_with("error: "), "{err}");
        assert_has(&err, &["damaged at byte", &msgs(want)]);
        assert!(out.contains(&format!("messages:    {want}")), "{out}");
        let j = last_json(&out);
        assert_eq!(j["messages"], want);
        assert!(j["problem"].is_string());

        let rec_path = d.join("recovered.mcap");
        let rec_s = rec_path.to_str().unwrap();
        let (code, out, err) = swrc(&["recover", cut_s, rec_s, "--json"]);
        assert_eq!(
            code, 3,
            "a lossy recovery has its own exit status: {out}\n{err}"
        );
        assert!(out.contains(&format!("recovered {want} messages")), "{out}");
        assert!(
            out.contains(&format!("..{cut} (")),
            "the lost range ends at the cut: {out}"
        );
        let j = last_json(&out);
        assert_eq!(j["messages"], want);
        assert_eq!(j["lossless"], false);
        assert_eq!(j["damaged"][0]["end"], cut);
        // A complete file recovers losslessly: exit 0.
        let (code, out, err) = swrc(&["recover", good, d.join("copy.mcap").to_str().unwrap()]);
        assert_eq!(code, 0, "{out}\n{err}");
        assert!(out.contains("nothing was lost"), "{out}");
        let (code, out, err) = swrc(&["info", rec_s]);
        assert_eq!(code, 0, "{err}");
        assert!(out.contains(&format!("messages:    {want}")), "{out}");

        // Not a recording at all, and no file.
        let junk = d.join("junk.mcap");
        fs::write(&junk, b"MCAP").unwrap();
        let (code, _, err) = swrc(&["info", junk.to_str().unwrap()]);
        assert_eq!(code, 1);
        assert_has(&err, &["error: ", "not an MCAP file"]);
        let (code, _, err) = swrc(&[
            "recover",
            junk.to_str().unwrap(),
            d.join("junk-out.mcap").to_str().unwrap(),
        ]);
        assert_eq!(code, 1);
        assert!(err.contains("not an MCAP file"), "{err}");
        assert!(
            !d.join("junk-out.mcap").exists(),
            "no output for an unreadable input"
        );
        let (code, _, err) = swrc(&["info", d.join("none.mcap").to_str().unwrap()]);
        assert_eq!(code, 1);
        assert!(err.contains("none.mcap"), "{err}");
    }
}

/// `mcap_chunks.py FILE`: every chunk of the data section with its messages per topic,
/// read by the Python `mcap` reader alone.
fn python_chunks(path: &Path) -> Vec<(u64, BTreeMap<String, u64>, bool)> {
    let py = python();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/mcap_chunks.py");
    let out = Command::new(&py)
        .arg(&script)
        .arg(path)
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .output()
        .unwrap_or_else(|e| panic!("cannot run `{py} {}`: {e}", script.display()));
    assert!(
        out.status.success(),
        "mcap_chunks.py failed (pip install mcap mcap-ros2-support):\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    j["chunks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            let topics = c["topics"]
                .as_object()
                .unwrap()
                .iter()
                .map(|(t, n)| (t.clone(), n.as_u64().unwrap()))
                .collect();
            (c["offset"].as_u64().unwrap(), topics, c["error"].is_null())
        })
        .collect()
}

/// Per-topic message counts of `read_mcap.py`'s report.
fn python_topic_counts(path: &Path) -> BTreeMap<String, u64> {
    let py = python_read(path).unwrap_or_else(|e| panic!("read_mcap.py: {e}"));
    py["topics"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(t, v)| (t.clone(), v["count"].as_u64().unwrap()))
        .collect()
}

/// One bit flipped in the middle chunk of six (in its compressed payload, or in its length
/// field): recover copies every other chunk, says which bytes and how many messages were
/// lost, and exits with the lossy status; the counts are checked against the Python reader.
fn recover_resynchronises_after_a_damaged_middle_chunk() {
    let d = dir("resync");
    let w = write_synthetic_with(&d.join("good.mcap"), ChunkCompression::Zstd, 16384, 200);
    let buf = fs::read(&w.path).unwrap();
    let table = chunk_table(&buf);
    // The schemas and channels in a chunk of their own, then six chunks of messages: the
    // damage hits the third of those.
    assert_eq!(table.len(), 7, "{table:?}");
    assert_eq!(table[0].2, 0, "{table:?}");
    let k = 3;
    let (start, end, _) = table[k];
    // Per chunk and topic, from Python on the intact file.
    let chunks = python_chunks(&w.path);
    assert_eq!(
        chunks.iter().map(|c| c.0).collect::<Vec<_>>(),
        table.iter().map(|c| c.0).collect::<Vec<_>>()
    );
    let mut want: BTreeMap<String, u64> = BTreeMap::new();
    for (i, (_, topics, ok)) in chunks.iter().enumerate() {
        assert!(ok);
        if i != k {
            for (t, n) in topics {
                *want.entry(t.clone()).or_default() += n;
            }
        }
    }
    let lost: u64 = chunks[k].1.values().sum();
    assert_eq!(lost, table[k].2);
    assert!(want.values().all(|&n| n > 0) && want.len() == 3, "{want:?}");
    for (case, at, bit, count_known) in [
        // A bit of the compressed records: the chunk's CRC (or zstd) fails.
        ("payload", (start + end) / 2, 0x08u8, true),
        // The top byte of the chunk's length: the record seems to run past the file's end,
        // so the next chunk is found by scanning.
        ("length", start + 8, 0x40, false),
    ] {
        let mut bad = buf.clone();
        bad[at as usize] ^= bit;
        let p = d.join(format!("{case}.mcap"));
        fs::write(&p, &bad).unwrap();
        if case == "payload" {
            // Python sees the same damage: that chunk alone fails.
            let py = python_chunks(&p);
            let failed: Vec<u64> = py.iter().filter(|c| !c.2).map(|c| c.0).collect();
            assert_eq!(failed, vec![start], "{case}");
        }
        let out = d.join(format!("{case}-recovered.mcap"));
        let (code, stdout, stderr) = cli::swrc(&[
            "recover",
            p.to_str().unwrap(),
            out.to_str().unwrap(),
            "--json",
        ]);
        assert_eq!(code, 3, "{case}: lossy exit status\n{stdout}\n{stderr}");
        let j = cli::last_json(&stdout);
        assert_eq!(j["lossless"], false);
        assert_eq!(j["damaged"][0]["start"], start, "{case}: {j}");
        assert_eq!(j["damaged"][0]["end"], table[k + 1].0, "{case}: {j}");
        assert_eq!(j["damaged"].as_array().unwrap().len(), 1, "{case}: {j}");
        assert_eq!(
            j["damaged"][0]["messages"].as_u64(),
            count_known.then_some(lost),
            "{case}: {j}"
        );
        // Where the range does not say, the summary's statistics do.
        assert_eq!(j["lost_messages"], lost, "{case}: {j}");
        assert_eq!(j["messages"], w.sent.len() as u64 - lost, "{case}: {j}");
        assert_has(
            &stdout,
            &[
                &format!("lost bytes {start}..{}", table[k + 1].0),
                &format!("{lost} messages"),
            ],
        );
        // Every other chunk's messages, per topic, counted by the Python reader.
        assert_eq!(python_topic_counts(&out), want, "{case}");
        let back = Recording::open(&out).unwrap();
        let kept: Vec<Sent> = w
            .sent
            .iter()
            .enumerate()
            .filter(|(i, _)| {
                let before: u64 = table[..k].iter().map(|c| c.2).sum();
                (*i as u64) < before || (*i as u64) >= before + lost
            })
            .map(|(_, s)| s.clone())
            .collect();
        assert_eq!(read_all(&back), kept, "{case}: the kept messages, in order");
    }
}

/// The writer creates its file exclusively and locks it; recover never writes its input
/// or an existing file unasked.
fn output_files_are_never_replaced() {
    let d = dir("never_replace");
    let opts = RecordOptions::default();
    let w = write_synthetic(&d.join("done.mcap"), ChunkCompression::Zstd, 50);
    let done = fs::read(&w.path).unwrap();
    let e = McapRecorder::create(&w.path, &opts)
        .err()
        .expect("an existing file is refused")
        .to_string();
    assert_has(&e, &["done.mcap", "does not exist yet", "--overwrite"]);
    assert_eq!(
        fs::read(&w.path).unwrap(),
        done,
        "the refused file is untouched"
    );

    // Two writers on one file: the second is refused even with overwrite, and the first
    // writes a complete file.
    let p = d.join("live.mcap");
    let mut first = McapRecorder::create(&p, &opts).unwrap();
    let ch = first
        .channel("/l/signal", MessageType::Signal, OfferedQos::stream())
        .unwrap();
    for k in 0..100u64 {
        first
            .write(ch, T0 + k, T0 + k, &to_cdr(&signal(k)).unwrap())
            .unwrap();
        if k == 50 {
            first.flush().unwrap();
            for ow in [Overwrite::Yes, Overwrite::No] {
                let e = McapRecorder::create_with(&p, &opts, ow)
                    .err()
                    .expect("a second writer is refused")
                    .to_string();
                assert!(e.contains("live.mcap"), "{e}");
            }
            let e = McapRecorder::create_with(&p, &opts, Overwrite::Yes)
                .err()
                .unwrap()
                .to_string();
            assert!(e.contains("another process is writing"), "{e}");
            let e = recover(&w.path, &p, Overwrite::Yes)
                .unwrap_err()
                .to_string();
            assert!(e.contains("another process is writing"), "{e}");
        }
    }
    assert_eq!(first.finish().unwrap().messages, 100);
    assert_eq!(Recording::open(&p).unwrap().scan.messages, 100);
    assert_eq!(python_read(&p).unwrap()["messages"], 100);
    // Closed, the lock is gone: overwrite is allowed now.
    McapRecorder::create_with(&p, &opts, Overwrite::Yes)
        .unwrap()
        .finish()
        .unwrap();
    assert_eq!(Recording::open(&p).unwrap().scan.messages, 0);

    // recover: never its input (directly, through a hard link or a symbolic link), and an
    // existing output only with overwrite.
    let hard = d.join("hard.mcap");
    fs::hard_link(&w.path, &hard).unwrap();
    let soft = d.join("soft.mcap");
    std::os::unix::fs::symlink(&w.path, &soft).unwrap();
    for out in [&w.path, &hard, &soft] {
        let e = recover(&w.path, out, Overwrite::Yes)
            .unwrap_err()
            .to_string();
        assert_has(&e, &["output", "same file", "done.mcap"]);
    }
    let (code, _, err) = cli::swrc(&[
        "recover",
        w.path.to_str().unwrap(),
        hard.to_str().unwrap(),
        "--overwrite",
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("same file"), "{err}");
    assert_eq!(fs::read(&w.path).unwrap(), done, "the input is untouched");
    let other = d.join("other.mcap");
    fs::write(&other, b"keep me").unwrap();
    let e = recover(&w.path, &other, Overwrite::No)
        .unwrap_err()
        .to_string();
    assert_has(&e, &["other.mcap", "--overwrite"]);
    assert_eq!(fs::read(&other).unwrap(), b"keep me");
    let (code, _, err) = cli::swrc(&["recover", w.path.to_str().unwrap(), other.to_str().unwrap()]);
    assert_eq!(code, 1, "{err}");
    assert_eq!(fs::read(&other).unwrap(), b"keep me");
    let r = recover(&w.path, &other, Overwrite::Yes).unwrap();
    assert!(r.lossless);
    assert_eq!(read_all(&Recording::open(&other).unwrap()), w.sent);
}

/// A write that fails for lack of space says so, with the path and the bytes written.
fn a_full_disk_is_reported_as_one() {
    // Linux's /dev/full fails every write with ENOSPC.
    let full = Path::new("/dev/full");
    let mut w = McapRecorder::create_with(full, &RecordOptions::default(), Overwrite::Yes).unwrap();
    // The first write that reaches the device fails (which one depends on buffering).
    let e = (|| -> swrc::Result<()> {
        let ch = w.channel("/f/signal", MessageType::Signal, OfferedQos::stream())?;
        w.write(ch, T0, T0, &to_cdr(&signal(0)).unwrap())?;
        w.flush()
    })()
    .unwrap_err()
    .to_string();
    assert_has(&e, &["disk full", "/dev/full", "bytes were written"]);
}

fn main() {
    common::run(vec![
        common::trial_with("cli::info_and_recover", &[], cli::info_and_recover),
        trial!(round_trip_zstd_with_independent_reader, MCAP_READER),
        trial!(round_trip_lz4_and_uncompressed),
        trial!(writer_counts_chunks_as_it_goes),
        trial!(bad_options_are_rejected),
        trial!(flipped_bytes_inside_a_chunk, MCAP_READER),
        trial!(damaged_chunk_sizes),
        trial!(summary_that_disagrees_with_the_data),
        trial!(truncated_headers, MCAP_READER),
        trial!(missing_summary),
        trial!(schemas_that_do_not_match),
        trial!(flipped_bytes_in_the_summary_and_footer),
        trial!(file_cut_at_many_offsets, MCAP_READER),
        trial!(random_byte_flips_never_panic),
        trial!(copy_of_an_open_file_recovers_up_to_the_last_flush),
        trial!(independent_reader_reports_step_breaks, MCAP_READER),
        trial!(
            recover_resynchronises_after_a_damaged_middle_chunk,
            MCAP_READER
        ),
        trial!(output_files_are_never_replaced, MCAP_READER),
        trial!(a_full_disk_is_reported_as_one),
    ]);
}
