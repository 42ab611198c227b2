//! Checkpoints of `llg` runs: a run journalled with checkpoints, and a run resumed from a
//! checkpoint taken mid-run, give the uninterrupted run's figures bit for bit; checkpoints
//! of other runs, and damaged ones, are refused. On a tiny film (16 x 16 cells of 10 nm,
//! 4 contacts x 4 virtual nodes of 25 ps, 120 input steps).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use swrc::config::{Backend, RunConfig, TaskKind, ValidConfig};
use swrc::device::checkpoint::{CheckpointOptions, checkpointing};
use swrc::device::factory::build_device;
use swrc::device::{ContactStates, Device};
use swrc::tasks::experiment::{NarmaReport, run_narma10_with};

/// Input steps between checkpoints: 120 steps end 20 after the last one.
const EVERY: u64 = 25;

fn tiny(seed: u64) -> ValidConfig {
    let mut c = RunConfig {
        backend: Backend::Llg,
        mesh: 16,
        cell: 10e-9,
        np: 4,
        nv: 4,
        theta: 0.025e-9,
        burn_in: 30,
        train: 60,
        test: 30,
        seed,
        ..RunConfig::default()
    };
    c.scale_llg_geometry(false, false);
    c.validated_for(TaskKind::Narma10).unwrap()
}

fn fingerprint(cfg: &ValidConfig) -> String {
    format!("{}\nnarma10", serde_json::to_string(cfg).unwrap())
}

fn options(cfg: &ValidConfig, save: Option<&Path>, resume: Option<&Path>) -> CheckpointOptions {
    CheckpointOptions {
        save: save.map(Path::to_path_buf),
        every: EVERY,
        resume: resume.map(Path::to_path_buf),
        slots_per_step: cfg.nv,
        fingerprint: fingerprint(cfg),
    }
}

fn work_dir(test: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("swrc-checkpoint-{test}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Passes every call on and counts the slots the film really computes.
struct Counting {
    inner: Box<dyn Device>,
    slots: Arc<AtomicU64>,
}

impl Device for Counting {
    fn n_contacts(&self) -> usize {
        self.inner.n_contacts()
    }
    fn slot_duration(&self) -> f64 {
        self.inner.slot_duration()
    }
    fn backend(&self) -> &'static str {
        self.inner.backend()
    }
    fn process(&mut self, currents: &[f64], out: &mut ContactStates) -> swrc::Result<()> {
        self.inner.process(currents, out)?;
        self.slots
            .fetch_add(out.n_slots() as u64, Ordering::Relaxed);
        Ok(())
    }
    fn reset(&mut self) {
        self.inner.reset();
    }
    fn simulated_time(&self) -> f64 {
        self.inner.simulated_time()
    }
    fn save_state(&self) -> Option<Vec<u8>> {
        self.inner.save_state()
    }
    fn restore_state(&mut self, state: &[u8]) -> swrc::Result<()> {
        self.inner.restore_state(state)
    }
}

/// The run's figures as bits, for comparisons to the last digit.
fn figures(r: &NarmaReport) -> Vec<u64> {
    let mut v = vec![
        r.nrmse.to_bits(),
        r.nrmse_paper.to_bits(),
        r.train_nrmse.to_bits(),
        r.rank as u64,
        r.n_features as u64,
    ];
    v.extend(r.test_prediction.iter().map(|p| p.to_bits()));
    v
}

/// NARMA10 on the config's film, through the checkpoint wrapper when `opts` is given;
/// returns the figures and the slots the film computed.
fn run(cfg: &ValidConfig, opts: Option<CheckpointOptions>) -> swrc::Result<(Vec<u64>, u64)> {
    let slots = Arc::new(AtomicU64::new(0));
    let film = Box::new(Counting {
        inner: build_device(cfg)?.0,
        slots: slots.clone(),
    });
    let mut device: Box<dyn Device> = match opts {
        Some(o) => checkpointing(o)?(0, film)?,
        None => film,
    };
    let report = run_narma10_with(cfg, device.as_mut())?;
    Ok((figures(&report), slots.load(Ordering::Relaxed)))
}

#[test]
fn checkpointed_and_resumed_llg_runs_equal_the_uninterrupted_run() {
    let dir = work_dir("resume");
    let file = dir.join("run.ckpt");
    let cfg = tiny(1);
    let slots = (cfg.total_steps() * cfg.nv) as u64;
    let (plain, computed) = run(&cfg, None).unwrap();
    assert_eq!(computed, slots);
    // (a) Checkpointing every 25 steps changes nothing.
    let (journalled, _) = run(&cfg, Some(options(&cfg, Some(&file), None))).unwrap();
    assert_eq!(journalled, plain);
    assert!(file.exists() && !dir.join("run.ckpt.tmp").exists());
    // (b) Its last checkpoint is at step 100 of 120: resuming computes only the last 20,
    // and goes on checkpointing (here every 10 steps: at 110 and at the end).
    let again = dir.join("again.ckpt");
    let mut o = options(&cfg, Some(&again), Some(&file));
    o.every = 10;
    let (resumed, computed) = run(&cfg, Some(o)).unwrap();
    assert_eq!(resumed, plain);
    assert_eq!(computed, 20 * cfg.nv as u64);
    // Resumed from the end, the run is all journal.
    let (twice, computed) = run(&cfg, Some(options(&cfg, None, Some(&again)))).unwrap();
    assert_eq!(twice, plain);
    assert_eq!(computed, 0);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn checkpoints_of_other_runs_and_damaged_ones_are_refused() {
    let dir = work_dir("refuse");
    let file = dir.join("run.ckpt");
    let cfg = tiny(1);
    run(&cfg, Some(options(&cfg, Some(&file), None))).unwrap();
    let name = file.display().to_string();
    // (c) Other settings: the differing key is named.
    let other = tiny(2);
    let e = checkpointing(options(&other, None, Some(&file)))
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains(&name) && e.contains("another run") && e.contains("seed"),
        "{e}"
    );
    // Same fingerprint, other input currents: refused where the journal ends.
    let shifted = tiny(3);
    let mut o = options(&shifted, None, Some(&file));
    o.fingerprint = fingerprint(&cfg);
    let e = run(&shifted, Some(o)).unwrap_err().to_string();
    assert!(e.contains(&name) && e.contains("other currents"), "{e}");
    // Truncated and flipped files.
    let bytes = std::fs::read(&file).unwrap();
    let bad = dir.join("bad.ckpt");
    let bad_name = bad.display().to_string();
    let refuse = |content: &[u8]| {
        std::fs::write(&bad, content).unwrap();
        checkpointing(options(&cfg, None, Some(&bad)))
            .err()
            .unwrap()
            .to_string()
    };
    let e = refuse(&bytes[..bytes.len() - 1000]);
    assert!(
        e.contains(&bad_name) && e.contains("truncated or corrupted"),
        "{e}"
    );
    let mut flipped = bytes.clone();
    flipped[bytes.len() / 2] ^= 0x40;
    let e = refuse(&flipped);
    assert!(e.contains(&bad_name) && e.contains("CRC32 mismatch"), "{e}");
    // A backend without a state cannot checkpoint.
    let mut response = (*cfg).clone();
    response.backend = Backend::Response;
    let response = response.validated_for(TaskKind::Narma10).unwrap();
    let dev = build_device(&response).unwrap().0;
    let wrap = checkpointing(options(&cfg, Some(&file), None)).unwrap();
    let e = wrap(0, dev).err().unwrap().to_string();
    assert!(e.contains("--checkpoint") && e.contains("response"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

/// The figures of `swrc run`'s final JSON line, without the wall time.
fn json_figures(stdout: &[u8]) -> serde_json::Map<String, serde_json::Value> {
    let text = String::from_utf8_lossy(stdout);
    let line = text.lines().last().unwrap_or_default();
    let v: serde_json::Value = serde_json::from_str(line).unwrap_or_else(|e| panic!("{e}: {text}"));
    let mut m = v.as_object().cloned().unwrap_or_default();
    m.remove("wall_s");
    m
}

fn swrc_run(dir: &Path, extra: &[&str]) -> Command {
    let cfg = dir.join("tiny.toml");
    std::fs::write(
        &cfg,
        "burn_in = 30\ntrain = 60\ntest = 30\nnp = 4\nnv = 4\ntheta = 0.025e-9\n",
    )
    .unwrap();
    let mut c = Command::new(env!("CARGO_BIN_EXE_swrc"));
    c.args([
        "run",
        "narma10",
        "--backend",
        "llg",
        "--mesh",
        "16",
        "--cell",
        "10e-9",
    ])
    .arg("--config")
    .arg(&cfg)
    .args(extra)
    .arg("--json");
    c
}

#[test]
fn a_killed_cli_run_resumes_to_the_same_json() {
    let dir = work_dir("cli");
    let file = dir.join("run.ckpt");
    let f = file.to_str().unwrap();
    let plain = swrc_run(&dir, &[]).output().unwrap();
    assert!(
        plain.status.success(),
        "{}",
        String::from_utf8_lossy(&plain.stderr)
    );
    // 120 steps are not a multiple of 7: even a run that ends before the kill leaves its
    // last checkpoint mid-run (step 119), so the resume always computes some steps live.
    let mut child = swrc_run(&dir, &["--checkpoint", f, "--checkpoint-every", "7"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let t0 = std::time::Instant::now();
    while !file.exists() && t0.elapsed().as_secs() < 60 {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let running = child.try_wait().unwrap().is_none();
    eprintln!(
        "checkpoint seen after {:.2} s; the run was {}",
        t0.elapsed().as_secs_f64(),
        if running {
            "killed mid-run"
        } else {
            "already done"
        }
    );
    // SIGKILL: no chance to finish cleanly, as when a batch job is killed.
    child.kill().ok();
    child.wait().unwrap();
    assert!(file.exists(), "no checkpoint within 60 s");
    let resumed = swrc_run(&dir, &["--resume", f]).output().unwrap();
    assert!(
        resumed.status.success(),
        "{}",
        String::from_utf8_lossy(&resumed.stderr)
    );
    let (want, got) = (json_figures(&plain.stdout), json_figures(&resumed.stdout));
    for (k, v) in &want {
        assert_eq!(got.get(k), Some(v), "{k}");
    }
    std::fs::remove_dir_all(&dir).ok();
}
