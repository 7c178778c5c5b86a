//! The wind field: a steady mean wind plus horizontal gusts, NED, m/s, as a smooth closed-form
//! function of time so that the attitude truth that leans into it stays differentiable.
//!
//! * Mean: `speed_mps` blowing FROM `from_deg` (meteorological convention, clockwise from north,
//!   as ArduPilot's `SIM_WIND_DIR`): w̄ = −U (cos θ, sin θ, 0).
//! * Gusts: each horizontal component is a zero-mean stationary process with the spectrum of a
//!   first-order Gauss–Markov process (the form of the Dryden longitudinal spectrum, MIL-F-8785C
//!   §3.7 / MIL-HDBK-1797, with correlation time τ = L_u/V): one-sided S(ω) = (2σ²τ/π)/(1 + ω²τ²),
//!   whose integral over ω ≥ 0 is σ². It is synthesised by the spectral-representation method
//!   (Shinozuka & Deodatis 1991, Appl. Mech. Rev. 44(4)): g(t) = Σ a_k cos(ω_k t + φ_k) with
//!   `GUST_COMPONENTS` frequencies log-spaced over [0.02/τ, 20/τ] (96 % of the power; each ω_k
//!   jittered inside its bin so the sum never repeats), a_k = √(2 S(ω_k) Δω_k) rescaled so that
//!   Σ a_k²/2 = σ² exactly, and uniform random phases φ_k drawn from the run's seed.
//!   A sum of sinusoids is infinitely differentiable, unlike a sampled Gauss–Markov sequence.
//! * No vertical wind (the estimators' wind states are horizontal too).

use std::f64::consts::TAU;

use nalgebra::Vector3;
use rand::Rng;

use crate::sensors::sensor_rng;

/// Correlation time of the gusts, s: the Dryden low-altitude scale L_u = h/(0.177 + 0.000823 h)^1.2
/// (h, L_u in ft; MIL-F-8785C) is ≈ 120 m at 20 m, and L_u/V with V ≈ 7–25 m/s gives 5–17 s;
/// the short end is taken (gusty air, the harder case for a wind estimator).
pub const DEFAULT_GUST_TAU_S: f64 = 5.0;

/// Sinusoids per horizontal axis in the gust synthesis.
pub const GUST_COMPONENTS: usize = 48;

/// Random stream of the gust phases (the sensors use 1–6).
const GUST_STREAM: u64 = 7;

/// What the user asks for: `--wind SPEED_MPS[,FROM_DEG[,GUST_MPS]]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindConfig {
    /// Mean horizontal wind speed, m/s.
    pub speed_mps: f64,
    /// Direction the wind blows from, degrees clockwise from true north.
    pub from_deg: f64,
    /// Standard deviation of each horizontal gust component (north, east), m/s.
    pub gust_sigma_mps: f64,
    /// Gust correlation time τ, s.
    pub gust_tau_s: f64,
}

impl Default for WindConfig {
    /// Calm air.
    fn default() -> Self {
        Self {
            speed_mps: 0.0,
            from_deg: 0.0,
            gust_sigma_mps: 0.0,
            gust_tau_s: DEFAULT_GUST_TAU_S,
        }
    }
}

impl WindConfig {
    /// Mean wind velocity, NED, m/s (the direction it blows towards).
    pub fn mean_ned_mps(&self) -> Vector3<f64> {
        let th = self.from_deg.to_radians();
        Vector3::new(-self.speed_mps * th.cos(), -self.speed_mps * th.sin(), 0.0)
    }

    pub fn is_valid(&self) -> bool {
        self.speed_mps.is_finite()
            && self.speed_mps >= 0.0
            && self.from_deg.is_finite()
            && self.gust_sigma_mps.is_finite()
            && self.gust_sigma_mps >= 0.0
            && self.gust_tau_s.is_finite()
            && self.gust_tau_s > 0.0
    }
}

/// One gust sinusoid: amplitude m/s, angular frequency rad/s, phase rad.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Component {
    amplitude: f64,
    omega: f64,
    phase: f64,
}

/// The wind of one run, evaluable at any time.
#[derive(Debug, Clone, PartialEq)]
pub struct WindField {
    config: WindConfig,
    mean_ned: Vector3<f64>,
    /// Gust sinusoids of the north and east components.
    gusts: [Vec<Component>; 2],
}

impl WindField {
    /// The field `config` describes, with gust phases drawn from `seed`.
    pub fn new(config: WindConfig, seed: u64) -> Self {
        let mut rng = sensor_rng(seed, GUST_STREAM);
        let gusts = if config.gust_sigma_mps > 0.0 {
            [
                Self::synthesise(&config, &mut rng),
                Self::synthesise(&config, &mut rng),
            ]
        } else {
            [Vec::new(), Vec::new()]
        };
        Self {
            mean_ned: config.mean_ned_mps(),
            config,
            gusts,
        }
    }

    fn synthesise<R: Rng + ?Sized>(c: &WindConfig, rng: &mut R) -> Vec<Component> {
        let tau = c.gust_tau_s;
        let (lo, hi) = ((0.02 / tau).ln(), (20.0 / tau).ln());
        let step = (hi - lo) / GUST_COMPONENTS as f64;
        let spectrum = |w: f64| {
            2.0 * c.gust_sigma_mps.powi(2) * tau / std::f64::consts::PI / (1.0 + (w * tau).powi(2))
        };
        let mut comps: Vec<Component> = (0..GUST_COMPONENTS)
            .map(|k| {
                let (w0, w1) = (
                    (lo + k as f64 * step).exp(),
                    (lo + (k + 1) as f64 * step).exp(),
                );
                let omega = w0 + rng.gen::<f64>() * (w1 - w0);
                Component {
                    amplitude: (2.0 * spectrum(omega) * (w1 - w0)).sqrt(),
                    omega,
                    phase: rng.gen::<f64>() * TAU,
                }
            })
            .collect();
        // Variance of Σ a cos(ωt + φ) over time is Σ a²/2: make it σ² exactly.
        let var: f64 = comps.iter().map(|k| k.amplitude.powi(2) / 2.0).sum();
        let gain = c.gust_sigma_mps / var.sqrt();
        for k in &mut comps {
            k.amplitude *= gain;
        }
        comps
    }

    pub fn config(&self) -> &WindConfig {
        &self.config
    }

    /// Wind velocity at `t_s`, NED, m/s.
    pub fn at(&self, t_s: f64) -> Vector3<f64> {
        let gust = |axis: &[Component]| -> f64 {
            axis.iter()
                .map(|k| k.amplitude * (k.omega * t_s + k.phase).cos())
                .sum()
        };
        self.mean_ned + Vector3::new(gust(&self.gusts[0]), gust(&self.gusts[1]), 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn from_north_blows_south() {
        let w = WindConfig {
            speed_mps: 5.0,
            ..WindConfig::default()
        };
        assert!((w.mean_ned_mps() - Vector3::new(-5.0, 0.0, 0.0)).norm() < 1e-12);
        let w = WindConfig {
            speed_mps: 4.0,
            from_deg: 90.0,
            ..WindConfig::default()
        };
        assert!((w.mean_ned_mps() - Vector3::new(0.0, -4.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn calm_air_has_no_gust_terms() {
        let f = WindField::new(WindConfig::default(), 3);
        assert_eq!(f.at(12.3), Vector3::zeros());
    }
}
