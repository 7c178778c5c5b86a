//! The built-in flights have the shapes their descriptions promise, measured on the truth
//! (positions are converted to metres about the origin with the local radii of curvature).

use mavins_sitl::geo::metres_per_radian;
use mavins_sitl::{Origin, Scenario, Truth, TruthModel, GROUND_ALIGN_S};
use nalgebra::Vector3;

struct Stats {
    max_speed: f64,
    max_height: f64,
    max_tilt_deg: f64,
    max_roll_deg: f64,
    max_yaw_rate_dps: f64,
    samples: Vec<(f64, Vector3<f64>, Truth)>,
}

fn ned(o: &Origin, t: &Truth) -> Vector3<f64> {
    let (lat0, lon0) = (o.lat_deg.to_radians(), o.lon_deg.to_radians());
    let (mn, me) = metres_per_radian(lat0, o.alt_msl_m);
    Vector3::new(
        (t.lat_rad - lat0) * mn,
        (t.lon_rad - lon0) * me,
        o.alt_msl_m - t.alt_msl_m,
    )
}

fn fly(sc: Scenario) -> Stats {
    let origin = Origin::default();
    let model = TruthModel::new(sc.path(), origin, true);
    let mut s = Stats {
        max_speed: 0.0,
        max_height: 0.0,
        max_tilt_deg: 0.0,
        max_roll_deg: 0.0,
        max_yaw_rate_dps: 0.0,
        samples: Vec::new(),
    };
    let n = (sc.default_duration_s() * 10.0) as usize;
    for i in 0..=n {
        let t = i as f64 * 0.1;
        let tr = model.truth_at(t);
        let p = ned(&origin, &tr);
        let (roll, _, _) = tr.euler_rpy();
        let z_body_down = tr.q_nb * Vector3::z();
        s.max_speed = s.max_speed.max(tr.vel_ned_mps.xy().norm());
        s.max_height = s.max_height.max(-p.z);
        s.max_tilt_deg = s
            .max_tilt_deg
            .max(z_body_down.z.clamp(-1.0, 1.0).acos().to_degrees());
        s.max_roll_deg = s.max_roll_deg.max(roll.abs().to_degrees());
        s.max_yaw_rate_dps = s.max_yaw_rate_dps.max(tr.rates_nb_rps.z.abs().to_degrees());
        s.samples.push((t, p, tr));
    }
    println!(
        "{sc:>6}: {:.0} s, max speed {:.2} m/s, height {:.2} m, tilt {:.1}°, roll {:.1}°, yaw rate {:.1}°/s",
        sc.default_duration_s(),
        s.max_speed,
        s.max_height,
        s.max_tilt_deg,
        s.max_roll_deg,
        s.max_yaw_rate_dps
    );
    s
}

fn assert_starts_and_ends_on_the_ground(sc: Scenario, s: &Stats) {
    for (t, p, tr) in &s.samples {
        if *t < GROUND_ALIGN_S {
            assert!(
                p.norm() < 1e-9 && tr.vel_ned_mps.norm() == 0.0,
                "{sc} moved at {t}"
            );
        }
    }
    let (_, end, tr) = s.samples.last().expect("samples");
    assert!(end.z.abs() < 1e-6, "{sc} ends {} m above ground", -end.z);
    assert!(tr.vel_ned_mps.norm() < 1e-9, "{sc} still moving at the end");
    // At rest the accelerometer reads local gravity upwards, f_z ≈ −9.796 m/s² at CMAC.
    assert!((tr.specific_force_mps2.z + tr.gravity_ned_mps2.z).abs() < 1e-3);
}

#[test]
fn static_never_moves() {
    let s = fly(Scenario::Static);
    assert!(s.samples.iter().all(|(_, p, _)| p.norm() < 1e-9));
}

#[test]
fn box_flies_a_100_m_square_at_20_m_and_7_m_per_s() {
    let s = fly(Scenario::Box);
    assert_starts_and_ends_on_the_ground(Scenario::Box, &s);
    assert!((s.max_speed - 7.0).abs() < 1e-6, "{}", s.max_speed);
    assert!((s.max_height - 20.0).abs() < 1e-6);
    assert!(
        s.max_tilt_deg > 5.0 && s.max_tilt_deg < 20.0,
        "{}",
        s.max_tilt_deg
    );
    // Visits the corners (100, 0), (100, 100), (0, 100) at 20 m.
    for corner in [(100.0, 0.0), (100.0, 100.0), (0.0, 100.0)] {
        let closest = s
            .samples
            .iter()
            .map(|(_, p, _)| (p - Vector3::new(corner.0, corner.1, -20.0)).norm())
            .fold(f64::INFINITY, f64::min);
        assert!(closest < 0.01, "corner {corner:?} missed by {closest} m");
    }
    // The last side spins twice: yaw rate well above the corner turns.
    assert!(s.max_yaw_rate_dps > 45.0, "{}", s.max_yaw_rate_dps);
}

#[test]
fn figure_eight_crosses_itself_and_weaves_8_m() {
    let s = fly(Scenario::FigureEight);
    assert_starts_and_ends_on_the_ground(Scenario::FigureEight, &s);
    let airborne: Vec<_> = s.samples.iter().filter(|(_, p, _)| -p.z > 15.0).collect();
    let (n_min, n_max) = airborne
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), (_, p, _)| {
            (a.min(p.x), b.max(p.x))
        });
    assert!(
        (n_max - 60.0).abs() < 0.5 && (n_min + 60.0).abs() < 0.5,
        "{n_min} {n_max}"
    );
    assert!((s.max_height - 38.0).abs() < 0.5, "{}", s.max_height);
    assert!(s.max_speed > 8.0 && s.max_speed < 12.0, "{}", s.max_speed);
}

#[test]
fn copter_turns_are_40_m_circles_with_the_nose_on_track() {
    let s = fly(Scenario::CoordinatedTurns);
    assert_starts_and_ends_on_the_ground(Scenario::CoordinatedTurns, &s);
    let max_east = s
        .samples
        .iter()
        .map(|(_, p, _)| p.y)
        .fold(f64::MIN, f64::max);
    let min_east = s
        .samples
        .iter()
        .map(|(_, p, _)| p.y)
        .fold(f64::MAX, f64::min);
    assert!(
        (max_east - 80.0).abs() < 0.1 && (min_east + 80.0).abs() < 0.1,
        "{min_east} {max_east}"
    );
    // Nose along the velocity whenever moving.
    for (_, _, tr) in s
        .samples
        .iter()
        .filter(|(_, _, tr)| tr.vel_ned_mps.xy().norm() > 1.0)
    {
        let course = tr.vel_ned_mps.y.atan2(tr.vel_ned_mps.x);
        let (_, _, yaw) = tr.euler_rpy();
        let d = (yaw - course + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        assert!(d.abs() < 1e-6, "nose {yaw} vs course {course}");
    }
}

#[test]
fn climb_descent_reaches_80_m() {
    let s = fly(Scenario::ClimbDescent);
    assert_starts_and_ends_on_the_ground(Scenario::ClimbDescent, &s);
    assert!((s.max_height - 80.0).abs() < 1e-6, "{}", s.max_height);
}

#[test]
fn hover_stays_over_the_origin() {
    let s = fly(Scenario::Hover);
    assert_starts_and_ends_on_the_ground(Scenario::Hover, &s);
    assert!(s.samples.iter().all(|(_, p, _)| p.xy().norm() < 1e-6));
    assert!((s.max_height - 20.0).abs() < 1e-6);
}

#[test]
fn plane_circuit_banks_30_deg_at_20_m_per_s_in_coordinated_turns() {
    let s = fly(Scenario::FixedWingCircuit);
    assert_starts_and_ends_on_the_ground(Scenario::FixedWingCircuit, &s);
    assert!((s.max_speed - 20.0).abs() < 1e-6);
    assert!((s.max_height - 60.0).abs() < 1e-6, "{}", s.max_height);
    assert!((s.max_roll_deg - 30.0).abs() < 2.0, "{}", s.max_roll_deg);
    // Coordinated: no lateral specific force beyond the tiny Coriolis/transport terms, and never
    // slower than 19 m/s while airborne (no hover).
    for (_, p, tr) in &s.samples {
        assert!(
            tr.specific_force_mps2.y.abs() < 5e-3,
            "sideslip force {}",
            tr.specific_force_mps2.y
        );
        if -p.z > 1.0 {
            assert!(tr.vel_ned_mps.xy().norm() > 19.0);
        }
    }
}
