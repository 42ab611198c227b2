//! Network safety at the socket level, and the graph across hosts, with two network
//! namespaces ("hosts") that the test creates and removes.
//!
//! - Default range: `swrc node device` in A, an independent Cyclone DDS peer in B on the
//!   link: the peer discovers no swrc participant, while the same peer does discover a swrc
//!   device started with `ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET` (the check can fail), and a
//!   loopback-configured peer in A discovers the default one (it is alive). Every UDP socket
//!   of the default device is bound to 127.0.0.1 or to the multicast group with
//!   `IP_MULTICAST_ALL` off, and its group membership is on `lo` only.
//! - `SUBNET` on both sides: the NARMA10 graph split across A (device) and B (source and
//!   readout) scores the offline nrmse, over a veth and over a user-space link with a 2 ms
//!   delay and 5 % seeded loss.
//! - One host whose loopback has no multicast: discovery still works (unicast SPDP to
//!   127.0.0.1).
//!
//! Needs root and iproute2 (`ip netns`); ignored with the reason elsewhere, and a failure
//! then under SWRC_TEST_REQUIRE_PEERS=1. Every DDS process runs inside a namespace the test
//! created, so these tests need no isolation of their own.

mod common;

use common::{CYCLONEDDS, PYTHON, Proc, python, trial, work_dir};
use serde_json::Value;
use std::fs;
use std::net::Ipv4Addr;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};
use swrc::config::RunConfig;
use swrc::tasks::experiment::run_narma10;

const SUITE: &str = "ros_netns";
/// The RTPS multicast group (`239.255.0.1`) as `/proc/net/igmp` prints it.
const GROUP_IGMP_HEX: &str = "0100FFEF";
const GROUP: Ipv4Addr = Ipv4Addr::new(239, 255, 0, 1);

/// Why namespaces can be made here, or why not (probed once: root, iproute2, and a
/// namespace made and removed, which fails in a container without CAP_SYS_ADMIN).
fn netns_possible() -> Result<String, String> {
    static PROBE: OnceLock<Result<String, String>> = OnceLock::new();
    PROBE
        .get_or_init(|| {
            let status = fs::read_to_string("/proc/self/status").unwrap_or_default();
            let euid = status
                .lines()
                .find_map(|l| l.strip_prefix("Uid:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .unwrap_or("?")
                .to_string();
            if euid != "0" {
                return Err(format!(
                    "needs root to create network namespaces; the effective uid is {euid}"
                ));
            }
            let version = match Command::new("ip").arg("-V").output() {
                Ok(o) if o.status.success() => {
                    String::from_utf8_lossy(&o.stdout).trim().to_string()
                }
                Ok(o) => {
                    return Err(format!(
                        "`ip -V` failed: {}",
                        String::from_utf8_lossy(&o.stderr)
                    ));
                }
                Err(e) => return Err(format!("needs iproute2 (`ip`): {e}")),
            };
            let name = format!("swrc-ntprobe{}", std::process::id());
            let made = Command::new("ip")
                .args(["netns", "add", &name])
                .output()
                .map_err(|e| format!("`ip netns add` cannot run: {e}"))?;
            let _ = Command::new("ip").args(["netns", "del", &name]).output();
            if !made.status.success() {
                return Err(format!(
                    "cannot create a network namespace: {}",
                    String::from_utf8_lossy(&made.stderr).trim()
                ));
            }
            Ok(version)
        })
        .clone()
}

/// Why the impaired link's TUN devices can be made here, or why not.
fn tun_possible() -> Result<String, String> {
    if Path::new("/dev/net/tun").exists() {
        Ok("/dev/net/tun".into())
    } else {
        Err("needs /dev/net/tun (CONFIG_TUN) for the impaired link".into())
    }
}

fn ip(args: &[&str]) {
    let out = Command::new("ip").args(args).output().expect("ip runs");
    assert!(
        out.status.success(),
        "ip {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Output of `cmd` run inside namespace `ns`.
fn in_ns(ns: &str, cmd: &[&str]) -> String {
    let out = Command::new("ip")
        .args(["netns", "exec", ns])
        .args(cmd)
        .output()
        .expect("ip netns exec runs");
    assert!(
        out.status.success(),
        "in {ns}: {}: {}",
        cmd.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// A network namespace, deleted on drop (also when the test panics).
struct Netns {
    name: String,
}

impl Netns {
    /// A new namespace with `lo` up; multicast on `lo` when `lo_multicast`.
    fn new(name: String, lo_multicast: bool) -> Netns {
        let _ = Command::new("ip").args(["netns", "del", &name]).output();
        ip(&["netns", "add", &name]);
        let ns = Netns { name };
        ip(&["-n", &ns.name, "link", "set", "lo", "up"]);
        if lo_multicast {
            ip(&["-n", &ns.name, "link", "set", "lo", "multicast", "on"]);
        }
        ns
    }
}

impl Drop for Netns {
    fn drop(&mut self) {
        let _ = Command::new("ip")
            .args(["netns", "del", &self.name])
            .output();
    }
}

static SERIAL: AtomicU32 = AtomicU32::new(0);

/// A per-run unique tag (names of namespaces and devices, the test subnet's third octet).
fn unique() -> (String, u32) {
    let n = SERIAL.fetch_add(1, Ordering::SeqCst);
    let pid = std::process::id();
    (format!("{}{n}", pid % 100_000), (pid * 8 + n) % 250 + 1)
}

/// Two namespaces ("hosts") A and B joined by a link on 10.254.N.0/24: A is .1, B is .2.
struct Hosts {
    a: Netns,
    b: Netns,
    dev_a: String,
    addr_a: Ipv4Addr,
    /// The user-space link process, when the link is impaired (killed before the
    /// namespaces go).
    link: Option<Proc>,
    link_stats: Option<PathBuf>,
}

impl Drop for Hosts {
    fn drop(&mut self) {
        if let Some(mut l) = self.link.take() {
            let _ = Command::new("kill")
                .args(["-TERM", &l.child.id().to_string()])
                .status();
            let _ = l.wait_for(Duration::from_secs(2));
        }
    }
}

impl Hosts {
    fn namespaces() -> (Netns, Netns, String, u32) {
        let (tag, octet) = unique();
        let a = Netns::new(format!("swrc-nt{tag}a"), true);
        let b = Netns::new(format!("swrc-nt{tag}b"), true);
        (a, b, tag, octet)
    }

    /// Joined by a veth pair, with the multicast route on the veth.
    fn veth() -> Hosts {
        let (a, b, tag, octet) = Self::namespaces();
        let (dev_a, dev_b) = (format!("vt{tag}a"), format!("vt{tag}b"));
        ip(&[
            "-n", &a.name, "link", "add", &dev_a, "type", "veth", "peer", "name", &dev_b, "netns",
            &b.name,
        ]);
        Hosts::addressed(a, b, dev_a, &dev_b, octet, None, None)
    }

    /// Joined by TUN devices and a user-space link that delays every packet by
    /// `delay_ms` and drops each with probability `loss` (seeded).
    fn impaired(dir: &Path, delay_ms: f64, loss: f64, seed: u64) -> Hosts {
        let (a, b, tag, octet) = Self::namespaces();
        let (dev_a, dev_b) = (format!("tn{tag}a"), format!("tn{tag}b"));
        let ready = dir.join("link.ready");
        let stats = dir.join("link.json");
        let mut cmd = Command::new(python());
        cmd.arg(interop("netns_link.py")).args([
            "--ns-a",
            &a.name,
            "--tun-a",
            &dev_a,
            "--ns-b",
            &b.name,
            "--tun-b",
            &dev_b,
            "--delay-ms",
            &delay_ms.to_string(),
            "--loss",
            &loss.to_string(),
            "--seed",
            &seed.to_string(),
        ]);
        cmd.arg("--ready").arg(&ready).arg("--stats").arg(&stats);
        let mut link = Proc::spawn("netns_link", cmd, dir.join("link.log"));
        let t0 = Instant::now();
        while !ready.exists() {
            assert!(
                link.still_running(),
                "the link did not start\n{}",
                link.report()
            );
            assert!(
                t0.elapsed() < Duration::from_secs(10),
                "the link is not ready"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        Hosts::addressed(a, b, dev_a, &dev_b, octet, Some(link), Some(stats))
    }

    fn addressed(
        a: Netns,
        b: Netns,
        dev_a: String,
        dev_b: &str,
        octet: u32,
        link: Option<Proc>,
        link_stats: Option<PathBuf>,
    ) -> Hosts {
        let addr_a = Ipv4Addr::new(10, 254, octet as u8, 1);
        for (ns, dev, host) in [(&a, dev_a.as_str(), 1), (&b, dev_b, 2)] {
            let cidr = format!("10.254.{octet}.{host}/24");
            ip(&["-n", &ns.name, "addr", "add", &cidr, "dev", dev]);
            ip(&["-n", &ns.name, "link", "set", dev, "up"]);
            ip(&["-n", &ns.name, "route", "add", "224.0.0.0/4", "dev", dev]);
        }
        Hosts {
            a,
            b,
            dev_a,
            addr_a,
            link,
            link_stats,
        }
    }
}

fn interop(file: &str) -> String {
    format!("{}/tests/interop/{file}", env!("CARGO_MANIFEST_DIR"))
}

/// How the DDS range variables are set for a process.
#[derive(Clone, Copy)]
enum Range {
    /// Neither variable set (the default, LOCALHOST).
    Default,
    /// `ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`.
    Subnet,
    /// `ROS_LOCALHOST_ONLY=1`, overriding `ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`.
    LocalhostOnly,
}

/// `swrc node <kind> --ros-args -r __ns:=<ns> -p k:=v ...` inside namespace `netns`.
fn node(
    netns: &str,
    kind: &str,
    ns: &str,
    domain: u32,
    range: Range,
    params: &[(&str, String)],
    dir: &Path,
    label: &str,
) -> Proc {
    let mut cmd = Command::new("ip");
    cmd.args(["netns", "exec", netns, env!("CARGO_BIN_EXE_swrc")]);
    cmd.args(["node", kind, "--ros-args", "-r", &format!("__ns:={ns}")]);
    for (k, v) in params {
        cmd.args(["-p", &format!("{k}:={v}")]);
    }
    cmd.env("ROS_DOMAIN_ID", domain.to_string())
        .env_remove("ROS_AUTOMATIC_DISCOVERY_RANGE")
        .env_remove("ROS_LOCALHOST_ONLY")
        .env(
            "RUST_LOG",
            std::env::var("RUST_LOG").unwrap_or_else(|_| "warn".into()),
        );
    match range {
        Range::Default => {}
        Range::Subnet => {
            cmd.env("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET");
        }
        Range::LocalhostOnly => {
            cmd.env("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET")
                .env("ROS_LOCALHOST_ONLY", "1");
        }
    }
    Proc::spawn(label, cmd, dir.join(format!("{label}.log")))
}

/// The Cyclone DDS participant counter in namespace `netns`; `config` is a Cyclone XML
/// file (None: Cyclone's default, the namespace's link).
fn peer(
    netns: &str,
    domain: u32,
    seconds: f64,
    until_rustdds: u32,
    config: Option<&str>,
    dir: &Path,
    label: &str,
) -> (Proc, PathBuf) {
    let out = dir.join(format!("{label}.json"));
    let mut cmd = Command::new("ip");
    cmd.args(["netns", "exec", netns, &python(), &interop("netns_peer.py")]);
    cmd.args([
        "--domain",
        &domain.to_string(),
        "--seconds",
        &seconds.to_string(),
    ]);
    cmd.args(["--until-rustdds", &until_rustdds.to_string()]);
    cmd.arg("--output").arg(&out);
    cmd.env("PYTHONDONTWRITEBYTECODE", "1");
    match config {
        Some(c) => cmd.env("CYCLONEDDS_URI", format!("file://{c}")),
        None => cmd.env_remove("CYCLONEDDS_URI"),
    };
    (
        Proc::spawn(label, cmd, dir.join(format!("{label}.log"))),
        out,
    )
}

/// Waits for a peer and returns its JSON.
fn peer_result(p: &mut Proc, out: &Path, limit: Duration, ctx: &[&Proc]) -> Value {
    let code = p.wait_for(limit);
    let logs = || {
        let mut s = p.report();
        for c in ctx {
            s.push('\n');
            s.push_str(&c.report());
        }
        s
    };
    assert_eq!(code, Some(0), "{} failed\n{}", p.name, logs());
    serde_json::from_slice(&fs::read(out).unwrap())
        .unwrap_or_else(|e| panic!("{}: bad JSON ({e})\n{}", p.name, logs()))
}

/// The IPv4 UDP sockets of process `pid` with their options (tests/interop/netns_sockets.py).
fn sockets_of(pid: u32) -> Vec<Value> {
    let out = Command::new(python())
        .arg(interop("netns_sockets.py"))
        .args(["--pid", &pid.to_string()])
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "netns_sockets.py: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("netns_sockets.py writes JSON")
}

/// `(local address, port)` of every UDP socket that `ss -uanp` in `netns` lists for `pid`.
fn ss_sockets(netns: &str, pid: u32) -> (Vec<(String, u16)>, String) {
    let text = in_ns(netns, &["ss", "-uanp"]);
    let needle = format!("pid={pid},");
    let socks = text
        .lines()
        .filter(|l| l.contains(&needle))
        .map(|l| {
            let local = l
                .split_whitespace()
                .nth(3)
                .unwrap_or_else(|| panic!("ss line without a local address: {l}"));
            let (addr, port) = local
                .rsplit_once(':')
                .unwrap_or_else(|| panic!("ss local address without a port: {l}"));
            (addr.to_string(), port.parse().expect("ss port is a number"))
        })
        .collect();
    (socks, text)
}

/// Interfaces on which `/proc/net/igmp` in `netns` lists the RTPS multicast group.
fn group_interfaces(netns: &str) -> (Vec<String>, String) {
    let text = in_ns(netns, &["cat", "/proc/net/igmp"]);
    let mut dev = String::new();
    let mut found = Vec::new();
    for line in text.lines().skip(1) {
        if line.starts_with(|c: char| c.is_ascii_digit()) {
            // "1\tlo        :     2      V3"
            dev = line
                .split_whitespace()
                .nth(1)
                .unwrap_or_default()
                .trim_end_matches(':')
                .to_string();
        } else if line.split_whitespace().next() == Some(GROUP_IGMP_HEX) {
            found.push(dev.clone());
        }
    }
    (found, text)
}

/// Asserts that every socket of `p` accepts only loopback traffic and sends only on
/// loopback; returns the ss listing for the record.
fn assert_loopback_sockets(netns: &str, p: &mut Proc, veth_addr: Ipv4Addr) -> String {
    let pid = p.child.id();
    // The participant opens its sockets at start; wait until ss lists them.
    let t0 = Instant::now();
    let (mut socks, mut text) = ss_sockets(netns, pid);
    while socks.len() < 5 && t0.elapsed() < Duration::from_secs(10) {
        assert!(p.still_running(), "{} exited\n{}", p.name, p.report());
        std::thread::sleep(Duration::from_millis(100));
        (socks, text) = ss_sockets(netns, pid);
    }
    // Listeners 7400/7401 (multicast), 7410+2i/7411+2i (unicast), the sender.
    assert!(
        socks.len() >= 5,
        "{} has {} UDP sockets, expected at least 5 (ss -uanp):\n{text}",
        p.name,
        socks.len()
    );
    for (addr, port) in &socks {
        let ok = addr == "127.0.0.1" || addr == &GROUP.to_string();
        assert!(
            ok && addr != &veth_addr.to_string(),
            "{} has a UDP socket on {addr}:{port}, not on loopback (ss -uanp):\n{text}",
            p.name
        );
    }
    assert!(
        socks.iter().any(|(a, _)| a == "127.0.0.1"),
        "no unicast socket on 127.0.0.1:\n{text}"
    );
    assert!(
        socks.iter().any(|(a, _)| a == &GROUP.to_string()),
        "no multicast listener bound to the group:\n{text}"
    );
    // The options behind those addresses, read from the process's own sockets.
    let opts = sockets_of(pid);
    assert_eq!(
        opts.len(),
        socks.len(),
        "socket lists differ: {opts:?} vs {socks:?}"
    );
    for s in &opts {
        let addr = s["addr"].as_str().unwrap();
        if addr == GROUP.to_string() {
            assert_eq!(
                s["multicast_all"].as_i64(),
                Some(0),
                "multicast listener with IP_MULTICAST_ALL on: {s}"
            );
        }
        let mc_if = s["multicast_if"].as_str().unwrap();
        assert!(
            mc_if == "127.0.0.1" || mc_if == "0.0.0.0",
            "a socket sends multicast on {mc_if}: {s}"
        );
    }
    assert!(
        opts.iter().any(|s| s["multicast_if"] == "127.0.0.1"),
        "no sender with IP_MULTICAST_IF = 127.0.0.1: {opts:?}"
    );
    format!("{text}\n{}", serde_json::to_string(&opts).unwrap())
}

fn default_range_is_invisible_across_the_link() {
    let test = "default_range_is_invisible_across_the_link";
    let dir = work_dir(SUITE, "default");
    let hosts = Hosts::veth();
    let (a, b) = (hosts.a.name.as_str(), hosts.b.name.as_str());
    let (d_local, d_subnet) = (11, 12);
    let device_params = [("backend", "response".to_string())];
    let mut dev = node(
        a,
        "device",
        "/nt",
        d_local,
        Range::Default,
        &device_params,
        &dir,
        "device",
    );
    let mut dev_lo = node(
        a,
        "device",
        "/nt2",
        d_local,
        Range::LocalhostOnly,
        &device_params,
        &dir,
        "device-lo-only",
    );

    // Alive and discoverable on loopback: a loopback-configured peer in A sees both.
    let lo_cfg = interop("cyclone-loopback.xml");
    let (mut p_lo, out_lo) = peer(a, d_local, 15.0, 2, Some(&lo_cfg), &dir, "peer-a-lo");
    let seen_lo = peer_result(
        &mut p_lo,
        &out_lo,
        Duration::from_secs(25),
        &[&dev, &dev_lo],
    );
    assert_eq!(
        seen_lo["rustdds"].as_u64(),
        Some(2),
        "loopback peer in A: {seen_lo}"
    );

    // Socket level, before anything else in A joins a group on the link.
    let ss_dev = assert_loopback_sockets(a, &mut dev, hosts.addr_a);
    assert_loopback_sockets(a, &mut dev_lo, hosts.addr_a);
    let (joined, igmp) = group_interfaces(a);
    assert!(
        joined.iter().all(|d| d == "lo") && joined.contains(&"lo".to_string()),
        "239.255.0.1 joined on {joined:?}, expected lo only:\n{igmp}"
    );
    assert!(!joined.contains(&hosts.dev_a));
    eprintln!("{test}: ss -uanp and socket options of the default device:\n{ss_dev}");

    // Across the link. A Cyclone peer in A on the link joins the group there, so a group
    // packet from B is accepted by A's kernel: only IP_MULTICAST_ALL off keeps it from the
    // devices' sockets. The control: a SUBNET device in A on another domain.
    let mut dev_subnet = node(
        a,
        "device",
        "/nt3",
        d_subnet,
        Range::Subnet,
        &device_params,
        &dir,
        "device-subnet",
    );
    let (mut p_a, out_a) = peer(a, d_local, 6.0, 0, None, &dir, "peer-a-link");
    let (mut p_b, out_b) = peer(b, d_local, 6.0, 0, None, &dir, "peer-b");
    let (mut p_b2, out_b2) = peer(b, d_subnet, 15.0, 1, None, &dir, "peer-b-subnet");
    let ctx = [&dev, &dev_lo, &dev_subnet];
    let seen_b = peer_result(&mut p_b, &out_b, Duration::from_secs(20), &ctx);
    let seen_a = peer_result(&mut p_a, &out_a, Duration::from_secs(20), &ctx);
    let seen_b2 = peer_result(&mut p_b2, &out_b2, Duration::from_secs(25), &ctx);
    eprintln!(
        "{test}: peer in B (default range devices in A): {} participants, {} RustDDS; \
         peer in B (SUBNET device in A): {} RustDDS after {} s; loopback peer in A: {} RustDDS",
        seen_b["count"],
        seen_b["rustdds"],
        seen_b2["rustdds"],
        seen_b2["first_rustdds_after_s"],
        seen_lo["rustdds"]
    );
    assert_eq!(
        seen_b["rustdds"].as_u64(),
        Some(0),
        "a default-range swrc participant was discovered across the link: {seen_b}"
    );
    assert!(
        seen_b["count"].as_u64() >= Some(1),
        "the peer in B did not see the Cyclone peer in A: the link carries no discovery \
         ({seen_b}; A: {seen_a})"
    );
    assert_eq!(
        seen_b2["rustdds"].as_u64(),
        Some(1),
        "the SUBNET device was not discovered across the link: {seen_b2}"
    );
    for p in [&mut dev, &mut dev_lo, &mut dev_subnet] {
        assert!(p.still_running(), "{} exited\n{}", p.name, p.report());
    }
}

fn small_narma(burn_in: usize, train: usize, test: usize) -> RunConfig {
    RunConfig {
        burn_in,
        train,
        test,
        seed: 3,
        ..Default::default()
    }
}

/// The NARMA10 graph of launch_configs/narma10.yaml as separate processes: the device in
/// `device_ns`, the source and readout in `rest_ns`. Returns the readout's JSON result
/// and the wall time.
fn split_graph(
    device_ns: &str,
    rest_ns: &str,
    domain: u32,
    range: Range,
    cfg: &RunConfig,
    dir: &Path,
    limit: Duration,
) -> (Value, Duration) {
    let ns = format!("/split_{}", std::process::id());
    let shared: Vec<(&str, String)> = vec![
        ("seed", cfg.seed.to_string()),
        ("np", cfg.np.to_string()),
        ("nv", cfg.nv.to_string()),
        ("theta", format!("{:.6e}", cfg.theta)),
    ];
    let schedule: Vec<(&str, String)> = vec![
        ("seed", cfg.seed.to_string()),
        ("burn_in", cfg.burn_in.to_string()),
        ("train", cfg.train.to_string()),
        ("test", cfg.test.to_string()),
    ];
    let mut dev_p = shared.clone();
    dev_p.push(("backend", cfg.backend.to_string()));
    let mut ro_p = shared.clone();
    ro_p.extend([
        ("task", "narma10".to_string()),
        ("solver", "lstsq".to_string()),
        ("exit_when_done", "true".to_string()),
        ("burn_in", cfg.burn_in.to_string()),
        ("train", cfg.train.to_string()),
        ("test", cfg.test.to_string()),
    ]);
    let mut src_p = schedule;
    src_p.extend([
        ("task", "narma10".to_string()),
        ("wait_for_recorder", "false".to_string()),
        ("rate", "0.0".to_string()),
    ]);
    let t0 = Instant::now();
    let mut device = node(
        device_ns, "device", &ns, domain, range, &dev_p, dir, "device",
    );
    let mut readout = node(
        rest_ns, "readout", &ns, domain, range, &ro_p, dir, "readout",
    );
    let mut source = node(rest_ns, "source", &ns, domain, range, &src_p, dir, "source");
    let code = readout.wait_for(limit);
    let wall = t0.elapsed();
    let logs = || {
        format!(
            "{}\n{}\n{}",
            readout.report(),
            device.report(),
            source.report()
        )
    };
    assert_eq!(
        code,
        Some(0),
        "the readout did not finish cleanly\n{}",
        logs()
    );
    let result = fs::read_to_string(&readout.log)
        .unwrap_or_default()
        .lines()
        .rev()
        .find_map(|l| {
            serde_json::from_str::<Value>(l)
                .ok()
                .filter(|v| v.get("nrmse").is_some())
        })
        .unwrap_or_else(|| panic!("no JSON result from the readout\n{}", logs()));
    let _ = source.wait_for(Duration::from_secs(5));
    let running = device.still_running();
    assert!(
        running,
        "the device exited\n{}\n{}\n{}",
        readout.report(),
        device.report(),
        source.report()
    );
    (result, wall)
}

fn assert_offline(test: &str, live: &Value, cfg: &RunConfig) {
    let offline = run_narma10(&cfg.clone().validated().unwrap())
        .unwrap()
        .nrmse;
    let nrmse = live["nrmse"].as_f64().unwrap();
    eprintln!("{test}: split graph nrmse {nrmse:.12}, offline {offline:.12}");
    assert!(
        (nrmse - offline).abs() < 1e-9,
        "{test}: split graph {nrmse}, offline {offline}: {live}"
    );
    assert_eq!(
        live["predictions"].as_u64(),
        Some(cfg.test as u64),
        "{live}"
    );
    assert_eq!(live["gaps"].as_u64(), Some(0), "{live}");
    assert_eq!(live["rejected"].as_u64(), Some(0), "{live}");
}

fn subnet_graph_split_across_hosts_scores_the_offline_nrmse() {
    let test = "subnet_graph_split_across_hosts_scores_the_offline_nrmse";
    let dir = work_dir(SUITE, "split");
    let hosts = Hosts::veth();
    let cfg = small_narma(200, 1500, 800);
    let (live, wall) = split_graph(
        &hosts.a.name,
        &hosts.b.name,
        21,
        Range::Subnet,
        &cfg,
        &dir,
        Duration::from_secs(40),
    );
    eprintln!("{test}: veth, wall {:.2} s", wall.as_secs_f64());
    assert_offline(test, &live, &cfg);
}

fn subnet_graph_split_over_a_lossy_delayed_link_loses_nothing() {
    let test = "subnet_graph_split_over_a_lossy_delayed_link_loses_nothing";
    let dir = work_dir(SUITE, "impaired");
    let mut hosts = Hosts::impaired(&dir, 2.0, 0.05, 7);
    let cfg = small_narma(100, 600, 300);
    let (live, wall) = split_graph(
        &hosts.a.name,
        &hosts.b.name,
        31,
        Range::Subnet,
        &cfg,
        &dir,
        Duration::from_secs(60),
    );
    // The link's own count of what it dropped: the impairment was exercised.
    let mut link = hosts.link.take().unwrap();
    let _ = Command::new("kill")
        .args(["-TERM", &link.child.id().to_string()])
        .status();
    let _ = link.wait_for(Duration::from_secs(5));
    let stats: Value = serde_json::from_slice(
        &fs::read(hosts.link_stats.as_ref().unwrap()).expect("link statistics"),
    )
    .unwrap();
    eprintln!(
        "{test}: 2 ms delay, 5 % loss (seed 7), wall {:.2} s, link {stats}",
        wall.as_secs_f64()
    );
    let dropped =
        stats["a_to_b"]["dropped"].as_u64().unwrap() + stats["b_to_a"]["dropped"].as_u64().unwrap();
    let read =
        stats["a_to_b"]["read"].as_u64().unwrap() + stats["b_to_a"]["read"].as_u64().unwrap();
    assert!(
        read > 1000 && dropped * 100 > read * 2,
        "the link carried {read} packets and dropped {dropped}: not the impaired case"
    );
    assert_offline(test, &live, &cfg);
}

fn one_host_without_loopback_multicast_still_discovers() {
    let test = "one_host_without_loopback_multicast_still_discovers";
    let dir = work_dir(SUITE, "nomulticast");
    let (tag, _) = unique();
    let host = Netns::new(format!("swrc-nt{tag}u"), false);
    let cfg = small_narma(100, 600, 300);
    let (live, wall) = split_graph(
        &host.name,
        &host.name,
        41,
        Range::Default,
        &cfg,
        &dir,
        Duration::from_secs(40),
    );
    eprintln!("{test}: wall {:.2} s", wall.as_secs_f64());
    assert_offline(test, &live, &cfg);
}

fn main() {
    common::run(vec![
        trial!(
            default_range_is_invisible_across_the_link,
            netns_possible,
            CYCLONEDDS
        ),
        trial!(
            subnet_graph_split_across_hosts_scores_the_offline_nrmse,
            netns_possible
        ),
        trial!(
            subnet_graph_split_over_a_lossy_delayed_link_loses_nothing,
            netns_possible,
            tun_possible,
            PYTHON
        ),
        trial!(
            one_host_without_loopback_multicast_still_discovers,
            netns_possible
        ),
    ]);
}
