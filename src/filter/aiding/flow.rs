//! Optical-flow velocity aiding (OPTICAL_FLOW_RAD, a downward camera with axes along the body's).
//!
//! MAVLink's sign convention (OPTICAL_FLOW_RAD.integrated_x/y): a right-handed rotation about an
//! axis gives positive flow about it; linear motion along +y gives negative flow about x, along
//! +x positive flow about y. With the gyro part removed, the translational flow rate (rad/s) is
//!   z = ((∫flow − ∫gyro)/T) = (−v_b,y / d, +v_b,x / d),   d = distance along the camera axis
//! so z = (1/d) M C_bn v with M = [[0, −1, 0], [1, 0, 0]], and as for odometry
//!   H = (1/d) M [Ĉ_bn on δv, Ĉ_bn [v̂×] on δθ] (the distance's own error is left out).
//! The distance comes from the message, else from the rangefinder's ground or the origin height.

use super::source::{AidingSource, SampleKind};
use crate::estimate::{AidKind, AidStatus};
use crate::filter::config::FilterConfig;
use crate::filter::core::FilterCore;
use crate::filter::state::{Hmat, ATT, VEL};
use crate::ins::rotation::skew;
use crate::kalman::chi2;
use crate::sample::{OpticalFlow, SampleData};
use nalgebra::{Matrix2, SMatrix, Vector2};

/// Shortest distance (m) at which flow is used.
const MIN_DISTANCE_M: f64 = 0.3;

#[derive(Debug, Clone)]
pub(crate) struct FlowSource {
    status: AidStatus,
    /// χ² threshold, 2 degrees of freedom.
    gate: f64,
}

impl FlowSource {
    pub(crate) fn new(cfg: &FilterConfig) -> Self {
        Self {
            status: AidStatus::default(),
            gate: chi2::quantile(cfg.aux_gate_prob, 2.0),
        }
    }

    fn on_flow(&mut self, core: &mut FilterCore, t_us: u64, f: &OpticalFlow) {
        let valid = f.integration_s > 1e-3
            && f.flow_rad.iter().chain(&f.gyro_rad).all(|x| x.is_finite())
            && f.quality >= core.cfg().flow_min_quality;
        if !valid || !core.aux_ready() {
            core.ignored();
            return;
        }
        let Some(nav) = core.state_for_update(t_us) else {
            return;
        };
        let (roll, pitch, _) = nav.q_nb.euler_angles();
        let tilt = roll.cos() * pitch.cos();
        let height = || {
            let o = core.origin()?;
            let p = o.ned_of(nav.lat_rad, nav.lon_rad, nav.h_m);
            Some(core.ground_d().unwrap_or(0.0) - p.z)
        };
        let distance = f
            .distance_m
            .filter(|d| *d >= MIN_DISTANCE_M)
            .or_else(|| height().map(|h| h / tilt.max(0.5)));
        let Some(d) = distance.filter(|d| *d >= MIN_DISTANCE_M) else {
            core.ignored();
            return;
        };
        let c_bn = nav.q_nb.inverse().to_rotation_matrix().into_inner();
        let m = SMatrix::<f64, 2, 3>::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0) / d;
        let predicted = m * (c_bn * nav.v_ned);
        let z = Vector2::new(
            (f.flow_rad[0] - f.gyro_rad[0]) / f.integration_s,
            (f.flow_rad[1] - f.gyro_rad[1]) / f.integration_s,
        );
        let mut h = Hmat::<2>::zeros();
        h.fixed_view_mut::<2, 3>(0, VEL).copy_from(&(m * c_bn));
        h.fixed_view_mut::<2, 3>(0, ATT)
            .copy_from(&(m * c_bn * skew(&nav.v_ned)));
        let r = Matrix2::identity() * core.cfg().flow_sd_rps.powi(2);
        core.fuse(
            &mut self.status,
            t_us,
            &z,
            &(z - predicted),
            &h,
            &r,
            self.gate,
        );
    }
}

impl AidingSource for FlowSource {
    fn on_sample(&mut self, core: &mut FilterCore, t_us: u64, data: &SampleData) -> bool {
        let SampleData::Flow(f) = data else {
            return false;
        };
        self.on_flow(core, t_us, f);
        true
    }

    fn takes(&self) -> Option<SampleKind> {
        Some(SampleKind::Flow)
    }

    fn status(&self, aid: &mut [AidStatus; 11]) {
        aid[AidKind::Flow.index()] = self.status;
    }
}
