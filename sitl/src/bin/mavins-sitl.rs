//! Standalone simulated vehicle: stream it over UDP in (sped-up) real time, or write a .tlog as
//! fast as the CPU allows.
//!
//! ```text
//! mavins-sitl --scenario box --seed 7 --udpout 127.0.0.1:14551
//! mavins-sitl --scenario fig8 --noise clean --tlog fig8-sim.tlog --gps-glitch 80,100,12,9
//! ```

use std::process::ExitCode;

use clap::Parser;
use mavins_sitl::cli::SimArgs;
use tracing_subscriber::EnvFilter;

#[derive(Debug, Parser)]
#[command(
    name = "mavins-sitl",
    about = "Simulated vehicle that speaks MAVLink like ArduPilot, with exact truth"
)]
struct Cli {
    #[command(flatten)]
    sim: SimArgs,
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .init();
    match Cli::parse().sim.run() {
        Ok(summary) => {
            println!("{summary}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("mavins-sitl: {e}");
            ExitCode::FAILURE
        }
    }
}
