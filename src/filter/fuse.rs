//! The estimator's side of the one gated update: run `kalman::update::gated_update` on the
//! error state, inject the estimated error into the nominal state and its history, and keep
//! the per-source status record (observation, innovation, S, test ratio, fused/rejected).

use super::estimator::Estimator;
use super::state::{ErrVec, Hmat};
use crate::estimate::AidKind;
use crate::ins::mechanization::NavState;
use crate::kalman::update::{gated_update, UpdateResult};
use nalgebra::{SMatrix, SVector};

impl Estimator {
    /// Inject an estimated error into the nominal state and the whole state history.
    pub(crate) fn apply_correction(&mut self, dx: &ErrVec) {
        self.nominal.inject(dx);
        let (lat, h) = (self.nominal.nav.lat_rad, self.nominal.nav.h_m);
        self.history.correct(dx, lat, h);
    }

    /// The state at a measurement's time of validity, with the covariance brought up to date
    /// first; `None` (counted) when the time is older than the history.
    pub(crate) fn state_for_update(&mut self, t_us: u64) -> Option<NavState> {
        self.flush_cov();
        self.state_at(t_us)
    }

    /// Fuse an m-dimensional measurement with innovation `innov` = z − h(x̂), Jacobian `h`
    /// and covariance `r`, gated at χ² threshold `gate`. Returns the update result.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn fuse<const M: usize>(
        &mut self,
        kind: AidKind,
        t_us: u64,
        observation: &SVector<f64, M>,
        innov: &SVector<f64, M>,
        h: &Hmat<M>,
        r: &SMatrix<f64, M, M>,
        gate: f64,
    ) -> UpdateResult<M> {
        let mut dx = ErrVec::zeros();
        let res = gated_update(&mut dx, &mut self.p, innov, h, r, gate);
        if res.fused() {
            // Hook (guard/cov_health.rs): a non-finite correction is never injected.
            if dx.iter().all(|v| v.is_finite()) {
                self.apply_correction(&dx);
            }
            self.cov_guard(t_us);
        }
        let st = &mut self.aid[kind.index()];
        st.t_us = t_us;
        st.dof = M as u8;
        for i in 0..3 {
            let (o, v, s) = if i < M {
                (
                    observation[i],
                    res.innovation[i],
                    res.innovation_cov[(i, i)],
                )
            } else {
                (f64::NAN, f64::NAN, f64::NAN)
            };
            st.observation[i] = o;
            st.innovation[i] = v;
            st.innovation_var[i] = s;
        }
        st.nis = res.nis;
        st.test_ratio = res.test_ratio;
        st.fused = res.fused();
        if res.fused() {
            st.fused_count += 1;
        } else {
            st.rejected_count += 1;
        }
        res
    }
}
