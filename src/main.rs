//! The `mavins` command line: each subcommand's arguments and body live in `cli/<name>.rs`.
//! `mavins sim` exists with the `sim` cargo feature (on by default).

mod cli;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "mavins",
    version,
    about = "Strapdown INS + Kalman aiding filter beside a MAVLink autopilot"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Summarise a .tlog: duration, message counts and rates, ids, autopilot, skipped bytes.
    Inspect(cli::inspect::Args),
    /// Run a .tlog through the estimator as fast as the CPU allows; CSV, output tlog, report.
    Replay(cli::replay::Args),
    /// The lecture notes' Kalman filter examples: Simon's vehicle, the two thermometers.
    Demo(cli::demo::Args),
    /// Static IMU calibration: bias, drift, Allan deviation, the filter's noise parameters.
    Calibrate(cli::calibrate::Args),
    /// The live daemon beside an autopilot: estimates to ground stations until SIGINT/SIGTERM.
    Run(cli::run::Args),
    /// Print the documented default configuration (--print-default) or check a file (--check).
    Config(cli::config::Args),
    /// The built-in simulated vehicle and mavins together over loopback UDP, scored against truth
    /// (--tlog FILE: fast mode; --compare: the scenario × filter RMSE table).
    #[cfg(feature = "sim")]
    Sim(Box<cli::sim::Args>),
}

fn main() -> anyhow::Result<()> {
    let command = Cli::parse().command;
    match &command {
        // `mavins sim` keeps its first screen for the error table and the events.
        Command::Sim(_) => cli::sim::init_logging(),
        _ => cli::logging::init(),
    }
    match command {
        Command::Inspect(a) => cli::inspect::run(a),
        Command::Replay(a) => cli::replay::run(a),
        Command::Demo(a) => cli::demo::run(a),
        Command::Calibrate(a) => cli::calibrate::run(a),
        Command::Run(a) => cli::run::run(a),
        Command::Config(a) => cli::config::run(a),
        #[cfg(feature = "sim")]
        Command::Sim(a) => cli::sim::run(*a),
    }
}
