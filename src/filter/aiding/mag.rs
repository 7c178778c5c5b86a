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

use super::mag_anomaly::{Anomaly, AnomalyCheck};
use super::source::AidingSource;
use crate::estimate::{AidKind, AidStatus, Health};
use crate::filter::config::{FilterConfig, FilterKind};
use crate::filter::core::FilterCore;
use crate::filter::state::{Hmat, ATT, DECL, MAGB};
use crate::filter::timing::Delays;
use crate::ins::rotation::{skew, wrap_pi};
use crate::kalman::chi2;
use crate::sample::SampleData;
use nalgebra::{RowVector3, SMatrix, SVector, Vector3};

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
    /// The anomaly check against the WMM at the origin (set once the origin is known).
    anomaly: Option<AnomalyCheck>,
    /// The field failed the anomaly check at the last sample (logged on change).
    disturbed: bool,
}

impl MagSource {
    pub(crate) fn new(cfg: &FilterConfig) -> Self {
        Self {
            status: AidStatus::default(),
            last_fused_us: 0,
            spread: MagSpread::new(),
            heading_var: cfg.mag_heading_sd_deg.to_radians().powi(2),
            gate: chi2::quantile(cfg.mag_gate_prob, 1.0),
            anomaly: None,
            disturbed: false,
        }
    }

    /// Whether `m_n` is the earth's field as far as the anomaly check can tell; a disturbed
    /// sample counts as rejected (mag_anomaly.rs).
    fn field_ok(&mut self, core: &FilterCore, m_n: &Vector3<f64>) -> bool {
        if self.anomaly.is_none() {
            let cfg = core.cfg();
            self.anomaly = core
                .origin()
                .and_then(|o| {
                    crate::ins::wmm::field(o.lat_rad, o.lon_rad, o.alt_msl_m, cfg.wmm_year)
                })
                .map(|w| {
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
        let m_n = nav.q_nb * (m_b - core.nominal().mag_bias_gauss);
        if !self.field_ok(core, &m_n) {
            return;
        }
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
        // Heading noise plus the heading change over the delay's uncertainty (rad).
        let yaw_rate = (nav.q_nb * core.body_rate()).z;
        let timing = yaw_rate * core.cfg().delays.sd_ms * 1e-3;
        let r = SMatrix::<f64, 1, 1>::new(self.heading_var + timing * timing);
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

    fn status(&self, aid: &mut [AidStatus; 10]) {
        aid[AidKind::Mag.index()] = self.status;
    }

    fn health(&self, h: &mut Health) {
        h.heading_ok = self.status.fused;
    }

    /// A noisy compass gets a heading noise to match its still-window spread.
    fn on_aligned(&mut self, adapt_noise: bool) {
        if !adapt_noise {
            return;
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
