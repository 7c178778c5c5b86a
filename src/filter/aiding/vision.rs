//! External position aiding: a vision / motion-capture system's position in the local NED
//! frame about the estimator's origin (VISION_POSITION_ESTIMATE; the vision frame is taken to be
//! that NED frame). Without a GPS origin the first vision sample defines one at the current
//! nominal position, so vision alone can aid an indoor flight.
//!   ν = z_ned − p̂_ned(t),  H = [I₃ on δp],  R = diag(σ²) from the message (or the decoder's default).

use crate::estimate::{AidKind, GeoOrigin};
use crate::filter::estimator::Estimator;
use crate::filter::state::{Hmat, POS};
use crate::sample::VisionPosition;
use nalgebra::Matrix3;

impl Estimator {
    pub(crate) fn on_vision(&mut self, t_us: u64, v: &VisionPosition) {
        let valid = v.pos_ned_m.iter().all(|x| x.is_finite()) && v.sigma_m.iter().all(|s| *s > 0.0);
        if !valid || !self.aux_ready() {
            self.counters.samples_ignored += 1;
            return;
        }
        let origin = *self.origin.get_or_insert(GeoOrigin {
            lat_rad: self.nominal.nav.lat_rad,
            lon_rad: self.nominal.nav.lon_rad,
            alt_msl_m: self.nominal.nav.h_m,
        });
        let Some(nav) = self.state_for_update(t_us) else {
            return;
        };
        let p_hat = origin.ned_of(nav.lat_rad, nav.lon_rad, nav.h_m);
        let mut h = Hmat::<3>::zeros();
        h.fixed_view_mut::<3, 3>(0, POS)
            .copy_from(&Matrix3::identity());
        let r = Matrix3::from_diagonal(&v.sigma_m.component_mul(&v.sigma_m));
        let gate = self.gates.aux3;
        let res = self.fuse(
            AidKind::Vision,
            t_us,
            &v.pos_ned_m,
            &(v.pos_ned_m - p_hat),
            &h,
            &r,
            gate,
        );
        if res.fused() {
            self.last_pos_fused_us = t_us;
        }
    }
}
