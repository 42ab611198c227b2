//! The `swrc` command line end to end: the paper's figures at the defaults (the response
//! model is fast enough to run the full 1000/5000/5000 protocol here), the Fig. 4c
//! comparison, Lorenz with its PNG, a small sweep, and bad input.

use std::path::PathBuf;
use std::process::Command;

fn swrc(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_swrc"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn json(args: &[&str]) -> serde_json::Value {
    let (ok, stdout, stderr) = swrc(args);
    assert!(ok, "swrc {args:?} failed: {stderr}");
    let last = stdout.lines().last().unwrap();
    serde_json::from_str(last).unwrap()
}

fn f(v: &serde_json::Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("no {key} in {v}"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("swrc-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `swrc sweep --task mc --param theta --out /nonexistent-swrc` plus `extra`.
fn sweep_args<'a>(extra: &[&'a str]) -> Vec<&'a str> {
    let mut v = vec![
        "sweep",
        "--task",
        "mc",
        "--param",
        "theta",
        "--out",
        "/nonexistent-swrc",
    ];
    v.extend_from_slice(extra);
    v
}

fn within(got: f64, want: f64, rel: f64) -> bool {
    (got - want).abs() <= rel * want.abs()
}

/// Reference figures of an independent implementation of the same model (means over 5 mask
/// seeds): NRMSE ~0.44, nrmse_paper ~0.12, MC ~12.5, IPC2 ~43, rank ~60 of 128.
#[test]
fn defaults_reproduce_the_reference_model() {
    let n = json(&["run", "narma10", "--json"]);
    for key in [
        "task", "backend", "kernel", "np", "nv", "theta", "alpha", "r0", "readout", "seed",
        "wall_s",
    ] {
        assert!(!n[key].is_null(), "missing {key}");
    }
    assert_eq!(n["kernel"], "dipole");
    assert_eq!(n["readout"], "quadratic");
    assert!(within(f(&n, "nrmse"), 0.44, 0.1), "nrmse {}", n["nrmse"]);
    assert!(
        within(f(&n, "nrmse_paper"), 0.12, 0.1),
        "nrmse_paper {}",
        n["nrmse_paper"]
    );
    let m = json(&["run", "mc", "--json"]);
    assert!(within(f(&m, "mc"), 12.5, 0.1), "mc {}", m["mc"]);
    let rank = f(&m, "rank");
    assert!((50.0..=70.0).contains(&rank), "rank {rank}");
    let i = json(&["run", "ipc", "--json"]);
    assert!(within(f(&i, "ipc"), 43.0, 0.1), "ipc {}", i["ipc"]);
    assert!(f(&i, "ipc_raw") > f(&i, "ipc"));
    assert!(f(&i, "ipc_threshold") > 0.0 && f(&i, "ipc_threshold") < 0.05);
}

/// Fig. 4c: removing propagation (G_ij = 0) lowers MC and IPC.
#[test]
fn isolated_contacts_have_less_memory_and_capacity() {
    let mc = f(&json(&["run", "mc", "--json"]), "mc");
    let mc_iso = f(&json(&["run", "mc", "--isolated", "--json"]), "mc");
    assert!(mc_iso < mc, "isolated MC {mc_iso} vs {mc}");
    let ipc = f(&json(&["run", "ipc", "--json"]), "ipc");
    let ipc_iso = f(&json(&["run", "ipc", "--isolated", "--json"]), "ipc");
    assert!(ipc_iso < ipc, "isolated IPC {ipc_iso} vs {ipc}");
}

#[test]
fn lorenz_closed_loop_predicts_and_plots() {
    let dir = tmp("lorenz");
    let png = dir.join("lorenz.png");
    let l = json(&["run", "lorenz", "--json", "--plot", png.to_str().unwrap()]);
    assert!(f(&l, "vpt_lyapunov") >= 2.0, "VPT {}", l["vpt_lyapunov"]);
    assert_eq!(l["vpt_each"].as_array().unwrap().len(), 5);
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn same_seed_same_numbers_other_seed_other_numbers() {
    let a = json(&["run", "narma10", "--json", "--seed", "7"]);
    let b = json(&["run", "narma10", "--json", "--seed", "7"]);
    let c = json(&["run", "narma10", "--json", "--seed", "8"]);
    assert_eq!(a["nrmse"], b["nrmse"]);
    assert_ne!(a["nrmse"], c["nrmse"]);
}

#[test]
fn sweep_writes_csv_json_and_heat_map() {
    let dir = tmp("sweep");
    let (ok, out, err) = swrc(&[
        "sweep",
        "--task",
        "mc",
        "--param",
        "theta",
        "--values",
        "1e-10,2e-10",
        "--param2",
        "alpha",
        "--values2",
        "5e-4,5e-2",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(out.contains("sweep.csv"));
    let csv = std::fs::read_to_string(dir.join("sweep.csv")).unwrap();
    assert_eq!(csv.lines().count(), 5, "{csv}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("sweep.json")).unwrap()).unwrap();
    let pts = summary["points"].as_array().unwrap();
    // MC falls as alpha grows (Fig. 3b) at each theta.
    for ix in 0..2 {
        let low = pts[ix]["mc"].as_f64().unwrap();
        let high = pts[2 + ix]["mc"].as_f64().unwrap();
        assert!(high < low, "MC at alpha 5e-2 {high} vs 5e-4 {low}");
    }
    assert!(std::fs::metadata(dir.join("mc.png")).unwrap().len() > 1000);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_flags_and_configs_name_the_field() {
    for (args, field) in [
        (vec!["run", "mc", "--theta", "-1"], "theta"),
        // Exponent notation and negative counts are values, not flags.
        (vec!["run", "mc", "--theta", "-1e-10"], "invalid theta"),
        (vec!["run", "mc", "--np", "-3"], "invalid np = -3"),
        (vec!["run", "mc", "--np", "eight"], "invalid np = eight"),
        (vec!["run", "mc", "--alpha", "3"], "alpha"),
        (vec!["run", "mc", "--np", "0"], "np"),
        (vec!["run", "mc", "--kernel", "cubic"], "kernel"),
        (vec!["run", "mc", "--readout", "cubic"], "readout"),
        (vec!["run", "mc", "--r0", "1e-9"], "r0"),
        (
            vec!["run", "mc", "--kernel", "gaussian", "--speed", "-5"],
            "speed",
        ),
        (
            vec![
                "sweep",
                "--task",
                "mc",
                "--param",
                "beta",
                "--values",
                "1",
                "--out",
                "/nonexistent-swrc",
            ],
            "beta",
        ),
        (
            vec![
                "sweep",
                "--task",
                "memory",
                "--param",
                "theta",
                "--values",
                "1e-10",
                "--out",
                "/nonexistent-swrc",
            ],
            "memory",
        ),
        (sweep_args(&["--values", "2e-10,1e-10"]), "increasing"),
        (
            sweep_args(&["--values", "1e-10", "--values2", "1,2"]),
            "values2",
        ),
        (
            sweep_args(&[
                "--values",
                "1e-10",
                "--param2",
                "theta",
                "--values2",
                "1e-10",
            ]),
            "param2",
        ),
        (
            vec!["run", "mc", "--kernel", "gaussian", "--speed", "1e-3"],
            "speed",
        ),
    ] {
        let (ok, _, err) = swrc(&args);
        assert!(!ok, "{args:?} should fail");
        assert!(
            err.contains(field),
            "{args:?}: error does not name {field}: {err}"
        );
    }
    let dir = tmp("cfg");
    let cfg = dir.join("bad.toml");
    std::fs::write(&cfg, "theta = 2e-10\nnodes = 8\n").unwrap();
    let (ok, _, err) = swrc(&["run", "mc", "--config", cfg.to_str().unwrap()]);
    assert!(!ok && err.contains("nodes"), "{err}");
    std::fs::write(&cfg, "theta = 5e-11\nseed = 3\n").unwrap();
    let v = json(&[
        "run",
        "narma10",
        "--json",
        "--config",
        cfg.to_str().unwrap(),
    ]);
    assert_eq!(f(&v, "theta"), 5e-11);
    assert_eq!(v["seed"], 3);
    std::fs::remove_dir_all(&dir).ok();
}
