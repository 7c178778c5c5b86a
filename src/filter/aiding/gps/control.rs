//! GPS position control: how long position has been rejected, the glitch flag and its
//! messages, the recovery onto a GPS the filter keeps rejecting when the evidence says the
//! filter is wrong (guard/gps_recovery.rs: the GPS self-consistent, the innovations one-sided),
//! and the optional unconditional reset after a long rejection (`gps_reset_after_s`,
//! EKF3-like; off by default so that a spoofer cannot drag the filter).

use super::fusion::{horizontal_velocity, position_prior_from_fix, reset_position};
use crate::estimate::AidStatus;
use crate::filter::core::FilterCore;
use crate::filter::events::Severity;
use crate::filter::guard::gps_recovery::GpsRecovery;
use crate::filter::state::{ErrVec, ATT, POS, VEL};
use crate::kalman::update::UpdateResult;
use crate::sample::Gps;
use nalgebra::{Vector2, Vector3};

#[derive(Debug, Clone, Default)]
pub(crate) struct Rejection {
    /// Since when position has been rejected or refused, µs.
    since: Option<u64>,
    /// Rejected longer than `gps_glitch_timeout_s`, or refused by the spoofing check.
    glitch: bool,
    /// The evidence for resetting onto GPS.
    recovery: GpsRecovery,
}

impl Rejection {
    pub(crate) fn glitch(&self) -> bool {
        self.glitch
    }

    /// After the position was fused, rejected or refused (`status`): feed the recovery
    /// evidence and, when it says the filter is wrong, reset position and horizontal velocity
    /// onto the fix with its covariance and an event. Returns true when it reset (the fix is
    /// used up). `z` the fix (NED, m), `innov` its innovation, `v_hat` the velocity at its time
    /// of validity.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn recover(
        &mut self,
        core: &mut FilterCore,
        status: &mut AidStatus,
        t_us: u64,
        g: &Gps,
        z: &Vector3<f64>,
        innov: &Vector3<f64>,
        v_hat: &Vector3<f64>,
    ) -> bool {
        let Some(v) = horizontal_velocity(g) else {
            return false;
        };
        let pos = Vector2::new(z.x, z.y);
        if status.fused {
            self.recovery.on_fused(t_us, pos, v);
            return false;
        }
        let limit = core.cfg().gps_consistency_max_m.max(1.0);
        let Some(verdict) =
            self.recovery
                .on_rejected(t_us, pos, v, Vector2::new(innov.x, innov.y), limit)
        else {
            return false;
        };
        // Position onto the fix (the GPS-bias estimate starts again with it), horizontal
        // velocity onto the fix's, both with the fix's covariance; heading widened to the
        // alignment prior, since a wrong position often comes with a wrong heading.
        let mut dx = ErrVec::zeros();
        dx.fixed_rows_mut::<3>(POS)
            .copy_from(&(innov + core.nominal().gps_bias_m));
        dx[VEL] = v.x - v_hat.x;
        dx[VEL + 1] = v.y - v_hat.y;
        core.apply_correction(&dx);
        position_prior_from_fix(core, g);
        let cfg = core.cfg();
        let vel_sd = g
            .vel_acc_mps
            .filter(|_| cfg.gps_use_reported_accuracy)
            .unwrap_or(0.0)
            .max(cfg.gps_vel_sd_min_mps);
        let yaw_var = cfg.yaw_init_sd_deg.to_radians().powi(2);
        core.reset_block(VEL, 2, vel_sd * vel_sd);
        if core.covariance()[(ATT + 2, ATT + 2)] < yaw_var {
            core.reset_block(ATT + 2, 1, yaw_var);
        }
        core.position_fused(t_us);
        status.fused = true;
        status.fused_count += 1;
        self.recovery.clear();
        self.since = None;
        self.glitch = false;
        core.event(
            t_us,
            Severity::Warning,
            format!(
                "GPS recovery: position rejected {:.1} s while GPS stayed self-consistent ({:.1} m over {:.1} s{}) and the innovations one-sided (mean {:.1} m): filter reset onto GPS",
                verdict.rejected_s,
                verdict.residual_m,
                verdict.span_s,
                if verdict.continuous { ", since the last fused fix" } else { "" },
                verdict.mean_innovation_m
            ),
        );
        true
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
