//! One module per subcommand.
pub mod config;
pub mod replay;
// MODULES: add `pub mod NAME;` lines above this line.
