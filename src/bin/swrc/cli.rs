//! Command-line flags shared by `swrc run` and `swrc sweep`: each overrides the config file
//! (or the defaults), and the result is validated as a whole.

use std::path::PathBuf;
use swrc::Result;
use swrc::config::{RunConfig, TaskKind};

/// Device and protocol flags (DESIGN §2, §3); unset flags keep the config's value.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct DeviceArgs {
    /// Device model: response, llg or kernel.
    #[arg(long)]
    pub backend: Option<String>,
    /// kernel: the kernel file (default: the shipped calibration of this film).
    #[arg(long)]
    pub kernels: Option<String>,
    /// Response function: dipole, exchange or gaussian.
    #[arg(long)]
    pub kernel: Option<String>,
    /// Remove propagation: G_ij = 0 for i != j (Fig. 4c).
    #[arg(long)]
    pub isolated: bool,
    /// Physical nodes Np.
    #[arg(long)]
    pub np: Option<usize>,
    /// Virtual nodes Nv.
    #[arg(long)]
    pub nv: Option<usize>,
    /// Slot duration theta in s.
    #[arg(long, allow_negative_numbers = true)]
    pub theta: Option<f64>,
    /// Gilbert damping.
    #[arg(long, allow_negative_numbers = true)]
    pub alpha: Option<f64>,
    /// Radius of the contact circle in m.
    #[arg(long, allow_negative_numbers = true)]
    pub r0: Option<f64>,
    /// Gaussian kernel speed in m/s.
    #[arg(long, allow_negative_numbers = true)]
    pub speed: Option<f64>,
    /// Gaussian kernel width in s.
    #[arg(long, allow_negative_numbers = true)]
    pub width: Option<f64>,
    /// Readout features: linear, quadratic or xz.
    #[arg(long)]
    pub readout: Option<String>,
    /// Seed of masks and inputs.
    #[arg(long)]
    pub seed: Option<u64>,
    /// llg: cells per side of the N x N x 1 film (default 200).
    #[arg(long)]
    pub mesh: Option<usize>,
    /// llg: cell size in m (default 5e-9).
    #[arg(long, allow_negative_numbers = true)]
    pub cell: Option<f64>,
    /// TOML file with any RunConfig keys; flags override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

impl DeviceArgs {
    /// Config file (or defaults) with the flags applied, validated.
    ///
    /// # Errors
    /// Config file errors and the first invalid field.
    pub fn resolve(&self) -> Result<RunConfig> {
        self.resolve_for(None)
    }

    /// [`DeviceArgs::resolve`] for a run of `task`: also checks the task's keys, and
    /// notes on stderr the keys set (in the file or by a flag) that neither the backend
    /// nor the task reads.
    ///
    /// # Errors
    /// Config file errors and the first invalid field.
    pub fn resolve_for(&self, task: Option<TaskKind>) -> Result<RunConfig> {
        let (mut c, keys) = match &self.config {
            Some(p) => RunConfig::parse_toml_file(p)?,
            None => (RunConfig::default(), Default::default()),
        };
        if let Some(v) = &self.backend {
            c.backend = v.clone();
        }
        if let Some(v) = &self.kernel {
            c.kernel = v.clone();
        }
        if let Some(v) = &self.kernels {
            c.kernels = Some(v.clone());
        }
        if self.isolated {
            c.isolated = true;
        }
        macro_rules! set {
            ($($f:ident),*) => { $( if let Some(v) = self.$f.clone() { c.$f = v; } )* };
        }
        set!(np, nv, theta, alpha, r0, width, readout, seed, mesh, cell);
        if self.speed.is_some() {
            c.speed = self.speed;
        }
        c.apply_kernel_film_default(
            self.mesh.is_some() || keys.contains("mesh"),
            self.cell.is_some() || keys.contains("cell"),
        );
        let r0_explicit = self.r0.is_some() || keys.contains("r0");
        if let Some(note) = c.scale_llg_geometry(r0_explicit, keys.contains("absorbing_width")) {
            eprintln!("{note}");
        }
        let mut given: Vec<&str> = keys.iter().map(String::as_str).collect();
        for (flag, set) in [
            ("isolated", self.isolated),
            ("speed", self.speed.is_some()),
            ("width", self.width.is_some()),
            ("kernel", self.kernel.is_some()),
            ("kernels", self.kernels.is_some()),
            ("mesh", self.mesh.is_some()),
            ("cell", self.cell.is_some()),
        ] {
            if set && !given.contains(&flag) {
                given.push(flag);
            }
        }
        let unused = c.unused_keys(given, task);
        if let Some(note) = c.unused_note(&unused, task) {
            eprintln!("{note}");
        }
        match task {
            Some(t) => c.validate_task(t)?,
            None => c.validate()?,
        }
        Ok(c)
    }
}
