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
/// At most this many IMU samples, fixes and compass samples kept whatever their stamps say (3 s
/// of a 1 kHz IMU; 20 Hz fixes; a 100 Hz compass): stamps crowded into a short span (a forged or
/// broken clock) cannot grow memory.
const MAX_IMU: usize = 3_000;
const MAX_FIXES: usize = 60;
const MAX_MAGS: usize = 300;
/// Ground speed above which the course stands in for the heading without a compass, m/s
/// (a fixed wing's stall speed is well above; below it wind and crab dominate).
pub const COURSE_MIN_SPEED_MPS: f64 = 5.0;
/// Acceleration error beyond those modelled below, m/s²: the rectangular integration of the
/// specific force and vibration aliasing over the pair (a tenth of the 1 m/s² a multicopter's
/// vibration reaches; the simulator's banked-turn unit test leaves 0.02).
const ACCEL_UNMODELLED_MPS2: f64 = 0.1;
/// 1-σ of a fixed wing's heading against its course (sideslip and wind crab), rad (10°).
const COURSE_HEADING_SD_RAD: f64 = 0.1745;
/// Span at each end of the pair over which the specific force is averaged to measure the
/// change of acceleration across the pair (the timing term), µs: a few IMU samples at 200 Hz+.
const END_SPAN_US: u64 = 50_000;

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
    /// The GPS-derived acceleration, NED m/s² (its vertical part from the specific force's
    /// magnitude when the fixes have no vertical velocity).
    pub accel_ned: Vector3<f64>,
    pub heading: HeadingSource,
    pub tilt_sd_rad: f64,
    pub yaw_sd_rad: f64,
    pub vel_sd_mps: f64,
}

/// What the solution's covariance is built from (1-σ each).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionPriors {
    /// GPS velocity noise per axis, m/s.
    pub vel_sd_mps: f64,
    /// Uncertainty of the fixes' time of validity against the IMU's, s.
    pub timing_sd_s: f64,
    /// Accelerometer bias, m/s² per axis.
    pub accel_bias_sd_mps2: f64,
    /// One compass sample's heading noise, rad (used when the spread cannot be measured).
    pub mag_heading_sd_rad: f64,
    /// Compass offset left after calibration, gauss per axis.
    pub mag_bias_sd_gauss: f64,
    /// Local gravity, m/s² (down).
    pub gravity_mps2: f64,
}

#[derive(Debug, Clone, Default)]
pub struct MotionAligner {
    /// (time µs, gyro rad/s, specific force m/s²), body FRD.
    imu: VecDeque<(u64, Vector3<f64>, Vector3<f64>)>,
    /// (time of validity µs, NED velocity m/s, whether it has a vertical component).
    fixes: VecDeque<(u64, Vector3<f64>, bool)>,
    /// (time of validity µs, compass field body FRD, any unit).
    mags: VecDeque<(u64, Vector3<f64>)>,
}

/// Push onto a time-ordered window: a stamp going back starts it over; at most `max` entries
/// and `KEEP_US` of time are kept.
fn push_window<T>(q: &mut VecDeque<(u64, T)>, t_us: u64, item: T, max: usize) {
    if q.back().is_some_and(|(t, _)| *t >= t_us) {
        q.clear();
    }
    q.push_back((t_us, item));
    while q.len() > max || q.front().is_some_and(|(t, _)| t + KEEP_US < t_us) {
        q.pop_front();
    }
}

impl MotionAligner {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn clear(&mut self) {
        self.imu.clear();
        self.fixes.clear();
        self.mags.clear();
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

    /// A compass sample (body FRD, any unit) at its time of validity.
    pub fn push_mag(&mut self, t_valid_us: u64, m_b: &Vector3<f64>) {
        if m_b.iter().all(|v| v.is_finite()) {
            push_window(&mut self.mags, t_valid_us, *m_b, MAX_MAGS);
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
    /// reading (body, any unit) with the model field in NED (same unit): the compass samples
    /// pushed over the pair are used instead when there are any. `p` sets the covariance.
    pub fn solve(
        &self,
        mag: Option<(Vector3<f64>, Vector3<f64>)>,
        p: &MotionPriors,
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
        // Compass samples over the window are carried into body(t_a) by the same rotation
        // (each at its own time: no lag from a stale reading while the vehicle turns).
        let mut q = UnitQuaternion::identity();
        let mut u = Vector3::zeros();
        let mut prev_t = t_a;
        let (mut f_start, mut n_start) = (Vector3::zeros(), 0usize);
        let (mut f_end, mut n_end) = (Vector3::zeros(), 0usize);
        let mut mags = self.mags.iter().skip_while(|(t, _)| *t <= t_a).peekable();
        let mut m_rot: Vec<Vector3<f64>> = Vec::new();
        for &(t, w, f) in self.imu.iter().filter(|(t, _, _)| *t > t_a) {
            let dt = (t - prev_t) as f64 * 1e-6;
            prev_t = t;
            q *= quat_from_rotvec(&(w * dt));
            while let Some((_, m)) = mags.next_if(|(tm, _)| *tm <= t) {
                m_rot.push(q * m);
            }
            if t <= t_b {
                let f_a = q * f;
                u += f_a * dt;
                if t <= t_a + END_SPAN_US {
                    f_start += f_a;
                    n_start += 1;
                }
                if t + END_SPAN_US >= t_b {
                    f_end += f_a;
                    n_end += 1;
                }
            }
        }
        let span = (t_b - t_a) as f64 * 1e-6;
        let mut w = v_b - v_a - Vector3::new(0.0, 0.0, p.gravity_mps2) * span;
        // Without a vertical velocity the vertical velocity change is unknown; the rotation
        // keeps lengths, |w| = |u|, which fixes it (the specific force points up in flight:
        // w_z < 0).
        if !vert {
            w.z = -(u.norm_squared() - w.xy().norm_squared()).max(0.0).sqrt();
        }
        let accel = (w + Vector3::new(0.0, 0.0, p.gravity_mps2) * span) / span;
        let m_mean =
            (!m_rot.is_empty()).then(|| m_rot.iter().sum::<Vector3<f64>>() / m_rot.len() as f64);
        let (s_b, s_n, heading) = match (m_mean, mag) {
            (Some(m), Some((_, m_n))) => (m, m_n, HeadingSource::Compass),
            (None, Some((m_b, m_n))) => (q * m_b, m_n, HeadingSource::Compass),
            (_, None) if v_b.xy().norm() >= COURSE_MIN_SPEED_MPS => (
                q * Vector3::x(),
                Vector3::new(v_b.x, v_b.y, 0.0),
                HeadingSource::Course,
            ),
            _ => return None,
        };
        let c_n_ba = triad(&u, &s_b, &w, &s_n)?;
        let c_nb = c_n_ba * q.to_rotation_matrix();
        let q_nb = UnitQuaternion::from_rotation_matrix(&c_nb);
        let extrapolate = (t_now - t_b) as f64 * 1e-6;
        let mut v_now = v_b + accel * extrapolate;
        if !vert {
            v_now.z = 0.0;
        }
        // Error of the mean acceleration per axis (m/s², NED): two velocity errors over the
        // span; a timing error δt of the fixes against the IMU shifts the velocity difference
        // by the change of acceleration across the pair times δt (|Δa| measured by the IMU:
        // the specific force at both ends in body(t_a) differs by C_ba,n Δa, whose length is
        // |Δa|); the accelerometer bias; the unmodelled rest.
        let jerk_term = match (n_start, n_end) {
            (0, _) | (_, 0) => 0.0,
            _ => (f_end / n_end as f64 - f_start / n_start as f64).norm() * p.timing_sd_s / span,
        };
        let sigma_h = (2.0 * (p.vel_sd_mps / span).powi(2)
            + jerk_term.powi(2)
            + p.accel_bias_sd_mps2.powi(2)
            + ACCEL_UNMODELLED_MPS2.powi(2))
        .sqrt();
        // The vertical part solved from |u|: δw_z ≈ (|u| δ|u| − w_h·δw_h) / |w_z| (per unit
        // span), δ|u| the accelerometer bias along the force.
        let f_mean = (u.norm() / span).max(1e-3);
        let sigma_v = if vert {
            sigma_h
        } else {
            let fz = (w.z.abs() / span).max(0.1 * p.gravity_mps2);
            (f_mean * p.accel_bias_sd_mps2 + accel.xy().norm() * sigma_h) / fz
                + ACCEL_UNMODELLED_MPS2
        };
        // Tilt: the direction error of w, against the mean specific force (rad).
        let tilt_sd = (sigma_h * sigma_h + sigma_v * sigma_v).sqrt().atan2(f_mean);
        let yaw_sd = match (heading, mag) {
            (HeadingSource::Compass, Some((_, m_n))) => {
                // A tilt error moves the compass heading by about δtilt · tan(inclination);
                // the compass noise averages over the samples used (their spread about the
                // mean, measured in the plane normal to the force); the offset left after
                // calibration against the horizontal field.
                let incl = m_n.z.atan2(m_n.xy().norm()).abs().min(1.4);
                let h = m_n.xy().norm().max(1e-6);
                let scale = m_n.norm() / s_b.norm().max(1e-12);
                let noise = match heading_spread(&u, &s_b, &m_rot) {
                    Some(sd) => sd / (m_rot.len() as f64).sqrt(),
                    None => p.mag_heading_sd_rad,
                };
                let offset = p.mag_bias_sd_gauss * scale.min(1e3) / h;
                ((tilt_sd * incl.tan()).powi(2) + noise * noise + offset * offset).sqrt()
            }
            _ => COURSE_HEADING_SD_RAD,
        };
        // Velocity: the fix's noise, the acceleration over the extrapolation, and the unknown
        // vertical velocity of a speed/course fix (1 m/s).
        let vel_sd_now =
            (p.vel_sd_mps.powi(2) + (sigma_h * extrapolate).powi(2) + if vert { 0.0 } else { 1.0 })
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

/// Spread (1-σ, rad) of the compass samples' directions about their mean, in the plane normal
/// to the force `u` (the spread of the heading each gives); `None` with fewer than 3 samples.
fn heading_spread(u: &Vector3<f64>, mean: &Vector3<f64>, samples: &[Vector3<f64>]) -> Option<f64> {
    if samples.len() < 3 {
        return None;
    }
    let n = u.try_normalize(1e-9)?;
    let e1 = (mean - n * n.dot(mean)).try_normalize(1e-12)?;
    let e2 = n.cross(&e1);
    let ss: f64 = samples
        .iter()
        .map(|m| e2.dot(m).atan2(e1.dot(m)).powi(2))
        .sum();
    Some((ss / (samples.len() - 1) as f64).sqrt())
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

    fn priors(g: f64) -> MotionPriors {
        MotionPriors {
            vel_sd_mps: 0.1,
            timing_sd_s: 0.03,
            accel_bias_sd_mps2: 0.05,
            mag_heading_sd_rad: 0.05,
            mag_bias_sd_gauss: 0.005,
            gravity_mps2: g,
        }
    }

    #[test]
    fn stamps_crowded_into_a_short_span_do_not_grow_memory() {
        // A forged clock that advances 1 µs per sample: 3 s of "time" never passes.
        let mut a = MotionAligner::new();
        let z = Vector3::zeros();
        for k in 0..50_000u64 {
            a.push_imu(1_000 + k, &z, &z);
            a.push_fix(1_000 + k, &z, true);
            a.push_mag(1_000 + k, &z);
        }
        assert_eq!(a.imu.len(), MAX_IMU);
        assert_eq!(a.fixes.len(), MAX_FIXES);
        assert_eq!(a.mags.len(), MAX_MAGS);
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
            if let Some(f) = al.solve(None, &priors(g)) {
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

    /// A climbing turn seen through speed/course fixes (no vertical velocity): the vertical
    /// acceleration (1.5 m/s² up, unknown to the fixes) is solved from the specific force's
    /// length; taken as zero it would tilt the solution by atan(1.5 / 9.8) ≈ 8.7°. The compass
    /// samples over the pair set the heading.
    #[test]
    fn a_climbing_turn_without_vertical_velocity_keeps_its_tilt() {
        let (g, speed, radius, climb_acc): (f64, f64, f64, f64) = (9.8, 15.0, 80.0, 1.5);
        let omega = speed / radius;
        let bank = (speed * omega / g).atan();
        let field_n = Vector3::new(0.18, -0.04, 0.5);
        let truth = |t: f64| {
            let psi = omega * t;
            let v = Vector3::new(speed * psi.cos(), speed * psi.sin(), -climb_acc * t);
            (quat_from_euler(bank, 0.05, psi), v)
        };
        let mut al = MotionAligner::new();
        let mut fix = None;
        for k in 0..=400u64 {
            let t = k as f64 * 0.005;
            let (q, v) = truth(t);
            let a_n = Vector3::new(-v.y, v.x, 0.0) * omega + Vector3::new(0.0, 0.0, -climb_acc);
            let f_b = q.inverse() * (a_n - Vector3::new(0.0, 0.0, g));
            let w_b = q.inverse() * Vector3::new(0.0, 0.0, omega);
            al.push_imu(k * 5000, &w_b, &f_b);
            if k % 4 == 0 {
                al.push_mag(k * 5000, &(q.inverse() * field_n));
            }
            if k % 40 == 0 {
                al.push_fix(k * 5000, &Vector3::new(v.x, v.y, 0.0), false);
            }
            let m = Some((q.inverse() * field_n, field_n));
            if let Some(f) = al.solve(m, &priors(g)) {
                fix = Some((t, f));
            }
        }
        let (t, f) = fix.expect("aligned");
        let (q, _) = truth(t);
        let err = crate::ins::rotation::rotvec_from_quat(&(q * f.q_nb.inverse()));
        let tilt = err.xy().norm().to_degrees();
        assert_eq!(f.heading, HeadingSource::Compass);
        assert!(tilt < 1.0, "tilt error {tilt} deg");
        assert!(
            err.z.abs().to_degrees() < 1.0,
            "yaw error {}",
            err.z.to_degrees()
        );
        assert!((f.accel_ned.z + climb_acc).abs() < 0.1, "{:?}", f.accel_ned);
        assert!(3.0 * f.tilt_sd_rad > err.xy().norm());
    }
}
