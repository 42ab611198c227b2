//! Command-line flags shared by `swrc run` and `swrc sweep`: each overrides the config file
//! (or the defaults), and the result is validated as a whole.

use clap::builder::PossibleValuesParser;
use std::path::PathBuf;
use swrc::Result;
use swrc::config::{
    Backend, KERNEL_DEFAULT_CELL, KERNEL_DEFAULT_MESH, KeyValue, ResponseKernel, RunConfig,
    TaskKind, ValidConfig,
};
use swrc::error::Si;
use swrc::reservoir::features::FeatureKind;

/// Device and protocol flags (DESIGN §2, §3); unset flags keep the config's value. Each
/// is the run-config key of its name, read by [`RunConfig::set_key`] as files and ROS 2
/// parameters are; values may start with `-` (`--theta -1e-10` is refused by the range
/// check, with the key, not taken for a flag). The help of each shows the key's default.
#[derive(clap::Args, Debug, Clone, Default)]
#[command(mut_args = with_key_default)]
pub struct DeviceArgs {
    /// Device model.
    #[arg(long, value_parser = PossibleValuesParser::new(Backend::NAMES))]
    pub backend: Option<String>,
    /// kernel backend: the kernel file.
    #[arg(long)]
    pub kernels: Option<String>,
    /// Response function.
    #[arg(long, value_parser = PossibleValuesParser::new(ResponseKernel::NAMES))]
    pub kernel: Option<String>,
    /// Remove propagation: G_ij = 0 for i != j (Fig. 4c).
    #[arg(long)]
    pub isolated: bool,
    /// Physical nodes Np.
    #[arg(long, allow_hyphen_values = true)]
    pub np: Option<String>,
    /// Virtual nodes Nv.
    #[arg(long, allow_hyphen_values = true)]
    pub nv: Option<String>,
    /// Slot duration theta in s.
    #[arg(long, allow_hyphen_values = true)]
    pub theta: Option<String>,
    /// Gilbert damping.
    #[arg(long, allow_hyphen_values = true)]
    pub alpha: Option<String>,
    /// Radius of the contact circle in m.
    #[arg(long, allow_hyphen_values = true)]
    pub r0: Option<String>,
    /// Gaussian kernel speed in m/s.
    #[arg(long, allow_hyphen_values = true)]
    pub speed: Option<String>,
    /// Gaussian kernel width in s.
    #[arg(long, allow_hyphen_values = true)]
    pub width: Option<String>,
    /// Readout features.
    #[arg(long, value_parser = PossibleValuesParser::new(FeatureKind::NAMES))]
    pub readout: Option<String>,
    /// Seed of masks and inputs.
    #[arg(long, allow_hyphen_values = true)]
    pub seed: Option<String>,
    /// Burn-in steps: the device settles, nothing is trained or scored.
    #[arg(long, allow_hyphen_values = true)]
    pub burn_in: Option<String>,
    /// Training steps of the readout.
    #[arg(long, allow_hyphen_values = true)]
    pub train: Option<String>,
    /// Test steps, predicted and scored.
    #[arg(long, allow_hyphen_values = true)]
    pub test: Option<String>,
    /// llg: cells per side of the N x N x 1 film.
    #[arg(long, allow_hyphen_values = true)]
    pub mesh: Option<String>,
    /// llg: cell size in m.
    #[arg(long, allow_hyphen_values = true)]
    pub cell: Option<String>,
    /// TOML file with any RunConfig keys; flags override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// Appends `[default: X]` to the help of a flag that sets a run-config key, as clap does
/// for flags with a default value: these have none, so that an unset flag keeps the
/// config file's value.
fn with_key_default(arg: clap::Arg) -> clap::Arg {
    let Some(default) = key_default(arg.get_id().as_str()) else {
        return arg;
    };
    let with = |help: Option<&clap::builder::StyledStr>| {
        let help = help.map_or_else(String::new, |h| h.to_string());
        format!("{} [default: {default}]", help.trim_end())
    };
    let long = arg.get_long_help().map(|h| with(Some(h)));
    let short = with(arg.get_help());
    let arg = arg.help(short);
    match long {
        Some(long) => arg.long_help(long),
        None => arg,
    }
}

/// The default of a run-config key as its flag's help shows it, in the notation messages
/// use (`2e-10`); `None` for flags without a value and for names that are not keys.
fn key_default(key: &str) -> Option<String> {
    let d = RunConfig::default();
    match key {
        "kernels" => return Some("the shipped calibration of the film".into()),
        "speed" => {
            let v = d.speed_or_default();
            return Some(format!("the dipole group velocity, {v:.0} m/s"));
        }
        "mesh" => {
            return Some(format!(
                "{} (kernel backend: {KERNEL_DEFAULT_MESH})",
                d.mesh
            ));
        }
        "cell" => {
            let (llg, kernel) = (Si(d.cell), Si(KERNEL_DEFAULT_CELL));
            return Some(format!("{llg} (kernel backend: {kernel})"));
        }
        _ => {}
    }
    let (_, value) = d.entries().into_iter().find(|(k, _)| *k == key)?;
    match value {
        KeyValue::Number(v) => Some(Si(v).to_string()),
        KeyValue::Count(n) => Some(n.to_string()),
        KeyValue::Text(s) => Some(s),
        KeyValue::Bool(_) => None,
    }
}

impl DeviceArgs {
    /// Config file (or defaults) with the flags applied, validated.
    ///
    /// # Errors
    /// Config file errors and the first invalid field.
    pub fn resolve(&self) -> Result<ValidConfig> {
        self.resolve_for(None)
    }

    /// [`DeviceArgs::resolve`] for a run of `task`: also checks the task's keys, and
    /// notes on stderr the keys set (in the file or by a flag) that neither the backend
    /// nor the task reads.
    ///
    /// # Errors
    /// Config file errors and the first invalid field.
    pub fn resolve_for(&self, task: Option<TaskKind>) -> Result<ValidConfig> {
        let (mut c, keys) = match &self.config {
            Some(p) => RunConfig::parse_toml_file(p)?,
            None => (RunConfig::default(), Default::default()),
        };
        let isolated = self.isolated.then(|| "true".to_string());
        let mut given: Vec<&str> = keys.iter().map(String::as_str).collect();
        for (key, value) in [
            ("backend", &self.backend),
            ("kernels", &self.kernels),
            ("kernel", &self.kernel),
            ("isolated", &isolated),
            ("np", &self.np),
            ("nv", &self.nv),
            ("theta", &self.theta),
            ("alpha", &self.alpha),
            ("r0", &self.r0),
            ("speed", &self.speed),
            ("width", &self.width),
            ("readout", &self.readout),
            ("seed", &self.seed),
            ("burn_in", &self.burn_in),
            ("train", &self.train),
            ("test", &self.test),
            ("mesh", &self.mesh),
            ("cell", &self.cell),
        ] {
            if let Some(v) = value {
                c.set_key(key, v)?;
                if !given.contains(&key) {
                    given.push(key);
                }
            }
        }
        c.apply_kernel_film_default(given.contains(&"mesh"), given.contains(&"cell"));
        if let Some(note) =
            c.scale_llg_geometry(given.contains(&"r0"), given.contains(&"absorbing_width"))
        {
            eprintln!("{note}");
        }
        let unused = c.unused_keys(given, task);
        if let Some(note) = c.unused_note(&unused, task) {
            eprintln!("{note}");
        }
        match task {
            Some(t) => c.validated_for(t),
            None => c.validated(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn key_defaults_are_the_run_configs() {
        assert_eq!(key_default("theta").as_deref(), Some("2e-10"));
        assert_eq!(key_default("alpha").as_deref(), Some("5e-4"));
        assert_eq!(key_default("np").as_deref(), Some("8"));
        assert_eq!(key_default("train").as_deref(), Some("5000"));
        assert_eq!(key_default("backend").as_deref(), Some("response"));
        assert_eq!(
            key_default("cell").as_deref(),
            Some("5e-9 (kernel backend: 1e-8)")
        );
        assert_eq!(key_default("isolated"), None);
        assert_eq!(key_default("config"), None);
    }
}
