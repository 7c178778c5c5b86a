//! GNSS messages → `Gps` samples.
//!
//! | message | fields | conversion |
//! |---|---|---|
//! | GPS_RAW_INT (24) | lat/lon degE7, alt mm MSL, vel cm/s, cog cdeg (UINT16_MAX = unknown), h_acc/v_acc mm, vel_acc mm/s (0 = unknown), `time_usec` = fix time | → rad, m, m/s, rad; a repeat of the last fix (same `time_usec`) is dropped |
//! | GPS_INPUT (232) | lat/lon degE7, alt m MSL, vn/ve/vd m/s, accuracies m and m/s, `ignore_flags` | → rad, NED velocity (speed/course without vertical) |

use mavlink::dialects::ardupilotmega::{GpsInputIgnoreFlags, GPS_INPUT_DATA, GPS_RAW_INT_DATA};

use super::ctx::Ctx;
use super::units::{deg_e7_to_rad, v3};
use crate::sample::{Gps, GpsVelocity, SampleData};

/// MAVLink "unknown" for u16 fields such as GPS_RAW_INT `vel`/`cog`.
const U16_UNKNOWN: u16 = u16::MAX;

/// GPS_RAW_INT (24): the autopilot's primary receiver.
pub fn gps_raw_int(ctx: &mut Ctx, d: &GPS_RAW_INT_DATA) {
    let instance = 0;
    if ctx.epoch().last_gps_fix_us.get(&instance) == Some(&d.time_usec) {
        ctx.stats().gps_duplicates += 1;
        return;
    }
    let Some(t) = ctx.place((24, instance), d.time_usec) else {
        return;
    };
    ctx.epoch().last_gps_fix_us.insert(instance, d.time_usec);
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
    ctx.push(t, instance, SampleData::Gps(g));
}

/// GPS_INPUT (232): a receiver fed in by a companion computer (any component of the system).
pub fn gps_input(ctx: &mut Ctx, d: &GPS_INPUT_DATA) {
    let ignore = d.ignore_flags;
    if ignore.contains(GpsInputIgnoreFlags::GPS_INPUT_IGNORE_FLAG_ALT) {
        return ctx.unusable();
    }
    let Some(t) = ctx.place((232, d.gps_id), d.time_usec) else {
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
    ctx.push(t, d.gps_id, SampleData::Gps(g));
}

#[cfg(test)]
mod tests {
    use super::super::testing::{ardupilot_decoder, from_autopilot, only};
    use super::*;
    use mavlink::dialects::ardupilotmega::MavMessage;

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
        let s = from_autopilot(&mut d, 0, MavMessage::GPS_RAW_INT(fix.clone()));
        let SampleData::Gps(g) = only(&s) else {
            panic!("not gps")
        };
        assert_eq!(g.velocity, GpsVelocity::None);
        assert!((g.lat_rad.to_degrees() + 35.363_262_1).abs() < 1e-9);
        assert!((g.alt_msl_m - 584.09).abs() < 1e-9, "mm → m");
        assert_eq!((g.h_acc_m, g.satellites), (None, Some(0)));
        assert!(from_autopilot(&mut d, 0, MavMessage::GPS_RAW_INT(fix)).is_empty());
        assert_eq!(d.stats().gps_duplicates, 1);
    }

    /// The one GPS sample with its speed (m/s) and course (rad).
    fn speed_course(s: &[crate::sample::Sample]) -> (&Gps, f64, f64) {
        let SampleData::Gps(g) = only(s) else {
            panic!("not gps")
        };
        let GpsVelocity::SpeedCourse {
            speed_mps,
            course_rad,
        } = g.velocity
        else {
            panic!("speed/course expected")
        };
        (g, speed_mps, course_rad)
    }

    #[test]
    fn gps_raw_int_speed_course_and_accuracies() {
        let mut d = ardupilot_decoder();
        let fix = GPS_RAW_INT_DATA {
            time_usec: 2_000_000,
            vel: 700,     // cm/s
            cog: 9000,    // cdeg
            h_acc: 300,   // mm
            vel_acc: 150, // mm/s
            satellites_visible: u8::MAX,
            ..Default::default()
        };
        let s = from_autopilot(&mut d, 0, MavMessage::GPS_RAW_INT(fix));
        let (g, speed_mps, course_rad) = speed_course(&s);
        assert!((speed_mps - 7.0).abs() < 1e-12);
        assert!(
            (course_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12,
            "90° = east"
        );
        assert_eq!((g.h_acc_m, g.v_acc_m), (Some(0.3), None));
        assert_eq!(g.vel_acc_mps, Some(0.15));
        assert_eq!(g.satellites, None, "UINT8_MAX = unknown");
    }

    #[test]
    fn gps_input_without_vertical_velocity_is_speed_and_course() {
        let mut d = ardupilot_decoder();
        let msg = |ignore_flags, time_usec| {
            MavMessage::GPS_INPUT(GPS_INPUT_DATA {
                time_usec,
                lat: 450_000_000,
                alt: 32.5,
                vn: -3.0,
                ve: -4.0,
                vd: 1.0,
                horiz_accuracy: 0.8,
                ignore_flags,
                ..Default::default()
            })
        };
        let s = from_autopilot(
            &mut d,
            0,
            msg(
                GpsInputIgnoreFlags::GPS_INPUT_IGNORE_FLAG_VEL_VERT,
                1_000_000,
            ),
        );
        let (g, speed_mps, course_rad) = speed_course(&s);
        // (−3 N, −4 E): 5 m/s towards 233.13° (south-west), course in [0, 2π).
        assert!((speed_mps - 5.0).abs() < 1e-6);
        assert!((course_rad.to_degrees() - 233.130_102).abs() < 1e-4);
        assert_eq!((g.alt_msl_m, g.h_acc_m), (32.5, Some(f64::from(0.8f32))));
        // Full velocity: NED as is.
        let s = from_autopilot(&mut d, 0, msg(GpsInputIgnoreFlags::empty(), 1_200_000));
        let SampleData::Gps(g) = only(&s) else {
            panic!("not gps")
        };
        assert_eq!(g.velocity, GpsVelocity::Ned(v3(-3.0, -4.0, 1.0)));
        // No altitude: unusable.
        let no_alt = msg(GpsInputIgnoreFlags::GPS_INPUT_IGNORE_FLAG_ALT, 1_400_000);
        assert!(from_autopilot(&mut d, 0, no_alt).is_empty());
        assert_eq!(d.stats().unusable, 1);
    }
}
