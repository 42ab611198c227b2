//! Interop of the swrc ROS 2 nodes with an independent DDS stack: a Cyclone DDS peer in
//! Python (tests/interop/peer.py) talks to `swrc node device` / `swrc node readout` over
//! the wire, and the results are checked against the library run offline.
//!
//! DDS traffic must stay on this machine. The tests run only where the network is isolated:
//! a network namespace (e.g. `ip netns exec swrc-ci cargo test ...` with loopback multicast
//! on), a host whose only interface is loopback, or with SWRC_DDS_LOOPBACK_OK=1 to rely on
//! loopback-bound DDS (the nodes' default and the peer's Cyclone config). Elsewhere they are
//! ignored, with the reason, except under SWRC_TEST_REQUIRE_PEERS=1, where that is a failure.
//!
//! Needs `pip install cyclonedds` for the interpreter in SWRC_PYTHON (default `python3`).

use std::fs;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

use serde_json::{Value, json};
use swrc::config::RunConfig;
use swrc::device::ContactStates;
use swrc::device::factory::build_device;
use swrc::tasks::experiment::uniform_series;
use swrc::tasks::narma;

const PEER_LIMIT: Duration = Duration::from_secs(60);

mod common;
use common::{CYCLONEDDS, Proc, dds_isolation, python, start_node, trial};

/// Runs peer.py `mode` and returns its result JSON; panics with all logs on failure.
fn run_peer(
    mode: &str,
    ns: &str,
    domain: u32,
    input: &Value,
    dir: &Path,
    nodes: &mut [&mut Proc],
) -> Value {
    let inp = dir.join(format!("{mode}-in.json"));
    let outp = dir.join(format!("{mode}-out.json"));
    fs::write(&inp, serde_json::to_vec(input).unwrap()).unwrap();
    let mut cmd = Command::new(python());
    cmd.arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/peer.py"))
        .args([
            mode,
            "--domain",
            &domain.to_string(),
            "--ns",
            ns,
            "--timeout",
            "50",
        ])
        .arg("--input")
        .arg(&inp)
        .arg("--output")
        .arg(&outp)
        .env("PYTHONDONTWRITEBYTECODE", "1");
    common::finish_peer(
        &format!("peer {mode}"),
        cmd,
        dir.join(format!("peer-{mode}.log")),
        &outp,
        PEER_LIMIT,
        nodes,
        summarize,
    )
}

/// The result without the bulky arrays, for failure messages.
fn summarize(v: &Value) -> String {
    let mut v = v.clone();
    if let Some(r) = v.get_mut("readouts").and_then(Value::as_object_mut) {
        let steps: Vec<String> = r.keys().cloned().collect();
        *v.get_mut("readouts").unwrap() = json!({ "steps": steps });
    }
    if let Some(p) = v.get_mut("predictions").and_then(Value::as_array_mut) {
        let steps: Vec<Value> = p.iter().map(|x| x["step"].clone()).collect();
        *v.get_mut("predictions").unwrap() = json!({ "steps": steps });
    }
    v.to_string()
}

fn small_config() -> RunConfig {
    RunConfig {
        np: 2,
        nv: 4,
        theta: 2e-10,
        seed: 1,
        ..RunConfig::default()
    }
}

fn base_params(cfg: &RunConfig) -> Vec<(&'static str, String)> {
    vec![
        ("np", cfg.np.to_string()),
        ("nv", cfg.nv.to_string()),
        ("theta", format!("{:e}", cfg.theta)),
        ("seed", cfg.seed.to_string()),
    ]
}

fn u(v: &Value, key: &str) -> u64 {
    v[key]
        .as_u64()
        .unwrap_or_else(|| panic!("status field {key} missing or not an integer: {v}"))
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| x.as_f64().unwrap_or(f64::NAN))
        .collect()
}

fn cyclone_peer_drives_device_node() {
    let cfg = small_config();
    let (np, nv) = (cfg.np, cfg.nv);
    let n_steps = 24;
    let bad_after = 10;
    // Currents of the reservoir's range: masked input in [0, 0.5) times 2 jc (~1e11 A/m^2).
    let raw = narma::uniform_input(n_steps * nv * np, 0.0, 0.5, 7);
    let waves: Vec<Vec<f64>> = raw
        .chunks(nv * np)
        .map(|c| c.iter().map(|x| x * cfg.current_per_input()).collect())
        .collect();
    assert!(waves[0].iter().any(|&j| j > 1e10));

    let dir = common::work_dir("ros_interop", "device");
    let domain = common::domain_id(37, 50, 0);
    let ns = format!("/swrc_it{}_dev", std::process::id());
    let mut node = start_node("device", &ns, None, domain, &base_params(&cfg), &dir);
    let input = json!({
        "contacts": np,
        "slot_duration": cfg.theta,
        "waveforms": waves,
        "bad_after": bad_after,
    });
    let res = run_peer("device", &ns, domain, &input, &dir, &mut [&mut node]);
    let ctx = || format!("{}\n{}", summarize(&res), node.report());

    // Offline: the same device, the same good steps, in order.
    let (mut dev, _) = build_device(&cfg.clone().validated().unwrap()).unwrap();
    let mut states = ContactStates::new(np);
    let readouts = res["readouts"].as_object().unwrap();
    assert!(
        res["duplicates"].as_array().unwrap().is_empty(),
        "readouts published twice for steps {}\n{}",
        res["duplicates"],
        ctx()
    );
    let mut steps: Vec<u64> = readouts.keys().map(|k| k.parse().unwrap()).collect();
    steps.sort_unstable();
    assert_eq!(
        steps,
        (0..n_steps as u64).collect::<Vec<_>>(),
        "one readout per good step, including those sent after the malformed ones\n{}",
        ctx()
    );
    let mut worst = 0.0f64;
    for (n, w) in waves.iter().enumerate() {
        dev.process(w, &mut states).unwrap();
        let r = &readouts[&n.to_string()];
        assert_eq!(r["step"].as_u64(), Some(n as u64));
        assert_eq!(
            r["contacts"].as_u64(),
            Some(np as u64),
            "step {n}: contacts"
        );
        for (key, want) in [
            ("m_x", &states.mx),
            ("m_y", &states.my),
            ("m_z", &states.mz),
        ] {
            let got = floats(&r[key]);
            assert_eq!(got.len(), nv * np, "step {n}: {key} length");
            for (i, (g, w)) in got.iter().zip(want.iter()).enumerate() {
                let d = (g - w).abs();
                worst = worst.max(d);
                assert!(
                    d <= 1e-12,
                    "step {n} {key}[{i}] (slot {}, contact {}): node {g:e}, library {w:e}, |diff| {d:e}",
                    i / np,
                    i % np
                );
            }
        }
        let t_node = r["sim_time"].as_f64().unwrap_or(f64::NAN);
        let t_lib = dev.simulated_time();
        assert!(
            (t_node - t_lib).abs() <= 1e-9 * t_lib.abs().max(1e-15),
            "step {n}: sim_time node {t_node:e}, library {t_lib:e}"
        );
    }
    eprintln!("device node vs library: {n_steps} steps, largest |diff| in m = {worst:e}");

    let st = &res["status"];
    assert!(st.is_object(), "no DeviceStatus received\n{}", ctx());
    let want = [
        ("processed", n_steps as u64),
        ("rejected", 5),
        ("rejected_length", 1),
        ("rejected_non_finite", 1),
        ("rejected_order", 1),
        ("rejected_contacts", 1),
        ("rejected_slot_duration", 1),
        ("gaps", 0),
        ("last_step", n_steps as u64 - 1),
        ("contacts", np as u64),
    ];
    for (k, v) in want {
        assert_eq!(u(st, k), v, "DeviceStatus.{k}\n{}", ctx());
    }
    assert_eq!(st["backend"], "response", "DeviceStatus.backend");
    assert_eq!(
        st["slot_duration"].as_f64(),
        Some(cfg.theta),
        "DeviceStatus.slot_duration"
    );
    assert!(
        !st["last_rejection"].as_str().unwrap_or("").is_empty(),
        "DeviceStatus.last_rejection is empty after 5 rejections"
    );
    eprintln!("final DeviceStatus: {st}");
    drop(node);
    let _ = fs::remove_dir_all(&dir); // logs are kept only when a check fails
}

fn cyclone_peer_gets_predictions_from_readout_node() {
    let cfg = RunConfig {
        burn_in: 20,
        train: 200,
        test: 50,
        ..small_config()
    };
    let total = cfg.burn_in + cfg.train + cfg.test;
    // NARMA10 input and target, redrawn like the library does when the recursion diverges.
    let (uu, yy) = (0..64)
        .map(|redraw| {
            let u = uniform_series(&cfg, redraw);
            let y = narma::narma10(&u);
            (u, y)
        })
        .find(|(_, y)| y.iter().all(|v| v.is_finite() && v.abs() <= 10.0))
        .expect("a NARMA10 series that does not diverge");
    // Target at step n: what the readout predicts after input n, Y_{n+1}.
    let signal: Vec<Vec<f64>> = (0..total).map(|n| vec![uu[n]]).collect();
    let target: Vec<Vec<f64>> = (0..total).map(|n| vec![yy[n + 1]]).collect();

    let dir = common::work_dir("ros_interop", "readout");
    let domain = common::domain_id(37, 50, 100);
    let ns = format!("/swrc_it{}_ro", std::process::id());
    let params = base_params(&cfg);
    let mut device = start_node("device", &ns, None, domain, &params, &dir);
    let mut ro_params = params.clone();
    ro_params.extend([
        ("task", "narma10".to_string()),
        ("burn_in", cfg.burn_in.to_string()),
        ("train", cfg.train.to_string()),
        ("test", cfg.test.to_string()),
    ]);
    let mut readout = start_node("readout", &ns, None, domain, &ro_params, &dir);
    let input = json!({ "signal": signal, "target": target, "test": cfg.test });
    let res = run_peer(
        "readout",
        &ns,
        domain,
        &input,
        &dir,
        &mut [&mut device, &mut readout],
    );
    let ctx = || {
        format!(
            "{}\n{}\n{}",
            summarize(&res),
            device.report(),
            readout.report()
        )
    };

    let preds = res["predictions"].as_array().unwrap();
    assert_eq!(
        preds.len(),
        cfg.test,
        "one prediction per test step\n{}",
        ctx()
    );
    let steps: Vec<u64> = preds.iter().map(|p| p["step"].as_u64().unwrap()).collect();
    let first = (cfg.burn_in + cfg.train) as u64;
    assert_eq!(
        steps,
        (first..first + cfg.test as u64).collect::<Vec<_>>(),
        "prediction steps: consecutive, the test block's input steps\n{}",
        ctx()
    );
    for p in preds {
        let v = floats(&p["values"]);
        assert!(
            !v.is_empty() && v.iter().all(|x| x.is_finite()),
            "prediction {p}"
        );
    }
    let st = &res["status"];
    assert_eq!(st["done"], true, "ReadoutStatus.done\n{}", ctx());
    let nrmse = st["nrmse"].as_f64();
    assert!(
        nrmse.is_some_and(f64::is_finite),
        "ReadoutStatus.nrmse not finite: {}\n{}",
        st["nrmse"],
        ctx()
    );
    // For reference only: the offline protocol on the same series.
    if let Ok(rep) = swrc::tasks::experiment::run_narma10(&cfg.clone().validated().unwrap()) {
        eprintln!(
            "readout node nrmse {:?}, offline run_narma10 nrmse {}",
            nrmse, rep.nrmse
        );
    }
    eprintln!("final ReadoutStatus: {st}");
    drop((device, readout));
    let _ = fs::remove_dir_all(&dir); // logs are kept only when a check fails
}

fn main() {
    common::run(vec![
        trial!(cyclone_peer_drives_device_node, dds_isolation, CYCLONEDDS),
        trial!(
            cyclone_peer_gets_predictions_from_readout_node,
            dds_isolation,
            CYCLONEDDS
        ),
    ]);
}
