// ros2 launch runs its processes from Python; no crate supervises a launch plan the way it does.
//! `swrc launch FILE [name:=value ...]`: runs a ROS 2 YAML launch file without a ROS 2
//! install. Each node becomes a child process `swrc node <kind> <argv>` with the argv
//! `ros2 launch` would pass (FINDINGS §5.2); output lines are prefixed with the node's
//! name, as `ros2 launch` does. When a node marked `on_exit: shutdown` exits, the others get
//! SIGINT (then SIGKILL after a grace period) and its last stdout line, the result, is
//! printed last, once, without the prefix.

use crate::error::launch::LaunchError;
use crate::launch::schema::{LaunchPlan, NodeLaunch, load_launch_file};
use crate::{Error, Result};
use std::io::{BufRead, BufReader, Read};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Splits a command line launch argument `name:=value`.
pub fn parse_override(s: &str) -> Result<(String, String)> {
    match s.split_once(":=") {
        Some((name, value)) if !name.is_empty() && !name.contains(char::is_whitespace) => {
            Ok((name.to_string(), value.to_string()))
        }
        _ => {
            let allowed = "NAME:=VALUE with a non-empty NAME without spaces".to_string();
            let arg = s.to_string();
            Err(LaunchError::Argument { arg, allowed }.into())
        }
    }
}

/// Executables of package `swrc` and the `swrc node` kind each runs.
pub(crate) const EXECUTABLES: [(&str, &str); 4] = [
    ("spinwave_device", "device"),
    ("reservoir_readout", "readout"),
    ("signal_source", "source"),
    ("recorder", "recorder"),
];

/// The `swrc node` kind of a launch entry.
///
/// # Errors
/// A package other than `swrc`, or an unknown executable.
pub(crate) fn node_kind(n: &NodeLaunch) -> Result<&'static str> {
    if let Some(pkg) = &n.pkg
        && pkg != "swrc"
    {
        return Err(Error::invalid(
            "node pkg",
            pkg,
            "swrc (the only package this launcher runs)",
        ));
    }
    EXECUTABLES
        .iter()
        .find(|(e, _)| *e == n.exec)
        .map(|(_, k)| *k)
        .ok_or_else(|| {
            let allowed = format!("one of {}", EXECUTABLES.map(|e| e.0).join(", "));
            Error::invalid("node exec", &n.exec, &allowed)
        })
}

struct Running {
    label: String,
    /// Largest VmHWM seen, kB (sampled while the process runs).
    peak_kb: u64,
    child: Child,
    shutdown_on_exit: bool,
    /// The last stdout line so far; one that starts with `{` is not forwarded yet.
    last_line: Arc<Mutex<Option<String>>>,
    /// The thread forwarding stdout.
    stdout: Option<JoinHandle<()>>,
    exited: bool,
}

/// What a launch ended with.
#[derive(Debug, Clone)]
pub struct LaunchOutcome {
    /// Exit status to use: that of the node that ended the launch, 130 on SIGINT.
    pub code: i32,
    /// Last stdout line of the node that ended the launch (its result).
    pub result: Option<String>,
    /// Peak resident memory per process (label, bytes) and their sum.
    pub peak_rss: Vec<(String, u64)>,
}

impl LaunchOutcome {
    /// Sum of the processes' peak resident memory, bytes.
    pub fn total_peak_rss(&self) -> u64 {
        self.peak_rss.iter().map(|p| p.1).sum()
    }
}

/// Runs the plan of `path` with `overrides` (`name:=value`).
///
/// # Errors
/// Launch file errors, or a node that cannot be started.
pub fn launch(path: &std::path::Path, overrides: &[String]) -> Result<LaunchOutcome> {
    let pairs = overrides
        .iter()
        .map(|s| parse_override(s))
        .collect::<Result<Vec<_>>>()?;
    let plan = load_launch_file(path, &pairs)?;
    run_plan(&plan)
}

/// VmHWM of a live process, kB.
fn peak_kb(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

fn spawn(n: &NodeLaunch, index: usize) -> Result<Running> {
    let kind = node_kind(n)?;
    let exe = std::env::current_exe().map_err(|source| Error::Io {
        path: "current executable".into(),
        source,
    })?;
    let label = format!("{}-{}", n.name.as_ref().unwrap_or(&n.exec), index + 1);
    let mut cmd = Command::new(exe);
    cmd.arg("node").arg(kind).args(n.argv());
    cmd.envs(n.env.iter().map(|(k, v)| (k, v)));
    cmd.stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .stdin(Stdio::null());
    die_with_launcher(&mut cmd);
    let mut child = cmd.spawn().map_err(|source| Error::Io {
        path: format!("swrc node {kind}").into(),
        source,
    })?;
    let pid = child.id();
    eprintln!("[INFO] [launch]: process started: {label} (pid {pid})");
    let last_line = Arc::new(Mutex::new(None::<String>));
    let stdout = child.stdout.take().map(|out| {
        let (label, last) = (label.clone(), last_line.clone());
        // A JSON line is held back until another line follows: the last one may be the
        // launch's result, which run_plan prints once, plain.
        forward_lines(out, move |line| {
            if let Ok(mut l) = last.lock() {
                if let Some(held) = l.take().filter(|l| l.starts_with('{')) {
                    println!("[{label}] {held}");
                }
                if !line.starts_with('{') {
                    println!("[{label}] {line}");
                }
                *l = Some(line);
            }
        })
    });
    if let Some(err) = child.stderr.take() {
        let label = label.clone();
        forward_lines(err, move |line| eprintln!("[{label}] {line}"));
    }
    Ok(Running {
        label,
        peak_kb: 0,
        child,
        shutdown_on_exit: n.on_exit_shutdown,
        last_line,
        stdout,
        exited: false,
    })
}

/// Hands each line of a child's output pipe to `each`, on a thread of its own.
fn forward_lines(
    pipe: impl Read + Send + 'static,
    mut each: impl FnMut(String) + Send + 'static,
) -> JoinHandle<()> {
    std::thread::spawn(move || {
        for line in BufReader::new(pipe)
            .lines()
            .map_while(std::result::Result::ok)
        {
            each(line);
        }
    })
}

/// The last stdout line of `r` if it starts with `{`, which its forwarder holds back.
fn held_json(r: &Running) -> Option<String> {
    let last = r.last_line.lock().ok()?.clone()?;
    last.starts_with('{').then_some(last)
}

/// Makes the child get SIGTERM when the launcher dies, however it dies (SIGKILL included),
/// so no node outlives it and joins the next run as a second device.
fn die_with_launcher(cmd: &mut Command) {
    use std::os::unix::process::CommandExt;
    // SAFETY: getpid before the fork; the closure runs in the child between fork and exec and
    // calls only async-signal-safe functions (prctl, getppid, _exit).
    let launcher = unsafe { libc::getpid() };
    unsafe {
        cmd.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            // The launcher died before the signal was armed: nothing would send it.
            if libc::getppid() != launcher {
                libc::_exit(1);
            }
            Ok(())
        });
    }
}

/// The exit status a launch reports for a node's status: its exit code, or 128 + N for a
/// node killed by signal N (as a shell reports it); and the words for the log.
pub fn describe_status(status: std::process::ExitStatus) -> (i32, String) {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(c), _) => (c, format!("exit code {c}")),
        (None, Some(sig)) => (128 + sig, format!("killed by signal {sig}")),
        (None, None) => (1, "ended without an exit code".into()),
    }
}

fn signal(pid: u32, sig: i32) {
    // SAFETY: kill(2) on a child's pid has no memory effects.
    unsafe {
        libc::kill(pid as i32, sig);
    }
}

static INTERRUPTED: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: i32) {
    INTERRUPTED.store(true, Ordering::SeqCst);
}

/// Runs every node of `plan` and waits as described in the module docs.
///
/// # Errors
/// A node that cannot be started (the ones already started are stopped).
pub fn run_plan(plan: &LaunchPlan) -> Result<LaunchOutcome> {
    if plan.nodes.is_empty() {
        return Err(LaunchError::NoNodes.into());
    }
    // SAFETY: the handler only stores to an atomic.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
    let mut running: Vec<Running> = Vec::new();
    for (i, n) in plan.nodes.iter().enumerate() {
        match spawn(n, i) {
            Ok(r) => running.push(r),
            Err(e) => {
                stop_all(&mut running);
                return Err(e);
            }
        }
    }
    // The node that ended the launch: its index, exit code and how it exited.
    let mut result: Option<(usize, i32, String)> = None;
    loop {
        for (i, r) in running.iter_mut().enumerate().filter(|(_, r)| !r.exited) {
            if let Some(kb) = peak_kb(r.child.id()) {
                r.peak_kb = r.peak_kb.max(kb);
            }
            if let Ok(Some(status)) = r.child.try_wait() {
                r.exited = true;
                let (code, how) = describe_status(status);
                eprintln!("[INFO] [launch]: process has finished: {} ({how})", r.label);
                if r.shutdown_on_exit || code != 0 {
                    result.get_or_insert((i, code, how));
                }
            }
        }
        let all_done = running.iter().all(|r| r.exited);
        if result.is_some() || all_done || INTERRUPTED.load(Ordering::SeqCst) {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    stop_all(&mut running);
    // Every child has exited: its stdout ends once the forwarder has read the last lines
    // (bounded, should a child have handed its stdout on to a process that lives on).
    let deadline = Instant::now() + Duration::from_secs(2);
    for r in &mut running {
        while r.stdout.as_ref().is_some_and(|t| !t.is_finished()) && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(10));
        }
        if let Some(t) = r.stdout.take_if(|t| t.is_finished()) {
            let _ = t.join();
        }
    }
    let ender = result.as_ref().map(|r| r.0);
    for (i, r) in running.iter().enumerate() {
        if Some(i) != ender
            && let Some(line) = held_json(r)
        {
            println!("[{}] {line}", r.label);
        }
    }
    let peak_rss: Vec<(String, u64)> = running
        .iter()
        .map(|r| (r.label.clone(), r.peak_kb * 1024))
        .collect();
    eprintln!(
        "[INFO] [launch]: peak memory: {} (total {:.1} MB)",
        peak_rss
            .iter()
            .map(|(l, b)| format!("{l} {:.1} MB", *b as f64 / 1e6))
            .collect::<Vec<_>>()
            .join(", "),
        peak_rss.iter().map(|p| p.1).sum::<u64>() as f64 / 1e6
    );
    let (code, result) = match result {
        Some((i, code, how)) => {
            let label = &running[i].label;
            let last = running[i].last_line.lock().ok().and_then(|l| l.clone());
            if code != 0 {
                eprintln!("[ERROR] [launch]: {label} failed ({how})");
            }
            // A failed run's last line is still printed (the readout's JSON names the
            // reason), but not returned as a result.
            if let Some(line) = last.as_ref().filter(|l| code == 0 || l.starts_with('{')) {
                println!("{line}");
            }
            (code, last.filter(|_| code == 0))
        }
        None if INTERRUPTED.load(Ordering::SeqCst) => (130, None),
        None => (0, None),
    };
    Ok(LaunchOutcome {
        code,
        result,
        peak_rss,
    })
}

fn stop_all(running: &mut [Running]) {
    for r in running.iter_mut() {
        if let Ok(None) = r.child.try_wait() {
            signal(r.child.id(), libc::SIGINT);
        }
    }
    let deadline = Instant::now() + Duration::from_secs(5);
    for r in running.iter_mut() {
        loop {
            match r.child.try_wait() {
                Ok(Some(_)) | Err(_) => break,
                Ok(None) if Instant::now() >= deadline => {
                    eprintln!(
                        "[WARNING] [launch]: {} did not stop on SIGINT; killing it",
                        r.label
                    );
                    let _ = r.child.kill();
                    let _ = r.child.wait();
                    break;
                }
                Ok(None) => std::thread::sleep(Duration::from_millis(20)),
            }
        }
    }
}
