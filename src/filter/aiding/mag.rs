//! Magnetometer heading aiding with a declination state; the compass's heading noise from
//! its spread while the vehicle is still before alignment.
//!
//! The body field rotated to NED with the estimated attitude, m_n = Ĉ_nb m_b, points at
//! horizontal angle α = atan2(m_E, m_N), which for the true attitude equals the declination D.
//! With C_nb,true = (I + [δθ×]) Ĉ_nb: m_n,true = m_n − [m_n×] δθ, so to first order
//!   α(m_n) = D̂ + δD + J [m_n×] δθ,   J = ∂α/∂m_n = (−m_E, m_N, 0) / (m_N² + m_E²)
//! with J [m_n×] = (m_N m_D / h², m_E m_D / h², −1), h² = m_N² + m_E². ν = wrap(α − D̂),
//! H = [J [m_n×] on δθ, +1 on δD]. The tilt terms carry the field's inclination into the
//! heading, as they should. H is evaluated at the predicted field, horizontal part h (cos D̂,
//! sin D̂), not at the measured m_n: with the measured one the tilt coefficient m_E m_D / h²
//! shares the noise of m_E with ν, E[H ν] ≠ 0, and every update pushes tilt (and the
//! accelerometer bias it trades with) the same way.
//!
//! Hard iron: the field is corrected by the body-frame offset state b̂ (EKF3's body magnetic
//! field states, AP_NavEKF3_MagFusion.cpp; PX4 EKF2's mag_B): m_b,true = m_b − b̂ − δb, so
//! m_n = Ĉ_nb (m_b − b̂) = m_n,true − [m_n×] δθ ... + Ĉ_nb δb, so α(m_n) gains +J Ĉ_nb δb. With heading-only fusion b is observable only
//! as the heading changes (a constant offset at one heading is indistinguishable from the
//! declination): turns make it known, and its σ says how well.
//!
//! Noise: `mag_heading_sd_deg` (raised to the still window's spread), the heading change over
//! the delay's uncertainty, and the soft iron a calibration leaves, k |B| per axis
//! (`mag_soft_iron_frac`, mag_field.rs), which turns the heading by k |B| / |B_h| rad.
//!
//! Which model runs (`mag_fusion`, EKF3's EK3_MAG_CAL): heading on the ground, where the field
//! near the ground and the vehicle standing still make the 3-axis states poorly observable; the
//! 3-axis field (mag_field.rs: earth field, body offset and attitude) from the first time the
//! vehicle is airborne and 2.5 m above where it aligned (EKF3's final in-flight yaw reset
//! height, EKF3_MAG_FINAL_RESET_ALT), or from an alignment in flight, to the end of the flight.
//! After touch-down it stays: the offset's variance grows there by the motors' share (below),
//! so the field's change at the motors' stop goes to the offset; switching back to the heading
//! at touch-down (as EKF3 does, clearing finalInflightMagInit on the ground,
//! AP_NavEKF3_Control.cpp) would leave the offset learnt in flight to a fusion that can hardly
//! observe it. The 3-axis model needs the World Magnetic Model at the origin to start from;
//! without an origin the heading stays in use. The anomaly check runs before either: a
//! disturbed field is fused by neither.
//!
//! Motor interference: the field of the motor currents is fixed in the body and proportional to
//! them (ArduPilot's COMPASS_MOT_* model); with COMPASS_MOTCT = 0, ArduPilot's default, nothing
//! removes it, so it is part of the offset state while the motors run and gone while they do
//! not. A multirotor's motors start at take-off and stop at landing, so at each lift-off and
//! touch-down (mag_motors.rs: the estimator's own land detector) the offset's variance grows by
//! `mag_motor_sd_gauss`² per axis (a plane's motor starts with its take-off roll and stops at
//! the end of its rollout, mag_motors.rs); at an alignment in motion (already flying) every vehicle's
//! offset starts with it. The offset's change is then attributed to the offset rather than
//! pulling the heading.

use super::mag_anomaly::{Anomaly, AnomalyCheck};
use super::mag_field;
use super::mag_motors::FlightPhase;
use super::source::{AidingSource, Aligned, SampleKind};
use crate::estimate::{AidKind, AidStatus, Health};
use crate::filter::config::{FilterConfig, FilterKind, MagFusion};
use crate::filter::core::FilterCore;
use crate::filter::state::{Hmat, ATT, DECL, MAGB};
use crate::filter::timing::Delays;
use crate::filter::vehicle::VehicleClass;
use crate::ins::mechanization::NavState;
use crate::ins::rotation::{skew, wrap_pi};
use crate::ins::wmm::MagField;
use crate::kalman::chi2;
use crate::sample::SampleData;
use nalgebra::{RowVector3, SMatrix, SVector, Vector3};

/// Height above the alignment height from which `mag_fusion = "auto"` fuses the 3-axis field,
/// m (EKF3_MAG_FINAL_RESET_ALT, AP_NavEKF3_core.h).
const FIELD_FROM_HEIGHT_M: f64 = 2.5;

/// Minimum interval between fused magnetometer samples, µs (RAW_IMU carries the field at
/// the IMU rate; 10 Hz is plenty for heading and keeps correlated noise from over-counting).
const MAG_INTERVAL_US: u64 = 100_000;

/// Running mean and variance of the magnetometer before alignment (exponential window of
/// `MAG_SPREAD_N` samples), so that a noisy compass gets a heading noise to match.
#[derive(Debug, Clone, Copy)]
struct MagSpread {
    mean: Vector3<f64>,
    var: Vector3<f64>,
    n: u32,
}

const MAG_SPREAD_N: f64 = 200.0;

impl MagSpread {
    fn new() -> Self {
        Self {
            mean: Vector3::zeros(),
            var: Vector3::zeros(),
            n: 0,
        }
    }

    fn push(&mut self, m: &Vector3<f64>) {
        self.n = self.n.saturating_add(1);
        let a = (1.0 / self.n as f64).max(1.0 / MAG_SPREAD_N);
        let d = m - self.mean;
        self.mean += d * a;
        self.var = (self.var + d.component_mul(&d) * a) * (1.0 - a);
    }

    /// Heading noise variance (rad²) of single samples of a level compass: the horizontal
    /// spread over the horizontal field, σ_ψ ≈ √(σ_x² + σ_y²) / |B_h|. `None` with too few samples.
    fn heading_var(&self) -> Option<f64> {
        let bh2 = self.mean.x * self.mean.x + self.mean.y * self.mean.y;
        (self.n >= 20 && bh2 > 1e-4).then(|| (self.var.x + self.var.y) / bh2)
    }

    /// Per-axis noise variance (gauss²) of single samples: the mean of the three axes' spread.
    fn field_var(&self) -> Option<f64> {
        (self.n >= 20).then(|| self.var.sum() / 3.0)
    }
}

/// The compass: its status, fusion rate limit, still-window spread and heading noise.
#[derive(Debug, Clone)]
pub(crate) struct MagSource {
    status: AidStatus,
    last_fused_us: u64,
    spread: MagSpread,
    /// Heading noise variance used for fusion, rad² (`mag_heading_sd_deg`, raised at alignment
    /// to what the still window shows when that is larger).
    heading_var: f64,
    /// χ² threshold, 1 degree of freedom.
    gate: f64,
    /// 3-axis noise variance per axis, gauss² (`mag_field_sd_gauss`, raised at alignment like
    /// the heading's), and its χ² threshold for 3 degrees of freedom.
    field_var: f64,
    gate3: f64,
    /// The WMM at the origin and the anomaly check against it (set once the origin is known).
    wmm: Option<MagField>,
    anomaly: Option<AnomalyCheck>,
    /// Height (m above the ellipsoid) at the first fusion after alignment, and whether the
    /// 3-axis field is in use (latched to the end of the flight, as EKF3's final yaw reset).
    aligned_h_m: Option<f64>,
    field_on: bool,
    /// Airborne now (mag_motors.rs).
    airborne_now: bool,
    /// The filter aligned in motion: the vehicle is already flying, so `auto` fuses the 3-axis
    /// field from the start (EKF3 does its final in-flight yaw alignment as soon as it is in
    /// flight, `controlMagYawReset`; the 2.5 m climb is its test for a take-off it saw).
    aligned_in_motion: bool,
    /// The record of the declination tie (a synthetic observation, not reported).
    tie_status: AidStatus,
    /// The field failed the anomaly check at the last sample (logged on change).
    disturbed: bool,
    /// Lift-off and touch-down, for the motor interference and the model (module docs).
    phase: FlightPhase,
    /// The motors' share of the offset variance is still to be added (aligned in motion).
    motors_pending: bool,
}

impl MagSource {
    pub(crate) fn new(cfg: &FilterConfig) -> Self {
        Self {
            status: AidStatus::default(),
            last_fused_us: 0,
            spread: MagSpread::new(),
            heading_var: cfg.mag_heading_sd_deg.to_radians().powi(2),
            gate: chi2::quantile(cfg.mag_gate_prob, 1.0),
            field_var: cfg.mag_field_sd_gauss.powi(2),
            gate3: chi2::quantile(cfg.mag_gate_prob, 3.0),
            wmm: None,
            anomaly: None,
            aligned_h_m: None,
            field_on: false,
            airborne_now: false,
            aligned_in_motion: false,
            tie_status: AidStatus::default(),
            disturbed: false,
            phase: FlightPhase::default(),
            motors_pending: false,
        }
    }

    /// The motors started or stopped (module docs): the offset's variance grows by the
    /// interference's, per axis, gauss².
    fn track_motors(&mut self, core: &mut FilterCore, t_us: u64, nav: &NavState) {
        let plane = core.vehicle() == VehicleClass::FixedWing;
        let phase = self.phase.update(t_us, nav.h_m, nav.v_ned.norm(), plane);
        let air = phase.airborne;
        self.airborne_now = air;
        if phase.motors_changed || self.motors_pending {
            let var = core.cfg().mag_motor_sd_gauss.powi(2);
            for i in 0..3 {
                core.add_variance(MAGB + i, var);
            }
            tracing::debug!(
                airborne = air,
                "compass: motor interference changes the offset"
            );
            self.motors_pending = false;
        }
    }

    /// Whether `m_n` is the earth's field as far as the anomaly check can tell; a disturbed
    /// sample counts as rejected (mag_anomaly.rs).
    fn field_ok(&mut self, core: &FilterCore, m_n: &Vector3<f64>) -> bool {
        if self.wmm.is_none() {
            let cfg = core.cfg();
            self.wmm = core.origin().and_then(|o| {
                crate::ins::wmm::field(o.lat_rad, o.lon_rad, o.alt_msl_m, cfg.wmm_year)
            });
            self.anomaly = self.wmm.map(|w| {
                AnomalyCheck::new(&w, cfg.mag_check_strength_gauss, cfg.mag_check_incl_deg)
            });
        }
        let found = self.anomaly.map_or(Anomaly::None, |a| a.check(m_n));
        let disturbed = found != Anomaly::None;
        if disturbed != self.disturbed {
            match found {
                Anomaly::Strength(d) => tracing::warn!(
                    excess_gauss = d,
                    "compass field strength differs from the WMM: heading not fused"
                ),
                Anomaly::Inclination(d) => tracing::warn!(
                    excess_deg = d.to_degrees(),
                    "compass field inclination differs from the WMM: heading not fused"
                ),
                Anomaly::None => tracing::info!("compass field agrees with the WMM again"),
            }
            self.disturbed = disturbed;
        }
        if disturbed {
            self.status.rejected_count += 1;
        }
        !disturbed
    }

    // Not inlined into `on_sample` (see `AidingSource::on_sample`).
    #[inline(never)]
    fn on_mag(&mut self, core: &mut FilterCore, t_us: u64, m_b: &Vector3<f64>) {
        let norm = m_b.norm();
        if !norm.is_finite() || !(0.05..5.0).contains(&norm) {
            core.ignored();
            return;
        }
        core.latest.mag = Some(*m_b);
        if !core.is_aligned() {
            self.spread.push(m_b);
        }
        if !core.is_aligned()
            || !core.cfg().use_mag
            || core.kind() != FilterKind::Eskf
            || t_us < self.last_fused_us + MAG_INTERVAL_US
        {
            return;
        }
        self.last_fused_us = t_us;
        let t_valid = t_us.saturating_sub(Delays::us(core.cfg().delays.mag_ms));
        let Some(nav) = core.state_for_update(t_valid) else {
            return;
        };
        self.track_motors(core, t_valid, &nav);
        let m_n = nav.q_nb * (m_b - core.nominal().mag_bias_gauss);
        if !self.field_ok(core, &m_n) {
            return;
        }
        if self.use_field(core, &nav) {
            mag_field::fuse(
                core,
                &mut self.status,
                t_us,
                &nav,
                m_b,
                (self.field_var, self.gate3),
            );
            mag_field::tie_declination(core, &mut self.tie_status, t_us);
        } else {
            self.fuse_heading(core, t_us, &nav, &m_n);
        }
    }

    /// Whether the 3-axis field is fused now (`mag_fusion`, module docs); starts it (from the
    /// WMM, mag_field.rs) the first time it is.
    fn use_field(&mut self, core: &mut FilterCore, nav: &NavState) -> bool {
        if self.field_on {
            return true;
        }
        let h0 = *self.aligned_h_m.get_or_insert(nav.h_m);
        let wanted = match core.cfg().mag_fusion {
            MagFusion::Heading => false,
            MagFusion::Field => true,
            MagFusion::Auto => {
                self.airborne_now && (self.aligned_in_motion || nav.h_m - h0 > FIELD_FROM_HEIGHT_M)
            }
        };
        if let (true, Some(wmm)) = (wanted, self.wmm) {
            mag_field::start(core, &wmm);
            self.field_on = true;
            let n = core.nominal();
            tracing::info!(
                declination_deg = n.declination_rad.to_degrees(),
                bias_mgauss = ?(n.mag_bias_gauss * 1e3).as_slice(),
                "compass: 3-axis field fusion from here (earth field from the WMM)"
            );
        }
        self.field_on
    }

    /// Heading fusion of the corrected field rotated to NED, `m_n` (module docs).
    fn fuse_heading(
        &mut self,
        core: &mut FilterCore,
        t_us: u64,
        nav: &NavState,
        m_n: &Vector3<f64>,
    ) {
        let horiz2 = m_n.x * m_n.x + m_n.y * m_n.y;
        if horiz2 < 1e-4 {
            return;
        }
        let alpha = m_n.y.atan2(m_n.x);
        let decl = core.nominal().declination_rad;
        let (sd, cd) = decl.sin_cos();
        let horiz = horiz2.sqrt();
        let m_pred = Vector3::new(horiz * cd, horiz * sd, m_n.z);
        let j = RowVector3::new(-m_pred.y, m_pred.x, 0.0) / horiz2;
        let h_att = j * skew(&m_pred);
        let mut h = Hmat::<1>::zeros();
        h.fixed_view_mut::<1, 3>(0, ATT).copy_from(&h_att);
        h[(0, DECL)] = 1.0;
        let c_nb = nav.q_nb.to_rotation_matrix().into_inner();
        h.fixed_view_mut::<1, 3>(0, MAGB).copy_from(&(j * c_nb));
        // Heading noise plus the heading change over the delay's uncertainty (rad), plus the
        // soft iron left: k |B| per axis across the horizontal field |B_h| (module docs).
        let yaw_rate = (nav.q_nb * core.body_rate()).z;
        let timing = yaw_rate * core.cfg().delays.sd_ms * 1e-3;
        let soft = core.cfg().mag_soft_iron_frac * m_n.norm() / horiz;
        let r = SMatrix::<f64, 1, 1>::new(self.heading_var + timing * timing + soft * soft);
        let innov = wrap_pi(alpha - decl);
        core.fuse(
            &mut self.status,
            t_us,
            &SVector::<f64, 1>::new(alpha),
            &SVector::<f64, 1>::new(innov),
            &h,
            &r,
            self.gate,
        );
    }
}

impl AidingSource for MagSource {
    fn on_sample(&mut self, core: &mut FilterCore, t_us: u64, data: &SampleData) -> bool {
        let SampleData::Mag(m) = data else {
            return false;
        };
        self.on_mag(core, t_us, &m.field_gauss);
        true
    }

    fn takes(&self) -> Option<SampleKind> {
        Some(SampleKind::Mag)
    }

    fn status(&self, aid: &mut [AidStatus; 11]) {
        aid[AidKind::Mag.index()] = self.status;
    }

    fn health(&self, h: &mut Health) {
        h.heading_ok = self.status.fused;
    }

    /// A noisy compass gets a heading noise to match its still-window spread.
    fn on_aligned(&mut self, how: Aligned) {
        self.aligned_h_m = None;
        self.field_on = false;
        self.aligned_in_motion = how.in_motion;
        self.phase.reset(how.in_motion);
        self.motors_pending = how.in_motion;
        if !how.adapted_still {
            return;
        }
        if let Some(v) = self.spread.field_var() {
            self.field_var = self.field_var.max(v);
        }
        if let Some(v) = self.spread.heading_var() {
            if v > self.heading_var {
                tracing::info!(
                    mag_heading_sd_deg = v.sqrt().to_degrees(),
                    "compass noisier than configured: heading noise raised to the still window's"
                );
                self.heading_var = v;
            }
        }
    }
}
