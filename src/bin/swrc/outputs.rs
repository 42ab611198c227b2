//! `swrc run`'s files beside its figures: a table, film snapshots, the run's features, an
//! input series in place of the generated one, and checkpoints of llg runs. The flags are
//! checked against the run before anything starts; each file is opened (or read) then.

use sha2::{Digest, Sha256};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use swrc::config::{Backend, TaskKind, ValidConfig};
use swrc::device::checkpoint::{CheckpointOptions, checkpointing};
use swrc::output::observe::{SharedObserver, observing};
use swrc::output::snapshots::Snapshots;
use swrc::output::table::Table;
use swrc::tasks::experiment::{RunFeatures, RunOptions, narma_series, uniform_series};
use swrc::{Error, Result};

/// Input steps between checkpoints unless `--checkpoint-every` says otherwise.
const DEFAULT_CHECKPOINT_EVERY: u64 = 100;

/// The output flags of `swrc run`.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct OutputArgs {
    /// Write a table like mumax3's table.txt: tab-separated, one row per slot.
    ///
    /// The header names each column with its unit: t (s); for llg the film's mean mx my mz
    /// and the energy of each field term (E_Zeeman, E_exch, E_demag, E_total, J); per
    /// contact i mx_ci my_ci mz_ci and the current density J_ci (A/m2).
    #[arg(long, value_name = "FILE")]
    pub table: Option<PathBuf>,
    /// llg: write the film's m(x, y) into DIR as OVF 2.0 and .npy every --snapshot-every.
    ///
    /// From t = 0, as mumax3's autosave: m000000.ovf (OVF 2.0, binary 8, as mumax3 and
    /// OOMMF write it) and m000000.npy (float64, shape (nz, ny, nx, 3)), m000001, ...
    #[arg(long, value_name = "DIR", requires = "snapshot_every")]
    pub snapshots: Option<PathBuf>,
    /// Simulated time between snapshots, s.
    ///
    /// Slots are the resolution: a snapshot is taken at the end of the first slot that
    /// reaches each multiple.
    #[arg(
        long,
        value_name = "T",
        requires = "snapshots",
        allow_hyphen_values = true
    )]
    pub snapshot_every: Option<f64>,
    /// Drive narma10, mc or ipc with this input series (CSV or .npy) instead of the
    /// generated one.
    ///
    /// CSV: numbers separated by commas or newlines; lines starting with # are skipped.
    /// .npy: a 1-D float64 array. narma10 and mc need burn_in + train + test values, ipc
    /// burn_in + train; the first are used. narma10's targets follow from it by the
    /// recursion.
    #[arg(long, value_name = "FILE")]
    pub input: Option<PathBuf>,
    /// Write the run's inputs u, targets y and features X as named arrays of an .npz.
    ///
    /// One row per input step (numpy.load reads it): u (lorenz: steps x 3); y (narma10
    /// Y_{n+1}, lorenz A_{n+1}; mc and ipc have none, their targets are delays of u); X
    /// (each step's features as the readout sees them); for lorenz trajectory (several
    /// trajectories are stacked in order).
    #[arg(long, value_name = "FILE.npz")]
    pub features: Option<PathBuf>,
    /// llg: save the run's state to FILE every --checkpoint-every input steps (replaced
    /// atomically), for --resume.
    #[arg(long, value_name = "FILE")]
    pub checkpoint: Option<PathBuf>,
    /// Input steps between checkpoints [default: 100].
    #[arg(
        long,
        value_name = "N",
        requires = "checkpoint",
        allow_hyphen_values = true
    )]
    pub checkpoint_every: Option<u64>,
    /// llg: resume the run saved in FILE by --checkpoint (the same settings, task and
    /// input); its figures equal those of the uninterrupted run.
    #[arg(long, value_name = "FILE")]
    pub resume: Option<PathBuf>,
}

/// What a run writes, kept to report on it afterwards.
pub struct Outputs {
    table: Option<Arc<Mutex<Table>>>,
    snapshots: Option<Arc<Mutex<Snapshots>>>,
    features: Option<PathBuf>,
}

/// `backend = ...` refused for `flag`, which needs the llg film (`what` it uses of it).
fn needs_llg(cfg: &ValidConfig, flag: &str, what: &str) -> Result<()> {
    if cfg.backend == Backend::Llg {
        return Ok(());
    }
    Err(Error::invalid(
        "backend",
        cfg.backend,
        &format!("llg for {flag} (only the micromagnetic backend has {what})"),
    ))
}

impl OutputArgs {
    /// Checks the flags against the run (`cfg`, `task`), reads the input series, opens the
    /// table and the snapshot directory, and returns the run's options and its outputs.
    ///
    /// # Errors
    /// A flag that does not apply to this run, an unreadable input, a file that cannot be
    /// created, a checkpoint that cannot be resumed.
    pub fn prepare(&self, cfg: &ValidConfig, task: TaskKind) -> Result<(RunOptions, Outputs)> {
        if self.snapshots.is_some() {
            needs_llg(cfg, "--snapshots", "a simulated film m(x, y)")?;
        }
        if self.checkpoint.is_some() {
            needs_llg(cfg, "--checkpoint", "a state to save")?;
        }
        if let Some(resume) = &self.resume {
            needs_llg(cfg, "--resume", "a state to save")?;
            if self.table.is_some() || self.snapshots.is_some() {
                return Err(Error::invalid(
                    "--resume",
                    resume.display(),
                    "no --table or --snapshots with --resume (the resumed steps are answered \
                     from the checkpoint, without the film)",
                ));
            }
        }
        let every = self.checkpoint_every.unwrap_or(DEFAULT_CHECKPOINT_EVERY);
        if every == 0 {
            return Err(Error::invalid(
                "--checkpoint-every",
                every,
                "at least 1 input step",
            ));
        }
        if let (Some(path), TaskKind::Lorenz) = (&self.input, task) {
            return Err(Error::invalid(
                "--input",
                path.display(),
                "no input file for lorenz, whose input is the Lorenz system itself (--input \
                 replaces the generated series of narma10, mc and ipc)",
            ));
        }
        // Checked now rather than after a run of hours.
        if let Some(path) = &self.features {
            let dir = path.parent().filter(|d| !d.as_os_str().is_empty());
            if dir.is_some_and(|d| !d.is_dir()) {
                return Err(Error::invalid(
                    "--features",
                    path.display(),
                    "a file in an existing directory",
                ));
            }
        }
        let input = match &self.input {
            Some(path) => Some(swrc::output::input::read_series(path)?),
            None => None,
        };
        let mut observers: Vec<SharedObserver> = Vec::new();
        let table = match &self.table {
            Some(path) => Some(Arc::new(Mutex::new(Table::create(path)?))),
            None => None,
        };
        let snapshots = match (&self.snapshots, self.snapshot_every) {
            (Some(dir), Some(t)) => Some(Arc::new(Mutex::new(Snapshots::create(dir, t)?))),
            _ => None,
        };
        if let Some(t) = &table {
            observers.push(t.clone());
        }
        if let Some(s) = &snapshots {
            observers.push(s.clone());
        }
        let mut wraps = Vec::new();
        // The observers see the device itself (its film); the checkpoint journal wraps them.
        if !observers.is_empty() {
            wraps.push(observing(observers));
        }
        if self.checkpoint.is_some() || self.resume.is_some() {
            let series = match &input {
                Some(i) => i.values.clone(),
                None => generated_input(cfg, task)?,
            };
            wraps.push(checkpointing(CheckpointOptions {
                save: self.checkpoint.clone(),
                every,
                resume: self.resume.clone(),
                slots_per_step: cfg.nv,
                fingerprint: fingerprint(cfg, task, &series)?,
            })?);
        }
        let opts = RunOptions {
            input,
            wraps,
            keep_features: self.features.is_some(),
        };
        let outputs = Outputs {
            table,
            snapshots,
            features: self.features.clone(),
        };
        Ok((opts, outputs))
    }
}

/// The input a run of `task` generates from its config: NARMA10's (after its redraws), the
/// uniform series of MC and IPC, the Lorenz truths of every trajectory one after the other.
fn generated_input(cfg: &ValidConfig, task: TaskKind) -> Result<Vec<f64>> {
    Ok(match task {
        TaskKind::Narma10 => narma_series(cfg)?.0,
        TaskKind::Mc | TaskKind::Ipc => uniform_series(cfg, 0),
        TaskKind::Lorenz => (0..cfg.lorenz_trajectories)
            .flat_map(|t| swrc::tasks::lorenz::lorenz_truth(cfg, t))
            .flatten()
            .collect(),
    })
}

/// What identifies a run for its checkpoints: the resolved config as JSON, the task and the
/// SHA-256 of its input series.
fn fingerprint(cfg: &ValidConfig, task: TaskKind, input: &[f64]) -> Result<String> {
    let mut hash = Sha256::new();
    for v in input {
        hash.update(v.to_le_bytes());
    }
    let hex: String = hash.finalize().iter().map(|b| format!("{b:02x}")).collect();
    Ok(format!(
        "config {}\ntask {}\ninput sha256 {hex} ({} values)",
        serde_json::to_string(&**cfg)?,
        task.name(),
        input.len()
    ))
}

impl Outputs {
    /// Writes the feature file (`features`: the run's, when it was asked for) and says on
    /// stdout what the run wrote.
    ///
    /// # Errors
    /// The feature file cannot be written.
    pub fn finish(&self, features: Option<&RunFeatures>) -> Result<()> {
        if let Some(t) = &self.table {
            let t = t.lock().unwrap_or_else(|e| e.into_inner());
            println!(
                "wrote {} ({} rows, one per slot)",
                t.path().display(),
                t.rows()
            );
        }
        if let Some(s) = &self.snapshots {
            let s = s.lock().unwrap_or_else(|e| e.into_inner());
            println!(
                "wrote {} snapshots of m (OVF 2.0 and .npy) into {}",
                s.written(),
                s.dir().display()
            );
        }
        if let (Some(path), Some(f)) = (&self.features, features) {
            swrc::output::features::write_npz(path, f)?;
            let names = if f.y.is_some() { "u, y, X" } else { "u, X" };
            println!(
                "wrote {} ({names}: {} steps, {} features)",
                path.display(),
                f.x.nrows(),
                f.x.ncols()
            );
        }
        Ok(())
    }
}
