//! The kernel backend: the file format (numpy-readable, hashed, refused when it does not
//! match the run), the device against the direct sum of its kernels, a real calibration of
//! a small film (symmetry, linearity) and the kernel-vs-LLG check.

mod common;

use common::trial;
use libtest_mimic::{Completion, Failed, Trial};
use std::process::Command;
use std::sync::Arc;
use swrc::device::{ContactStates, Device};
use swrc::kernel::device::{KernelDevice, KernelSpec};
use swrc::kernel::file::{Calibration, FilmSpec, KernelFile};

fn lcg(seed: &mut u64) -> f64 {
    *seed = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*seed >> 11) as f64) / ((1u64 << 53) as f64) - 0.5
}

fn film(np: usize) -> FilmSpec {
    FilmSpec {
        ms: 1e6,
        aex: 23.5e-12,
        alpha: 5e-2,
        mu0_h0: 1.5,
        gamma: 1.7595e11,
        thickness: 4e-9,
        polarization: 1.0,
        mesh: 16,
        cell: 20e-9,
        absorbing_width: 32e-9,
        absorbing_alpha: 0.5,
        np,
        r0: 80e-9,
        contact_radius: 20e-9,
    }
}

/// A file of random step responses (decaying), with the 180-degree symmetry when `c2`,
/// linearised about `bias` jc.
fn synthetic(np: usize, t: usize, c2: bool, bias: f64, seed: u64) -> KernelFile {
    let mut seed = seed;
    let mut step = vec![0.0; 3 * np * np * t];
    let h = np / 2;
    for c in 0..3 {
        for i in 0..np {
            for j in 0..np {
                if c2 && i >= h {
                    continue;
                }
                let mut s = 0.0;
                for k in 0..t {
                    s += lcg(&mut seed) * (-(k as f64) / 30.0).exp() * 1e-3;
                    step[((c * np + i) * np + j) * t + k] = s;
                    if c2 {
                        let (ii, jj) = (i + h, (j + h) % np);
                        step[((c * np + ii) * np + jj) * t + k] = s;
                    }
                }
            }
        }
    }
    let m0: Vec<f64> = (0..3 * np)
        .map(|k| if k >= 2 * np { 1.0 } else { 1e-5 * k as f64 })
        .collect();
    let calibration = Calibration {
        integrator: "rk45".into(),
        max_err: Some(1e-8),
        dt: None,
        relax_time: 1e-9,
        relax_alpha: 0.5,
        sample_dt: 25e-12,
        n_samples: t,
        amplitude_jc: 0.25,
        bias_jc: bias,
        jc: 1.59e11,
        sources_measured: (0..np).collect(),
        symmetry: if c2 { "c2".into() } else { "none".into() },
        symmetry_check: None,
        linearity: Vec::new(),
        settle: 1e-3,
        window_s: 1e-9,
        max_duration_s: 1e-8,
        duration_s: vec![t as f64 * 25e-12; np],
        tail_rel_l1: 0.0,
        wall_s: 0.0,
        threads: 1,
        swrc_version: "test".into(),
    };
    KernelFile::new(film(np), calibration, m0, step)
}

/// The device equals m0 + sum_j sum_l K_ij[l] sigma_j[n - l], sigma = J / jc - bias (and
/// -bias before the first slot, over the kernel's length), with K from the step responses,
/// for the C2 block path, the general path, `isolated` and an operating point, fed in
/// uneven segments; theta = 2 samples.
fn device_equals_the_direct_sum_of_its_kernels() {
    for (c2, isolated, bias) in [
        (true, false, 0.0),
        (false, false, 0.0),
        (true, true, 0.0),
        (false, false, 0.3),
    ] {
        let np = 6;
        let t = 150;
        let file = Arc::new(synthetic(np, t, c2, bias, 5));
        let p = 2;
        let mut dev = KernelDevice::new(KernelSpec {
            file: file.clone(),
            theta: 50e-12,
            isolated,
        })
        .unwrap();
        assert_eq!(
            dev.n_convolutions(),
            if isolated {
                np
            } else if c2 {
                np * np / 2
            } else {
                np * np
            }
        );
        let slots = 260;
        let mut seed = 9;
        let currents: Vec<f64> = (0..slots * np)
            .map(|_| (lcg(&mut seed) + 0.5) * 3e11)
            .collect();
        let mut got = ContactStates::new(np);
        let mut out = ContactStates::new(np);
        let mut at = 0;
        for seg in [1usize, 33, 7, 100, 119] {
            dev.process(&currents[at * np..(at + seg) * np], &mut out)
                .unwrap();
            got.mx.extend_from_slice(&out.mx);
            got.my.extend_from_slice(&out.my);
            got.mz.extend_from_slice(&out.mz);
            at += seg;
        }
        let s_at = |c: usize, i: usize, j: usize, q: usize| file.step_at_time_index(c, i, j, q);
        let mut worst = 0.0_f64;
        for n in 0..slots {
            for i in 0..np {
                let mut m = [file.m0[i], file.m0[np + i]];
                for j in 0..np {
                    if isolated && i != j {
                        continue;
                    }
                    for l in 0..t.div_ceil(p) {
                        let sigma = if l <= n {
                            currents[(n - l) * np + j] / file.calibration.jc - bias
                        } else {
                            -bias
                        };
                        for c in 0..2 {
                            let k = s_at(c, i, j, (l + 1) * p) - s_at(c, i, j, l * p);
                            m[c] += k * sigma;
                        }
                    }
                }
                let k = n * np + i;
                worst = worst
                    .max((got.mx[k] - m[0]).abs())
                    .max((got.my[k] - m[1]).abs());
                let mz = 1.0 - 0.5 * (got.mx[k].powi(2) + got.my[k].powi(2));
                assert_eq!(got.mz[k], mz);
            }
        }
        assert!(
            worst < 1e-12,
            "c2 {c2} isolated {isolated} bias {bias}: worst {worst:e}"
        );
        // reset restores the start, the bias's history included.
        dev.reset();
        assert_eq!(dev.simulated_time(), 0.0);
        dev.process(&currents[..np], &mut out).unwrap();
        assert_eq!(out.mx[..], got.mx[..np]);
    }
}

/// A calibration about the protocol's mean current: the film settled under 0.25 jc at every
/// contact (m0 that state, tilted from the relaxed film), every source driven (the bias
/// breaks the C2 symmetry), and the device, with no current, starts where the relaxed film
/// is: m_op - 0.25 sum_j S_ij(end) within 1% of the tilt.
fn a_biased_calibration_linearises_about_the_operating_point() {
    let dir = std::env::temp_dir().join(format!("swrc-kernel-bias-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let film = ["--mesh", "16", "--cell", "20e-9", "--alpha", "5e-2"];
    let short = [
        "--max-duration",
        "5e-9",
        "--window",
        "0.5e-9",
        "--check-window",
        "0",
    ];
    let mut files = Vec::new();
    for bias in ["0", "0.25"] {
        let out = dir.join(format!("film16-bias{bias}.npz"));
        let mut args = vec!["calibrate", "--bias", bias, "-o", out.to_str().unwrap()];
        args.extend(film);
        args.extend(short);
        args.push("--json");
        let (ok, stdout, stderr) = swrc(&args);
        assert!(ok, "{stdout}\n{stderr}");
        let c = last_json(&stdout);
        assert_eq!(c["bias_jc"].as_f64(), Some(bias.parse().unwrap()));
        files.push(Arc::new(KernelFile::load(&out).unwrap()));
    }
    let (rest, op) = (&files[0], &files[1]);
    assert_eq!(rest.calibration.symmetry, "c2");
    assert_eq!(op.calibration.symmetry, "none");
    assert_eq!(op.calibration.sources_measured, (0..8).collect::<Vec<_>>());
    let np = 8;
    let t = op.n_samples();
    let tilt = (0..2 * np)
        .map(|k| (op.m0[k] - rest.m0[k]).abs())
        .fold(0.0, f64::max);
    assert!(tilt > 1e-3, "the bias tilts the contacts: {tilt:e}");
    let mut dev = KernelDevice::new(KernelSpec {
        file: op.clone(),
        theta: 25e-12,
        isolated: false,
    })
    .unwrap();
    let mut out = ContactStates::new(np);
    dev.process(&vec![0.0; np], &mut out).unwrap();
    let mut worst = 0.0_f64;
    for i in 0..np {
        // No current in the first slot: sigma = -0.25 over the whole kernel.
        let sum = |c: usize| -> f64 {
            (0..np)
                .map(|j| op.step_at_time_index(c, i, j, t) - op.step_at_time_index(c, i, j, 0))
                .sum()
        };
        let (ex, ey) = (op.m0[i] - 0.25 * sum(0), op.m0[np + i] - 0.25 * sum(1));
        assert!((out.mx[i] - ex).abs() < 1e-12 && (out.my[i] - ey).abs() < 1e-12);
        worst = worst
            .max((out.mx[i] - rest.m0[i]).abs())
            .max((out.my[i] - rest.m0[np + i]).abs());
    }
    assert!(
        worst < 1e-2 * tilt,
        "start {worst:e} off the relaxed film, tilt {tilt:e}"
    );
    // The symmetry check needs the C2 symmetry: a biased calibration skips it.
    let out = dir.join("bias-check.npz");
    let mut args = vec!["calibrate", "--bias", "-0.25", "-o", out.to_str().unwrap()];
    args.extend(film);
    args.extend([
        "--max-duration",
        "0.5e-9",
        "--window",
        "0.25e-9",
        "--check-window",
        "0.25e-9",
    ]);
    args.extend(["--linearity", "0.5", "--json"]);
    let (ok, stdout, stderr) = swrc(&args);
    assert!(ok, "{stdout}\n{stderr}");
    let c = last_json(&stdout);
    assert!(c["symmetry_check"].is_null(), "{c}");
    assert_eq!(c["linearity"].as_array().unwrap().len(), 1);
    let (ok, _, stderr) = swrc(&["calibrate", "--bias", "3", "-o", "x.npz"]);
    assert!(
        !ok && stderr.contains("bias") && stderr.contains("-2 <= bias <= 2"),
        "{stderr}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

fn theta_must_be_a_multiple_of_the_sampling_interval() {
    let file = Arc::new(synthetic(4, 20, true, 0.0, 1));
    let e = KernelDevice::new(KernelSpec {
        file,
        theta: 60e-12,
        isolated: false,
    })
    .err()
    .expect("refused")
    .to_string();
    assert!(e.contains("theta") && e.contains("2.5e-11"), "{e}");
}

fn files_round_trip_and_damage_or_another_film_is_refused() {
    let dir = std::env::temp_dir().join(format!("swrc-kernel-files-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = synthetic(4, 30, true, 0.0, 2);
    let path = dir.join("k.npz");
    f.save(&path).unwrap();
    assert_eq!(KernelFile::load(&path).unwrap(), f);
    // One flipped bit in the step data: the member CRC or the content hash catches it.
    let mut bytes = std::fs::read(&path).unwrap();
    let at = bytes.len() - 200;
    bytes[at] ^= 0x10;
    std::fs::write(dir.join("bad.npz"), &bytes).unwrap();
    let e = KernelFile::load(&dir.join("bad.npz"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("CRC-32") || e.contains("content hash"), "{e}");
    // Another film: each difference is named.
    let mut other = f.film.clone();
    other.alpha = 5e-3;
    other.mesh = 32;
    let d = f.film.differences(&other);
    assert_eq!(d.len(), 2, "{d:?}");
    assert_eq!(d[0], "mesh: file 16, run 32", "{d:?}");
    assert!(d[1].starts_with("alpha: file 5e-2, run 5e-3"), "{d:?}");
    std::fs::remove_dir_all(&dir).ok();
}

fn swrc(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_swrc"))
        .args(args)
        .env_remove("SWRC_KERNEL_DIR")
        .output()
        .expect("swrc runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn last_json(stdout: &str) -> serde_json::Value {
    serde_json::from_str(stdout.lines().last().unwrap_or_default()).expect("JSON line")
}

/// A real calibration of a 16 x 16 film: the mapped source equals the measured one, the
/// response is linear, numpy reads the file and its hash, and a run on it reports the file.
/// The numpy reading needs a Python with numpy: without it the rest still runs, and the test
/// is then reported as ignored, with the reason, rather than as passed.
fn a_small_film_calibrates_and_runs() -> Result<Completion, Failed> {
    let dir = std::env::temp_dir().join(format!("swrc-kernel-cal-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("film16.npz");
    let o = out.to_str().unwrap();
    let film = ["--mesh", "16", "--cell", "20e-9", "--alpha", "5e-2"];
    let mut args = vec!["calibrate"];
    args.extend(film);
    args.extend([
        "-o",
        o,
        "--max-duration",
        "2e-9",
        "--window",
        "0.5e-9",
        "--check-window",
        "0.5e-9",
        "--json",
    ]);
    let (ok, stdout, stderr) = swrc(&args);
    assert!(ok, "{stdout}\n{stderr}");
    let c = last_json(&stdout);
    assert_eq!(c["symmetry"], "c2");
    assert_eq!(c["sources_measured"].as_array().unwrap().len(), 4);
    let sym = c["symmetry_check"]["rel_rms"].as_f64().unwrap();
    assert!(sym < 1e-9, "mapped vs measured source 4: {sym:e}");
    for l in c["linearity"].as_array().unwrap() {
        let r = l["rel_rms"].as_f64().unwrap();
        // Up to 4x the calibration's amplitude: linear to better than 1%.
        assert!(r < 1e-2, "{l}");
        assert!(r > 0.0, "a nonlinear film is never exactly linear: {l}");
    }
    // An existing output is refused without --overwrite.
    let (ok, _, stderr) = swrc(&args);
    assert!(!ok && stderr.contains("--overwrite"), "{stderr}");

    let numpy = common::python_with(&["numpy"]);
    if let Ok(python) = &numpy {
        let py = format!(
            "import numpy as np, json, hashlib\n\
             z = np.load('{o}')\n\
             s = json.loads(str(z['spec']))\n\
             h = 'sha256:' + hashlib.sha256(z['m0'].tobytes() + z['step'].tobytes()).hexdigest()\n\
             assert h == s['content_hash'], (h, s['content_hash'])\n\
             assert z['step'].shape == (3, 8, 8, s['calibration']['n_samples'])\n\
             assert np.array_equal(z['step'][:, 4:, 4:], z['step'][:, :4, :4])\n\
             print(s['film']['mesh'], z['step'].dtype)"
        );
        let out = Command::new(python).args(["-c", &py]).output().unwrap();
        assert!(
            out.status.success(),
            "numpy: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert_eq!(String::from_utf8_lossy(&out.stdout).trim(), "16 float64");
    }

    let mut run = vec![
        "run",
        "narma10",
        "--backend",
        "kernel",
        "--kernels",
        o,
        "--json",
    ];
    run.extend(film);
    let (ok, stdout, stderr) = swrc(&run);
    assert!(ok, "{stdout}\n{stderr}");
    let r = last_json(&stdout);
    assert_eq!(r["backend"], "kernel");
    assert_eq!(r["kernels"]["file"], o);
    assert_eq!(r["kernels"]["hash"], c_hash(&out));
    assert!(r["nrmse"].as_f64().unwrap().is_finite());

    // The same file for another alpha is refused, naming what differs.
    let mut wrong = vec!["run", "mc", "--backend", "kernel", "--kernels", o];
    wrong.extend(["--mesh", "16", "--cell", "20e-9", "--alpha", "5e-3"]);
    let (ok, _, stderr) = swrc(&wrong);
    assert!(!ok, "another film accepted");
    assert!(stderr.contains("alpha: file 5e-2, run 5e-3"), "{stderr}");
    std::fs::remove_dir_all(&dir).ok();
    match numpy {
        Ok(_) => Ok(Completion::Completed),
        Err(why) => common::missing(&format!("numpy reading not checked: {why}")),
    }
}

fn c_hash(path: &std::path::Path) -> String {
    KernelFile::load(path).unwrap().content_hash
}

/// `swrc physics kernel-check --quick`: the kernel backend follows direct LLG on the same
/// film and input.
fn kernel_check_quick_follows_direct_llg() {
    let dir = std::env::temp_dir().join(format!("swrc-kernel-check-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cache = dir.join("llg.npz");
    let cache = cache.to_str().unwrap();
    let args = [
        "physics",
        "kernel-check",
        "--quick",
        "--llg-cache",
        cache,
        "--json",
    ];
    let (ok, stdout, stderr) = swrc(&args);
    assert!(ok, "{stdout}\n{stderr}");
    let c = last_json(&stdout);
    assert_eq!(c["llg_cached"], false);
    // Again: the direct runs come from the cache, every figure the same.
    let (ok, stdout, stderr) = swrc(&args);
    assert!(ok, "{stdout}\n{stderr}");
    let again = last_json(&stdout);
    assert_eq!(again["llg_cached"], true);
    for key in [
        "trace_rel_rms",
        "mc_llg",
        "mc_kernel",
        "nrmse_llg",
        "nrmse_kernel",
    ] {
        assert_eq!(again[key], c[key], "{key}");
    }
    // A file that is not a cache is refused before any run, and left alone.
    let other = dir.join("other.npz");
    std::fs::write(&other, b"not a cache").unwrap();
    let (ok, _, stderr) = swrc(&[
        "physics",
        "kernel-check",
        "--quick",
        "--llg-cache",
        other.to_str().unwrap(),
    ]);
    assert!(!ok && stderr.contains("llg_cache"), "{stderr}");
    assert_eq!(std::fs::read(&other).unwrap(), b"not a cache");
    std::fs::remove_dir_all(&dir).ok();
    for key in [
        "trace_rel_rms",
        "trace_rel_rms_half",
        "trace_rel_rms_double",
        "mc_llg",
        "mc_kernel",
        "nrmse_llg",
        "nrmse_kernel",
    ] {
        assert!(c[key].as_f64().is_some_and(f64::is_finite), "{key}: {c}");
    }
    let t = c["trace_rel_rms"].as_f64().unwrap();
    assert!(t <= 0.05, "trace {t}");
    // Linear response: the error grows with the drive.
    let (half, double) = (
        c["trace_rel_rms_half"].as_f64().unwrap(),
        c["trace_rel_rms_double"].as_f64().unwrap(),
    );
    assert!(half < t && t < double, "{half} {t} {double}");
}

fn main() {
    common::run(vec![
        trial!(device_equals_the_direct_sum_of_its_kernels),
        trial!(a_biased_calibration_linearises_about_the_operating_point),
        trial!(theta_must_be_a_multiple_of_the_sampling_interval),
        trial!(files_round_trip_and_damage_or_another_film_is_refused),
        Trial::ignorable_test(
            "a_small_film_calibrates_and_runs",
            a_small_film_calibrates_and_runs,
        ),
        trial!(kernel_check_quick_follows_direct_llg),
    ]);
}
