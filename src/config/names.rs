//! The config values that are names (backend, response kernel, integrator, readout
//! solver, task): enums spelled as lowercase words in files, flags and parameters, parsed
//! with one error text everywhere.

use crate::named::named_enum;

named_enum! {
    /// The device model of a run.
    pub enum Backend for "backend" {
        /// The paper's response-function theory.
        Response = "response",
        /// The micromagnetic (LLG) film.
        Llg = "llg",
        /// The llg film's measured response, from a kernel file.
        Kernel = "kernel",
    }
}

named_enum! {
    /// The response function of the `response` backend.
    pub enum ResponseKernel for "kernel" {
        /// Dipolar spin waves (the paper's default).
        Dipole = "dipole",
        /// Exchange spin waves.
        Exchange = "exchange",
        /// A Gaussian pulse travelling at `speed` with width `width`.
        Gaussian = "gaussian",
    }
}

named_enum! {
    /// The time integrator of the `llg` backend.
    pub enum IntegratorKind for "llg_integrator" {
        /// Adaptive Dormand-Prince RK45 with error tolerance `llg_max_err`.
        Rk45 = "rk45",
        /// Classical RK4 with the fixed step `llg_dt`.
        Rk4 = "rk4",
    }
}

named_enum! {
    /// How a streamed readout is trained.
    pub enum ReadoutSolver for "solver" {
        /// Rows kept, then minimum-norm least squares (the offline solver).
        Lstsq = "lstsq",
        /// Recursive least squares, in constant memory.
        Rls = "rls",
    }
}

named_enum! {
    /// The task a run performs: which of the task keys it reads.
    pub enum TaskKind for "task" {
        /// NARMA10 (nonlinear autoregressive moving average of order 10): predict y(n+1)
        /// from the input history.
        Narma10 = "narma10",
        /// Linear memory capacity: recall the input delayed by 1..`mc_max_delay` steps.
        Mc = "mc",
        /// Information processing capacity: fit products of Legendre polynomials of
        /// delayed inputs.
        Ipc = "ipc",
        /// Lorenz-63 prediction, teacher forced then closed loop, scored by valid
        /// prediction time.
        Lorenz = "lorenz",
    }
}

impl TaskKind {
    /// The task keys this task reads (IPC's degree-1 part reads `mc_max_delay`).
    pub fn keys(self) -> &'static [&'static str] {
        match self {
            TaskKind::Narma10 => &[],
            TaskKind::Mc => &["mc_max_delay"],
            TaskKind::Ipc => &["mc_max_delay", "ipc_delays", "ipc_p"],
            TaskKind::Lorenz => &["lorenz_trajectories", "lorenz_ridge", "lorenz_threshold"],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_errors_list_them() {
        for b in Backend::ALL {
            assert_eq!(Backend::parse(b.name()).unwrap(), *b);
        }
        let e = Backend::parse("spice").unwrap_err().to_string();
        assert!(
            e.contains("backend = spice") && e.contains("one of response, llg, kernel"),
            "{e}"
        );
        let e = IntegratorKind::parse_as("integrator", "euler")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("integrator = euler") && e.contains("rk45, rk4"),
            "{e}"
        );
        assert_eq!(
            serde_json::to_string(&TaskKind::Lorenz).unwrap(),
            "\"lorenz\""
        );
        assert_eq!(ReadoutSolver::Rls.to_string(), "rls");
    }
}
