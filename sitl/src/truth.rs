//! Exact truth: position on the WGS-84 ellipsoid, NED velocity, attitude, body rates and
//! specific force, mutually consistent so that an ideal strapdown INS fed with
//! [`Truth::gyro_rps`] and [`Truth::specific_force_mps2`] reproduces the position, velocity and
//! attitude (checked in `tests/truth_consistency.rs`).
//!
//! Navigation equations in the local-level NED frame (Groves 2nd ed., §5.4):
//! * position: L̇ = v_N/(R_N+h), λ̇ = v_E/((R_E+h) cos L), ḣ = −v_D — integrated here with RK4 on
//!   a 1 kHz grid, cubic-Hermite interpolated between nodes (the node derivatives are exact);
//! * specific force, NED: f^n = v̇^n + (2 ω_ie^n + ω_en^n) × v^n − g^n(L, h), with g the
//!   Somigliana normal gravity (it contains the centrifugal term), ω_ie the earth rate and ω_en
//!   the transport rate; body: f^b = C_n^b f^n;
//! * gyro: ω_ib^b = ω_nb^b + C_n^b (ω_ie^n + ω_en^n), ω_nb^b being the attitude's own rate.
//!
//! With an [`AirModel`] ([`TruthModel::with_air`]) the attitude leans into the wind and drag
//! ([`crate::attitude::attitude_in_air`]) while the path over the ground stays the same (the
//! controller flies through the wind); [`Truth::wind_ned_mps`] is the wind at the vehicle.
//!
//! With `earth_rotation = false` ω_ie is dropped from both (a non-rotating earth with the same
//! gravity), which is how ArduPilot's SITL behaves; the transport rate is always kept.

use nalgebra::{UnitQuaternion, Vector3};

use crate::air::AirModel;
use crate::attitude::{attitude_at, attitude_in_air, body_rate_at, rate_of, AirState};
use crate::geo;
use crate::path::Path;

/// Where the vehicle starts (on the ground).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Origin {
    pub lat_deg: f64,
    pub lon_deg: f64,
    /// Ground altitude above mean sea level, m.
    pub alt_msl_m: f64,
    /// Geoid height N: ellipsoid height = MSL altitude + N, m (0 unless configured).
    pub geoid_separation_m: f64,
}

impl Default for Origin {
    /// ArduPilot's default SITL home, CMAC (Canberra Model Aircraft Club).
    fn default() -> Self {
        Self {
            lat_deg: -35.363_261,
            lon_deg: 149.165_237,
            alt_msl_m: 584.0,
            geoid_separation_m: 0.0,
        }
    }
}

/// The true state at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Truth {
    /// Simulation time = autopilot boot time, s.
    pub t_s: f64,
    pub lat_rad: f64,
    pub lon_rad: f64,
    /// Altitude above mean sea level, m.
    pub alt_msl_m: f64,
    /// Height above the WGS-84 ellipsoid, m.
    pub alt_ellipsoid_m: f64,
    /// Velocity over the earth, NED, m/s.
    pub vel_ned_mps: Vector3<f64>,
    /// d(vel_ned)/dt, NED, m/s².
    pub accel_ned_mps2: Vector3<f64>,
    /// Attitude, body FRD → NED.
    pub q_nb: UnitQuaternion<f64>,
    /// Body rate relative to NED, ω_nb^b, body FRD, rad/s.
    pub rates_nb_rps: Vector3<f64>,
    /// What an ideal gyro measures, ω_ib^b, body FRD, rad/s.
    pub gyro_rps: Vector3<f64>,
    /// What an ideal accelerometer measures, f^b, body FRD, m/s² (≈ (0, 0, −9.79) at rest).
    pub specific_force_mps2: Vector3<f64>,
    /// Local normal gravity, NED, m/s².
    pub gravity_ned_mps2: Vector3<f64>,
    /// Wind at the vehicle, NED, m/s (zero in calm air).
    pub wind_ned_mps: Vector3<f64>,
}

impl Truth {
    /// Velocity relative to the air, v − w, NED, m/s.
    pub fn air_velocity_ned_mps(&self) -> Vector3<f64> {
        self.vel_ned_mps - self.wind_ned_mps
    }

    /// True airspeed |v − w|, m/s.
    pub fn true_airspeed_mps(&self) -> f64 {
        self.air_velocity_ned_mps().norm()
    }

    /// 3-2-1 Euler angles (roll, pitch, yaw), rad.
    pub fn euler_rpy(&self) -> (f64, f64, f64) {
        self.q_nb.euler_angles()
    }
}

/// Grid step of the position integration, s (1 kHz).
pub const GRID_STEP_S: f64 = 1e-3;

/// A path placed at an origin, integrated once, queried at any time.
#[derive(Debug, Clone)]
pub struct TruthModel {
    path: Path,
    origin: Origin,
    earth_rotation: bool,
    g_ref: Vector3<f64>,
    air: Option<AirModel>,
    /// (L rad, λ rad, h ellipsoid m) at t = i · GRID_STEP_S.
    grid: Vec<Vector3<f64>>,
}

impl TruthModel {
    /// Integrates the path from t = 0 to one second past its end; after the end the vehicle is
    /// at rest, so queries at any later time are exact too.
    pub fn new(path: Path, origin: Origin, earth_rotation: bool) -> Self {
        let end_s = path.end_s() + 1.0;
        let lat0 = origin.lat_deg.to_radians();
        let h0 = origin.alt_msl_m + origin.geoid_separation_m;
        let g_ref = geo::gravity_ned(lat0, h0);
        let n = (end_s / GRID_STEP_S).ceil() as usize + 2;
        let mut grid = Vec::with_capacity(n);
        let mut y = Vector3::new(lat0, origin.lon_deg.to_radians(), h0);
        let rate =
            |t: f64, y: &Vector3<f64>| geo::position_rates(y.x, y.z, &path.kinematics(t).vel_ned);
        let dt = GRID_STEP_S;
        grid.push(y);
        for i in 0..n {
            let t = i as f64 * dt;
            let k1 = rate(t, &y);
            let k2 = rate(t + dt / 2.0, &(y + k1 * (dt / 2.0)));
            let k3 = rate(t + dt / 2.0, &(y + k2 * (dt / 2.0)));
            let k4 = rate(t + dt, &(y + k3 * dt));
            y += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
            grid.push(y);
        }
        Self {
            path,
            origin,
            earth_rotation,
            g_ref,
            air: None,
            grid,
        }
    }

    /// The same flight through moving air (wind, drag): only the attitude (and so the body-frame
    /// specific force and rates) changes, never the path.
    pub fn with_air(mut self, air: AirModel) -> Self {
        self.air = Some(air);
        self
    }

    pub fn air(&self) -> Option<&AirModel> {
        self.air.as_ref()
    }

    /// The air at `t_s` as the attitude model sees it.
    fn air_state(&self, air: &AirModel, t_s: f64) -> AirState {
        let h0 = self.origin.alt_msl_m + self.origin.geoid_separation_m;
        AirState {
            wind_ned: air.wind.at(t_s),
            airborne: AirModel::airborne(self.position_at(t_s).z - h0),
            density_kg_m3: air.density_kg_m3,
            drag: air.drag,
        }
    }

    fn attitude_in_air_at(&self, air: &AirModel, t_s: f64) -> nalgebra::UnitQuaternion<f64> {
        let k = self.path.kinematics(t_s);
        attitude_in_air(&self.path, &k, &self.g_ref, &self.air_state(air, t_s))
    }

    pub fn origin(&self) -> &Origin {
        &self.origin
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Last instant covered by the integration grid, s.
    pub fn end_s(&self) -> f64 {
        (self.grid.len() - 1) as f64 * GRID_STEP_S
    }

    /// Geodetic position (L, λ, h ellipsoid) at `t_s` by cubic Hermite interpolation.
    fn position_at(&self, t_s: f64) -> Vector3<f64> {
        let t = t_s.clamp(0.0, self.end_s());
        let i = ((t / GRID_STEP_S).floor() as usize).min(self.grid.len() - 2);
        let (t0, dt) = (i as f64 * GRID_STEP_S, GRID_STEP_S);
        let (y0, y1) = (self.grid[i], self.grid[i + 1]);
        let d0 = geo::position_rates(y0.x, y0.z, &self.path.kinematics(t0).vel_ned) * dt;
        let d1 = geo::position_rates(y1.x, y1.z, &self.path.kinematics(t0 + dt).vel_ned) * dt;
        let u = (t - t0) / dt;
        let (u2, u3) = (u * u, u * u * u);
        y0 * (2.0 * u3 - 3.0 * u2 + 1.0)
            + d0 * (u3 - 2.0 * u2 + u)
            + y1 * (-2.0 * u3 + 3.0 * u2)
            + d1 * (u3 - u2)
    }

    pub fn truth_at(&self, t_s: f64) -> Truth {
        let pos = self.position_at(t_s);
        let (lat, h) = (pos.x, pos.z);
        let kin = self.path.kinematics(t_s);
        let (q_nb, rates_nb, wind) = match &self.air {
            None => (
                attitude_at(&self.path, t_s, &self.g_ref),
                body_rate_at(&self.path, t_s, &self.g_ref),
                Vector3::zeros(),
            ),
            Some(air) => {
                let att = |t: f64| self.attitude_in_air_at(air, t);
                (att(t_s), rate_of(att, t_s), air.wind.at(t_s))
            }
        };
        let g = geo::gravity_ned(lat, h);
        let w_ie = if self.earth_rotation {
            geo::earth_rate_ned(lat)
        } else {
            Vector3::zeros()
        };
        let w_en = geo::transport_rate_ned(lat, h, &kin.vel_ned);
        let f_n = kin.accel_ned + (w_ie * 2.0 + w_en).cross(&kin.vel_ned) - g;
        let c_bn = q_nb.inverse();
        Truth {
            t_s,
            lat_rad: lat,
            lon_rad: pos.y,
            alt_msl_m: h - self.origin.geoid_separation_m,
            alt_ellipsoid_m: h,
            vel_ned_mps: kin.vel_ned,
            accel_ned_mps2: kin.accel_ned,
            q_nb,
            rates_nb_rps: rates_nb,
            gyro_rps: rates_nb + c_bn * (w_ie + w_en),
            specific_force_mps2: c_bn * f_n,
            gravity_ned_mps2: g,
            wind_ned_mps: wind,
        }
    }
}
