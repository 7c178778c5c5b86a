//! Scoring against simulator truth: the errors of mavins' estimates and of the autopilot's own
//! (ATTITUDE, GLOBAL_POSITION_INT), RMSE airborne and over the whole log, the fraction of time
//! truth lies inside mavins' 3-σ bounds, and the average NEES against χ² bounds.
//!
//! Truth has no autopilot timestamp: it is placed on receipt time and every estimate's
//! autopilot time is mapped to receipt time with `ClockFit`, then truth is interpolated there.
//! [`ScoreStream`] does it on the fly with running sums (a replay's memory does not grow with the
//! log); [`score`] feeds a whole [`Track`] through it.
//! Errors: position as the NED offset of the estimate from truth (m); velocity NED (m/s);
//! attitude as δθ = rotvec(q_true ⊗ q̂⁻¹) about NED axes (rad) for NEES and coverage, and as
//! wrapped Euler-angle differences (deg) for the RMSE table.

use super::clock::{ClockFit, ClockLine, ClockSums};
use super::track::{AutopilotPos, EstRow, ScoredSample, Track, TruthRow};
use crate::ins::earth::ned_offset;
use crate::ins::rotation::{rotvec_from_quat, wrap_pi};
use crate::kalman::chi2;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use std::collections::VecDeque;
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

/// Running sums behind one [`Rmse`]: squares of the finite errors per column, in arrival order.
#[derive(Debug, Clone, Copy, Default)]
struct RmseSums {
    n: usize,
    sum: [f64; 7],
    cnt: [usize; 7],
}

impl RmseSums {
    fn add(&mut self, r: &ErrRow) {
        self.n += 1;
        let v = [r.roll, r.pitch, r.yaw, r.horiz, r.vert, r.vel_h, r.vel_d];
        for ((x, sum), cnt) in v.iter().zip(&mut self.sum).zip(&mut self.cnt) {
            if x.is_finite() {
                *sum += x * x;
                *cnt += 1;
            }
        }
    }

    fn rmse(&self) -> Rmse {
        let mut values = [f64::NAN; 7];
        for ((v, sum), cnt) in values.iter_mut().zip(self.sum).zip(self.cnt) {
            if cnt > 0 {
                *v = (sum / cnt as f64).sqrt();
            }
        }
        Rmse { n: self.n, values }
    }
}

/// Airborne and whole-log sums of one estimator.
#[derive(Debug, Clone, Copy, Default)]
struct RmsePair {
    airborne: RmseSums,
    whole: RmseSums,
}

impl RmsePair {
    fn add(&mut self, r: &ErrRow) {
        if r.airborne {
            self.airborne.add(r);
        }
        self.whole.add(r);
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

/// How far back truth is kept for items whose mapped time lands behind the newest truth
/// (clock-fit residuals are milliseconds; 30 s leaves a wide margin), µs.
const TRUTH_WINDOW_US: f64 = 30e6;
/// Truth comes at ~50–100 Hz: a hole longer than 0.5 s is not interpolated across, µs.
const MAX_TRUTH_GAP_US: f64 = 5e5;

/// Whether receipt time `now` (µs) is more than a hole after `then`, as `now as f64 − then as
/// f64 > MAX_TRUTH_GAP_US` says it: in integers below 2^53, where both conversions and the
/// difference are exact.
#[inline]
fn hole_after(then: u64, now: u64) -> bool {
    const EXACT: u64 = 1 << 53;
    if now < EXACT && then < EXACT {
        now.checked_sub(then)
            .is_some_and(|d| d > MAX_TRUTH_GAP_US as u64)
    } else {
        now as f64 - then as f64 > MAX_TRUTH_GAP_US
    }
}

/// Interpolate truth at receipt time `rx` (µs) between the rows `a` ≤ rx < `b`; `None` across a
/// hole.
/// `with_q`: whether the attitude is wanted (slerp); without it `q_nb` is `a`'s, unused.
fn interpolate(a: &TruthRow, b: &TruthRow, rx: f64, with_q: bool) -> Option<TruthRow> {
    interpolate_rows(a, b, rx, MAX_TRUTH_GAP_US, with_q)
}

/// Interpolate receipt-time-ordered truth `rows` at receipt time `rx` (µs) between rows at most
/// `max_span_us` apart (the report page's decimated truth); `None` outside the rows.
pub(crate) fn truth_at_within(rows: &[TruthRow], rx: f64, max_span_us: f64) -> Option<TruthRow> {
    let idx = rows.partition_point(|t| (t.rx_us as f64) <= rx);
    if idx == 0 {
        return None;
    }
    interpolate_rows(&rows[idx - 1], rows.get(idx)?, rx, max_span_us, true)
}

fn interpolate_rows(
    a: &TruthRow,
    b: &TruthRow,
    rx: f64,
    max_span_us: f64,
    with_q: bool,
) -> Option<TruthRow> {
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
        q_nb: if with_q {
            a.q_nb.slerp(&b.q_nb, w)
        } else {
            a.q_nb
        },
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
    euler_errors_from(q_est.euler_angles(), q_true)
}

/// [`euler_errors`] with the estimate's roll, pitch, yaw (rad) already known.
fn euler_errors_from(est: (f64, f64, f64), q_true: &UnitQuaternion<f64>) -> (f64, f64, f64) {
    let (r1, p1, y1) = est;
    let (r0, p0, y0) = q_true.euler_angles();
    (
        wrap(r1 - r0).to_degrees(),
        wrap(p1 - p0).to_degrees(),
        wrap(y1 - y0).to_degrees(),
    )
}

/// [`wrap_pi`] without its `fmod` for an angle already in (−π, π], which it returns unchanged
/// (fmod of a value smaller than the divisor is that value, and neither correction applies).
#[inline]
fn wrap(a: f64) -> f64 {
    use std::f64::consts::PI;
    if a > -PI && a <= PI {
        a
    } else {
        wrap_pi(a)
    }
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

/// Score a track; `None` when it holds no truth or no clock pairs. A track filled by a streaming
/// replay carries its score already ([`Track::streamed`]).
pub fn score(track: &Track) -> Option<Score> {
    if let Some(s) = &track.streamed {
        return Some(s.clone());
    }
    let mut clock = ClockSums::default();
    for &(t, r) in &track.clock_pairs {
        clock.add(t, r);
    }
    let mut stream = ScoreStream::new(clock.line()?);
    stream.window_us = f64::INFINITY;
    for &(t, r) in &track.clock_pairs {
        stream.clock_residual(t, r);
    }
    // Everything is known up front: truth first, then each stream in its order, is the same as
    // interleaving them in time (each stream's sums only depend on its own order).
    for t in &track.truth {
        stream.truth(*t);
    }
    for e in &track.estimates {
        stream.estimate(*e);
    }
    for &(t_us, q) in &track.autopilot_attitude {
        stream.autopilot_attitude(t_us, q);
    }
    for p in &track.autopilot_position {
        stream.autopilot_position(*p);
    }
    stream.finish()
}

/// Items of one stream (mavins' estimates, the autopilot's attitude, its position) waiting for
/// the truth around their receipt time (µs, the first of each pair): time-ordered, so the front
/// is always the one to resolve next. One queue per kind, so a small item never moves in an
/// estimate-sized slot.
type Pending<T> = VecDeque<(f64, T)>;

/// What to do with the item at the front of a stream.
enum Settle {
    /// A truth row after it has arrived: score it.
    Score,
    /// No truth can come that would bracket it within a hole: drop it.
    Drop,
    /// Wait for more truth.
    Wait,
}

/// Scoring on the fly: truth is kept for a sliding window only, each estimate is scored as soon
/// as the truth after it has arrived, and only running sums are kept — memory does not grow with
/// the log. Fed with the same items in the same order it gives the same bits as scoring a whole
/// [`Track`] (which is how [`score`] works).
///
/// The clock line must be fitted first (a first pass over the log's IMU pairs with
/// [`ClockSums`]); [`Self::clock_residual`] then takes the same pairs again for its RMS.
#[derive(Debug)]
pub struct ScoreStream {
    clock: ClockLine,
    /// Truth rows, receipt-time ordered, the last `TRUTH_WINDOW_US` of them.
    truth: VecDeque<TruthRow>,
    /// Newest truth receipt time accepted (truth going back in time is dropped).
    last_truth_rx: Option<u64>,
    /// Truth rows were dropped from the front of the window.
    pruned: bool,
    /// Truth older than this behind the oldest pending item is dropped, µs.
    window_us: f64,
    ground_alt: Option<f64>,
    /// Newest sample receipt time seen: truth still to come is not older.
    now_rx: u64,
    pending_est: Pending<EstRow>,
    pending_att: Pending<UnitQuaternion<f64>>,
    pending_pos: Pending<AutopilotPos>,
    mavins: RmsePair,
    autopilot: RmsePair,
    cons_n: usize,
    within: [usize; 3],
    nees_sum: [f64; 3],
    nees_ok: [usize; 3],
    nees_975: f64,
    airborne_samples: usize,
    max_horiz_airborne_m: f64,
    estimates: usize,
    first_est_us: Option<u64>,
    last_est_us: u64,
    /// Items whose truth had already left the window (never on a sane clock fit).
    late: usize,
}

impl ScoreStream {
    pub fn new(clock: ClockLine) -> Self {
        Self {
            clock,
            truth: VecDeque::new(),
            last_truth_rx: None,
            pruned: false,
            window_us: TRUTH_WINDOW_US,
            ground_alt: None,
            now_rx: 0,
            pending_est: VecDeque::new(),
            pending_att: VecDeque::new(),
            pending_pos: VecDeque::new(),
            mavins: RmsePair::default(),
            autopilot: RmsePair::default(),
            cons_n: 0,
            within: [0; 3],
            nees_sum: [0.0; 3],
            nees_ok: [0; 3],
            nees_975: chi2::quantile(0.975, 3.0),
            airborne_samples: 0,
            max_horiz_airborne_m: f64::NAN,
            estimates: 0,
            first_est_us: None,
            last_est_us: 0,
            late: 0,
        }
    }

    /// What scoring takes from one decoded sample.
    #[inline]
    pub fn add(&mut self, s: ScoredSample) {
        match s {
            ScoredSample::ClockPair(t, r) => self.clock_residual(t, r),
            ScoredSample::Truth(t) => self.truth(t),
            ScoredSample::Attitude(t, q) => self.autopilot_attitude(t, q),
            ScoredSample::Position(p) => self.autopilot_position(p),
        }
    }

    /// One of the clock line's own pairs again, for its residual RMS.
    pub fn clock_residual(&mut self, t_us: u64, rx_us: u64) {
        self.clock.add_residual(t_us, rx_us);
    }

    /// The receipt time of the sample being read: items older than this whose truth has not
    /// come yet will not get any within 0.5 s.
    pub fn advance(&mut self, rx_us: u64) {
        if rx_us > self.now_rx {
            self.now_rx = rx_us;
            // Every front item was found waiting after the last truth row or push, and truth
            // has not changed since: only the hole test can turn with `now_rx`, and only once
            // the newest truth is a hole behind it (or there is none yet).
            let stale = self
                .truth
                .back()
                .is_none_or(|n| hole_after(n.rx_us, self.now_rx));
            if stale {
                self.resolve_all();
            }
        }
    }

    /// A truth row (receipt-time ordered; one going back in time is dropped).
    pub fn truth(&mut self, t: TruthRow) {
        if self.last_truth_rx.is_some_and(|l| l > t.rx_us) {
            return;
        }
        self.last_truth_rx = Some(t.rx_us);
        self.ground_alt.get_or_insert(t.alt_msl_m);
        self.now_rx = self.now_rx.max(t.rx_us);
        self.truth.push_back(t);
        self.resolve_all();
        // Drop rows no item can still need: everything before the last row at or before the
        // window's start.
        let oldest = [
            self.pending_est.front().map(|f| f.0),
            self.pending_att.front().map(|f| f.0),
            self.pending_pos.front().map(|f| f.0),
        ];
        let floor = oldest
            .into_iter()
            .flatten()
            .fold(self.now_rx as f64, f64::min)
            - self.window_us;
        while self.truth.len() >= 2 && (self.truth[1].rx_us as f64) <= floor {
            self.truth.pop_front();
            self.pruned = true;
        }
    }

    /// One of mavins' estimates (time-ordered).
    pub fn estimate(&mut self, e: EstRow) {
        self.estimates += 1;
        self.first_est_us.get_or_insert(e.t_us);
        self.last_est_us = e.t_us;
        let rx = self.clock.rx_of(e.t_us);
        self.pending_est.push_back((rx, e));
        self.resolve_est();
    }

    /// The autopilot's own attitude (ATTITUDE) at autopilot time `t_us`.
    pub fn autopilot_attitude(&mut self, t_us: u64, q: UnitQuaternion<f64>) {
        let rx = self.clock.rx_of(t_us);
        self.pending_att.push_back((rx, q));
        self.resolve_att();
    }

    /// The autopilot's own position (GLOBAL_POSITION_INT).
    pub fn autopilot_position(&mut self, p: AutopilotPos) {
        // GLOBAL_POSITION_INT is all zeros before the autopilot has an origin.
        if p.lat_rad == 0.0 && p.lon_rad == 0.0 {
            return;
        }
        let rx = self.clock.rx_of(p.t_us);
        self.pending_pos.push_back((rx, p));
        self.resolve_pos();
    }

    fn resolve_all(&mut self) {
        self.resolve_est();
        self.resolve_att();
        self.resolve_pos();
    }

    /// Whether the item at receipt time `rx` can be settled now: a truth row after it has
    /// arrived, or none can come that would bracket it within 0.5 s.
    #[inline]
    fn settle(&self, rx: f64) -> Settle {
        let newest = self.truth.back().map(|t| t.rx_us as f64);
        if newest.is_some_and(|n| n > rx) {
            return Settle::Score;
        }
        // Truth still to come is not older than `now_rx`: an item before it with no truth
        // yet, or with the last truth more than a hole away, gets none.
        let hopeless = rx < self.now_rx as f64
            && newest.is_none_or(|n| self.now_rx as f64 - n > MAX_TRUTH_GAP_US);
        if hopeless {
            Settle::Drop
        } else {
            Settle::Wait
        }
    }

    /// Score the settled estimates at the front of their stream.
    fn resolve_est(&mut self) {
        while let Some(rx) = self.pending_est.front().map(|f| f.0) {
            let settle = self.settle(rx);
            if matches!(settle, Settle::Wait) {
                return;
            }
            let Some((_, e)) = self.pending_est.pop_front() else {
                return;
            };
            if matches!(settle, Settle::Score) {
                if let Some((t, air)) = self.truth_at(rx, true) {
                    self.score_estimate(&t, air, &e);
                }
            }
        }
    }

    /// Score the settled autopilot attitudes at the front of their stream.
    fn resolve_att(&mut self) {
        while let Some(&(rx, q)) = self.pending_att.front() {
            let settle = self.settle(rx);
            if matches!(settle, Settle::Wait) {
                return;
            }
            self.pending_att.pop_front();
            if matches!(settle, Settle::Score) {
                if let Some((t, air)) = self.truth_at(rx, true) {
                    let (roll, pitch, yaw) = euler_errors(&q, &t.q_nb);
                    self.autopilot.add(&ErrRow {
                        airborne: air,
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
        }
    }

    /// Score the settled autopilot positions at the front of their stream.
    fn resolve_pos(&mut self) {
        while let Some(&(rx, p)) = self.pending_pos.front() {
            let settle = self.settle(rx);
            if matches!(settle, Settle::Wait) {
                return;
            }
            self.pending_pos.pop_front();
            if matches!(settle, Settle::Score) {
                // Only position and velocity are compared: truth's attitude is not needed.
                if let Some((t, air)) = self.truth_at(rx, false) {
                    let (dp, dv) =
                        pos_vel_errors(&t, p.lat_rad, p.lon_rad, p.alt_msl_m, &p.vel_ned);
                    self.autopilot.add(&ErrRow {
                        airborne: air,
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
        }
    }

    /// Truth at receipt time `rx`, which lies before the newest truth row, and whether the
    /// vehicle is airborne there; `with_q`: whether truth's attitude is wanted.
    fn truth_at(&mut self, rx: f64, with_q: bool) -> Option<(TruthRow, bool)> {
        // The first row after `rx`: items are scored soon after their truth arrives, so look
        // back from the newest few rows before searching the whole window.
        let n = self.truth.len();
        let back = (1..=n.min(4)).find(|&k| (self.truth[n - k].rx_us as f64) <= rx);
        let idx = match back {
            Some(k) => n - k + 1,
            None => self.truth.partition_point(|t| (t.rx_us as f64) <= rx),
        };
        if idx == 0 {
            // Before the first truth row of the log, or (never on a sane fit) out of the window.
            self.late += usize::from(self.pruned);
            return None;
        }
        let t = interpolate(&self.truth[idx - 1], self.truth.get(idx)?, rx, with_q)?;
        let air = airborne(&t, self.ground_alt?);
        Some((t, air))
    }

    fn score_estimate(&mut self, t: &TruthRow, air: bool, e: &EstRow) {
        let (dp, dv) = pos_vel_errors(t, e.lat_rad, e.lon_rad, e.alt_msl_m, &e.vel_ned);
        let dth = rotvec_from_quat(&(t.q_nb * e.q_nb.inverse()));
        let (roll, pitch, yaw) = euler_errors_from(e.euler_rad, &t.q_nb);
        let row = ErrRow {
            airborne: air,
            roll,
            pitch,
            yaw,
            horiz: (dp.x * dp.x + dp.y * dp.y).sqrt(),
            vert: dp.z,
            vel_h: (dv.x * dv.x + dv.y * dv.y).sqrt(),
            vel_d: dv.z,
        };
        self.mavins.add(&row);
        if !air {
            return;
        }
        self.max_horiz_airborne_m = self.max_horiz_airborne_m.max(row.horiz);
        self.airborne_samples += 1;
        // Error of the estimate = truth − estimate (the filter's sign convention).
        let groups: [Vector3<f64>; 3] = [-dp, -dv, dth];
        if groups.iter().any(|g| !g.iter().all(|v| v.is_finite())) {
            return;
        }
        self.cons_n += 1;
        for (gi, err) in groups.iter().enumerate() {
            let p: Matrix3<f64> = e.cov.fixed_view::<3, 3>(3 * gi, 3 * gi).into_owned();
            let inside = (0..3).all(|i| err[i].abs() <= 3.0 * p[(i, i)].max(0.0).sqrt());
            self.within[gi] += inside as usize;
            if let Some(inv) = p.try_inverse() {
                let nees = (err.transpose() * inv * err)[(0, 0)];
                self.nees_sum[gi] += nees;
                self.nees_ok[gi] += (nees <= self.nees_975) as usize;
            }
        }
    }

    /// The score; `None` when no truth came.
    pub fn finish(mut self) -> Option<Score> {
        // The rest has no truth after it.
        self.pending_est.clear();
        self.pending_att.clear();
        self.pending_pos.clear();
        self.ground_alt?;
        if self.late > 0 {
            tracing::warn!(
                "scoring: {} items mapped more than {} s behind the newest truth were not scored",
                self.late,
                TRUTH_WINDOW_US * 1e-6
            );
        }
        let cons_n = self.cons_n;
        let frac = |k: usize| {
            if cons_n > 0 {
                k as f64 / cons_n as f64
            } else {
                f64::NAN
            }
        };
        let period_s = match self.first_est_us {
            Some(first) if self.estimates > 1 => {
                (self.last_est_us - first) as f64 * 1e-6 / (self.estimates - 1) as f64
            }
            _ => 0.0,
        };
        let nees_sum = self.nees_sum;
        Some(Score {
            mavins_airborne: self.mavins.airborne.rmse(),
            mavins_whole: self.mavins.whole.rmse(),
            autopilot_airborne: self.autopilot.airborne.rmse(),
            autopilot_whole: self.autopilot.whole.rmse(),
            consistency: Consistency {
                n: cons_n,
                within_3sigma: self.within.map(frac),
                mean_nees: nees_sum.map(|s| {
                    if cons_n > 0 {
                        s / cons_n as f64
                    } else {
                        f64::NAN
                    }
                }),
                nees_below_975: self.nees_ok.map(frac),
            },
            airborne_s: self.airborne_samples as f64 * period_s,
            max_horiz_airborne_m: self.max_horiz_airborne_m,
            clock: self.clock.fit(),
        })
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hole_after_is_the_float_test() {
        let float = |then: u64, now: u64| now as f64 - then as f64 > MAX_TRUTH_GAP_US;
        let big = 1u64 << 53;
        let unix = 1_700_000_000_000_000u64;
        for base in [
            0,
            1,
            unix,
            big - 600_000,
            big - 1,
            big,
            big + 3,
            u64::MAX - 1_000_000,
        ] {
            for d in [0, 1, 499_999, 500_000, 500_001, 500_002, 10_000_000] {
                let pairs = [
                    (base, base.saturating_add(d)),
                    (base.saturating_add(d), base),
                ];
                for (then, now) in pairs {
                    assert_eq!(hole_after(then, now), float(then, now), "{then} {now}");
                }
            }
        }
    }

    #[test]
    fn wrap_is_wrap_pi() {
        use std::f64::consts::PI;
        let mut a = -20.0_f64;
        while a < 20.0 {
            assert_eq!(wrap(a).to_bits(), wrap_pi(a).to_bits(), "{a}");
            a += 0.001_234_567;
        }
        for a in [
            PI,
            -PI,
            0.0,
            -0.0,
            2.0 * PI,
            -2.0 * PI,
            3.0 * PI,
            f64::NAN,
            1e300,
        ] {
            assert_eq!(wrap(a).to_bits(), wrap_pi(a).to_bits(), "{a}");
        }
        for a in [PI, -PI] {
            for b in [a.next_up(), a.next_down()] {
                assert_eq!(wrap(b).to_bits(), wrap_pi(b).to_bits(), "{b}");
            }
        }
    }
}
