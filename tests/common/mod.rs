//! What the integration tests share: the checks of what a test needs beyond the build (a
//! private network namespace for DDS, a Python peer) and the trials built on them, per-test
//! directories and domains, and child processes killed on drop.
//!
//! Test binaries with such tests use the libtest-mimic harness (`harness = false`): a test
//! whose need is missing is reported as ignored, with the reason, never as passed; with
//! `SWRC_TEST_REQUIRE_PEERS=1` (scripts/test.sh after a complete install, CI) it fails.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use libtest_mimic::{Arguments, Completion, Failed, Trial};

/// A check of something a test needs beyond the build: `Ok` (what was found) or `Err` (why
/// it is missing, short enough for the harness's "ignored (...)" line).
pub type Need = fn() -> Result<String, String>;

/// A Python with Cyclone DDS (the independent DDS peer).
pub const CYCLONEDDS: Need = || python_with(&["cyclonedds"]);
/// A Python with the independent MCAP / CDR reader.
pub const MCAP_READER: Need = || python_with(&["mcap", "mcap_ros2"]);
/// Any Python 3 (scripts that need only the standard library).
pub const PYTHON: Need = || python_with(&[]);

/// Why DDS may run here, or why not. DDS traffic must stay on this machine: a private
/// network namespace, a host whose only interface is loopback, or `SWRC_DDS_LOOPBACK_OK=1`
/// (relying on the nodes' loopback-bound participants).
pub fn dds_isolation() -> Result<String, String> {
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
    Err("needs a private network namespace; scripts/test.sh makes one when run as root".into())
}

/// The interpreter the Python peers run with: `SWRC_PYTHON`, else `python3`.
pub fn python() -> String {
    std::env::var("SWRC_PYTHON").unwrap_or_else(|_| "python3".into())
}

/// [`python`] when it imports every one of `modules` (`Ok`: the interpreter), else why not.
pub fn python_with(modules: &[&str]) -> Result<String, String> {
    python_at(&python(), modules)
}

/// `interpreter` when it imports every one of `modules`, else why not. Each interpreter and
/// module set is probed once per test binary.
pub fn python_at(interpreter: &str, modules: &[&str]) -> Result<String, String> {
    // (interpreter, modules) -> the probe's outcome.
    type Probes = BTreeMap<(String, Vec<String>), Result<String, String>>;
    static PROBES: Mutex<Probes> = Mutex::new(BTreeMap::new());
    let key = (
        interpreter.to_string(),
        modules.iter().map(|m| m.to_string()).collect::<Vec<_>>(),
    );
    // Held while probing, so that parallel tests wait for one probe instead of each running it.
    let mut probes = PROBES.lock().unwrap_or_else(|e| e.into_inner());
    probes
        .entry(key)
        .or_insert_with(|| probe(interpreter, modules))
        .clone()
}

fn probe(interpreter: &str, modules: &[&str]) -> Result<String, String> {
    // Imports each module (loading native parts, such as Cyclone's C library) and prints
    // those that fail.
    const SCRIPT: &str = "import importlib, sys
bad = []
for m in sys.argv[1:]:
    try:
        importlib.import_module(m)
    except Exception:
        bad.append(m)
print(' '.join(bad))
";
    let wanted = if modules.is_empty() {
        "Python 3".to_string()
    } else {
        format!("Python with {}", modules.join(", "))
    };
    let out = Command::new(interpreter)
        .args(["-c", SCRIPT])
        .args(modules)
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .stdin(Stdio::null())
        .output()
        .map_err(|e| {
            format!("needs {wanted}: cannot run {interpreter}: {e}; scripts/test.sh installs it")
        })?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    let bad: Vec<&str> = stdout.split_whitespace().collect();
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        let last = err.lines().last().unwrap_or_default();
        return Err(format!("needs {wanted}: {interpreter} fails: {last}"));
    }
    if !bad.is_empty() {
        let them = if bad.len() > 1 { "them" } else { "it" };
        return Err(format!(
            "needs {wanted}: {interpreter} lacks {}; scripts/test.sh installs {them}",
            bad.join(", ")
        ));
    }
    Ok(interpreter.to_string())
}

/// True under `SWRC_TEST_REQUIRE_PEERS=1`: a missing need fails the test.
pub fn peers_required() -> bool {
    std::env::var("SWRC_TEST_REQUIRE_PEERS").as_deref() == Ok("1")
}

/// The outcome of a test whose need is missing (`why`): ignored with the reason, or a
/// failure under `SWRC_TEST_REQUIRE_PEERS=1`.
pub fn missing(why: &str) -> Result<Completion, Failed> {
    if peers_required() {
        Err(format!("{why} (SWRC_TEST_REQUIRE_PEERS=1 makes this a failure)").into())
    } else {
        Ok(Completion::ignored_with(why))
    }
}

/// A trial that runs `test` when every one of `needs` is met, and is [`missing`] otherwise.
/// A panic in `test` fails it, as under the built-in harness.
pub fn trial_with(name: &str, needs: &[Need], test: fn()) -> Trial {
    let needs = needs.to_vec();
    Trial::ignorable_test(name, move || {
        for need in needs {
            if let Err(why) = need() {
                return missing(&why);
            }
        }
        test();
        Ok(Completion::Completed)
    })
}

/// `trial!(test_fn, needs...)`: [`trial_with`] named after the test function.
macro_rules! trial {
    ($test:ident $(, $need:expr)* $(,)?) => {
        $crate::common::trial_with(stringify!($test), &[$($need),*], $test)
    };
}
#[allow(unused_imports)]
pub(crate) use trial;

/// Runs `trials` with the command line's filters and options; exits with the harness's code.
pub fn run(trials: Vec<Trial>) -> ! {
    libtest_mimic::run(&Arguments::from_args(), trials).exit()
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
/// Panics when the range could leave the valid 0..=232, whatever the process id, so a bad
/// allocation fails on every run rather than for one pid in `span`.
pub fn domain_id(base: u32, span: u32, offset: u32) -> u32 {
    assert!(
        span > 0 && base + span - 1 + offset <= 232,
        "domain_id({base}, {span}, {offset}) can exceed ROS_DOMAIN_ID 232"
    );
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
