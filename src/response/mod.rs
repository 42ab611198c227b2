//! The paper's response-function device model (DESIGN §4, Methods `green.function`).
pub mod convolution;
pub mod device;
pub mod kernels;
pub mod quadrature;
