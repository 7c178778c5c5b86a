//! GPS position and velocity aiding, treating GPS as spoofable.
//!
//! A fix reported at `time_usec` is valid the GPS latency earlier (`gps_delay_ms`, refined
//! online by gps_latency.rs when `gps_delay_auto`); it is compared with the
//! state history at that time of validity. Position (NED about the origin, m):
//!   z = p + b_gps + n:  ν = z_ned − p̂_ned(t_v) − b̂_gps,  H = [I₃ on δp, I₃ on δb_gps],
//!   R = diag(σ_h², σ_h², σ_v²) for the white part n; b_gps is the Gauss–Markov error state.
//! Velocity: GPS_RAW_INT gives ground speed s and course χ only, so
//!   z = (s cos χ, s sin χ) (NED north/east, m/s),  H = [I₂ on δv_N,E]  (3-D when NED is sent).
//! A fix that fails its χ² gate is rejected and the inertial solution holds; the filter never
//! jumps onto GPS by itself (unless `gps_reset_after_s` asks for EKF3-like behaviour), so a
//! glitch or a spoofer cannot drag it. With `kind = reset` the notes' Fig. 6.20 scheme runs
//! instead: the free inertial position is reset to each fix.

use crate::estimate::{AidKind, GeoOrigin};
use crate::filter::config::FilterKind;
use crate::filter::estimator::Estimator;
use crate::filter::events::Severity;
use crate::filter::state::{ErrVec, Hmat, ATT, BARO, GPSB, POS, VEL};
use crate::sample::{Gps, GpsVelocity};
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};

/// A fix's horizontal velocity (NED north, east; m/s), when it has one.
fn gps_velocity_ne(g: &Gps) -> Option<Vector2<f64>> {
    match g.velocity {
        GpsVelocity::SpeedCourse {
            speed_mps,
            course_rad,
        } => Some(Vector2::new(
            speed_mps * course_rad.cos(),
            speed_mps * course_rad.sin(),
        )),
        GpsVelocity::Ned(v) => Some(Vector2::new(v.x, v.y)),
        GpsVelocity::None => None,
    }
}

impl Estimator {
    pub(crate) fn on_gps(&mut self, t_us: u64, g: &Gps) {
        if g.fix_type < self.cfg.gps_min_fix
            || !(g.lat_rad.is_finite() && g.lon_rad.is_finite() && g.alt_msl_m.is_finite())
        {
            return;
        }
        if t_us == self.last_gps_fix_us {
            return; // a repeated fix
        }
        self.last_gps_fix_us = t_us;
        self.last_gps = Some((t_us, *g));
        if !self.aligned {
            self.motion_align_fix(t_us, g);
            return;
        }
        let Some(origin) = self.origin else {
            self.set_origin_from(t_us, g);
            return;
        };
        if self.cfg.gps_delay_auto {
            self.learn_gps_latency(t_us, g);
        }
        let t_valid = t_us.saturating_sub((self.gps_delay_ms * 1e3) as u64);
        let Some(nav) = self.state_for_update(t_valid) else {
            return;
        };
        let z = origin.ned_of(g.lat_rad, g.lon_rad, g.alt_msl_m);
        let p_hat = origin.ned_of(nav.lat_rad, nav.lon_rad, nav.h_m);
        // White part of the receiver's error: what its reported accuracy leaves beyond the
        // wandering bias state (floored), plus the motion over the delay's uncertainty (m).
        let dt_sd = self.cfg.delay_sd_ms * 1e-3;
        let v = nav.v_ned * dt_sd;
        let (var_h, var_v) = self.gps_white_var(g);
        let sd_h = (var_h + v.x * v.x + v.y * v.y).sqrt();
        let sd_v = (var_v + v.z * v.z).sqrt();
        match self.kind() {
            FilterKind::Ins => {}
            FilterKind::Reset => self.reset_position(t_us, &(z - p_hat), sd_h, sd_v),
            FilterKind::Eskf => {
                // Position first: after an outage the velocity update would shrink the position
                // covariance through the position–velocity correlation and gate out the fix that
                // should end the dead reckoning.
                let innov = z - p_hat - self.nominal.gps_bias_m;
                let inconsistent = self.gps_inconsistency(t_us, &z, g);
                self.fuse_gps_position(t_us, &z, &innov, sd_h, sd_v, inconsistent);
                if self.gps_recovery_hook(t_us, g, &z, &innov, &nav.v_ned) {
                    return;
                }
                let v_now = self.state_at(t_valid).map_or(nav.v_ned, |n| n.v_ned);
                self.fuse_gps_velocity(t_us, g, &v_now);
            }
        }
    }

    /// Hook (guard/gps_recovery.rs): feed the recovery evidence; when it says the filter is
    /// wrong, reset position and velocity onto the fix (returns true: the fix is used up).
    fn gps_recovery_hook(
        &mut self,
        t_us: u64,
        g: &Gps,
        z: &Vector3<f64>,
        innov: &Vector3<f64>,
        v_hat: &Vector3<f64>,
    ) -> bool {
        let Some(v) = gps_velocity_ne(g) else {
            return false;
        };
        let pos = Vector2::new(z.x, z.y);
        if self.status(AidKind::GpsPos).fused {
            self.gps_recovery.on_fused(t_us, pos, v);
            return false;
        }
        let limit = self.cfg.gps_consistency_max_m.max(1.0);
        let Some(verdict) =
            self.gps_recovery
                .on_rejected(t_us, pos, v, Vector2::new(innov.x, innov.y), limit)
        else {
            return false;
        };
        // Position onto the fix (the GPS-bias estimate starts again with it), horizontal
        // velocity onto the fix's, both with the fix's covariance; heading widened to the
        // alignment prior, since a wrong position often came from a wrong heading.
        let mut dx = ErrVec::zeros();
        dx.fixed_rows_mut::<3>(POS)
            .copy_from(&(innov + self.nominal.gps_bias_m));
        dx[VEL] = v.x - v_hat.x;
        dx[VEL + 1] = v.y - v_hat.y;
        self.apply_correction(&dx);
        self.position_prior_from_fix(g);
        let vel_sd = g
            .vel_acc_mps
            .filter(|_| self.cfg.gps_use_reported_accuracy)
            .unwrap_or(0.0)
            .max(self.cfg.gps_vel_sd_min_mps);
        self.reset_block(VEL, 2, vel_sd * vel_sd);
        let yaw_var = self.cfg.yaw_init_sd_deg.to_radians().powi(2);
        if self.p[(ATT + 2, ATT + 2)] < yaw_var {
            self.reset_block(ATT + 2, 1, yaw_var);
        }
        self.gps_recovery.clear();
        self.gps_consistency.clear();
        self.gps_inconsistent = false;
        self.gps_pos_rejected_since = None;
        self.health.gps_glitch = false;
        self.last_pos_fused_us = t_us;
        self.event(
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

    fn set_origin_from(&mut self, t_us: u64, g: &Gps) {
        if !self.gps_good_for_origin(g) {
            return;
        }
        self.origin = Some(GeoOrigin {
            lat_rad: g.lat_rad,
            lon_rad: g.lon_rad,
            alt_msl_m: g.alt_msl_m,
        });
        self.health.has_origin = true;
        self.nominal.nav.lat_rad = g.lat_rad;
        self.nominal.nav.lon_rad = g.lon_rad;
        self.nominal.nav.h_m = g.alt_msl_m;
        self.position_prior_from_fix(g);
        self.history.clear();
        self.event(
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

    /// Variances (horizontal, vertical; m²) of the white part of a fix's position error: what
    /// the receiver's reported accuracy leaves beyond the wandering bias state, floored.
    fn gps_white_var(&self, g: &Gps) -> (f64, f64) {
        let reported = |acc: Option<f64>| acc.filter(|_| self.cfg.gps_use_reported_accuracy);
        let white = |acc: Option<f64>, bias_sd: f64, floor: f64| {
            (reported(acc).unwrap_or(0.0).powi(2) - bias_sd * bias_sd).max(floor * floor)
        };
        (
            white(g.h_acc_m, self.cfg.gps_bias_sd_m, self.cfg.gps_pos_sd_min_m),
            white(
                g.v_acc_m,
                self.cfg.gps_bias_vert_sd_m,
                self.cfg.gps_alt_sd_min_m,
            ),
        )
    }

    /// Covariance of position, GPS bias and baro bias once the position has been set to the
    /// fix `g` (and the baro bias to the last baro height minus the fix's height).
    /// With z = p + b + n, p̂ = z and b̂ = 0 (NED, m): δp = −(b + n), δb = b, so
    /// Var δp = σ_n² + σ_b² and Cov(δp, δb) = −σ_b²: the first fix carries no information
    /// beyond the bias prior (setting them independent would count that fix twice). The baro
    /// bias b̂_baro = h_baro − h_gps has δb_baro = δp_D − n_baro, correlated with δp_D.
    pub(crate) fn position_prior_from_fix(&mut self, g: &Gps) {
        let (white_h, white_v) = self.gps_white_var(g);
        let bias_var = [
            self.cfg.gps_bias_sd_m.powi(2),
            self.cfg.gps_bias_sd_m.powi(2),
            self.cfg.gps_bias_vert_sd_m.powi(2),
        ];
        let white = [white_h, white_h, white_v];
        self.nominal.gps_bias_m = Vector3::zeros();
        for i in 0..3 {
            self.reset_block(POS + i, 1, white[i] + bias_var[i]);
            self.reset_block(GPSB + i, 1, bias_var[i]);
            self.p[(POS + i, GPSB + i)] = -bias_var[i];
            self.p[(GPSB + i, POS + i)] = -bias_var[i];
        }
        if let Some((_, h_baro)) = self.last_baro {
            self.nominal.baro_bias_m = h_baro - g.alt_msl_m;
            let var_d = white[2] + bias_var[2];
            self.reset_block(BARO, 1, var_d + self.cfg.baro_sd_m.powi(2));
            for (j, c) in [(POS + 2, var_d), (GPSB + 2, -bias_var[2])] {
                self.p[(BARO, j)] = c;
                self.p[(j, BARO)] = c;
            }
        }
    }

    fn fuse_gps_velocity(&mut self, t_us: u64, g: &Gps, v_hat: &Vector3<f64>) {
        // Receiver accuracy (floored), plus the velocity change over the delay's uncertainty:
        // |a| ≈ |f − g| with f the specific force rotated to NED (m/s).
        let accel_n = self.nominal.nav.q_nb * self.body_accel()
            + crate::ins::mechanization::gravity(&self.nominal.nav, &self.mech);
        let timing = accel_n.norm() * self.cfg.delay_sd_ms * 1e-3;
        let sd = (g
            .vel_acc_mps
            .filter(|_| self.cfg.gps_use_reported_accuracy)
            .unwrap_or(0.0)
            .max(self.cfg.gps_vel_sd_min_mps)
            .powi(2)
            + timing * timing)
            .sqrt();
        match g.velocity {
            GpsVelocity::SpeedCourse {
                speed_mps,
                course_rad,
            } => {
                if !(speed_mps.is_finite() && course_rad.is_finite()) {
                    return;
                }
                let z = Vector2::new(speed_mps * course_rad.cos(), speed_mps * course_rad.sin());
                let mut h = Hmat::<2>::zeros();
                h[(0, VEL)] = 1.0;
                h[(1, VEL + 1)] = 1.0;
                let innov = z - Vector2::new(v_hat.x, v_hat.y);
                let r = Matrix2::identity() * sd * sd;
                let gate = self.gates.gps_vel2;
                self.fuse(AidKind::GpsVel, t_us, &z, &innov, &h, &r, gate);
            }
            GpsVelocity::Ned(v) => {
                if !v.iter().all(|x| x.is_finite()) {
                    return;
                }
                let mut h = Hmat::<3>::zeros();
                h.fixed_view_mut::<3, 3>(0, VEL)
                    .copy_from(&Matrix3::identity());
                let r = Matrix3::from_diagonal(&Vector3::new(sd * sd, sd * sd, (1.5 * sd).powi(2)));
                let gate = self.gates.gps_vel3;
                self.fuse(AidKind::GpsVel, t_us, &v, &(v - v_hat), &h, &r, gate);
            }
            GpsVelocity::None => {}
        }
    }

    /// The position–velocity discrepancy (m) when it exceeds the configured limit.
    fn gps_inconsistency(&mut self, t_us: u64, z: &Vector3<f64>, g: &Gps) -> Option<f64> {
        let v = gps_velocity_ne(g)?;
        if self.cfg.gps_consistency_max_m <= 0.0 || !v.iter().all(|x| x.is_finite()) {
            return None;
        }
        let d = self.gps_consistency.push(t_us, Vector2::new(z.x, z.y), v)?;
        // Hysteresis: once tripped, the refusal holds until the discrepancy falls to a third of
        // the limit, so a ramp that keeps going just under the limit stays refused.
        let limit = if self.gps_inconsistent {
            self.cfg.gps_consistency_max_m / 3.0
        } else {
            self.cfg.gps_consistency_max_m
        };
        self.gps_inconsistent = d > limit;
        self.gps_inconsistent.then_some(d)
    }

    fn fuse_gps_position(
        &mut self,
        t_us: u64,
        z: &Vector3<f64>,
        innov: &Vector3<f64>,
        sd_h: f64,
        sd_v: f64,
        inconsistent: Option<f64>,
    ) {
        if let Some(d) = inconsistent {
            // Refused before the filter sees it: the receiver contradicts itself.
            let st = &mut self.aid[AidKind::GpsPos.index()];
            st.t_us = t_us;
            st.observation = [z.x, z.y, z.z];
            st.innovation = [innov.x, innov.y, innov.z];
            st.fused = false;
            st.rejected_count += 1;
            self.gps_pos_rejected_since.get_or_insert(t_us);
            if !self.health.gps_glitch {
                self.health.gps_glitch = true;
                let w = self.cfg.gps_consistency_window_s;
                self.event(
                    t_us,
                    Severity::Warning,
                    format!("GPS position moved {d:.1} m more than its velocity over {w:.0} s: spoofing suspected, GPS position refused"),
                );
            }
            return;
        }
        // z = p + b_gps + white: H = [I on δp, I on δb_gps].
        let mut h = Hmat::<3>::zeros();
        h.fixed_view_mut::<3, 3>(0, POS)
            .copy_from(&Matrix3::identity());
        h.fixed_view_mut::<3, 3>(0, GPSB)
            .copy_from(&Matrix3::identity());
        let r = Matrix3::from_diagonal(&Vector3::new(sd_h * sd_h, sd_h * sd_h, sd_v * sd_v));
        let gate = self.gates.gps_pos;
        let res = self.fuse(AidKind::GpsPos, t_us, z, innov, &h, &r, gate);
        if res.fused() {
            self.last_pos_fused_us = t_us;
            if let Some(since) = self.gps_pos_rejected_since.take() {
                if self.health.gps_glitch {
                    self.event(
                        t_us,
                        Severity::Notice,
                        format!(
                            "GPS position accepted again after {:.1} s of rejection",
                            (t_us.saturating_sub(since)) as f64 * 1e-6
                        ),
                    );
                }
            }
            self.health.gps_glitch = false;
            return;
        }
        let since = *self.gps_pos_rejected_since.get_or_insert(t_us);
        let rejected_s = t_us.saturating_sub(since) as f64 * 1e-6;
        if rejected_s > self.cfg.gps_glitch_timeout_s && !self.health.gps_glitch {
            self.health.gps_glitch = true;
            self.event(
                t_us,
                Severity::Warning,
                format!(
                    "GPS position rejected for {rejected_s:.1} s (innovation {:.1} m, test ratio {:.0}): glitch or spoofing suspected, holding inertial solution",
                    innov.norm(),
                    res.test_ratio
                ),
            );
        }
        let reset_after = self.cfg.gps_reset_after_s;
        if reset_after > 0.0 && rejected_s > reset_after && self.status(AidKind::GpsVel).fused {
            self.event(
                t_us,
                Severity::Warning,
                format!(
                    "GPS position reset after {rejected_s:.1} s of rejection (gps_reset_after_s)"
                ),
            );
            self.reset_position(t_us, innov, sd_h, sd_v);
            self.gps_pos_rejected_since = None;
            self.health.gps_glitch = false;
        }
    }

    /// Move the position by `shift` (NED, m) and reset its covariance to the fix's (Fig. 6.20).
    pub(crate) fn reset_position(&mut self, t_us: u64, shift: &Vector3<f64>, sd_h: f64, sd_v: f64) {
        let mut dx = ErrVec::zeros();
        dx.fixed_rows_mut::<3>(POS).copy_from(shift);
        self.apply_correction(&dx);
        self.reset_block(POS, 2, sd_h * sd_h);
        self.reset_block(POS + 2, 1, sd_v * sd_v);
        self.last_pos_fused_us = t_us;
        let st = &mut self.aid[AidKind::GpsPos.index()];
        st.t_us = t_us;
        st.innovation = [shift.x, shift.y, shift.z];
        st.fused = true;
        st.fused_count += 1;
    }
}
