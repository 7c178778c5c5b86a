//! The aided-INS estimator: the pure core that turns `Sample`s into `Estimate`s.
//!
//! No I/O and no wall clock: the same samples give bit-identical output live and in replay.
//! Per IMU sample it runs the strapdown mechanization on the nominal state and (at the
//! covariance rate) the error-covariance prediction; aiding samples are fused at their own
//! time of validity against the state history (`history.rs`) through the one gated update
//! (`fuse.rs`); the aiding sources live in `aiding/`, one file each.

use super::align::Leveller;
use super::config::{FilterConfig, FilterKind};
use super::events::{Event, Severity};
use super::history::History;
use super::nominal::Nominal;
use super::predict::{propagate_cov, ProcessNoise};
use super::state::{Cov, ATT, BA, BARO, BG, DECL, GPSB, POS, VEL};
use crate::estimate::{AidKind, AidStatus, Estimate, GeoOrigin, Health};
use crate::ins::mechanization::{increments, propagate, MechanizationOptions, NavState};
use crate::kalman::chi2;
use crate::sample::{Gps, Imu, Sample, SampleData};
use nalgebra::Vector3;

/// Chi-square thresholds, computed once from the configured gate probabilities.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Gates {
    pub gps_pos: f64,
    pub gps_vel2: f64,
    pub gps_vel3: f64,
    pub baro: f64,
    pub mag: f64,
    pub attitude: f64,
    pub aux1: f64,
    pub aux2: f64,
    pub aux3: f64,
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
    /// Covariance repairs (guard/cov_health.rs) and re-alignments of a broken state.
    pub cov_repairs: u64,
    pub realignments: u64,
}

#[derive(Debug, Clone)]
pub struct Estimator {
    pub(crate) cfg: FilterConfig,
    pub(crate) mech: MechanizationOptions,
    pub(crate) noise: ProcessNoise,
    pub(crate) gates: Gates,
    pub(crate) nominal: Nominal,
    pub(crate) p: Cov,
    pub(crate) history: History,
    pub(crate) aid: [AidStatus; 10],
    pub(crate) health: Health,
    pub(crate) origin: Option<GeoOrigin>,
    pub(crate) aligned: bool,
    pub(crate) leveller: Leveller,
    pub(crate) first_imu_us: Option<u64>,
    pub(crate) last_imu: Option<(u64, Imu)>,
    /// Covariance prediction pending: accumulated time and ∫ f_n dt since the last one.
    pub(crate) cov_dt: f64,
    pub(crate) cov_fn_dt: Vector3<f64>,
    /// Heading turned through since the last covariance prediction, |Δψ| summed, rad.
    pub(crate) cov_turn_rad: f64,
    /// GPS latency in use, ms (`gps_delay_ms`, then the online estimate when enabled), and the
    /// estimator behind it.
    pub(crate) gps_delay_ms: f64,
    pub(crate) gps_latency: super::aiding::gps_latency::GpsLatency,
    pub(crate) last_mag: Option<(u64, Vector3<f64>)>,
    pub(crate) last_mag_fused_us: u64,
    pub(crate) mag_spread: super::aiding::mag::MagSpread,
    /// Down coordinate of the flat ground under a downward rangefinder (local NED, m).
    pub(crate) range_ground_d: Option<f64>,
    /// Heading noise variance used for magnetometer fusion, rad².
    pub(crate) mag_heading_var: f64,
    pub(crate) last_gps: Option<(u64, Gps)>,
    pub(crate) last_gps_fix_us: u64,
    pub(crate) last_pos_fused_us: u64,
    pub(crate) last_baro: Option<(u64, f64)>,
    pub(crate) gps_pos_rejected_since: Option<u64>,
    pub(crate) gps_consistency: super::aiding::gps_consistency::GpsConsistency,
    /// The spoofing check is tripped (GPS position refused).
    pub(crate) gps_inconsistent: bool,
    pub(crate) counters: Counters,
    pub(crate) events: Vec<Event>,
    /// Hook (guard): IMU and GPS velocity kept for alignment in motion.
    pub(crate) motion: super::guard::motion_align::MotionAligner,
    /// Hook (guard): the evidence for resetting onto a GPS the filter keeps rejecting.
    pub(crate) gps_recovery: super::guard::gps_recovery::GpsRecovery,
    /// Hook (guard): the current run of clipped IMU samples; time of the last covariance-repair
    /// event (rate limit).
    pub(crate) imu_clip: super::guard::imu_clip::ClipRun,
    pub(crate) last_repair_event_us: Option<u64>,
}

/// Covariance prediction interval, s: the filter runs at 50 Hz, the mechanization every IMU
/// step (as PX4 EKF2 runs its filter at a lower rate than its IMU; no accuracy lost on the logs).
const COV_INTERVAL_S: f64 = 0.02;
/// 1-σ of the unknown acceleration over an IMU gap, m/s² per axis.
const GAP_ACCEL_SD_MPS2: f64 = 2.0;
/// 1-σ of the unknown change of body rate over an IMU gap, rad/s per axis.
const GAP_RATE_SD_RPS: f64 = 0.1;
/// No accepted absolute position for this long (µs) means dead reckoning.
const DEAD_RECKONING_US: u64 = 2_000_000;

impl Estimator {
    pub fn new(cfg: FilterConfig) -> Self {
        let mech = MechanizationOptions {
            earth_rate: cfg.earth_rate,
            transport_rate: cfg.earth_rate,
            constant_gravity: if cfg.wgs84_gravity {
                None
            } else {
                Some(9.80665)
            },
        };
        let gates = Gates {
            gps_pos: chi2::quantile(cfg.gps_gate_prob, 3.0),
            gps_vel2: chi2::quantile(cfg.gps_gate_prob, 2.0),
            gps_vel3: chi2::quantile(cfg.gps_gate_prob, 3.0),
            baro: chi2::quantile(cfg.baro_gate_prob, 1.0),
            mag: chi2::quantile(cfg.mag_gate_prob, 1.0),
            attitude: chi2::quantile(0.9999, 3.0),
            aux1: chi2::quantile(cfg.aux_gate_prob, 1.0),
            aux2: chi2::quantile(cfg.aux_gate_prob, 2.0),
            aux3: chi2::quantile(cfg.aux_gate_prob, 3.0),
        };
        let nav = NavState {
            lat_rad: 0.0,
            lon_rad: 0.0,
            h_m: 0.0,
            v_ned: Vector3::zeros(),
            q_nb: nalgebra::UnitQuaternion::identity(),
        };
        let cfg_consistency_window = cfg.gps_consistency_window_s;
        let cfg_mag_var = cfg.mag_heading_sd_deg.to_radians().powi(2);
        let cfg_gps_delay = cfg.gps_delay_ms;
        Self {
            noise: ProcessNoise::from_config(&cfg),
            history: History::new(cfg.history_s),
            leveller: Leveller::new(1.0),
            cfg,
            mech,
            gates,
            nominal: Nominal {
                nav,
                gyro_bias: Vector3::zeros(),
                accel_bias: Vector3::zeros(),
                baro_bias_m: 0.0,
                declination_rad: 0.0,
                gps_bias_m: Vector3::zeros(),
            },
            p: Cov::identity(),
            aid: [AidStatus::default(); 10],
            health: Health::default(),
            origin: None,
            aligned: false,
            first_imu_us: None,
            last_imu: None,
            cov_dt: 0.0,
            cov_fn_dt: Vector3::zeros(),
            cov_turn_rad: 0.0,
            gps_delay_ms: cfg_gps_delay,
            gps_latency: super::aiding::gps_latency::GpsLatency::new(),
            last_mag: None,
            last_mag_fused_us: 0,
            mag_spread: super::aiding::mag::MagSpread::new(),
            range_ground_d: None,
            mag_heading_var: cfg_mag_var,
            last_gps: None,
            last_gps_fix_us: 0,
            last_pos_fused_us: 0,
            last_baro: None,
            gps_pos_rejected_since: None,
            gps_consistency: super::aiding::gps_consistency::GpsConsistency::new(
                cfg_consistency_window,
            ),
            gps_inconsistent: false,
            counters: Counters::default(),
            events: Vec::new(),
            motion: super::guard::motion_align::MotionAligner::new(),
            gps_recovery: super::guard::gps_recovery::GpsRecovery::new(),
            imu_clip: super::guard::imu_clip::ClipRun::default(),
            last_repair_event_us: None,
        }
    }

    pub fn config(&self) -> &FilterConfig {
        &self.cfg
    }

    pub fn is_aligned(&self) -> bool {
        self.aligned
    }

    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// Time of the latest IMU sample integrated, autopilot µs.
    pub fn time_us(&self) -> Option<u64> {
        self.last_imu.map(|(t, _)| t)
    }

    /// Take the events raised since the last call.
    pub fn drain_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }

    pub(crate) fn event(&mut self, t_us: u64, severity: Severity, text: String) {
        match severity {
            Severity::Critical | Severity::Error => {
                tracing::error!(t_s = t_us as f64 * 1e-6, "{text}")
            }
            Severity::Warning => tracing::warn!(t_s = t_us as f64 * 1e-6, "{text}"),
            _ => tracing::info!(t_s = t_us as f64 * 1e-6, "{text}"),
        }
        self.events.push(Event {
            t_us,
            severity,
            text,
        });
    }

    /// Feed one sample. Returns true when the sample was an IMU step that advanced an aligned
    /// solution (a new estimate is available from `estimate()`).
    pub fn push(&mut self, s: &Sample) -> bool {
        match &s.data {
            SampleData::Imu(imu) => {
                // The sample describes the motion `imu_delay_ms` before its stamp (the sender's
                // anti-aliasing low-pass); the inertial timeline runs on that time.
                let t = s.t_us.saturating_sub((self.cfg.imu_delay_ms * 1e3) as u64);
                return self.imu_step(t, imu);
            }
            SampleData::Mag(m) => self.on_mag(s.t_us, &m.field_gauss),
            SampleData::Gps(g) => self.on_gps(s.t_us, g),
            SampleData::Baro(b) => self.on_baro(s.t_us, b),
            SampleData::Attitude(a) => self.on_attitude(s.t_us, a),
            SampleData::Vision(v) => self.on_vision(s.t_us, v),
            SampleData::Odometry(o) => self.on_odometry(s.t_us, o),
            SampleData::WheelSpeed(w) => self.on_wheel_speed(s.t_us, w),
            SampleData::Range(r) => self.on_range(s.t_us, r),
            SampleData::Flow(f) => self.on_flow(s.t_us, f),
            // Truth and the autopilot's own estimate are for scoring only.
            SampleData::Truth(_) | SampleData::AutopilotPosition(_) => {
                self.counters.samples_ignored += 1
            }
        }
        false
    }

    fn imu_step(&mut self, t_us: u64, imu: &Imu) -> bool {
        if !(imu.gyro_rps.iter().all(|v| v.is_finite())
            && imu.accel_mps2.iter().all(|v| v.is_finite()))
        {
            self.counters.imu_rejected += 1;
            tracing::warn!(t_us, "IMU sample with non-finite values rejected");
            return false;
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
            return false;
        }
        let clip_run = self.imu_clip.end();
        self.first_imu_us.get_or_insert(t_us);
        let Some((t_prev, prev)) = self.last_imu else {
            self.last_imu = Some((t_us, *imu));
            return false;
        };
        if t_us <= t_prev {
            self.counters.imu_rejected += 1;
            return false;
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
            return false;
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
            return false;
        }
        if !self.aligned {
            self.leveller.push(t_us, imu);
            self.motion.push_imu(t_us, &imu.gyro_rps, &imu.accel_mps2);
            self.try_align(t_us);
            if self.aligned {
                self.history.push(t_us, self.nominal.nav);
            }
            return false;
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
        // Heading change: the rotation increment's NED-down component (rad).
        self.cov_turn_rad += (q_before * inc.phi).z.abs();
        self.cov_dt += dt;
        if self.cov_dt >= COV_INTERVAL_S - 1e-9 {
            self.flush_cov();
        }
        if !self.nav_finite() {
            self.realign(t_us, "non-finite state after an IMU step");
            return false;
        }
        self.history.push(t_us, self.nominal.nav);
        self.counters.imu_steps += 1;
        true
    }

    /// Hook (guard/cov_health.rs): the nominal state is finite.
    pub(crate) fn nav_finite(&self) -> bool {
        let n = &self.nominal;
        [
            n.nav.lat_rad,
            n.nav.lon_rad,
            n.nav.h_m,
            n.baro_bias_m,
            n.declination_rad,
        ]
        .iter()
        .chain(n.nav.v_ned.iter())
        .chain(n.nav.q_nb.coords.iter())
        .chain(n.gyro_bias.iter())
        .chain(n.accel_bias.iter())
        .chain(n.gps_bias_m.iter())
        .all(|v| v.is_finite())
    }

    /// Hook (guard/cov_health.rs): check the covariance after a prediction or update, repair it
    /// and say so (at most one event per 10 s; every repair is counted).
    pub(crate) fn cov_guard(&mut self, t_us: u64) {
        let f = super::guard::cov_health::check_and_repair(&mut self.p);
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

    /// Start again from alignment (a broken state, an autopilot reboot): the estimate stops
    /// until the vehicle is aligned again, still or in motion; the origin is kept.
    pub(crate) fn realign(&mut self, t_us: u64, why: &str) {
        self.counters.realignments += 1;
        self.aligned = false;
        self.health.aligned = false;
        self.health.gps_glitch = false;
        self.leveller = Leveller::new(1.0);
        self.motion.clear();
        self.first_imu_us = Some(t_us);
        self.history.clear();
        self.gps_recovery.clear();
        self.gps_consistency.clear();
        self.gps_inconsistent = false;
        self.gps_pos_rejected_since = None;
        self.imu_clip = Default::default();
        self.cov_dt = 0.0;
        self.cov_fn_dt = Vector3::zeros();
        self.cov_turn_rad = 0.0;
        if !self.nav_finite() {
            self.nominal.gyro_bias = Vector3::zeros();
            self.nominal.accel_bias = Vector3::zeros();
            self.nominal.baro_bias_m = 0.0;
            self.nominal.gps_bias_m = Vector3::zeros();
            self.nominal.declination_rad = 0.0;
        }
        self.event(
            t_us,
            Severity::Warning,
            format!("{why}: re-aligning (estimate paused until aligned again)"),
        );
    }

    /// A new epoch of the autopilot's clock (a reboot): the position prior and the rest of the
    /// state are re-derived by a new alignment rather than kept.
    pub fn on_new_epoch(&mut self, t_us: u64) {
        if self.aligned {
            self.realign(t_us, "autopilot reboot (new boot clock)");
        }
    }

    /// Cross an IMU gap of `dt` s: the vehicle keeps moving, so carry the position at constant
    /// velocity (NED, m) and add the uncertainty of an unknown acceleration of 1-σ
    /// `GAP_ACCEL_SD_MPS2` per axis over the gap (velocity a·T, position ½ a T², correlated),
    /// on top of the process noise.
    fn bridge_gap(&mut self, t_us: u64, dt: f64) {
        self.flush_cov();
        let c_nb = self.nominal.nav.q_nb.to_rotation_matrix().into_inner();
        let turn = (self.nominal.nav.q_nb * self.body_rate()).z.abs() * dt;
        propagate_cov(&mut self.p, &c_nb, &Vector3::zeros(), dt, turn, &self.noise);
        let mut dx = super::state::ErrVec::zeros();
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
    pub(crate) fn flush_cov(&mut self) {
        if self.cov_dt <= 0.0 {
            return;
        }
        let f_n = self.cov_fn_dt / self.cov_dt;
        let c_nb = self.nominal.nav.q_nb.to_rotation_matrix().into_inner();
        propagate_cov(
            &mut self.p,
            &c_nb,
            &f_n,
            self.cov_dt,
            self.cov_turn_rad,
            &self.noise,
        );
        // The GPS bias's expected value decays with the same first-order Gauss–Markov model as
        // its covariance (predict.rs): E[b(t+T)] = e^(−T/τ) b(t), NED m (Brown & Hwang §4.2).
        self.nominal.gps_bias_m *= self.noise.gps_bias_decay(self.cov_dt);
        self.cov_dt = 0.0;
        self.cov_fn_dt = Vector3::zeros();
        self.cov_turn_rad = 0.0;
        if let Some((t, _)) = self.last_imu {
            self.cov_guard(t);
        }
    }

    /// The state at a measurement's time of validity, and whether it is usable.
    pub(crate) fn state_at(&mut self, t_us: u64) -> Option<NavState> {
        let st = self.history.at(t_us);
        if st.is_none() {
            self.counters.samples_too_old += 1;
        }
        st
    }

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

    /// Initial covariance after alignment.
    pub(crate) fn init_covariance(&mut self, pos_sd: f64, alt_sd: f64, yaw_sd_rad: f64) {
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
        p[(DECL, DECL)] = c.declination_init_sd_deg.to_radians().powi(2)
            + c.mag_residual_deg.to_radians().powi(2) / 2.0;
        for i in 0..3 {
            let sd = if i < 2 {
                c.gps_bias_sd_m
            } else {
                c.gps_bias_vert_sd_m
            };
            p[(GPSB + i, GPSB + i)] = sd * sd;
        }
        self.p = p;
    }

    /// The current estimate (at the latest IMU time), or `None` before alignment.
    pub fn estimate(&self) -> Option<Estimate> {
        if !self.aligned || !self.nav_finite() {
            return None;
        }
        let (t_us, imu) = self.last_imu?;
        let nav = &self.nominal.nav;
        let pos_ned_m = match self.origin {
            Some(o) => o.ned_of(nav.lat_rad, nav.lon_rad, nav.h_m),
            None => Vector3::zeros(),
        };
        let mut cov = crate::estimate::NavCovariance::zeros();
        cov.copy_from(&self.p.fixed_view::<9, 9>(0, 0));
        let sd = |start: usize| {
            Vector3::new(
                self.p[(start, start)].max(0.0).sqrt(),
                self.p[(start + 1, start + 1)].max(0.0).sqrt(),
                self.p[(start + 2, start + 2)].max(0.0).sqrt(),
            )
        };
        Some(Estimate {
            t_us,
            lat_rad: nav.lat_rad,
            lon_rad: nav.lon_rad,
            alt_msl_m: nav.h_m,
            pos_ned_m,
            origin: self.origin,
            vel_ned_mps: nav.v_ned,
            q_nb: nav.q_nb,
            rates_rps: imu.gyro_rps - self.nominal.gyro_bias,
            gyro_bias_rps: self.nominal.gyro_bias,
            accel_bias_mps2: self.nominal.accel_bias,
            cov,
            gyro_bias_sd_rps: sd(BG),
            accel_bias_sd_mps2: sd(BA),
            health: Health {
                dead_reckoning: t_us.saturating_sub(self.last_pos_fused_us) > DEAD_RECKONING_US,
                ..self.health
            },
            aid: self.aid,
        })
    }

    /// Bias-corrected body rate of the latest IMU sample, rad/s.
    pub(crate) fn body_rate(&self) -> Vector3<f64> {
        self.last_imu
            .map(|(_, imu)| imu.gyro_rps - self.nominal.gyro_bias)
            .unwrap_or_else(Vector3::zeros)
    }

    /// Whether auxiliary aiding may be fused now.
    pub(crate) fn aux_ready(&self) -> bool {
        self.aligned && self.cfg.use_aux_aiding && self.kind() == FilterKind::Eskf
    }

    /// Bias-corrected specific force of the latest IMU sample, body FRD, m/s².
    pub(crate) fn body_accel(&self) -> Vector3<f64> {
        self.last_imu
            .map(|(_, imu)| imu.accel_mps2 - self.nominal.accel_bias)
            .unwrap_or_else(Vector3::zeros)
    }

    /// Baro bias (m) and declination (rad) with their 1-σ, for reports.
    pub fn extra_states(&self) -> [(f64, f64); 2] {
        [
            (
                self.nominal.baro_bias_m,
                self.p[(BARO, BARO)].max(0.0).sqrt(),
            ),
            (
                self.nominal.declination_rad,
                self.p[(DECL, DECL)].max(0.0).sqrt(),
            ),
        ]
    }

    /// The full error covariance (for consistency tests).
    pub fn covariance(&self) -> &Cov {
        &self.p
    }

    pub(crate) fn kind(&self) -> FilterKind {
        self.cfg.kind
    }

    pub(crate) fn status(&self, kind: AidKind) -> &AidStatus {
        &self.aid[kind.index()]
    }
}
