//! The shipped launch files end to end over real DDS (loopback): `swrc launch` starts the
//! source, readout and device nodes as separate processes, and the scores they print equal
//! the offline runs of the library for the same settings.
//!
//! DDS traffic must stay on this machine: the DDS tests run only where it is isolated (see
//! tests/common's `dds_isolation`) and are reported as ignored elsewhere.

mod common;

use common::{dds_isolation, trial};
use std::process::Command;
use swrc::config::RunConfig;
use swrc::tasks::experiment::run_narma10;
use swrc::tasks::lorenz::run_lorenz;

/// Runs `swrc launch FILE args...` on its own DDS domain; returns the JSON result line.
fn launch(file: &str, domain: u32, args: &[String]) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_swrc"))
        .arg("launch")
        .arg(format!(
            "{}/launch_configs/{file}",
            env!("CARGO_MANIFEST_DIR")
        ))
        .args(args)
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env_remove("ROS_AUTOMATIC_DISCOVERY_RANGE")
        .output()
        .expect("swrc launch runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "launch failed:\n{stdout}\n{stderr}");
    let last = stdout.lines().last().unwrap_or_default();
    serde_json::from_str(last)
        .unwrap_or_else(|e| panic!("no JSON result ({e}):\n{stdout}\n{stderr}"))
}

fn small_narma() -> RunConfig {
    RunConfig {
        burn_in: 200,
        train: 1500,
        test: 800,
        seed: 3,
        ..Default::default()
    }
}

fn narma_args(cfg: &RunConfig, ns: &str, solver: &str) -> Vec<String> {
    vec![
        format!("namespace:={ns}"),
        format!("seed:={}", cfg.seed),
        format!("burn_in:={}", cfg.burn_in),
        format!("train:={}", cfg.train),
        format!("test:={}", cfg.test),
        format!("solver:={solver}"),
    ]
}

fn narma10_launch_prints_the_offline_nrmse() {
    let cfg = small_narma();
    let offline = run_narma10(&cfg.clone().validated().unwrap())
        .unwrap()
        .nrmse;
    let ns = format!("/t_narma_{}", std::process::id());
    let live = launch("narma10.yaml", 41, &narma_args(&cfg, &ns, "lstsq"));
    let nrmse = live["nrmse"].as_f64().unwrap();
    assert!(
        (nrmse - offline).abs() < 1e-9,
        "launch {nrmse} offline {offline}"
    );
    assert_eq!(live["predictions"].as_u64(), Some(cfg.test as u64));
    assert_eq!(live["gaps"].as_u64(), Some(0));
    assert_eq!(live["rejected"].as_u64(), Some(0));
}

/// The device node on the kernel backend (the shipped calibration of the default film)
/// streams the same NRMSE as the offline run.
fn narma10_launch_on_the_kernel_backend_prints_the_offline_nrmse() {
    let mut cfg = RunConfig {
        backend: swrc::config::Backend::Kernel,
        ..small_narma()
    };
    cfg.apply_kernel_film_default(false, false);
    let offline = run_narma10(&cfg.clone().validated().unwrap()).unwrap();
    assert!(offline.header.kernels.is_some());
    let ns = format!("/t_kernel_{}", std::process::id());
    let mut args = narma_args(&cfg, &ns, "lstsq");
    args.push("backend:=kernel".into());
    let live = launch("narma10.yaml", 44, &args);
    let nrmse = live["nrmse"].as_f64().unwrap();
    assert!(
        (nrmse - offline.nrmse).abs() < 1e-9,
        "launch {nrmse} offline {}",
        offline.nrmse
    );
    assert_eq!(live["gaps"].as_u64(), Some(0));
}

fn narma10_launch_with_rls_is_within_one_percent() {
    let cfg = small_narma();
    let offline = run_narma10(&cfg.clone().validated().unwrap())
        .unwrap()
        .nrmse;
    let ns = format!("/t_rls_{}", std::process::id());
    let live = launch("narma10.yaml", 42, &narma_args(&cfg, &ns, "rls"));
    let nrmse = live["nrmse"].as_f64().unwrap();
    assert!(
        (nrmse / offline - 1.0).abs() < 0.01,
        "rls {nrmse} offline {offline}"
    );
}

fn lorenz_launch_prints_the_offline_vpt_and_the_attractor() {
    let cfg = RunConfig {
        lorenz_trajectories: 2,
        ..Default::default()
    };
    let offline = run_lorenz(&cfg.clone().validated().unwrap()).unwrap();
    let png = std::env::temp_dir().join(format!("swrc-lorenz-launch-{}.png", std::process::id()));
    let live = launch(
        "lorenz_closed_loop.yaml",
        43,
        &[
            format!("namespace:=/t_lorenz_{}", std::process::id()),
            "trajectories:=2".into(),
            format!("plot:={}", png.display()),
        ],
    );
    let vpt = live["vpt_lyapunov"].as_f64().unwrap();
    assert!(
        (vpt / offline.vpt_lyapunov - 1.0).abs() < 0.1,
        "launch {vpt} offline {}",
        offline.vpt_lyapunov
    );
    let each: Vec<f64> = live["vpt_each"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|v| v.as_f64())
        .collect();
    assert_eq!(each, offline.vpt_each);
    let bytes = std::fs::read(&png).expect("attractor PNG written");
    assert_eq!(&bytes[1..4], b"PNG");
}

/// Bad arguments end the launch before any node starts: no isolation needed.
fn launch_rejects_unknown_arguments_and_files() {
    let out = Command::new(env!("CARGO_BIN_EXE_swrc"))
        .args(["launch", "launch_configs/narma10.yaml", "sed:=2"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("sed") && err.contains("seed"), "{err}");
    let out = Command::new(env!("CARGO_BIN_EXE_swrc"))
        .args(["launch", "/nonexistent/launch.yaml"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/launch.yaml"));
}

fn main() {
    common::run(vec![
        trial!(narma10_launch_prints_the_offline_nrmse, dds_isolation),
        trial!(
            narma10_launch_on_the_kernel_backend_prints_the_offline_nrmse,
            dds_isolation
        ),
        trial!(narma10_launch_with_rls_is_within_one_percent, dds_isolation),
        trial!(
            lorenz_launch_prints_the_offline_vpt_and_the_attractor,
            dds_isolation
        ),
        trial!(launch_rejects_unknown_arguments_and_files),
    ]);
}
