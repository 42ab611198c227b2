//! The recordings shipped in `recordings/` (made by `swrc launch ... record:=`, see
//! recordings/README.md): they read strictly, the independent Python reader decodes every
//! message, and `swrc eval` scores them to what the offline library computes for the
//! recorded settings, without a device. The independent reader's test is reported as
//! ignored, with the reason, where its Python modules are missing.

mod common;

use common::{MCAP_READER, trial};
use std::path::{Path, PathBuf};
use std::process::Command;
use swrc::config::RunConfig;
use swrc::recording::Recording;
use swrc::recording::eval::{EvalOptions, EvalTask, OnGap, evaluate};

fn recording(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("recordings")
        .join(name)
}

fn args(_file: &Path, task: EvalTask) -> EvalOptions {
    EvalOptions::new(task)
}

/// The run config recorded with the run (metadata `swrc_run`).
fn recorded_config(file: &Path) -> RunConfig {
    let rec = Recording::open(file).unwrap();
    let md = rec
        .metadata(swrc::recording::RUN_METADATA)
        .expect("run metadata");
    RunConfig::from_json(&md["config"]).unwrap()
}

fn py_read(file: &Path) -> serde_json::Value {
    let out = Command::new(common::python())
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

fn narma10_recording_evaluates_to_the_offline_nrmse() {
    let file = recording("narma10.mcap");
    let cfg = recorded_config(&file);
    let offline = swrc::tasks::experiment::run_narma10(&cfg.clone().validated().unwrap()).unwrap();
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
    let want = swrc::tasks::experiment::memory_capacity_for_input(
        &mc_cfg.clone().validated().unwrap(),
        &rec_u,
    )
    .unwrap();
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

fn lorenz_recording_evaluates_to_the_offline_vpt() {
    let file = recording("lorenz.mcap");
    let cfg = recorded_config(&file);
    let offline = swrc::tasks::lorenz::run_lorenz(&cfg.clone().validated().unwrap()).unwrap();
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

/// A copy of `file` without the messages of `drop` (topic suffix, step).
fn copy_without(file: &Path, out: &Path, drop: &[(&str, u64)]) {
    use swrc::recording::writer::OfferedQos;
    use swrc::recording::{McapRecorder, RecordOptions};
    let _ = std::fs::remove_file(out);
    let rec = Recording::open(file).unwrap();
    let mut w = McapRecorder::create(out, &RecordOptions::default()).unwrap();
    if let Some(md) = rec.metadata(swrc::recording::RUN_METADATA) {
        w.write_metadata(swrc::recording::RUN_METADATA, md.clone())
            .unwrap();
    }
    let mut dropped = 0;
    rec.for_each(|m| {
        let ty = m.message_type.unwrap();
        let step = ty.decode(m.data).unwrap().step();
        if drop
            .iter()
            .any(|(t, k)| m.channel.topic.ends_with(t) && step == Some(*k))
        {
            dropped += 1;
            return Ok(());
        }
        let ch = w.channel(&m.channel.topic, ty, OfferedQos::for_type(ty))?;
        w.write(ch, m.log_time, m.publish_time, m.data)
    })
    .unwrap();
    assert_eq!(dropped, drop.len());
    w.finish().unwrap();
}

fn eval_refuses_a_recording_with_missing_steps_unless_told_to_skip() {
    let file = recording("narma10.mcap");
    let cfg = recorded_config(&file);
    let n = (cfg.burn_in + cfg.train + cfg.test) as u64;
    let (r_gap, t_gap) = (cfg.burn_in as u64 + 12, n - 40);
    let gappy = std::env::temp_dir().join(format!("swrc-gappy-{}.mcap", std::process::id()));
    copy_without(&file, &gappy, &[("/readout", r_gap), ("/target", t_gap)]);
    let err = evaluate(&gappy, &args(&gappy, EvalTask::Narma10))
        .unwrap_err()
        .to_string();
    for w in [
        format!("{} readouts recorded for a schedule of {n} steps", n - 1),
        format!("readout step {r_gap}"),
        format!("target step {t_gap}"),
        "--on-gap skip".to_string(),
    ] {
        assert!(err.contains(&w), "'{w}' missing from: {err}");
    }
    // mc cannot skip: it needs every step.
    let err = evaluate(&gappy, &args(&gappy, EvalTask::Mc))
        .unwrap_err()
        .to_string();
    assert!(err.contains("mc needs every step"), "{err}");

    let mut a = args(&gappy, EvalTask::Narma10);
    a.on_gap = OnGap::Skip;
    let e = evaluate(&gappy, &a).unwrap();
    assert!(e.partial);
    assert_eq!(
        (
            e.missing_steps["readout"].count,
            &e.missing_steps["readout"].listed
        ),
        (1, &vec![r_gap])
    );
    assert_eq!(e.missing_steps["target"].listed, vec![t_gap]);
    assert!(!e.missing_steps.contains_key("signal"));
    assert_eq!(e.steps, n - 1, "recorded readouts");
    let r = e.readout.as_ref().unwrap();
    assert_eq!(r.steps, n - 2, "readouts used: both gap steps left out");
    assert!(r.nrmse.unwrap().is_finite());

    // The CLI: refused with exit 1; with --on-gap skip, marked partial, and its JSON
    // holds each key once.
    let swrc = |extra: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_swrc"))
            .args(["eval", "--task", "narma10"])
            .arg(&gappy)
            .args(extra)
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let (code, _, err) = swrc(&[]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains(&format!("readout step {r_gap}")), "{err}");
    let (code, out, err) = swrc(&["--on-gap", "skip", "--json"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains("partial"), "{out}");
    let line = out.lines().last().unwrap();
    for key in ["task", "steps", "recorded_readouts", "partial", "nrmse"] {
        assert_eq!(
            line.matches(&format!("\"{key}\":")).count(),
            1,
            "key {key} once in: {line}"
        );
    }
    let j: serde_json::Value = serde_json::from_str(line).unwrap();
    assert_eq!(j["partial"], true);
    assert_eq!(j["missing_steps"]["readout"]["listed"][0], r_gap);
    let _ = std::fs::remove_file(&gappy);
}

fn main() {
    common::run(vec![
        trial!(narma10_recording_evaluates_to_the_offline_nrmse),
        trial!(lorenz_recording_evaluates_to_the_offline_vpt),
        trial!(
            shipped_recordings_are_read_by_the_independent_reader,
            MCAP_READER
        ),
        trial!(eval_reports_settings_that_do_not_match_the_recording),
        trial!(eval_refuses_a_recording_with_missing_steps_unless_told_to_skip),
    ]);
}
