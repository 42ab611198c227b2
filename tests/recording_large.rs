//! A recording over 1 GiB is read with bounded memory: `swrc info` and `swrc eval` stream
//! it a chunk at a time, each staying under 200 MB of peak resident memory, and give the
//! figures they give on the small recording whose streams it holds.
//!
//! The file is the shipped `recordings/narma10.mcap` (its schemas, channels, metadata and
//! every message, in order, through the recorder's own writer) with, interleaved over the
//! same time span, a high-rate drive waveform of a second device in another namespace
//! (`/probe/current`, 256 KiB of incompressible samples per message). eval reads past that
//! stream, so the file is large while eval's own work stays that of the small recording.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use swrc::recording::Recording;
use swrc::recording::types::MessageType;
use swrc::recording::writer::{McapRecorder, OfferedQos, RecordOptions};
use swrc::wire::msgs::{CurrentWaveform, Header, Time, to_cdr};

/// Bytes of bulk samples: the file ends up just over this.
const BULK_BYTES: u64 = 1 << 30;
/// Samples per bulk message (256 KiB).
const SAMPLES: usize = 1 << 15;
/// Peak resident memory allowed to `swrc info` and `swrc eval`.
const RSS_LIMIT: u64 = 200 << 20;

fn shipped() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/narma10.mcap")
}

/// SplitMix64: samples zstd cannot compress, so the file is as large on disk as in memory.
struct Noise(u64);

impl Noise {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
}

/// Writes the large recording to `path`: the shipped messages, with bulk messages after
/// them in proportion so the bulk stream spans the recording. Returns its message counts
/// per topic.
fn write_large(path: &Path) -> BTreeMap<String, u64> {
    let small = Recording::open(&shipped()).unwrap();
    let total = small.scan.messages;
    let bulk_total = BULK_BYTES / (SAMPLES as u64 * 8);
    let mut w = McapRecorder::create(path, &RecordOptions::default()).unwrap();
    for (name, values) in &small.scan.metadata {
        w.write_metadata(name, values.clone()).unwrap();
    }
    let bulk = w
        .channel(
            "/probe/current",
            MessageType::CurrentWaveform,
            OfferedQos::stream(),
        )
        .unwrap();
    let mut counts = BTreeMap::new();
    let mut noise = Noise(1);
    let (mut seen, mut written) = (0u64, 0u64);
    let mut samples = vec![0.0; SAMPLES];
    small
        .for_each(|m| {
            let ty = m.message_type.expect("a spinwave_msgs type");
            let ch = w
                .channel(&m.channel.topic, ty, OfferedQos::for_type(ty))
                .unwrap();
            w.write(ch, m.log_time, m.publish_time, m.data).unwrap();
            *counts.entry(m.channel.topic.clone()).or_insert(0) += 1;
            seen += 1;
            while written < bulk_total * seen / total {
                for s in samples.iter_mut() {
                    // Finite values of any exponent: raw bits would include NaNs.
                    *s = f64::from_bits(noise.next() & !(1 << 62));
                }
                let msg = CurrentWaveform {
                    header: Header {
                        stamp: Time::from_nanos(m.log_time),
                        frame_id: "probe".into(),
                    },
                    step: written,
                    reset: false,
                    slot_duration: 1e-10,
                    contacts: 8,
                    current_density: samples.clone(),
                };
                w.write(bulk, m.log_time, m.log_time, &to_cdr(&msg).unwrap())
                    .unwrap();
                written += 1;
            }
            Ok(())
        })
        .unwrap();
    counts.insert("/probe/current".into(), written);
    w.finish().unwrap();
    counts
}

/// Runs `swrc args`: exit status, stdout, stderr, peak resident bytes, wall seconds.
fn swrc(dir: &Path, args: &[&str]) -> (i32, String, String, u64, f64) {
    let (out, err) = (dir.join("stdout"), dir.join("stderr"));
    let t0 = std::time::Instant::now();
    let child = Command::new(env!("CARGO_BIN_EXE_swrc"))
        .args(args)
        .stdout(Stdio::from(std::fs::File::create(&out).unwrap()))
        .stderr(Stdio::from(std::fs::File::create(&err).unwrap()))
        .spawn()
        .unwrap();
    let mut status = 0;
    // SAFETY: rusage is plain data; wait4 fills it for this child, which it reaps.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let pid = unsafe { libc::wait4(child.id() as libc::pid_t, &mut status, 0, &mut usage) };
    assert_eq!(pid, child.id() as libc::pid_t, "wait4");
    let wall = t0.elapsed().as_secs_f64();
    let code = if libc::WIFEXITED(status) {
        libc::WEXITSTATUS(status)
    } else {
        -1
    };
    (
        code,
        std::fs::read_to_string(&out).unwrap(),
        std::fs::read_to_string(&err).unwrap(),
        // ru_maxrss is in KiB on Linux.
        usage.ru_maxrss as u64 * 1024,
        wall,
    )
}

fn last_json(stdout: &str) -> serde_json::Value {
    serde_json::from_str(stdout.lines().last().unwrap_or_default()).unwrap()
}

/// eval's figures without what differs between two files of the same streams.
fn figures(mut v: serde_json::Value) -> serde_json::Value {
    let o = v.as_object_mut().unwrap();
    o.remove("file");
    o.remove("wall_s");
    v
}

/// A directory removed when dropped, also when the test fails: the file is 1 GiB.
struct TempDir(PathBuf);

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

#[test]
fn info_and_eval_stream_a_recording_over_a_gibibyte() {
    let tmp = TempDir(
        Path::new(env!("CARGO_TARGET_TMPDIR"))
            .join(format!("recording_large-{}", std::process::id())),
    );
    let dir = tmp.0.as_path();
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(dir).unwrap();
    let big = dir.join("large.mcap");
    let t0 = std::time::Instant::now();
    let counts = write_large(&big);
    let bytes = std::fs::metadata(&big).unwrap().len();
    eprintln!("wrote {bytes} bytes in {:.1} s", t0.elapsed().as_secs_f64());
    assert!(bytes >= BULK_BYTES, "{bytes} bytes");
    let (big_s, small_s) = (big.to_str().unwrap(), shipped());
    let small_s = small_s.to_str().unwrap();

    let (code, out, err, rss, wall) = swrc(dir, &["info", big_s, "--json"]);
    eprintln!("swrc info: peak RSS {} MiB, {wall:.1} s", rss >> 20);
    assert_eq!(code, 0, "{out}\n{err}");
    let info = last_json(&out);
    assert_eq!(info["bytes"], bytes, "{out}");
    assert_eq!(info["messages"], counts.values().sum::<u64>(), "{out}");
    assert_eq!(info["statistics_messages"], info["messages"], "{out}");
    assert_eq!(info["summary"], "present", "{out}");
    let topics: BTreeMap<String, u64> = info["topics"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| {
            assert_eq!(t["schema_ok"], true, "{t}");
            (
                t["topic"].as_str().unwrap().to_string(),
                t["messages"].as_u64().unwrap(),
            )
        })
        .collect();
    assert_eq!(topics, counts);
    // The bulk stream lies inside the recorded time span: the same start and end.
    let (_, small_out, _, _, _) = swrc(dir, &["info", small_s, "--json"]);
    let small_info = last_json(&small_out);
    for k in ["start_ns", "end_ns", "duration_s", "metadata"] {
        assert_eq!(info[k], small_info[k], "{k}");
    }
    assert!(rss < RSS_LIMIT, "swrc info peak RSS {rss} bytes");

    let (code, out, err, rss, wall) = swrc(dir, &["eval", big_s, "--task", "narma10", "--json"]);
    eprintln!("swrc eval: peak RSS {} MiB, {wall:.1} s", rss >> 20);
    assert_eq!(code, 0, "{out}\n{err}");
    let (small_code, small_out, small_err, _, _) =
        swrc(dir, &["eval", small_s, "--task", "narma10", "--json"]);
    assert_eq!(small_code, 0, "{small_out}\n{small_err}");
    let got = figures(last_json(&out));
    assert_eq!(got, figures(last_json(&small_out)));
    // The shipped recording's score (recordings/README.md), recomputed from the streams.
    // Within an ulp: serde_json's decimal parsing is not always correctly rounded.
    let nrmse = got["nrmse"].as_f64().unwrap_or(f64::NAN);
    assert!((nrmse - 0.44322458783609797).abs() < 1e-16, "{out}");
    assert_eq!(got["recorded_readouts"], 1700, "{out}");
    assert!(rss < RSS_LIMIT, "swrc eval peak RSS {rss} bytes");
}
