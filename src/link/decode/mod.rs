//! MAVLink messages → [`Sample`]s in SI units on one monotonic autopilot timeline.
//!
//! What lives where (one file per message family, each with its units table and unit tests):
//!
//! | file | messages | becomes |
//! |---|---|---|
//! | `mod.rs` (this) | HEARTBEAT; the dispatch by message | [`Decoder`], [`DecodeConfig`], [`DecodeStats`], who may send what |
//! | `imu.rs` | RAW_IMU, SCALED_IMU/2/3, HIGHRES_IMU | `Imu` (+ `Mag` from the same message) |
//! | `gnss.rs` | GPS_RAW_INT, GPS_INPUT | `Gps` |
//! | `air_data.rs` | SCALED_PRESSURE; the magnetometer fields of the IMU messages | `Baro`, `Airspeed`, `Mag` |
//! | `aiding.rs` | VISION_POSITION_ESTIMATE, ODOMETRY, OPTICAL_FLOW_RAD, DISTANCE_SENSOR, WHEEL_DISTANCE | `Vision`, `Odometry`, `Flow`, `Range`, `WheelSpeed` |
//! | `autopilot.rs` | ATTITUDE, GLOBAL_POSITION_INT (the autopilot's own estimate) | `Attitude`, `AutopilotPosition` |
//! | `truth.rs` | SIM_STATE, SIMSTATE, HIL_STATE_QUATERNION (simulators; scoring only) | `Truth` |
//! | `ctx.rs` | — | one message being decoded: timeline placement, source, output |
//! | `units.rs` | — | format-free conversions (degE7, quaternions, covariance diagonals, g) |
//! | `truncated.rs` | — | the expected value of ArduPilot's truncated int16 IMU counts |
//! | `finite.rs` | — | the NaN/∞ check every sample passes before it leaves |
//! | `vehicles.rs` | — | the autopilot system followed and the other vehicles heard |
//!
//! Adding a MAVLink message: convert it in its family's file (a function taking the message's
//! `*_DATA` and the message context `ctx::Ctx`), add one arm to `dispatch` below and one to `origin_of` (autopilot
//! component only, or any component of its system), and a unit test with the spec's units. Another
//! log format (e.g. ArduPilot DataFlash `.BIN`) is a sibling decoder beside this folder
//! (`link/dataflash/`), with its own family files for its own record units, emitting the same
//! [`Sample`]s and reusing `units`, `finite` and the [`super::timeline::Timeline`].
//!
//! Time: `time_usec` (µs since boot) or `time_boot_ms` × 1000, mapped by [`Timeline`]; a `time_usec`
//! above 10¹⁵ is Unix time (the spec allows either) and, like the un-timestamped truth messages, is
//! placed at the latest autopilot time seen (`Truth::stamped_by_receipt = true` for truth).
//!
//! Sources: the autopilot is learned from its HEARTBEAT (autopilot ≠ INVALID, type ≠ GCS /
//! ONBOARD_CONTROLLER); messages from other systems (e.g. the recording ground station, system 255)
//! are ignored, and so are the autopilot's own sensor messages until that first HEARTBEAT (unless
//! `DecodeConfig::system_id` names the system). Internal sensors must come from the autopilot's
//! component; external aiding (vision, odometry, flow, range, wheels, GPS_INPUT) from any component of
//! the same system. ODOMETRY sent by the autopilot component itself is its own EKF output and is
//! ignored unless `accept_autopilot_odometry`.
//!
//! IMU: only the primary IMU stream (`DecodeConfig::primary_imu`; by default RAW_IMU for ArduPilot,
//! HIGHRES_IMU for PX4) is emitted as `Imu`/`Mag` with instance 0, unless `emit_secondary_imus`
//! (then SCALED_IMU2/3 come as instances 1/2, the others as instance 0 with their own stream).

mod aiding;
mod air_data;
mod autopilot;
mod ctx;
pub(crate) mod finite;
mod gnss;
mod imu;
#[cfg(test)]
mod testing;
mod truncated;
mod truth;
pub(crate) mod units;
mod vehicles;
pub use vehicles::Vehicles;

use mavlink::dialects::ardupilotmega::{MavAutopilot, MavMessage, MavType, HEARTBEAT_DATA};
use mavlink::MavHeader;
use serde::{Deserialize, Serialize};

use super::timeline::Timeline;
use crate::filter::timing::Delays;
use crate::sample::{Sample, SampleData};
use ctx::{Ctx, EpochMemory};
pub use units::STANDARD_GRAVITY;

/// Which IMU message is the primary inertial stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum ImuStream {
    /// RAW_IMU for ArduPilot and unknown autopilots, HIGHRES_IMU for PX4.
    #[default]
    Auto,
    RawImu,
    ScaledImu,
    ScaledImu2,
    ScaledImu3,
    HighresImu,
}

/// Decoder settings (`[decode]` in the TOML config).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DecodeConfig {
    /// MAVLink system id of the autopilot; when unset it is learned from the first autopilot HEARTBEAT.
    /// Source: learned from the first autopilot HEARTBEAT (MAVLink's MAV_AUTOPILOT ≠ INVALID), so
    /// no setting is needed.
    pub system_id: Option<u8>,
    /// Component id of the autopilot (with `system_id`); when unset any component of that system.
    /// Source: MAVLink: any component of the autopilot's system may send its sensors.
    pub component_id: Option<u8>,
    /// The IMU message used as the inertial stream (`auto`, `raw_imu`, `scaled_imu`, `scaled_imu2`,
    /// `scaled_imu3`, `highres_imu`).
    /// Source: the message each autopilot streams by default: ArduPilot RAW_IMU, PX4 HIGHRES_IMU.
    pub primary_imu: ImuStream,
    /// Also emit the non-primary IMU messages as `Imu` samples (instances 1/2 for SCALED_IMU2/3).
    /// Source: the estimator runs on one IMU; the others are recorded only.
    pub emit_secondary_imus: bool,
    /// RAW_IMU accelerometer scale, m/s² per count (ArduPilot: 1 mG = 9.80665e-3 m/s²).
    /// Source: ArduPilot GCS_Common.cpp send_raw_imu (milli-g, GRAVITY_MSS = 9.80665).
    pub raw_imu_accel_scale: f64,
    /// RAW_IMU gyro scale, rad/s per count (ArduPilot: 1 mrad/s).
    /// Source: ArduPilot GCS_Common.cpp send_raw_imu (mrad/s).
    pub raw_imu_gyro_scale: f64,
    /// RAW_IMU magnetometer scale, gauss per count (ArduPilot: 1 mGauss).
    /// Source: ArduPilot GCS_Common.cpp send_raw_imu (milligauss).
    pub raw_imu_mag_scale: f64,
    /// HIGHRES_IMU magnetometer scale for ArduPilot senders, gauss per unit (it sends mGauss × 1000).
    /// Source: ArduPilot's HIGHRES_IMU encoding (mGauss × 1000 per gauss field unit).
    pub highres_mag_scale_ardupilot: f64,
    /// Sensor delays (`[delays]`, not part of this table): the baro age is stamped from it.
    #[serde(skip)]
    pub delays: Delays,
    /// Backward step of the IMU clock that counts as an autopilot reboot, s.
    /// Source: physical argument: an autopilot's boot clock never steps back in normal running,
    /// while timestamps of a delayed or reordered datagram move by at most tens of ms; 2 s
    /// separates the two.
    pub reboot_threshold_s: f64,
    /// 1-σ of VISION_POSITION_ESTIMATE positions per axis, m (the message's covariance is optional).
    /// Source: sensor class: motion capture is mm-level and visual-inertial odometry cm- to dm-
    /// level over a flight; 0.1 m when the message carries no covariance.
    pub vision_sigma_m: f64,
    /// 1-σ of ODOMETRY body velocity when its covariance is unknown, m/s.
    /// Source: sensor class: visual odometry velocity, EKF3's EK3_VIS_VERR_MIN 0.1 m/s.
    pub odometry_sigma_mps: f64,
    /// 1-σ of DISTANCE_SENSOR ranges when the sensor reports no variance, m.
    /// Source: sensor class: a lidar rangefinder (Benewake TF-mini/Lightware class, ±1–5 cm), used
    /// when DISTANCE_SENSOR.covariance is unknown (UINT8_MAX).
    pub range_sigma_m: f64,
    /// 1-σ of wheel speed from WHEEL_DISTANCE, m/s.
    /// Source: sensor class: wheel encoders' speed error with slip, ArduPilot's Rover EKF3 wheel
    /// odometry noise EK3_WENC_VERR 0.1 m/s.
    pub wheel_sigma_mps: f64,
    /// Decode ODOMETRY sent by the autopilot component itself (PX4 streams its own EKF2 output there).
    /// Source: PX4 streams its own EKF2 result as ODOMETRY: fusing it would make the comparison
    /// circular.
    pub accept_autopilot_odometry: bool,
    /// Emit simulator truth samples (SIM_STATE, SIMSTATE, HIL_STATE_QUATERNION) for scoring.
    /// Source: truth is used only for scoring (the estimator never reads it,
    /// tests/core_isolation.rs).
    pub emit_truth: bool,
}

impl Default for DecodeConfig {
    fn default() -> Self {
        Self {
            system_id: None,
            component_id: None,
            primary_imu: ImuStream::Auto,
            emit_secondary_imus: false,
            raw_imu_accel_scale: STANDARD_GRAVITY * 1e-3,
            raw_imu_gyro_scale: 1e-3,
            raw_imu_mag_scale: 1e-3,
            highres_mag_scale_ardupilot: 1e-6,
            delays: Delays::default(),
            reboot_threshold_s: 2.0,
            vision_sigma_m: 0.1,
            odometry_sigma_mps: 0.1,
            range_sigma_m: 0.05,
            wheel_sigma_mps: 0.1,
            accept_autopilot_odometry: false,
            emit_truth: true,
        }
    }
}

/// The autopilot firmware family, from HEARTBEAT.autopilot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AutopilotKind {
    ArduPilot,
    Px4,
    /// Another MAV_AUTOPILOT value.
    Other(u8),
}

/// The vehicle the decoder listens to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AutopilotInfo {
    pub system_id: u8,
    pub component_id: u8,
    /// `None` until its HEARTBEAT is seen (only possible with a configured system id).
    pub kind: Option<AutopilotKind>,
    /// HEARTBEAT.type (MAV_TYPE), e.g. 2 = quadrotor.
    pub vehicle_type: Option<u8>,
}

/// Counters of what the decoder emitted and dropped.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct DecodeStats {
    pub imu: u64,
    pub mag: u64,
    pub gps: u64,
    pub baro: u64,
    pub attitude: u64,
    pub autopilot_position: u64,
    pub vision: u64,
    pub flow: u64,
    pub range: u64,
    pub odometry: u64,
    pub wheel_speed: u64,
    /// Pitot differential pressures (SCALED_PRESSURE.press_diff ≠ 0).
    pub airspeed: u64,
    pub truth: u64,
    /// GPS_RAW_INT repeats of an already emitted fix (same `time_usec`).
    pub gps_duplicates: u64,
    /// Samples with a NaN or infinite field, rejected.
    pub non_finite: u64,
    /// Messages from other systems/components, ignored.
    pub foreign: u64,
    /// Sensor messages received before the autopilot's first HEARTBEAT, ignored.
    pub before_heartbeat: u64,
    /// IMU samples that repeated or went back in time, rejected.
    pub out_of_order: u64,
    /// Samples whose time went back before a reboot was confirmed, rejected.
    pub time_jumps: u64,
    /// Autopilot reboots detected (timeline epochs added).
    pub reboots: u64,
    /// Messages of a handled type that could not be used (unsupported frame, out of range, …).
    pub unusable: u64,
    /// The autopilot followed and the other vehicles' autopilots heard (not estimated).
    pub vehicles: Vehicles,
}

impl DecodeStats {
    /// One more sample of `data`'s kind (the decoder's and the log mappers' common tally).
    #[inline(always)]
    pub fn count(&mut self, data: &SampleData) {
        let c = match data {
            SampleData::Imu(_) => &mut self.imu,
            SampleData::Mag(_) => &mut self.mag,
            SampleData::Gps(_) => &mut self.gps,
            SampleData::Baro(_) => &mut self.baro,
            SampleData::Attitude(_) => &mut self.attitude,
            SampleData::AutopilotPosition(_) => &mut self.autopilot_position,
            SampleData::Vision(_) => &mut self.vision,
            SampleData::Flow(_) => &mut self.flow,
            SampleData::Range(_) => &mut self.range,
            SampleData::Odometry(_) => &mut self.odometry,
            SampleData::WheelSpeed(_) => &mut self.wheel_speed,
            SampleData::Airspeed(_) => &mut self.airspeed,
            SampleData::Truth(_) => &mut self.truth,
        };
        *c += 1;
    }
}

/// Where a message may come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Origin {
    /// The autopilot component itself.
    Autopilot,
    /// Any component of the autopilot's system (companion sensors).
    System,
}
/// Stateful decoder: one per vehicle link.
#[derive(Debug, Clone)]
pub struct Decoder {
    cfg: DecodeConfig,
    autopilot: Option<AutopilotInfo>,
    timeline: Timeline,
    stats: DecodeStats,
    /// What the family decoders remember within one autopilot boot (GPS repeats, wheel distances).
    epoch: EpochMemory,
}

impl Decoder {
    pub fn new(cfg: DecodeConfig) -> Self {
        let threshold_us = (cfg.reboot_threshold_s.max(0.0) * 1e6) as u64;
        let autopilot = cfg.system_id.map(|system_id| AutopilotInfo {
            system_id,
            component_id: cfg.component_id.unwrap_or(0),
            kind: None,
            vehicle_type: None,
        });
        let stats = DecodeStats {
            vehicles: Vehicles::following(cfg.system_id),
            ..DecodeStats::default()
        };
        Self {
            cfg,
            autopilot,
            timeline: Timeline::new(threshold_us),
            stats,
            epoch: EpochMemory::default(),
        }
    }
    /// The autopilot being listened to, once known.
    pub fn autopilot(&self) -> Option<AutopilotInfo> {
        self.autopilot
    }

    pub fn stats(&self) -> &DecodeStats {
        &self.stats
    }

    /// Latest autopilot time placed on the timeline, µs.
    pub fn latest_us(&self) -> Option<u64> {
        self.timeline.latest_us()
    }

    /// The IMU stream in use (resolving `auto` with the autopilot kind).
    pub fn primary_imu(&self) -> ImuStream {
        match self.cfg.primary_imu {
            ImuStream::Auto => match self.autopilot.and_then(|a| a.kind) {
                Some(AutopilotKind::Px4) => ImuStream::HighresImu,
                _ => ImuStream::RawImu,
            },
            other => other,
        }
    }

    /// Decode one message; returns the samples it produced (none, one, or IMU + mag).
    pub fn decode(&mut self, rx_us: u64, header: &MavHeader, msg: &MavMessage) -> Vec<Sample> {
        let mut out = Vec::new();
        self.decode_into(rx_us, header, msg, &mut out);
        out
    }

    /// Decode one message, appending its samples to `out`.
    pub fn decode_into(
        &mut self,
        rx_us: u64,
        header: &MavHeader,
        msg: &MavMessage,
        out: &mut Vec<Sample>,
    ) {
        if let MavMessage::HEARTBEAT(hb) = msg {
            self.on_heartbeat(header, hb);
            return;
        }
        let Some(origin) = origin_of(msg) else {
            return;
        };
        let Some(ap) = self.autopilot else {
            self.stats.before_heartbeat += 1;
            return;
        };
        if !self.accepts(&ap, header, origin) {
            self.stats.foreign += 1;
            return;
        }
        if ap.kind.is_none() && self.cfg.system_id.is_none() {
            self.stats.before_heartbeat += 1;
            return;
        }
        // Each sample is checked for NaN/∞ and counted as it is pushed (`Ctx::push`).
        dispatch(&mut Ctx::new(self, rx_us, header, msg, out), msg);
    }

    /// A sample with a NaN or infinite field, from `msg`: counted and dropped (logged at the
    /// 1st, 2nd, 4th, … time).
    #[cold]
    fn reject_non_finite(&mut self, data: &SampleData, msg: &MavMessage) {
        self.stats.non_finite += 1;
        if self.stats.non_finite.is_power_of_two() {
            tracing::warn!(
                "rejected {} sample with a NaN/infinite field from {} ({} so far)",
                kind_name(data),
                msg_name(msg),
                self.stats.non_finite
            );
        }
    }

    fn accepts(&self, ap: &AutopilotInfo, header: &MavHeader, origin: Origin) -> bool {
        if header.system_id != u32::from(ap.system_id) {
            return false;
        }
        let any_component = self.cfg.system_id.is_some() && self.cfg.component_id.is_none();
        origin == Origin::System || any_component || header.component_id == ap.component_id
    }

    fn on_heartbeat(&mut self, header: &MavHeader, hb: &HEARTBEAT_DATA) {
        let Ok(system_id) = u8::try_from(header.system_id) else {
            return;
        };
        let not_a_vehicle = matches!(
            hb.mavtype,
            MavType::MAV_TYPE_GCS | MavType::MAV_TYPE_ONBOARD_CONTROLLER
        ) || hb.autopilot == MavAutopilot::MAV_AUTOPILOT_INVALID;
        if not_a_vehicle {
            return;
        }
        let kind = match hb.autopilot {
            MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA => AutopilotKind::ArduPilot,
            MavAutopilot::MAV_AUTOPILOT_PX4 => AutopilotKind::Px4,
            other => AutopilotKind::Other(other as u8),
        };
        match &mut self.autopilot {
            None => {
                tracing::info!(
                    "autopilot found: system {system_id} component {} ({kind:?}, MAV_TYPE {})",
                    header.component_id,
                    hb.mavtype as u8
                );
                self.autopilot = Some(AutopilotInfo {
                    system_id,
                    component_id: header.component_id,
                    kind: Some(kind),
                    vehicle_type: Some(hb.mavtype as u8),
                });
                self.stats.vehicles.followed = Some(system_id);
            }
            Some(ap) if ap.system_id == system_id => {
                let component_ok = self
                    .cfg
                    .component_id
                    .is_none_or(|c| c == header.component_id);
                if ap.kind.is_none() && component_ok {
                    ap.component_id = header.component_id;
                    ap.kind = Some(kind);
                    ap.vehicle_type = Some(hb.mavtype as u8);
                    tracing::info!(
                        "autopilot identified: {kind:?}, MAV_TYPE {}",
                        hb.mavtype as u8
                    );
                }
            }
            Some(_) => self.stats.vehicles.heard_other(system_id),
        }
    }
}

/// Which messages the decoder handles, and from whom it takes them.
fn origin_of(msg: &MavMessage) -> Option<Origin> {
    use MavMessage as M;
    match msg {
        M::RAW_IMU(_)
        | M::SCALED_IMU(_)
        | M::SCALED_IMU2(_)
        | M::SCALED_IMU3(_)
        | M::HIGHRES_IMU(_)
        | M::GPS_RAW_INT(_)
        | M::ATTITUDE(_)
        | M::GLOBAL_POSITION_INT(_)
        | M::SCALED_PRESSURE(_)
        | M::SIM_STATE(_)
        | M::SIMSTATE(_)
        | M::HIL_STATE_QUATERNION(_) => Some(Origin::Autopilot),
        M::GPS_INPUT(_)
        | M::VISION_POSITION_ESTIMATE(_)
        | M::ODOMETRY(_)
        | M::OPTICAL_FLOW_RAD(_)
        | M::DISTANCE_SENSOR(_)
        | M::WHEEL_DISTANCE(_) => Some(Origin::System),
        _ => None,
    }
}

/// One message to its family's converter (the message must be one `origin_of` accepts).
fn dispatch(ctx: &mut Ctx, msg: &MavMessage) {
    use MavMessage as M;
    match msg {
        M::RAW_IMU(d) => imu::raw_imu(ctx, d),
        M::SCALED_IMU(d) => imu::scaled(ctx, d.into()),
        M::SCALED_IMU2(d) => imu::scaled(ctx, d.into()),
        M::SCALED_IMU3(d) => imu::scaled(ctx, d.into()),
        M::HIGHRES_IMU(d) => imu::highres_imu(ctx, d),
        M::GPS_RAW_INT(d) => gnss::gps_raw_int(ctx, d),
        M::GPS_INPUT(d) => gnss::gps_input(ctx, d),
        M::SCALED_PRESSURE(d) => air_data::scaled_pressure(ctx, d),
        M::VISION_POSITION_ESTIMATE(d) => aiding::vision_position(ctx, d),
        M::ODOMETRY(d) => aiding::odometry(ctx, d),
        M::OPTICAL_FLOW_RAD(d) => aiding::optical_flow_rad(ctx, d),
        M::DISTANCE_SENSOR(d) => aiding::distance_sensor(ctx, d),
        M::WHEEL_DISTANCE(d) => aiding::wheel_distance(ctx, d),
        M::ATTITUDE(d) => autopilot::attitude(ctx, d),
        M::GLOBAL_POSITION_INT(d) => autopilot::global_position_int(ctx, d),
        M::SIM_STATE(d) => truth::sim_state(ctx, d),
        M::SIMSTATE(d) => truth::simstate(ctx, d),
        M::HIL_STATE_QUATERNION(d) => truth::hil_state_quaternion(ctx, d),
        _ => {}
    }
}

fn msg_name(msg: &MavMessage) -> &'static str {
    use mavlink::Message;
    msg.message_name()
}

/// Short name of a sample kind (logs, counters).
pub fn kind_name(data: &SampleData) -> &'static str {
    match data {
        SampleData::Imu(_) => "imu",
        SampleData::Mag(_) => "mag",
        SampleData::Gps(_) => "gps",
        SampleData::Baro(_) => "baro",
        SampleData::Attitude(_) => "attitude",
        SampleData::AutopilotPosition(_) => "autopilot_position",
        SampleData::Vision(_) => "vision",
        SampleData::Flow(_) => "flow",
        SampleData::Range(_) => "range",
        SampleData::Odometry(_) => "odometry",
        SampleData::WheelSpeed(_) => "wheel_speed",
        SampleData::Airspeed(_) => "airspeed",
        SampleData::Truth(_) => "truth",
    }
}

#[cfg(test)]
mod tests {
    use super::testing::{ardupilot_decoder, from_autopilot, hdr, heartbeat, only};
    use super::*;
    use mavlink::dialects::ardupilotmega::{SCALED_PRESSURE_DATA, VISION_POSITION_ESTIMATE_DATA};

    fn baro(time_boot_ms: u32, press_abs: f32) -> MavMessage {
        MavMessage::SCALED_PRESSURE(SCALED_PRESSURE_DATA {
            time_boot_ms,
            press_abs,
            press_diff: 0.0,
            temperature: 2000,
            temperature_press_diff: 0,
        })
    }

    #[test]
    fn gcs_heartbeat_is_not_an_autopilot_and_its_sensors_are_ignored() {
        let mut d = Decoder::new(DecodeConfig::default());
        let gcs = heartbeat(MavAutopilot::MAV_AUTOPILOT_INVALID, MavType::MAV_TYPE_GCS);
        d.decode(0, &hdr(255, 190), &gcs);
        assert!(d.autopilot().is_none());
        assert!(d.decode(0, &hdr(1, 1), &baro(1000, 1013.25)).is_empty());
        assert_eq!(d.stats().before_heartbeat, 1);
        let hb = heartbeat(MavAutopilot::MAV_AUTOPILOT_PX4, MavType::MAV_TYPE_QUADROTOR);
        d.decode(0, &hdr(1, 1), &hb);
        let ap = d.autopilot().expect("autopilot");
        assert_eq!((ap.system_id, ap.kind), (1, Some(AutopilotKind::Px4)));
        assert_eq!(d.primary_imu(), ImuStream::HighresImu, "PX4 has no RAW_IMU");
        assert!(d.decode(0, &hdr(255, 190), &baro(1000, 1013.25)).is_empty());
        assert_eq!(d.decode(0, &hdr(1, 1), &baro(1000, 1013.25)).len(), 1);
        assert_eq!(d.stats().foreign, 1);
        assert_eq!(d.stats().baro, 1);
    }

    #[test]
    fn internal_sensors_only_from_the_autopilot_component_aiding_from_its_system() {
        let mut d = ardupilot_decoder();
        // A companion computer (component 197) of system 1: its baro is not the autopilot's...
        assert!(d.decode(0, &hdr(1, 197), &baro(1000, 1013.25)).is_empty());
        assert_eq!(d.stats().foreign, 1);
        // ...but its vision position is external aiding.
        let v = MavMessage::VISION_POSITION_ESTIMATE(VISION_POSITION_ESTIMATE_DATA {
            usec: 1_000_000,
            x: 1.0,
            y: 2.0,
            z: -3.0,
            covariance: [f32::NAN; 21],
            ..Default::default()
        });
        assert_eq!(d.decode(0, &hdr(1, 197), &v).len(), 1);
        assert_eq!(d.stats().vision, 1);
    }

    #[test]
    fn nan_fields_are_rejected_and_counted() {
        let mut d = ardupilot_decoder();
        assert!(from_autopilot(&mut d, 0, baro(10, f32::NAN)).is_empty());
        assert_eq!(d.stats().non_finite, 1);
        assert_eq!(d.stats().baro, 0);
        // The next good one passes.
        let s = from_autopilot(&mut d, 0, baro(20, 1000.0));
        assert!(matches!(only(&s), SampleData::Baro(_)));
    }

    #[test]
    fn unix_time_usec_is_placed_at_the_latest_boot_time() {
        let mut d = ardupilot_decoder();
        from_autopilot(&mut d, 0, baro(1500, 1000.0));
        let v = MavMessage::VISION_POSITION_ESTIMATE(VISION_POSITION_ESTIMATE_DATA {
            usec: 1_765_000_000_000_000, // December 2025 in Unix µs
            covariance: [f32::NAN; 21],
            ..Default::default()
        });
        let s = from_autopilot(&mut d, 0, v);
        assert_eq!(s[0].t_us, 1_500_000);
    }
}
