//! The body-frame velocity model shared by odometry and wheel speed, and its air-relative form
//! shared by multirotor drag and synthetic sideslip.
//!
//! z = C_bn v_n + n (body FRD, m/s). With C_nb,true = (I + [δθ×]) Ĉ_nb,
//! C_bn,true = Ĉ_bn (I − [δθ×]), so to first order
//!   z = Ĉ_bn v̂ + Ĉ_bn δv + Ĉ_bn [v̂×] δθ,   ν = z − Ĉ_bn v̂,   H = [Ĉ_bn on δv, Ĉ_bn [v̂×] on δθ]
//! (Groves §16.3.2 for the odometer; wheel speed uses the first row only).

use crate::filter::core::FilterCore;
use crate::filter::state::{Hmat, ATT, VEL, WIND};
use crate::ins::mechanization::NavState;
use crate::ins::rotation::skew;
use nalgebra::{SVector, Vector2, Vector3};

/// Body velocity predicted at `t_us` (body FRD, m/s) and its Jacobian rows.
pub(crate) fn model(core: &mut FilterCore, t_us: u64) -> Option<(SVector<f64, 3>, Hmat<3>)> {
    let nav = core.state_for_update(t_us)?;
    let c_bn = nav.q_nb.inverse().to_rotation_matrix().into_inner();
    Some((c_bn * nav.v_ned, jacobian(&nav)))
}

/// The Jacobian rows of C_bn v_n at `nav` (the drag model, drag.rs, uses it with the
/// air-relative velocity in place of `v_ned`).
pub(crate) fn jacobian(nav: &NavState) -> Hmat<3> {
    let c_bn = nav.q_nb.inverse().to_rotation_matrix().into_inner();
    let mut h = Hmat::<3>::zeros();
    h.fixed_view_mut::<3, 3>(0, VEL).copy_from(&c_bn);
    h.fixed_view_mut::<3, 3>(0, ATT)
        .copy_from(&(c_bn * skew(&nav.v_ned)));
    h
}

/// The velocity relative to the air in body axes, v_r = C_bn (v_n − w_n) (body FRD, m/s; w_n the
/// horizontal wind `wind_ne`, NED m/s), and its Jacobian rows: the body-velocity model above at
/// v̂_n − ŵ_n on δv and δθ, and −C_bn E on the wind states δw (E: the north and east columns).
pub(crate) fn air_relative(nav: &NavState, wind_ne: &Vector2<f64>) -> (Vector3<f64>, Hmat<3>) {
    let w = Vector3::new(wind_ne.x, wind_ne.y, 0.0);
    let air = NavState {
        v_ned: nav.v_ned - w,
        ..*nav
    };
    let c_bn = nav.q_nb.inverse().to_rotation_matrix().into_inner();
    let mut h = jacobian(&air);
    for i in 0..3 {
        for k in 0..2 {
            h[(i, WIND + k)] = -c_bn[(i, k)];
        }
    }
    (c_bn * air.v_ned, h)
}
