//! The autopilot's own estimate → `Attitude`, `AutopilotPosition` samples (the attitude may seed
//! alignment; the position is for comparison and scoring, never fused).
//!
//! | message | fields | conversion |
//! |---|---|---|
//! | ATTITUDE (30) | roll/pitch/yaw rad (3-2-1), rates rad/s, `time_boot_ms` | → quaternion body → NED |
//! | GLOBAL_POSITION_INT (33) | lat/lon degE7, alt mm MSL, vx/vy/vz cm/s NED, `time_boot_ms` | → rad, m, m/s |

use mavlink::dialects::ardupilotmega::{ATTITUDE_DATA, GLOBAL_POSITION_INT_DATA};

use super::ctx::Ctx;
use super::units::{deg_e7_to_rad, quat_from_euler, v3};
use crate::sample::{Attitude, AutopilotPosition, SampleData};

/// ATTITUDE (30).
pub fn attitude(ctx: &mut Ctx, d: &ATTITUDE_DATA) {
    let Some(t) = ctx.place((30, 0), u64::from(d.time_boot_ms) * 1000) else {
        return;
    };
    let att = Attitude {
        q_nb: quat_from_euler(d.roll, d.pitch, d.yaw),
        rates_rps: v3(d.rollspeed, d.pitchspeed, d.yawspeed),
    };
    ctx.push(t, 0, SampleData::Attitude(att));
}

/// GLOBAL_POSITION_INT (33).
pub fn global_position_int(ctx: &mut Ctx, d: &GLOBAL_POSITION_INT_DATA) {
    let Some(t) = ctx.place((33, 0), u64::from(d.time_boot_ms) * 1000) else {
        return;
    };
    let p = AutopilotPosition {
        lat_rad: deg_e7_to_rad(d.lat),
        lon_rad: deg_e7_to_rad(d.lon),
        alt_msl_m: f64::from(d.alt) * 1e-3,
        vel_ned_mps: v3(d.vx, d.vy, d.vz) * 0.01,
    };
    ctx.push(t, 0, SampleData::AutopilotPosition(p));
}

#[cfg(test)]
mod tests {
    use super::super::testing::{ardupilot_decoder, from_autopilot, only};
    use super::*;
    use mavlink::dialects::ardupilotmega::MavMessage;

    #[test]
    fn global_position_int_is_deg_e7_mm_and_cm_per_s() {
        let mut d = ardupilot_decoder();
        let m = MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
            time_boot_ms: 2500,
            lat: -353_632_621,
            lon: 1_491_652_374,
            alt: 604_090,
            vx: 700,
            vy: -50,
            vz: 10,
            ..Default::default()
        });
        let s = from_autopilot(&mut d, 0, m);
        let SampleData::AutopilotPosition(p) = only(&s) else {
            panic!("not a position")
        };
        assert_eq!(s[0].t_us, 2_500_000);
        assert!((p.lon_rad.to_degrees() - 149.165_237_4).abs() < 1e-9);
        assert!((p.alt_msl_m - 604.09).abs() < 1e-9);
        assert!((p.vel_ned_mps - v3(7.0, -0.5, 0.1)).norm() < 1e-12);
    }

    #[test]
    fn attitude_is_body_to_ned_with_rates() {
        let mut d = ardupilot_decoder();
        let m = MavMessage::ATTITUDE(ATTITUDE_DATA {
            time_boot_ms: 100,
            yaw: std::f32::consts::FRAC_PI_2,
            rollspeed: 0.5,
            ..Default::default()
        });
        let s = from_autopilot(&mut d, 0, m);
        let SampleData::Attitude(a) = only(&s) else {
            panic!("not attitude")
        };
        // Yaw 90°: body forward points east.
        assert!((a.q_nb * nalgebra::Vector3::x() - nalgebra::Vector3::y()).norm() < 1e-6);
        assert_eq!(a.rates_rps.x, 0.5);
    }
}
