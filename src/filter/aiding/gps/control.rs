//! GPS position control: how long position has been rejected, the glitch flag and its
//! messages, and the optional reset onto GPS after a long rejection (`gps_reset_after_s`,
//! EKF3-like; off by default so that a spoofer cannot drag the filter).

use super::fusion::reset_position;
use crate::estimate::AidStatus;
use crate::filter::core::FilterCore;
use crate::filter::events::Severity;
use crate::kalman::update::UpdateResult;
use nalgebra::Vector3;

#[derive(Debug, Clone, Default)]
pub(crate) struct Rejection {
    /// Since when position has been rejected or refused, µs.
    since: Option<u64>,
    /// Rejected longer than `gps_glitch_timeout_s`, or refused by the spoofing check.
    glitch: bool,
}

impl Rejection {
    pub(crate) fn glitch(&self) -> bool {
        self.glitch
    }

    /// The spoofing check refused the fix (discrepancy `d`, m) before the filter saw it.
    pub(crate) fn refuse(
        &mut self,
        core: &mut FilterCore,
        status: &mut AidStatus,
        t_us: u64,
        z: &Vector3<f64>,
        innov: &Vector3<f64>,
        d: f64,
    ) {
        status.t_us = t_us;
        status.observation = [z.x, z.y, z.z];
        status.innovation = [innov.x, innov.y, innov.z];
        status.fused = false;
        status.rejected_count += 1;
        self.since.get_or_insert(t_us);
        if !self.glitch {
            self.glitch = true;
            let w = core.cfg().gps_consistency_window_s;
            core.event(
                t_us,
                Severity::Warning,
                format!("GPS position moved {d:.1} m more than its velocity over {w:.0} s: spoofing suspected, GPS position refused"),
            );
        }
    }

    /// After a position update `res` (innovation `innov`, m): end or extend the rejection,
    /// raise the glitch flag after the timeout, reset onto GPS when so configured and the
    /// velocity (`vel_fused`) still agrees.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn after_update(
        &mut self,
        core: &mut FilterCore,
        status: &mut AidStatus,
        vel_fused: bool,
        t_us: u64,
        innov: &Vector3<f64>,
        res: &UpdateResult<3>,
        (sd_h, sd_v): (f64, f64),
    ) {
        if res.fused() {
            core.position_fused(t_us);
            if let Some(since) = self.since.take() {
                if self.glitch {
                    core.event(
                        t_us,
                        Severity::Notice,
                        format!(
                            "GPS position accepted again after {:.1} s of rejection",
                            (t_us.saturating_sub(since)) as f64 * 1e-6
                        ),
                    );
                }
            }
            self.glitch = false;
            return;
        }
        let since = *self.since.get_or_insert(t_us);
        let rejected_s = t_us.saturating_sub(since) as f64 * 1e-6;
        if rejected_s > core.cfg().gps_glitch_timeout_s && !self.glitch {
            self.glitch = true;
            core.event(
                t_us,
                Severity::Warning,
                format!(
                    "GPS position rejected for {rejected_s:.1} s (innovation {:.1} m, test ratio {:.0}): glitch or spoofing suspected, holding inertial solution",
                    innov.norm(),
                    res.test_ratio
                ),
            );
        }
        let reset_after = core.cfg().gps_reset_after_s;
        if reset_after > 0.0 && rejected_s > reset_after && vel_fused {
            core.event(
                t_us,
                Severity::Warning,
                format!(
                    "GPS position reset after {rejected_s:.1} s of rejection (gps_reset_after_s)"
                ),
            );
            reset_position(core, status, t_us, innov, sd_h, sd_v);
            self.since = None;
            self.glitch = false;
        }
    }
}
