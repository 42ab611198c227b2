//! The paper's response-function device model (DESIGN §4, Methods `green.function`).
pub mod kernels;
pub mod quadrature;
