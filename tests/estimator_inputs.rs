//! The estimator core on bad input: NaN fields, time going backwards, IMU gaps, a GPS jump.
//! Each is rejected (counted, logged, an event) without a panic and without losing the solution.

#[path = "support/still_vehicle.rs"]
mod still_vehicle;

use mavins::estimate::AidKind;
use mavins::filter::{Estimator, FilterConfig};
use mavins::sample::SampleData;
use still_vehicle::{feed_still, gps, imu};

#[test]
fn aligns_on_still_synthetic_data() {
    let mut est = Estimator::new(FilterConfig::default());
    feed_still(&mut est, 1_000_000, 5, 0.0);
    assert!(est.is_aligned());
    let e = est.estimate().expect("estimate");
    assert!(e.vel_ned_mps.norm() < 0.05, "{}", e.vel_ned_mps);
    let (roll, pitch, _) = e.euler_rad();
    assert!(roll.abs() < 1e-3 && pitch.abs() < 1e-3);
}

#[test]
fn nan_and_backwards_imu_samples_are_rejected() {
    let mut est = Estimator::new(FilterConfig::default());
    let t = feed_still(&mut est, 1_000_000, 5, 0.0);
    let before = est.counters();
    let mut bad = imu(t);
    if let SampleData::Imu(i) = &mut bad.data {
        i.accel_mps2.x = f64::NAN;
    }
    assert!(!est.push(&bad));
    assert!(
        !est.push(&imu(t - 100_000)),
        "older than the last IMU sample"
    );
    let after = est.counters();
    assert_eq!(after.imu_rejected, before.imu_rejected + 2);
    let e = est.estimate().expect("still aligned");
    assert!(e.vel_ned_mps.iter().all(|v| v.is_finite()));
    // NaN GPS is ignored too.
    let mut g = gps(t + 5_000, 0.0);
    if let SampleData::Gps(x) = &mut g.data {
        x.lat_rad = f64::NAN;
    }
    est.push(&g);
    assert!(est.estimate().expect("aligned").lat_rad.is_finite());
}

#[test]
fn imu_gap_is_an_event_not_an_integration() {
    let mut est = Estimator::new(FilterConfig::default());
    let t = feed_still(&mut est, 1_000_000, 5, 0.0);
    let sd_before = est.estimate().expect("aligned").sd()[0];
    est.push(&imu(t + 3_000_000)); // 3 s jump forward
    let events = est.drain_events();
    assert!(
        events.iter().any(|e| e.text.contains("IMU gap")),
        "{events:?}"
    );
    assert_eq!(est.counters().imu_gaps, 1);
    let sd_after = est.estimate().expect("aligned").sd()[0];
    assert!(sd_after > sd_before, "covariance inflated over the gap");
}

#[test]
fn gps_jump_is_rejected_and_flagged() {
    let mut est = Estimator::new(FilterConfig::default());
    let t = feed_still(&mut est, 1_000_000, 20, 0.0);
    est.drain_events();
    let p0 = est.estimate().expect("aligned").pos_ned_m;
    let t = feed_still(&mut est, t, 10, 50.0); // the receiver jumps 50 m north
    let e = est.estimate().expect("aligned");
    assert!(
        (e.pos_ned_m - p0).norm() < 1.0,
        "dragged to {}",
        e.pos_ned_m
    );
    assert!(e.health.gps_glitch);
    assert!(e.aid_status(AidKind::GpsPos).rejected_count >= 45);
    // Refused by the position-velocity consistency check first, then by the gate.
    let events = est.drain_events();
    assert!(
        events.iter().any(|ev| ev.text.contains("GPS position")),
        "{events:?}"
    );
    // The receiver comes back: taken back once the step back has left the 5 s window of the
    // position-velocity consistency check.
    feed_still(&mut est, t, 8, 0.0);
    let e = est.estimate().expect("aligned");
    assert!(!e.health.gps_glitch && e.aid_status(AidKind::GpsPos).fused);
}
