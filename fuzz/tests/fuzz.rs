//! A few thousand seeded mutations per parser in CI: no panic, no hang (the harness's
//! watchdog aborts on one), bounded memory. The long run is
//! `cargo run --release -p swrc-fuzz -- --execs 1000000 --jobs 2` (docs/ROBUSTNESS.md, "Fuzzing").

use std::time::Duration;
use swrc_fuzz::{FuzzOptions, Target, run};

fn fuzz(target: Target, execs: u64) {
    let dir = swrc_fuzz::default_work_dir().join(target.name());
    let opts = FuzzOptions {
        targets: vec![target],
        execs,
        seed: 20261217,
        work_dir: dir.clone(),
        hang_limit: Duration::from_secs(20),
        jobs: 1,
    };
    let reports = run(&opts, &|_, _| {}).expect("fuzz run");
    let r = &reports[0];
    eprintln!("{r:?}");
    assert_eq!(r.execs, execs);
    assert_eq!(
        r.panics,
        0,
        "{} panicked: {:?}",
        target.name(),
        r.first_panic
    );
    // The mutations must reach past the first check: some inputs accepted, some refused.
    assert!(
        r.accepted > 0,
        "{}: no mutated input was accepted",
        target.name()
    );
    assert!(
        r.refused > 0,
        "{}: no mutated input was refused",
        target.name()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn cdr_decoding_survives_mutation() {
    fuzz(Target::Cdr, 20_000);
}

#[test]
fn toml_config_survives_mutation() {
    fuzz(Target::Config, 3_000);
}

#[test]
fn launch_yaml_survives_mutation() {
    fuzz(Target::Launch, 2_000);
}

#[test]
fn ros_args_and_params_files_survive_mutation() {
    fuzz(Target::RosArgs, 3_000);
}

#[test]
fn mcap_reader_survives_mutation() {
    fuzz(Target::Mcap, 2_000);
}

#[test]
fn unknown_target_is_refused_by_name() {
    let e = Target::parse("yaml").unwrap_err().to_string();
    assert!(
        e.contains("--target") && e.contains("yaml") && e.contains("ros-args"),
        "{e}"
    );
}
