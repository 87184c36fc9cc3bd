//! placeholder
#![forbid(unsafe_code)]
pub mod geodesy;
pub mod sample;
pub mod solution;
pub use sample::*;
pub use solution::*;
