//! The built-in flights. Every one starts with [`GROUND_ALIGN_S`] at rest on the ground (the
//! alignment time an ArduPilot log also shows) at the origin, and ends at rest.

use std::f64::consts::{FRAC_PI_2, PI, TAU};
use std::fmt;
use std::str::FromStr;

use nalgebra::Vector3;

use crate::path::{CopterPath, Curve, CurveMove, Move, Path, PlanePath, ScalarMove};
use crate::smooth::Ramp;

/// Time at rest on the ground before anything moves, s.
pub const GROUND_ALIGN_S: f64 = 20.0;

/// Kind of airframe, for HEARTBEAT `type` and the attitude model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Vehicle {
    Copter,
    Plane,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Scenario {
    /// On the ground the whole time (120 s by default): bias and noise calibration.
    Static,
    /// Take off to 20 m, hover 60 s with a slow 90° yaw, land.
    Hover,
    /// Take off to 20 m, 100 m square at 7 m/s (yaw along track, then sideways, then
    /// spinning 720°), land.
    Box,
    /// Take off to 30 m, three figure-eights (Gerono lemniscate 120 m × 60 m, ±8 m weave,
    /// up to ~10 m/s) with a slow 360° yaw, land.
    FigureEight,
    /// Take off to 20 m, a right and a left 40 m-radius circle at 8 m/s, nose along track.
    CoordinatedTurns,
    /// Take off to 20 m, fly 150 m north climbing 60 m, turn round, fly back descending, land.
    ClimbDescent,
    /// Fixed wing: take-off roll to 20 m/s, climb to 60 m, two racetrack laps with 30°-bank
    /// coordinated turns, descent, landing roll.
    FixedWingCircuit,
}

impl Scenario {
    pub const ALL: [Scenario; 7] = [
        Scenario::Static,
        Scenario::Hover,
        Scenario::Box,
        Scenario::FigureEight,
        Scenario::CoordinatedTurns,
        Scenario::ClimbDescent,
        Scenario::FixedWingCircuit,
    ];

    /// The name used on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            Scenario::Static => "static",
            Scenario::Hover => "hover",
            Scenario::Box => "box",
            Scenario::FigureEight => "fig8",
            Scenario::CoordinatedTurns => "turns",
            Scenario::ClimbDescent => "climb",
            Scenario::FixedWingCircuit => "plane",
        }
    }

    pub fn vehicle(&self) -> Vehicle {
        match self {
            Scenario::FixedWingCircuit => Vehicle::Plane,
            _ => Vehicle::Copter,
        }
    }

    /// The path of this scenario, in metres and seconds about the origin.
    pub fn path(&self) -> Path {
        match self {
            Scenario::Static => Path::Copter(CopterPath::default()),
            Scenario::Hover => hover(),
            Scenario::Box => square(),
            Scenario::FigureEight => figure_eight(),
            Scenario::CoordinatedTurns => coordinated_turns(),
            Scenario::ClimbDescent => climb_descent(),
            Scenario::FixedWingCircuit => circuit(),
        }
    }

    /// Natural length: the path's end plus 10 s at rest (Static: 120 s), s.
    pub fn default_duration_s(&self) -> f64 {
        match self {
            Scenario::Static => 120.0,
            _ => (self.path().end_s() + 10.0).ceil(),
        }
    }
}

impl fmt::Display for Scenario {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Scenario {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Scenario::ALL
            .into_iter()
            .find(|sc| sc.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| {
                let names: Vec<&str> = Scenario::ALL.iter().map(|s| s.name()).collect();
                format!("unknown scenario '{s}' (one of {})", names.join(", "))
            })
    }
}

/// Appends copter manoeuvres one after the other.
struct CopterPlan {
    t: f64,
    path: CopterPath,
}

impl CopterPlan {
    fn new() -> Self {
        Self {
            t: GROUND_ALIGN_S,
            path: CopterPath::default(),
        }
    }
    fn hold(&mut self, dt: f64) -> &mut Self {
        self.t += dt;
        self
    }
    /// Straight move at `speed` m/s with `edge` s speed ramps, turning the nose by `yaw` rad on
    /// the same ramp (0 for a fixed nose).
    fn go(&mut self, delta: Vector3<f64>, speed: f64, edge: f64, yaw: f64) -> &mut Self {
        let ramp = Ramp::covering(self.t, delta.norm(), speed, edge);
        self.path.moves.push(Move {
            ramp,
            delta_ned_m: delta,
        });
        if yaw != 0.0 {
            self.path.yaw_moves.push(ScalarMove { ramp, delta: yaw });
        }
        self.t = ramp.end_s();
        self
    }
    fn turn(&mut self, yaw: f64, rate: f64) -> &mut Self {
        let ramp = Ramp::covering(self.t, yaw, rate, 1.0);
        self.path.yaw_moves.push(ScalarMove { ramp, delta: yaw });
        self.t = ramp.end_s();
        self
    }
    /// A curve swept at `theta_rate` rad/s; `yaw` rad of nose turn on the same ramp.
    fn sweep(
        &mut self,
        curve: Curve,
        sweep: f64,
        theta_rate: f64,
        edge: f64,
        yaw: f64,
    ) -> &mut Self {
        let ramp = Ramp::covering(self.t, sweep, theta_rate, edge);
        self.path.curves.push(CurveMove {
            ramp,
            curve,
            sweep_rad: sweep,
        });
        if yaw != 0.0 {
            self.path.yaw_moves.push(ScalarMove { ramp, delta: yaw });
        }
        self.t = ramp.end_s();
        self
    }
    fn take_off(&mut self, height: f64) -> &mut Self {
        self.go(Vector3::new(0.0, 0.0, -height), 2.5, 2.0, 0.0)
            .hold(3.0)
    }
    fn land(&mut self, height: f64) -> Path {
        self.go(Vector3::new(0.0, 0.0, height), 1.5, 2.0, 0.0);
        Path::Copter(self.path.clone())
    }
}

fn hover() -> Path {
    CopterPlan::new()
        .take_off(20.0)
        .hold(20.0)
        .turn(FRAC_PI_2, 0.1)
        .hold(25.0)
        .land(20.0)
}

fn square() -> Path {
    let (side, v, e) = (100.0, 7.0, 6.0);
    CopterPlan::new()
        .take_off(20.0)
        // North, nose along track.
        .go(Vector3::new(side, 0.0, 0.0), v, e, 0.0)
        .hold(2.0)
        .turn(FRAC_PI_2, 0.8)
        .hold(1.0)
        // East, nose along track.
        .go(Vector3::new(0.0, side, 0.0), v, e, 0.0)
        .hold(2.0)
        // South with the nose still east: sideways.
        .go(Vector3::new(-side, 0.0, 0.0), v, e, 0.0)
        .hold(2.0)
        // West while spinning twice.
        .go(Vector3::new(0.0, -side, 0.0), v, e, 2.0 * TAU)
        .hold(2.0)
        .land(20.0)
}

fn figure_eight() -> Path {
    let curve = Curve::Lemniscate {
        north_m: 60.0,
        east_m: 60.0,
        up_m: 8.0,
    };
    CopterPlan::new()
        .take_off(30.0)
        .sweep(curve, 3.0 * TAU, 0.115, 6.0, TAU)
        .hold(3.0)
        .land(30.0)
}

fn coordinated_turns() -> Path {
    let circle = |turn_sign| Curve::Circle {
        radius_m: 40.0,
        course0_rad: 0.0,
        turn_sign,
    };
    let rate = 8.0 / 40.0;
    CopterPlan::new()
        .take_off(20.0)
        .sweep(circle(1.0), TAU, rate, 8.0, TAU)
        .hold(3.0)
        .sweep(circle(-1.0), TAU, rate, 8.0, -TAU)
        .hold(3.0)
        .land(20.0)
}

fn climb_descent() -> Path {
    CopterPlan::new()
        .take_off(20.0)
        .go(Vector3::new(150.0, 0.0, -60.0), 6.0, 6.0, 0.0)
        .hold(3.0)
        .turn(PI, 0.6)
        .hold(1.0)
        .go(Vector3::new(-150.0, 0.0, 60.0), 6.0, 6.0, 0.0)
        .hold(3.0)
        .land(20.0)
}

fn circuit() -> Path {
    let t0 = GROUND_ALIGN_S;
    let v = 20.0;
    let mut p = PlanePath::default();
    // Take-off roll: 0 → 20 m/s in 14 s, then rotate to 5° angle of attack.
    let roll = Ramp::new(t0, 14.0, 7.0);
    p.speed_moves.push(ScalarMove {
        ramp: roll,
        delta: v,
    });
    let rotate = Ramp::new(roll.end_s() - 1.0, 2.0, 1.0);
    p.aoa_moves.push(ScalarMove {
        ramp: rotate,
        delta: 5f64.to_radians(),
    });
    // Climb 60 m at 3 m/s (γ ≈ 8.6°), starting with the rotation.
    let climb = Ramp::covering(rotate.start_s, 60.0, 3.0, 4.0);
    p.vertical_moves.push(Move {
        ramp: climb,
        delta_ned_m: Vector3::new(0.0, 0.0, -60.0),
    });
    // Two racetrack laps: 15 s straight, 180° right turn in 14 s (peak ψ̇ ≈ 0.286 rad/s,
    // bank atan(20 · 0.286 / 9.79) ≈ 30°).
    let mut t = climb.end_s() - 10.0;
    for _ in 0..4 {
        t += 15.0;
        let turn = Ramp::new(t, 14.0, 3.0);
        p.heading_moves.push(ScalarMove {
            ramp: turn,
            delta: PI,
        });
        t = turn.end_s();
    }
    // Final approach: descend 60 m at 2 m/s, lower the nose to 2°, flare into the roll-out.
    let descent = Ramp::covering(t + 5.0, 60.0, 2.0, 5.0);
    p.vertical_moves.push(Move {
        ramp: descent,
        delta_ned_m: Vector3::new(0.0, 0.0, 60.0),
    });
    p.aoa_moves.push(ScalarMove {
        ramp: Ramp::new(descent.start_s, 4.0, 2.0),
        delta: -3f64.to_radians(),
    });
    let rollout = Ramp::new(descent.end_s(), 16.0, 8.0);
    p.aoa_moves.push(ScalarMove {
        ramp: Ramp::new(rollout.start_s, 3.0, 1.5),
        delta: -2f64.to_radians(),
    });
    p.speed_moves.push(ScalarMove {
        ramp: rollout,
        delta: -v,
    });
    Path::Plane(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_scenario_starts_at_rest_and_ends_where_it_landed() {
        for sc in Scenario::ALL {
            let path = sc.path();
            let k = path.kinematics(GROUND_ALIGN_S - 0.01);
            assert_eq!(k.vel_ned, Vector3::zeros(), "{sc}");
            let end = path.kinematics(path.end_s() + 0.01);
            assert_eq!(end.vel_ned, Vector3::zeros(), "{sc}");
        }
    }

    #[test]
    fn names_round_trip() {
        for sc in Scenario::ALL {
            assert_eq!(sc.name().parse::<Scenario>(), Ok(sc));
        }
        assert!("nope".parse::<Scenario>().is_err());
    }
}
