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
    // The summary table: a header, one aligned row per point, then where the files are.
    let lines: Vec<&str> = out.lines().collect();
    let header = lines
        .iter()
        .position(|l| l.starts_with("theta"))
        .unwrap_or_else(|| panic!("no table:\n{out}"));
    assert_eq!(
        lines[header].split_whitespace().collect::<Vec<_>>(),
        ["theta", "alpha", "MC", "MC", "rank"],
        "{out}"
    );
    let rows = &lines[header + 1..header + 5];
    let width = lines[header].len();
    for (row, (theta, alpha)) in rows.iter().zip([
        ("1e-10", "5e-4"),
        ("2e-10", "5e-4"),
        ("1e-10", "0.05"),
        ("2e-10", "0.05"),
    ]) {
        let cells: Vec<&str> = row.split_whitespace().collect();
        assert_eq!(cells[..2], [theta, alpha], "{out}");
        assert!(cells[2].parse::<f64>().unwrap() > 0.0, "{out}");
        assert_eq!(row.len(), width, "aligned columns:\n{out}");
    }
    assert!(lines[header + 5].starts_with("wrote "), "{out}");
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

#[test]
fn help_shows_the_defaults_and_the_possible_values() {
    let (ok, run, _) = swrc(&["run", "--help"]);
    assert!(ok);
    for needle in [
        "Slot duration theta in s [default: 2e-10]",
        "Gilbert damping [default: 5e-4]",
        "--train <TRAIN>",
        "[default: 5000]",
        "--burn-in <BURN_IN>",
        "Device model [default: response]",
        "[possible values: response, llg, kernel]",
    ] {
        assert!(run.contains(needle), "run --help lacks {needle}:\n{run}");
    }
    let (_, sweep, _) = swrc(&["sweep", "--help"]);
    assert!(
        sweep.contains("[possible values: mc, ipc, narma10]") && sweep.contains("--json"),
        "{sweep}"
    );
    let (_, calibrate, _) = swrc(&["calibrate", "--help"]);
    assert!(calibrate.contains("[default: 2.5e-11]"), "{calibrate}");
}

#[test]
fn negative_values_reach_the_range_check_in_scientific_notation() {
    let output = "/nonexistent-swrc/k.npz";
    for (args, message) in [
        (
            vec!["run", "narma10", "--theta", "-1e-10"],
            "error: invalid theta = -1e-10: expected 1e-12 s <= theta <= 1e-7 s",
        ),
        (
            vec!["run", "narma10", "--r0", "3e-8"],
            "error: invalid r0 = 3e-8: expected a circle",
        ),
        (
            vec!["run", "narma10", "--train", "-200"],
            "error: invalid train = -200",
        ),
        (
            vec!["calibrate", "-o", output, "--sample-dt", "-1e-12"],
            "error: invalid sample_dt = -1e-12:",
        ),
        (
            vec!["calibrate", "-o", output, "--linearity", "-1,2"],
            "error: invalid linearity = -1:",
        ),
        (
            sweep_args(&["--values", "-1,2"]),
            "error: invalid theta = -1: expected 1e-12 s <= theta",
        ),
    ] {
        let (ok, _, err) = swrc(&args);
        assert!(!ok && err.contains(message), "{args:?}: {err}");
    }
}

#[test]
fn train_test_and_burn_in_flags_set_the_schedule() {
    let ipc = json(&["run", "ipc", "--train", "300", "--json"]);
    assert_eq!(ipc["n_samples"], 300, "{ipc}");
    let (ok, _, err) = swrc(&["run", "mc", "--burn-in", "50"]);
    assert!(
        !ok && err.contains("invalid burn_in = 50: expected at least mc_max_delay = 100"),
        "{err}"
    );
}

/// NARMA10 reads no memory-capacity key: a short schedule without `mc_max_delay` runs.
#[test]
fn narma10_runs_a_short_schedule_that_mc_refuses() {
    let dir = tmp("short");
    let cfg = dir.join("short.toml");
    std::fs::write(&cfg, "burn_in = 50\ntrain = 200\ntest = 100\n").unwrap();
    let cfg = cfg.to_str().unwrap();
    let n = json(&["run", "narma10", "--config", cfg, "--json"]);
    assert!(f(&n, "nrmse") > 0.0, "{n}");
    let (ok, _, err) = swrc(&["run", "mc", "--config", cfg]);
    assert!(!ok && err.contains("invalid burn_in = 50"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn fewer_training_rows_than_features_and_nrmse_above_one_are_warned_once() {
    let (ok, out, err) = swrc(&[
        "run",
        "narma10",
        "--train",
        "20",
        "--test",
        "200",
        "--burn-in",
        "100",
    ]);
    assert!(ok, "{err}");
    let rows = "warning: the readout is fitted on 20 training rows for 128 features";
    assert_eq!(err.matches(rows).count(), 1, "{err}");
    assert!(err.contains("use at least 128 `train` steps"), "{err}");
    assert_eq!(
        err.matches("warning: narma10 test NRMSE").count(),
        1,
        "{err}"
    );
    assert!(
        err.contains("> 1: the readout predicts worse than"),
        "{err}"
    );
    assert!(!out.contains("warning"), "{out}");
    // One fit for all delays of the memory capacity: one warning.
    let (ok, _, err) = swrc(&["run", "mc", "--train", "120", "--burn-in", "100"]);
    assert!(ok, "{err}");
    let rows = "warning: the readout is fitted on 120 training rows for 128 features";
    assert_eq!(err.matches(rows).count(), 1, "{err}");
    // Enough rows: no warning.
    let (ok, _, err) = swrc(&["run", "narma10", "--train", "500", "--test", "200"]);
    assert!(ok && !err.contains("warning"), "{err}");
}

#[test]
fn sweep_json_is_the_last_line() {
    let dir = tmp("sweep-json");
    let v = json(&[
        "sweep",
        "--task",
        "narma10",
        "--param",
        "np",
        "--values",
        "4,8",
        "--train",
        "500",
        "--test",
        "200",
        "--out",
        dir.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(v["points"].as_array().unwrap().len(), 2, "{v}");
    assert_eq!(v["base"]["train"], 500, "{v}");
    std::fs::remove_dir_all(&dir).ok();
}
