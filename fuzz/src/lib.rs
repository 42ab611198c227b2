//! Seeded mutation fuzzing, on stable Rust, of every parser that takes outside input: CDR
//! decoding of each message type, the TOML run config, launch YAML, `--ros-args` with its
//! params file, and the MCAP reader (scan, check, typed decoding, info, recover).
//!
//! There is no coverage feedback on stable: each execution stacks 1-8 byte- or token-level
//! mutations on a corpus of real samples, and inputs a parser accepts join the corpus (up to
//! a cap), so later mutations start from deeper valid inputs. Every execution runs under
//! `catch_unwind`; a watchdog thread aborts the process (after saving the input) when one
//! execution outlasts the hang limit. Same seed, same inputs.
//!
//! A crate of its own beside the library, as fuzz harnesses are: `cargo run --release -p
//! swrc-fuzz -- --help` runs the long campaign, `cargo test -p swrc-fuzz` a short one.
#![warn(missing_docs)]

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use swrc::config::RunConfig;
use swrc::launch::ros_args::{read_params_file, split_ros_args_for};
use swrc::launch::schema::load_launch_file;
use swrc::recording::reader::{Recording, recover};
use swrc::recording::types::MessageType;
use swrc::recording::writer::Overwrite;
use swrc::wire::msgs::{
    ContactReadout, CurrentWaveform, DeviceStatus, Header, ReadoutStatus, RecorderStatus, Signal,
    Time, to_cdr,
};
use swrc::{Error, Result};

/// What a fuzz target feeds its input to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Target {
    /// `MessageType::decode` of every message type (first byte picks the type).
    Cdr,
    /// `RunConfig::from_toml_file`.
    Config,
    /// `load_launch_file` (evaluation included, no node started).
    Launch,
    /// `split_ros_args_for` on the first line's words, the rest as a `--params-file`.
    RosArgs,
    /// `Recording::open_lenient`, `check`, typed decoding of every message, `info`, `recover`.
    Mcap,
}

impl Target {
    /// Every target, in a fixed order.
    pub const ALL: [Target; 5] = [
        Target::Cdr,
        Target::Config,
        Target::Launch,
        Target::RosArgs,
        Target::Mcap,
    ];

    /// The target's name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Target::Cdr => "cdr",
            Target::Config => "config",
            Target::Launch => "launch",
            Target::RosArgs => "ros-args",
            Target::Mcap => "mcap",
        }
    }

    /// Parses a name (`all` is handled by the caller).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `--target`.
    pub fn parse(s: &str) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|t| t.name() == s)
            .ok_or_else(|| {
                Error::invalid("--target", s, "all, cdr, config, launch, ros-args or mcap")
            })
    }

    fn is_text(self) -> bool {
        !matches!(self, Target::Cdr | Target::Mcap)
    }

    fn max_len(self) -> usize {
        match self {
            Target::Mcap => 256 << 10,
            _ => 64 << 10,
        }
    }
}

/// How a fuzz run goes.
#[derive(Debug, Clone)]
pub struct FuzzOptions {
    /// The parsers to fuzz.
    pub targets: Vec<Target>,
    /// Executions per target.
    pub execs: u64,
    /// Seed of the input generator: the same seed mutates the same inputs.
    pub seed: u64,
    /// Scratch directory for the files the file-reading targets need.
    pub work_dir: PathBuf,
    /// One execution longer than this is a hang: the input is saved and the process aborts.
    pub hang_limit: Duration,
    /// Targets run side by side on this many threads.
    pub jobs: usize,
}

/// What one target's run found.
#[derive(Debug, Clone, Serialize)]
pub struct TargetReport {
    /// The parser this report is about.
    pub target: Target,
    /// Executions run.
    pub execs: u64,
    /// Inputs the parser accepted and refused (with an error).
    pub accepted: u64,
    /// Inputs the parser refused with an error.
    pub refused: u64,
    /// Inputs on which the parser panicked.
    pub panics: u64,
    /// The first panicking input, saved under the work directory, and its message.
    pub first_panic: Option<(String, String)>,
    /// Size of the corpus at the end of the run (seed samples plus accepted inputs kept).
    pub corpus: usize,
    /// Longest single execution, s.
    pub slowest_exec_s: f64,
    /// Wall-clock time of the target's run, s.
    pub wall_s: f64,
    /// Executions per second of wall-clock time.
    pub execs_per_s: f64,
}

/// A scratch directory on a RAM file system where there is one (the file-reading targets
/// write every input; on a disk that, not parsing, would set the pace).
pub fn default_work_dir() -> PathBuf {
    let shm = Path::new("/dev/shm");
    let base = if shm.is_dir() {
        shm.to_path_buf()
    } else {
        std::env::temp_dir()
    };
    base.join(format!("swrc-fuzz-{}", std::process::id()))
}

/// Refuses options that cannot run.
///
/// # Errors
/// [`Error::InvalidParameter`] for no target, zero jobs or a count above 10^10.
pub fn validate(opts: &FuzzOptions) -> Result<()> {
    if opts.targets.is_empty() {
        return Err(Error::invalid("--target", "(none)", "at least one target"));
    }
    if opts.execs > 10_000_000_000 {
        return Err(Error::invalid("--execs", opts.execs, "0 ..= 10000000000"));
    }
    if !(1..=64).contains(&opts.jobs) {
        return Err(Error::invalid("--jobs", opts.jobs, "1 ..= 64"));
    }
    Ok(())
}

/// Runs every target of `opts` and reports each. `progress` is called from the running
/// threads with (target, executions so far).
///
/// # Errors
/// Invalid options, or a work directory that cannot be made.
pub fn run(
    opts: &FuzzOptions,
    progress: &(dyn Fn(Target, u64) + Sync),
) -> Result<Vec<TargetReport>> {
    validate(opts)?;
    std::fs::create_dir_all(&opts.work_dir).map_err(|e| Error::Io {
        path: opts.work_dir.to_path_buf(),
        source: e,
    })?;
    let _quiet = QuietPanics::install();
    let next = AtomicU64::new(0);
    let reports = Mutex::new(Vec::new());
    let failure: Mutex<Option<Error>> = Mutex::new(None);
    std::thread::scope(|s| {
        for _ in 0..opts.jobs.min(opts.targets.len()) {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst) as usize;
                    let Some(&t) = opts.targets.get(i) else { break };
                    match run_target(t, opts, progress) {
                        Ok(r) => reports.lock().unwrap_or_else(|e| e.into_inner()).push(r),
                        Err(e) => {
                            *failure.lock().unwrap_or_else(|e| e.into_inner()) = Some(e);
                        }
                    }
                }
            });
        }
    });
    if let Some(e) = failure.into_inner().unwrap_or_else(|e| e.into_inner()) {
        return Err(e);
    }
    let mut reports = reports.into_inner().unwrap_or_else(|e| e.into_inner());
    reports.sort_by_key(|r| Target::ALL.iter().position(|t| *t == r.target));
    Ok(reports)
}

/// Silences the default panic message while fuzzing (panics are counted and reported);
/// restores the previous hook when dropped.
struct QuietPanics;

thread_local! {
    static LAST_PANIC: std::cell::RefCell<String> = const { std::cell::RefCell::new(String::new()) };
}

static QUIET_DEPTH: Mutex<u32> = Mutex::new(0);

impl QuietPanics {
    fn install() -> Self {
        let mut depth = QUIET_DEPTH.lock().unwrap_or_else(|e| e.into_inner());
        if *depth == 0 {
            let previous = std::panic::take_hook();
            std::panic::set_hook(Box::new(move |info| {
                if FUZZING.with(|f| f.get()) {
                    let msg = format!("{info}");
                    LAST_PANIC.with(|p| *p.borrow_mut() = msg);
                } else {
                    previous(info);
                }
            }));
        }
        *depth += 1;
        QuietPanics
    }
}

impl Drop for QuietPanics {
    fn drop(&mut self) {
        let mut depth = QUIET_DEPTH.lock().unwrap_or_else(|e| e.into_inner());
        *depth = depth.saturating_sub(1);
        // The hook stays installed: it forwards to the previous one outside fuzzing threads.
    }
}

thread_local! {
    static FUZZING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// The input in flight and when it started, for the watchdog.
struct InFlight {
    input: Mutex<Vec<u8>>,
    started_us: AtomicU64,
    busy: AtomicBool,
}

fn run_target(
    target: Target,
    opts: &FuzzOptions,
    progress: &(dyn Fn(Target, u64) + Sync),
) -> Result<TargetReport> {
    let dir = opts.work_dir.join(target.name());
    std::fs::create_dir_all(&dir).map_err(|e| Error::Io {
        path: dir.to_path_buf(),
        source: e,
    })?;
    let mut corpus = seeds(target)?;
    let base = corpus.len();
    let corpus_cap = base + 256;
    let dict = dictionary(target);
    let index = Target::ALL.iter().position(|t| *t == target).unwrap_or(0) as u64;
    let mut rng =
        ChaCha8Rng::seed_from_u64(opts.seed ^ (index + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15));

    let inflight = Arc::new(InFlight {
        input: Mutex::new(Vec::new()),
        started_us: AtomicU64::new(0),
        busy: AtomicBool::new(false),
    });
    let done = Arc::new(AtomicBool::new(false));
    let epoch = Instant::now();
    let watchdog = {
        let (inflight, done, dir) = (inflight.clone(), done.clone(), dir.clone());
        let limit = opts.hang_limit;
        std::thread::spawn(move || {
            while !done.load(Ordering::SeqCst) {
                std::thread::sleep(Duration::from_millis(50));
                if !inflight.busy.load(Ordering::SeqCst) {
                    continue;
                }
                let started = Duration::from_micros(inflight.started_us.load(Ordering::SeqCst));
                if epoch.elapsed().saturating_sub(started) > limit {
                    let path = dir.join("hang.bin");
                    let input = inflight
                        .input
                        .lock()
                        .unwrap_or_else(|e| e.into_inner())
                        .clone();
                    let _ = std::fs::write(&path, &input);
                    eprintln!(
                        "fuzz {}: one execution ran past {:?}: input saved to {}",
                        target.name(),
                        limit,
                        path.display()
                    );
                    std::process::abort();
                }
            }
        })
    };

    let mut report = TargetReport {
        target,
        execs: 0,
        accepted: 0,
        refused: 0,
        panics: 0,
        first_panic: None,
        corpus: 0,
        slowest_exec_s: 0.0,
        wall_s: 0.0,
        execs_per_s: 0.0,
    };
    let start = Instant::now();
    FUZZING.with(|f| f.set(true));
    for n in 0..opts.execs {
        let pick = rng.random_range(0..corpus.len());
        let mut input = corpus[pick].clone();
        let stack = 1 << rng.random_range(0..4u32);
        for _ in 0..stack {
            let other = &corpus[rng.random_range(0..corpus.len())];
            mutate(
                &mut input,
                other,
                &dict,
                target.is_text(),
                target.max_len(),
                &mut rng,
            );
        }
        {
            let mut slot = inflight.input.lock().unwrap_or_else(|e| e.into_inner());
            slot.clear();
            slot.extend_from_slice(&input);
        }
        inflight
            .started_us
            .store(epoch.elapsed().as_micros() as u64, Ordering::SeqCst);
        inflight.busy.store(true, Ordering::SeqCst);
        let t0 = Instant::now();
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            execute(target, &input, &dir)
        }));
        let dt = t0.elapsed().as_secs_f64();
        inflight.busy.store(false, Ordering::SeqCst);
        report.slowest_exec_s = report.slowest_exec_s.max(dt);
        report.execs += 1;
        match outcome {
            Ok(Ok(())) => {
                report.accepted += 1;
                if corpus.len() < corpus_cap && input != corpus[pick] {
                    corpus.push(input);
                } else if corpus.len() >= corpus_cap {
                    let slot = rng.random_range(base..corpus.len());
                    corpus[slot] = input;
                }
            }
            Ok(Err(_)) => report.refused += 1,
            Err(_) => {
                report.panics += 1;
                if report.first_panic.is_none() {
                    let path = dir.join("panic.bin");
                    let _ = std::fs::write(&path, &input);
                    let msg = LAST_PANIC.with(|p| p.borrow().clone());
                    report.first_panic = Some((path.display().to_string(), msg));
                }
            }
        }
        if (n + 1) % 10_000 == 0 {
            progress(target, n + 1);
        }
    }
    FUZZING.with(|f| f.set(false));
    done.store(true, Ordering::SeqCst);
    let _ = watchdog.join();
    report.corpus = corpus.len();
    report.wall_s = start.elapsed().as_secs_f64();
    report.execs_per_s = report.execs as f64 / report.wall_s.max(1e-9);
    Ok(report)
}

/// Runs one input through the target. `Ok` when the parser accepted it.
fn execute(target: Target, input: &[u8], dir: &Path) -> Result<()> {
    match target {
        Target::Cdr => {
            let Some((&which, payload)) = input.split_first() else {
                return Err(Error::format("fuzz input", "empty"));
            };
            let ty = MessageType::ALL[which as usize % MessageType::ALL.len()];
            ty.decode(payload).map(|_| ())
        }
        Target::Config => {
            let path = dir.join("config.toml");
            write(&path, input)?;
            RunConfig::from_toml_file(&path).map(|_| ())
        }
        Target::Launch => {
            let path = dir.join("launch.yaml");
            write(&path, input)?;
            load_launch_file(&path, &[]).map(|_| ())
        }
        Target::RosArgs => {
            let text = String::from_utf8_lossy(input);
            let (line, params) = text.split_once('\n').unwrap_or((&text, ""));
            let path = dir.join("params.yaml");
            write(&path, params.as_bytes())?;
            let path_text = path.display().to_string();
            let argv: Vec<String> = line
                .split_whitespace()
                .map(|w| {
                    if w == "@PARAMS" {
                        path_text.clone()
                    } else {
                        w.to_string()
                    }
                })
                .collect();
            split_ros_args_for(&argv, "/spinwave", "device")?;
            read_params_file(&path, "/spinwave/device").map(|_| ())
        }
        Target::Mcap => {
            let path = dir.join("input.mcap");
            let out = dir.join("recovered.mcap");
            write(&path, input)?;
            let rec = Recording::open_lenient(&path)?;
            let _ = rec.info();
            let mut decode_error = None;
            rec.for_each(|m| {
                if let Some(t) = m.message_type
                    && let Err(e) = t.decode(m.data)
                {
                    decode_error.get_or_insert(e);
                }
                Ok(())
            })?;
            let _ = std::fs::remove_file(&out);
            let recovered = recover(&path, &out, Overwrite::No);
            rec.check()?;
            if let Some(e) = decode_error {
                return Err(e);
            }
            recovered.map(|_| ())
        }
    }
}

fn write(path: &Path, data: &[u8]) -> Result<()> {
    std::fs::write(path, data).map_err(|e| Error::Io {
        path: path.to_path_buf(),
        source: e,
    })
}

/// Applies one mutation to `input`, keeping it at most `max_len` bytes.
fn mutate(
    input: &mut Vec<u8>,
    other: &[u8],
    dict: &[&[u8]],
    text: bool,
    max_len: usize,
    rng: &mut ChaCha8Rng,
) {
    const INTERESTING: [u64; 12] = [
        0,
        1,
        0x7f,
        0x80,
        0xff,
        0xffff,
        0x7fff_ffff,
        0x8000_0000,
        0xffff_ffff,
        0x1_0000_0000,
        0x7fff_ffff_ffff_ffff,
        u64::MAX,
    ];
    let len = input.len();
    let byte = |rng: &mut ChaCha8Rng| -> u8 {
        if text && rng.random_range(0..16) != 0 {
            const TEXT: &[u8] = b" \n\t:{}[],'\"$()=-._/0123456789abcdefghijklmnopqrstuvwxyz#";
            TEXT[rng.random_range(0..TEXT.len())]
        } else {
            rng.random()
        }
    };
    match rng.random_range(0..10u32) {
        0 if len > 0 => {
            let i = rng.random_range(0..len);
            input[i] ^= 1 << rng.random_range(0..8);
        }
        1 if len > 0 => {
            let i = rng.random_range(0..len);
            input[i] = byte(rng);
        }
        2 if len > 0 => {
            // An interesting integer, little endian, of 1, 2, 4 or 8 bytes.
            let width = 1 << rng.random_range(0..4u32);
            let i = rng.random_range(0..len);
            let v = INTERESTING[rng.random_range(0..INTERESTING.len())].to_le_bytes();
            for (k, b) in v.iter().take(width).enumerate() {
                if let Some(slot) = input.get_mut(i + k) {
                    *slot = *b;
                }
            }
        }
        3 if len > 0 => {
            let a = rng.random_range(0..len);
            let b = (a + rng.random_range(1..=64.min(len - a))).min(len);
            input.drain(a..b);
        }
        4 if len > 0 => {
            let a = rng.random_range(0..len);
            let b = (a + rng.random_range(1..=256.min(len - a))).min(len);
            let copy = input[a..b].to_vec();
            let at = rng.random_range(0..=len);
            input.splice(at..at, copy);
        }
        5 => {
            let n = rng.random_range(1..=16);
            let at = rng.random_range(0..=len);
            let bytes: Vec<u8> = (0..n).map(|_| byte(rng)).collect();
            input.splice(at..at, bytes);
        }
        6 | 7 if !dict.is_empty() => {
            let token = dict[rng.random_range(0..dict.len())];
            let at = rng.random_range(0..=len);
            if rng.random_range(0..2) == 0 || len == 0 {
                input.splice(at..at, token.iter().copied());
            } else {
                let end = (at + token.len()).min(len);
                input.splice(at..end, token.iter().copied());
            }
        }
        8 if !other.is_empty() => {
            // Splice: a head of this input and a tail of another.
            let cut = rng.random_range(0..=len);
            let from = rng.random_range(0..other.len());
            input.truncate(cut);
            input.extend_from_slice(&other[from..]);
        }
        _ => {
            if len > 0 {
                input.truncate(rng.random_range(0..len));
            }
        }
    }
    input.truncate(max_len);
}

/// Real samples of what each target reads.
fn seeds(target: Target) -> Result<Vec<Vec<u8>>> {
    Ok(match target {
        Target::Cdr => sample_messages()?
            .into_iter()
            .map(|(t, data)| {
                let mut v = vec![MessageType::ALL.iter().position(|x| *x == t).unwrap_or(0) as u8];
                v.extend(data);
                v
            })
            .collect(),
        Target::Config => {
            let full = toml::to_string(&RunConfig::default())
                .map_err(|e| Error::format("default config as TOML", e))?;
            vec![
                full.into_bytes(),
                b"np = 4\nnv = 16\ntheta = 1e-10\nseed = 3\n".to_vec(),
                b"backend = \"llg\"\nmesh = 64\ncell = 10e-9\nburn_in = 100\ntrain = 400\ntest = 200\nr0 = 1.6e-7\nabsorbing_width = 6.4e-8\n"
                    .to_vec(),
                b"kernel = \"gaussian\"\nspeed = 200.0\nwidth = 2e-10\nreadout = \"xz\"\n".to_vec(),
            ]
        }
        Target::Launch => vec![
            include_bytes!("../../launch_configs/narma10.yaml").to_vec(),
            include_bytes!("../../launch_configs/lorenz_closed_loop.yaml").to_vec(),
            include_bytes!("../../launch_configs/throughput.yaml").to_vec(),
            b"launch:\n- arg: {name: x, default: \"1\"}\n- group:\n    children:\n    - push_ros_namespace: {namespace: /a}\n    - node: {pkg: swrc, exec: spinwave_device, name: d, param: [{name: np, value: $(var x)}], remap: [{from: current, to: /c}]}\n"
                .to_vec(),
        ],
        Target::RosArgs => vec![
            b"--ros-args -r __node:=dev -r __ns:=/lab -p np:=4 -p theta:=1e-10 --params-file @PARAMS\n/lab/dev:\n  ros__parameters:\n    seed: 3\n    backend: response\n    solver: {dt: 1.0e-12}\n"
                .to_vec(),
            b"--seed 4 --ros-args -r current:=/x -p window:=64 -p names:=[a,b] -- --json\n/**:\n  ros__parameters: {alpha: 0.0005, isolated: true}\n"
                .to_vec(),
            b"--ros-args --log-level debug --enclave /e -p device:gain:=2\n".to_vec(),
        ],
        // The second seed has uncompressed chunks and no CRCs (0 means "not computed" in
        // MCAP), so that mutations reach the record parser instead of stopping at a CRC.
        Target::Mcap => vec![
            small_recording(Some(mcap::Compression::Zstd), true)?,
            small_recording(None, false)?,
        ],
    })
}

/// One CDR payload of every message type, with realistic contents.
fn sample_messages() -> Result<Vec<(MessageType, Vec<u8>)>> {
    let header = Header {
        stamp: Time {
            sec: 1_700_000_000,
            nanosec: 5,
        },
        frame_id: "spinwave".into(),
    };
    let (np, nv) = (4usize, 2usize);
    let values: Vec<f64> = (0..np * nv).map(|i| 1e-3 * i as f64).collect();
    Ok(vec![
        (
            MessageType::CurrentWaveform,
            to_cdr(&CurrentWaveform {
                header: header.clone(),
                step: 7,
                slot_duration: 2e-10,
                contacts: np as u32,
                current_density: values.clone(),
                ..Default::default()
            })?,
        ),
        (
            MessageType::ContactReadout,
            to_cdr(&ContactReadout {
                header: header.clone(),
                step: 7,
                sim_time: 1.6e-9,
                contacts: np as u32,
                m_x: values.clone(),
                m_y: values.clone(),
                m_z: values.clone(),
                ..Default::default()
            })?,
        ),
        (
            MessageType::Signal,
            to_cdr(&Signal {
                header: header.clone(),
                step: 7,
                ..Default::default()
            })?,
        ),
        (
            MessageType::DeviceStatus,
            to_cdr(&DeviceStatus {
                header: header.clone(),
                backend: "response".into(),
                contacts: np as u32,
                slot_duration: 2e-10,
                processed: 100,
                last_rejection: "wrong length".into(),
                ..Default::default()
            })?,
        ),
        (
            MessageType::ReadoutStatus,
            to_cdr(&ReadoutStatus {
                header: header.clone(),
                mode: "auto".into(),
                accept_until: 512,
                nrmse: f64::NAN,
                ..Default::default()
            })?,
        ),
        (
            MessageType::RecorderStatus,
            to_cdr(&RecorderStatus {
                header,
                ..Default::default()
            })?,
        ),
    ])
}

/// A small ROS 2 profile MCAP file (several chunks, every message type, a summary), in memory.
fn small_recording(compression: Option<mcap::Compression>, crcs: bool) -> Result<Vec<u8>> {
    let fail = |e: mcap::McapError| Error::format("fuzz seed recording", e);
    let mut cursor = std::io::Cursor::new(Vec::new());
    {
        let mut w = mcap::WriteOptions::new()
            .profile("ros2")
            .compression(compression)
            .calculate_chunk_crcs(crcs)
            .calculate_data_section_crc(crcs)
            .calculate_summary_section_crc(crcs)
            .chunk_size(Some(2048))
            .create(&mut cursor)
            .map_err(fail)?;
        let samples = sample_messages()?;
        let mut channels = Vec::new();
        for (t, _) in &samples {
            let sid = w
                .add_schema(&t.schema_name(), "ros2msg", t.schema_text().as_bytes())
                .map_err(fail)?;
            let topic = format!("/spinwave/{}", t.short_name());
            let ch = w
                .add_channel(sid, &topic, "cdr", &Default::default())
                .map_err(fail)?;
            channels.push(ch);
        }
        let mut seq = 0;
        for round in 0..6u64 {
            for ((_, data), ch) in samples.iter().zip(&channels) {
                seq += 1;
                let t = 1_700_000_000_000_000_000 + round * 1_000_000;
                w.write_to_known_channel(
                    &mcap::records::MessageHeader {
                        channel_id: *ch,
                        sequence: seq,
                        log_time: t,
                        publish_time: t,
                    },
                    data,
                )
                .map_err(fail)?;
            }
        }
        w.finish().map_err(fail)?;
    }
    Ok(cursor.into_inner())
}

/// Tokens that mean something to each parser, inserted whole by the mutator.
fn dictionary(target: Target) -> Vec<&'static [u8]> {
    let tokens: &[&str] = match target {
        Target::Cdr => &[],
        Target::Config => &[
            "np = ",
            "nv = ",
            "theta = ",
            "alpha = ",
            "seed = ",
            "burn_in = ",
            "train = ",
            "test = ",
            "mesh = ",
            "cell = ",
            "backend = \"llg\"",
            "kernel = \"exchange\"",
            "ipc_delays = ",
            "mc_max_delay = ",
            "r0 = ",
            "1e308",
            "-1",
            "nan",
            "inf",
            "18446744073709551615",
            "9223372036854775807",
            "0.0",
            "[",
            "]",
            "\"",
            "=",
            "\n",
            "[table]\n",
            "{ a = 1 }",
        ],
        Target::Launch => &[
            "$(var ",
            "$(env ",
            "$(eval ",
            "$(dirname)",
            "$(not-equals ",
            "$(find-pkg-share swrc)",
            "- include: {file: ",
            "launch.yaml}",
            "- group:\n    children:\n",
            "- node:\n",
            "- arg: {name: ",
            "- let: {name: ",
            "if: ",
            "unless: ",
            "param:",
            "remap:",
            "namespace: ",
            "push_ros_namespace",
            "set_remap",
            "set_parameter",
            "set_env",
            "- log: {message: ",
            "{",
            "}",
            "[",
            "]",
            ": ",
            "\n  ",
            "'",
            "\"",
            ")",
            "true",
            "18446744073709551615",
            "-1",
            "1e308",
        ],
        Target::RosArgs => &[
            "--ros-args ",
            " -r ",
            " -p ",
            " --params-file ",
            "@PARAMS",
            " -- ",
            ":=",
            "__node",
            "__ns",
            "/",
            "~",
            "ros__parameters:",
            "/**:",
            "\n  ",
            "{",
            "}",
            "[",
            "]",
            "-1",
            "18446744073709551615",
            "1e308",
            "true",
            "'",
            "\"",
        ],
        Target::Mcap => &[
            "\u{89}MCAP0\r\n",
            "zstd",
            "lz4",
            "ros2",
            "ros2msg",
            "cdr",
            "\u{6}",
            "\u{5}",
            "\u{8}",
            "\u{1}",
            "\u{2}",
        ],
    };
    tokens.iter().map(|t| t.as_bytes()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_mutations() {
        let mut a = ChaCha8Rng::seed_from_u64(5);
        let mut b = ChaCha8Rng::seed_from_u64(5);
        let dict = dictionary(Target::Launch);
        let (mut x, mut y) = (b"launch: []".to_vec(), b"launch: []".to_vec());
        for _ in 0..200 {
            mutate(&mut x, b"other", &dict, true, 4096, &mut a);
            mutate(&mut y, b"other", &dict, true, 4096, &mut b);
        }
        assert_eq!(x, y);
    }

    #[test]
    fn every_seed_is_accepted_by_its_parser() {
        // A seed the parser refuses would make the target fuzz only its first error path.
        let dir = std::env::temp_dir().join(format!("swrc-fuzz-seeds-{}", std::process::id()));
        for t in Target::ALL {
            let d = dir.join(t.name());
            std::fs::create_dir_all(&d).unwrap();
            for (i, s) in seeds(t).unwrap().iter().enumerate() {
                if let Err(e) = execute(t, s, &d) {
                    panic!("{} seed {i} refused: {e}", t.name());
                }
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_panicking_parser_is_counted_not_fatal() {
        let _quiet = QuietPanics::install();
        FUZZING.with(|f| f.set(true));
        let r = std::panic::catch_unwind(|| -> Result<()> { panic!("boom") });
        FUZZING.with(|f| f.set(false));
        assert!(r.is_err());
        assert!(LAST_PANIC.with(|p| p.borrow().contains("boom")));
    }
}
