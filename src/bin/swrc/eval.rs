//! `swrc eval`: its flags, and the figures it prints.

use std::path::PathBuf;
use swrc::Result;
use swrc::recording::eval::{EvalOptions, EvalTask, OnGap, describe_gaps, evaluate};

/// Flags of `swrc eval`.
#[derive(clap::Args, Debug, Clone)]
pub struct EvalArgs {
    /// The MCAP recording.
    pub file: PathBuf,
    /// Task to score.
    #[arg(long, value_enum)]
    pub task: EvalTask,
    /// Readout training (default: the recorded run's).
    #[arg(long, value_parser = ["lstsq", "rls"])]
    pub solver: Option<String>,
    /// A run config (TOML) to use instead of the one recorded with the run.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Namespace of the streams (default: the recorded run's, or the only one with a
    /// `readout` topic).
    #[arg(long)]
    pub namespace: Option<String>,
    /// Override the schedule: relaxation steps.
    #[arg(long, allow_hyphen_values = true)]
    pub burn_in: Option<usize>,
    /// Override the schedule: training steps.
    #[arg(long, allow_hyphen_values = true)]
    pub train: Option<usize>,
    /// Override the schedule: test steps.
    #[arg(long, allow_hyphen_values = true)]
    pub test: Option<usize>,
    /// A recording missing steps of the schedule (on any of signal, target, readout) is
    /// refused (default) or, with `skip`, scored without them and marked partial.
    #[arg(long, value_enum, default_value = "refuse")]
    pub on_gap: OnGap,
    /// Print the figures as one JSON object on the last line of stdout.
    #[arg(long)]
    pub json: bool,
}

impl EvalArgs {
    fn options(&self) -> EvalOptions {
        EvalOptions {
            task: self.task,
            solver: self.solver.clone(),
            config: self.config.clone(),
            namespace: self.namespace.clone(),
            burn_in: self.burn_in,
            train: self.train,
            test: self.test,
            on_gap: self.on_gap,
        }
    }
}

/// `swrc eval`: prints the figures (and JSON with `--json`).
///
/// # Errors
/// See [`evaluate`].
pub fn run(args: &EvalArgs) -> Result<()> {
    let r = evaluate(&args.file, &args.options())?;
    let a = &r.agreement;
    let live = match (a.live_nrmse, a.live_vpt) {
        (Some(n), _) => format!("; the live run's nrmse {n}"),
        (None, Some(v)) => format!("; the live run's vpt {v}"),
        _ => String::new(),
    };
    let checks = format!(
        "{} of {} recomputed currents equal the recorded ones, {} predictions differ by at most {:e}",
        a.currents_equal, a.currents_checked, a.predictions_checked, a.predictions_max_abs_diff
    );
    match (&r.readout, r.mc) {
        (Some(rr), _) if rr.nrmse.is_some() => println!(
            "eval narma10 ({} steps of {}): nrmse {} (paper's form {:.6}), rank {}; {checks}{live}",
            r.steps,
            r.namespace,
            rr.nrmse.unwrap_or(f64::NAN),
            rr.nrmse_paper.unwrap_or(f64::NAN),
            rr.rank.unwrap_or(0)
        ),
        (Some(rr), _) => println!(
            "eval lorenz ({} steps of {}): median VPT {} Lyapunov times ({}); {checks}{live}",
            r.steps,
            r.namespace,
            rr.vpt_lyapunov.unwrap_or(f64::NAN),
            rr.vpt_each
                .iter()
                .map(|v| format!("{v:.5}"))
                .collect::<Vec<_>>()
                .join(", ")
        ),
        (None, Some(mc)) => println!(
            "eval mc ({} steps of {}): MC {mc:.4} (k = 1..{}), MC_0 {:.4}, rank {}",
            r.steps,
            r.namespace,
            r.mc_curve.len().saturating_sub(1),
            r.mc_0.unwrap_or(f64::NAN),
            r.mc_rank.unwrap_or(0)
        ),
        _ => {}
    }
    if r.partial {
        println!(
            "partial: scored without the missing steps {}",
            describe_gaps(&r.missing_steps)
        );
    }
    if args.json {
        println!("{}", r.to_json()?);
    }
    Ok(())
}
