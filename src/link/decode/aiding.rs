//! External aiding (companion sensors, any component of the autopilot's system) → `Vision`,
//! `Odometry`, `Flow`, `Range`, `WheelSpeed` samples.
//!
//! | message | fields | conversion |
//! |---|---|---|
//! | VISION_POSITION_ESTIMATE (102) | x/y/z m local NED, covariance (6 × 6 upper triangle, NaN = unknown) | as is; σ from the covariance or `vision_sigma_m` |
//! | ODOMETRY (331) | velocity m/s in `child_frame_id`, q body → `frame_id` | → body FRD; σ from `velocity_covariance` or `odometry_sigma_mps` |
//! | OPTICAL_FLOW_RAD (106) | integrated rad over `integration_time_us`, distance m (< 0 unknown) | as is, µs → s |
//! | DISTANCE_SENSOR (132) | current_distance cm, covariance cm² (0 / 255 unknown), downward (PITCH_270) only | → m |
//! | WHEEL_DISTANCE (9000) | cumulative distance m per wheel | differenced → m/s |

use mavlink::dialects::ardupilotmega::{
    MavFrame, MavSensorOrientation, DISTANCE_SENSOR_DATA, ODOMETRY_DATA, OPTICAL_FLOW_RAD_DATA,
    VISION_POSITION_ESTIMATE_DATA, WHEEL_DISTANCE_DATA,
};
use nalgebra::Vector3;

use super::ctx::Ctx;
use super::units::{diagonal_sigma, quat_wxyz, v3};
use crate::sample::{Odometry, OpticalFlow, Range, SampleData, VisionPosition, WheelSpeed};

/// VISION_POSITION_ESTIMATE (102): position in the local NED frame.
pub fn vision_position(ctx: &mut Ctx, d: &VISION_POSITION_ESTIMATE_DATA) {
    let Some(t) = ctx.place((102, ctx.component()), d.usec) else {
        return;
    };
    // covariance: row-major upper triangle of the 6×6 pose matrix (x, y, z, roll, pitch, yaw),
    // NaN first element = unknown (VISION_POSITION_ESTIMATE.covariance, an extension).
    let sigma_m =
        diagonal_sigma(&d.covariance, 6).unwrap_or(Vector3::repeat(ctx.cfg().vision_sigma_m));
    let v = VisionPosition {
        pos_ned_m: v3(d.x, d.y, d.z),
        sigma_m,
    };
    ctx.push(t, 0, SampleData::Vision(v));
}

/// ODOMETRY (331): body velocity (not the autopilot's own, unless `accept_autopilot_odometry`).
pub fn odometry(ctx: &mut Ctx, d: &ODOMETRY_DATA) {
    if ctx.sent_by_autopilot() && !ctx.cfg().accept_autopilot_odometry {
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
        _ => return ctx.unusable(),
    };
    // velocity_covariance: row-major upper triangle of the 6×6 (vx, vy, vz, rates) matrix,
    // NaN first element = unknown (ODOMETRY.velocity_covariance).
    let sigma_mps = diagonal_sigma(&d.velocity_covariance, 6)
        .map_or(ctx.cfg().odometry_sigma_mps, |s| {
            (s.norm_squared() / 3.0).sqrt()
        });
    let Some(t) = ctx.place((331, ctx.component()), d.time_usec) else {
        return;
    };
    let o = Odometry {
        vel_body_mps: vel_body,
        sigma_mps,
    };
    ctx.push(t, 0, SampleData::Odometry(o));
}

/// OPTICAL_FLOW_RAD (106): integrated flow and gyro over the integration interval.
pub fn optical_flow_rad(ctx: &mut Ctx, d: &OPTICAL_FLOW_RAD_DATA) {
    if d.integration_time_us == 0 {
        return ctx.unusable();
    }
    let Some(t) = ctx.place((106, d.sensor_id), d.time_usec) else {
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
    ctx.push(t, d.sensor_id, SampleData::Flow(f));
}

/// DISTANCE_SENSOR (132): a downward rangefinder within its own min/max.
pub fn distance_sensor(ctx: &mut Ctx, d: &DISTANCE_SENSOR_DATA) {
    let downward = d.orientation == MavSensorOrientation::MAV_SENSOR_ROTATION_PITCH_270;
    let in_range = (d.min_distance..=d.max_distance).contains(&d.current_distance);
    if !downward || !in_range {
        return ctx.unusable();
    }
    let Some(t) = ctx.place((132, d.id), u64::from(d.time_boot_ms) * 1000) else {
        return;
    };
    // covariance: variance in cm², UINT8_MAX unknown (DISTANCE_SENSOR.covariance).
    let sigma_m = match d.covariance {
        0 | u8::MAX => ctx.cfg().range_sigma_m,
        var_cm2 => f64::from(var_cm2).sqrt() * 0.01,
    };
    let r = Range {
        range_m: f64::from(d.current_distance) * 0.01,
        sigma_m,
        anchor_ned_m: None,
    };
    ctx.push(t, d.id, SampleData::Range(r));
}

/// WHEEL_DISTANCE (9000): forward speed from two successive cumulative distances.
pub fn wheel_distance(ctx: &mut Ctx, d: &WHEEL_DISTANCE_DATA) {
    let n = usize::from(d.count).min(16);
    if n == 0 {
        return ctx.unusable();
    }
    let Some(t) = ctx.place((9000, ctx.component()), d.time_usec) else {
        return;
    };
    let prev = ctx.epoch().last_wheels.replace((t, d.distance));
    let Some((t0, d0)) = prev else {
        return;
    };
    if t <= t0 {
        return ctx.unusable();
    }
    let dt_s = (t - t0) as f64 * 1e-6;
    // Forward speed = mean over wheels of Δdistance / Δt (WHEEL_DISTANCE.distance, m, cumulative).
    let speed = (0..n).map(|i| d.distance[i] - d0[i]).sum::<f64>() / n as f64 / dt_s;
    let w = WheelSpeed {
        speed_mps: speed,
        sigma_mps: ctx.cfg().wheel_sigma_mps,
    };
    ctx.push(t, 0, SampleData::WheelSpeed(w));
}

#[cfg(test)]
mod tests {
    use super::super::testing::{ardupilot_decoder, hdr, only};
    use super::*;
    use mavlink::dialects::ardupilotmega::MavMessage;

    /// A companion computer of the autopilot's system (system 1, component 197).
    fn companion(d: &mut super::super::Decoder, msg: MavMessage) -> Vec<crate::sample::Sample> {
        d.decode(0, &hdr(1, 197), &msg)
    }

    fn rangefinder(current_distance: u16, covariance: u8) -> MavMessage {
        MavMessage::DISTANCE_SENSOR(DISTANCE_SENSOR_DATA {
            time_boot_ms: 500,
            min_distance: 20,
            max_distance: 4000,
            current_distance,
            covariance,
            orientation: MavSensorOrientation::MAV_SENSOR_ROTATION_PITCH_270,
            ..Default::default()
        })
    }

    #[test]
    fn distance_sensor_is_cm_with_variance_in_cm2() {
        let mut d = ardupilot_decoder();
        let s = companion(&mut d, rangefinder(250, 9));
        let SampleData::Range(r) = only(&s) else {
            panic!("not range")
        };
        // 250 cm = 2.5 m; variance 9 cm² → σ 3 cm.
        assert_eq!((r.range_m, r.sigma_m), (2.5, 0.03));
        let s = companion(&mut d, rangefinder(260, u8::MAX));
        let SampleData::Range(r) = only(&s) else {
            panic!("not range")
        };
        assert_eq!(r.sigma_m, 0.05, "unknown variance: range_sigma_m");
        // Out of the sensor's own range, or not looking down: unusable.
        assert!(companion(&mut d, rangefinder(10, 9)).is_empty());
        let mut forward = rangefinder(250, 9);
        if let MavMessage::DISTANCE_SENSOR(f) = &mut forward {
            f.orientation = MavSensorOrientation::MAV_SENSOR_ROTATION_NONE;
        }
        assert!(companion(&mut d, forward).is_empty());
        assert_eq!(d.stats().unusable, 2);
    }

    #[test]
    fn optical_flow_negative_distance_is_unknown() {
        let mut d = ardupilot_decoder();
        let flow = |integration_time_us, distance| {
            MavMessage::OPTICAL_FLOW_RAD(OPTICAL_FLOW_RAD_DATA {
                time_usec: 1_000_000,
                integration_time_us,
                integrated_x: 0.02,
                distance,
                quality: 200,
                ..Default::default()
            })
        };
        let s = companion(&mut d, flow(20_000, -1.0));
        let SampleData::Flow(f) = only(&s) else {
            panic!("not flow")
        };
        assert_eq!(
            (f.integration_s, f.distance_m, f.quality),
            (0.02, None, 200)
        );
        assert!((f.flow_rad[0] - 0.02).abs() < 1e-9);
        assert!(companion(&mut d, flow(0, 1.0)).is_empty(), "no interval");
    }

    #[test]
    fn wheel_distance_is_differenced_into_a_speed() {
        let mut d = ardupilot_decoder();
        let wheels = |time_usec, left: f64, right: f64| {
            let mut distance = [0.0; 16];
            distance[0] = left;
            distance[1] = right;
            MavMessage::WHEEL_DISTANCE(WHEEL_DISTANCE_DATA {
                time_usec,
                distance,
                count: 2,
            })
        };
        assert!(
            companion(&mut d, wheels(1_000_000, 10.0, 12.0)).is_empty(),
            "first: no Δ"
        );
        let s = companion(&mut d, wheels(1_500_000, 11.0, 13.2));
        let SampleData::WheelSpeed(w) = only(&s) else {
            panic!("not wheel speed")
        };
        // Mean Δ (1.0 + 1.2) / 2 = 1.1 m over 0.5 s.
        assert!((w.speed_mps - 2.2).abs() < 1e-12);
    }

    #[test]
    fn odometry_local_velocity_is_rotated_into_the_body_and_own_ekf_ignored() {
        let h = std::f32::consts::FRAC_1_SQRT_2;
        let odo = ODOMETRY_DATA {
            time_usec: 1_000_000,
            // Yaw 90°: body forward = east.
            q: [h, 0.0, 0.0, h],
            vx: 0.0,
            vy: 3.0, // east, m/s
            vz: 0.0,
            frame_id: MavFrame::MAV_FRAME_LOCAL_NED,
            child_frame_id: MavFrame::MAV_FRAME_LOCAL_NED,
            velocity_covariance: [f32::NAN; 21],
            ..Default::default()
        };
        let mut d = ardupilot_decoder();
        let s = companion(&mut d, MavMessage::ODOMETRY(odo.clone()));
        let SampleData::Odometry(o) = only(&s) else {
            panic!("not odometry")
        };
        assert!(
            (o.vel_body_mps - v3(3.0, 0.0, 0.0)).norm() < 1e-6,
            "east = forward"
        );
        assert_eq!(o.sigma_mps, 0.1, "unknown covariance: odometry_sigma_mps");
        // The autopilot's own ODOMETRY is its EKF output: not aiding.
        let mut odo2 = odo;
        odo2.time_usec = 1_100_000;
        assert!(d
            .decode(0, &hdr(1, 1), &MavMessage::ODOMETRY(odo2))
            .is_empty());
    }

    #[test]
    fn vision_sigma_from_covariance_else_config() {
        let mut d = ardupilot_decoder();
        let mut cov = [0.0f32; 21];
        (cov[0], cov[6], cov[11]) = (0.04, 0.09, 0.25);
        let v = |usec, covariance| {
            MavMessage::VISION_POSITION_ESTIMATE(VISION_POSITION_ESTIMATE_DATA {
                usec,
                x: 1.0,
                covariance,
                ..Default::default()
            })
        };
        let s = companion(&mut d, v(1_000_000, cov));
        let SampleData::Vision(p) = only(&s) else {
            panic!("not vision")
        };
        assert!((p.sigma_m - v3(0.2, 0.3, 0.5)).norm() < 1e-7);
        let s = companion(&mut d, v(1_100_000, [f32::NAN; 21]));
        let SampleData::Vision(p) = only(&s) else {
            panic!("not vision")
        };
        assert_eq!(p.sigma_m, Vector3::repeat(0.1));
    }
}
