//! `[daemon]` in the TOML config: the live session's wall-clock behaviour (stream requests,
//! heartbeat, timeouts, logging, recording). The estimator and the outgoing message rates are
//! `[filter]` and `[output]`.

use serde::{Deserialize, Serialize};

/// Live-daemon settings (`mavins run`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DaemonConfig {
    /// Ask the autopilot for the streams below with MAV_CMD_SET_MESSAGE_INTERVAL (off: take what it sends).
    pub request_streams: bool,
    /// Primary IMU stream rate to request (RAW_IMU for ArduPilot, HIGHRES_IMU for PX4), Hz; 0 = do not ask.
    pub imu_hz: f64,
    /// GPS_RAW_INT rate to request, Hz; 0 = do not ask.
    pub gps_hz: f64,
    /// SCALED_PRESSURE rate to request, Hz; 0 = do not ask.
    pub baro_hz: f64,
    /// ATTITUDE rate to request, Hz; 0 = do not ask.
    pub attitude_hz: f64,
    /// SYSTEM_TIME rate to request, Hz; 0 = do not ask.
    pub system_time_hz: f64,
    /// A request without COMMAND_ACK after this long is sent again, s.
    pub ack_timeout_s: f64,
    /// Attempts per request (no ACK, or rate still short) before giving up until the next reboot.
    pub request_attempts: u32,
    /// Window over which received stream rates are measured and checked, s (wall clock).
    pub rate_check_s: f64,
    /// A stream below this fraction of its requested rate is "short": reported and asked again.
    pub rate_short_fraction: f64,
    /// No autopilot HEARTBEAT for this long means the autopilot is lost (reported, then waited for), s.
    pub autopilot_timeout_s: f64,
    /// Our HEARTBEAT rate on the wall clock, Hz (MAVLink expects 1 Hz).
    pub heartbeat_hz: f64,
    /// Also send the estimate stream to the autopilot link (e.g. for a companion-computer router).
    pub send_to_autopilot: bool,
    /// Period of the one-line status log (rates in/out, estimator state), s; 0 = never.
    pub status_interval_s: f64,
    /// The `--record` tlog is flushed at least this often, s.
    pub record_flush_s: f64,
}

impl Default for DaemonConfig {
    fn default() -> Self {
        Self {
            request_streams: true,
            imu_hz: 200.0,
            gps_hz: 10.0,
            baro_hz: 20.0,
            attitude_hz: 50.0,
            system_time_hz: 1.0,
            ack_timeout_s: 1.0,
            request_attempts: 3,
            rate_check_s: 5.0,
            rate_short_fraction: 0.8,
            autopilot_timeout_s: 3.0,
            heartbeat_hz: 1.0,
            send_to_autopilot: false,
            status_interval_s: 5.0,
            record_flush_s: 1.0,
        }
    }
}
