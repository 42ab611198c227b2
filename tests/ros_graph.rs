//! The swrc nodes as the ROS 2 graph tools see them, checked with an independent DDS stack
//! (a Cyclone DDS peer in Python, tests/interop/graph_peer.py):
//! `ros2 node list` (the `ros_discovery_info` topic) and `ros2 param get/set` (the
//! rcl_interfaces parameter services) against `swrc node device` / `swrc node readout`.
//!
//! DDS traffic must stay on this machine: the same isolation rules as tests/ros_interop.rs
//! (a network namespace, a loopback-only host, or SWRC_DDS_LOOPBACK_OK=1; ignored
//! elsewhere, with the reason, and a failure under SWRC_TEST_REQUIRE_PEERS=1).
//!
//! Needs `pip install cyclonedds` for the interpreter in SWRC_PYTHON (default `python3`).

use std::fs;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

use serde_json::{Value, json};

/// Longest a peer may run; each test stays well under a minute.
const PEER_LIMIT: Duration = Duration::from_secs(45);

mod common;
use common::{CYCLONEDDS, Proc, dds_isolation, python, start_node, trial};

const SMALL: [(&str, &str); 3] = [("np", "2"), ("nv", "4"), ("theta", "2e-10")];

/// The device node and the readout node (renamed `readout`) in `ns`.
fn start_pair(ns: &str, domain: u32, dir: &Path) -> (Proc, Proc) {
    let device = start_node("device", ns, None, domain, &SMALL, dir);
    let mut ro = SMALL.to_vec();
    ro.push(("task", "narma10"));
    let readout = start_node("readout", ns, Some("readout"), domain, &ro, dir);
    (device, readout)
}

/// Runs graph_peer.py `mode args...` and returns its result JSON; panics with all logs
/// on failure.
fn run_peer(
    mode: &str,
    args: &[String],
    domain: u32,
    dir: &Path,
    nodes: &mut [&mut Proc],
) -> Value {
    let outp = dir.join(format!("{mode}-out.json"));
    let mut cmd = Command::new(python());
    cmd.arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/graph_peer.py"))
        .args([mode, "--domain", &domain.to_string()])
        .args(args)
        .arg("--output")
        .arg(&outp)
        .env("PYTHONDONTWRITEBYTECODE", "1");
    common::finish_peer(
        &format!("graph_peer {mode}"),
        cmd,
        dir.join(format!("peer-{mode}.log")),
        &outp,
        PEER_LIMIT,
        nodes,
        |v| v.to_string(),
    )
}

fn nodes_are_listed_in_ros_discovery_info() {
    let dir = common::work_dir("ros_graph", "nodes");
    let domain = common::domain_id(87, 25, 0);
    let ns = format!("/swrc_graph{}_nodes", std::process::id());
    let (mut device, mut readout) = start_pair(&ns, domain, &dir);
    let want = [format!("{ns}/spinwave_device"), format!("{ns}/readout")];
    let mut args = vec!["--timeout".to_string(), "25".into()];
    for w in &want {
        args.extend(["--expect".to_string(), w.clone()]);
    }
    let res = run_peer(
        "nodes",
        &args,
        domain,
        &dir,
        &mut [&mut device, &mut readout],
    );
    let ctx = || format!("{res}\n{}\n{}", device.report(), readout.report());
    let nodes = res["nodes"].as_array().unwrap();
    for (w, name) in want.iter().zip(["spinwave_device", "readout"]) {
        let n = nodes
            .iter()
            .find(|n| n["fqn"] == w.as_str())
            .unwrap_or_else(|| panic!("{w} not in ros_discovery_info\n{}", ctx()));
        assert_eq!(n["namespace"], ns.as_str(), "{w}: namespace\n{}", ctx());
        assert_eq!(n["name"], name, "{w}: name\n{}", ctx());
        assert!(
            n["readers"].as_u64().unwrap_or(0) > 0 && n["writers"].as_u64().unwrap_or(0) > 0,
            "{w}: a node with topics lists its readers and writers\n{}",
            ctx()
        );
    }
    // One participant per node (one Context per node).
    let parts: std::collections::BTreeSet<&str> = nodes
        .iter()
        .filter(|n| want.iter().any(|w| n["fqn"] == w.as_str()))
        .filter_map(|n| n["participant"].as_str())
        .collect();
    assert_eq!(parts.len(), 2, "participants of the two nodes\n{}", ctx());
    for n in nodes {
        eprintln!(
            "ros_discovery_info: {} ({} readers, {} writers)",
            n["fqn"], n["readers"], n["writers"]
        );
    }
    drop((device, readout));
    let _ = fs::remove_dir_all(&dir); // logs are kept only when a check fails
}

/// The string in a one-value get_parameters reply (`[{type: 4, value}]`).
fn string_param(v: &Value) -> Option<&str> {
    let a = v.as_array()?;
    (a.len() == 1 && a[0]["type"] == 4)
        .then(|| a[0]["value"].as_str())
        .flatten()
}

fn readout_mode_switches_through_the_parameter_service() {
    let dir = common::work_dir("ros_graph", "params");
    let domain = common::domain_id(87, 25, 25);
    let ns = format!("/swrc_graph{}_params", std::process::id());
    let (mut device, mut readout) = start_pair(&ns, domain, &dir);
    let args: Vec<String> = ["--node", &format!("{ns}/readout"), "--ns", &ns]
        .iter()
        .map(|s| s.to_string())
        .chain(["--timeout".into(), "40".into()])
        .collect();
    let res = run_peer(
        "params",
        &args,
        domain,
        &dir,
        &mut [&mut device, &mut readout],
    );
    let ctx = || format!("{res}\n{}\n{}", device.report(), readout.report());

    assert_eq!(res["first_status_mode"], "auto", "mode at start\n{}", ctx());
    assert_eq!(
        string_param(&res["initial_mode_param"]),
        Some("auto"),
        "get_parameters(mode) at start\n{}",
        ctx()
    );
    assert_eq!(
        res["set_predict"],
        json!([{ "successful": true, "reason": "" }]),
        "set_parameters(mode=predict) reply\n{}",
        ctx()
    );
    assert_eq!(
        res["status_mode_after_predict"],
        "predict",
        "ReadoutStatus.mode after mode:=predict\n{}",
        ctx()
    );
    assert_eq!(
        string_param(&res["get_after_predict"]),
        Some("predict"),
        "get_parameters(mode) after mode:=predict\n{}",
        ctx()
    );
    // An invalid mode is refused with its reason, and the parameter keeps its value.
    let refused = &res["set_invalid"][0];
    assert_eq!(
        refused["successful"],
        false,
        "set_parameters(mode=fly) reply\n{}",
        ctx()
    );
    assert!(
        refused["reason"]
            .as_str()
            .is_some_and(|r| r.contains("fly") && r.contains("predict")),
        "the refusal names the value and the allowed modes\n{}",
        ctx()
    );
    assert_eq!(
        string_param(&res["get_after_invalid"]),
        Some("predict"),
        "get_parameters(mode) after mode:=fly\n{}",
        ctx()
    );
    let after: Vec<&Value> = res["status_modes_after_invalid"]
        .as_array()
        .unwrap()
        .iter()
        .collect();
    assert!(
        !after.is_empty() && after.iter().all(|m| *m == "predict"),
        "ReadoutStatus.mode after mode:=fly: {after:?}\n{}",
        ctx()
    );

    let ro_log = fs::read_to_string(&readout.log).unwrap_or_default();
    let ignored = ro_log
        .lines()
        .filter(|l| l.contains("ignored mode change"))
        .count();
    let rosout: Vec<&Value> = res["rosout"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|l| l["name"].as_str().is_some_and(|n| n.contains("readout")))
        .collect();
    eprintln!(
        "mode:=predict: reply {}, status followed in {} s",
        res["set_predict"], res["seconds_to_predict"]
    );
    eprintln!(
        "mode:=fly: reply {}, get_parameters(mode) then {}, status modes {:?}",
        res["set_invalid"], res["get_after_invalid"], after
    );
    eprintln!(
        "readout node log: {ignored} 'ignored mode change' line(s); /rosout: {} line(s) from \
         it, {} rosout writer(s) matched",
        rosout.len(),
        res["rosout_writers_matched"]
    );
    drop((device, readout));
    let _ = fs::remove_dir_all(&dir); // logs are kept only when a check fails
}

fn main() {
    common::run(vec![
        trial!(
            nodes_are_listed_in_ros_discovery_info,
            dds_isolation,
            CYCLONEDDS
        ),
        trial!(
            readout_mode_switches_through_the_parameter_service,
            dds_isolation,
            CYCLONEDDS
        ),
    ]);
}
