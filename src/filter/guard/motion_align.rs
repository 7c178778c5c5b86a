//! Alignment in motion: attitude and velocity when the vehicle is not still (the daemon started
//! in flight, a restart, an autopilot reboot in the air).
//!
//! Between two GPS fixes a and b about a second apart, the specific force integrated in the
//! body frame at a (the gyro carrying each sample's body axes back to a) must equal, in NED, the
//! velocity change minus gravity (Groves §5.6.3, "in-motion coarse alignment"; frames body FRD
//! and local NED, m/s):
//!   C_n,b(a) · u = w,   u = ∫ C_b(a),b(t) f_b dt,   w = v_b − v_a − g_n (t_b − t_a)
//! One vector pair fixes the tilt; the rotation about it comes from a second pair: the
//! magnetometer against the World Magnetic Model's field in NED, or, without a compass and when
//! fast enough, the body x axis against the GPS course (a fixed wing flies nose along track).
//! TRIAD (Black 1964; Shuster & Oh 1981) keeps the first pair exact:
//!   t1 = u/|u|, t2 = (u × s)/|u × s|, t3 = t1 × t2 (same in NED), C_n,b = [t1 t2 t3]_n [t1 t2 t3]_bᵀ
//! The attitude is then carried from a to now by the gyro, and the velocity from b to now by
//! the GPS-derived acceleration.

use crate::ins::rotation::quat_from_rotvec;
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use std::collections::VecDeque;

/// Span of the fix pair used, s: at least this long (the velocity difference's noise falls as
/// 1/Δt), and the latest pair that is.
const PAIR_MIN_S: f64 = 0.8;
/// IMU and fixes kept, µs.
const KEEP_US: u64 = 3_000_000;
/// At most this many IMU samples and fixes kept whatever their stamps say (3 s of a 1 kHz IMU;
/// 20 Hz fixes): stamps crowded into a short span (a forged or broken clock) cannot grow memory.
const MAX_IMU: usize = 3_000;
const MAX_FIXES: usize = 60;
/// Ground speed above which the course stands in for the heading without a compass, m/s
/// (a fixed wing's stall speed is well above; below it wind and crab dominate).
pub const COURSE_MIN_SPEED_MPS: f64 = 5.0;
/// Acceleration error beyond the velocity noise, m/s²: the unknown vertical acceleration
/// (GPS_RAW_INT has no vertical velocity) and the IMU/GPS timing mismatch over the pair.
const ACCEL_UNMODELLED_MPS2: f64 = 0.3;
/// 1-σ of a fixed wing's heading against its course (sideslip and wind crab), rad (10°).
const COURSE_HEADING_SD_RAD: f64 = 0.1745;

/// Which second vector set the heading.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HeadingSource {
    Compass,
    Course,
}

/// An attitude and velocity found in motion, with their 1-σ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionFix {
    /// Body → NED at `t_us`.
    pub q_nb: UnitQuaternion<f64>,
    /// NED velocity at `t_us`, m/s.
    pub v_ned: Vector3<f64>,
    /// The GPS-derived acceleration, NED m/s².
    pub accel_ned: Vector3<f64>,
    pub heading: HeadingSource,
    pub tilt_sd_rad: f64,
    pub yaw_sd_rad: f64,
    pub vel_sd_mps: f64,
}

#[derive(Debug, Clone, Default)]
pub struct MotionAligner {
    /// (time µs, gyro rad/s, specific force m/s²), body FRD.
    imu: VecDeque<(u64, Vector3<f64>, Vector3<f64>)>,
    /// (time of validity µs, NED velocity m/s, whether it has a vertical component).
    fixes: VecDeque<(u64, Vector3<f64>, bool)>,
}

impl MotionAligner {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn clear(&mut self) {
        self.imu.clear();
        self.fixes.clear();
    }

    pub fn push_imu(&mut self, t_us: u64, gyro: &Vector3<f64>, accel: &Vector3<f64>) {
        if self.imu.back().is_some_and(|&(t, _, _)| t >= t_us) {
            self.imu.clear();
        }
        self.imu.push_back((t_us, *gyro, *accel));
        while self.imu.len() > MAX_IMU
            || self
                .imu
                .front()
                .is_some_and(|&(t, _, _)| t + KEEP_US < t_us)
        {
            self.imu.pop_front();
        }
    }

    /// A GPS velocity at its time of validity (`has_vertical` false for speed/course fixes).
    pub fn push_fix(&mut self, t_valid_us: u64, v_ned: &Vector3<f64>, has_vertical: bool) {
        if !v_ned.iter().all(|v| v.is_finite()) {
            return;
        }
        if self.fixes.back().is_some_and(|&(t, _, _)| t >= t_valid_us) {
            self.fixes.clear();
        }
        self.fixes.push_back((t_valid_us, *v_ned, has_vertical));
        while self.fixes.len() > MAX_FIXES
            || self
                .fixes
                .front()
                .is_some_and(|&(t, _, _)| t + KEEP_US < t_valid_us)
        {
            self.fixes.pop_front();
        }
    }

    /// A fix's velocity (NED, or speed and course without a vertical part) at its time of
    /// validity.
    pub fn push_gps(&mut self, t_valid_us: u64, g: &crate::sample::Gps) {
        use crate::sample::GpsVelocity;
        match g.velocity {
            GpsVelocity::Ned(v) => self.push_fix(t_valid_us, &v, true),
            GpsVelocity::SpeedCourse {
                speed_mps,
                course_rad,
            } => {
                let v = Vector3::new(
                    speed_mps * course_rad.cos(),
                    speed_mps * course_rad.sin(),
                    0.0,
                );
                self.push_fix(t_valid_us, &v, false)
            }
            GpsVelocity::None => {}
        }
    }

    /// The latest GPS ground speed, m/s.
    pub fn speed_mps(&self) -> Option<f64> {
        self.fixes.back().map(|(_, v, _)| v.xy().norm())
    }

    /// Solve at IMU time `t_now_us` (the latest sample pushed). `mag` is the latest compass
    /// reading (body, any unit) with the model field in NED (same unit); `vel_sd` the GPS
    /// velocity 1-σ (m/s), `gravity` the local gravity (m/s², down).
    pub fn solve(
        &self,
        mag: Option<(Vector3<f64>, Vector3<f64>)>,
        vel_sd: f64,
        gravity: f64,
    ) -> Option<MotionFix> {
        let &(t_b, v_b, vert) = self.fixes.back()?;
        let &(t_a, v_a, _) = self
            .fixes
            .iter()
            .rev()
            .find(|(t, _, _)| t_b.saturating_sub(*t) as f64 * 1e-6 >= PAIR_MIN_S)?;
        let &(t_now, _, _) = self.imu.back()?;
        if self.imu.front()?.0 > t_a || t_now < t_b {
            return None;
        }
        // Body attitude relative to the body at t_a (maps body(t) vectors into body(t_a)), and
        // the specific force integrated in body(t_a) over [t_a, t_b] (rectangular, per sample).
        let mut q = UnitQuaternion::identity();
        let mut u = Vector3::zeros();
        let mut prev_t = t_a;
        for &(t, w, f) in self.imu.iter().filter(|(t, _, _)| *t > t_a) {
            let dt = (t - prev_t) as f64 * 1e-6;
            prev_t = t;
            q *= quat_from_rotvec(&(w * dt));
            if t <= t_b {
                u += q * f * dt;
            }
        }
        let span = (t_b - t_a) as f64 * 1e-6;
        let accel = (v_b - v_a) / span;
        let w = v_b - v_a - Vector3::new(0.0, 0.0, gravity) * span;
        let (s_b, s_n, heading) = match mag {
            Some((m_b, m_n)) => (q * m_b, m_n, HeadingSource::Compass),
            None if v_b.xy().norm() >= COURSE_MIN_SPEED_MPS => (
                q * Vector3::x(),
                Vector3::new(v_b.x, v_b.y, 0.0),
                HeadingSource::Course,
            ),
            None => return None,
        };
        let c_n_ba = triad(&u, &s_b, &w, &s_n)?;
        let c_nb = c_n_ba * q.to_rotation_matrix();
        let q_nb = UnitQuaternion::from_rotation_matrix(&c_nb);
        let extrapolate = (t_now - t_b) as f64 * 1e-6;
        let mut v_now = v_b + accel * extrapolate;
        if !vert {
            v_now.z = 0.0;
        }
        // Tilt error from the acceleration error: two velocity errors over the span, plus the
        // unmodelled part, against gravity (rad).
        let sigma_a = std::f64::consts::SQRT_2 * vel_sd / span + ACCEL_UNMODELLED_MPS2;
        let tilt_sd = (sigma_a / gravity).atan();
        let yaw_sd = match (heading, mag) {
            // A tilt error moves the compass heading by about δtilt · tan(inclination).
            (HeadingSource::Compass, Some((_, m_n))) => {
                let incl = m_n.z.atan2(m_n.xy().norm()).abs().min(1.4);
                tilt_sd * incl.tan()
            }
            _ => COURSE_HEADING_SD_RAD,
        };
        // Velocity: the fix's noise, the acceleration over the extrapolation, and the unknown
        // vertical velocity of a speed/course fix (1 m/s).
        let vel_sd_now =
            (vel_sd * vel_sd + (sigma_a * extrapolate).powi(2) + if vert { 0.0 } else { 1.0 })
                .sqrt();
        Some(MotionFix {
            q_nb,
            v_ned: v_now,
            accel_ned: accel,
            heading,
            tilt_sd_rad: tilt_sd,
            yaw_sd_rad: yaw_sd,
            vel_sd_mps: vel_sd_now,
        })
    }
}

/// TRIAD: the rotation C (body → NED) with C b1 = n1 exactly (directions) and C b2 as close to
/// n2 as that allows; `None` when a pair is degenerate (parallel or zero vectors).
pub fn triad(
    b1: &Vector3<f64>,
    b2: &Vector3<f64>,
    n1: &Vector3<f64>,
    n2: &Vector3<f64>,
) -> Option<Rotation3<f64>> {
    let frame = |v1: &Vector3<f64>, v2: &Vector3<f64>| -> Option<Matrix3<f64>> {
        let t1 = v1.try_normalize(1e-9)?;
        let t2 = v1
            .cross(v2)
            .try_normalize(1e-9 * v1.norm() * v2.norm().max(1e-300))?;
        let t3 = t1.cross(&t2);
        Some(Matrix3::from_columns(&[t1, t2, t3]))
    };
    let mb = frame(b1, b2)?;
    let mn = frame(n1, n2)?;
    let c = mn * mb.transpose();
    c.iter()
        .all(|x| x.is_finite())
        .then(|| Rotation3::from_matrix_unchecked(c))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ins::rotation::quat_from_euler;

    #[test]
    fn stamps_crowded_into_a_short_span_do_not_grow_memory() {
        // A forged clock that advances 1 µs per sample: 3 s of "time" never passes.
        let mut a = MotionAligner::new();
        let z = Vector3::zeros();
        for k in 0..50_000u64 {
            a.push_imu(1_000 + k, &z, &z);
            a.push_fix(1_000 + k, &z, true);
        }
        assert_eq!(a.imu.len(), MAX_IMU);
        assert_eq!(a.fixes.len(), MAX_FIXES);
    }

    #[test]
    fn triad_recovers_a_rotation_from_two_vectors() {
        let q = quat_from_euler(0.3, -0.2, 2.0);
        let (n1, n2) = (Vector3::new(1.0, -2.0, -9.0), Vector3::new(0.2, 0.05, 0.5));
        let c = triad(&(q.inverse() * n1), &(q.inverse() * n2), &n1, &n2).expect("solvable");
        let err = (c.matrix() - q.to_rotation_matrix().matrix()).abs().max();
        assert!(err < 1e-12, "{err}");
        assert!(triad(&n1, &n1, &n1, &n2).is_none());
    }

    /// A banked turn: constant speed 20 m/s on a 100 m radius circle, nose along track, the
    /// specific force tilted 22° from the vertical; no compass, heading from the course.
    #[test]
    fn a_banked_turn_is_aligned_from_gps_and_course() {
        let (g, speed, radius): (f64, f64, f64) = (9.8, 20.0, 100.0);
        let omega = speed / radius;
        let bank = (speed * omega / g).atan();
        let mut al = MotionAligner::new();
        let truth = |t: f64| {
            let psi = omega * t;
            let v = Vector3::new(speed * psi.cos(), speed * psi.sin(), 0.0);
            (quat_from_euler(bank, 0.0, psi), v)
        };
        let mut fix = None;
        for k in 0..=400u64 {
            let t = k as f64 * 0.005;
            let (q, v) = truth(t);
            // Centripetal acceleration towards the centre (to the right of the track).
            let a_n = Vector3::new(-v.y, v.x, 0.0) * omega;
            let f_b = q.inverse() * (a_n - Vector3::new(0.0, 0.0, g));
            let w_b = q.inverse() * Vector3::new(0.0, 0.0, omega);
            al.push_imu(k * 5000, &w_b, &f_b);
            if k % 40 == 0 {
                al.push_fix(k * 5000, &v, true);
            }
            if let Some(f) = al.solve(None, 0.1, g) {
                fix = Some((t, f));
            }
        }
        let (t, f) = fix.expect("aligned");
        let (q, v) = truth(t);
        let err = crate::ins::rotation::rotvec_from_quat(&(q * f.q_nb.inverse())).norm();
        assert_eq!(f.heading, HeadingSource::Course);
        // The rectangular integration over the turn leaves well under a degree.
        assert!(
            err.to_degrees() < 1.0,
            "attitude error {} deg",
            err.to_degrees()
        );
        assert!((f.v_ned - v).norm() < 0.5, "{:?} vs {v:?}", f.v_ned);
        assert!(3.0 * f.tilt_sd_rad > err);
    }
}
