//! MAVLink messages → [`Sample`]s in SI units on one monotonic autopilot timeline.
//!
//! Units (MAVLink common.xml field definitions unless stated; ArduPilot/PX4 quirks from
//! tests/data's README):
//!
//! | message | fields | conversion |
//! |---|---|---|
//! | RAW_IMU (27) | accel mG, gyro mrad/s, mag mGauss (ArduPilot's scaled use of a "raw" message) | × 9.80665e-3, × 1e-3, × 1e-3 (configurable) |
//! | SCALED_IMU/2/3 (26/116/129) | accel mG, gyro mrad/s, mag mGauss, `time_boot_ms` | same, fixed by the spec |
//! | HIGHRES_IMU (105) | accel m/s², gyro rad/s, mag gauss (PX4); ArduPilot fills mag with mGauss × 1000 | mag × 1 (PX4) / × 1e-6 (ArduPilot) |
//! | GPS_RAW_INT (24) | lat/lon degE7, alt mm MSL, vel cm/s, cog cdeg (UINT16_MAX = unknown) | → rad, m, m/s, rad |
//! | GPS_INPUT (232) | lat/lon degE7, alt m MSL, vn/ve/vd m/s, accuracies m and m/s | → rad, NED velocity |
//! | ATTITUDE (30) | roll/pitch/yaw rad (3-2-1), rates rad/s | → quaternion body → NED |
//! | GLOBAL_POSITION_INT (33) | lat/lon degE7, alt mm MSL, vx/vy/vz cm/s NED | → rad, m, m/s |
//! | SCALED_PRESSURE (29) | press_abs hPa, temperature cdegC | × 100 → Pa, × 0.01 → °C |
//! | VISION_POSITION_ESTIMATE (102) | x/y/z m local NED | as is, σ from config |
//! | ODOMETRY (331) | velocity m/s in `child_frame_id` | → body FRD |
//! | OPTICAL_FLOW_RAD (106) | integrated rad over `integration_time_us`, distance m (< 0 unknown) | as is |
//! | DISTANCE_SENSOR (132) | current_distance cm, covariance cm² (255 unknown), downward (PITCH_270) only | → m |
//! | WHEEL_DISTANCE (9000) | cumulative distance m per wheel | differenced → m/s |
//! | SIM_STATE (108) | quaternion, lat/lon (ArduPilot writes degE7 into the float deg fields), alt m MSL, vn/ve/vd m/s | truth |
//! | SIMSTATE (164) | roll/pitch/yaw rad, lat/lng degE7, no altitude or velocity (NaN) | truth |
//! | HIL_STATE_QUATERNION (115) | quaternion, lat/lon degE7, alt mm MSL, vx/vy/vz cm/s | truth |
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

use std::collections::HashMap;

use mavlink::dialects::ardupilotmega::{
    GpsInputIgnoreFlags, MavAutopilot, MavFrame, MavMessage, MavSensorOrientation, MavType,
    HEARTBEAT_DATA,
};
use mavlink::MavHeader;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::covariance::upper_index;
use super::timeline::{Placed, StreamKey, Timeline};
use crate::filter::timing::Delays;
use crate::ins::rotation;
use crate::sample::{
    Attitude, AutopilotPosition, Baro, Gps, GpsVelocity, Imu, Mag, Odometry, OpticalFlow, Range,
    Sample, SampleData, Source, Truth, VisionPosition, WheelSpeed,
};

/// SCALED_IMU, SCALED_IMU2 and SCALED_IMU3 share one field layout: convert any of them.
macro_rules! scaled_imu {
    ($d:expr) => {
        scaled_imu(
            [$d.xacc, $d.yacc, $d.zacc],
            [$d.xgyro, $d.ygyro, $d.zgyro],
            [$d.xmag, $d.ymag, $d.zmag],
            $d.temperature,
        )
    };
}

/// Standard gravity, m/s² per g (CGPM 1901; the MAVLink "mG" unit).
pub const STANDARD_GRAVITY: f64 = 9.80665;
/// A `time_usec` above this is Unix time, not time since boot (2001-09-09 in Unix µs).
const UNIX_TIME_US: u64 = 1_000_000_000_000_000;
/// MAVLink "unknown" for u16 fields such as GPS_RAW_INT `vel`/`cog`.
const U16_UNKNOWN: u16 = u16::MAX;
/// HIGHRES_IMU `fields_updated` bits of the magnetometer (XMAG | YMAG | ZMAG).
const HIGHRES_MAG_BITS: u16 = 0x1C0;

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
    pub system_id: Option<u8>,
    /// Component id of the autopilot (with `system_id`); when unset any component of that system.
    pub component_id: Option<u8>,
    /// The IMU message used as the inertial stream (`auto`, `raw_imu`, `scaled_imu`, `scaled_imu2`,
    /// `scaled_imu3`, `highres_imu`).
    pub primary_imu: ImuStream,
    /// Also emit the non-primary IMU messages as `Imu` samples (instances 1/2 for SCALED_IMU2/3).
    pub emit_secondary_imus: bool,
    /// RAW_IMU accelerometer scale, m/s² per count (ArduPilot: 1 mG = 9.80665e-3 m/s²).
    pub raw_imu_accel_scale: f64,
    /// RAW_IMU gyro scale, rad/s per count (ArduPilot: 1 mrad/s).
    pub raw_imu_gyro_scale: f64,
    /// RAW_IMU magnetometer scale, gauss per count (ArduPilot: 1 mGauss).
    pub raw_imu_mag_scale: f64,
    /// HIGHRES_IMU magnetometer scale for ArduPilot senders, gauss per unit (it sends mGauss × 1000).
    pub highres_mag_scale_ardupilot: f64,
    /// Sensor delays (`[delays]`, not part of this table): the baro age is stamped from it.
    #[serde(skip)]
    pub delays: Delays,
    /// Backward step of the IMU clock that counts as an autopilot reboot, s.
    pub reboot_threshold_s: f64,
    /// 1-σ of VISION_POSITION_ESTIMATE positions per axis, m (the message's covariance is optional).
    pub vision_sigma_m: f64,
    /// 1-σ of ODOMETRY body velocity when its covariance is unknown, m/s.
    pub odometry_sigma_mps: f64,
    /// 1-σ of DISTANCE_SENSOR ranges when the sensor reports no variance, m.
    pub range_sigma_m: f64,
    /// 1-σ of wheel speed from WHEEL_DISTANCE, m/s.
    pub wheel_sigma_mps: f64,
    /// Decode ODOMETRY sent by the autopilot component itself (PX4 streams its own EKF2 output there).
    pub accept_autopilot_odometry: bool,
    /// Emit simulator truth samples (SIM_STATE, SIMSTATE, HIL_STATE_QUATERNION) for scoring.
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
    last_gps_fix_us: HashMap<u8, u64>,
    last_wheels: Option<(u64, [f64; 16])>,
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
        Self {
            cfg,
            autopilot,
            timeline: Timeline::new(threshold_us),
            stats: DecodeStats::default(),
            last_gps_fix_us: HashMap::new(),
            last_wheels: None,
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
        let start = out.len();
        let mut ctx = Ctx {
            dec: self,
            rx_us,
            system: header.system_id as u8,
            component: header.component_id,
            out,
        };
        ctx.message(msg);
        // Keep the finite samples in place (a rejection is rare: remove it where it is).
        let mut i = start;
        while i < out.len() {
            if sample_is_finite(&out[i].data) {
                self.count(&out[i].data);
                i += 1;
                continue;
            }
            let s = out.remove(i);
            self.stats.non_finite += 1;
            if self.stats.non_finite.is_power_of_two() {
                tracing::warn!(
                    "rejected {} sample with a NaN/infinite field from {} ({} so far)",
                    kind_name(&s.data),
                    msg_name(msg),
                    self.stats.non_finite
                );
            }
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
            Some(_) => {}
        }
    }

    fn count(&mut self, data: &SampleData) {
        let s = &mut self.stats;
        let c = match data {
            SampleData::Imu(_) => &mut s.imu,
            SampleData::Mag(_) => &mut s.mag,
            SampleData::Gps(_) => &mut s.gps,
            SampleData::Baro(_) => &mut s.baro,
            SampleData::Attitude(_) => &mut s.attitude,
            SampleData::AutopilotPosition(_) => &mut s.autopilot_position,
            SampleData::Vision(_) => &mut s.vision,
            SampleData::Flow(_) => &mut s.flow,
            SampleData::Range(_) => &mut s.range,
            SampleData::Odometry(_) => &mut s.odometry,
            SampleData::WheelSpeed(_) => &mut s.wheel_speed,
            SampleData::Truth(_) => &mut s.truth,
        };
        *c += 1;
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
        SampleData::Truth(_) => "truth",
    }
}

fn finite3(v: &Vector3<f64>) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn finite_q(q: &UnitQuaternion<f64>) -> bool {
    q.coords.iter().all(|x| x.is_finite())
}

/// Every field the estimator reads is finite (truth may carry NaN altitude/velocity when unknown).
fn sample_is_finite(data: &SampleData) -> bool {
    let opt = |x: Option<f64>| x.is_none_or(f64::is_finite);
    match data {
        SampleData::Imu(i) => {
            finite3(&i.gyro_rps) && finite3(&i.accel_mps2) && opt(i.temperature_c)
        }
        SampleData::Mag(m) => finite3(&m.field_gauss),
        SampleData::Gps(g) => {
            let vel_ok = match g.velocity {
                GpsVelocity::Ned(v) => finite3(&v),
                GpsVelocity::SpeedCourse {
                    speed_mps,
                    course_rad,
                } => speed_mps.is_finite() && course_rad.is_finite(),
                GpsVelocity::None => true,
            };
            g.lat_rad.is_finite()
                && g.lon_rad.is_finite()
                && g.alt_msl_m.is_finite()
                && vel_ok
                && opt(g.h_acc_m)
                && opt(g.v_acc_m)
                && opt(g.vel_acc_mps)
        }
        SampleData::Baro(b) => b.pressure_pa.is_finite() && opt(b.temperature_c),
        SampleData::Attitude(a) => finite_q(&a.q_nb) && finite3(&a.rates_rps),
        SampleData::AutopilotPosition(p) => {
            p.lat_rad.is_finite()
                && p.lon_rad.is_finite()
                && p.alt_msl_m.is_finite()
                && finite3(&p.vel_ned_mps)
        }
        SampleData::Vision(v) => finite3(&v.pos_ned_m) && finite3(&v.sigma_m),
        SampleData::Flow(f) => {
            f.integration_s.is_finite()
                && f.flow_rad.iter().chain(&f.gyro_rad).all(|x| x.is_finite())
                && opt(f.distance_m)
        }
        SampleData::Range(r) => r.range_m.is_finite() && r.sigma_m.is_finite(),
        SampleData::Odometry(o) => finite3(&o.vel_body_mps) && o.sigma_mps.is_finite(),
        SampleData::WheelSpeed(w) => w.speed_mps.is_finite() && w.sigma_mps.is_finite(),
        SampleData::Truth(t) => t.lat_rad.is_finite() && t.lon_rad.is_finite() && finite_q(&t.q_nb),
    }
}

/// degE7 → rad.
fn deg_e7_to_rad(v: i32) -> f64 {
    (f64::from(v) * 1e-7).to_radians()
}

/// MAVLink quaternion [w, x, y, z] → unit quaternion; NaN when its norm is not usable.
fn quat_wxyz(q: [f32; 4]) -> UnitQuaternion<f64> {
    let q = Quaternion::new(
        f64::from(q[0]),
        f64::from(q[1]),
        f64::from(q[2]),
        f64::from(q[3]),
    );
    if (q.norm() - 1.0).abs() < 0.1 {
        UnitQuaternion::from_quaternion(q)
    } else {
        UnitQuaternion::new_unchecked(Quaternion::new(f64::NAN, 0.0, 0.0, 0.0))
    }
}

/// ATTITUDE / SIMSTATE Euler 3-2-1 angles (f32 rad) → body → NED quaternion.
fn quat_from_euler(roll: f32, pitch: f32, yaw: f32) -> UnitQuaternion<f64> {
    rotation::quat_from_euler(f64::from(roll), f64::from(pitch), f64::from(yaw))
}

fn v3(x: impl Into<f64>, y: impl Into<f64>, z: impl Into<f64>) -> Vector3<f64> {
    Vector3::new(x.into(), y.into(), z.into())
}

/// One message being decoded: borrows the decoder and the output.
struct Ctx<'a> {
    dec: &'a mut Decoder,
    rx_us: u64,
    system: u8,
    component: u8,
    out: &'a mut Vec<Sample>,
}

impl Ctx<'_> {
    fn kind(&self) -> Option<AutopilotKind> {
        self.dec.autopilot.and_then(|a| a.kind)
    }

    fn source(&self, instance: u8) -> Source {
        Source {
            system: self.system,
            component: self.component,
            instance,
        }
    }

    fn push(&mut self, t_us: u64, instance: u8, data: SampleData) {
        let s = Sample::new(t_us, self.rx_us, self.source(instance), data);
        self.out.push(s);
    }

    /// Place a boot-time stamp of a non-IMU stream; `None` (counted) when it cannot be placed.
    fn place(&mut self, key: StreamKey, raw_us: u64) -> Option<u64> {
        if raw_us >= UNIX_TIME_US {
            return Some(self.dec.timeline.latest_us().unwrap_or(0));
        }
        let placed = self.dec.timeline.place(key, raw_us);
        self.settle(placed)
    }

    /// Place an IMU stamp: the primary stream defines reboots; secondaries are ordinary streams.
    fn place_imu(&mut self, stream: ImuStream, key: StreamKey, raw_us: u64) -> Option<u64> {
        if stream != self.dec.primary_imu() {
            return self.place(key, raw_us);
        }
        let placed = self.dec.timeline.place_imu(raw_us, self.rx_us);
        self.settle(placed)
    }

    /// Count what the timeline said; after a reboot the per-epoch memory (GPS repeats, wheel
    /// distances) starts again.
    fn settle(&mut self, placed: Placed) -> Option<u64> {
        let stats = &mut self.dec.stats;
        match placed {
            Placed::At(t) => Some(t),
            Placed::AfterReboot(t) => {
                stats.reboots += 1;
                self.dec.last_gps_fix_us.clear();
                self.dec.last_wheels = None;
                Some(t)
            }
            Placed::OutOfOrder => {
                stats.out_of_order += 1;
                None
            }
            Placed::Jumped => {
                stats.time_jumps += 1;
                None
            }
        }
    }

    fn unusable(&mut self) {
        self.dec.stats.unusable += 1;
    }

    fn message(&mut self, msg: &MavMessage) {
        use MavMessage as M;
        match msg {
            M::RAW_IMU(d) => {
                let c = &self.dec.cfg;
                let (a, g, m) = (
                    c.raw_imu_accel_scale,
                    c.raw_imu_gyro_scale,
                    c.raw_imu_mag_scale,
                );
                let imu = Imu {
                    accel_mps2: v3(d.xacc, d.yacc, d.zacc) * a,
                    gyro_rps: v3(d.xgyro, d.ygyro, d.zgyro) * g,
                    temperature_c: temperature_cdeg(d.temperature),
                };
                let mag = [d.xmag, d.ymag, d.zmag];
                self.imu(
                    ImuStream::RawImu,
                    27,
                    d.id,
                    d.time_usec,
                    imu,
                    mag_counts(mag, m),
                );
            }
            M::SCALED_IMU(d) => {
                self.scaled(ImuStream::ScaledImu, 26, 0, d.time_boot_ms, scaled_imu!(d))
            }
            M::SCALED_IMU2(d) => self.scaled(
                ImuStream::ScaledImu2,
                116,
                1,
                d.time_boot_ms,
                scaled_imu!(d),
            ),
            M::SCALED_IMU3(d) => self.scaled(
                ImuStream::ScaledImu3,
                129,
                2,
                d.time_boot_ms,
                scaled_imu!(d),
            ),
            M::HIGHRES_IMU(d) => {
                let imu = Imu {
                    accel_mps2: v3(d.xacc, d.yacc, d.zacc),
                    gyro_rps: v3(d.xgyro, d.ygyro, d.zgyro),
                    temperature_c: Some(f64::from(d.temperature)),
                };
                // PX4: gauss, mag bits set only when a new mag sample went in; ArduPilot: mGauss × 1000
                // with every bit always set (tests/data README).
                let scale = match self.kind() {
                    Some(AutopilotKind::ArduPilot) => self.dec.cfg.highres_mag_scale_ardupilot,
                    _ => 1.0,
                };
                let updated = d.fields_updated.bits() & HIGHRES_MAG_BITS != 0;
                let mag = updated.then(|| Mag {
                    field_gauss: v3(d.xmag, d.ymag, d.zmag) * scale,
                });
                self.imu(ImuStream::HighresImu, 105, d.id, d.time_usec, imu, mag);
            }
            M::GPS_RAW_INT(d) => self.gps_raw_int(d),
            M::GPS_INPUT(d) => self.gps_input(d),
            M::ATTITUDE(d) => {
                let Some(t) = self.place((30, 0), u64::from(d.time_boot_ms) * 1000) else {
                    return;
                };
                let att = Attitude {
                    q_nb: quat_from_euler(d.roll, d.pitch, d.yaw),
                    rates_rps: v3(d.rollspeed, d.pitchspeed, d.yawspeed),
                };
                self.push(t, 0, SampleData::Attitude(att));
            }
            M::GLOBAL_POSITION_INT(d) => {
                let Some(t) = self.place((33, 0), u64::from(d.time_boot_ms) * 1000) else {
                    return;
                };
                let p = AutopilotPosition {
                    lat_rad: deg_e7_to_rad(d.lat),
                    lon_rad: deg_e7_to_rad(d.lon),
                    alt_msl_m: f64::from(d.alt) * 1e-3,
                    vel_ned_mps: v3(d.vx, d.vy, d.vz) * 0.01,
                };
                self.push(t, 0, SampleData::AutopilotPosition(p));
            }
            M::SCALED_PRESSURE(d) => {
                let Some(t) = self.place((29, 0), u64::from(d.time_boot_ms) * 1000) else {
                    return;
                };
                let delays = &self.dec.cfg.delays;
                let delay_ms = match self.kind() {
                    Some(AutopilotKind::ArduPilot) => delays.baro_ardupilot_ms,
                    Some(AutopilotKind::Px4) => delays.baro_px4_ms,
                    _ => delays.baro_other_ms,
                };
                let b = Baro {
                    pressure_pa: f64::from(d.press_abs) * 100.0,
                    temperature_c: Some(f64::from(d.temperature) * 0.01),
                    age_us: Delays::us(delay_ms),
                };
                self.push(t, 0, SampleData::Baro(b));
            }
            M::VISION_POSITION_ESTIMATE(d) => {
                let Some(t) = self.place((102, self.component), d.usec) else {
                    return;
                };
                // covariance: row-major upper triangle of the 6×6 pose matrix (x, y, z, roll, pitch, yaw),
                // NaN first element = unknown (VISION_POSITION_ESTIMATE.covariance, an extension).
                let sigma_m = diagonal_sigma(&d.covariance, 6)
                    .unwrap_or(Vector3::repeat(self.dec.cfg.vision_sigma_m));
                let v = VisionPosition {
                    pos_ned_m: v3(d.x, d.y, d.z),
                    sigma_m,
                };
                self.push(t, 0, SampleData::Vision(v));
            }
            M::ODOMETRY(d) => self.odometry(d),
            M::OPTICAL_FLOW_RAD(d) => {
                if d.integration_time_us == 0 {
                    return self.unusable();
                }
                let Some(t) = self.place((106, d.sensor_id), d.time_usec) else {
                    return;
                };
                let f = OpticalFlow {
                    integration_s: f64::from(d.integration_time_us) * 1e-6,
                    flow_rad: [f64::from(d.integrated_x), f64::from(d.integrated_y)],
                    gyro_rad: [f64::from(d.integrated_xgyro), f64::from(d.integrated_ygyro)],
                    // "Negative value: unknown distance" (OPTICAL_FLOW_RAD.distance).
                    distance_m: (d.distance >= 0.0).then_some(f64::from(d.distance)),
                    quality: d.quality,
                };
                self.push(t, d.sensor_id, SampleData::Flow(f));
            }
            M::DISTANCE_SENSOR(d) => {
                let downward = d.orientation == MavSensorOrientation::MAV_SENSOR_ROTATION_PITCH_270;
                let in_range = (d.min_distance..=d.max_distance).contains(&d.current_distance);
                if !downward || !in_range {
                    return self.unusable();
                }
                let Some(t) = self.place((132, d.id), u64::from(d.time_boot_ms) * 1000) else {
                    return;
                };
                // covariance: variance in cm², UINT8_MAX unknown (DISTANCE_SENSOR.covariance).
                let sigma_m = match d.covariance {
                    0 | u8::MAX => self.dec.cfg.range_sigma_m,
                    var_cm2 => f64::from(var_cm2).sqrt() * 0.01,
                };
                let r = Range {
                    range_m: f64::from(d.current_distance) * 0.01,
                    sigma_m,
                    anchor_ned_m: None,
                };
                self.push(t, d.id, SampleData::Range(r));
            }
            M::WHEEL_DISTANCE(d) => self.wheel_distance(d),
            M::SIM_STATE(d) => {
                // ArduPilot writes degE7 into the float `lat`/`lon` (declared deg, and f32 loses ~0.3 m):
                // use the int32 degE7 extensions `lat_int`/`lon_int`, else the floats told apart by range.
                let deg = |v: f32| {
                    let v = f64::from(v);
                    if v.abs() > 360.0 {
                        v * 1e-7
                    } else {
                        v
                    }
                };
                let (lat_rad, lon_rad) = if (d.lat_int, d.lon_int) != (0, 0) {
                    (deg_e7_to_rad(d.lat_int), deg_e7_to_rad(d.lon_int))
                } else {
                    (deg(d.lat).to_radians(), deg(d.lon).to_radians())
                };
                let t = Truth {
                    lat_rad,
                    lon_rad,
                    alt_msl_m: f64::from(d.alt),
                    vel_ned_mps: v3(d.vn, d.ve, d.vd),
                    q_nb: quat_wxyz([d.q1, d.q2, d.q3, d.q4]),
                    rates_rps: v3(d.xgyro, d.ygyro, d.zgyro),
                    stamped_by_receipt: true,
                };
                self.truth(None, t);
            }
            M::SIMSTATE(d) => {
                let t = Truth {
                    lat_rad: deg_e7_to_rad(d.lat),
                    lon_rad: deg_e7_to_rad(d.lng),
                    alt_msl_m: f64::NAN,
                    vel_ned_mps: Vector3::repeat(f64::NAN),
                    q_nb: quat_from_euler(d.roll, d.pitch, d.yaw),
                    rates_rps: v3(d.xgyro, d.ygyro, d.zgyro),
                    stamped_by_receipt: true,
                };
                self.truth(None, t);
            }
            M::HIL_STATE_QUATERNION(d) => {
                let t = Truth {
                    lat_rad: deg_e7_to_rad(d.lat),
                    lon_rad: deg_e7_to_rad(d.lon),
                    alt_msl_m: f64::from(d.alt) * 1e-3,
                    vel_ned_mps: v3(d.vx, d.vy, d.vz) * 0.01,
                    q_nb: quat_wxyz(d.attitude_quaternion),
                    rates_rps: v3(d.rollspeed, d.pitchspeed, d.yawspeed),
                    stamped_by_receipt: true,
                };
                // PX4 SIH leaves time_usec at 0; a sender that fills it gives boot time.
                let stamp = (d.time_usec > 0 && d.time_usec < UNIX_TIME_US).then_some(d.time_usec);
                self.truth(stamp, t);
            }
            _ => {}
        }
    }

    fn imu(
        &mut self,
        stream: ImuStream,
        msg_id: u32,
        instance: u8,
        raw_us: u64,
        imu: Imu,
        mag: Option<Mag>,
    ) {
        let primary = stream == self.dec.primary_imu();
        if !primary && !self.dec.cfg.emit_secondary_imus {
            return;
        }
        let Some(t) = self.place_imu(stream, (msg_id, instance), raw_us) else {
            return;
        };
        let instance = if primary { 0 } else { instance };
        self.push(t, instance, SampleData::Imu(imu));
        if let Some(m) = mag {
            self.push(t, instance, SampleData::Mag(m));
        }
    }

    /// A SCALED_IMU* sample (`time_boot_ms` stamp).
    fn scaled(
        &mut self,
        stream: ImuStream,
        msg_id: u32,
        instance: u8,
        time_boot_ms: u32,
        m: (Imu, Option<Mag>),
    ) {
        self.imu(
            stream,
            msg_id,
            instance,
            u64::from(time_boot_ms) * 1000,
            m.0,
            m.1,
        );
    }

    fn truth(&mut self, stamp_us: Option<u64>, mut truth: Truth) {
        if !self.dec.cfg.emit_truth {
            return;
        }
        let t = match stamp_us {
            Some(raw) => {
                truth.stamped_by_receipt = false;
                match self.place((115, 0), raw) {
                    Some(t) => t,
                    None => return,
                }
            }
            None => self.dec.timeline.latest_us().unwrap_or(0),
        };
        self.push(t, 0, SampleData::Truth(truth));
    }

    fn gps_raw_int(&mut self, d: &mavlink::dialects::ardupilotmega::GPS_RAW_INT_DATA) {
        let instance = 0;
        if self.dec.last_gps_fix_us.get(&instance) == Some(&d.time_usec) {
            self.dec.stats.gps_duplicates += 1;
            return;
        }
        let Some(t) = self.place((24, instance), d.time_usec) else {
            return;
        };
        self.dec.last_gps_fix_us.insert(instance, d.time_usec);
        // vel cm/s and cog cdeg, UINT16_MAX = unknown (GPS_RAW_INT field definitions).
        let velocity = if d.vel == U16_UNKNOWN || d.cog == U16_UNKNOWN {
            GpsVelocity::None
        } else {
            GpsVelocity::SpeedCourse {
                speed_mps: f64::from(d.vel) * 0.01,
                course_rad: (f64::from(d.cog) * 0.01).to_radians(),
            }
        };
        let g = Gps {
            fix_type: d.fix_type as u8,
            lat_rad: deg_e7_to_rad(d.lat),
            lon_rad: deg_e7_to_rad(d.lon),
            alt_msl_m: f64::from(d.alt) * 1e-3,
            velocity,
            // h_acc/v_acc mm, vel_acc mm/s; 0 = not reported (GPS_RAW_INT extensions).
            h_acc_m: (d.h_acc > 0).then(|| f64::from(d.h_acc) * 1e-3),
            v_acc_m: (d.v_acc > 0).then(|| f64::from(d.v_acc) * 1e-3),
            vel_acc_mps: (d.vel_acc > 0).then(|| f64::from(d.vel_acc) * 1e-3),
            satellites: (d.satellites_visible != u8::MAX).then_some(d.satellites_visible),
        };
        self.push(t, instance, SampleData::Gps(g));
    }

    fn gps_input(&mut self, d: &mavlink::dialects::ardupilotmega::GPS_INPUT_DATA) {
        let ignore = d.ignore_flags;
        if ignore.contains(GpsInputIgnoreFlags::GPS_INPUT_IGNORE_FLAG_ALT) {
            return self.unusable();
        }
        let Some(t) = self.place((232, d.gps_id), d.time_usec) else {
            return;
        };
        let velocity = if ignore.contains(GpsInputIgnoreFlags::GPS_INPUT_IGNORE_FLAG_VEL_HORIZ) {
            GpsVelocity::None
        } else if ignore.contains(GpsInputIgnoreFlags::GPS_INPUT_IGNORE_FLAG_VEL_VERT) {
            GpsVelocity::SpeedCourse {
                speed_mps: f64::from(d.vn).hypot(f64::from(d.ve)),
                course_rad: f64::from(d.ve)
                    .atan2(f64::from(d.vn))
                    .rem_euclid(std::f64::consts::TAU),
            }
        } else {
            GpsVelocity::Ned(v3(d.vn, d.ve, d.vd))
        };
        let acc = |flag: GpsInputIgnoreFlags, v: f32| {
            (!ignore.contains(flag) && v > 0.0).then_some(f64::from(v))
        };
        let g = Gps {
            fix_type: d.fix_type as u8,
            lat_rad: deg_e7_to_rad(d.lat),
            lon_rad: deg_e7_to_rad(d.lon),
            alt_msl_m: f64::from(d.alt),
            velocity,
            h_acc_m: acc(
                GpsInputIgnoreFlags::GPS_INPUT_IGNORE_FLAG_HORIZONTAL_ACCURACY,
                d.horiz_accuracy,
            ),
            v_acc_m: acc(
                GpsInputIgnoreFlags::GPS_INPUT_IGNORE_FLAG_VERTICAL_ACCURACY,
                d.vert_accuracy,
            ),
            vel_acc_mps: acc(
                GpsInputIgnoreFlags::GPS_INPUT_IGNORE_FLAG_SPEED_ACCURACY,
                d.speed_accuracy,
            ),
            satellites: (d.satellites_visible != u8::MAX).then_some(d.satellites_visible),
        };
        self.push(t, d.gps_id, SampleData::Gps(g));
    }

    fn odometry(&mut self, d: &mavlink::dialects::ardupilotmega::ODOMETRY_DATA) {
        let from_autopilot = self
            .dec
            .autopilot
            .is_some_and(|a| a.component_id == self.component);
        if from_autopilot && !self.dec.cfg.accept_autopilot_odometry {
            return;
        }
        let v = v3(d.vx, d.vy, d.vz);
        // Velocity is expressed in child_frame_id (ODOMETRY.vx); BODY_NED means body axes for velocities.
        let vel_body = match d.child_frame_id {
            MavFrame::MAV_FRAME_BODY_FRD => v,
            #[allow(deprecated)]
            MavFrame::MAV_FRAME_BODY_NED => v,
            MavFrame::MAV_FRAME_LOCAL_NED | MavFrame::MAV_FRAME_LOCAL_FRD => {
                // q rotates body → frame_id (ODOMETRY.q); v_body = q⁻¹ v.
                quat_wxyz(d.q).inverse_transform_vector(&v)
            }
            _ => return self.unusable(),
        };
        // velocity_covariance: row-major upper triangle of the 6×6 (vx, vy, vz, rates) matrix,
        // NaN first element = unknown (ODOMETRY.velocity_covariance).
        let sigma_mps = diagonal_sigma(&d.velocity_covariance, 6)
            .map_or(self.dec.cfg.odometry_sigma_mps, |s| {
                (s.norm_squared() / 3.0).sqrt()
            });
        let Some(t) = self.place((331, self.component), d.time_usec) else {
            return;
        };
        let o = Odometry {
            vel_body_mps: vel_body,
            sigma_mps,
        };
        self.push(t, 0, SampleData::Odometry(o));
    }

    fn wheel_distance(&mut self, d: &mavlink::dialects::ardupilotmega::WHEEL_DISTANCE_DATA) {
        let n = usize::from(d.count).min(16);
        if n == 0 {
            return self.unusable();
        }
        let Some(t) = self.place((9000, self.component), d.time_usec) else {
            return;
        };
        let prev = self.dec.last_wheels.replace((t, d.distance));
        let Some((t0, d0)) = prev else {
            return;
        };
        if t <= t0 {
            return self.unusable();
        }
        let dt_s = (t - t0) as f64 * 1e-6;
        // Forward speed = mean over wheels of Δdistance / Δt (WHEEL_DISTANCE.distance, m, cumulative).
        let speed = (0..n).map(|i| d.distance[i] - d0[i]).sum::<f64>() / n as f64 / dt_s;
        let w = WheelSpeed {
            speed_mps: speed,
            sigma_mps: self.dec.cfg.wheel_sigma_mps,
        };
        self.push(t, 0, SampleData::WheelSpeed(w));
    }
}

/// RAW_IMU mag counts → gauss; `None` when all three are zero (ArduPilot: no compass yet).
fn mag_counts(m: [i16; 3], scale: f64) -> Option<Mag> {
    (m != [0, 0, 0]).then(|| Mag {
        field_gauss: v3(m[0], m[1], m[2]) * scale,
    })
}

/// IMU temperature in cdegC → °C; 0 means "not provided" (RAW_IMU/SCALED_IMU.temperature: a sensor
/// at exactly 0 °C sends 1).
fn temperature_cdeg(t: i16) -> Option<f64> {
    (t != 0).then(|| f64::from(t) * 0.01)
}

/// 1-σ of the first three states from a row-major upper-triangle covariance, `None` when unknown
/// (NaN first element) or not positive.
fn diagonal_sigma(packed: &[f32], n: usize) -> Option<Vector3<f64>> {
    let var = Vector3::from_fn(|i, _| f64::from(packed[upper_index(n, i, i)]));
    var.iter()
        .all(|v| v.is_finite() && *v > 0.0)
        .then(|| var.map(f64::sqrt))
}

/// SCALED_IMU* (mG, mrad/s, mGauss, cdegC per the spec) → SI.
fn scaled_imu(acc: [i16; 3], gyro: [i16; 3], mag: [i16; 3], temp: i16) -> (Imu, Option<Mag>) {
    let imu = Imu {
        accel_mps2: v3(acc[0], acc[1], acc[2]) * (STANDARD_GRAVITY * 1e-3),
        gyro_rps: v3(gyro[0], gyro[1], gyro[2]) * 1e-3,
        temperature_c: temperature_cdeg(temp),
    };
    (imu, mag_counts(mag, 1e-3))
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::{
        MavModeFlag, MavState, GPS_RAW_INT_DATA, RAW_IMU_DATA, SCALED_PRESSURE_DATA,
    };

    fn hdr(system_id: u32, component_id: u8) -> MavHeader {
        MavHeader {
            system_id,
            component_id,
            sequence: 0,
        }
    }

    fn heartbeat(autopilot: MavAutopilot, mavtype: MavType) -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype,
            autopilot,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_STANDBY,
            mavlink_version: 3,
        })
    }

    fn ardupilot_decoder() -> Decoder {
        let mut d = Decoder::new(DecodeConfig::default());
        let hb = heartbeat(
            MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            MavType::MAV_TYPE_QUADROTOR,
        );
        assert!(d.decode(0, &hdr(1, 1), &hb).is_empty());
        d
    }

    #[test]
    fn gcs_heartbeat_is_not_an_autopilot_and_its_sensors_are_ignored() {
        let mut d = Decoder::new(DecodeConfig::default());
        let gcs = heartbeat(MavAutopilot::MAV_AUTOPILOT_INVALID, MavType::MAV_TYPE_GCS);
        d.decode(0, &hdr(255, 190), &gcs);
        assert!(d.autopilot().is_none());
        let hb = heartbeat(MavAutopilot::MAV_AUTOPILOT_PX4, MavType::MAV_TYPE_QUADROTOR);
        d.decode(0, &hdr(1, 1), &hb);
        let ap = d.autopilot().expect("autopilot");
        assert_eq!((ap.system_id, ap.kind), (1, Some(AutopilotKind::Px4)));
        let baro = MavMessage::SCALED_PRESSURE(SCALED_PRESSURE_DATA {
            time_boot_ms: 1000,
            press_abs: 1013.25,
            press_diff: 0.0,
            temperature: 2000,
            temperature_press_diff: 0,
        });
        assert!(d.decode(0, &hdr(255, 190), &baro).is_empty());
        let s = d.decode(0, &hdr(1, 1), &baro);
        assert_eq!(s.len(), 1);
        let SampleData::Baro(b) = s[0].data else {
            panic!("not baro")
        };
        assert!((b.pressure_pa - 101_325.0).abs() < 0.01);
        assert_eq!(b.temperature_c, Some(20.0));
        assert_eq!(b.age_us, 0, "PX4 does not filter its baro");
        assert_eq!(d.stats().foreign, 1);
        // ArduPilot's SCALED_PRESSURE is its filtered baro: 60 ms old by default.
        let mut ap = ardupilot_decoder();
        let s = ap.decode(0, &hdr(1, 1), &baro);
        let SampleData::Baro(b) = s[0].data else {
            panic!("not baro")
        };
        assert_eq!(b.age_us, 60_000);
    }

    #[test]
    fn raw_imu_units_and_missing_mag() {
        let mut d = ardupilot_decoder();
        let m = MavMessage::RAW_IMU(RAW_IMU_DATA {
            time_usec: 5000,
            zacc: -1000,
            xgyro: 100,
            ..Default::default()
        });
        let s = d.decode(7, &hdr(1, 1), &m);
        assert_eq!(s.len(), 1, "all-zero mag is not emitted");
        let SampleData::Imu(imu) = s[0].data else {
            panic!("not imu")
        };
        assert!((imu.accel_mps2.z + 9.80665).abs() < 1e-12);
        assert!((imu.gyro_rps.x - 0.1).abs() < 1e-12);
        assert_eq!((s[0].t_us, s[0].rx_us), (5000, 7));
    }

    #[test]
    fn gps_repeats_are_dropped_and_unknown_velocity_is_none() {
        let mut d = ardupilot_decoder();
        let fix = GPS_RAW_INT_DATA {
            time_usec: 1_000_000,
            lat: -353_632_621,
            lon: 1_491_652_374,
            alt: 584_090,
            vel: u16::MAX,
            cog: 0,
            ..Default::default()
        };
        let s = d.decode(0, &hdr(1, 1), &MavMessage::GPS_RAW_INT(fix.clone()));
        assert_eq!(s.len(), 1);
        let SampleData::Gps(g) = s[0].data else {
            panic!("not gps")
        };
        assert_eq!(g.velocity, GpsVelocity::None);
        assert!((g.lat_rad.to_degrees() + 35.363_262_1).abs() < 1e-9);
        assert!((g.alt_msl_m - 584.09).abs() < 1e-9);
        assert!(d
            .decode(0, &hdr(1, 1), &MavMessage::GPS_RAW_INT(fix))
            .is_empty());
        assert_eq!(d.stats().gps_duplicates, 1);
    }

    #[test]
    fn nan_fields_are_rejected_and_counted() {
        let mut d = ardupilot_decoder();
        let p = MavMessage::SCALED_PRESSURE(SCALED_PRESSURE_DATA {
            time_boot_ms: 10,
            press_abs: f32::NAN,
            press_diff: 0.0,
            temperature: 0,
            temperature_press_diff: 0,
        });
        assert!(d.decode(0, &hdr(1, 1), &p).is_empty());
        assert_eq!(d.stats().non_finite, 1);
    }

    #[test]
    fn euler_to_quaternion_is_body_to_ned_321() {
        // Yaw 90° only: body x (forward) points east.
        let q = quat_from_euler(0.0, 0.0, std::f32::consts::FRAC_PI_2);
        let east = q * Vector3::x();
        assert!((east - Vector3::y()).norm() < 1e-6);
        // Pitch 90° (nose up): body x points up = −D.
        let q = quat_from_euler(0.0, std::f32::consts::FRAC_PI_2, 0.0);
        assert!((q * Vector3::x() + Vector3::z()).norm() < 1e-6);
    }
}
