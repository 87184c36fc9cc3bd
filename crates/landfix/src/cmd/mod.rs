//! One module per subcommand.
pub mod calibrate;
pub mod config;
pub mod decode;
pub mod demo;
pub mod eval;
pub mod eval_dataset;
pub mod eval_out;
pub mod flags;
pub mod listen;
pub mod replay;
pub mod replay_args;
pub mod replay_devices;
pub mod replay_mcap;
pub mod replay_ros;
pub mod run;
pub mod sim;
// MODULES: add `pub mod NAME;` lines above this line.
