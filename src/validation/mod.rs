//! `swrc physics ...`: the micromagnetic solver's validation cases (DESIGN §2), each a
//! function returning its figures, printed by the CLI and checked by tests at small size.

pub mod contacts;
pub mod demag;
pub mod dispersion;
pub mod film;
pub mod kernel_check;
pub mod sp4;
pub mod timing;

pub use contacts::*;
pub use demag::*;
pub use dispersion::*;
pub use film::*;
pub use sp4::*;
pub use timing::*;
