//! `swrc run`'s outputs end to end: OVF 2.0 snapshots read back by an independent numpy
//! reader (`tests/interop/read_ovf.py`), the table against the run's features, `--input`
//! from the `u` that `--features` wrote, and the refusals of bad inputs and flags.
//!
//! libtest-mimic harness: the OVF test needs a Python with numpy and is reported as
//! ignored, with the reason, without one.

mod common;

use common::{Need, trial};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;
use swrc::kernel::npz::{self, Array};

const NUMPY: Need = || common::python_with(&["numpy"]);

/// A tiny llg film's schedule: 70 input steps of 4 slots of 25 ps on 16 x 16 cells.
const LLG_CONFIG: &str = "burn_in = 10\ntrain = 40\ntest = 20\nnp = 4\nnv = 4\ntheta = 0.025e-9\n";
const LLG_FLAGS: &[&str] = &["--backend", "llg", "--mesh", "16", "--cell", "10e-9"];
/// A short response run.
const RESPONSE_CONFIG: &str = "burn_in = 50\ntrain = 200\ntest = 100\nmc_max_delay = 20\n";

fn swrc(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_swrc"))
        .current_dir(dir)
        .arg("run")
        .args(args)
        .output()
        .unwrap()
}

/// stdout of a run that must succeed.
fn ok(dir: &Path, args: &[&str]) -> String {
    let out = swrc(dir, args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "swrc run {args:?} failed: {stderr}");
    String::from_utf8(out.stdout).unwrap()
}

/// The JSON figures on the last line of `stdout`.
fn figures(stdout: &str) -> serde_json::Value {
    serde_json::from_str(stdout.lines().last().unwrap()).unwrap()
}

/// The float64 arrays of an .npz by name: shape and data.
fn arrays(path: &Path) -> Vec<(String, Vec<usize>, Vec<f64>)> {
    let bytes = std::fs::read(path).unwrap();
    npz::read(&bytes, "features")
        .unwrap()
        .into_iter()
        .map(|(name, a)| match a {
            Array::F64 { shape, data } => (name, shape, data),
            Array::Str(_) => panic!("{name} is a string"),
        })
        .collect()
}

fn array(path: &Path, name: &str) -> (Vec<usize>, Vec<f64>) {
    let (_, shape, data) = arrays(path)
        .into_iter()
        .find(|(n, _, _)| n == name)
        .unwrap_or_else(|| panic!("no {name} in {}", path.display()));
    (shape, data)
}

/// One llg run with every film output, shared by the tests that read them.
fn llg_run() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = common::work_dir("outputs", "llg");
        std::fs::write(dir.join("llg.toml"), LLG_CONFIG).unwrap();
        let mut args = vec!["narma10", "--config", "llg.toml", "--json"];
        args.extend(LLG_FLAGS);
        args.extend([
            "--table",
            "table.txt",
            "--snapshots",
            "snaps",
            "--snapshot-every",
            "0.5e-9",
            "--features",
            "features.npz",
        ]);
        let t0 = std::time::Instant::now();
        let stdout = ok(&dir, &args);
        assert!(
            stdout.contains("wrote table.txt (280 rows, one per slot)")
                && stdout.contains("wrote 15 snapshots of m (OVF 2.0 and .npy) into snaps")
                && stdout.contains("wrote features.npz (u, y, X: 70 steps, 32 features)"),
            "{stdout}"
        );
        assert!(t0.elapsed().as_secs() < 60, "took {:?}", t0.elapsed());
        dir
    })
}

fn snapshots_are_ovf2_read_back_by_numpy_bit_for_bit() {
    let dir = llg_run();
    let python = NUMPY().unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/read_ovf.py");
    let out = Command::new(python)
        .arg(script)
        .arg(dir.join("snaps"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "read_ovf.py failed: {stderr}");
    println!("read_ovf.py: {stdout}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["checked"], 15, "{v}");
    assert_eq!(v["nodes"], serde_json::json!([16, 16, 1]), "{v}");
    assert_eq!(v["times"][0], 0.0, "{v}");
    assert_eq!(v["times_increasing"], true, "{v}");
    // The simulated times of the snapshots are the multiples of 0.5 ns.
    for (k, t) in v["times"].as_array().unwrap().iter().enumerate() {
        let t = t.as_f64().unwrap();
        assert!((t - k as f64 * 0.5e-9).abs() < 1e-18, "snapshot {k} at {t}");
    }
}

fn table_m_x_columns_equal_the_features() {
    let dir = llg_run();
    let text = std::fs::read_to_string(dir.join("table.txt")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split('\t').collect();
    assert_eq!(
        header[..8],
        [
            "# t (s)",
            "mx ()",
            "my ()",
            "mz ()",
            "E_Zeeman (J)",
            "E_exch (J)",
            "E_demag (J)",
            "E_total (J)"
        ]
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split('\t').map(|v| v.parse().unwrap()).collect())
        .collect();
    let (np, nv) = (4, 4);
    let (shape, x) = array(&dir.join("features.npz"), "X");
    assert_eq!(
        shape,
        [70, 2 * np * nv],
        "quadratic readout: m_x, then m_x^2"
    );
    assert_eq!(rows.len(), 70 * nv);
    for (r, row) in rows.iter().enumerate() {
        assert_eq!(row.len(), header.len());
        assert_eq!(row[0], (r + 1) as f64 * 0.025e-9, "t of row {r}");
        let (n, k) = (r / nv, r % nv);
        for i in 0..np {
            let col = header
                .iter()
                .position(|h| *h == format!("mx_c{i} ()"))
                .unwrap();
            // Features are contact-major: index i * Nv + k (src/reservoir/features.rs).
            let feature = x[n * shape[1] + i * nv + k];
            assert_eq!(
                row[col].to_bits(),
                feature.to_bits(),
                "step {n} slot {k} contact {i}"
            );
        }
        let energies = &row[4..7];
        assert!(
            energies[0] < 0.0 && energies[2] > 0.0,
            "row {r}: {energies:?}"
        );
        assert_eq!(row[7], energies.iter().sum::<f64>());
        let mean = (row[1] * row[1] + row[2] * row[2] + row[3] * row[3]).sqrt();
        assert!(mean <= 1.0 + 1e-12 && mean > 0.99, "|<m>| = {mean}");
    }
}

fn input_of_the_features_u_reproduces_the_figures_bit_for_bit() {
    let dir = common::work_dir("outputs", "input");
    std::fs::write(dir.join("short.toml"), RESPONSE_CONFIG).unwrap();
    for (task, figure) in [("narma10", "nrmse"), ("mc", "mc")] {
        let npz = format!("{task}.npz");
        let base = ok(
            &dir,
            &[task, "--config", "short.toml", "--features", &npz, "--json"],
        );
        let (shape, u) = array(&dir.join(&npz), "u");
        assert_eq!(shape, [350], "{task}: one input per step");
        let names: Vec<String> = arrays(&dir.join(&npz)).into_iter().map(|a| a.0).collect();
        let expected = if task == "narma10" {
            vec!["u", "y", "X"]
        } else {
            vec!["u", "X"]
        };
        assert_eq!(names, expected);
        // Rust's Display of f64 is the shortest text that reads back to the same value.
        let csv: String = u.iter().map(|v| format!("{v}\n")).collect();
        std::fs::write(dir.join("u.csv"), csv).unwrap();
        let again = ok(
            &dir,
            &[task, "--config", "short.toml", "--input", "u.csv", "--json"],
        );
        let (a, b) = (figures(&base), figures(&again));
        assert_eq!(a[figure], b[figure], "{task}: {figure} with --input");
        assert_eq!(
            a[figure].as_f64().unwrap().to_bits(),
            b[figure].as_f64().unwrap().to_bits()
        );
        if task == "narma10" {
            assert_eq!(a["train_nrmse"], b["train_nrmse"]);
        } else {
            assert_eq!(a["mc_curve"], b["mc_curve"]);
        }
    }
}

fn bad_inputs_and_flags_are_refused_with_clear_errors() {
    let dir = common::work_dir("outputs", "bad");
    std::fs::write(dir.join("short.toml"), RESPONSE_CONFIG).unwrap();
    std::fs::write(dir.join("bad.csv"), "0.1\n0.2;0.3\n").unwrap();
    std::fs::write(dir.join("nan.csv"), "0.1,0.2\n0.3,NaN\n").unwrap();
    std::fs::write(dir.join("short.csv"), "0.1\n0.2\n").unwrap();
    let cases: &[(&[&str], &[&str])] = &[
        (
            &["narma10", "--input", "bad.csv"],
            &["input bad.csv: line 2: \"0.2;0.3\" is not a number"],
        ),
        (
            &["mc", "--input", "nan.csv"],
            &["input nan.csv: line 2, field 2: \"NaN\" is not finite"],
        ),
        (
            &["narma10", "--input", "short.csv"],
            &["input short.csv: 2 values: expected at least 350 for narma10"],
        ),
        (
            &["lorenz", "--input", "short.csv"],
            &["input", "lorenz", "Lorenz system itself"],
        ),
        (
            &[
                "narma10",
                "--backend",
                "response",
                "--snapshots",
                "s",
                "--snapshot-every",
                "1e-9",
            ],
            &["backend = response", "llg for --snapshots"],
        ),
        (
            &["narma10", "--backend", "response", "--checkpoint", "c.bin"],
            &["backend = response", "llg for --checkpoint"],
        ),
    ];
    for (args, wanted) in cases {
        let mut all = args.to_vec();
        all.extend(["--config", "short.toml"]);
        let out = swrc(&dir, &all);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} was accepted");
        for w in *wanted {
            assert!(stderr.contains(w), "{args:?}: {w:?} not in {stderr}");
        }
    }
    // Nothing was created for the refused snapshot run.
    assert!(!dir.join("s").exists());
}

fn main() {
    common::run(vec![
        trial!(snapshots_are_ovf2_read_back_by_numpy_bit_for_bit, NUMPY),
        trial!(table_m_x_columns_equal_the_features),
        trial!(input_of_the_features_u_reproduces_the_figures_bit_for_bit),
        trial!(bad_inputs_and_flags_are_refused_with_clear_errors),
    ]);
}
