//! Fast mode: a whole simulated flight as an in-memory tlog (the simulator's own tlog writer,
//! no sockets), replayed through the same pipeline as `mavins replay`.

use crate::config::Config;
use crate::link::tlog::TlogReader;
use crate::replay::{replay_reader, ReplayError, ReplayOptions, ReplayResult};
use mavins_sitl::{SimConfig, Simulator, SitlError};

/// The tlog bytes of the flight `cfg` describes (8-byte big-endian Unix µs + MAVLink 2 frame).
pub fn simulate_tlog(cfg: &SimConfig) -> Result<Vec<u8>, SitlError> {
    let mut sim = Simulator::new(cfg.clone())?;
    let mut bytes = Vec::new();
    sim.write_tlog_to(&mut bytes)?;
    Ok(bytes)
}

/// Replay tlog bytes; the track keeps estimates at `rate_hz` on the autopilot clock (0 = every
/// IMU step) and the SIM_STATE truth.
pub fn replay_bytes(bytes: &[u8], cfg: &Config, rate_hz: f64) -> Result<ReplayResult, ReplayError> {
    let opts = ReplayOptions {
        csv_rate_hz: rate_hz,
        csv: None,
        out_tlog: None,
    };
    replay_reader(TlogReader::new(bytes), bytes.len() as u64, cfg, &opts)
}
