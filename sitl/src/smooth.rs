//! Smooth progress profiles: the one building block of every trajectory.
//!
//! A [`Ramp`] takes a progress variable P(t) from 0 to 1 with a trapezoid-like rate whose edges
//! are the septic smoothstep s(x) = 35x⁴ − 84x⁵ + 70x⁶ − 20x⁷ (s(0)=0, s(1)=1, and s′, s″, s‴
//! vanish at both ends). P is therefore C⁴, its rate C³, its second derivative C²: displacements,
//! turns and speed changes built on it have continuous acceleration and jerk, so attitudes derived
//! from the acceleration have continuous body rates. P, Ṗ and P̈ are all closed-form polynomials,
//! so velocity and acceleration truth are exact, never finite differences.

/// Septic smoothstep s(x) on [0, 1].
fn smoothstep(x: f64) -> f64 {
    x.powi(4) * (35.0 + x * (-84.0 + x * (70.0 - 20.0 * x)))
}

/// s′(x) = 140 x³ (1 − x)³.
fn smoothstep_rate(x: f64) -> f64 {
    140.0 * (x * (1.0 - x)).powi(3)
}

/// ∫₀ˣ s = 7x⁵ − 14x⁶ + 10x⁷ − 2.5x⁸ (so ∫₀¹ s = ½).
fn smoothstep_integral(x: f64) -> f64 {
    x.powi(5) * (7.0 + x * (-14.0 + x * (10.0 - 2.5 * x)))
}

/// Progress P(t): 0 before `start_s`, 1 after `start_s + duration_s`. Its rate rises along the
/// smoothstep for `edge_s` seconds, stays constant, and falls symmetrically.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ramp {
    pub start_s: f64,
    pub duration_s: f64,
    pub edge_s: f64,
}

/// P, dP/dt (1/s), d²P/dt² (1/s²) at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Progress {
    pub p: f64,
    pub rate: f64,
    pub accel: f64,
}

impl Ramp {
    /// A ramp of total `duration_s` with `edge_s` rise and fall (clamped to half the duration;
    /// a non-positive edge is raised to a tenth of the duration so the profile stays smooth).
    pub fn new(start_s: f64, duration_s: f64, edge_s: f64) -> Self {
        let duration_s = duration_s.max(1e-3);
        let edge_s = if edge_s > 0.0 {
            edge_s.min(duration_s / 2.0)
        } else {
            duration_s / 10.0
        };
        Self {
            start_s,
            duration_s,
            edge_s,
        }
    }

    /// The ramp that covers `amount` (any unit) at a cruise rate of `cruise_rate` (unit/s):
    /// the area under the rate is c (T − T_e) = 1, so T = amount / cruise + T_e.
    pub fn covering(start_s: f64, amount: f64, cruise_rate: f64, edge_s: f64) -> Self {
        let cruise = cruise_rate.abs().max(1e-9);
        Self::new(start_s, amount.abs() / cruise + edge_s, edge_s)
    }

    pub fn end_s(&self) -> f64 {
        self.start_s + self.duration_s
    }

    /// Plateau rate c = 1 / (T − T_e), 1/s.
    pub fn cruise_rate(&self) -> f64 {
        1.0 / (self.duration_s - self.edge_s)
    }

    pub fn at(&self, t_s: f64) -> Progress {
        let tau = t_s - self.start_s;
        let (t_total, te, c) = (self.duration_s, self.edge_s, self.cruise_rate());
        if tau <= 0.0 {
            Progress::default()
        } else if tau >= t_total {
            Progress {
                p: 1.0,
                ..Progress::default()
            }
        } else if tau < te {
            let x = tau / te;
            Progress {
                p: c * te * smoothstep_integral(x),
                rate: c * smoothstep(x),
                accel: c * smoothstep_rate(x) / te,
            }
        } else if tau <= t_total - te {
            Progress {
                p: c * (te / 2.0 + (tau - te)),
                rate: c,
                accel: 0.0,
            }
        } else {
            let x = (t_total - tau) / te;
            Progress {
                p: 1.0 - c * te * smoothstep_integral(x),
                rate: c * smoothstep(x),
                accel: -c * smoothstep_rate(x) / te,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn progress_is_continuous_and_its_derivatives_agree() {
        let r = Ramp::new(2.0, 10.0, 3.0);
        let h = 1e-5;
        let mut t = 1.5;
        while t < 12.5 {
            let a = r.at(t);
            let (lo, hi) = (r.at(t - h), r.at(t + h));
            assert!(
                ((hi.p - lo.p) / (2.0 * h) - a.rate).abs() < 1e-6,
                "rate at {t}"
            );
            assert!(
                ((hi.rate - lo.rate) / (2.0 * h) - a.accel).abs() < 1e-5,
                "accel at {t}"
            );
            t += 0.0137;
        }
        assert_eq!(r.at(12.0).p, 1.0);
        assert!((r.at(11.999_999).p - 1.0).abs() < 1e-9);
    }
}
