//! Vehicle paths as closed-form velocity and acceleration in NED (m/s, m/s²) plus the yaw/heading
//! profile. Position is never differentiated numerically: it is the integral of this velocity,
//! done by [`crate::truth::TruthModel`] on the WGS-84 ellipsoid.
//!
//! Everything is a sum of [`Ramp`]-driven pieces, so velocity is C³ and acceleration C².

use nalgebra::Vector3;

use crate::smooth::Ramp;

/// A straight displacement `delta_ned_m` (m, NED) spread over a ramp: v = Δ Ṗ, a = Δ P̈.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Move {
    pub ramp: Ramp,
    pub delta_ned_m: Vector3<f64>,
}

/// A scalar change (yaw rad, speed m/s, heading rad, angle of attack rad) over a ramp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScalarMove {
    pub ramp: Ramp,
    pub delta: f64,
}

/// Sum of scalar moves on top of an initial value: (value, rate).
fn scalar_profile(initial: f64, moves: &[ScalarMove], t_s: f64) -> (f64, f64) {
    moves.iter().fold((initial, 0.0), |(v, r), m| {
        let p = m.ramp.at(t_s);
        (v + m.delta * p.p, r + m.delta * p.rate)
    })
}

/// A closed-form plane curve c(θ) (m, NED) swept by θ = θ₀ + Θ P(t).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Curve {
    /// Circle of `radius_m` entered on course `course0_rad`; `turn_sign` +1 turns right
    /// (clockwise seen from above), −1 left. c′(θ) = R (cos χ, sin χ, 0), χ = χ₀ + sθ.
    Circle {
        radius_m: f64,
        course0_rad: f64,
        turn_sign: f64,
    },
    /// Lemniscate of Gerono with a vertical weave:
    /// c(θ) = (A sin θ, B sin θ cos θ, −H sin θ).
    Lemniscate {
        north_m: f64,
        east_m: f64,
        up_m: f64,
    },
}

impl Curve {
    /// (c′(θ), c″(θ)), m/rad and m/rad².
    fn derivatives(&self, theta: f64) -> (Vector3<f64>, Vector3<f64>) {
        match *self {
            Curve::Circle {
                radius_m,
                course0_rad,
                turn_sign,
            } => {
                let chi = course0_rad + turn_sign * theta;
                let d1 = Vector3::new(chi.cos(), chi.sin(), 0.0) * radius_m;
                let d2 = Vector3::new(-chi.sin(), chi.cos(), 0.0) * (radius_m * turn_sign);
                (d1, d2)
            }
            Curve::Lemniscate {
                north_m,
                east_m,
                up_m,
            } => {
                let d1 = Vector3::new(
                    north_m * theta.cos(),
                    east_m * (2.0 * theta).cos(),
                    -up_m * theta.cos(),
                );
                let d2 = Vector3::new(
                    -north_m * theta.sin(),
                    -2.0 * east_m * (2.0 * theta).sin(),
                    up_m * theta.sin(),
                );
                (d1, d2)
            }
        }
    }
}

/// A curve traversed from θ = 0 through `sweep_rad`: v = c′ θ̇, a = c″ θ̇² + c′ θ̈.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurveMove {
    pub ramp: Ramp,
    pub curve: Curve,
    pub sweep_rad: f64,
}

/// A multirotor: translation and yaw are independent; attitude follows the acceleration.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CopterPath {
    pub moves: Vec<Move>,
    pub curves: Vec<CurveMove>,
    pub yaw0_rad: f64,
    pub yaw_moves: Vec<ScalarMove>,
}

/// A fixed-wing aircraft: horizontal speed along a heading, a separate vertical channel,
/// and the angle of attack (nose above the flight path).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PlanePath {
    pub heading0_rad: f64,
    pub speed_moves: Vec<ScalarMove>,
    pub heading_moves: Vec<ScalarMove>,
    pub vertical_moves: Vec<Move>,
    pub aoa_moves: Vec<ScalarMove>,
}

/// One instant of a path's kinematics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kinematics {
    /// Velocity over the earth, NED, m/s.
    pub vel_ned: Vector3<f64>,
    /// d(vel_ned)/dt, NED, m/s².
    pub accel_ned: Vector3<f64>,
    /// Copter: yaw of the nose; plane: heading (course) of the horizontal velocity, rad.
    pub heading_rad: f64,
    /// Angle of attack, rad (0 for copters).
    pub aoa_rad: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Path {
    Copter(CopterPath),
    Plane(PlanePath),
}

impl Path {
    pub fn kinematics(&self, t_s: f64) -> Kinematics {
        match self {
            Path::Copter(c) => c.kinematics(t_s),
            Path::Plane(p) => p.kinematics(t_s),
        }
    }

    /// Time after which nothing moves any more, s.
    pub fn end_s(&self) -> f64 {
        let ends = |r: &[Ramp]| r.iter().map(Ramp::end_s).fold(0.0, f64::max);
        match self {
            Path::Copter(c) => {
                let mut r: Vec<Ramp> = c.moves.iter().map(|m| m.ramp).collect();
                r.extend(c.curves.iter().map(|m| m.ramp));
                r.extend(c.yaw_moves.iter().map(|m| m.ramp));
                ends(&r)
            }
            Path::Plane(p) => {
                let mut r: Vec<Ramp> = p.speed_moves.iter().map(|m| m.ramp).collect();
                r.extend(p.heading_moves.iter().map(|m| m.ramp));
                r.extend(p.vertical_moves.iter().map(|m| m.ramp));
                r.extend(p.aoa_moves.iter().map(|m| m.ramp));
                ends(&r)
            }
        }
    }
}

fn moves_velocity(moves: &[Move], t_s: f64) -> (Vector3<f64>, Vector3<f64>) {
    moves
        .iter()
        .fold((Vector3::zeros(), Vector3::zeros()), |(v, a), m| {
            let p = m.ramp.at(t_s);
            (v + m.delta_ned_m * p.rate, a + m.delta_ned_m * p.accel)
        })
}

impl CopterPath {
    pub fn kinematics(&self, t_s: f64) -> Kinematics {
        let (mut v, mut a) = moves_velocity(&self.moves, t_s);
        for c in &self.curves {
            let p = c.ramp.at(t_s);
            let (theta, theta_dot, theta_ddot) = (
                c.sweep_rad * p.p,
                c.sweep_rad * p.rate,
                c.sweep_rad * p.accel,
            );
            let (d1, d2) = c.curve.derivatives(theta);
            v += d1 * theta_dot;
            a += d2 * (theta_dot * theta_dot) + d1 * theta_ddot;
        }
        let (yaw, _) = scalar_profile(self.yaw0_rad, &self.yaw_moves, t_s);
        Kinematics {
            vel_ned: v,
            accel_ned: a,
            heading_rad: yaw,
            aoa_rad: 0.0,
        }
    }
}

impl PlanePath {
    pub fn kinematics(&self, t_s: f64) -> Kinematics {
        let (speed, speed_rate) = scalar_profile(0.0, &self.speed_moves, t_s);
        let (psi, psi_rate) = scalar_profile(self.heading0_rad, &self.heading_moves, t_s);
        let (aoa, _) = scalar_profile(0.0, &self.aoa_moves, t_s);
        let (v_vert, a_vert) = moves_velocity(&self.vertical_moves, t_s);
        let (s, c) = psi.sin_cos();
        // v_h = V (cos ψ, sin ψ); a_h = V̇ (cos ψ, sin ψ) + V ψ̇ (−sin ψ, cos ψ).
        let vel = Vector3::new(speed * c, speed * s, v_vert.z);
        let acc = Vector3::new(
            speed_rate * c - speed * psi_rate * s,
            speed_rate * s + speed * psi_rate * c,
            a_vert.z,
        );
        Kinematics {
            vel_ned: vel,
            accel_ned: acc,
            heading_rad: psi,
            aoa_rad: aoa,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn acceleration_is_the_derivative_of_velocity() {
        let path = Path::Copter(CopterPath {
            moves: vec![Move {
                ramp: Ramp::new(1.0, 10.0, 2.0),
                delta_ned_m: Vector3::new(30.0, -10.0, -5.0),
            }],
            curves: vec![CurveMove {
                ramp: Ramp::new(3.0, 20.0, 4.0),
                curve: Curve::Lemniscate {
                    north_m: 40.0,
                    east_m: 30.0,
                    up_m: 5.0,
                },
                sweep_rad: 4.0,
            }],
            ..CopterPath::default()
        });
        let h = 1e-5;
        for i in 0..2500 {
            let t = i as f64 * 0.01;
            let k = path.kinematics(t);
            let dv = (path.kinematics(t + h).vel_ned - path.kinematics(t - h).vel_ned) / (2.0 * h);
            assert!(
                (dv - k.accel_ned).norm() < 1e-5,
                "t={t} {dv} {}",
                k.accel_ned
            );
        }
    }
}
