//! What a replay keeps for scoring: mavins' estimates at the output rate, simulator truth on
//! receipt time, the autopilot's own attitude and position, and clock pairs ([`ScoredSample`]:
//! what scoring takes from a decoded sample, shared with the streaming scorer).

use crate::estimate::{Estimate, NavCovariance};
use crate::sample::{Sample, SampleData};
use nalgebra::{UnitQuaternion, Vector3};

#[derive(Debug, Clone, Copy)]
pub struct EstRow {
    pub t_us: u64,
    pub lat_rad: f64,
    pub lon_rad: f64,
    pub alt_msl_m: f64,
    pub vel_ned: Vector3<f64>,
    pub q_nb: UnitQuaternion<f64>,
    /// `q_nb`'s roll, pitch, yaw (rad), as [`Estimate::euler_rad`] gives them.
    pub euler_rad: (f64, f64, f64),
    pub cov: NavCovariance,
}

#[derive(Debug, Clone, Copy)]
pub struct TruthRow {
    pub rx_us: u64,
    pub lat_rad: f64,
    pub lon_rad: f64,
    pub alt_msl_m: f64,
    pub vel_ned: Vector3<f64>,
    pub q_nb: UnitQuaternion<f64>,
}

#[derive(Debug, Clone, Copy)]
pub struct AutopilotPos {
    pub t_us: u64,
    pub lat_rad: f64,
    pub lon_rad: f64,
    pub alt_msl_m: f64,
    pub vel_ned: Vector3<f64>,
}

#[derive(Debug, Clone, Default)]
pub struct Track {
    pub estimates: Vec<EstRow>,
    /// Truth with altitude and velocity (SIM_STATE, HIL_STATE_QUATERNION), receipt-time ordered.
    pub truth: Vec<TruthRow>,
    pub autopilot_attitude: Vec<(u64, UnitQuaternion<f64>)>,
    pub autopilot_position: Vec<AutopilotPos>,
    /// (autopilot µs, receipt µs) of IMU samples, for the clock fit.
    pub clock_pairs: Vec<(u64, u64)>,
    /// The score of a replay that scored on the fly ([`crate::report::score::ScoreStream`]):
    /// then the lists above stay empty and [`crate::report::score::score`] returns this.
    pub streamed: Option<crate::report::score::Score>,
}

impl EstRow {
    pub fn of(e: &Estimate) -> Self {
        Self::with_euler(e, e.euler_rad())
    }

    /// [`Self::of`] with the estimate's Euler angles already computed (the CSV row needs them too).
    pub fn with_euler(e: &Estimate, euler_rad: (f64, f64, f64)) -> Self {
        Self {
            t_us: e.t_us,
            lat_rad: e.lat_rad,
            lon_rad: e.lon_rad,
            alt_msl_m: e.alt_msl_m,
            vel_ned: e.vel_ned_mps,
            q_nb: e.q_nb,
            euler_rad,
            cov: e.cov,
        }
    }
}

/// What scoring takes from one decoded sample.
#[derive(Debug, Clone, Copy)]
pub enum ScoredSample {
    /// An IMU sample's (autopilot µs, receipt µs): a clock pair.
    ClockPair(u64, u64),
    /// Truth with altitude and velocity.
    Truth(TruthRow),
    /// The autopilot's own attitude at autopilot µs.
    Attitude(u64, UnitQuaternion<f64>),
    Position(AutopilotPos),
}

impl ScoredSample {
    #[inline]
    pub fn of(s: &Sample) -> Option<Self> {
        Some(match &s.data {
            SampleData::Imu(_) => Self::ClockPair(s.t_us, s.rx_us),
            // Truth without altitude (SIMSTATE) is skipped: SIM_STATE carries the same instant in full.
            SampleData::Truth(t)
                if t.alt_msl_m.is_finite() && t.vel_ned_mps.iter().all(|v| v.is_finite()) =>
            {
                Self::Truth(TruthRow {
                    rx_us: s.rx_us,
                    lat_rad: t.lat_rad,
                    lon_rad: t.lon_rad,
                    alt_msl_m: t.alt_msl_m,
                    vel_ned: t.vel_ned_mps,
                    q_nb: t.q_nb,
                })
            }
            SampleData::Attitude(a) => Self::Attitude(s.t_us, a.q_nb),
            SampleData::AutopilotPosition(p) => Self::Position(AutopilotPos {
                t_us: s.t_us,
                lat_rad: p.lat_rad,
                lon_rad: p.lon_rad,
                alt_msl_m: p.alt_msl_m,
                vel_ned: p.vel_ned_mps,
            }),
            _ => return None,
        })
    }
}

impl Track {
    pub fn add_estimate(&mut self, e: &Estimate) {
        self.estimates.push(EstRow::of(e));
    }

    pub fn add_sample(&mut self, s: &Sample) {
        match ScoredSample::of(s) {
            Some(ScoredSample::ClockPair(t, r)) => self.clock_pairs.push((t, r)),
            Some(ScoredSample::Truth(t))
                if self.truth.last().is_none_or(|l| l.rx_us <= t.rx_us) =>
            {
                self.truth.push(t);
            }
            Some(ScoredSample::Attitude(t, q)) => self.autopilot_attitude.push((t, q)),
            Some(ScoredSample::Position(p)) => self.autopilot_position.push(p),
            _ => {}
        }
    }
}
