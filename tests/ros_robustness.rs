//! The ROS 2 graph under hostile conditions, over real DDS: a second device, a device
//! replaced mid-run, a rogue credit publisher, an oversized waveform (independent Cyclone
//! DDS peers in Python, tests/interop/rogue.py), SIGINT to a paced source and SIGKILL of the
//! launcher. Each run is small (a few hundred steps, 2 contacts x 4 slots).
//!
//! DDS traffic must stay on this machine: the isolation rules of tests/ros_interop.rs (a
//! network namespace, a loopback-only host, or SWRC_DDS_LOOPBACK_OK=1; ignored elsewhere,
//! with the reason, and a failure under SWRC_TEST_REQUIRE_PEERS=1). Needs `pip install
//! cyclonedds` for the Python peers.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

mod common;
use common::{CYCLONEDDS, Proc, dds_isolation, python, start_node, trial};

const SMALL: [(&str, &str); 3] = [("np", "2"), ("nv", "4"), ("theta", "2e-10")];

/// A domain of this test (`k` in 0..7) in 150..220, apart from the other suites.
fn domain(k: u32) -> u32 {
    common::domain_id(150, 10, 10 * k)
}

fn launch_cmd(domain: u32, args: &[String]) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_swrc"));
    cmd.arg("launch")
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("launch_configs/narma10.yaml"))
        .args(args)
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env_remove("ROS_AUTOMATIC_DISCOVERY_RANGE")
        .env_remove("ROS_LOCALHOST_ONLY");
    cmd
}

fn small_launch_args(ns: &str) -> Vec<String> {
    vec![
        format!("namespace:={ns}"),
        "np:=2".into(),
        "nv:=4".into(),
        "burn_in:=50".into(),
        "train:=200".into(),
        "test:=100".into(),
    ]
}

/// Runs a rogue.py mode; returns (exit code, result JSON).
/// `rogue.py oversize` arguments: one waveform of `values` values on `ns` (2 x 4 device).
fn oversize_args(d: u32, ns: &str, values: u64) -> Vec<String> {
    [
        "--domain",
        &d.to_string(),
        "--ns",
        ns,
        "--contacts",
        "2",
        "--slots",
        "4",
        "--values",
        &values.to_string(),
    ]
    .map(String::from)
    .to_vec()
}

fn rogue(
    mode: &str,
    args: &[String],
    dir: &Path,
    limit: Duration,
) -> (Option<i32>, serde_json::Value) {
    let outp = dir.join(format!("rogue-{mode}.json"));
    let mut cmd = Command::new(python());
    cmd.arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/rogue.py"))
        .arg(mode)
        .args(args)
        .arg("--output")
        .arg(&outp)
        .env("PYTHONDONTWRITEBYTECODE", "1");
    let mut p = Proc::spawn(
        &format!("rogue {mode}"),
        cmd,
        dir.join(format!("rogue-{mode}.log")),
    );
    let code = p.wait_for(limit);
    let v = fs::read(&outp)
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok())
        .unwrap_or(serde_json::Value::Null);
    (code, v)
}

fn last_json(stdout: &str) -> Option<serde_json::Value> {
    stdout
        .lines()
        .rev()
        .filter_map(|l| l.find('{').map(|i| &l[i..]))
        .find_map(|l| serde_json::from_str(l).ok())
}

fn read(p: &Path) -> String {
    fs::read_to_string(p).unwrap_or_default()
}

fn a_second_device_with_another_alpha_fails_the_run_and_is_named() {
    let dir = common::work_dir("ros_robustness", "second");
    let d = domain(0);
    let ns = format!("/rb_second_{}", std::process::id());
    let mut params = SMALL.to_vec();
    params.push(("alpha", "0.05"));
    let mut intruder = start_node("device", &ns, Some("device_b"), d, &params, &dir);
    std::thread::sleep(Duration::from_millis(1500));
    // Paced (850 steps at 500 Hz), so that the intruder has matched the readout's current
    // writer before the run ends even on a loaded machine: a device that never hears the
    // run cannot answer it.
    let mut args = small_launch_args(&ns);
    args.retain(|a| !a.starts_with("train:=") && !a.starts_with("test:="));
    args.extend(["train:=600".into(), "test:=200".into(), "rate:=500".into()]);
    let out = launch_cmd(d, &args).output().expect("swrc launch runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success(),
        "two devices, yet the launch succeeded:\n{stdout}\n{stderr}"
    );
    let json = last_json(&stdout)
        .unwrap_or_else(|| panic!("no final JSON:\n{stdout}\n{stderr}\n{}", intruder.report()));
    let second = json["second_devices"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    assert_eq!(second.len(), 1, "{json}");
    let guid = second[0]["guid"].as_str().unwrap_or_default().to_string();
    assert_eq!(guid.len(), 33, "a GUID in hex: {guid}");
    assert!(second[0]["samples"].as_u64().unwrap_or(0) > 0, "{json}");
    assert_ne!(json["device"].as_str(), Some(guid.as_str()));
    assert!(
        stderr.contains("second device") && stderr.contains(&guid),
        "the log names the intruder {guid}:\n{stderr}"
    );
    assert!(intruder.still_running());
}

fn a_device_replaced_mid_run_ends_the_run_within_the_deadline() {
    let dir = common::work_dir("ros_robustness", "replaced");
    let d = domain(1);
    let ns = format!("/rb_replaced_{}", std::process::id());
    let steps = [("burn_in", "100"), ("train", "1000"), ("test", "400")];
    let mut first = start_node("device", &ns, None, d, &SMALL, &dir);
    let mut ro: Vec<(&str, &str)> = SMALL.iter().chain(steps.iter()).copied().collect();
    ro.extend([("exit_when_done", "true"), ("step_deadline", "2.0")]);
    let mut readout = start_node("readout", &ns, None, d, &ro, &dir);
    let mut src: Vec<(&str, &str)> = steps.to_vec();
    src.push(("rate", "200"));
    let mut source = start_node("source", &ns, None, d, &src, &dir);
    // Let the run get going, then replace the device: a fresh one, sim_time from 0.
    let t0 = Instant::now();
    while !read(&readout.log).contains("paired with the device")
        && t0.elapsed() < Duration::from_secs(20)
    {
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(800));
    let _ = first.child.kill();
    let _ = first.child.wait();
    let killed = Instant::now();
    let dir2 = dir.join("second");
    fs::create_dir_all(&dir2).unwrap();
    let _second = start_node("device", &ns, None, d, &SMALL, &dir2);
    let code = readout.wait_for(Duration::from_secs(30));
    let took = killed.elapsed();
    let log = read(&readout.log);
    assert!(code.is_some(), "the readout hung\n{}", readout.report());
    assert_ne!(code, Some(0), "a replaced device must fail the run\n{log}");
    assert!(
        took < Duration::from_secs(15),
        "failed only after {took:?} (deadline 2 s)\n{log}"
    );
    assert!(
        log.contains("not answered within the step deadline of 2 s"),
        "the reason is logged\n{log}"
    );
    // The replacement answers once discovery has matched it; if that happened before the
    // deadline, the reason names it.
    if log.contains("second device on") {
        assert!(log.contains("restarted or replaced device"), "{log}");
    }
    let json = last_json(&log).unwrap_or_else(|| panic!("no final JSON\n{log}"));
    assert!(
        json["error"].as_str().is_some_and(|e| e.contains("step")),
        "{json}"
    );
    assert!(json["gaps"].as_u64().unwrap_or(0) >= 1, "{json}");
    let _ = source.child.kill();
}

fn a_gap_under_on_gap_skip_is_counted_and_the_result_marked_partial() {
    let dir = common::work_dir("ros_robustness", "skip");
    let d = domain(2);
    let ns = format!("/rb_skip_{}", std::process::id());
    let steps = [("burn_in", "50"), ("train", "300"), ("test", "150")];
    // A stand-in device that never answers a training step (60) and a test step (400).
    let mut cmd = Command::new(python());
    cmd.arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/rogue.py"))
        .args(["device", "--domain", &d.to_string(), "--ns", &ns])
        .args([
            "--contacts",
            "2",
            "--slots",
            "4",
            "--drop",
            "60",
            "--drop",
            "400",
        ])
        .arg("--output")
        .arg(dir.join("rogue-device.json"))
        .env("PYTHONDONTWRITEBYTECODE", "1");
    let device = Proc::spawn("rogue device", cmd, dir.join("rogue-device.log"));
    let mut ro: Vec<(&str, &str)> = SMALL.iter().chain(steps.iter()).copied().collect();
    ro.extend([
        ("exit_when_done", "true"),
        ("step_deadline", "2.0"),
        ("on_gap", "skip"),
    ]);
    let mut readout = start_node("readout", &ns, None, d, &ro, &dir);
    let mut source = start_node("source", &ns, None, d, &steps, &dir);
    let code = readout.wait_for(Duration::from_secs(40));
    let log = read(&readout.log);
    assert_eq!(
        code,
        Some(0),
        "on_gap:=skip goes on\n{log}\n{}",
        device.report()
    );
    let json = last_json(&log).unwrap_or_else(|| panic!("no final JSON\n{log}"));
    assert_eq!(json["partial"], serde_json::Value::Bool(true), "{json}");
    assert_eq!(json["gaps"].as_u64(), Some(2), "{json}");
    assert_eq!(
        json["lost_steps"],
        serde_json::json!([[60, 60], [400, 400]]),
        "{json}"
    );
    assert_eq!(json["predictions"].as_u64(), Some(149), "{json}");
    assert!(json["nrmse"].as_f64().is_some_and(f64::is_finite), "{json}");
    assert!(
        log.contains("gap: step 60 skipped") && log.contains("gap: step 400 skipped"),
        "every gap is logged\n{log}"
    );
    let _ = source.child.kill();
}

fn a_rogue_credit_publisher_neither_floods_nor_loses_a_step() {
    let dir = common::work_dir("ros_robustness", "credit");
    let d = domain(3);
    let ns = format!("/rb_credit_{}", std::process::id());
    let mut child = launch_cmd(
        d,
        &small_launch_args(&ns)
            .into_iter()
            .chain(["train:=1500".to_string(), "rate:=500".to_string()])
            .collect::<Vec<_>>(),
    );
    let launch_log = dir.join("launch.log");
    let mut launch = Proc::spawn(
        "launch",
        {
            child.env("RUST_LOG", "warn");
            child
        },
        launch_log.clone(),
    );
    let (code, res) = rogue(
        "credit",
        &[
            "--domain".into(),
            d.to_string(),
            "--ns".into(),
            ns.clone(),
            "--seconds".into(),
            "4".into(),
        ],
        &dir,
        Duration::from_secs(45),
    );
    assert_eq!(code, Some(0), "rogue: {res}\n{}", launch.report());
    assert!(res["sent"].as_u64().unwrap_or(0) > 50, "{res}");
    let lc = launch.wait_for(Duration::from_secs(60));
    let log = read(&launch_log);
    assert_eq!(lc, Some(0), "the run is unharmed\n{log}");
    let json = last_json(&log).unwrap_or_else(|| panic!("no final JSON\n{log}"));
    assert_eq!(json["gaps"].as_u64(), Some(0), "{json}");
    assert_eq!(json["predictions"].as_u64(), Some(100), "{json}");
    assert!(
        log.contains("ignoring credit from another writer"),
        "the rogue is logged\n{log}"
    );
}

fn an_oversized_waveform_is_refused_counted_and_the_next_one_processed() {
    let dir = common::work_dir("ros_robustness", "oversize");
    let d = domain(4);
    let ns = format!("/rb_oversize_{}", std::process::id());
    let mut device = start_node("device", &ns, None, d, &SMALL, &dir);
    // 250,000 values: 2 MB, far over the cap from 2 x 4 values (64 KiB + 128 bytes).
    let (code, res) = rogue(
        "oversize",
        &oversize_args(d, &ns, 250000),
        &dir,
        Duration::from_secs(45),
    );
    assert_eq!(code, Some(0), "rogue: {res}\n{}", device.report());
    assert_eq!(res["rejected_oversize"].as_u64(), Some(1), "{res}");
    assert_eq!(res["readout_steps"], serde_json::json!([1]), "{res}");
    assert!(
        res["last_rejection"]
            .as_str()
            .unwrap_or_default()
            .contains("max_message_bytes"),
        "{res}"
    );
    assert!(device.still_running());
}

/// `pid`'s process still exists and is not a zombie.
fn alive(pid: i32) -> bool {
    match fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(s) => !s
            .rsplit_once(')')
            .is_some_and(|(_, rest)| rest.trim_start().starts_with('Z')),
        Err(_) => false,
    }
}

fn sigint_stops_a_paced_source_cleanly() {
    let dir = common::work_dir("ros_robustness", "sigint");
    let d = domain(5);
    let ns = format!("/rb_sigint_{}", std::process::id());
    let steps = [("burn_in", "100"), ("train", "2000"), ("test", "1000")];
    let _device = start_node("device", &ns, None, d, &SMALL, &dir);
    let ro: Vec<(&str, &str)> = SMALL.iter().chain(steps.iter()).copied().collect();
    let _readout = start_node("readout", &ns, None, d, &ro, &dir);
    let mut src: Vec<(&str, &str)> = steps.to_vec();
    src.push(("rate", "20"));
    let mut source = start_node("source", &ns, None, d, &src, &dir);
    let t0 = Instant::now();
    // The readout subscribes to `signal` once it has found the device; then the source
    // starts publishing, paced at 20 Hz (a 2.5 minute schedule).
    std::thread::sleep(Duration::from_secs(4));
    assert!(source.still_running(), "{}", source.report());
    unsafe { libc::kill(source.child.id() as i32, libc::SIGINT) };
    let code = source.wait_for(Duration::from_secs(3));
    let log = read(&source.log);
    assert_eq!(code, Some(0), "a clean exit on SIGINT within 3 s\n{log}");
    assert!(
        log.contains("of 3100 steps") && log.contains("stopped by a signal"),
        "the closing line\n{log}"
    );
    assert!(t0.elapsed() < Duration::from_secs(20));
}

fn sigkill_of_the_launcher_leaves_no_node_running() {
    let dir = common::work_dir("ros_robustness", "sigkill");
    let d = domain(6);
    let ns = format!("/rb_sigkill_{}", std::process::id());
    let mut args = small_launch_args(&ns);
    args.push("rate:=20".into());
    let log: PathBuf = dir.join("launch.log");
    let mut launch = Proc::spawn("launch", launch_cmd(d, &args), log.clone());
    let t0 = Instant::now();
    let pids = loop {
        let pids: Vec<i32> = read(&log)
            .lines()
            .filter_map(|l| l.split("(pid ").nth(1))
            .filter_map(|p| p.trim_end_matches(')').parse().ok())
            .collect();
        if pids.len() == 3 || t0.elapsed() > Duration::from_secs(10) {
            break pids;
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    assert_eq!(pids.len(), 3, "three nodes started\n{}", read(&log));
    std::thread::sleep(Duration::from_secs(3));
    assert!(
        pids.iter().all(|&p| alive(p)),
        "the nodes run\n{}",
        read(&log)
    );
    let _ = launch.child.kill();
    let _ = launch.child.wait();
    let killed = Instant::now();
    while pids.iter().any(|&p| alive(p)) && killed.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(50));
    }
    let left: Vec<i32> = pids.iter().copied().filter(|&p| alive(p)).collect();
    for &p in &left {
        unsafe { libc::kill(p, libc::SIGKILL) };
    }
    assert!(
        left.is_empty(),
        "nodes {left:?} outlived the launcher by 10 s\n{}",
        read(&log)
    );
}

fn the_recorder_refuses_a_sample_too_large_to_record_and_records_the_next() {
    let dir = common::work_dir("ros_robustness", "recorder_oversize");
    let d = domain(7);
    let ns = format!("/rb_recsize_{}", std::process::id());
    let out = dir.join("oversize.mcap");
    let _ = fs::remove_file(&out);
    let _device = start_node("device", &ns, None, d, &SMALL, &dir);
    let mut recorder = start_node(
        "recorder",
        &ns,
        None,
        d,
        &[("output", out.display().to_string())],
        &dir,
    );
    // The recorder must have its subscriptions before the rogue writes (volatile QoS).
    std::thread::sleep(Duration::from_secs(3));
    // 4,300,000 values: 34.4 MB, over the 32 MiB a recording takes per message.
    let (code, res) = rogue(
        "oversize",
        &oversize_args(d, &ns, 4300000),
        &dir,
        Duration::from_secs(60),
    );
    assert_eq!(code, Some(0), "rogue: {res}\n{}", recorder.report());
    // SAFETY: signalling a child this test started.
    unsafe { libc::kill(recorder.child.id() as i32, libc::SIGINT) };
    assert_eq!(
        recorder.wait_for(Duration::from_secs(20)),
        Some(0),
        "{}",
        recorder.report()
    );
    let log = fs::read_to_string(&recorder.log).unwrap();
    let summary: serde_json::Value = log
        .lines()
        .rev()
        .find_map(|l| serde_json::from_str(l).ok())
        .unwrap_or_else(|| panic!("no closing JSON\n{}", recorder.report()));
    let current = format!("{ns}/current");
    assert_eq!(
        summary["refused_oversize"][&current].as_u64(),
        Some(1),
        "{summary}"
    );
    assert_eq!(summary["topics"][&current].as_u64(), Some(1), "{summary}");
    assert!(log.contains("samples over 33554432 bytes refused"), "{log}");
    let rec = swrc::recording::Recording::open(&out).unwrap();
    let mut steps = Vec::new();
    rec.for_each(|m| {
        if m.channel.topic == current {
            steps.push(m.message_type.unwrap().decode(m.data)?.step());
        }
        Ok(())
    })
    .unwrap();
    assert_eq!(steps, vec![Some(1)]);
}

fn main() {
    common::run(vec![
        trial!(
            a_second_device_with_another_alpha_fails_the_run_and_is_named,
            dds_isolation
        ),
        trial!(
            a_device_replaced_mid_run_ends_the_run_within_the_deadline,
            dds_isolation
        ),
        trial!(
            a_gap_under_on_gap_skip_is_counted_and_the_result_marked_partial,
            dds_isolation,
            CYCLONEDDS
        ),
        trial!(
            a_rogue_credit_publisher_neither_floods_nor_loses_a_step,
            dds_isolation,
            CYCLONEDDS
        ),
        trial!(
            an_oversized_waveform_is_refused_counted_and_the_next_one_processed,
            dds_isolation,
            CYCLONEDDS
        ),
        trial!(sigint_stops_a_paced_source_cleanly, dds_isolation),
        trial!(
            sigkill_of_the_launcher_leaves_no_node_running,
            dds_isolation
        ),
        trial!(
            the_recorder_refuses_a_sample_too_large_to_record_and_records_the_next,
            dds_isolation,
            CYCLONEDDS
        ),
    ]);
}
