//! The run config through its public API: every refusal names its field and range, task
//! keys are checked for their task only, TOML errors and the reduced llg film's scaling.

use swrc::config::{Backend, IntegratorKind, ResponseKernel, RunConfig, TaskKind};
use swrc::micromag::device::PAPER_MESH;

fn err(f: impl FnOnce(&mut RunConfig)) -> String {
    let mut c = RunConfig::default();
    f(&mut c);
    let e = [
        TaskKind::Narma10,
        TaskKind::Mc,
        TaskKind::Ipc,
        TaskKind::Lorenz,
    ]
    .into_iter()
    .find_map(|t| c.clone().validated_for(t).err());
    e.expect("some task refuses the config").to_string()
}

#[test]
fn defaults_are_valid() {
    RunConfig::default().validate().unwrap();
}

#[test]
fn every_error_names_its_field() {
    let cases: Vec<(&str, Box<dyn FnOnce(&mut RunConfig)>)> = vec![
        ("np", Box::new(|c| c.np = 0)),
        ("nv", Box::new(|c| c.nv = 0)),
        ("theta", Box::new(|c| c.theta = -1.0)),
        ("alpha", Box::new(|c| c.alpha = 2.0)),
        ("r0", Box::new(|c| c.r0 = 10e-9)),
        ("contact_radius", Box::new(|c| c.contact_radius = 0.0)),
        ("speed", Box::new(|c| c.speed = Some(-3.0))),
        ("width", Box::new(|c| c.width = f64::NAN)),
        ("ms", Box::new(|c| c.ms = 0.0)),
        ("aex", Box::new(|c| c.aex = -1.0)),
        ("mu0_h0", Box::new(|c| c.mu0_h0 = 0.5)),
        ("gamma", Box::new(|c| c.gamma = 0.0)),
        ("thickness", Box::new(|c| c.thickness = 0.0)),
        ("rel_cutoff", Box::new(|c| c.kernel_cutoff = 2.0)),
        ("train", Box::new(|c| c.train = 3)),
        ("test", Box::new(|c| c.test = 3)),
        ("rcond", Box::new(|c| c.rcond = 0.0)),
        ("mc_max_delay", Box::new(|c| c.mc_max_delay = 0)),
        ("ipc_delays", Box::new(|c| c.ipc_delays = 1)),
        ("ipc_p", Box::new(|c| c.ipc_p = 1.5)),
        (
            "lorenz_trajectories",
            Box::new(|c| c.lorenz_trajectories = 0),
        ),
        ("lorenz_ridge", Box::new(|c| c.lorenz_ridge = -1.0)),
        ("lorenz_threshold", Box::new(|c| c.lorenz_threshold = 0.0)),
        (
            "np x nv",
            Box::new(|c| {
                c.np = 64;
                c.nv = 256;
                c.r0 = 5e-7;
            }),
        ),
        (
            "ipc_delays",
            Box::new(|c| {
                c.ipc_delays = 200;
                c.train = 20_000;
            }),
        ),
    ];
    for (field, f) in cases {
        let e = err(f);
        assert!(e.contains(field), "error for {field} does not name it: {e}");
        assert!(
            e.contains("expected"),
            "error for {field} gives no range: {e}"
        );
    }
}

#[test]
fn llg_keys_are_checked_and_named() {
    let llg = |f: fn(&mut RunConfig)| {
        let mut c = RunConfig {
            backend: Backend::Llg,
            ..RunConfig::default()
        };
        f(&mut c);
        c.validate().map_err(|e| e.to_string())
    };
    llg(|_| {}).unwrap();
    type Case = (&'static str, fn(&mut RunConfig));
    let cases: Vec<Case> = vec![
        ("mesh", |c| c.mesh = 3),
        ("cell", |c| c.cell = 0.0),
        ("absorbing_width", |c| c.absorbing_width = -1e-9),
        ("absorbing_alpha", |c| c.absorbing_alpha = f64::NAN),
        ("llg_dt", |c| {
            c.llg_integrator = IntegratorKind::Rk4;
            c.llg_dt = 0.0;
        }),
        ("llg_relax", |c| c.llg_relax = -1.0),
        // 640 nm film with the paper's r0 = 250 nm: 70 nm from the edge.
        ("r0", |c| {
            c.mesh = 64;
            c.cell = 10e-9;
        }),
    ];
    for (field, f) in cases {
        let e = llg(f).unwrap_err();
        assert!(e.contains(field), "error for {field} does not name it: {e}");
        assert!(e.contains("expected"), "no range for {field}: {e}");
    }
    let e = llg(|c| {
        c.mesh = 64;
        c.cell = 10e-9;
    })
    .unwrap_err();
    assert!(e.contains("absorbing_width"), "{e}");
    // The response backend neither reads nor checks the llg keys, nor llg the kernel's.
    let mut c = RunConfig {
        mesh: 0,
        absorbing_alpha: f64::NAN,
        ..RunConfig::default()
    };
    c.validate().unwrap();
    let keys = ["mesh", "absorbing_alpha", "theta", "kernel"];
    assert_eq!(c.unused_keys(keys, None), vec!["mesh", "absorbing_alpha"]);
    let note = c.unused_note(&c.unused_keys(keys, None), None).unwrap();
    assert!(
        note.contains("mesh, absorbing_alpha not used by the response backend"),
        "{note}"
    );
    c.backend = Backend::Llg;
    c.mesh = PAPER_MESH;
    c.absorbing_alpha = 0.5;
    c.width = f64::NAN;
    c.validate().unwrap();
    assert_eq!(c.unused_keys(keys, None), vec!["kernel"]);
}

#[test]
fn task_keys_are_checked_only_for_their_task() {
    // NARMA10 with a short training block: mc_max_delay (default 100) is not its key.
    let c = RunConfig {
        train: 50,
        ipc_delays: 1,
        lorenz_trajectories: 0,
        ..RunConfig::default()
    };
    c.clone().validated_for(TaskKind::Narma10).unwrap();
    let e = c
        .clone()
        .validated_for(TaskKind::Mc)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("mc_max_delay = 100") && e.contains("< train"),
        "{e}"
    );
    let e = c
        .clone()
        .validated_for(TaskKind::Lorenz)
        .unwrap_err()
        .to_string();
    assert!(e.contains("lorenz_trajectories = 0"), "{e}");
    let unused = c.unused_keys(["mc_max_delay", "ipc_p", "theta"], Some(TaskKind::Mc));
    assert_eq!(unused, vec!["ipc_p"]);
}

#[test]
fn a_short_schedule_is_checked_against_the_chosen_tasks_keys_only() {
    // burn_in = 50 < mc_max_delay = 100 (the default): only MC needs that much history.
    let short = RunConfig {
        burn_in: 50,
        train: 200,
        test: 100,
        ..RunConfig::default()
    };
    for t in [TaskKind::Narma10, TaskKind::Lorenz, TaskKind::Ipc] {
        short.clone().validated_for(t).unwrap();
    }
    let e = short
        .clone()
        .validated_for(TaskKind::Mc)
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "invalid burn_in = 50: expected at least mc_max_delay = 100"
    );
    // IPC's own: the degree-2 window needs ipc_delays - 1 steps of history.
    let e = RunConfig {
        burn_in: 10,
        ..short
    }
    .validated_for(TaskKind::Ipc)
    .unwrap_err()
    .to_string();
    assert!(
        e.starts_with("invalid burn_in = 10: expected at least ipc_delays - 1 = 29"),
        "{e}"
    );
}

#[test]
fn real_values_in_errors_are_in_scientific_notation_where_small_or_large() {
    let e = |c: RunConfig| c.validate().unwrap_err().to_string();
    let theta = e(RunConfig {
        theta: -1e-10,
        ..RunConfig::default()
    });
    assert_eq!(
        theta,
        "invalid theta = -1e-10: expected 1e-12 s <= theta <= 1e-7 s"
    );
    let r0 = e(RunConfig {
        r0: 3e-8,
        ..RunConfig::default()
    });
    assert!(r0.starts_with("invalid r0 = 3e-8: expected"), "{r0}");
    let alpha = e(RunConfig {
        alpha: 2.0,
        ..RunConfig::default()
    });
    assert!(alpha.starts_with("invalid alpha = 2: expected"), "{alpha}");
}

#[test]
fn schedule_lengths_are_summed_with_checked_arithmetic() {
    let wrap = RunConfig {
        burn_in: usize::MAX,
        train: usize::MAX,
        test: 1002,
        ..RunConfig::default()
    };
    // usize::MAX + usize::MAX + 1002 wraps to 1000.
    assert_eq!(
        wrap.burn_in
            .wrapping_add(wrap.train)
            .wrapping_add(wrap.test),
        1000
    );
    let e = wrap.validate().unwrap_err().to_string();
    assert!(
        e.contains(&format!("burn_in = {}", usize::MAX)) && e.contains("at most 10000000"),
        "{e}"
    );
    assert_eq!(wrap.total_steps(), usize::MAX);
    let sum = RunConfig {
        burn_in: 6_000_000,
        train: 4_000_000,
        test: 10,
        ..RunConfig::default()
    };
    let e = sum.schedule_steps().unwrap_err().to_string();
    assert!(
        e.contains("burn_in + train + test = 6000000 + 4000000 + 10"),
        "{e}"
    );
    assert_eq!(RunConfig::default().schedule_steps().unwrap(), 11_000);
}

#[test]
fn toml_errors_give_line_and_column_without_the_text() {
    let dir = std::env::temp_dir().join(format!("swrc-config-echo-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("passwd");
    std::fs::write(
        &p,
        "theta = 1e-10
root:x:0:0:root:/root:/bin/bash
",
    )
    .unwrap();
    let e = RunConfig::from_toml_file(&p).unwrap_err().to_string();
    assert!(e.contains("line 2, column"), "{e}");
    assert!(!e.contains("/bin/bash"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn reduced_llg_films_scale_r0_and_the_absorbing_width() {
    let mut c = RunConfig {
        backend: Backend::Llg,
        mesh: 64,
        cell: 10e-9,
        ..RunConfig::default()
    };
    let note = c.scale_llg_geometry(false, false).unwrap();
    assert!(
        note.contains("r0") && note.contains("absorbing_width"),
        "{note}"
    );
    assert!((c.r0 - 160e-9).abs() < 1e-15 && (c.absorbing_width - 64e-9).abs() < 1e-15);
    c.validate().unwrap();
    // Explicit values stay; the paper's film and the response backend are untouched.
    let mut c = RunConfig {
        backend: Backend::Llg,
        mesh: 64,
        cell: 10e-9,
        r0: 150e-9,
        ..RunConfig::default()
    };
    c.scale_llg_geometry(true, false).unwrap();
    assert_eq!(c.r0, 150e-9);
    let mut c = RunConfig {
        backend: Backend::Llg,
        ..RunConfig::default()
    };
    assert!(c.scale_llg_geometry(false, false).is_none());
    let mut c = RunConfig {
        mesh: 64,
        cell: 10e-9,
        ..RunConfig::default()
    };
    assert!(c.scale_llg_geometry(false, false).is_none());
    assert_eq!(c.r0, 250e-9);
}

#[test]
fn toml_unknown_keys_and_bad_values_are_rejected() {
    let dir = std::env::temp_dir().join(format!("swrc-config-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("a.toml");
    std::fs::write(&p, "theta = 1e-10\nthetta = 2\n").unwrap();
    let e = RunConfig::from_toml_file(&p).unwrap_err().to_string();
    assert!(e.contains("thetta"), "{e}");
    std::fs::write(&p, "np = \"eight\"\n").unwrap();
    assert!(
        RunConfig::from_toml_file(&p)
            .unwrap_err()
            .to_string()
            .contains("np")
    );
    std::fs::write(&p, "np = 1e-10\n").unwrap();
    let e = RunConfig::from_toml_file(&p).unwrap_err().to_string();
    assert!(
        e.contains("invalid np = 1e-10: expected a whole number"),
        "{e}"
    );
    std::fs::write(&p, "alpha = 0.5e-2\nkernel = \"exchange\"\nmesh = 64.0\n").unwrap();
    let c = RunConfig::from_toml_file(&p).unwrap();
    assert_eq!(c.alpha, 5e-3);
    assert_eq!(c.kernel, ResponseKernel::Exchange);
    assert_eq!(c.mesh, 64);
    assert!(RunConfig::from_toml_file(&dir.join("missing.toml")).is_err());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_valid_config_is_checked_once_per_task() {
    let bad = RunConfig {
        np: 0,
        ..RunConfig::default()
    };
    assert!(bad.validated().unwrap_err().to_string().contains("np"));
    // Valid as a whole, but too short a training block for MC's delays.
    let short = RunConfig {
        train: 50,
        lorenz_trajectories: 0,
        ..RunConfig::default()
    };
    let v = short.clone().validated().unwrap();
    let e = v.check_task(TaskKind::Mc).unwrap_err().to_string();
    assert!(e.contains("mc_max_delay = 100"), "{e}");
    v.check_task(TaskKind::Narma10).unwrap();
    let n = v.for_task(TaskKind::Narma10).unwrap();
    n.check_task(TaskKind::Narma10).unwrap();
    // Checked for one task, still checked for another; the value derefs to the config.
    let e = n.check_task(TaskKind::Lorenz).unwrap_err().to_string();
    assert!(e.contains("lorenz_trajectories = 0"), "{e}");
    assert_eq!(n.train, 50);
    assert_eq!(n.into_inner(), short);
}
