//! Simulator truth → `Truth` samples, for scoring only (the estimator never reads them).
//!
//! | message | fields | conversion |
//! |---|---|---|
//! | SIM_STATE (108) | quaternion, lat/lon (ArduPilot writes degE7 into the float deg fields; `lat_int`/`lon_int` degE7), alt m MSL, vn/ve/vd m/s | → rad, m, m/s |
//! | SIMSTATE (164) | roll/pitch/yaw rad, lat/lng degE7, no altitude or velocity (NaN) | → quaternion, rad |
//! | HIL_STATE_QUATERNION (115) | quaternion, lat/lon degE7, alt mm MSL, vx/vy/vz cm/s (PX4 SIH: `time_usec` = 0) | → rad, m, m/s |
//!
//! None of them carries a usable stamp from ArduPilot or PX4: they are placed at the latest
//! autopilot time seen and marked `stamped_by_receipt` (scoring then uses the receipt time).
//! Emitted only with `[decode] emit_truth`.

use mavlink::dialects::ardupilotmega::{HIL_STATE_QUATERNION_DATA, SIMSTATE_DATA, SIM_STATE_DATA};

use super::ctx::Ctx;
use super::units::{deg_e7_to_rad, quat_from_euler, quat_wxyz, v3, UNIX_TIME_US};
use crate::sample::{SampleData, Truth};
use nalgebra::Vector3;

/// SIM_STATE (108): ArduPilot SITL's truth.
pub fn sim_state(ctx: &mut Ctx, d: &SIM_STATE_DATA) {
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
    emit(ctx, None, t);
}

/// SIMSTATE (164): ArduPilot's older truth message, attitude and horizontal position only.
pub fn simstate(ctx: &mut Ctx, d: &SIMSTATE_DATA) {
    let t = Truth {
        lat_rad: deg_e7_to_rad(d.lat),
        lon_rad: deg_e7_to_rad(d.lng),
        alt_msl_m: f64::NAN,
        vel_ned_mps: Vector3::repeat(f64::NAN),
        q_nb: quat_from_euler(d.roll, d.pitch, d.yaw),
        rates_rps: v3(d.xgyro, d.ygyro, d.zgyro),
        stamped_by_receipt: true,
    };
    emit(ctx, None, t);
}

/// HIL_STATE_QUATERNION (115): PX4 SIH's truth.
pub fn hil_state_quaternion(ctx: &mut Ctx, d: &HIL_STATE_QUATERNION_DATA) {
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
    emit(ctx, stamp, t);
}

/// Push truth at its boot-time stamp, or at the latest autopilot time when it has none.
fn emit(ctx: &mut Ctx, stamp_us: Option<u64>, mut truth: Truth) {
    if !ctx.cfg().emit_truth {
        return;
    }
    let t = match stamp_us {
        Some(raw) => {
            truth.stamped_by_receipt = false;
            match ctx.place((115, 0), raw) {
                Some(t) => t,
                None => return,
            }
        }
        None => ctx.latest_us().unwrap_or(0),
    };
    ctx.push(t, 0, SampleData::Truth(truth));
}

#[cfg(test)]
mod tests {
    use super::super::testing::{
        ardupilot_decoder, decoder_with, from_autopilot, only, px4_decoder,
    };
    use super::super::DecodeConfig;
    use super::*;
    use mavlink::dialects::ardupilotmega::{MavAutopilot, MavMessage, SCALED_PRESSURE_DATA};

    fn sim_state(lat: f32, lat_int: i32) -> MavMessage {
        MavMessage::SIM_STATE(SIM_STATE_DATA {
            q1: 1.0,
            lat,
            lat_int,
            alt: 584.0,
            vn: 1.5,
            ..Default::default()
        })
    }

    #[test]
    fn sim_state_prefers_lat_int_and_reads_deg_e7_floats() {
        let mut d = ardupilot_decoder();
        // The baro sets the latest autopilot time: truth is placed there, stamped by receipt.
        let baro = MavMessage::SCALED_PRESSURE(SCALED_PRESSURE_DATA {
            time_boot_ms: 3000,
            press_abs: 1000.0,
            ..Default::default()
        });
        from_autopilot(&mut d, 0, baro);
        for msg in [
            sim_state(-353_632_608.0, -353_632_621),
            sim_state(-353_632_621.0, 0),
        ] {
            let s = from_autopilot(&mut d, 9, msg);
            let SampleData::Truth(t) = only(&s) else {
                panic!("not truth")
            };
            // f32 holds −353 632 608 for −353 632 621: lat_int is the exact one when present.
            assert!((t.lat_rad.to_degrees() + 35.363_262).abs() < 2e-6);
            assert_eq!((t.alt_msl_m, t.vel_ned_mps.x), (584.0, 1.5));
            assert!(t.stamped_by_receipt);
            assert_eq!((s[0].t_us, s[0].rx_us), (3_000_000, 9));
        }
        let s = from_autopilot(&mut d, 0, sim_state(0.0, -353_632_621));
        let SampleData::Truth(t) = only(&s) else {
            panic!("not truth")
        };
        assert_eq!(t.lat_rad, deg_e7_to_rad(-353_632_621));
    }

    #[test]
    fn hil_state_quaternion_units_and_stamp() {
        let mut d = px4_decoder();
        let msg = |time_usec| {
            MavMessage::HIL_STATE_QUATERNION(HIL_STATE_QUATERNION_DATA {
                time_usec,
                attitude_quaternion: [1.0, 0.0, 0.0, 0.0],
                lat: 454_671_160,
                alt: 32_340,
                vz: -120,
                ..Default::default()
            })
        };
        let s = from_autopilot(&mut d, 0, msg(0));
        let SampleData::Truth(t) = only(&s) else {
            panic!("not truth")
        };
        assert!((t.alt_msl_m - 32.34).abs() < 1e-12 && (t.vel_ned_mps.z + 1.2).abs() < 1e-12);
        assert!(t.stamped_by_receipt, "SIH leaves time_usec at 0");
        let s = from_autopilot(&mut d, 0, msg(4_000_000));
        let SampleData::Truth(t) = only(&s) else {
            panic!("not truth")
        };
        assert!(!t.stamped_by_receipt);
        assert_eq!(s[0].t_us, 4_000_000);
    }

    #[test]
    fn truth_is_not_emitted_when_off() {
        let cfg = DecodeConfig {
            emit_truth: false,
            ..DecodeConfig::default()
        };
        let mut d = decoder_with(MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA, cfg);
        assert!(from_autopilot(&mut d, 0, sim_state(0.0, 1)).is_empty());
        assert_eq!(d.stats().truth, 0);
    }
}
