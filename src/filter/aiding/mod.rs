//! Aiding sources, one type each, owning its state and its status records (after PX4 EKF2's
//! one folder per source, split into control — when to start, stop, reset, time out — and
//! fusion — the measurement model h, H, R and its gate).
//!
//! A source talks to the filter core (core.rs) only: it reads what the core tells it (aligned,
//! configuration, origin, the state at its time of validity, the latest IMU), builds
//! observation, Jacobian and noise, and calls the core's one gated update with its own status
//! record. No source touches another's state; the estimator (estimator.rs) dispatches each
//! sample to the source that takes it.
//!
//! Adding a source: a new file with a type implementing `AidingSource`, and one line in
//! `all` below.
//! - `gps/`: GPS position and velocity (origin, latency learning, spoofing check, rejection
//!   and reset control, fusion).
//! - `mag`: the compass — which model runs (heading on the ground, 3-axis field in flight),
//!   heading fusion with the declination and hard-iron states, its noise from the still
//!   window. `mag_field`: the 3-axis model (earth field, hard iron, attitude) and its start
//!   from the WMM. `mag_anomaly`: the field against the WMM in strength and inclination.
//!   `mag_motors`: the flight phase for the compass (airborne, motors started or stopped).
//! - `baro`: barometric height with the baro-bias state.
//! - `attitude`: the autopilot's own attitude (off by default).
//! - `vision`, `odometry`, `wheels`, `range`, `flow`: auxiliary aiding.
//! - `drag`: multirotor drag, the body x/y specific force as a measure of the velocity relative
//!   to the air (the wind states' aid; `[drag]`, off until a coefficient is set).
//! - `sideslip`: synthetic zero sideslip for planes (heading to the air-relative velocity).
//! - `airspeed`: true airspeed from a pitot's measured differential pressure.
//! - `airborne`: lift-off and touch-down from the height, for the air-data aids.
//! - `body_velocity`: the body-frame velocity model odometry, wheels and drag share.
//! - `source`: the `AidingSource` trait, the interface between a source and the estimator.

pub mod airborne;
pub mod airspeed;
pub mod attitude;
pub mod baro;
pub mod body_velocity;
pub mod drag;
pub mod flow;
pub mod gps;
pub mod mag;
pub mod mag_anomaly;
pub mod mag_field;
pub mod mag_motors;
pub mod odometry;
pub mod range;
pub mod sideslip;
pub mod source;
pub mod vision;
pub mod wheels;

pub(crate) use source::AidingSource;

use super::config::FilterConfig;

/// Every aiding source, registered here.
pub(crate) fn all(cfg: &FilterConfig) -> Vec<Box<dyn AidingSource>> {
    vec![
        Box::new(gps::GpsSource::new(cfg)),
        Box::new(baro::BaroSource::new(cfg)),
        Box::new(mag::MagSource::new(cfg)),
        Box::new(attitude::AttitudeSource::new(cfg)),
        Box::new(vision::VisionSource::new(cfg)),
        Box::new(odometry::OdometrySource::new(cfg)),
        Box::new(wheels::WheelSource::new(cfg)),
        Box::new(range::RangeSource::new(cfg)),
        Box::new(flow::FlowSource::new(cfg)),
        Box::new(drag::DragSource::new(cfg)),
        Box::new(sideslip::SideslipSource::new(cfg)),
        Box::new(airspeed::AirspeedSource::new(cfg)),
    ]
}

#[cfg(test)]
mod tests {
    use super::source::SampleKind;
    use super::*;

    /// Every aided sample kind has exactly one registered source that declares it; the IMU
    /// (the estimator's own), the simulator's reference and the autopilot's position (never fused)
    /// have none.
    #[test]
    fn every_aided_kind_has_one_source() {
        let sources = all(&FilterConfig::default());
        let count = |kind: SampleKind| sources.iter().filter(|s| s.takes() == Some(kind)).count();
        for kind in [
            SampleKind::Gps,
            SampleKind::Baro,
            SampleKind::Mag,
            SampleKind::Attitude,
            SampleKind::Vision,
            SampleKind::Flow,
            SampleKind::Range,
            SampleKind::Odometry,
            SampleKind::WheelSpeed,
            SampleKind::Airspeed,
        ] {
            assert_eq!(count(kind), 1, "{kind:?}");
        }
        for kind in [
            SampleKind::Imu,
            SampleKind::AutopilotPosition,
            SampleKind::Reference,
        ] {
            assert_eq!(count(kind), 0, "{kind:?}");
        }
        assert!(sources
            .iter()
            .all(|s| (s.takes().map_or(0, |k| k as usize)) < SampleKind::COUNT));
    }
}
