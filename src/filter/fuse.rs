//! The per-source status record of one update (after PX4's `estimator_aid_source`):
//! observation, innovation, its variance S, NIS, test ratio, fused or rejected, and counts.
//! The core's `fuse` (core.rs) writes it after each gated update; each source owns its records.

use crate::estimate::AidStatus;
use crate::kalman::update::UpdateResult;
use nalgebra::SVector;

/// Record the outcome `res` of an m-dimensional update at `t_us` in `st`.
pub(crate) fn record_status<const M: usize>(
    st: &mut AidStatus,
    t_us: u64,
    observation: &SVector<f64, M>,
    res: &UpdateResult<M>,
) {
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
}
