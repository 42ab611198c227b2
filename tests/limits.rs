//! Every size from outside is bounded (docs/LIMITS.md): a film too large for memory, an
//! include tree that fans out, `/dev/zero` or a FIFO as a config, include or params file,
//! a schedule whose lengths wrap and absurd counts are each refused with an error naming
//! the field, the value and the limit, quickly and in little memory. Each case runs the
//! built binary and measures its wall time and peak RSS (`wait4`'s `ru_maxrss`).
//!
//! The launch cases fail while the launch file is read, before any node starts; the node
//! cases refuse before their DDS participant is created, but run only where DDS may
//! (tests/common's `dds_isolation`) in case that ever regresses.

mod common;

use common::{dds_isolation, trial};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Wall time and peak RSS every refusal must stay within.
const MAX_WALL: Duration = Duration::from_secs(5);
const MAX_RSS_KB: i64 = 200 * 1024;
/// A child still running after this is killed (and the case fails).
const KILL_AFTER: Duration = Duration::from_secs(30);

struct Outcome {
    code: Option<i32>,
    stderr: String,
    wall: Duration,
    max_rss_kb: i64,
}

/// Runs `swrc args...` and reaps it with `wait4` for its rusage.
fn swrc(args: &[&str]) -> Outcome {
    let t0 = Instant::now();
    let mut child = Command::new(env!("CARGO_BIN_EXE_swrc"))
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut err_pipe = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = err_pipe.read_to_string(&mut s);
        s
    });
    let pid = child.id() as libc::pid_t;
    let mut status = 0;
    // SAFETY: a zeroed rusage is a valid out-parameter.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    loop {
        // SAFETY: pid is our own child, not yet reaped; the pointers are valid.
        let r = unsafe { libc::wait4(pid, &mut status, libc::WNOHANG, &mut usage) };
        assert!(r >= 0, "wait4 failed");
        if r == pid {
            break;
        }
        if t0.elapsed() > KILL_AFTER {
            // SAFETY: signalling our own unreaped child.
            unsafe { libc::kill(pid, libc::SIGKILL) };
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let wall = t0.elapsed();
    let stderr = reader.join().unwrap();
    Outcome {
        code: libc::WIFEXITED(status).then(|| libc::WEXITSTATUS(status)),
        stderr,
        wall,
        max_rss_kb: usage.ru_maxrss,
    }
}

/// Runs `args`, which must fail with an error holding every one of `needles`, within
/// the time and memory bounds; returns the error text.
fn refused(args: &[&str], needles: &[&str]) -> String {
    let o = swrc(args);
    assert_eq!(
        o.code,
        Some(1),
        "swrc {args:?} should exit 1 with an error, got {:?}: {}",
        o.code,
        o.stderr
    );
    for n in needles {
        assert!(
            o.stderr.contains(n),
            "swrc {args:?}: error does not say {n:?}: {}",
            o.stderr
        );
    }
    assert!(
        o.wall < MAX_WALL,
        "swrc {args:?} took {:?} to refuse",
        o.wall
    );
    assert!(
        o.max_rss_kb < MAX_RSS_KB,
        "swrc {args:?} peaked at {} kB to refuse",
        o.max_rss_kb
    );
    eprintln!(
        "swrc {args:?}: refused in {:.3} s, peak RSS {} kB: {}",
        o.wall.as_secs_f64(),
        o.max_rss_kb,
        o.stderr.trim()
    );
    o.stderr
}

fn dir(test: &str) -> PathBuf {
    common::work_dir("limits", test)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn a_film_too_large_for_memory_is_refused_with_its_estimate() {
    let e = refused(
        &["run", "narma10", "--backend", "llg", "--mesh", "4000"],
        &["mesh = 4000", "estimated memory", "llg_max_memory"],
    );
    // The estimate (about 10 GB for 4000 x 4000 cells) and the limit in force (the 4 GiB
    // default, or less on a machine with under 5.4 GB of memory).
    assert!(
        e.contains("GB for 4000 x 4000 cells") && e.contains("limit of"),
        "{e}"
    );
    // The limit is a setting: lowering it refuses the paper's film too.
    let d = dir("mesh");
    let cfg = d.join("small-limit.toml");
    std::fs::write(&cfg, "backend = \"llg\"\nllg_max_memory = 1000000\n").unwrap();
    refused(
        &["run", "narma10", "--config", s(&cfg)],
        &["mesh = 200", "llg_max_memory = 1000000 bytes"],
    );
}

fn counts_from_the_command_line_are_bounded() {
    refused(
        &["bench", "--runs", "100000000000"],
        &["--runs = 100000000000", "runs <= 1000"],
    );
    refused(
        &["bench", "record", "--memory-steps", "18446744073709551615"],
        &["--memory-steps = 18446744073709551615", "at most"],
    );
    let values: Vec<String> = (1..=101).map(|i| format!("{i}e-12")).collect();
    let values = values.join(",");
    refused(
        &[
            "sweep",
            "--task",
            "mc",
            "--param",
            "theta",
            "--values",
            &values,
            "--param2",
            "alpha",
            "--values2",
            &values,
            "--out",
            "/nonexistent-swrc",
        ],
        &["values x values2 = 101 x 101", "at most 10000 grid points"],
    );
}

fn an_include_fan_out_is_refused_while_reading_the_file() {
    let d = dir("fanout");
    // 2 includes per level, 30 levels: 2^31 - 2 includes if evaluated.
    for level in 0..30 {
        let text = if level == 29 {
            "launch: []\n".to_string()
        } else {
            let next = format!("level{}.yaml", level + 1);
            format!("launch:\n- include: {{file: {next}}}\n- include: {{file: {next}}}\n")
        };
        std::fs::write(d.join(format!("level{level}.yaml")), text).unwrap();
    }
    refused(
        &["launch", s(&d.join("level0.yaml"))],
        &["include number 257", "at most 256 includes"],
    );
    // A chain deeper than the depth cap is refused too.
    for level in 0..40 {
        let text = format!("launch:\n- include: {{file: chain{}.yaml}}\n", level + 1);
        std::fs::write(d.join(format!("chain{level}.yaml")), text).unwrap();
    }
    std::fs::write(d.join("chain40.yaml"), "launch: []\n").unwrap();
    refused(
        &["launch", s(&d.join("chain0.yaml"))],
        &["nests deeper than 32 files"],
    );
}

fn special_files_are_refused_as_config_include_and_params_file() {
    refused(
        &["run", "narma10", "--config", "/dev/zero"],
        &[
            "config /dev/zero",
            "character device",
            "expected a regular file",
        ],
    );
    let d = dir("special");
    let fifo = d.join("config.fifo");
    let c = std::ffi::CString::new(s(&fifo)).unwrap();
    // SAFETY: a valid NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    refused(
        &["run", "narma10", "--config", s(&fifo)],
        &["config.fifo", "is a FIFO"],
    );
    refused(&["run", "narma10", "--config", s(&d)], &["is a directory"]);
    let big = d.join("big.toml");
    std::fs::write(&big, "#".repeat((1 << 20) + 1)).unwrap();
    refused(
        &["run", "narma10", "--config", s(&big)],
        &["big.toml", "larger than 1048576 bytes"],
    );
    let include = d.join("include.yaml");
    std::fs::write(&include, "launch:\n- include: {file: /dev/zero}\n").unwrap();
    refused(
        &["launch", s(&include)],
        &["launch file /dev/zero", "character device"],
    );
    let from = d.join("from.yaml");
    std::fs::write(
        &from,
        "launch:\n- node: {pkg: swrc, exec: device, name: d, param: [{from: /dev/zero}]}\n",
    )
    .unwrap();
    refused(
        &["launch", s(&from)],
        &["params file /dev/zero", "character device"],
    );
    refused(&["launch", "/dev/zero"], &["launch file /dev/zero"]);
}

fn errors_about_a_file_name_its_place_and_never_echo_it() {
    let d = dir("echo");
    let passwd =
        "root:x:0:0:root:/root:/bin/bash\ndaemon:x:1:1:daemon:/usr/sbin:/usr/sbin/nologin\n";
    let fake = d.join("passwd");
    std::fs::write(&fake, passwd).unwrap();
    let include = d.join("include.yaml");
    std::fs::write(
        &include,
        format!("launch:\n- include: {{file: {}}}\n", s(&fake)),
    )
    .unwrap();
    let e = refused(
        &["launch", s(&include)],
        &["passwd", "line 1, column 1", "a string"],
    );
    assert!(!e.contains("root:x") && !e.contains("nologin"), "{e}");
    let e = refused(
        &["run", "narma10", "--config", s(&fake)],
        &["passwd", "line 1"],
    );
    assert!(!e.contains("root:x") && !e.contains("nologin"), "{e}");
}

fn a_schedule_whose_sum_wraps_is_refused() {
    let d = dir("schedule");
    // 2 x (2^63 - 1) + 1002 wraps to 1000 in 64 bits.
    let cfg = d.join("wrap.toml");
    std::fs::write(
        &cfg,
        "burn_in = 9223372036854775807\ntrain = 9223372036854775807\ntest = 1002\n",
    )
    .unwrap();
    refused(
        &["run", "narma10", "--config", s(&cfg)],
        &["burn_in = 9223372036854775807", "at most 10000000 steps"],
    );
    let cfg = d.join("sum.toml");
    std::fs::write(&cfg, "burn_in = 5000000\ntrain = 5000000\ntest = 1000\n").unwrap();
    refused(
        &["run", "narma10", "--config", s(&cfg)],
        &[
            "burn_in + train + test = 5000000 + 5000000 + 1000",
            "in all",
        ],
    );
}

fn nodes_refuse_a_wrapping_schedule_and_a_special_params_file_at_start_up() {
    let wrap = [
        "-p",
        "burn_in:=9223372036854775807",
        "-p",
        "train:=9223372036854775807",
        "-p",
        "test:=1002",
    ];
    for kind in ["device", "readout", "source"] {
        let mut args = vec!["node", kind, "--ros-args"];
        args.extend_from_slice(&wrap);
        refused(
            &args,
            &["burn_in = 9223372036854775807", "at most 10000000"],
        );
    }
    refused(
        &["node", "device", "--ros-args", "--params-file", "/dev/zero"],
        &["params file /dev/zero", "character device"],
    );
    refused(
        &["node", "readout", "--ros-args", "-p", "window:=-1"],
        &["window = -1", "0 <= window <= 1048576"],
    );
}

fn main() {
    common::run(vec![
        trial!(a_film_too_large_for_memory_is_refused_with_its_estimate),
        trial!(counts_from_the_command_line_are_bounded),
        trial!(an_include_fan_out_is_refused_while_reading_the_file),
        trial!(special_files_are_refused_as_config_include_and_params_file),
        trial!(errors_about_a_file_name_its_place_and_never_echo_it),
        trial!(a_schedule_whose_sum_wraps_is_refused),
        trial!(
            nodes_refuse_a_wrapping_schedule_and_a_special_params_file_at_start_up,
            dds_isolation
        ),
    ]);
}
