//! The origin of the local NED frame from the first good GPS fix (when alignment had none, or
//! only vision had made one up): the position moves there, the history restarts, and the
//! position prior comes from the fix.

use super::fusion::position_prior_from_fix;
use crate::estimate::GeoOrigin;
use crate::filter::config::FilterConfig;
use crate::filter::core::FilterCore;
use crate::filter::events::Severity;
use crate::sample::Gps;

/// A GPS fix good enough to set the origin.
pub(crate) fn good_for_origin(cfg: &FilterConfig, g: &Gps) -> bool {
    g.fix_type >= cfg.gps_min_fix
        && g.lat_rad.is_finite()
        && g.lon_rad.is_finite()
        && g.alt_msl_m.is_finite()
        && g.h_acc_m.is_none_or(|h| h <= cfg.gps_origin_max_hacc_m)
}

/// Set the origin at fix `g` (stamped `t_us`) if it is good enough.
pub(crate) fn set_origin_from(core: &mut FilterCore, t_us: u64, g: &Gps) {
    if !good_for_origin(core.cfg(), g) {
        return;
    }
    let o = GeoOrigin {
        lat_rad: g.lat_rad,
        lon_rad: g.lon_rad,
        alt_msl_m: g.alt_msl_m,
    };
    core.set_origin_at(o);
    position_prior_from_fix(core, g);
    core.event(
        t_us,
        Severity::Info,
        format!(
            "origin set at {:.7} {:.7} {:.1} m MSL",
            g.lat_rad.to_degrees(),
            g.lon_rad.to_degrees(),
            g.alt_msl_m
        ),
    );
}
