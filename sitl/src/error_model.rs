//! Per-axis sensor error models from the lecture notes ("Common error models"):
//! measured = true + deterministic errors + stochastic errors.
//!
//! Deterministic part ([`Deterministic`]), applied in this order to the true input x:
//! 1. dead zone d: x′ = 0 if |x| ≤ d, else x (the sensor does not respond to small inputs);
//! 2. scale factor k with ± asymmetry a and nonlinearity k₂:
//!    y = (1 + k⁺) x′ + k₂ x′² for x′ ≥ 0, y = (1 + k⁻) x′ + k₂ x′² for x′ < 0,
//!    with k⁺ = k + a/2, k⁻ = k − a/2;
//! 3. bias b: y += b.
//!
//! Stochastic part ([`Stochastic`]), added next, with sample interval Δt (s):
//! * white noise of density N (unit/√Hz): w_k ~ 𝒩(0, N²/Δt), so the Allan deviation is
//!   σ_A(τ) = N/√τ (IEEE Std 952-1997, angle/velocity random walk);
//! * random-walk drift of density K (unit/√s): r_k = r_{k−1} + K √Δt n_k, so Var r(t) = K² t;
//! * first-order Gauss–Markov drift with σ and time constant τ:
//!   m_k = e^{−Δt/τ} m_{k−1} + σ √(1 − e^{−2Δt/τ}) n_k (stationary variance σ², autocorrelation
//!   e^{−|Δ|/τ}), started from its stationary distribution.
//!
//! Output stage: saturation |y| ≤ s, then quantization to a step q: y = q · round(y / q).

use rand::Rng;
use rand_distr::StandardNormal;

/// The deterministic error parameters of one axis (all zero = ideal).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Deterministic {
    /// Bias b, output units.
    pub bias: f64,
    /// Scale-factor error k (fraction: 0.01 = 1 %).
    pub scale_factor: f64,
    /// ± asymmetry a (fraction): positive inputs see k + a/2, negative k − a/2.
    pub asymmetry: f64,
    /// Quadratic nonlinearity k₂, 1/(input unit).
    pub nonlinearity: f64,
    /// Dead-zone half-width d, input units (0 = none).
    pub dead_zone: f64,
    /// Quantization step q, output units (0 = none).
    pub quantization: f64,
    /// Saturation limit s: output clamped to [−s, s] (0 = none).
    pub saturation: f64,
}

/// The stochastic error parameters of one axis (all zero = noise-free).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Stochastic {
    /// White-noise density N, unit/√Hz.
    pub white_noise_density: f64,
    /// Random-walk drift density K, unit/√s.
    pub random_walk: f64,
    /// Gauss–Markov drift standard deviation σ, unit.
    pub gauss_markov_sigma: f64,
    /// Gauss–Markov correlation time τ, s (0 = no Gauss–Markov term).
    pub gauss_markov_tau_s: f64,
}

impl Deterministic {
    /// Steps 1–3: dead zone, scale factor with asymmetry, nonlinearity, bias.
    pub fn apply(&self, x: f64) -> f64 {
        let x = if x.abs() <= self.dead_zone { 0.0 } else { x };
        let k = if x >= 0.0 {
            self.scale_factor + self.asymmetry / 2.0
        } else {
            self.scale_factor - self.asymmetry / 2.0
        };
        (1.0 + k) * x + self.nonlinearity * x * x + self.bias
    }

    /// Output stage: saturation then quantization.
    pub fn output_stage(&self, y: f64) -> f64 {
        let y = if self.saturation > 0.0 {
            y.clamp(-self.saturation, self.saturation)
        } else {
            y
        };
        if self.quantization > 0.0 {
            (y / self.quantization).round() * self.quantization
        } else {
            y
        }
    }
}

/// One axis: parameters plus the drift states they drive.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ErrorModel {
    pub deterministic: Deterministic,
    pub stochastic: Stochastic,
    random_walk_state: f64,
    gauss_markov_state: Option<f64>,
}

fn normal<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    rng.sample(StandardNormal)
}

impl ErrorModel {
    pub fn new(deterministic: Deterministic, stochastic: Stochastic) -> Self {
        Self {
            deterministic,
            stochastic,
            ..Self::default()
        }
    }

    /// Only white noise of per-sample standard deviation `sigma` at sample interval `dt_s`
    /// (density N = σ √Δt).
    pub fn white(sigma: f64, dt_s: f64) -> Self {
        Self::new(
            Deterministic::default(),
            Stochastic {
                white_noise_density: sigma * dt_s.sqrt(),
                ..Stochastic::default()
            },
        )
    }

    /// Present drift (random walk + Gauss–Markov), output units.
    pub fn drift(&self) -> f64 {
        self.random_walk_state + self.gauss_markov_state.unwrap_or(0.0)
    }

    /// Advance the drift states by `dt_s` and return drift + a white-noise sample.
    pub fn stochastic_error<R: Rng + ?Sized>(&mut self, dt_s: f64, rng: &mut R) -> f64 {
        let s = self.stochastic;
        let dt = dt_s.max(1e-9);
        if s.random_walk > 0.0 {
            self.random_walk_state += s.random_walk * dt.sqrt() * normal(rng);
        }
        if s.gauss_markov_sigma > 0.0 && s.gauss_markov_tau_s > 0.0 {
            let m = match self.gauss_markov_state {
                None => s.gauss_markov_sigma * normal(rng),
                Some(m) => {
                    let phi = (-dt / s.gauss_markov_tau_s).exp();
                    phi * m + s.gauss_markov_sigma * (1.0 - phi * phi).sqrt() * normal(rng)
                }
            };
            self.gauss_markov_state = Some(m);
        }
        let white = if s.white_noise_density > 0.0 {
            s.white_noise_density / dt.sqrt() * normal(rng)
        } else {
            0.0
        };
        self.drift() + white
    }

    /// One measurement of the true value `x` taken `dt_s` after the previous one.
    pub fn measure<R: Rng + ?Sized>(&mut self, x: f64, dt_s: f64, rng: &mut R) -> f64 {
        let y = self.deterministic.apply(x) + self.stochastic_error(dt_s, rng);
        self.deterministic.output_stage(y)
    }
}

/// Three independent axes (x, y, z of a body-frame triad, or N, E, D).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Triad {
    pub axes: [ErrorModel; 3],
}

impl Triad {
    pub fn uniform(model: ErrorModel) -> Self {
        Self {
            axes: [model.clone(), model.clone(), model],
        }
    }

    /// Same stochastic model on each axis, one bias per axis.
    pub fn with_biases(model: ErrorModel, biases: [f64; 3]) -> Self {
        let mut t = Self::uniform(model);
        for (a, b) in t.axes.iter_mut().zip(biases) {
            a.deterministic.bias = b;
        }
        t
    }

    pub fn measure<R: Rng + ?Sized>(
        &mut self,
        x: &nalgebra::Vector3<f64>,
        dt_s: f64,
        rng: &mut R,
    ) -> nalgebra::Vector3<f64> {
        nalgebra::Vector3::new(
            self.axes[0].measure(x.x, dt_s, rng),
            self.axes[1].measure(x.y, dt_s, rng),
            self.axes[2].measure(x.z, dt_s, rng),
        )
    }
}
