//! The truth is mutually consistent: an ideal strapdown INS (WGS-84, earth rate, transport rate,
//! Coriolis; Groves 2nd ed. eqs. 5.46, 5.54, 5.56) integrating the truth's own gyro and
//! specific force at 1 kHz with RK4 stays on the truth's position, velocity and attitude, in calm
//! air and leaning into a gusty wind with multirotor drag.

use mavins_sitl::geo;
use mavins_sitl::{AirModel, DragModel, Origin, Scenario, TruthModel, WindConfig};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

#[derive(Clone, Copy)]
struct Nav {
    q: Quaternion<f64>,
    v: Vector3<f64>,
    /// (L rad, λ rad, h m ellipsoid).
    p: Vector3<f64>,
}

fn derivative(s: &Nav, gyro: &Vector3<f64>, f_b: &Vector3<f64>, rotating: bool) -> Nav {
    let (lat, h) = (s.p.x, s.p.z);
    let w_ie = if rotating {
        geo::earth_rate_ned(lat)
    } else {
        Vector3::zeros()
    };
    let w_en = geo::transport_rate_ned(lat, h, &s.v);
    let w_in = w_ie + w_en;
    // q̇ = ½ q ⊗ ω_ib^b − ½ ω_in^n ⊗ q (body→NED quaternion).
    let qd = s.q * Quaternion::from_imag(*gyro) * 0.5 - Quaternion::from_imag(w_in) * s.q * 0.5;
    let c_bn = UnitQuaternion::new_normalize(s.q);
    let vd = c_bn * f_b + geo::gravity_ned(lat, h) - (w_ie * 2.0 + w_en).cross(&s.v);
    Nav {
        q: qd,
        v: vd,
        p: geo::position_rates(lat, h, &s.v),
    }
}

fn add(s: &Nav, d: &Nav, k: f64) -> Nav {
    Nav {
        q: s.q + d.q * k,
        v: s.v + d.v * k,
        p: s.p + d.p * k,
    }
}

/// Worst (position m, velocity m/s, attitude deg) error over the scenario.
fn fly(scenario: Scenario, rotating: bool) -> (f64, f64, f64) {
    let model = TruthModel::new(scenario.path(), Origin::default(), rotating);
    fly_model(&model, scenario.default_duration_s(), rotating)
}

fn fly_model(model: &TruthModel, duration: f64, rotating: bool) -> (f64, f64, f64) {
    let t0 = model.truth_at(0.0);
    let mut s = Nav {
        q: *t0.q_nb.quaternion(),
        v: t0.vel_ned_mps,
        p: Vector3::new(t0.lat_rad, t0.lon_rad, t0.alt_ellipsoid_m),
    };
    let dt = 1e-3;
    let steps = (duration / dt) as usize;
    let (mut worst_p, mut worst_v, mut worst_a) = (0.0f64, 0.0f64, 0.0f64);
    let mut a = t0;
    for i in 0..steps {
        let t = i as f64 * dt;
        let m = model.truth_at(t + dt / 2.0);
        let b = model.truth_at(t + dt);
        let k1 = derivative(&s, &a.gyro_rps, &a.specific_force_mps2, rotating);
        let k2 = derivative(
            &add(&s, &k1, dt / 2.0),
            &m.gyro_rps,
            &m.specific_force_mps2,
            rotating,
        );
        let k3 = derivative(
            &add(&s, &k2, dt / 2.0),
            &m.gyro_rps,
            &m.specific_force_mps2,
            rotating,
        );
        let k4 = derivative(
            &add(&s, &k3, dt),
            &b.gyro_rps,
            &b.specific_force_mps2,
            rotating,
        );
        s.q += (k1.q + k2.q * 2.0 + k3.q * 2.0 + k4.q) * (dt / 6.0);
        s.q = s.q.normalize();
        s.v += (k1.v + k2.v * 2.0 + k3.v * 2.0 + k4.v) * (dt / 6.0);
        s.p += (k1.p + k2.p * 2.0 + k3.p * 2.0 + k4.p) * (dt / 6.0);
        a = b;
        if (i + 1) % 100 == 0 {
            let (mn, me) = geo::metres_per_radian(b.lat_rad, b.alt_ellipsoid_m);
            let dp = Vector3::new(
                (s.p.x - b.lat_rad) * mn,
                (s.p.y - b.lon_rad) * me,
                s.p.z - b.alt_ellipsoid_m,
            );
            let da = (b.q_nb.inverse() * UnitQuaternion::new_normalize(s.q)).angle();
            worst_p = worst_p.max(dp.norm());
            worst_v = worst_v.max((s.v - b.vel_ned_mps).norm());
            worst_a = worst_a.max(da.to_degrees());
        }
    }
    (worst_p, worst_v, worst_a)
}

#[test]
fn ideal_strapdown_reproduces_truth_in_every_scenario() {
    for sc in Scenario::ALL {
        let (p, v, a) = fly(sc, true);
        println!("{sc:>6}: worst position {p:.2e} m, velocity {v:.2e} m/s, attitude {a:.2e} deg");
        assert!(p < 0.01, "{sc}: position error {p} m");
        assert!(v < 1e-3, "{sc}: velocity error {v} m/s");
        assert!(a < 1e-3, "{sc}: attitude error {a} deg");
    }
}

#[test]
fn non_rotating_earth_truth_is_consistent_too_and_differs_from_the_rotating_one() {
    let (p, v, a) = fly(Scenario::Box, false);
    assert!(p < 0.01 && v < 1e-3 && a < 1e-3, "{p} {v} {a}");
    // The earth-rate terms are really in the rotating truth: ~Ω·g at rest in the gyro.
    let rot = TruthModel::new(Scenario::Static.path(), Origin::default(), true);
    let flat = TruthModel::new(Scenario::Static.path(), Origin::default(), false);
    let d = (rot.truth_at(5.0).gyro_rps - flat.truth_at(5.0).gyro_rps).norm();
    assert!((d - geo::EARTH_RATE_RPS).abs() < 1e-9, "{d}");
}

#[test]
fn truth_leaning_into_gusty_wind_and_drag_is_consistent() {
    let wind = WindConfig {
        speed_mps: 6.0,
        from_deg: 60.0,
        gust_sigma_mps: 1.5,
        ..WindConfig::default()
    };
    for sc in [Scenario::Box, Scenario::FixedWingCircuit] {
        let o = Origin::default();
        let air = AirModel::new(wind, Some(DragModel::default()), o.alt_msl_m, 4);
        let model = TruthModel::new(sc.path(), o, true).with_air(air);
        let calm = TruthModel::new(sc.path(), o, true);
        // The air really changes the attitude (≈ 10–20° of lean or crab in 6 m/s) …
        let t = 60.0;
        let lean = (model.truth_at(t).q_nb.inverse() * calm.truth_at(t).q_nb).angle();
        assert!(
            lean.to_degrees() > 3.0,
            "{sc}: lean {:.2}°",
            lean.to_degrees()
        );
        // … but never the path.
        assert_eq!(model.truth_at(t).vel_ned_mps, calm.truth_at(t).vel_ned_mps);
        let (p, v, a) = fly_model(&model, sc.default_duration_s(), true);
        println!(
            "{sc:>6} in wind: worst position {p:.2e} m, velocity {v:.2e} m/s, attitude {a:.2e} deg"
        );
        assert!(p < 0.01, "{sc}: position error {p} m");
        assert!(v < 1e-3, "{sc}: velocity error {v} m/s");
        assert!(a < 1e-3, "{sc}: attitude error {a} deg");
    }
}
