//! The recordings shipped in `recordings/` (made by `swrc launch ... record:=`, see
//! recordings/README.md): they read strictly, the independent Python reader decodes every
//! message, and `swrc eval` scores them to what the offline library computes for the
//! recorded settings, without a device.

use std::path::{Path, PathBuf};
use std::process::Command;
use swrc::config::RunConfig;
use swrc::recording::Recording;
use swrc::recording::eval::{EvalArgs, EvalTask, evaluate};

fn recording(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("recordings")
        .join(name)
}

fn args(file: &Path, task: EvalTask) -> EvalArgs {
    EvalArgs {
        file: file.to_path_buf(),
        task,
        solver: None,
        config: None,
        namespace: None,
        burn_in: None,
        train: None,
        test: None,
        json: false,
    }
}

/// The run config recorded with the run (metadata `swrc_run`).
fn recorded_config(file: &Path) -> RunConfig {
    let rec = Recording::open(file).unwrap();
    let md = rec
        .metadata(swrc::recording::RUN_METADATA)
        .expect("run metadata");
    serde_json::from_str(&md["config"]).unwrap()
}

fn py_read(file: &Path) -> serde_json::Value {
    let py = std::env::var("SWRC_PYTHON").unwrap_or_else(|_| "python3".into());
    let out = Command::new(&py)
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/read_mcap.py"))
        .arg(file)
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "read_mcap.py failed; install: pip install mcap mcap-ros2-support\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(s.lines().last().unwrap_or_default()).unwrap()
}

#[test]
fn narma10_recording_evaluates_to_the_offline_nrmse() {
    let file = recording("narma10.mcap");
    let cfg = recorded_config(&file);
    let offline = swrc::tasks::experiment::run_narma10(&cfg).unwrap();
    let e = evaluate(&file, &args(&file, EvalTask::Narma10)).unwrap();
    let r = e.readout.as_ref().unwrap();
    let nrmse = r.nrmse.unwrap();
    assert!(
        (nrmse - offline.nrmse).abs() < 1e-9,
        "eval {nrmse} vs offline {}",
        offline.nrmse
    );
    assert_eq!(r.rank, Some(offline.rank));
    let n = (cfg.burn_in + cfg.train + cfg.test) as u64;
    assert_eq!(e.steps, n);
    assert_eq!(e.agreement.currents_checked, n);
    assert_eq!(e.agreement.currents_equal, n);
    assert_eq!(e.agreement.predictions_checked, cfg.test as u64);
    assert_eq!(e.agreement.live_nrmse, Some(nrmse));

    // Memory capacity of the recorded features equals the offline device's on that input.
    let mut rec_u = Vec::new();
    let rec = Recording::open(&file).unwrap();
    rec.for_each(|m| {
        if m.channel.topic.ends_with("/signal")
            && let Ok(swrc::recording::AnyMessage::Signal(s)) =
                m.message_type.unwrap().decode(m.data)
        {
            rec_u.push(s.values[0]);
        }
        Ok(())
    })
    .unwrap();
    let (u, _, _) = swrc::tasks::experiment::narma_series(&cfg).unwrap();
    assert_eq!(
        &u[..rec_u.len()],
        &rec_u[..],
        "recorded input = the seeded series"
    );
    let mc_cfg = RunConfig {
        mc_max_delay: 50,
        ..cfg.clone()
    };
    let want = swrc::tasks::experiment::memory_capacity_for_input(&mc_cfg, &rec_u).unwrap();
    let toml = std::env::temp_dir().join(format!("swrc-mc-{}.toml", std::process::id()));
    std::fs::write(&toml, toml::to_string(&mc_cfg).unwrap()).unwrap();
    let mut a = args(&file, EvalTask::Mc);
    a.config = Some(toml.clone());
    let mc = evaluate(&file, &a).unwrap();
    let _ = std::fs::remove_file(&toml);
    assert!(
        (mc.mc.unwrap() - want.mc).abs() < 1e-9 * want.mc.max(1.0),
        "eval mc {:?} vs offline {}",
        mc.mc,
        want.mc
    );
    assert!(want.mc > 1.0, "mc {}", want.mc);
}

#[test]
fn lorenz_recording_evaluates_to_the_offline_vpt() {
    let file = recording("lorenz.mcap");
    let cfg = recorded_config(&file);
    let offline = swrc::tasks::lorenz::run_lorenz(&cfg).unwrap();
    let e = evaluate(&file, &args(&file, EvalTask::Lorenz)).unwrap();
    let r = e.readout.as_ref().unwrap();
    assert_eq!(r.vpt_each, offline.vpt_each, "per-trajectory VPT");
    assert_eq!(e.agreement.currents_equal, e.agreement.currents_checked);
    assert!(e.agreement.predictions_checked > 0);
    assert_eq!(e.agreement.predictions_max_abs_diff, 0.0);
    // The wrong task is refused, naming the recorded one.
    let err = evaluate(&file, &args(&file, EvalTask::Narma10))
        .unwrap_err()
        .to_string();
    assert!(err.contains("lorenz"), "{err}");
}

#[test]
fn shipped_recordings_are_read_by_the_independent_reader() {
    for (name, ns, steps, predictions) in [
        ("narma10.mcap", "/spinwave", None, None),
        (
            "lorenz.mcap",
            "/spinwave_lorenz",
            Some(5400u64),
            Some(3000u64),
        ),
    ] {
        let file = recording(name);
        let rec = Recording::open(&file).unwrap();
        let cfg = recorded_config(&file);
        let n = steps.unwrap_or((cfg.burn_in + cfg.train + cfg.test) as u64);
        let p = predictions.unwrap_or(cfg.test as u64);
        let r = py_read(&file);
        assert_eq!(
            r["messages"].as_u64(),
            Some(rec.scan.messages),
            "{name}: {r}"
        );
        for (t, c) in [
            ("signal", n),
            ("target", n),
            ("current", n),
            ("readout", n),
            ("prediction", p),
        ] {
            let tp = &r["topics"][format!("{ns}/{t}")];
            assert_eq!(tp["count"].as_u64(), Some(c), "{name} {t}: {tp}");
            assert_eq!(tp["steps_consecutive"], true, "{name} {t}: {tp}");
        }
        assert!(rec.scan.compression.contains_key("zstd"), "{name}");
    }
}

#[test]
fn eval_reports_settings_that_do_not_match_the_recording() {
    let file = recording("narma10.mcap");
    let cfg = recorded_config(&file);
    // Other masks (seed): the re-encoded currents differ from the recorded ones.
    let toml = std::env::temp_dir().join(format!("swrc-seed-{}.toml", std::process::id()));
    std::fs::write(
        &toml,
        toml::to_string(&RunConfig {
            seed: cfg.seed + 1,
            ..cfg.clone()
        })
        .unwrap(),
    )
    .unwrap();
    let mut a = args(&file, EvalTask::Narma10);
    a.config = Some(toml.clone());
    let err = evaluate(&file, &a).unwrap_err().to_string();
    let _ = std::fs::remove_file(&toml);
    assert!(
        err.contains("differs from the recorded one") && err.contains("--config"),
        "{err}"
    );
    // A schedule longer than the recording.
    let mut a = args(&file, EvalTask::Narma10);
    a.test = Some(cfg.test + 100);
    let err = evaluate(&file, &a).unwrap_err().to_string();
    assert!(
        err.contains("ends before the schedule")
            && err.contains(&format!("test {}", cfg.test + 100)),
        "{err}"
    );
}
