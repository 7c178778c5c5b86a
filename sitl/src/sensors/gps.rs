//! GPS receiver: fixes at `rate_hz` on boot-time multiples of the fix interval; each fix reports
//! the truth from `lag_s` earlier (receiver latency) plus per-axis N/E/D errors (white noise and a
//! slowly wandering Gauss–Markov bias from [`crate::error_model`]), plus injected glitch and spoof
//! offsets; during a loss window the fix is empty (NO_FIX).

use nalgebra::Vector3;
use rand::Rng;

use crate::error_model::Triad;
use crate::faults::Faults;
use crate::geo;
use crate::truth::TruthModel;

#[derive(Debug, Clone, PartialEq)]
pub struct GpsModel {
    /// New fixes per second (5–10 Hz typical).
    pub rate_hz: f64,
    /// Age of the reported position at the fix time, s.
    pub lag_s: f64,
    /// Position errors N, E, D, m (sampled once per fix).
    pub position: Triad,
    /// Velocity errors N, E, D, m/s.
    pub velocity: Triad,
    /// MAVLink GPS_FIX_TYPE of a good fix (3 = 3D).
    pub fix_type: u8,
    pub satellites: u8,
    /// Reported 1-σ accuracies (GPS_RAW_INT h_acc, v_acc, vel_acc).
    pub h_acc_m: f64,
    pub v_acc_m: f64,
    pub vel_acc_mps: f64,
    /// Reported dilutions of precision (GPS_RAW_INT eph, epv).
    pub hdop: f64,
    pub vdop: f64,
}

impl Default for GpsModel {
    fn default() -> Self {
        Self {
            rate_hz: 5.0,
            lag_s: 0.0,
            position: Triad::default(),
            velocity: Triad::default(),
            fix_type: 3,
            satellites: 10,
            h_acc_m: 0.3,
            v_acc_m: 0.3,
            vel_acc_mps: 0.1,
            hdop: 1.21,
            vdop: 2.0,
        }
    }
}

/// A position/velocity solution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GpsSolution {
    pub lat_rad: f64,
    pub lon_rad: f64,
    /// Altitude above mean sea level, m.
    pub alt_msl_m: f64,
    /// Height above the WGS-84 ellipsoid, m.
    pub alt_ellipsoid_m: f64,
    pub vel_ned_mps: Vector3<f64>,
}

/// What the receiver outputs at `time_s` (boot s, the GPS_RAW_INT `time_usec`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GpsFix {
    pub time_s: f64,
    pub solution: Option<GpsSolution>,
}

impl GpsModel {
    pub fn interval_s(&self) -> f64 {
        1.0 / self.rate_hz.clamp(0.1, 50.0)
    }

    /// The fix at boot time `time_s`.
    pub fn fix<R: Rng + ?Sized>(
        &mut self,
        time_s: f64,
        truth: &TruthModel,
        faults: &Faults,
        rng: &mut R,
    ) -> GpsFix {
        let dt = self.interval_s();
        let t = truth.truth_at((time_s - self.lag_s).max(0.0));
        // Errors are drawn every fix, even when lost, so a loss does not reshuffle later noise.
        let mut err = self.position.measure(&Vector3::zeros(), dt, rng);
        let vel = self.velocity.measure(&t.vel_ned_mps, dt, rng);
        if faults.gps_lost(time_s) {
            return GpsFix {
                time_s,
                solution: None,
            };
        }
        let offset = faults.gps_offset_ne_m(time_s);
        err.x += offset.x;
        err.y += offset.y;
        let (m_lat, m_lon) = geo::metres_per_radian(t.lat_rad, t.alt_ellipsoid_m);
        GpsFix {
            time_s,
            solution: Some(GpsSolution {
                lat_rad: t.lat_rad + err.x / m_lat,
                lon_rad: t.lon_rad + err.y / m_lon,
                alt_msl_m: t.alt_msl_m - err.z,
                alt_ellipsoid_m: t.alt_ellipsoid_m - err.z,
                vel_ned_mps: vel,
            }),
        }
    }
}
