//! `swrc run narma10 --backend llg` end to end on a tiny film (32 x 32 cells of 10 nm) with
//! a short series: the micromagnetic backend behind the same CLI as the response model.

use std::process::Command;

#[test]
fn narma10_runs_on_a_tiny_llg_film() {
    let dir = std::env::temp_dir().join(format!("swrc-llg-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("short.toml");
    // A short series, and (to stay fast on 2 cores) 4 contacts x 4 virtual nodes of 25 ps.
    std::fs::write(
        &cfg,
        "burn_in = 50\ntrain = 200\ntest = 100\nmc_max_delay = 20\nnp = 4\nnv = 4\ntheta = 0.025e-9\n",
    )
    .unwrap();
    let t0 = std::time::Instant::now();
    let out = Command::new(env!("CARGO_BIN_EXE_swrc"))
        .args([
            "run",
            "narma10",
            "--backend",
            "llg",
            "--mesh",
            "32",
            "--cell",
            "10e-9",
        ])
        .arg("--config")
        .arg(&cfg)
        .arg("--json")
        .output()
        .unwrap();
    let wall = t0.elapsed().as_secs_f64();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "swrc failed: {stderr}");
    let v: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    assert_eq!(v["backend"], "llg");
    let nrmse = v["nrmse"].as_f64().unwrap();
    assert!(nrmse.is_finite() && nrmse > 0.0, "nrmse {nrmse}");
    // r0 scaled with the 320 nm film, and said so; the full-size cost is printed.
    assert!((v["r0"].as_f64().unwrap() - 80e-9).abs() < 1e-15, "{v}");
    assert!(
        stderr.contains("reduced film") && stderr.contains("r0"),
        "{stderr}"
    );
    assert!(stderr.contains("full-size"), "{stderr}");
    assert!(wall < 60.0, "took {wall} s");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn contacts_in_the_absorbing_layer_are_rejected() {
    // Explicit r0 = 250 nm on a 320 nm film: not scaled, and refused with a reason.
    let out = Command::new(env!("CARGO_BIN_EXE_swrc"))
        .args([
            "run",
            "narma10",
            "--backend",
            "llg",
            "--mesh",
            "32",
            "--cell",
            "10e-9",
        ])
        .args(["--r0", "250e-9"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("r0") && stderr.contains("absorbing_width"),
        "{stderr}"
    );
}
