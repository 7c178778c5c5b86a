//! GPS position and velocity aiding, treating GPS as spoofable.
//!
//! A fix reported at `time_usec` is valid the GPS latency earlier (`[delays] gps_ms`, refined
//! online by latency.rs when `gps_delay_auto`); it is compared with the state history at that
//! time of validity. Each fix goes through, in order:
//! - `origin`: the first good fix after alignment (when alignment had none) sets the origin;
//! - `latency`: the latency learner sees the fix and may change the delay in use;
//! - `consistency`: the spoofing check (position change against integrated velocity);
//! - `fusion`: the position model (with the wandering-bias state) and the velocity model;
//! - `control`: rejection timing, the glitch flag, the optional reset onto GPS;
//! - `noise`: the velocity noise scale learnt from the velocity innovations;
//! - `wander`: the horizontal wander (bias state) variance scale learnt from the receiver's
//!   position-minus-Doppler residual of the fused fixes.
//!
//! A fix that fails its χ² gate is rejected and the inertial solution holds; the filter never
//! jumps onto GPS by itself (unless `gps_reset_after_s` asks for EKF3-like behaviour), so a
//! glitch or a spoofer cannot drag it. With `kind = reset` the notes' Fig. 6.20 scheme runs
//! instead: the free inertial position is reset to each fix.

pub mod consistency;
pub mod control;
pub mod fusion;
pub mod latency;
pub mod noise;
pub mod origin;
pub mod wander;

use super::source::{AidingSource, SampleKind};
use crate::estimate::{AidKind, AidStatus, Health};
use crate::filter::config::{FilterConfig, FilterKind};
use crate::filter::core::FilterCore;
use crate::kalman::chi2;
use crate::sample::{Gps, SampleData};
use fusion::GpsGates;
use nalgebra::{Vector2, Vector3};

#[derive(Debug, Clone)]
pub(crate) struct GpsSource {
    pos: AidStatus,
    vel: AidStatus,
    gates: GpsGates,
    /// Stamp of the last fix taken, µs (a repeated fix is dropped).
    last_fix_us: u64,
    delay: latency::GpsDelay,
    spoof: consistency::SpoofCheck,
    control: control::Rejection,
    vel_noise: noise::VelNoiseScale,
    wander: wander::WanderScale,
}

impl GpsSource {
    pub(crate) fn new(cfg: &FilterConfig) -> Self {
        Self {
            pos: AidStatus::default(),
            vel: AidStatus::default(),
            gates: GpsGates {
                pos: chi2::quantile(cfg.gps_gate_prob, 3.0),
                vel2: chi2::quantile(cfg.gps_gate_prob, 2.0),
                vel3: chi2::quantile(cfg.gps_gate_prob, 3.0),
            },
            last_fix_us: 0,
            delay: latency::GpsDelay::new(cfg.delays.gps_ms),
            spoof: consistency::SpoofCheck::new(cfg.gps_consistency_window_s),
            control: control::Rejection::default(),
            vel_noise: noise::VelNoiseScale::new(
                cfg.gps_vel_noise_min_scale,
                cfg.gps_vel_noise_max_scale,
            ),
            wander: wander::WanderScale::new(
                cfg.gps_bias_sd_m,
                cfg.gps_pos_sd_min_m,
                cfg.gps_bias_tau_s,
                cfg.gps_bias_noise_min_scale,
                cfg.gps_bias_noise_max_scale,
            ),
        }
    }

    // Not inlined into `on_sample` (see `AidingSource::on_sample`).
    #[inline(never)]
    fn on_fix(&mut self, core: &mut FilterCore, t_us: u64, g: &Gps) {
        if g.fix_type < core.cfg().gps_min_fix
            || !(g.lat_rad.is_finite() && g.lon_rad.is_finite() && g.alt_msl_m.is_finite())
        {
            return;
        }
        if t_us == self.last_fix_us {
            return; // a repeated fix
        }
        self.last_fix_us = t_us;
        core.latest.gps = Some((t_us, *g));
        if !core.is_aligned() {
            return;
        }
        // An origin from vision alone (made up where the vehicle was, no GPS yet) is re-anchored
        // at the first good fix, so that GPS is never blocked by it.
        let Some(origin) = core.origin().filter(|_| core.health().has_origin) else {
            origin::set_origin_from(core, t_us, g);
            return;
        };
        if core.cfg().gps_delay_auto {
            self.delay.learn(core, t_us, g);
        }
        let t_valid = self.delay.time_of_validity(t_us);
        let Some(nav) = core.state_for_update(t_valid) else {
            return;
        };
        let z = origin.ned_of(g.lat_rad, g.lon_rad, g.alt_msl_m);
        let p_hat = origin.ned_of(nav.lat_rad, nav.lon_rad, nav.h_m);
        let (sd_h, sd_v) = fusion::position_sd(core.cfg(), g, &nav.v_ned);
        match core.kind() {
            FilterKind::Ins => {}
            FilterKind::Reset => {
                fusion::reset_position(core, &mut self.pos, t_us, &(z - p_hat), sd_h, sd_v)
            }
            FilterKind::Eskf => {
                // Position first: after an outage the velocity update would shrink the position
                // covariance through the position–velocity correlation and gate out the fix that
                // should end the dead reckoning.
                let innov = z - p_hat - core.nominal().gps_bias_m;
                let cfg = core.cfg();
                match self.spoof.check(cfg, t_us, &z, g) {
                    Some(d) => self
                        .control
                        .refuse(core, &mut self.pos, t_us, &z, &innov, d),
                    None => {
                        let res = fusion::fuse_position(
                            core,
                            &mut self.pos,
                            self.gates.pos,
                            t_us,
                            &z,
                            &innov,
                            (sd_h, sd_v),
                        );
                        let vel_fused = self.vel.fused;
                        self.control.after_update(
                            core,
                            &mut self.pos,
                            vel_fused,
                            t_us,
                            &innov,
                            &res,
                            (sd_h, sd_v),
                        );
                    }
                }
                // Hook (guard/gps_recovery.rs): reset onto GPS when the filter is the one wrong.
                if self
                    .control
                    .recover(core, &mut self.pos, t_us, g, &z, &innov, &nav.v_ned)
                {
                    self.spoof.clear();
                    self.wander.interrupt();
                    return;
                }
                self.learn_wander(core, t_us, &z, g);
                let v_now = core.state_at(t_valid).map_or(nav.v_ned, |n| n.v_ned);
                let k = self.vel_noise.scale();
                fusion::fuse_velocity(core, &mut self.vel, &self.gates, t_us, g, &v_now, k);
                if self.vel.fused && self.vel.t_us == t_us {
                    self.vel_noise.learn(self.vel.nis, self.vel.dof);
                }
            }
        }
    }
}

impl GpsSource {
    /// Feed the wander learner with a fix fused at `t_us` (NED position `z`, m), or restart
    /// its window after one that was not; the core's wander model follows the scale.
    fn learn_wander(&mut self, core: &mut FilterCore, t_us: u64, z: &Vector3<f64>, g: &Gps) {
        match fusion::horizontal_velocity(g) {
            Some(v) if self.pos.fused && self.pos.t_us == t_us => {
                self.wander.learn(t_us, Vector2::new(z.x, z.y), v)
            }
            _ => self.wander.interrupt(),
        }
        core.set_gps_bias_scale(self.wander.scale());
    }
}

impl AidingSource for GpsSource {
    fn on_sample(&mut self, core: &mut FilterCore, t_us: u64, data: &SampleData) -> bool {
        let SampleData::Gps(g) = data else {
            return false;
        };
        self.on_fix(core, t_us, g);
        true
    }

    fn takes(&self) -> Option<SampleKind> {
        Some(SampleKind::Gps)
    }

    fn status(&self, aid: &mut [AidStatus; 11]) {
        aid[AidKind::GpsPos.index()] = self.pos;
        aid[AidKind::GpsVel.index()] = self.vel;
    }

    fn health(&self, h: &mut Health) {
        h.gps_glitch = self.control.glitch();
    }

    fn on_unaligned(&mut self) {
        self.control = control::Rejection::default();
        self.spoof.clear();
        self.wander.interrupt();
        self.last_fix_us = 0;
    }
}
