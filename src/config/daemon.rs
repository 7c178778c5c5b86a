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
    /// An autopilot is locked onto after this many HEARTBEATs (each within `autopilot_timeout_s`
    /// of the last) … (2: one interval observed, 1 s at ArduPilot's and PX4's 1 Hz).
    pub lock_heartbeats: u32,
    /// … and this many IMU frames from the same system and component since its first one (0.1 s
    /// of a 200 Hz stream, 2 s of ArduPilot's 10 Hz default): a forged HEARTBEAT alone never wins.
    pub lock_imu_frames: u32,
    /// A tcpin client that sends nothing for this long is closed, s.
    pub tcp_idle_timeout_s: f64,
    /// tcpin clients kept at once (a new one closes the one silent longest).
    pub tcp_max_clients: u32,
    /// Frames decoded per second per (system, component, message); the rest is shed and counted.
    /// 20000 = 100x the fastest stream the estimator uses (a 200 Hz IMU), so a
    /// recorded flight played 100x faster is still whole; 0 = no limit.
    pub max_decode_hz: f64,
    /// Streams are asked for again after an autopilot reboot at most this often, s.
    pub reboot_restream_s: f64,
    /// Vehicles (autopilot system ids, on any `--autopilot` link) estimated at once, each with its
    /// own estimator and output stream. 64: a large SITL swarm (ArduPilot's swarm examples fly
    /// tens), while forged system ids can hold at most this many estimators (~0.3 MiB each,
    /// `fleet_load` in docs/daemon.md); a newcomer takes a lost vehicle's place only, never a live one's.
    pub max_vehicles: u32,
    /// A vehicle lost (no HEARTBEAT) this long is dropped and its memory freed, s. 60: twenty
    /// `autopilot_timeout_s`; an autopilot reboot (a few s, tests/restart_in_flight.rs) or a radio
    /// fade keeps its estimator.
    pub vehicle_drop_s: f64,
    /// MAVLink 2 signing key file per link, in order: the autopilot link, then each `--gcs`
    /// ("" = unsigned). A link with a key signs what it sends and accepts only validly signed
    /// frames. 32 raw bytes or 64 hex digits; `--signing-key` sets the autopilot link's.
    pub signing_key_files: Vec<String>,
    /// Forward the autopilot's traffic to every ground-station link and theirs to the autopilot,
    /// as mavlink-router does (by target when the message has one; never back where it came
    /// from); `mavins run --route` turns it on. Off: ground stations see only mavins.
    pub route: bool,
    /// Ground-station links kept out of routing (1 = the first `--gcs`): they get mavins' own
    /// stream only, and what they send goes nowhere but to mavins.
    pub route_skip_gcs: Vec<u32>,
    /// Frames forwarded per second from one ground-station link to the autopilot (the rest is
    /// dropped and counted, so a flooding ground station cannot crowd the autopilot's link):
    /// 500 = 10x QGroundControl's fastest joystick stream (MANUAL_CONTROL at 50 Hz), far above
    /// what a ground station's commands, parameter and mission traffic need.
    pub route_gcs_max_hz: f64,
    /// A (system, component) heard on one link stays bound to it this long after its last frame;
    /// the same identity heard on another link meanwhile is a loop or an impostor and is not
    /// forwarded, s (5 missed HEARTBEATs at MAVLink's 1 Hz).
    pub route_timeout_s: f64,
    /// Accept PARAM_SET for the settings that can change live (docs/daemon.md, Parameters);
    /// `mavins run --allow-param-set` turns it on. Off: every PARAM_SET is answered with the
    /// current value.
    pub allow_param_set: bool,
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
            lock_heartbeats: 2,
            lock_imu_frames: 20,
            tcp_idle_timeout_s: 10.0,
            tcp_max_clients: 8,
            max_decode_hz: 20_000.0,
            reboot_restream_s: 10.0,
            max_vehicles: 64,
            vehicle_drop_s: 60.0,
            signing_key_files: Vec::new(),
            route: false,
            route_skip_gcs: Vec::new(),
            route_gcs_max_hz: 500.0,
            route_timeout_s: 5.0,
            allow_param_set: false,
        }
    }
}
