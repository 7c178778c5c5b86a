//! The filter core: the one owner of the nominal state, the error covariance, the state history,
//! the counters and the event sink, and the one gated update.
//!
//! Per IMU sample it runs the strapdown mechanization on the nominal state and (at the
//! covariance rate) the error-covariance prediction (predict.rs); an IMU gap is bridged at
//! constant velocity with the covariance inflated. Aiding sources (aiding/) never hold the
//! state: they ask the core for the state at their measurement's time of validity
//! (`state_for_update`), build observation, Jacobian and noise, and hand them to `fuse`, which
//! runs `kalman::update::gated_update_checked_leading`, injects the estimated error into the nominal
//! state and the whole history, and records the source's status (fuse.rs). What the core tells
//! sources: whether it is aligned, its configuration, origin, nominal state and covariance, the
//! latest bias-corrected IMU, and the few facts that belong to no single source (`Latest`, the
//! ground under a downward rangefinder, when absolute position was last fused).
//!
//! This module imports nothing of aiding/, align.rs or estimator.rs: they sit above it.

use super::config::{FilterConfig, FilterKind};
use super::events::{Event, Severity, LOG_TARGET};
use super::fuse::record_status;
use super::history::History;
use super::nominal::Nominal;
use super::predict::{propagate_cov_in, PredictScratch, ProcessNoise, NAV_COUPLED};
use super::state::{
    Cov, ErrVec, Hmat, ASPD, ATT, BA, BARO, BG, DECL, GND, GPSB, MAGB, MAGE, POS, VEL, WIND,
};
use super::vehicle::VehicleClass;
use crate::estimate::{AidStatus, GeoOrigin, Health};
use crate::ins::mechanization::{increments, propagate, MechanizationOptions, NavState};
use crate::kalman::update::{gated_update_checked_leading, HealthBounds, UpdateResult};
use crate::sample::{Gps, Imu};
use nalgebra::{SMatrix, SVector, Vector3};

/// Every value is finite, without a branch per value or a serial chain of additions: x · 0 is
/// ±0 (no bit but the sign) for a finite x and NaN for ±∞ or NaN, so the products' bits OR-ed
/// together have a bit beside the sign exactly when a value is not finite.
fn all_finite(values: &[f64]) -> bool {
    values.iter().fold(0u64, |acc, x| acc | (x * 0.0).to_bits()) & !(1u64 << 63) == 0
}

/// Counters of what the estimator did with its input.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    pub imu_steps: u64,
    pub imu_rejected: u64,
    pub imu_gaps: u64,
    pub samples_ignored: u64,
    pub samples_too_old: u64,
    /// IMU samples at the end of the sensor's range, not integrated (guard/imu_clip.rs).
    pub imu_clipped: u64,
    /// Covariance repairs (guard/cov_health.rs), and re-alignments of a lost state.
    pub cov_repairs: u64,
    pub realignments: u64,
}

/// The latest raw reading of each alignment input, as the sources saw them (alignment and the
/// GPS origin's baro-bias prior read them; no source reads another's private state).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Latest {
    /// The last valid, new GPS fix (stamp µs, fix).
    pub gps: Option<(u64, Gps)>,
    /// The last plausible magnetometer field, body FRD, gauss.
    pub mag: Option<Vector3<f64>>,
    /// The last plausible baro pressure altitude, m.
    pub baro_h_m: Option<f64>,
}

/// What one IMU sample did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum ImuStep {
    /// Rejected (non-finite or out of order), or the first sample, or an IMU gap bridged.
    Nothing,
    /// Not aligned yet: the sample is for the alignment.
    Unaligned,
    /// The aligned solution advanced.
    Advanced,
    /// The state went non-finite: the core is unaligned again (guard hook) and the estimator
    /// must restart its alignment.
    Lost,
}

/// 1-σ of the unknown acceleration over an IMU gap, m/s² per axis.
const GAP_ACCEL_SD_MPS2: f64 = 2.0;
/// 1-σ of the unknown change of body rate over an IMU gap, rad/s per axis.
const GAP_RATE_SD_RPS: f64 = 0.1;

#[derive(Debug, Clone)]
pub(crate) struct FilterCore {
    cfg: FilterConfig,
    mech: MechanizationOptions,
    noise: ProcessNoise,
    /// The covariance prediction's work space (predict.rs), kept so it is not zeroed each time.
    predict_scratch: PredictScratch,
    nominal: Nominal,
    p: Cov,
    /// Error states whose rows of `p` may hold a non-zero off-diagonal entry (bit i for state
    /// i); the others are uncoupled (a sensor state nothing has fused yet: the wind, the
    /// airspeed scale, the ground before a downward range), and the prediction, the update and
    /// the health check stop their loops before them (`Self::leading`).
    coupled: u32,
    history: History,
    origin: Option<GeoOrigin>,
    /// The origin comes from a GPS fix (a vision-only origin does not count).
    has_origin: bool,
    aligned: bool,
    first_imu_us: Option<u64>,
    last_imu: Option<(u64, Imu)>,
    /// Covariance prediction pending: accumulated time and ∫ f_n dt since the last one.
    cov_dt: f64,
    cov_fn_dt: Vector3<f64>,
    /// Heading turned through since the last covariance prediction, |Δψ| summed, rad.
    cov_turn_rad: f64,
    /// Body rotation since the last covariance prediction, |Δθ| summed, rad.
    cov_rot_rad: f64,
    /// When an absolute position (GPS, vision) was last fused, µs.
    last_pos_fused_us: u64,
    pub(crate) latest: Latest,
    counters: Counters,
    events: Vec<Event>,
    /// Hook (guard/imu_clip.rs): the current run of clipped IMU samples.
    imu_clip: super::guard::imu_clip::ClipRun,
    /// Hook (guard/cov_health.rs): time of the last covariance-repair event (rate limit).
    last_repair_event_us: Option<u64>,
    /// The vehicle class, from the autopilot's HEARTBEAT (vehicle.rs).
    vehicle: VehicleClass,
    /// The sender removes its own learnt compass bias (PX4): the declination's prior is larger.
    compass_bias_removed: bool,
    /// An air-data aid (drag) has fused into the wind states since alignment.
    wind_aided: bool,
}

impl FilterCore {
    pub(crate) fn new(cfg: FilterConfig) -> Self {
        let mech = MechanizationOptions {
            earth_rate: cfg.earth_rate,
            transport_rate: cfg.earth_rate,
            constant_gravity: if cfg.wgs84_gravity {
                None
            } else {
                Some(9.80665)
            },
        };
        let nav = NavState {
            lat_rad: 0.0,
            lon_rad: 0.0,
            h_m: 0.0,
            v_ned: Vector3::zeros(),
            q_nb: nalgebra::UnitQuaternion::identity(),
        };
        Self {
            noise: ProcessNoise::from_config(&cfg),
            predict_scratch: PredictScratch::default(),
            history: History::new(cfg.history_s),
            cfg,
            mech,
            nominal: Nominal {
                nav,
                gyro_bias: Vector3::zeros(),
                accel_bias: Vector3::zeros(),
                baro_bias_m: 0.0,
                declination_rad: 0.0,
                gps_bias_m: Vector3::zeros(),
                mag_bias_gauss: Vector3::zeros(),
                mag_earth_gauss: Vector3::zeros(),
                ground_d_m: None,
                wind_ne_mps: nalgebra::Vector2::zeros(),
                airspeed_scale: 1.0,
            },
            p: Cov::identity(),
            coupled: 0,
            origin: None,
            has_origin: false,
            aligned: false,
            first_imu_us: None,
            last_imu: None,
            cov_dt: 0.0,
            cov_fn_dt: Vector3::zeros(),
            cov_turn_rad: 0.0,
            cov_rot_rad: 0.0,
            last_pos_fused_us: 0,
            latest: Latest::default(),
            counters: Counters::default(),
            events: Vec::new(),
            imu_clip: Default::default(),
            last_repair_event_us: None,
            vehicle: VehicleClass::Unknown,
            compass_bias_removed: false,
            wind_aided: false,
        }
    }

    // ---- what the core tells the sources ----

    pub(crate) fn cfg(&self) -> &FilterConfig {
        &self.cfg
    }

    pub(crate) fn kind(&self) -> FilterKind {
        self.cfg.kind
    }

    pub(crate) fn vehicle(&self) -> VehicleClass {
        self.vehicle
    }

    pub(crate) fn set_vehicle(&mut self, v: VehicleClass) {
        self.vehicle = v;
    }

    pub(crate) fn set_compass_bias_removed(&mut self, removed: bool) {
        self.compass_bias_removed = removed;
    }

    /// Whether an air-data aid has fused into the wind states since alignment.
    pub(crate) fn wind_aided(&self) -> bool {
        self.wind_aided
    }

    /// An air-data aid fused into the wind states.
    pub(crate) fn mark_wind_aided(&mut self) {
        self.wind_aided = true;
    }

    pub(crate) fn is_aligned(&self) -> bool {
        self.aligned
    }

    /// Whether auxiliary aiding may be fused now.
    pub(crate) fn aux_ready(&self) -> bool {
        self.aligned && self.cfg.use_aux_aiding && self.kind() == FilterKind::Eskf
    }

    pub(crate) fn nominal(&self) -> &Nominal {
        &self.nominal
    }

    pub(crate) fn covariance(&self) -> &Cov {
        &self.p
    }

    pub(crate) fn history(&self) -> &History {
        &self.history
    }

    pub(crate) fn origin(&self) -> Option<GeoOrigin> {
        self.origin
    }

    pub(crate) fn first_imu_us(&self) -> Option<u64> {
        self.first_imu_us
    }

    pub(crate) fn last_imu(&self) -> Option<(u64, Imu)> {
        self.last_imu
    }

    pub(crate) fn last_pos_fused_us(&self) -> u64 {
        self.last_pos_fused_us
    }

    pub(crate) fn counters(&self) -> Counters {
        self.counters
    }

    /// The core's own health flags (aligned, origin); sources add theirs.
    pub(crate) fn health(&self) -> Health {
        Health {
            aligned: self.aligned,
            has_origin: self.has_origin,
            ..Health::default()
        }
    }

    /// Bias-corrected body rate of the latest IMU sample, rad/s.
    pub(crate) fn body_rate(&self) -> Vector3<f64> {
        self.last_imu
            .map(|(_, imu)| imu.gyro_rps - self.nominal.gyro_bias)
            .unwrap_or_else(Vector3::zeros)
    }

    /// Bias-corrected specific force of the latest IMU sample, body FRD, m/s².
    pub(crate) fn body_accel(&self) -> Vector3<f64> {
        self.last_imu
            .map(|(_, imu)| imu.accel_mps2 - self.nominal.accel_bias)
            .unwrap_or_else(Vector3::zeros)
    }

    /// Kinematic acceleration of the latest IMU sample, NED, m/s²: a = C_nb f_b + g.
    pub(crate) fn accel_ned(&self) -> Vector3<f64> {
        self.nominal.nav.q_nb * self.body_accel()
            + crate::ins::mechanization::gravity(&self.nominal.nav, &self.mech)
    }

    /// Gravity (down, m/s²) at a navigation state, by the configured model.
    pub(crate) fn gravity_down(&self, nav: &NavState) -> f64 {
        crate::ins::mechanization::gravity(nav, &self.mech).z
    }

    /// Down coordinate of the flat ground under a downward rangefinder, once known (NED, m).
    pub(crate) fn ground_d(&self) -> Option<f64> {
        self.nominal.ground_d_m
    }

    /// Set the ground's down coordinate to ĝ = p̂_D + z from a downward range z (NED, m) of
    /// variance `range_var` (m²). Its error δg = δp_D − n is the height's error at this moment
    /// less the range noise: the ground row of P is the height's, its variance the height's
    /// plus the range's. The range then constrains height above ground, not absolute height.
    pub(crate) fn set_ground_d(&mut self, d: f64, range_var: f64) {
        self.nominal.ground_d_m = Some(d);
        self.couple(1 << GND | 1 << (POS + 2));
        let row = self.p.row(POS + 2).into_owned();
        for j in 0..self.p.ncols() {
            self.p[(GND, j)] = row[j];
            self.p[(j, GND)] = row[j];
        }
        self.p[(GND, GND)] = self.p[(POS + 2, POS + 2)] + range_var;
    }

    // ---- bookkeeping ----

    pub(crate) fn ignored(&mut self) {
        self.counters.samples_ignored += 1;
    }

    /// Absolute position was fused at `t_us` (ends dead reckoning).
    pub(crate) fn position_fused(&mut self, t_us: u64) {
        self.last_pos_fused_us = t_us;
    }

    pub(crate) fn event(&mut self, t_us: u64, severity: Severity, text: String) {
        match severity {
            Severity::Critical | Severity::Error => {
                tracing::error!(target: LOG_TARGET, t_s = t_us as f64 * 1e-6, "{text}")
            }
            Severity::Warning => {
                tracing::warn!(target: LOG_TARGET, t_s = t_us as f64 * 1e-6, "{text}")
            }
            _ => tracing::info!(target: LOG_TARGET, t_s = t_us as f64 * 1e-6, "{text}"),
        }
        self.events.push(Event {
            t_us,
            severity,
            text,
        });
    }

    pub(crate) fn drain_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }

    // ---- the inertial timeline ----

    /// One IMU sample at its time of validity `t_us`.
    pub(crate) fn imu_step(&mut self, t_us: u64, imu: &Imu) -> ImuStep {
        if !(imu.gyro_rps.iter().all(|v| v.is_finite())
            && imu.accel_mps2.iter().all(|v| v.is_finite()))
        {
            self.counters.imu_rejected += 1;
            tracing::warn!(t_us, "IMU sample with non-finite values rejected");
            return ImuStep::Nothing;
        }
        // Hook (guard/imu_clip.rs): a clipped sample is not integrated; the run is crossed as a gap.
        if super::guard::imu_clip::is_clipped(imu) {
            self.counters.imu_rejected += 1;
            self.counters.imu_clipped += 1;
            if self.imu_clip.clipped(t_us) {
                self.event(
                    t_us,
                    Severity::Warning,
                    "IMU clipping (a reading at the end of the sensor's range): samples not integrated, covariance inflated".into(),
                );
            }
            return ImuStep::Nothing;
        }
        let clip_run = self.imu_clip.end();
        self.first_imu_us.get_or_insert(t_us);
        let Some((t_prev, prev)) = self.last_imu else {
            self.last_imu = Some((t_us, *imu));
            return ImuStep::Nothing;
        };
        if t_us <= t_prev {
            self.counters.imu_rejected += 1;
            return ImuStep::Nothing;
        }
        let dt = (t_us - t_prev) as f64 * 1e-6;
        self.last_imu = Some((t_us, *imu));
        if let Some((since, n)) = clip_run {
            self.event(
                t_us,
                Severity::Notice,
                format!(
                    "IMU clipping over after {n} samples ({:.2} s): crossed at constant velocity with the covariance of an unknown acceleration",
                    t_us.saturating_sub(since) as f64 * 1e-6
                ),
            );
            if self.aligned {
                self.bridge_gap(t_us, dt.min(10.0));
            }
            return ImuStep::Nothing;
        }
        if dt > self.cfg.imu_max_gap_s {
            self.counters.imu_gaps += 1;
            self.event(
                t_us,
                Severity::Warning,
                format!("IMU gap of {dt:.3} s: bridged at constant velocity, covariance inflated"),
            );
            if self.aligned {
                self.bridge_gap(t_us, dt.min(10.0));
            }
            return ImuStep::Nothing;
        }
        if !self.aligned {
            return ImuStep::Unaligned;
        }
        let bg = self.nominal.gyro_bias;
        let ba = self.nominal.accel_bias;
        let inc = increments(
            &(prev.gyro_rps - bg),
            &(prev.accel_mps2 - ba),
            &(imu.gyro_rps - bg),
            &(imu.accel_mps2 - ba),
            dt,
        );
        let q_before = self.nominal.nav.q_nb;
        self.nominal.nav = propagate(&self.nominal.nav, &inc, &self.mech);
        // Specific force in NED for the covariance prediction (interval-mean attitude).
        self.cov_fn_dt += q_before * inc.f_mean * dt;
        // Heading change: the rotation increment's NED-down component (rad; only that
        // component of the rotation, the same number as `(q_before * inc.phi).z`).
        self.cov_turn_rad += crate::ins::rotation::rotate_z(&q_before, &inc.phi).abs();
        // Body rotation: the magnitude of the rotation increment (rad, any axis).
        self.cov_rot_rad += inc.phi.norm();
        self.cov_dt += dt;
        // The covariance prediction runs when the interval or the rotation reaches its limit
        // (config `cov_max_interval_s`, `cov_max_angle_rad`; EKF2's covTimeStepMax and
        // covDelAngMax), and before every update (`flush_cov`). One IMU step longer than the
        // interval (a 50 Hz IMU) predicts every step. It also runs sooner when the growth it
        // holds back would be a large part of the covariance read meanwhile (`cov_growth_due`).
        if self.cov_dt >= self.cfg.cov_max_interval_s - 1e-9
            || self.cov_rot_rad >= self.cfg.cov_max_angle_rad
            || self.cov_growth_due()
        {
            self.flush_cov();
        }
        if !self.nav_finite() {
            self.unalign(t_us, "non-finite state after an IMU step");
            return ImuStep::Lost;
        }
        self.history.push(t_us, self.nominal.nav);
        self.counters.imu_steps += 1;
        ImuStep::Advanced
    }

    /// The pending prediction holds back more than `cov_max_growth` of a position or velocity
    /// variance: over the pending T, position grows by about T² P_vel (δṗ = δv) and velocity by
    /// about T² diag([f_n×] P_att [f_n×]ᵀ) (δv̇ = −[f_n×] δθ; with the attitude variances only,
    /// so that a heading nothing observes couples only through the horizontal specific force),
    /// per NED axis (m², (m/s)²). An unaided or reset solution, whose velocity is uncertain to
    /// metres per second, predicts every few steps; an aided one, brought up to date by each
    /// update, does not reach the bound.
    fn cov_growth_due(&self) -> bool {
        let (p, r) = (&self.p, self.cfg.cov_max_growth);
        let t2 = self.cov_dt * self.cov_dt;
        // Mean specific force over the pending interval, NED, squared per axis ((m/s²)²).
        let f = self.cov_fn_dt / self.cov_dt.max(1e-9);
        let (fx2, fy2, fz2) = (f.x * f.x, f.y * f.y, f.z * f.z);
        let (a0, a1, a2) = (p[(ATT, ATT)], p[(ATT + 1, ATT + 1)], p[(ATT + 2, ATT + 2)]);
        let from_att = [
            fz2 * a1 + fy2 * a2,
            fz2 * a0 + fx2 * a2,
            fy2 * a0 + fx2 * a1,
        ];
        (0..3).any(|i| {
            let vv = p[(VEL + i, VEL + i)];
            t2 * vv > r * p[(POS + i, POS + i)] || t2 * from_att[i] > r * vv
        })
    }

    // ---- health (guard/cov_health.rs hooks) ----

    /// The nominal state is finite.
    pub(crate) fn nav_finite(&self) -> bool {
        let n = &self.nominal;
        let (v, q) = (&n.nav.v_ned, &n.nav.q_nb.coords);
        let (bg, ba, bgps) = (&n.gyro_bias, &n.accel_bias, &n.gps_bias_m);
        // One flat array, checked branch-free (an IMU step's hot path).
        all_finite(&[
            n.nav.lat_rad,
            n.nav.lon_rad,
            n.nav.h_m,
            n.baro_bias_m,
            n.declination_rad,
            v.x,
            v.y,
            v.z,
            q.x,
            q.y,
            q.z,
            q.w,
            bg.x,
            bg.y,
            bg.z,
            ba.x,
            ba.y,
            ba.z,
            bgps.x,
            bgps.y,
            bgps.z,
            n.wind_ne_mps.x,
            n.wind_ne_mps.y,
        ])
    }

    /// Check the covariance after a prediction or update, repair it and say so (at most one
    /// event per 10 s; every repair is counted).
    fn cov_guard(&mut self, t_us: u64) {
        let n = self.leading(0);
        let f = super::guard::cov_health::check_and_repair_symmetric(&mut self.p, n);
        if !f.any() {
            return;
        }
        self.counters.cov_repairs += 1;
        if self
            .last_repair_event_us
            .is_some_and(|l| t_us.saturating_sub(l) < 10_000_000)
        {
            return;
        }
        self.last_repair_event_us = Some(t_us);
        self.event(
            t_us,
            if f.reset.is_empty() {
                Severity::Notice
            } else {
                Severity::Warning
            },
            format!(
                "covariance repaired: blocks reset {:?}, variances capped {}, correlations clipped {}, symmetrised {}",
                f.reset, f.capped, f.clipped, f.symmetrised
            ),
        );
    }

    /// Back to unaligned (a lost state, an autopilot reboot): the estimate stops until the
    /// alignment succeeds again, still or in motion; the origin is kept. The estimator restarts
    /// its alignment and tells the sources.
    pub(crate) fn unalign(&mut self, t_us: u64, why: &str) {
        self.counters.realignments += 1;
        self.aligned = false;
        self.wind_aided = false;
        self.first_imu_us = Some(t_us);
        self.history.clear();
        self.imu_clip = Default::default();
        self.cov_dt = 0.0;
        self.cov_fn_dt = Vector3::zeros();
        self.cov_turn_rad = 0.0;
        self.cov_rot_rad = 0.0;
        self.latest.gps = None;
        if !self.nav_finite() {
            self.nominal.gyro_bias = Vector3::zeros();
            self.nominal.accel_bias = Vector3::zeros();
            self.nominal.baro_bias_m = 0.0;
            self.nominal.gps_bias_m = Vector3::zeros();
            self.nominal.declination_rad = 0.0;
            self.nominal.wind_ne_mps = nalgebra::Vector2::zeros();
            self.nominal.airspeed_scale = 1.0;
        }
        self.event(
            t_us,
            Severity::Warning,
            format!("{why}: re-aligning (estimate paused until aligned again)"),
        );
    }

    /// Cross an IMU gap of `dt` s: the vehicle keeps moving, so carry the position at constant
    /// velocity (NED, m) and add the uncertainty of an unknown acceleration of 1-σ
    /// `GAP_ACCEL_SD_MPS2` per axis over the gap (velocity a·T, position ½ a T², correlated),
    /// on top of the process noise.
    fn bridge_gap(&mut self, t_us: u64, dt: f64) {
        self.flush_cov();
        let c_nb = self.nominal.nav.q_nb.to_rotation_matrix().into_inner();
        let turn = (self.nominal.nav.q_nb * self.body_rate()).z.abs() * dt;
        let n = self.leading((1 << NAV_COUPLED) - 1);
        propagate_cov_in(
            &mut self.predict_scratch,
            &mut self.p,
            &c_nb,
            &Vector3::zeros(),
            dt,
            turn,
            &self.noise,
            n,
        );
        self.couple((1 << NAV_COUPLED) - 1);
        let mut dx = ErrVec::zeros();
        dx.fixed_rows_mut::<3>(POS)
            .copy_from(&(self.nominal.nav.v_ned * dt));
        self.nominal.inject(&dx);
        // Attitude at the last body rate (rad), with an unknown rate change of
        // `GAP_RATE_SD_RPS` per axis.
        let rate = self.body_rate();
        self.nominal.nav.q_nb *= crate::ins::rotation::quat_from_rotvec(&(rate * dt));
        let a2 = GAP_ACCEL_SD_MPS2 * GAP_ACCEL_SD_MPS2;
        for i in 0..3 {
            self.p[(ATT + i, ATT + i)] += (GAP_RATE_SD_RPS * dt).powi(2);
            self.p[(POS + i, POS + i)] += a2 * dt.powi(4) / 4.0;
            self.p[(VEL + i, VEL + i)] += a2 * dt * dt;
            self.p[(POS + i, VEL + i)] += a2 * dt.powi(3) / 2.0;
            self.p[(VEL + i, POS + i)] += a2 * dt.powi(3) / 2.0;
        }
        // The history no longer connects to the new state.
        self.history.clear();
        self.history.push(t_us, self.nominal.nav);
        self.cov_guard(t_us);
    }

    /// Bring the covariance prediction up to the latest IMU time.
    fn flush_cov(&mut self) {
        if self.cov_dt <= 0.0 {
            return;
        }
        let f_n = self.cov_fn_dt / self.cov_dt;
        let c_nb = self.nominal.nav.q_nb.to_rotation_matrix().into_inner();
        let n = self.leading((1 << NAV_COUPLED) - 1);
        propagate_cov_in(
            &mut self.predict_scratch,
            &mut self.p,
            &c_nb,
            &f_n,
            self.cov_dt,
            self.cov_turn_rad,
            &self.noise,
            n,
        );
        self.couple((1 << NAV_COUPLED) - 1);
        // The GPS bias's expected value decays with the same first-order Gauss–Markov model as
        // its covariance (predict.rs): E[b(t+T)] = e^(−T/τ) b(t), NED m (Brown & Hwang §4.2).
        self.nominal.gps_bias_m *= self.noise.gps_bias_decay(self.cov_dt);
        self.cov_dt = 0.0;
        self.cov_fn_dt = Vector3::zeros();
        self.cov_turn_rad = 0.0;
        self.cov_rot_rad = 0.0;
        if let Some((t, _)) = self.last_imu {
            self.cov_guard(t);
        }
    }

    /// Mark the states of `mask` (bit i for state i) as possibly coupled.
    fn couple(&mut self, mask: u32) {
        self.coupled |= mask;
    }

    /// How many leading states an operation on `p` must touch when it also couples the states
    /// of `mask`: one past the last state that is or may become coupled (the rest are uncoupled).
    fn leading(&self, mask: u32) -> usize {
        (u32::BITS - (self.coupled | mask).leading_zeros()) as usize
    }

    // ---- the one update ----

    /// The state at a measurement's time of validity; `None` (counted) when the time is older
    /// than the history.
    pub(crate) fn state_at(&mut self, t_us: u64) -> Option<NavState> {
        let st = self.history.at(t_us);
        self.count_too_old(st)
    }

    /// The height (m) of [`Self::state_for_update`]`(t_us)`, the same number, without the rest
    /// of the state; `None` (counted) when the time is older than the history.
    pub(crate) fn height_for_update(&mut self, t_us: u64) -> Option<f64> {
        self.flush_cov();
        let h = self.history.height_at(t_us);
        self.count_too_old(h)
    }

    /// Count a lookup older than the history.
    fn count_too_old<T>(&mut self, v: Option<T>) -> Option<T> {
        if v.is_none() {
            self.counters.samples_too_old += 1;
        }
        v
    }

    /// The state at a measurement's time of validity, with the covariance brought up to date
    /// first; `None` (counted) when the time is older than the history.
    pub(crate) fn state_for_update(&mut self, t_us: u64) -> Option<NavState> {
        self.flush_cov();
        self.state_at(t_us)
    }

    /// Inject an estimated error into the nominal state and the whole state history.
    pub(crate) fn apply_correction(&mut self, dx: &ErrVec) {
        self.nominal.inject(dx);
        let (lat, h) = (self.nominal.nav.lat_rad, self.nominal.nav.h_m);
        self.history.correct(dx, lat, h);
    }

    /// Fuse an m-dimensional measurement with innovation `innov` = z − h(x̂), Jacobian `h`
    /// and covariance `r`, gated at χ² threshold `gate`, recording the outcome in the
    /// source's `status`. Returns the update result.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn fuse<const M: usize>(
        &mut self,
        status: &mut AidStatus,
        t_us: u64,
        observation: &SVector<f64, M>,
        innov: &SVector<f64, M>,
        h: &Hmat<M>,
        r: &SMatrix<f64, M, M>,
        gate: f64,
    ) -> UpdateResult<M> {
        let mut dx = ErrVec::zeros();
        // The states the measurement observes (H's non-zero columns) become coupled.
        // (Column-major storage: column k is the slice's k-th run of M.)
        let support = crate::kalman::update::support(h);
        let n = self.leading(support);
        // Hook (guard/cov_health.rs): the update runs the covariance quick test on the entries
        // as it makes them; only a covariance it does not clearly pass goes to the full check.
        let (res, healthy) = gated_update_checked_leading(
            &mut dx,
            &mut self.p,
            innov,
            h,
            r,
            gate,
            HealthBounds {
                max_var: &super::guard::cov_health::MAX_VAR,
                clear_corr2: super::guard::cov_health::CLEAR_CORR2,
            },
            n,
            support,
        );
        if res.fused() {
            self.couple(support);
            // Hook (guard/cov_health.rs): a non-finite correction is never injected.
            if all_finite(dx.as_slice()) {
                self.apply_correction(&dx);
            }
            if !healthy {
                self.cov_guard(t_us);
            }
        }
        record_status(status, t_us, observation, &res);
        res
    }

    // ---- resets and priors ----

    /// Reset the covariance rows/columns of a block to a diagonal variance.
    pub(crate) fn reset_block(&mut self, start: usize, len: usize, var: f64) {
        for i in start..start + len {
            for j in 0..self.p.ncols() {
                self.p[(i, j)] = 0.0;
                self.p[(j, i)] = 0.0;
            }
            self.p[(i, i)] = var;
        }
    }

    /// Add `var` to the variance of error state `i`.
    pub(crate) fn add_variance(&mut self, i: usize, var: f64) {
        self.p[(i, i)] += var;
    }

    /// Set the covariance of error states `i` and `j` (both halves).
    pub(crate) fn set_cross_cov(&mut self, i: usize, j: usize, c: f64) {
        if c != 0.0 {
            self.couple(1 << i | 1 << j);
        }
        self.p[(i, j)] = c;
        self.p[(j, i)] = c;
    }

    /// Set the GPS bias estimate (NED, m).
    pub(crate) fn set_gps_bias(&mut self, b: Vector3<f64>) {
        self.nominal.gps_bias_m = b;
    }

    /// Set the earth magnetic field estimate (NED, gauss; aiding/mag_field.rs).
    pub(crate) fn set_mag_earth(&mut self, m: Vector3<f64>) {
        self.nominal.mag_earth_gauss = m;
    }

    /// Set the baro bias estimate (baro height minus true height, m).
    pub(crate) fn set_baro_bias(&mut self, b: f64) {
        self.nominal.baro_bias_m = b;
    }

    /// Put the origin at a GPS fix and the position there; the history restarts.
    pub(crate) fn set_origin_at(&mut self, o: GeoOrigin) {
        self.origin = Some(o);
        self.has_origin = true;
        self.nominal.nav.lat_rad = o.lat_rad;
        self.nominal.nav.lon_rad = o.lon_rad;
        self.nominal.nav.h_m = o.alt_msl_m;
        self.history.clear();
    }

    /// The origin, or (without one) a new one at the current position (vision without GPS).
    pub(crate) fn origin_or_here(&mut self) -> GeoOrigin {
        *self.origin.get_or_insert(GeoOrigin {
            lat_rad: self.nominal.nav.lat_rad,
            lon_rad: self.nominal.nav.lon_rad,
            alt_msl_m: self.nominal.nav.h_m,
        })
    }

    // ---- alignment (align.rs decides, the core applies) ----

    /// Raise the IMU process noise to `gyro`, `accel` (densities, per √Hz).
    pub(crate) fn set_imu_noise(&mut self, gyro: f64, accel: f64) {
        self.noise.gyro = gyro * gyro;
        self.noise.accel = accel * accel;
    }

    /// The accelerometer white-noise density in use, m/s²/√Hz.
    pub(crate) fn accel_noise(&self) -> f64 {
        self.noise.accel.sqrt()
    }

    /// Set the accelerometer white-noise density to `accel` (m/s²/√Hz; measured in flight,
    /// guard/flight_noise.rs).
    pub(crate) fn set_accel_noise(&mut self, accel: f64) {
        self.noise.accel = accel * accel;
    }

    /// Scale the horizontal GPS wander's steady-state variance (`gps_bias_sd_m`²) by `k`
    /// (learnt by aiding/gps/wander.rs); its covariance follows through the Gauss–Markov decay.
    pub(crate) fn set_gps_bias_scale(&mut self, k: f64) {
        self.noise.gps_bias_var[0] = k * self.cfg.gps_bias_sd_m.powi(2);
    }

    /// Start the aligned solution: the navigation state, declination and gyro bias, and the
    /// initial covariance (position 1-σ `pos_sd`, height `alt_sd`, m; heading `yaw_sd_rad`).
    pub(crate) fn start(
        &mut self,
        nav: NavState,
        declination_rad: f64,
        gyro_bias: Vector3<f64>,
        (pos_sd, alt_sd, yaw_sd_rad): (f64, f64, f64),
    ) {
        self.nominal.nav = nav;
        self.nominal.declination_rad = declination_rad;
        self.nominal.gyro_bias = gyro_bias;
        self.init_covariance(pos_sd, alt_sd, yaw_sd_rad);
    }

    /// The heading was set from the compass plus the declination state (ψ̂ = ψ_m + D̂): its
    /// error carries the declination state's, δψ = δD + (the compass's own error), so the
    /// heading variance gains D's variance and the two are correlated by it. The compass then
    /// observes only ψ − D (mag.rs: H = −1 on δψ, +1 on δD) and leaves the absolute heading
    /// as uncertain as the magnetic model until GPS motion resolves it (Groves §6.1.1, §14.2:
    /// magnetic heading error includes the declination error).
    pub(crate) fn correlate_heading_with_declination(&mut self) {
        let vd = self.p[(DECL, DECL)];
        self.couple(1 << (ATT + 2) | 1 << DECL);
        self.p[(ATT + 2, ATT + 2)] += vd;
        self.p[(ATT + 2, DECL)] = vd;
        self.p[(DECL, ATT + 2)] = vd;
    }

    /// Mark the solution aligned, with origin `o` when a fix was there; the history restarts.
    pub(crate) fn finish_alignment(&mut self, o: Option<GeoOrigin>) {
        if let Some(o) = o {
            self.origin = Some(o);
            self.has_origin = true;
        }
        self.aligned = true;
        self.history.clear();
    }

    /// Begin the history at the aligned state.
    pub(crate) fn start_history(&mut self, t_us: u64) {
        self.history.push(t_us, self.nominal.nav);
    }

    /// Initial covariance after alignment.
    fn init_covariance(&mut self, pos_sd: f64, alt_sd: f64, yaw_sd_rad: f64) {
        let c = &self.cfg;
        let tilt = c.tilt_init_sd_deg.to_radians();
        let mut p = Cov::zeros();
        for i in 0..2 {
            p[(POS + i, POS + i)] = pos_sd * pos_sd;
            p[(ATT + i, ATT + i)] = tilt * tilt;
        }
        p[(POS + 2, POS + 2)] = alt_sd * alt_sd;
        p[(ATT + 2, ATT + 2)] = yaw_sd_rad * yaw_sd_rad;
        for i in 0..3 {
            p[(VEL + i, VEL + i)] = 0.5f64.powi(2);
            p[(BG + i, BG + i)] = c.gyro_bias_init_sd_rps.powi(2);
            p[(BA + i, BA + i)] = c.accel_bias_init_sd_mps2.powi(2);
        }
        p[(BARO, BARO)] = alt_sd * alt_sd;
        // The declination state also carries the compass residual at the present heading:
        // mean square A²/2 for a residual of amplitude A (predict.rs).
        let decl_sd_deg = if self.compass_bias_removed {
            c.declination_init_sd_px4_deg
        } else {
            c.declination_init_sd_deg
        };
        p[(DECL, DECL)] =
            decl_sd_deg.to_radians().powi(2) + c.mag_residual_deg.to_radians().powi(2) / 2.0;
        for i in 0..3 {
            let sd = if i < 2 {
                c.gps_bias_sd_m
            } else {
                c.gps_bias_vert_sd_m
            };
            p[(GPSB + i, GPSB + i)] = sd * sd;
            p[(MAGB + i, MAGB + i)] = c.mag_bias_init_sd_gauss.powi(2);
            p[(MAGE + i, MAGE + i)] = c.mag_earth_init_sd_gauss.powi(2);
        }
        // The ground is not known until a downward range sets it (`set_ground_d`), nor after a
        // new alignment: the vertical position's prior.
        p[(GND, GND)] = alt_sd * alt_sd;
        for i in 0..2 {
            p[(WIND + i, WIND + i)] = c.wind_init_sd_mps.powi(2);
        }
        p[(ASPD, ASPD)] = c.airspeed_scale_init_sd.powi(2);
        self.p = p;
        // Diagonal: nothing coupled yet.
        self.coupled = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::all_finite;

    #[test]
    fn all_finite_is_every_value_finite() {
        let mut v = [0.0, -0.0, 1.5, -3e300, 5e-324, -5e-324, f64::MAX, f64::MIN];
        assert!(all_finite(&v) && all_finite(&[]));
        for bad in [f64::NAN, -f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            for i in 0..v.len() {
                let keep = v[i];
                v[i] = bad;
                assert!(!all_finite(&v), "{bad} at {i}");
                v[i] = keep;
            }
        }
    }
}

#[cfg(test)]
mod schedule_tests;
