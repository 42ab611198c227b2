//! Sharded sweeps: `swrc sweep --shard K/N` (or a scheduler's array index) and
//! `swrc sweep merge`, on a tiny 3 x 2 grid (np x theta, short schedule).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The scheduler variables a shard index may come from: cleared, so that a test run
/// inside an array job sees only what the test sets.
const SHARD_VARS: [&str; 4] = [
    "SLURM_ARRAY_TASK_ID",
    "SLURM_ARRAY_TASK_COUNT",
    "JOB_COMPLETION_INDEX",
    "SWRC_SHARD_COUNT",
];

fn swrc_env(args: &[&str], env: &[(&str, &str)]) -> (bool, String, String) {
    let mut c = Command::new(env!("CARGO_BIN_EXE_swrc"));
    for v in SHARD_VARS {
        c.env_remove(v);
    }
    let out = c.args(args).envs(env.iter().copied()).output().unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn ok(args: &[&str], env: &[(&str, &str)]) -> String {
    let (ok, out, err) = swrc_env(args, env);
    assert!(ok, "swrc {args:?} failed: {err}\n{out}");
    out
}

fn fails(args: &[&str], env: &[(&str, &str)]) -> String {
    let (ok, out, err) = swrc_env(args, env);
    assert!(!ok, "swrc {args:?} should fail:\n{out}");
    err
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("swrc-shard-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Values of the grid, first parameter fastest: point i is (NP[i % 3], THETA[i / 3]).
const NP: [&str; 3] = ["2", "3", "4"];
const THETA: [&str; 2] = ["1e-10", "2e-10"];
const POINTS: usize = 6;

/// `swrc sweep` over the tiny grid into `out`, plus `extra`.
fn sweep(out: &Path, extra: &[&str]) -> Vec<String> {
    let mut v: Vec<String> = [
        "sweep",
        "--task",
        "mc,ipc",
        "--param",
        "np",
        "--values",
        "2,3,4",
        "--param2",
        "theta",
        "--values2",
        "1e-10,2e-10",
        "--nv",
        "4",
        "--burn-in",
        "100",
        "--train",
        "300",
        "--test",
        "100",
        "--threads",
        "2",
        "--out",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    v.push(out.to_str().unwrap().to_string());
    v.extend(extra.iter().map(|s| s.to_string()));
    v
}

fn args(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

/// How merge and errors name point `i`.
fn named(i: usize) -> String {
    format!("#{i} (np = {}, theta = {})", NP[i % 3], THETA[i / 3])
}

/// The grid indices a shard's manifest lists.
fn manifest_points(dir: &Path, k: usize, n: usize) -> Vec<usize> {
    let path = dir.join(format!("shards/{k}-of-{n}.json"));
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    m["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as usize)
        .collect()
}

fn point_files(dir: &Path) -> BTreeSet<String> {
    std::fs::read_dir(dir.join("points"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect()
}

fn read(path: PathBuf) -> Vec<u8> {
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Four shards in their own folders, and four in one shared folder.
fn four_shards(root: &Path) -> (Vec<PathBuf>, PathBuf) {
    let dirs: Vec<PathBuf> = (0..4).map(|k| root.join(format!("s{k}"))).collect();
    let shared = root.join("shared");
    for (k, d) in dirs.iter().enumerate() {
        let shard = format!("{k}/4");
        let out = ok(&args(&sweep(d, &["--shard", &shard])), &[]);
        assert!(out.contains(&format!("shard {k}/4: ")), "{out}");
        ok(&args(&sweep(&shared, &["--shard", &shard])), &[]);
        // A shard writes only its points, never the sweep's files.
        assert!(!d.join("sweep.csv").exists());
    }
    (dirs, shared)
}

#[test]
fn four_shards_merge_to_the_unsharded_bytes() {
    let root = tmp("merge");
    let whole = root.join("whole");
    ok(&args(&sweep(&whole, &[])), &[]);
    let (dirs, shared) = four_shards(&root);
    // The shards are disjoint and cover the grid.
    let mut all: Vec<usize> = (0..4)
        .flat_map(|k| manifest_points(&dirs[k], k, 4))
        .collect();
    all.sort();
    assert_eq!(all, (0..POINTS).collect::<Vec<_>>());
    for (k, d) in dirs.iter().enumerate() {
        let want: BTreeSet<String> = manifest_points(d, k, 4)
            .iter()
            .map(|i| format!("{i:05}.json"))
            .collect();
        assert_eq!(point_files(d), want, "shard {k}");
    }
    let merged = root.join("merged");
    let mut m = vec!["sweep", "merge", "--out", merged.to_str().unwrap()];
    m.extend(dirs.iter().map(|d| d.to_str().unwrap()));
    let out = ok(&m, &[]);
    assert!(out.contains("wrote "), "{out}");
    // One shared folder: the merge writes into it by default.
    ok(&["sweep", "merge", shared.to_str().unwrap()], &[]);
    for file in ["sweep.csv", "sweep.json"] {
        let want = read(whole.join(file));
        assert_eq!(
            read(merged.join(file)),
            want,
            "{file} of the merge of 4 folders"
        );
        assert_eq!(read(shared.join(file)), want, "{file} of the shared folder");
    }
    let csv = String::from_utf8(read(whole.join("sweep.csv"))).unwrap();
    assert_eq!(csv.lines().count(), 1 + POINTS, "{csv}");
    for png in ["mc.png", "ipc.png"] {
        let want = read(whole.join(png));
        assert!(want.len() > 1000, "{png}");
        assert_eq!(read(merged.join(png)), want, "{png} of the merge");
    }
    std::fs::remove_dir_all(&root).ok();
}

#[test]
fn merge_refuses_missing_and_duplicated_points_naming_them() {
    let root = tmp("refuse");
    let (dirs, _) = four_shards(&root);
    let d: Vec<&str> = dirs.iter().map(|d| d.to_str().unwrap()).collect();
    let out = root.join("merged");
    let out = out.to_str().unwrap();
    // Shard 2 missing: each of its points is named, with its shard.
    let err = fails(&["sweep", "merge", "--out", out, d[0], d[1], d[3]], &[]);
    let lost = manifest_points(&dirs[2], 2, 4);
    assert!(!lost.is_empty());
    assert!(
        err.contains(&format!("{} of {POINTS} points are missing", lost.len())),
        "{err}"
    );
    for i in &lost {
        assert!(
            err.contains(&format!("{} of shard 2/4", named(*i))),
            "{err}"
        );
    }
    for i in (0..POINTS).filter(|i| !lost.contains(i)) {
        assert!(!err.contains(&named(i)), "{err}");
    }
    // The same folder twice: each of its points is named.
    let err = fails(
        &["sweep", "merge", "--out", out, d[0], d[1], d[2], d[3], d[1]],
        &[],
    );
    for i in manifest_points(&dirs[1], 1, 4) {
        assert!(
            err.contains(&named(i)) && err.contains("more than once"),
            "{err}"
        );
    }
    // Two folders holding the same point.
    let twin = manifest_points(&dirs[0], 0, 4)[0];
    let name = format!("points/{twin:05}.json");
    std::fs::copy(dirs[0].join(&name), dirs[3].join(&name)).unwrap();
    let err = fails(
        &["sweep", "merge", "--out", out, d[0], d[1], d[2], d[3]],
        &[],
    );
    assert!(
        err.contains(&format!("{} in {} and {}", named(twin), d[0], d[3])),
        "{err}"
    );
    assert!(!Path::new(out).join("sweep.csv").exists());
    std::fs::remove_dir_all(&root).ok();
}

#[test]
fn a_rerun_computes_only_the_missing_points() {
    let root = tmp("resume");
    let dir = root.join("s");
    let first = ok(&args(&sweep(&dir, &["--shard", "0/2"])), &[]);
    let mine = manifest_points(&dir, 0, 2);
    assert!(mine.len() >= 2, "{mine:?}");
    let files: Vec<PathBuf> = mine
        .iter()
        .map(|i| dir.join(format!("points/{i:05}.json")))
        .collect();
    assert!(
        first.contains(&format!("{} computed", mine.len())),
        "{first}"
    );
    // As a killed run leaves it: one point lost, and a half-written temporary file.
    let before: Vec<(Vec<u8>, std::time::SystemTime)> = files
        .iter()
        .map(|f| {
            (
                read(f.clone()),
                std::fs::metadata(f).unwrap().modified().unwrap(),
            )
        })
        .collect();
    std::fs::remove_file(&files[1]).unwrap();
    std::fs::write(dir.join("points/.00099.json.tmp.1"), "{\"settings").unwrap();
    let again = ok(&args(&sweep(&dir, &["--shard", "0/2"])), &[]);
    assert!(
        again.contains(&format!(
            "1 computed (#{}), {} already in",
            mine[1],
            mine.len() - 1
        )),
        "{again}"
    );
    for (k, f) in files.iter().enumerate() {
        let (bytes, mtime) = &before[k];
        // Recomputed with the same seed: the same numbers.
        assert_eq!(&read(f.clone()), bytes, "{}", f.display());
        let now = std::fs::metadata(f).unwrap().modified().unwrap();
        if k != 1 {
            assert_eq!(&now, mtime, "{} was rewritten", f.display());
        }
    }
    // The whole sweep in the same folder resumes too: only the other shard's points run.
    let rest = ok(&args(&sweep(&dir, &[])), &[]);
    assert!(
        rest.contains(&format!("{} computed", POINTS - mine.len()))
            && rest.contains(&format!("{} already in", mine.len())),
        "{rest}"
    );
    assert!(dir.join("sweep.csv").exists());
    std::fs::remove_dir_all(&root).ok();
}

#[test]
fn other_settings_on_disk_are_refused_naming_the_file() {
    let root = tmp("settings");
    let a = root.join("a");
    ok(&args(&sweep(&a, &["--shard", "0/2"])), &[]);
    // Another seed into the same folder: the manifest of the first run is named.
    let err = fails(&args(&sweep(&a, &["--shard", "1/2", "--seed", "2"])), &[]);
    assert!(
        err.contains("shards/0-of-2.json") && err.contains("config seed: 1 vs 2"),
        "{err}"
    );
    // Without the manifests, the point files themselves are checked.
    let first = manifest_points(&a, 0, 2)[0];
    std::fs::remove_dir_all(a.join("shards")).unwrap();
    let err = fails(&args(&sweep(&a, &["--shard", "0/2", "--seed", "2"])), &[]);
    assert!(
        err.contains(&format!("points/{first:05}.json")) && err.contains("other settings"),
        "{err}"
    );
    // Merging shards of different sweeps names what differs.
    let b = root.join("b");
    let c = root.join("c");
    ok(&args(&sweep(&b, &["--shard", "0/2"])), &[]);
    ok(&args(&sweep(&c, &["--shard", "1/2", "--seed", "3"])), &[]);
    let err = fails(
        &["sweep", "merge", b.to_str().unwrap(), c.to_str().unwrap()],
        &[],
    );
    assert!(
        err.contains("different sweeps") && err.contains("config seed: 1 vs 3"),
        "{err}"
    );
    std::fs::remove_dir_all(&root).ok();
}

#[test]
fn the_scheduler_index_is_picked_up_and_the_flag_wins() {
    let root = tmp("env");
    let flag = root.join("flag");
    ok(&args(&sweep(&flag, &["--shard", "1/4"])), &[]);
    let slurm = root.join("slurm");
    let out = ok(
        &args(&sweep(&slurm, &[])),
        &[
            ("SLURM_ARRAY_TASK_ID", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ],
    );
    assert!(out.contains("shard 1/4: "), "{out}");
    assert_eq!(point_files(&slurm), point_files(&flag));
    assert_eq!(manifest_points(&slurm, 1, 4), manifest_points(&flag, 1, 4));
    assert!(!slurm.join("sweep.csv").exists());
    let k8s = root.join("k8s");
    let out = ok(
        &args(&sweep(&k8s, &[])),
        &[("JOB_COMPLETION_INDEX", "2"), ("SWRC_SHARD_COUNT", "4")],
    );
    assert!(out.contains("shard 2/4: "), "{out}");
    let out = ok(
        &args(&sweep(&k8s, &["--shard-count", "3"])),
        &[("JOB_COMPLETION_INDEX", "2"), ("SWRC_SHARD_COUNT", "4")],
    );
    assert!(out.contains("shard 2/3: "), "{out}");
    let out = ok(
        &args(&sweep(&root.join("wins"), &["--shard", "0/2"])),
        &[
            ("SLURM_ARRAY_TASK_ID", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ],
    );
    assert!(out.contains("shard 0/2: "), "{out}");
    std::fs::remove_dir_all(&root).ok();
}

#[test]
fn bad_shard_values_are_refused_naming_the_flag_or_variable() {
    let nowhere = Path::new("/nonexistent-swrc/shard");
    for (shard, env, needle) in [
        (
            Some("4/4"),
            vec![],
            "invalid --shard = 4/4: expected K/N with whole numbers 0 <= K < N",
        ),
        (Some("0/0"), vec![], "invalid --shard = 0/0"),
        (Some("two"), vec![], "invalid --shard = two"),
        (Some("-1/4"), vec![], "invalid --shard = -1/4"),
        (
            None,
            vec![
                ("SLURM_ARRAY_TASK_ID", "4"),
                ("SLURM_ARRAY_TASK_COUNT", "4"),
            ],
            "invalid SLURM_ARRAY_TASK_ID = 4: expected a whole number 0 <= K < 4",
        ),
        (
            None,
            vec![
                ("SLURM_ARRAY_TASK_ID", "x1"),
                ("SLURM_ARRAY_TASK_COUNT", "4"),
            ],
            "invalid SLURM_ARRAY_TASK_ID = x1",
        ),
        (
            None,
            vec![("SLURM_ARRAY_TASK_ID", "1")],
            "invalid SLURM_ARRAY_TASK_COUNT",
        ),
        (
            None,
            vec![("JOB_COMPLETION_INDEX", "1")],
            "invalid --shard-count = (unset)",
        ),
        (
            None,
            vec![("JOB_COMPLETION_INDEX", "1"), ("SWRC_SHARD_COUNT", "0")],
            "invalid SWRC_SHARD_COUNT = 0",
        ),
    ] {
        let extra: Vec<&str> = shard.map_or_else(Vec::new, |s| vec!["--shard", s]);
        let err = fails(&args(&sweep(nowhere, &extra)), &env);
        assert!(err.contains(needle), "{shard:?} {env:?}: {err}");
    }
    let err = fails(&args(&sweep(nowhere, &["--shard-count", "4"])), &[]);
    assert!(err.contains("invalid --shard-count = 4"), "{err}");
    assert!(!nowhere.exists());
}
