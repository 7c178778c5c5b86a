//! Velocity aiding in the body frame: odometry (ODOMETRY body velocity) and wheel speed
//! (forward speed along body x, WHEEL_DISTANCE differenced).
//!
//! z = C_bn v_n + n (body FRD, m/s). With C_nb,true = (I + [δθ×]) Ĉ_nb,
//! C_bn,true = Ĉ_bn (I − [δθ×]), so to first order
//!   z = Ĉ_bn v̂ + Ĉ_bn δv + Ĉ_bn [v̂×] δθ,   ν = z − Ĉ_bn v̂,   H = [Ĉ_bn on δv, Ĉ_bn [v̂×] on δθ]
//! (Groves §16.3.2 for the odometer; wheel speed uses the first row only).

use crate::estimate::AidKind;
use crate::filter::estimator::Estimator;
use crate::filter::state::{Hmat, ATT, VEL};
use crate::ins::rotation::skew;
use crate::sample::{Odometry, WheelSpeed};
use nalgebra::{Matrix3, SMatrix, SVector};

impl Estimator {
    /// Body velocity predicted at `t_us` and its Jacobian rows.
    fn body_velocity_model(&mut self, t_us: u64) -> Option<(SVector<f64, 3>, Hmat<3>)> {
        let nav = self.state_for_update(t_us)?;
        let c_bn = nav.q_nb.inverse().to_rotation_matrix().into_inner();
        let v_b = c_bn * nav.v_ned;
        let mut h = Hmat::<3>::zeros();
        h.fixed_view_mut::<3, 3>(0, VEL).copy_from(&c_bn);
        h.fixed_view_mut::<3, 3>(0, ATT)
            .copy_from(&(c_bn * skew(&nav.v_ned)));
        Some((v_b, h))
    }

    pub(crate) fn on_odometry(&mut self, t_us: u64, o: &Odometry) {
        if !self.aux_ready() || !o.vel_body_mps.iter().all(|x| x.is_finite()) || o.sigma_mps <= 0.0
        {
            self.counters.samples_ignored += 1;
            return;
        }
        let Some((v_b, h)) = self.body_velocity_model(t_us) else {
            return;
        };
        let r = Matrix3::identity() * o.sigma_mps.powi(2);
        let gate = self.gates.aux3;
        self.fuse(
            AidKind::Odometry,
            t_us,
            &o.vel_body_mps,
            &(o.vel_body_mps - v_b),
            &h,
            &r,
            gate,
        );
    }

    pub(crate) fn on_wheel_speed(&mut self, t_us: u64, w: &WheelSpeed) {
        if !self.aux_ready() || !w.speed_mps.is_finite() || w.sigma_mps <= 0.0 {
            self.counters.samples_ignored += 1;
            return;
        }
        let Some((v_b, h3)) = self.body_velocity_model(t_us) else {
            return;
        };
        let h: Hmat<1> = h3
            .fixed_view::<1, { crate::filter::state::N }>(0, 0)
            .into_owned();
        let z = SVector::<f64, 1>::new(w.speed_mps);
        let r = SMatrix::<f64, 1, 1>::new(w.sigma_mps.powi(2));
        let gate = self.gates.aux1;
        self.fuse(
            AidKind::WheelSpeed,
            t_us,
            &z,
            &SVector::<f64, 1>::new(w.speed_mps - v_b.x),
            &h,
            &r,
            gate,
        );
    }
}
