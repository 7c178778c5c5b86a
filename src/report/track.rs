//! What a replay keeps for scoring: mavins' estimates at the output rate, simulator truth on
//! receipt time, the autopilot's own attitude and position, and clock pairs.

use crate::estimate::{Estimate, NavCovariance};
use crate::sample::{Sample, SampleData, Truth};
use nalgebra::{UnitQuaternion, Vector3};

#[derive(Debug, Clone, Copy)]
pub struct EstRow {
    pub t_us: u64,
    pub lat_rad: f64,
    pub lon_rad: f64,
    pub alt_msl_m: f64,
    pub vel_ned: Vector3<f64>,
    pub q_nb: UnitQuaternion<f64>,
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
}

impl From<&Estimate> for EstRow {
    fn from(e: &Estimate) -> Self {
        Self {
            t_us: e.t_us,
            lat_rad: e.lat_rad,
            lon_rad: e.lon_rad,
            alt_msl_m: e.alt_msl_m,
            vel_ned: e.vel_ned_mps,
            q_nb: e.q_nb,
            cov: e.cov,
        }
    }
}

impl TruthRow {
    /// The scoring row of a truth sample received at `rx_us` after `last_rx_us`; `None` for truth
    /// without altitude or velocity (SIMSTATE: SIM_STATE carries the same instant in full) and
    /// for truth out of receipt order.
    pub fn of(rx_us: u64, t: &Truth, last_rx_us: Option<u64>) -> Option<Self> {
        let usable = t.alt_msl_m.is_finite()
            && t.vel_ned_mps.iter().all(|v| v.is_finite())
            && last_rx_us.is_none_or(|l| l <= rx_us);
        usable.then_some(Self {
            rx_us,
            lat_rad: t.lat_rad,
            lon_rad: t.lon_rad,
            alt_msl_m: t.alt_msl_m,
            vel_ned: t.vel_ned_mps,
            q_nb: t.q_nb,
        })
    }
}

impl Track {
    pub fn add_estimate(&mut self, e: &Estimate) {
        self.estimates.push(EstRow::from(e));
    }

    pub fn add_sample(&mut self, s: &Sample) {
        match &s.data {
            SampleData::Imu(_) => self.clock_pairs.push((s.t_us, s.rx_us)),
            SampleData::Truth(t) => {
                if let Some(row) = TruthRow::of(s.rx_us, t, self.truth.last().map(|l| l.rx_us)) {
                    self.truth.push(row);
                }
            }
            SampleData::Attitude(a) => self.autopilot_attitude.push((s.t_us, a.q_nb)),
            SampleData::AutopilotPosition(p) => self.autopilot_position.push(AutopilotPos {
                t_us: s.t_us,
                lat_rad: p.lat_rad,
                lon_rad: p.lon_rad,
                alt_msl_m: p.alt_msl_m,
                vel_ned: p.vel_ned_mps,
            }),
            _ => {}
        }
    }
}
