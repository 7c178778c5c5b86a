//! Scoring against simulator truth: the errors of mavins' estimates and of the autopilot's own
//! (ATTITUDE, GLOBAL_POSITION_INT), RMSE airborne and over the whole log, the fraction of time
//! truth lies inside mavins' 3-σ bounds, and the average NEES against χ² bounds.
//!
//! Truth has no autopilot timestamp: it is placed on receipt time and every estimate's
//! autopilot time is mapped to receipt time with `ClockFit`, then truth is interpolated there.
//! Errors: position as the NED offset of the estimate from truth (m); velocity NED (m/s);
//! attitude as δθ = rotvec(q_true ⊗ q̂⁻¹) about NED axes (rad) for NEES and coverage, and as
//! wrapped Euler-angle differences (deg) for the RMSE table.

use super::clock::ClockFit;
use super::track::{Track, TruthRow};
use crate::ins::earth::ned_offset;
use crate::ins::rotation::{rotvec_from_quat, wrap_pi};
use crate::kalman::chi2;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use std::fmt::Write as _;

/// Errors of one estimate against truth.
#[derive(Debug, Clone, Copy, Default)]
struct ErrRow {
    airborne: bool,
    roll: f64,
    pitch: f64,
    yaw: f64,
    horiz: f64,
    vert: f64,
    vel_h: f64,
    vel_d: f64,
}

/// Root-mean-square errors: roll, pitch, yaw (deg), horizontal, vertical (m), horizontal and
/// down velocity (m/s). NaN where a quantity is unavailable.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Rmse {
    pub n: usize,
    pub values: [f64; 7],
}

pub const RMSE_COLUMNS: [&str; 7] = ["roll", "pitch", "yaw", "horiz", "vert", "vel_h", "vel_d"];

impl Rmse {
    fn of(rows: &[ErrRow], airborne_only: bool) -> Self {
        let mut sum = [0.0; 7];
        let mut cnt = [0usize; 7];
        let mut n = 0;
        for r in rows.iter().filter(|r| r.airborne || !airborne_only) {
            n += 1;
            let v = [r.roll, r.pitch, r.yaw, r.horiz, r.vert, r.vel_h, r.vel_d];
            for i in 0..7 {
                if v[i].is_finite() {
                    sum[i] += v[i] * v[i];
                    cnt[i] += 1;
                }
            }
        }
        let mut values = [f64::NAN; 7];
        for i in 0..7 {
            if cnt[i] > 0 {
                values[i] = (sum[i] / cnt[i] as f64).sqrt();
            }
        }
        Self { n, values }
    }
}

/// Consistency of mavins' covariance over the airborne samples.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Consistency {
    pub n: usize,
    /// Fraction of samples with every component of the group inside ±3σ: position, velocity, attitude.
    pub within_3sigma: [f64; 3],
    /// Mean NEES of each 3-dof group (χ²₃ has mean 3).
    pub mean_nees: [f64; 3],
    /// Fraction of samples whose NEES is below the χ²₃ 97.5 % point.
    pub nees_below_975: [f64; 3],
}

/// The full comparison for one log.
#[derive(Debug, Clone, PartialEq)]
pub struct Score {
    pub mavins_airborne: Rmse,
    pub mavins_whole: Rmse,
    pub autopilot_airborne: Rmse,
    pub autopilot_whole: Rmse,
    pub consistency: Consistency,
    pub airborne_s: f64,
    /// Largest airborne horizontal position error of mavins, m.
    pub max_horiz_airborne_m: f64,
    pub clock: ClockFit,
}

/// Interpolate truth at receipt time `rx` (µs); `None` outside the truth record.
fn truth_at(truth: &[TruthRow], rx: f64) -> Option<TruthRow> {
    // Truth comes at ~50–100 Hz: a hole longer than 0.5 s is not interpolated across.
    truth_at_within(truth, rx, 5e5)
}

/// Interpolate truth at receipt time `rx` (µs) between rows at most `max_span_us` apart.
pub(crate) fn truth_at_within(truth: &[TruthRow], rx: f64, max_span_us: f64) -> Option<TruthRow> {
    let idx = truth.partition_point(|t| (t.rx_us as f64) <= rx);
    if idx == 0 || idx >= truth.len() {
        return None;
    }
    let (a, b) = (&truth[idx - 1], &truth[idx]);
    let span = (b.rx_us - a.rx_us) as f64;
    if span > max_span_us {
        return None;
    }
    let w = if span > 0.0 {
        (rx - a.rx_us as f64) / span
    } else {
        0.0
    };
    Some(TruthRow {
        rx_us: rx as u64,
        lat_rad: a.lat_rad + w * (b.lat_rad - a.lat_rad),
        lon_rad: a.lon_rad + w * (b.lon_rad - a.lon_rad),
        alt_msl_m: a.alt_msl_m + w * (b.alt_msl_m - a.alt_msl_m),
        vel_ned: a.vel_ned + (b.vel_ned - a.vel_ned) * w,
        q_nb: a.q_nb.slerp(&b.q_nb, w),
    })
}

/// Position error (the estimate's NED offset from truth, m) and velocity error (NED, m/s).
fn pos_vel_errors(
    t: &TruthRow,
    lat_rad: f64,
    lon_rad: f64,
    alt_msl_m: f64,
    vel_ned: &Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let dp = ned_offset(
        (t.lat_rad, t.lon_rad, t.alt_msl_m),
        lat_rad,
        lon_rad,
        alt_msl_m,
    );
    (dp, vel_ned - t.vel_ned)
}

fn euler_errors(q_est: &UnitQuaternion<f64>, q_true: &UnitQuaternion<f64>) -> (f64, f64, f64) {
    let (r1, p1, y1) = q_est.euler_angles();
    let (r0, p0, y0) = q_true.euler_angles();
    (
        wrap_pi(r1 - r0).to_degrees(),
        wrap_pi(p1 - p0).to_degrees(),
        wrap_pi(y1 - y0).to_degrees(),
    )
}

/// Height above the first truth sample (m) beyond which, or ground speed (m/s) beyond which,
/// the vehicle counts as airborne.
const AIRBORNE_HEIGHT_M: f64 = 0.5;
const AIRBORNE_SPEED_MPS: f64 = 1.0;

fn airborne(t: &TruthRow, ground_alt: f64) -> bool {
    let h = t.alt_msl_m - ground_alt;
    let speed = (t.vel_ned.x.powi(2) + t.vel_ned.y.powi(2)).sqrt();
    h > AIRBORNE_HEIGHT_M || (speed.is_finite() && speed > AIRBORNE_SPEED_MPS)
}

/// Score a track; `None` when it holds no truth or no clock pairs.
pub fn score(track: &Track) -> Option<Score> {
    let clock = ClockFit::fit(&track.clock_pairs)?;
    let truth = &track.truth;
    let ground_alt = truth.first()?.alt_msl_m;
    let mut rows = Vec::with_capacity(track.estimates.len());
    let mut cons_n = 0usize;
    let mut within = [0usize; 3];
    let mut nees_sum = [0.0; 3];
    let mut nees_ok = [0usize; 3];
    let nees_975 = chi2::quantile(0.975, 3.0);
    let mut airborne_samples = 0usize;
    for e in &track.estimates {
        let Some(t) = truth_at(truth, clock.rx_of(e.t_us)) else {
            continue;
        };
        let air = airborne(&t, ground_alt);
        let (dp, dv) = pos_vel_errors(&t, e.lat_rad, e.lon_rad, e.alt_msl_m, &e.vel_ned);
        let dth = rotvec_from_quat(&(t.q_nb * e.q_nb.inverse()));
        let (roll, pitch, yaw) = euler_errors(&e.q_nb, &t.q_nb);
        rows.push(ErrRow {
            airborne: air,
            roll,
            pitch,
            yaw,
            horiz: (dp.x * dp.x + dp.y * dp.y).sqrt(),
            vert: dp.z,
            vel_h: (dv.x * dv.x + dv.y * dv.y).sqrt(),
            vel_d: dv.z,
        });
        if !air {
            continue;
        }
        airborne_samples += 1;
        // Error of the estimate = truth − estimate (the filter's sign convention).
        let groups: [Vector3<f64>; 3] = [-dp, -dv, dth];
        if groups.iter().any(|g| !g.iter().all(|v| v.is_finite())) {
            continue;
        }
        cons_n += 1;
        for (gi, err) in groups.iter().enumerate() {
            let p: Matrix3<f64> = e.cov.fixed_view::<3, 3>(3 * gi, 3 * gi).into_owned();
            let inside = (0..3).all(|i| err[i].abs() <= 3.0 * p[(i, i)].max(0.0).sqrt());
            within[gi] += inside as usize;
            if let Some(inv) = p.try_inverse() {
                let nees = (err.transpose() * inv * err)[(0, 0)];
                nees_sum[gi] += nees;
                nees_ok[gi] += (nees <= nees_975) as usize;
            }
        }
    }
    let ap = autopilot_rows(track, &clock, ground_alt);
    let max_horiz_airborne_m = rows
        .iter()
        .filter(|r| r.airborne)
        .map(|r| r.horiz)
        .fold(f64::NAN, f64::max);
    let frac = |k: usize| {
        if cons_n > 0 {
            k as f64 / cons_n as f64
        } else {
            f64::NAN
        }
    };
    let period_s = if track.estimates.len() > 1 {
        let first = track.estimates.first().map(|e| e.t_us).unwrap_or(0);
        let last = track.estimates.last().map(|e| e.t_us).unwrap_or(0);
        (last - first) as f64 * 1e-6 / (track.estimates.len() - 1) as f64
    } else {
        0.0
    };
    Some(Score {
        mavins_airborne: Rmse::of(&rows, true),
        mavins_whole: Rmse::of(&rows, false),
        autopilot_airborne: Rmse::of(&ap, true),
        autopilot_whole: Rmse::of(&ap, false),
        consistency: Consistency {
            n: cons_n,
            within_3sigma: [frac(within[0]), frac(within[1]), frac(within[2])],
            mean_nees: [0, 1, 2].map(|i| {
                if cons_n > 0 {
                    nees_sum[i] / cons_n as f64
                } else {
                    f64::NAN
                }
            }),
            nees_below_975: [frac(nees_ok[0]), frac(nees_ok[1]), frac(nees_ok[2])],
        },
        airborne_s: airborne_samples as f64 * period_s,
        max_horiz_airborne_m,
        clock,
    })
}

/// Errors of the autopilot's own estimate: ATTITUDE for attitude, GLOBAL_POSITION_INT for
/// position and velocity, each at its own time.
fn autopilot_rows(track: &Track, clock: &ClockFit, ground_alt: f64) -> Vec<ErrRow> {
    let mut rows = Vec::new();
    for (t_us, q) in &track.autopilot_attitude {
        if let Some(t) = truth_at(&track.truth, clock.rx_of(*t_us)) {
            let (roll, pitch, yaw) = euler_errors(q, &t.q_nb);
            rows.push(ErrRow {
                airborne: airborne(&t, ground_alt),
                roll,
                pitch,
                yaw,
                horiz: f64::NAN,
                vert: f64::NAN,
                vel_h: f64::NAN,
                vel_d: f64::NAN,
            });
        }
    }
    for p in &track.autopilot_position {
        // GLOBAL_POSITION_INT is all zeros before the autopilot has an origin.
        if p.lat_rad == 0.0 && p.lon_rad == 0.0 {
            continue;
        }
        if let Some(t) = truth_at(&track.truth, clock.rx_of(p.t_us)) {
            let (dp, dv) = pos_vel_errors(&t, p.lat_rad, p.lon_rad, p.alt_msl_m, &p.vel_ned);
            rows.push(ErrRow {
                airborne: airborne(&t, ground_alt),
                roll: f64::NAN,
                pitch: f64::NAN,
                yaw: f64::NAN,
                horiz: (dp.x * dp.x + dp.y * dp.y).sqrt(),
                vert: dp.z,
                vel_h: (dv.x * dv.x + dv.y * dv.y).sqrt(),
                vel_d: dv.z,
            });
        }
    }
    rows
}

impl Score {
    /// The summary table: mavins and the autopilot side by side, airborne and whole log.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "RMSE against truth (attitude deg, position m, velocity m/s); airborne {:.0} s",
            self.airborne_s
        );
        let _ = writeln!(
            s,
            "{:<22} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7}",
            "", "roll", "pitch", "yaw", "horiz", "vert", "vel_h", "vel_d"
        );
        for (name, r) in [
            ("mavins airborne", &self.mavins_airborne),
            ("autopilot airborne", &self.autopilot_airborne),
            ("mavins whole log", &self.mavins_whole),
            ("autopilot whole log", &self.autopilot_whole),
        ] {
            let _ = write!(s, "{name:<22}");
            for v in r.values {
                let _ = write!(s, " {v:>7.3}");
            }
            let _ = writeln!(s);
        }
        let c = &self.consistency;
        let _ = writeln!(
            s,
            "truth within mavins 3-sigma (airborne): position {:.1} %, velocity {:.1} %, attitude {:.1} %",
            100.0 * c.within_3sigma[0],
            100.0 * c.within_3sigma[1],
            100.0 * c.within_3sigma[2]
        );
        let _ = writeln!(
            s,
            "mean NEES (3 dof, chi-square mean 3): position {:.2}, velocity {:.2}, attitude {:.2}; below chi2(3) 97.5 % point: {:.1} %, {:.1} %, {:.1} %",
            c.mean_nees[0],
            c.mean_nees[1],
            c.mean_nees[2],
            100.0 * c.nees_below_975[0],
            100.0 * c.nees_below_975[1],
            100.0 * c.nees_below_975[2]
        );
        s
    }
}
