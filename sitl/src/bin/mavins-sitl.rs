//! Standalone simulated vehicle: stream it over UDP in (sped-up) real time, or write a .tlog as
//! fast as the CPU allows.
//!
//! ```text
//! mavins-sitl --scenario box --seed 7 --udpout 127.0.0.1:14551
//! mavins-sitl --scenario fig8 --noise clean --tlog fig8-sim.tlog --gps-glitch 80,100,12,9
//! ```

use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use mavins_sitl::{
    Faults, GpsGlitch, NoiseProfile, Scenario, SimConfig, Simulator, SpoofRamp, TimeWindow,
    UdpOptions,
};
use nalgebra::Vector2;
use tracing_subscriber::EnvFilter;

#[derive(Debug, Parser)]
#[command(
    name = "mavins-sitl",
    about = "Simulated vehicle that speaks MAVLink like ArduPilot, with exact truth"
)]
struct Args {
    /// static, hover, box, fig8, turns, climb, plane
    #[arg(long, default_value = "box")]
    scenario: Scenario,
    /// Seed of every sensor's random stream
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Run length, s (default: the scenario's own length)
    #[arg(long)]
    duration: Option<f64>,
    /// Sensor noise preset: clean or realistic
    #[arg(long, default_value = "realistic")]
    noise: NoiseProfile,
    /// Sim seconds per wall second in UDP mode
    #[arg(long, default_value_t = 1.0)]
    speedup: f64,
    /// Stream to this address in real time (the daemon's udpin port)
    #[arg(long, conflicts_with = "tlog")]
    udpout: Option<SocketAddr>,
    /// Local address of the UDP socket (commands are read here)
    #[arg(long, default_value = "0.0.0.0:0")]
    bind: SocketAddr,
    /// Write a .tlog of the whole run instead, as fast as possible
    #[arg(long)]
    tlog: Option<PathBuf>,
    /// Transport delay added to tlog receipt stamps, ms
    #[arg(long, default_value_t = 0.0)]
    transport_delay_ms: f64,
    /// GPS glitch START,END,NORTH_M,EAST_M (s, s, m, m); repeatable
    #[arg(long, value_parser = parse_glitch)]
    gps_glitch: Vec<GpsGlitch>,
    /// GPS loss START,END (s); repeatable
    #[arg(long, value_parser = parse_loss)]
    gps_loss: Vec<TimeWindow>,
    /// GPS spoof ramp START,END,NORTH_MPS,EAST_MPS (s, s, m/s, m/s); repeatable
    #[arg(long, value_parser = parse_spoof)]
    spoof_ramp: Vec<SpoofRamp>,
    /// GPS fix rate, Hz (default: the noise preset's, 5 Hz)
    #[arg(long)]
    gps_rate: Option<f64>,
    /// Leave the earth rate out of the gyro and specific-force truth (like ArduPilot SITL)
    #[arg(long)]
    no_earth_rotation: bool,
}

fn numbers(s: &str, n: usize) -> Result<Vec<f64>, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>().map_err(|e| format!("'{x}': {e}")))
        .collect::<Result<_, _>>()?;
    if v.len() != n || v.iter().any(|x| !x.is_finite()) {
        return Err(format!(
            "expected {n} comma-separated finite numbers, got '{s}'"
        ));
    }
    Ok(v)
}

fn window(start_s: f64, end_s: f64) -> Result<TimeWindow, String> {
    if end_s <= start_s {
        return Err(format!("window end {end_s} must be after start {start_s}"));
    }
    Ok(TimeWindow { start_s, end_s })
}

fn parse_glitch(s: &str) -> Result<GpsGlitch, String> {
    let v = numbers(s, 4)?;
    Ok(GpsGlitch {
        window: window(v[0], v[1])?,
        offset_ne_m: Vector2::new(v[2], v[3]),
    })
}

fn parse_loss(s: &str) -> Result<TimeWindow, String> {
    let v = numbers(s, 2)?;
    window(v[0], v[1])
}

fn parse_spoof(s: &str) -> Result<SpoofRamp, String> {
    let v = numbers(s, 4)?;
    Ok(SpoofRamp {
        window: window(v[0], v[1])?,
        rate_ne_mps: Vector2::new(v[2], v[3]),
    })
}

fn run(a: Args) -> Result<(), String> {
    let mut cfg = SimConfig::new(a.scenario, a.seed, a.noise);
    cfg.duration_s = a.duration;
    cfg.earth_rotation = !a.no_earth_rotation;
    cfg.transport_delay_s = a.transport_delay_ms * 1e-3;
    if let Some(rate) = a.gps_rate {
        cfg.sensors.gps.rate_hz = rate;
    }
    cfg.faults = Faults {
        gps_glitch: a.gps_glitch,
        gps_loss: a.gps_loss,
        spoof_ramp: a.spoof_ramp,
    };
    let mut sim = Simulator::new(cfg).map_err(|e| e.to_string())?;
    match (a.udpout, a.tlog) {
        (Some(target), None) => {
            let s = sim
                .run_udp(&UdpOptions {
                    target,
                    bind: a.bind,
                    speedup: a.speedup,
                    stop: None,
                })
                .map_err(|e| e.to_string())?;
            println!(
                "sent {} frames ({} refused), received {}, sim time {:.1} s",
                s.frames_sent, s.frames_refused, s.frames_received, s.sim_time_s
            );
        }
        (None, Some(path)) => {
            let s = sim.write_tlog(&path).map_err(|e| e.to_string())?;
            println!(
                "wrote {} frames ({} bytes) to {}",
                s.frames,
                s.bytes,
                path.display()
            );
        }
        _ => return Err("give either --udpout ADDR or --tlog FILE".into()),
    }
    Ok(())
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .init();
    match run(Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("mavins-sitl: {e}");
            ExitCode::FAILURE
        }
    }
}
