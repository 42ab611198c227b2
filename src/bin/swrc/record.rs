//! `swrc record` and `swrc replay`: their flags, and the printing of the replay report.

use std::path::PathBuf;
use swrc::launch::ros_args::{ParamValue, split_ros_args};
use swrc::ros::replay::ReplayOptions;
use swrc::{Error, Result};

/// Flags of `swrc record`.
#[derive(clap::Args, Debug, Clone)]
pub struct RecordArgs {
    /// The MCAP file to write.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Topics to record, `name` or `name:Type` (Type: Signal, CurrentWaveform,
    /// ContactReadout, DeviceStatus, ReadoutStatus, RecorderStatus); relative names are in
    /// the namespace (`-r __ns:=`). Default: the graph's seven topics.
    #[arg(long, num_args = 1..)]
    pub topics: Vec<String>,
    /// Chunk compression: zstd, lz4 or none.
    #[arg(long, default_value = "zstd", value_parser = ["zstd", "lz4", "none"])]
    pub compression: String,
    /// Uncompressed bytes per chunk (1024 ..= 33554432).
    #[arg(long, default_value_t = 1 << 20, allow_hyphen_values = true)]
    pub chunk_size: u64,
    /// Replace the output file if it exists (never one another recorder is writing: the
    /// recorder holds an exclusive lock on its file).
    #[arg(long)]
    pub overwrite: bool,
    /// `--ros-args ...` (`-r __ns:=/spinwave`, `-p flush_period:=0.5`, ...).
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    pub ros_args: Vec<String>,
}

/// `swrc record`: the recorder node with its flags as parameters.
///
/// # Errors
/// Bad flags or parameters, a file that cannot be written, middleware failure.
pub fn run_cli(args: &RecordArgs) -> Result<()> {
    let (rest, mut ros) = split_ros_args(&args.ros_args)?;
    if let Some(a) = rest.first() {
        return Err(Error::invalid(
            "record argument",
            a,
            "-o FILE [--topics ...] [--compression zstd|lz4|none] [--chunk-size N] [--ros-args ...]",
        ));
    }
    let p = |k: &str, v| (k.to_string(), v);
    let chunk_size = i64::try_from(args.chunk_size).unwrap_or(i64::MAX);
    let mut given = vec![
        p("output", ParamValue::Str(args.output.display().to_string())),
        p("compression", ParamValue::Str(args.compression.clone())),
        p("chunk_size", ParamValue::Int(chunk_size)),
    ];
    if args.overwrite {
        given.push(p("overwrite", ParamValue::Bool(true)));
    }
    if !args.topics.is_empty() {
        given.push(p("topics", ParamValue::StrArray(args.topics.clone())));
    }
    given.append(&mut ros.params);
    ros.params = given;
    swrc::ros::recorder_node::run(ros)
}

/// Flags of `swrc replay`.
#[derive(clap::Args, Debug, Clone)]
pub struct ReplayArgs {
    /// The MCAP recording.
    pub file: PathBuf,
    /// Pace: 1.0 replays at the recorded pace, 2.0 twice as fast.
    #[arg(
        long,
        default_value_t = 1.0,
        conflicts_with = "max",
        allow_hyphen_values = true
    )]
    pub rate: f64,
    /// As fast as the graph takes it, without loss.
    #[arg(long)]
    pub max: bool,
    /// Replay only these topics (as recorded, e.g. /spinwave/signal).
    #[arg(long, num_args = 1..)]
    pub topics: Vec<String>,
    /// Publish a recorded topic under another name, `from:=to` (repeatable).
    #[arg(long)]
    pub remap: Vec<String>,
    /// Print the report as one JSON object on the last line of stdout.
    #[arg(long)]
    pub json: bool,
    /// Seconds to wait for a subscriber on every replayed data topic before publishing
    /// (0: publish without waiting).
    #[arg(long, default_value_t = 30.0, allow_hyphen_values = true)]
    pub wait: f64,
}

/// `swrc replay`: replays, then prints the report (and its JSON with `--json`).
///
/// # Errors
/// As [`swrc::ros::replay::run`].
pub fn replay(args: &ReplayArgs) -> Result<()> {
    let report = swrc::ros::replay::run(&ReplayOptions {
        file: args.file.clone(),
        rate: args.rate,
        max: args.max,
        topics: args.topics.clone(),
        remap: args.remap.clone(),
        wait: args.wait,
    })?;
    println!("{report}");
    crate::print_json(args.json, &report)
}
