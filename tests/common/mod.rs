//! What the DDS integration tests share: the network-isolation guard, the Python peer's
//! interpreter, per-test directories and domains, and child processes killed on drop.
#![allow(dead_code)]

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Why DDS may run here, or why not.
pub fn network_isolation() -> Result<String, String> {
    let ifaces: Vec<String> = fs::read_dir("/sys/class/net")
        .map(|d| {
            d.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    if !ifaces.is_empty() && ifaces.iter().all(|i| i == "lo") {
        return Ok("only the loopback interface exists".into());
    }
    let own = fs::read_link("/proc/self/ns/net").ok();
    let init = fs::read_link("/proc/1/ns/net").ok();
    if let (Some(own), Some(init)) = (&own, &init)
        && own != init
    {
        return Ok(format!(
            "in a private network namespace ({})",
            own.display()
        ));
    }
    if std::env::var("SWRC_DDS_LOOPBACK_OK").as_deref() == Ok("1") {
        return Ok("SWRC_DDS_LOOPBACK_OK=1: relying on loopback-bound DDS".into());
    }
    Err(format!(
        "interfaces {ifaces:?} in the root network namespace; run inside a network namespace \
         (ip netns add swrc; ip -n swrc link set lo up; ip -n swrc link set lo multicast on; \
         ip -n swrc route add 224.0.0.0/4 dev lo; ip netns exec swrc cargo test ...)"
    ))
}

/// True when the test may go on; false (skipped) outside isolation, panics under CI.
pub fn dds_allowed(test: &str) -> bool {
    match network_isolation() {
        Ok(why) => {
            eprintln!("{test}: DDS allowed: {why}");
            true
        }
        Err(why) => {
            if std::env::var("CI").is_ok_and(|v| !v.is_empty() && v != "0" && v != "false") {
                panic!("{test}: refusing to run DDS: {why}");
            }
            eprintln!("{test}: SKIPPED, refusing to run DDS: {why}");
            false
        }
    }
}

pub fn python() -> String {
    std::env::var("SWRC_PYTHON").unwrap_or_else(|_| "python3".into())
}

pub fn check_cyclonedds() {
    let py = python();
    let out = Command::new(&py)
        .args(["-c", "import cyclonedds.domain"])
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .output()
        .unwrap_or_else(|e| {
            panic!("cannot run {py}: {e}; set SWRC_PYTHON to a Python 3 with cyclonedds")
        });
    assert!(
        out.status.success(),
        "{py} cannot import cyclonedds; install it with `pip install cyclonedds`:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A fresh directory for one test's logs and files, under the target's tmp dir.
pub fn work_dir(suite: &str, test: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("{suite}-{test}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    d
}

/// A test-specific DDS domain in `base..base + span` (plus `offset`), so that parallel
/// test runs do not meet.
pub fn domain_id(base: u32, span: u32, offset: u32) -> u32 {
    base + std::process::id() % span + offset
}

pub fn tail(path: &Path, lines: usize) -> String {
    let s = fs::read_to_string(path).unwrap_or_default();
    let v: Vec<&str> = s.lines().collect();
    v[v.len().saturating_sub(lines)..].join("\n")
}

/// A child process killed on drop; its stdout+stderr go to `log`.
pub struct Proc {
    pub name: String,
    pub child: Child,
    pub log: PathBuf,
}

impl Proc {
    pub fn spawn(name: &str, mut cmd: Command, log: PathBuf) -> Proc {
        let f = fs::File::create(&log).unwrap();
        let child = cmd
            .stdin(Stdio::null())
            .stdout(f.try_clone().unwrap())
            .stderr(f)
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {name}: {e}"));
        Proc {
            name: name.into(),
            child,
            log,
        }
    }

    /// Waits up to `limit` for the exit code; kills the process when it runs longer.
    pub fn wait_for(&mut self, limit: Duration) -> Option<i32> {
        let t0 = Instant::now();
        loop {
            if let Some(st) = self.child.try_wait().unwrap() {
                return st.code();
            }
            if t0.elapsed() > limit {
                let _ = self.child.kill();
                let _ = self.child.wait();
                return None;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    pub fn still_running(&mut self) -> bool {
        matches!(self.child.try_wait(), Ok(None))
    }

    pub fn report(&self) -> String {
        format!(
            "--- {} log ({}):\n{}",
            self.name,
            self.log.display(),
            tail(&self.log, 40)
        )
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Runs a peer (`cmd`, output in `log`) for at most `limit` and returns the JSON it wrote
/// to `outp`; fails the test with the logs of the peer and of `nodes` when the peer hangs,
/// fails, or a node exits meanwhile. `summary` shortens the result for messages.
pub fn finish_peer(
    label: &str,
    cmd: Command,
    log: PathBuf,
    outp: &Path,
    limit: Duration,
    nodes: &mut [&mut Proc],
    summary: fn(&serde_json::Value) -> String,
) -> serde_json::Value {
    let mut peer = Proc::spawn(label, cmd, log);
    let code = peer.wait_for(limit);
    let exited: Vec<String> = nodes
        .iter_mut()
        .filter_map(|n| (!n.still_running()).then(|| n.name.clone()))
        .collect();
    let logs = || {
        let mut s = peer.report();
        for n in nodes.iter() {
            s.push('\n');
            s.push_str(&n.report());
        }
        s
    };
    let result: Option<serde_json::Value> = fs::read(outp)
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok());
    match (code, result) {
        (None, _) => panic!("{label} hung for {limit:?} and was killed\n{}", logs()),
        (Some(0), Some(v)) => {
            assert!(
                exited.is_empty(),
                "{exited:?} exited during the exchange\n{}",
                logs()
            );
            v
        }
        (Some(c), v) => panic!(
            "{label} exited with {c}; result: {}\n{}",
            v.map(|v| summary(&v)).unwrap_or_else(|| "none".into()),
            logs()
        ),
    }
}

/// `swrc node <kind> --ros-args -r __ns:=<ns> [-r __node:=<name>] -p k:=v ...` on `domain`.
pub fn start_node<V: std::fmt::Display>(
    kind: &str,
    ns: &str,
    rename: Option<&str>,
    domain: u32,
    params: &[(&str, V)],
    dir: &Path,
) -> Proc {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_swrc"));
    cmd.args(["node", kind, "--ros-args", "-r", &format!("__ns:={ns}")]);
    if let Some(name) = rename {
        cmd.args(["-r", &format!("__node:={name}")]);
    }
    for (k, v) in params {
        cmd.args(["-p", &format!("{k}:={v}")]);
    }
    cmd.env("ROS_DOMAIN_ID", domain.to_string())
        .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        .env_remove("ROS_LOCALHOST_ONLY")
        .env(
            "RUST_LOG",
            std::env::var("RUST_LOG").unwrap_or_else(|_| "warn".into()),
        );
    Proc::spawn(
        &format!("node {kind}"),
        cmd,
        dir.join(format!("node-{kind}.log")),
    )
}
