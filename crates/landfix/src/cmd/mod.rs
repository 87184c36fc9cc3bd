//! One module per subcommand.
pub mod config;
pub mod demo;
pub mod eval;
pub mod replay;
pub mod sim;
pub mod decode;
pub mod listen;
pub mod run;
// MODULES: add `pub mod NAME;` lines above this line.
