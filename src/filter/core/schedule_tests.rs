//! Tests of when the core runs the accumulated covariance prediction (`imu_step`): at
//! `cov_max_interval_s` of IMU time, at `cov_max_angle_rad` of body rotation, or every step when
//! one IMU step is already longer than the interval (a 50 Hz or slower IMU).

use super::*;
use nalgebra::UnitQuaternion;

/// A still vehicle's reading (FRD, level), turning at `rate` rad/s about body z.
fn imu(rate: f64) -> Imu {
    Imu {
        gyro_rps: Vector3::new(0.0, 0.0, rate),
        accel_mps2: Vector3::new(0.0, 0.0, -9.80665),
        temperature_c: None,
        truncated_lsb: None,
    }
}

/// An aligned core at rest; its first IMU sample at t = 0.
fn aligned(cfg: FilterConfig) -> FilterCore {
    let mut core = FilterCore::new(cfg);
    let nav = NavState {
        lat_rad: 0.6,
        lon_rad: 2.6,
        h_m: 500.0,
        v_ned: Vector3::zeros(),
        q_nb: UnitQuaternion::identity(),
    };
    core.start(nav, 0.0, Vector3::zeros(), (2.0, 3.0, 0.2));
    core.finish_alignment(None);
    assert_eq!(core.imu_step(0, &imu(0.0)), ImuStep::Nothing);
    core.start_history(0);
    core
}

/// Steps of `step_us` at `rate` rad/s; returns after how many steps each prediction ran.
fn predictions(core: &mut FilterCore, step_us: u64, rate: f64, steps: u64) -> Vec<u64> {
    let mut at = Vec::new();
    for k in 1..=steps {
        let p_before = core.p[(POS, POS)];
        assert_eq!(core.imu_step(k * step_us, &imu(rate)), ImuStep::Advanced);
        if core.cov_dt == 0.0 {
            // A prediction ran: the position variance grew by the velocity's over the interval.
            assert!(core.p[(POS, POS)] > p_before);
            at.push(k);
        }
    }
    at
}

#[test]
fn a_still_200_hz_imu_predicts_at_the_interval() {
    let cfg = FilterConfig::default();
    let every = (cfg.cov_max_interval_s / 0.005).round() as u64;
    let mut core = aligned(cfg);
    let at = predictions(&mut core, 5_000, 0.0, 4 * every);
    assert_eq!(at, (1..=4).map(|i| i * every).collect::<Vec<_>>());
}

#[test]
fn a_turn_predicts_sooner() {
    // 1.1 rad/s at 200 Hz: 0.0055 rad per step (the first one, from the still sample before it,
    // half that), so 0.05 rad is passed on the 10th step of each run (0.05 s), before the 0.1 s
    // interval.
    let cfg = FilterConfig {
        cov_max_interval_s: 0.1,
        cov_max_angle_rad: 0.05,
        ..FilterConfig::default()
    };
    let mut core = aligned(cfg);
    let at = predictions(&mut core, 5_000, 1.1, 40);
    assert_eq!(at, vec![10, 20, 30, 40]);
}

#[test]
fn an_imu_slower_than_the_interval_predicts_every_step() {
    // A plane's RAW_IMU at 50 Hz and 10 Hz: every step is at least one interval (0.02 s) or more.
    for step_us in [20_000, 100_000] {
        let cfg = FilterConfig {
            cov_max_interval_s: 0.02,
            ..FilterConfig::default()
        };
        let mut core = aligned(cfg);
        let at = predictions(&mut core, step_us, 0.0, 8);
        assert_eq!(at, (1..=8).collect::<Vec<_>>(), "step {step_us} us");
    }
}

#[test]
fn the_schedule_does_not_change_the_covariance_beyond_the_truncation() {
    // The same still second predicted every 0.02 s and every 0.1 s. The tilt error couples into
    // velocity (−[f×] δθ) and position (−[f×] δθ T²/2 per step) and the gyro bias into velocity
    // ([f×] C δb_g T²/2): the second-order transition is exact for those chains, so the two
    // schedules agree to well under 1 % (the first-order Φ = I + F T left the position × tilt
    // covariance 10 % short after ten steps of 0.1 s, 2 % after fifty of 0.02 s).
    let run = |interval: f64| {
        let cfg = FilterConfig {
            cov_max_interval_s: interval,
            ..FilterConfig::default()
        };
        let mut core = aligned(cfg);
        let p0 = core.p;
        predictions(&mut core, 5_000, 0.0, 200);
        (p0, core.p)
    };
    let ((p0, short), (_, long)) = (run(0.02), run(0.1));
    for (r, c) in [(POS, ATT), (VEL, ATT), (VEL, BG), (ATT, BG)] {
        let grown = |p: &Cov| p.fixed_view::<3, 3>(r, c) - p0.fixed_view::<3, 3>(r, c);
        let (a, b) = (grown(&short), grown(&long));
        assert!(a.norm() > 0.0, "block ({r}, {c}) did not grow");
        let rel = (a - b).norm() / a.norm();
        assert!(rel < 2e-3, "block ({r}, {c}): {rel:e}\n{a}{b}");
    }
}

#[test]
fn an_uncertain_velocity_predicts_sooner() {
    // Velocity uncertain to 10 m/s (an unaided or reset solution) against 2 m of horizontal
    // position: the pending T² P_vel passes 10 % (`cov_max_growth`) of P_pos = 4 m² once
    // T² > 0.004 s², on the 13th step of 5 ms (0.065 s), before the 0.1 s interval.
    let cfg = FilterConfig::default();
    assert_eq!(cfg.cov_max_growth, 0.1);
    let mut core = aligned(cfg);
    assert_eq!(core.p[(POS, POS)], 4.0);
    for i in 0..3 {
        core.p[(VEL + i, VEL + i)] = 100.0;
    }
    let at = predictions(&mut core, 5_000, 0.0, 60);
    assert_eq!(at[0], 13);
    assert!(at.windows(2).all(|w| w[1] - w[0] < 20), "{at:?}");
}
