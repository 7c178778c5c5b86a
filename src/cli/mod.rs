//! Subcommand bodies: argument structs (clap) and the glue from the library to the terminal.
pub mod calibrate;
pub mod calibrate_drag;
pub mod config;
pub mod demo;
pub mod inspect;
pub mod inspect_log;
pub mod logging;
pub mod replay;
pub mod run;
#[cfg(feature = "sim")]
pub mod sim;
