//! The micromagnetic solver's foundation: mesh, vector fields and effective-field terms.
//!
//! Data flow: a [`Mesh`] (validated cell counts and sizes, x-fastest cell order) carries
//! the magnetisation m as a [`VectorField`] (unit vectors, structure of arrays). Each
//! physical ingredient is a [`FieldTerm`] in its own file, described by a spec value
//! with physics only ([`ZeemanSpec`], [`ExchangeSpec`], [`DemagSpec`]) and bound to the
//! mesh by `build(&Mesh)`. An [`EffectiveField`] sums its terms into one caller-owned
//! H buffer (A/m), "set, then add": the first term sets the buffer, the others add. The
//! demag term convolves m with the Newell tensor ([`newell`]) by zero-padded real FFTs;
//! its Fourier-space kernel ([`DemagKernel`]) is computed once per mesh and shared by
//! `Arc`, its scratch is owned by the term, so evaluating the field in the step loop
//! neither fails nor allocates. The direct sum [`demag_field_brute`] is the slow
//! reference the FFT path is tested against.
//!
//! On top of the field: per-cell parameters ([`params`]: Ms, gamma, alpha per cell
//! with [`AbsorbingEdges`], and [`Region`]s such as contact cylinders, whose
//! [`Region::average`] is the probe), the torque ([`torque`]: Landau-Lifshitz with
//! per-cell alpha plus mumax3's Slonczewski spin-transfer torque, bundled with the
//! field as the right-hand side [`Llg`]), and the integrators ([`rk4`], [`rk45`]
//! behind the [`Stepper`] interface, driven by the [`Solver`] with mumax3's step
//! controller; `advance` lands exactly on the end of each interval). The `llg` device
//! backend ([`device`]: [`LlgSpec`], [`LlgDevice`]) puts it all together as the paper's
//! film behind the [`crate::device::Device`] trait.
//!
//! Threads ([`parallel`]): [`Llg::set_threads`] splits the demag FFT stages, the exchange
//! and torque loops and the integrators' vector updates over a small persistent pool
//! ([`Threads`]); every value is computed by the same operations whatever the split, so
//! results are bit-for-bit independent of the thread count.
//!
//! Units are SI throughout: m, A/m, T (for applied fields given as mu0 H), J/m, J.

pub mod demag;
pub mod device;
pub mod exchange;
pub mod field;
pub mod mesh;
pub mod newell;
pub mod parallel;
pub mod params;
pub mod rk4;
pub mod rk45;
pub mod solver;
pub mod stepper;
pub mod term;
pub mod torque;
pub mod zeeman;

pub use demag::{Demag, DemagKernel, DemagScratch, DemagSpec, FftOnlyReference, demag_field_brute};
pub use device::{LlgDevice, LlgSpec};
pub use exchange::{Exchange, ExchangeSpec};
pub use field::{EffectiveField, TermSpec};
pub use mesh::{MAX_CELLS, Mesh, VectorField};
pub use newell::{DemagTensor, SymTensor, cell_tensor};
pub use parallel::{MAX_THREADS, Threads};
pub use params::{AbsorbingEdges, CellParams, ParamsSpec, Region};
pub use rk4::Rk4;
pub use rk45::Rk45;
pub use solver::{AdaptiveSettings, Integrator, MAX_NORM_DRIFT, Solver, StepCounts};
pub use stepper::Stepper;
pub use term::{EnergyKind, FieldTerm, dot_sum};
pub use torque::{Llg, SpinTorque, SpinTorqueSpec, ll_torque};
pub use zeeman::{Zeeman, ZeemanSpec};
