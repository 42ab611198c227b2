//! Command-line flags shared by `swrc run` and `swrc sweep`: each overrides the config file
//! (or the defaults), and the result is validated as a whole.

use clap::builder::PossibleValuesParser;
use std::path::PathBuf;
use swrc::Result;
use swrc::config::{Backend, ResponseKernel, RunConfig, TaskKind, ValidConfig};
use swrc::reservoir::features::FeatureKind;

/// Device and protocol flags (DESIGN §2, §3); unset flags keep the config's value. Each
/// is the run-config key of its name, read by [`RunConfig::set_key`] as files and ROS 2
/// parameters are; values may start with `-` (`--theta -1e-10` is refused by the range
/// check, with the key, not taken for a flag).
#[derive(clap::Args, Debug, Clone, Default)]
pub struct DeviceArgs {
    /// Device model.
    #[arg(long, value_parser = PossibleValuesParser::new(Backend::NAMES))]
    pub backend: Option<String>,
    /// kernel: the kernel file (default: the shipped calibration of this film).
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
    /// llg: cells per side of the N x N x 1 film (default 200).
    #[arg(long, allow_hyphen_values = true)]
    pub mesh: Option<String>,
    /// llg: cell size in m (default 5e-9).
    #[arg(long, allow_hyphen_values = true)]
    pub cell: Option<String>,
    /// TOML file with any RunConfig keys; flags override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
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
