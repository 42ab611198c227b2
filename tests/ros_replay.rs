//! `swrc replay` over real DDS (loopback): the pace of a paced replay, SIGINT, a missing
//! subscriber, and a NARMA10 run reproduced by replaying its signal and target into a graph
//! without a source, which scores what the offline run scores.
//!
//! DDS traffic must stay on this machine: the tests that start participants run only in a
//! network namespace, on a loopback-only host or with SWRC_DDS_LOOPBACK_OK=1 (ignored
//! elsewhere, with the reason, and a failure under SWRC_TEST_REQUIRE_PEERS=1). Domains:
//! 200..219 (`domain_id(200, 15, k)`).

mod common;

use common::{dds_isolation, domain_id, tail, trial, work_dir};
use futures::StreamExt;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};
use swrc::config::RunConfig;
use swrc::launch::ros_args::DiscoveryRange;
use swrc::recording::writer::OfferedQos;
use swrc::recording::{McapRecorder, MessageType, RecordOptions, Recording};
use swrc::ros::node::{NetworkSettings, new_context, stream_qos};
use swrc::wire::msgs::{Header, Signal, Time, to_cdr};

/// The DDS tests of this file run one at a time: the pacing figures need the CPU, and
/// the graphs need it too on a 2-core machine.
static SERIAL: Mutex<()> = Mutex::new(());

fn serial() -> MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// Recorded spacing and count of the pacing recording: 400 messages over 1.995 s.
const PACE_N: u64 = 400;
const PACE_DT_NS: u64 = 5_000_000;

/// The pacing recording's messages: distinct headers, steps and values.
fn pace_message(k: u64) -> Signal {
    Signal {
        header: Header {
            stamp: Time::from_nanos(1_750_000_000_000_000_000 + k * 1_000_003),
            frame_id: format!("rec{}", k % 7),
        },
        step: k,
        values: vec![k as f64 * 0.125, -(k as f64).sqrt(), f64::MIN_POSITIVE],
    }
}

/// Writes `msgs` on `topic`, one every `dt_ns` of log time.
fn write_signals(path: &Path, topics: &[(&str, Vec<Signal>)], dt_ns: u64) {
    let mut w = McapRecorder::create(path, &RecordOptions::default()).unwrap();
    let channels: Vec<u16> = topics
        .iter()
        .map(|(t, _)| {
            w.channel(t, MessageType::Signal, OfferedQos::stream())
                .unwrap()
        })
        .collect();
    let n = topics.iter().map(|(_, m)| m.len()).max().unwrap_or(0);
    let t0 = 1_760_000_000_000_000_000u64;
    for k in 0..n {
        for ((_, msgs), &ch) in topics.iter().zip(&channels) {
            if let Some(m) = msgs.get(k) {
                let lt = t0 + k as u64 * dt_ns;
                w.write(ch, lt, lt, &to_cdr(m).unwrap()).unwrap();
            }
        }
    }
    w.finish().unwrap();
}

/// A Signal subscriber in this process (its own Context, as every node has), on `domain`,
/// keeping what arrives with its arrival time.
struct Sink {
    received: Arc<Mutex<Vec<(Instant, Signal)>>>,
    node: Option<ros2_client::Node>,
    _context: ros2_client::Context,
    rt: tokio::runtime::Runtime,
}

impl Sink {
    fn new(domain: u32, ns: &str, base: &str) -> Sink {
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .unwrap();
        let _g = rt.enter();
        let context = new_context(NetworkSettings {
            domain_id: domain as u16,
            range: DiscoveryRange::Localhost,
        })
        .unwrap();
        let mut node = context
            .new_node(
                ros2_client::NodeName::new("/", "replay_sink").unwrap(),
                ros2_client::NodeOptions::new(),
            )
            .unwrap();
        let spinner = node.spinner().unwrap();
        rt.spawn(spinner.spin());
        let topic = node
            .create_topic(
                &ros2_client::Name::new(ns, base).unwrap(),
                ros2_client::MessageTypeName::new("spinwave_msgs", "Signal"),
                &stream_qos(),
            )
            .unwrap();
        let sub = node
            .create_subscription::<Signal>(&topic, Some(stream_qos()))
            .unwrap();
        let received = Arc::new(Mutex::new(Vec::new()));
        let r = received.clone();
        rt.spawn(async move {
            let mut stream = Box::pin(sub.async_stream());
            while let Some(item) = stream.next().await {
                if let Ok((m, _)) = item {
                    r.lock().unwrap().push((Instant::now(), m));
                }
            }
        });
        Sink {
            received,
            node: Some(node),
            _context: context,
            rt,
        }
    }

    fn count(&self) -> usize {
        self.received.lock().unwrap().len()
    }

    /// Waits up to `limit` for `n` messages; returns what arrived and clears the buffer.
    fn take(&self, n: usize, limit: Duration) -> Vec<(Instant, Signal)> {
        let t0 = Instant::now();
        while self.count() < n && t0.elapsed() < limit {
            std::thread::sleep(Duration::from_millis(20));
        }
        // Anything beyond n would be a duplicate: give it a moment to show.
        std::thread::sleep(Duration::from_millis(100));
        std::mem::take(&mut *self.received.lock().unwrap())
    }
}

impl Drop for Sink {
    fn drop(&mut self) {
        let _g = self.rt.enter();
        self.node.take();
    }
}

/// A child process with stdout and stderr in files, killed on drop.
struct Run {
    child: Child,
    stdout: PathBuf,
    stderr: PathBuf,
    label: String,
}

impl Run {
    fn spawn(label: &str, mut cmd: Command, dir: &Path, domain: u32) -> Run {
        let stdout = dir.join(format!("{label}.out"));
        let stderr = dir.join(format!("{label}.err"));
        let child = cmd
            .env("ROS_DOMAIN_ID", domain.to_string())
            .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
            .env_remove("ROS_LOCALHOST_ONLY")
            .env(
                "RUST_LOG",
                std::env::var("RUST_LOG").unwrap_or_else(|_| "warn".into()),
            )
            .stdin(Stdio::null())
            .stdout(fs::File::create(&stdout).unwrap())
            .stderr(fs::File::create(&stderr).unwrap())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {label}: {e}"));
        Run {
            child,
            stdout,
            stderr,
            label: label.into(),
        }
    }

    /// The exit code, or a panic with the logs when it runs past `limit`.
    fn wait(&mut self, limit: Duration, others: &[&Run]) -> i32 {
        let t0 = Instant::now();
        loop {
            if let Some(st) = self.child.try_wait().unwrap() {
                return st.code().unwrap_or(-1);
            }
            if t0.elapsed() > limit {
                let _ = self.child.kill();
                let _ = self.child.wait();
                panic!(
                    "{} ran past {limit:?} and was killed\n{}\n{}",
                    self.label,
                    self.report(),
                    logs(others)
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    fn report(&self) -> String {
        format!(
            "--- {} stdout:\n{}\n--- {} stderr:\n{}",
            self.label,
            tail(&self.stdout, 20),
            self.label,
            tail(&self.stderr, 40)
        )
    }

    /// The JSON object on the last line of stdout.
    fn json(&self) -> serde_json::Value {
        let out = fs::read_to_string(&self.stdout).unwrap_or_default();
        let last = out.lines().last().unwrap_or_default();
        serde_json::from_str(last)
            .unwrap_or_else(|e| panic!("no JSON line from {} ({e})\n{}", self.label, self.report()))
    }
}

impl Drop for Run {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn logs(runs: &[&Run]) -> String {
    runs.iter()
        .map(|r| r.report())
        .collect::<Vec<_>>()
        .join("\n")
}

fn swrc() -> Command {
    Command::new(env!("CARGO_BIN_EXE_swrc"))
}

fn replay_cmd(file: &Path, args: &[&str]) -> Command {
    let mut c = swrc();
    c.arg("replay").arg(file).args(args);
    c
}

fn launch_cmd(args: &[String]) -> Command {
    let mut c = swrc();
    c.arg("launch")
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("launch_configs/narma10.yaml"))
        .args(args);
    c
}

fn f(v: &serde_json::Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("no number {key} in {v}"))
}

/// A plain thread that sleeps to a due time every `PACE_DT_NS / rate` while the replay
/// runs: its lateness is what this machine's scheduler allows a sleeper right now.
struct Control {
    stop: Arc<AtomicBool>,
    thread: std::thread::JoinHandle<Vec<f64>>,
}

impl Control {
    fn start(rate: f64) -> Control {
        let stop = Arc::new(AtomicBool::new(false));
        let s = stop.clone();
        let period = Duration::from_secs_f64(PACE_DT_NS as f64 * 1e-9 / rate);
        let thread = std::thread::spawn(move || {
            let (t0, mut late, mut k) = (Instant::now(), Vec::new(), 0u32);
            while !s.load(Ordering::Relaxed) {
                k += 1;
                let due = t0 + period * k;
                if let Some(d) = due.checked_duration_since(Instant::now()) {
                    std::thread::sleep(d);
                }
                late.push(Instant::now().saturating_duration_since(due).as_secs_f64());
            }
            late
        });
        Control { stop, thread }
    }

    /// p99 of the sleeper's lateness.
    fn finish(self) -> f64 {
        self.stop.store(true, Ordering::Relaxed);
        let mut v = self.thread.join().unwrap();
        v.sort_by(f64::total_cmp);
        v.get((v.len() * 99 / 100).min(v.len().saturating_sub(1)))
            .copied()
            .unwrap_or(0.0)
    }
}

/// Pacing bound: 20 ms, or on a machine so loaded that a plain sleeper is later than
/// that, no worse than the sleeper by more than 10 ms.
const PACE_P99: f64 = 0.020;

/// Replays `file` at `rate` into `sink` and checks every message, its order, content and
/// the wall time. Returns the report and whether the timing errors were within bounds.
fn paced_run(
    sink: &Sink,
    file: &Path,
    rate: f64,
    dir: &Path,
    domain: u32,
    sent: &[Signal],
    attempt: u32,
) -> (serde_json::Value, bool) {
    let label = format!("replay-rate-{rate}-{attempt}");
    let control = Control::start(rate);
    let mut r = Run::spawn(
        &label,
        replay_cmd(file, &["--rate", &rate.to_string(), "--json"]),
        dir,
        domain,
    );
    let code = r.wait(Duration::from_secs(40), &[]);
    let control_p99 = control.finish();
    assert_eq!(code, 0, "replay failed\n{}", r.report());
    let report = r.json();
    let got = sink.take(sent.len(), Duration::from_secs(5));
    assert_eq!(got.len(), sent.len(), "messages received\n{}", r.report());
    for (k, ((_, m), want)) in got.iter().zip(sent).enumerate() {
        assert_eq!(m, want, "message {k} differs from the recorded one");
    }
    let expected = (sent.len() as u64 - 1) as f64 * PACE_DT_NS as f64 * 1e-9 / rate;
    let wall = f(&report, "wall_s");
    let arrival = (got[got.len() - 1].0 - got[0].0).as_secs_f64();
    let p50 = f(&report, "timing_error_p50_s");
    let p99 = f(&report, "timing_error_p99_s");
    let ip99 = f(&report, "interval_error_p99_s");
    eprintln!(
        "rate {rate} (attempt {attempt}): wall {wall:.4} s (recorded / rate {expected:.4} s), \
         arrival span {arrival:.4} s, timing error p50 {:.3} ms p99 {:.3} ms max {:.3} ms, \
         interval error p99 {:.3} ms; a plain sleeper's lateness p99 {:.3} ms",
        p50 * 1e3,
        p99 * 1e3,
        f(&report, "timing_error_max_s") * 1e3,
        ip99 * 1e3,
        control_p99 * 1e3
    );
    assert_eq!(report["messages"].as_u64(), Some(sent.len() as u64));
    assert_eq!(report["rate"].as_f64(), Some(rate));
    assert_eq!(report["max"].as_bool(), Some(false));
    assert!(
        (wall / expected - 1.0).abs() < 0.5,
        "wall {wall} s, expected about {expected} s"
    );
    assert!(
        (arrival / expected - 1.0).abs() < 0.5,
        "arrivals spread over {arrival} s, expected about {expected} s"
    );
    assert!(p50 <= p99, "p50 {p50} > p99 {p99}");
    let bound = PACE_P99.max(control_p99 + 0.010);
    (report, p99 < bound && ip99 < bound)
}

/// [`paced_run`] until the timing errors are within bounds, at most three times (a
/// shared machine can stall any process for tens of ms).
fn paced(
    sink: &Sink,
    file: &Path,
    rate: f64,
    dir: &Path,
    domain: u32,
    sent: &[Signal],
) -> serde_json::Value {
    let mut last = None;
    for attempt in 1..=3 {
        let (report, ok) = paced_run(sink, file, rate, dir, domain, sent, attempt);
        if ok {
            return report;
        }
        last = Some(report);
    }
    panic!(
        "rate {rate}: timing errors out of bounds in three attempts; last report {}",
        last.unwrap_or_default()
    );
}

/// A recording of `PACE_N` signals on `/rp_<name>_<pid>/signal`, `PACE_DT_NS` apart, and a
/// subscriber of that topic on the test's domain.
struct PaceFixture {
    dir: PathBuf,
    domain: u32,
    file: PathBuf,
    sent: Vec<Signal>,
    sink: Sink,
}

impl PaceFixture {
    fn new(name: &str, domain_offset: u32) -> Self {
        let dir = work_dir("ros_replay", name);
        let domain = domain_id(200, 15, domain_offset);
        let ns = format!("/rp_{name}_{}", std::process::id());
        let file = dir.join(format!("{name}.mcap"));
        let sent: Vec<Signal> = (0..PACE_N).map(pace_message).collect();
        write_signals(
            &file,
            &[(&format!("{ns}/signal"), sent.clone())],
            PACE_DT_NS,
        );
        let sink = Sink::new(domain, &ns, "signal");
        PaceFixture {
            dir,
            domain,
            file,
            sent,
            sink,
        }
    }
}

fn paced_replay_keeps_every_message_and_the_recorded_pace() {
    let _s = serial();
    let PaceFixture {
        dir,
        domain,
        file,
        sent,
        sink,
    } = PaceFixture::new("pace", 0);
    let r1 = paced(&sink, &file, 1.0, &dir, domain, &sent);
    let r4 = paced(&sink, &file, 4.0, &dir, domain, &sent);
    let ratio = f(&r1, "wall_s") / f(&r4, "wall_s");
    assert!(
        (3.0..5.0).contains(&ratio),
        "rate 4 took 1/{ratio} of rate 1"
    );
}

fn replay_stops_cleanly_on_sigint() {
    let _s = serial();
    let PaceFixture {
        dir,
        domain,
        file,
        sent,
        sink,
    } = PaceFixture::new("sigint", 1);
    // 8 s at a quarter of the pace; interrupted after a few messages.
    let mut r = Run::spawn(
        "replay-int",
        replay_cmd(&file, &["--rate", "0.25", "--json"]),
        &dir,
        domain,
    );
    let t0 = Instant::now();
    while sink.count() < 10 {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "nothing arrived\n{}",
            r.report()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let pid = r.child.id() as libc::pid_t;
    // SAFETY: signalling our own child, which is still running (it was not waited for).
    assert_eq!(unsafe { libc::kill(pid, libc::SIGINT) }, 0);
    let code = r.wait(Duration::from_secs(5), &[]);
    assert_eq!(code, 0, "exit after SIGINT\n{}", r.report());
    let report = r.json();
    assert_eq!(report["interrupted"].as_bool(), Some(true), "{report}");
    let n = report["messages"].as_u64().unwrap();
    assert!((10..PACE_N).contains(&n), "{n} published before SIGINT");
    let got = sink.take(n as usize, Duration::from_secs(3));
    assert_eq!(got.len() as u64, n, "what was published arrived");
    assert!(got.iter().zip(&sent).all(|((_, a), b)| a == b));
}

fn replay_without_a_subscriber_names_the_topic() {
    let _s = serial();
    let dir = work_dir("ros_replay", "nosub");
    let domain = domain_id(200, 15, 2);
    let topic = format!("/rp_nosub_{}/signal", std::process::id());
    let file = dir.join("nosub.mcap");
    write_signals(&file, &[(&topic, vec![pace_message(0)])], PACE_DT_NS);
    let mut r = Run::spawn(
        "replay-nosub",
        replay_cmd(&file, &["--wait", "1"]),
        &dir,
        domain,
    );
    let code = r.wait(Duration::from_secs(20), &[]);
    assert_ne!(code, 0);
    let err = fs::read_to_string(&r.stderr).unwrap();
    assert!(
        err.contains(&topic) && err.contains("no subscriber") && err.contains("--wait"),
        "{err}"
    );
}

/// Bad input ends the replay before any DDS participant exists: no isolation needed.
fn bad_recordings_topics_and_remaps_are_refused() {
    let dir = work_dir("ros_replay", "bad");
    let file = dir.join("ok.mcap");
    let msgs: Vec<Signal> = (0..300).map(pace_message).collect();
    write_signals(
        &file,
        &[("/rp/signal", msgs.clone()), ("/rp/target", msgs)],
        PACE_DT_NS,
    );
    let fails = |args: &[&str], file: &Path| -> String {
        // Domain outside ROS 2's range: a participant could not even be created.
        let out = replay_cmd(file, args)
            .env("ROS_DOMAIN_ID", "1000")
            .output()
            .unwrap();
        assert!(!out.status.success(), "{args:?} succeeded");
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(!err.contains("panicked"), "{err}");
        err
    };
    let e = fails(&["--topics", "/rp/signals"], &file);
    assert!(
        e.contains("/rp/signals") && e.contains("/rp/signal, /rp/target"),
        "{e}"
    );
    let e = fails(&["--remap", "/rp/signal=/x/signal"], &file);
    assert!(e.contains("from:=to"), "{e}");
    let e = fails(&["--remap", "rp/signal:=/x/signal"], &file);
    assert!(e.contains("not absolute"), "{e}");
    let e = fails(&["--remap", "/rp/other:=/x/signal"], &file);
    assert!(e.contains("/rp/other") && e.contains("/rp/signal"), "{e}");
    let e = fails(&["--rate", "0"], &file);
    assert!(e.contains("--rate"), "{e}");
    let out = replay_cmd(&file, &["--rate", "2", "--max"])
        .env("ROS_DOMAIN_ID", "1000")
        .output()
        .unwrap();
    assert!(!out.status.success(), "--rate with --max");
    // A file cut short: the reader's error, which names the file and what could be read.
    let bytes = fs::read(&file).unwrap();
    let cut = dir.join("cut.mcap");
    fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let e = fails(&[], &cut);
    assert!(e.contains("cut.mcap") && e.contains("recover"), "{e}");
    let junk = dir.join("junk.mcap");
    fs::write(&junk, b"not an mcap file at all").unwrap();
    let e = fails(&[], &junk);
    assert!(e.contains("junk.mcap") && e.contains("MCAP"), "{e}");
}

fn small_narma() -> RunConfig {
    RunConfig {
        burn_in: 200,
        train: 600,
        test: 300,
        seed: 3,
        ..Default::default()
    }
}

fn narma_args(cfg: &RunConfig, ns: &str) -> Vec<String> {
    vec![
        format!("namespace:={ns}"),
        format!("seed:={}", cfg.seed),
        format!("burn_in:={}", cfg.burn_in),
        format!("train:={}", cfg.train),
        format!("test:={}", cfg.test),
    ]
}

/// Launches narma10.yaml with `source:=false` in `ns`, replays `file` into it with `--max`
/// and the given extra flags; returns (the readout's report, the replay's report).
fn reproduce(
    cfg: &RunConfig,
    ns: &str,
    file: &Path,
    replay_flags: &[String],
    dir: &Path,
    domain: u32,
) -> (serde_json::Value, serde_json::Value) {
    let mut args = narma_args(cfg, ns);
    args.push("source:=false".into());
    let mut launch = Run::spawn("launch-replayed", launch_cmd(&args), dir, domain);
    let mut flags: Vec<&str> = vec!["--max", "--json"];
    flags.extend(replay_flags.iter().map(String::as_str));
    let mut replay = Run::spawn("replay-max", replay_cmd(file, &flags), dir, domain);
    let code = replay.wait(Duration::from_secs(60), &[&launch]);
    assert_eq!(code, 0, "replay failed\n{}", logs(&[&replay, &launch]));
    let code = launch.wait(Duration::from_secs(30), &[&replay]);
    assert_eq!(code, 0, "launch failed\n{}", logs(&[&launch, &replay]));
    (launch.json(), replay.json())
}

fn replayed_narma10_series_scores_the_offline_nrmse() {
    let _s = serial();
    let dir = work_dir("ros_replay", "narma");
    let domain = domain_id(200, 15, 3);
    let cfg = small_narma();
    let offline = swrc::tasks::experiment::run_narma10(&cfg.clone().validated().unwrap())
        .unwrap()
        .nrmse;
    // The source's series, recorded on /rp as the source would publish it (target first).
    let series = swrc::ros::source_node::task_series(&cfg, "narma10", 0).unwrap();
    let stamp = |k: usize| Header {
        stamp: Time::from_nanos(1_760_000_000_000_000_000 + k as u64 * 1_000_000),
        frame_id: "signal_source".into(),
    };
    let (mut target, mut signal) = (Vec::new(), Vec::new());
    for (k, (u, y)) in series.iter().enumerate() {
        target.push(Signal {
            header: stamp(k),
            step: k as u64,
            values: y.clone().unwrap(),
        });
        signal.push(Signal {
            header: stamp(k),
            step: k as u64,
            values: u.clone(),
        });
    }
    let file = dir.join("narma-series.mcap");
    write_signals(
        &file,
        &[("/rp/target", target), ("/rp/signal", signal)],
        1_000_000,
    );
    let ns = format!("/rp_syn_{}", std::process::id());
    let remaps = vec![
        "--remap".to_string(),
        format!("/rp/signal:={ns}/signal"),
        "--remap".to_string(),
        format!("/rp/target:={ns}/target"),
    ];
    let (live, rep) = reproduce(&cfg, &ns, &file, &remaps, &dir, domain);
    let nrmse = f(&live, "nrmse");
    eprintln!(
        "replayed series: nrmse {nrmse:.15}, offline {offline:.15}, replay {} messages in {:.3} s, credit {}",
        rep["messages"], rep["wall_s"], rep["flow_control"]
    );
    assert!(
        (nrmse - offline).abs() < 1e-9,
        "replayed {nrmse} offline {offline}"
    );
    assert_eq!(live["predictions"].as_u64(), Some(cfg.test as u64));
    assert_eq!(live["gaps"].as_u64(), Some(0));
    assert_eq!(live["rejected"].as_u64(), Some(0));
    let n = (cfg.burn_in + cfg.train + cfg.test) as u64;
    assert_eq!(rep["messages"].as_u64(), Some(2 * n));
    assert_eq!(rep["topics"][format!("{ns}/signal")].as_u64(), Some(n));
    assert_eq!(
        rep["flow_control"],
        serde_json::json!([format!("{ns}/readout_status")])
    );
}

fn recorded_live_run_replays_to_the_same_nrmse() {
    let yaml = fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("launch_configs/narma10.yaml"),
    )
    .unwrap();
    if !(yaml.contains("name: record") && yaml.contains("name: source")) {
        eprintln!("SKIPPED: launch_configs/narma10.yaml has no record:= / source:= args");
        return;
    }
    let _s = serial();
    let dir = work_dir("ros_replay", "live");
    let domain = domain_id(200, 15, 4);
    let cfg = small_narma();
    let offline = swrc::tasks::experiment::run_narma10(&cfg.clone().validated().unwrap())
        .unwrap()
        .nrmse;
    let pid = std::process::id();
    let (live_ns, rep_ns) = (format!("/rp_live_{pid}"), format!("/rp_rep_{pid}"));
    let file = dir.join("live.mcap");
    // The live run, recorded.
    let mut args = narma_args(&cfg, &live_ns);
    args.push(format!("record:={}", file.display()));
    let mut launch = Run::spawn("launch-live", launch_cmd(&args), &dir, domain);
    let code = launch.wait(Duration::from_secs(60), &[]);
    assert_eq!(code, 0, "live launch failed\n{}", launch.report());
    let live = launch.json();
    let live_nrmse = f(&live, "nrmse");
    assert!(
        (live_nrmse - offline).abs() < 1e-9,
        "live {live_nrmse} offline {offline}"
    );
    let rec = Recording::open(&file).unwrap_or_else(|e| panic!("{e}\n{}", launch.report()));
    let n = (cfg.burn_in + cfg.train + cfg.test) as u64;
    for t in ["signal", "target"] {
        let c = rec
            .scan
            .channels
            .values()
            .find(|c| c.topic == format!("{live_ns}/{t}"))
            .unwrap_or_else(|| panic!("{live_ns}/{t} not recorded"));
        assert_eq!(c.messages, n, "{t} messages recorded");
    }
    drop(rec);
    // Its signal and target replayed into a graph without a source.
    let flags = vec![
        "--topics".to_string(),
        format!("{live_ns}/signal"),
        format!("{live_ns}/target"),
        "--remap".to_string(),
        format!("{live_ns}/signal:={rep_ns}/signal"),
        "--remap".to_string(),
        format!("{live_ns}/target:={rep_ns}/target"),
    ];
    let (replayed, rep) = reproduce(&cfg, &rep_ns, &file, &flags, &dir, domain);
    let nrmse = f(&replayed, "nrmse");
    eprintln!(
        "recorded live run: live nrmse {live_nrmse:.15}, replayed {nrmse:.15}, offline {offline:.15}; replay {} messages in {:.3} s",
        rep["messages"], rep["wall_s"]
    );
    assert!(
        (nrmse - live_nrmse).abs() < 1e-9,
        "replayed {nrmse} live {live_nrmse}"
    );
    assert_eq!(rep["messages"].as_u64(), Some(2 * n));
    assert_eq!(replayed["gaps"].as_u64(), Some(0));
}

fn main() {
    common::run(vec![
        trial!(
            paced_replay_keeps_every_message_and_the_recorded_pace,
            dds_isolation
        ),
        trial!(replay_stops_cleanly_on_sigint, dds_isolation),
        trial!(replay_without_a_subscriber_names_the_topic, dds_isolation),
        trial!(bad_recordings_topics_and_remaps_are_refused),
        trial!(
            replayed_narma10_series_scores_the_offline_nrmse,
            dds_isolation
        ),
        trial!(recorded_live_run_replays_to_the_same_nrmse, dds_isolation),
    ]);
}
