//! The WMM2025 evaluator against an independent implementation (pygeomag, a Python port of NOAA's
//! legacy geomag C code) at places worldwide, and against the magnetic field the ArduPilot and PX4
//! simulators put into the recorded tlogs.

use mavins::ins::wmm::{self, MagField};
use mavins::link::tlog::TlogReader;
use mavlink::dialects::ardupilotmega::MavMessage;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// One pygeomag result.
struct Reference {
    place: &'static str,
    lat_deg: f64,
    lon_deg: f64,
    alt_m: f64,
    year: f64,
    declination_deg: f64,
    inclination_deg: f64,
    north_nt: f64,
    east_nt: f64,
    down_nt: f64,
    intensity_nt: f64,
}

/// Produced with pygeomag 1.1.0 (its default WMM.COF, WMM-2025):
/// `GeoMag().calculate(glat=lat_deg, glon=lon_deg, alt=alt_m / 1000, time=year)` → `.d`, `.i` (degrees),
/// `.x`, `.y`, `.z`, `.f` (nT); altitudes are above the WGS-84 ellipsoid.
#[rustfmt::skip]
const REFERENCES: [Reference; 14] = [
    Reference { place: "CMAC (ArduPilot SITL home)", lat_deg: -35.363261, lon_deg: 149.165237, alt_m: 584.0, year: 2026.9, declination_deg: 12.694360709336188, inclination_deg: -66.04705066752513, north_nt: 23000.402563567168, east_nt: 5180.985865890312, down_nt: -53071.398820626535, intensity_nt: 58072.665733602254 },
    Reference { place: "Montreal (PX4 SIH home)", lat_deg: 45.467116, lon_deg: -73.757837, alt_m: 32.0, year: 2026.9, declination_deg: -13.484773392306986, inclination_deg: 69.14350213360117, north_nt: 18346.038039461968, east_nt: -4399.337818865002, down_nt: 49518.32136034197, intensity_nt: 52990.52212741427 },
    Reference { place: "Boulder", lat_deg: 40.015, lon_deg: -105.2705, alt_m: 1655.0, year: 2025.5, declination_deg: 7.76488604114958, inclination_deg: 66.08075336656276, north_nt: 20580.849810850363, east_nt: 2806.3770808047325, down_nt: 46830.638061185586, intensity_nt: 51230.418624819074 },
    Reference { place: "Edinburgh", lat_deg: 55.9533, lon_deg: -3.1883, alt_m: 50.0, year: 2027.25, declination_deg: -0.22049272905446418, inclination_deg: 69.85376393548101, north_nt: 17309.925206898984, east_nt: -66.61453116568728, down_nt: 47183.92747822863, intensity_nt: 50258.939109723935 },
    Reference { place: "Tokyo", lat_deg: 35.6762, lon_deg: 139.6503, alt_m: 40.0, year: 2028.0, declination_deg: -7.9884284019412615, inclination_deg: 49.57159622687936, north_nt: 30141.25656810733, east_nt: -4229.8698933464675, down_nt: 35726.994886205386, intensity_nt: 46934.052780662976 },
    Reference { place: "Sao Paulo (South Atlantic Anomaly)", lat_deg: -23.5505, lon_deg: -46.6333, alt_m: 760.0, year: 2025.0, declination_deg: -21.788265073255637, inclination_deg: -40.31577423784337, north_nt: 16147.580163696906, east_nt: -6454.735275150756, down_nt: -14755.924253100568, intensity_nt: 22806.6931662294 },
    Reference { place: "Cape Town", lat_deg: -33.9249, lon_deg: 18.4241, alt_m: 10.0, year: 2029.5, declination_deg: -27.432194978124286, inclination_deg: -64.21128003371435, north_nt: 9585.413336704301, east_nt: -4975.4416435695675, down_nt: -22351.639273314802, intensity_nt: 24823.999407597956 },
    Reference { place: "Longyearbyen (Arctic)", lat_deg: 78.2232, lon_deg: 15.6267, alt_m: 20.0, year: 2026.0, declination_deg: 12.555552849573871, inclination_deg: 82.47248565541976, north_nt: 7061.314844154348, east_nt: 1572.6403652454171, down_nt: 54746.935885404055, intensity_nt: 55222.842682056995 },
    Reference { place: "McMurdo (Antarctic)", lat_deg: -77.846, lon_deg: 166.676, alt_m: 10.0, year: 2027.7, declination_deg: 139.9010154975078, inclination_deg: -80.05943067197441, north_nt: -8168.037729923143, east_nt: 6877.879018507171, down_nt: -60928.06979133987, intensity_nt: 61856.70334449656 },
    Reference { place: "Equator at the dateline", lat_deg: 0.0, lon_deg: 180.0, alt_m: 0.0, year: 2025.0, declination_deg: 9.952165254011804, inclination_deg: -5.163969257366116, north_nt: 33428.40690841354, east_nt: 5865.558078412742, down_nt: -3067.182613465173, intensity_nt: 34077.423159476806 },
    Reference { place: "Singapore, 100 km up", lat_deg: 1.3521, lon_deg: 103.8198, alt_m: 100000.0, year: 2026.5, declination_deg: 0.09024504512195954, inclination_deg: -12.817530937750714, north_nt: 38928.510792589346, east_nt: 61.31530364077584, down_nt: -8856.878387985693, intensity_nt: 39923.38922079103 },
    Reference { place: "Reykjavik, 400 km up", lat_deg: 64.1466, lon_deg: -21.9426, alt_m: 400000.0, year: 2029.99, declination_deg: -9.344769866785217, inclination_deg: 75.23340678080238, north_nt: 11161.894497561636, east_nt: -1836.7870504429002, down_nt: 42915.558102102914, intensity_nt: 44381.37900807435 },
    Reference { place: "Hawaii, 500 m below the ellipsoid", lat_deg: 19.8968, lon_deg: -155.5828, alt_m: -500.0, year: 2028.4, declination_deg: 9.220614003678548, inclination_deg: 36.941000724174444, north_nt: 27007.80155713187, east_nt: 4384.281754379098, down_nt: 20574.113805909245, intensity_nt: 34233.57168555016 },
    Reference { place: "Near the north pole", lat_deg: 89.9, lon_deg: -120.0, alt_m: 0.0, year: 2027.0, declination_deg: -101.076578115286, inclination_deg: 88.2131323150477, north_nt: -341.0483148751456, east_nt: -1742.1070855320527, down_nt: 56902.442343367475, intensity_nt: 56930.125554848375 },
];

fn evaluate(r: &Reference) -> MagField {
    wmm::field(
        r.lat_deg.to_radians(),
        r.lon_deg.to_radians(),
        r.alt_m,
        r.year,
    )
    .unwrap_or_else(|| panic!("{}: inside the model's range", r.place))
}

#[test]
fn agrees_with_pygeomag_worldwide() {
    let (mut worst_angle_deg, mut worst_relative) = (0.0f64, 0.0f64);
    for r in &REFERENCES {
        let f = evaluate(r);
        let d_err = (f.declination_rad.to_degrees() - r.declination_deg).abs();
        let i_err = (f.inclination_rad.to_degrees() - r.inclination_deg).abs();
        let f_err = (f.intensity_gauss * 1e5 - r.intensity_nt).abs() / r.intensity_nt;
        println!(
            "{:36} D {:9.4}° (Δ {:.1e}°)  I {:8.4}° (Δ {:.1e}°)  F {:8.1} nT (Δ {:.1e})",
            r.place,
            f.declination_rad.to_degrees(),
            d_err,
            f.inclination_rad.to_degrees(),
            i_err,
            f.intensity_gauss * 1e5,
            f_err
        );
        // The task's acceptance bounds …
        assert!(d_err < 0.05 && i_err < 0.05 && f_err < 0.005, "{}", r.place);
        // … and what two correct implementations of the same equations must reach.
        let ned_nt = f.ned_gauss * 1e5;
        for (ours, theirs) in ned_nt.iter().zip([r.north_nt, r.east_nt, r.down_nt]) {
            assert!(
                (ours - theirs).abs() < 1e-6 * r.intensity_nt,
                "{}: {ours} vs {theirs} nT",
                r.place
            );
        }
        worst_angle_deg = worst_angle_deg.max(d_err).max(i_err);
        worst_relative = worst_relative.max(f_err);
    }
    println!("worst angle difference {worst_angle_deg:.2e}°, worst intensity difference {worst_relative:.2e}");
}

#[test]
fn the_elements_are_consistent_with_the_vector() {
    for r in &REFERENCES {
        let f = evaluate(r);
        let b = f.ned_gauss;
        assert!((b.norm() - f.intensity_gauss).abs() < 1e-12);
        assert!((b.y.atan2(b.x) - f.declination_rad).abs() < 1e-12);
        assert!(
            (f.intensity_gauss * f.inclination_rad.sin() - b.z).abs() < 1e-9,
            "{}",
            r.place
        );
    }
}

#[test]
fn secular_variation_moves_the_field_linearly_in_time() {
    // Gauss coefficients are linear in t (report eq. 9), so the field is too: the middle of a
    // two-year span is the mean of its ends, and a year's change at CMAC is tens of nT, not zero.
    let (lat, lon) = ((-35.363261f64).to_radians(), 149.165237f64.to_radians());
    let at = |year: f64| {
        wmm::field(lat, lon, 584.0, year)
            .expect("in range")
            .ned_gauss
            * 1e5
    };
    let (start, middle, end) = (at(2026.0), at(2027.0), at(2028.0));
    assert!((middle - (start + end) / 2.0).norm() < 1e-9);
    let change_nt = (end - start).norm() / 2.0;
    assert!((5.0..500.0).contains(&change_nt), "{change_nt} nT/yr");
}

/// The simulator's field, averaged: magnetometer samples rotated to NED by the truth attitude.
struct SimulatedField {
    mean_ned_gauss: Vector3<f64>,
    samples: usize,
    lat_rad: f64,
    lon_rad: f64,
    alt_m: f64,
    unix_s: f64,
}

/// Which simulator wrote a tlog, i.e. where its magnetometer and truth live.
#[derive(Clone, Copy)]
enum Simulator {
    /// ArduPilot SITL: RAW_IMU mag (mG, body FRD), SIM_STATE truth (q1..q4 = w, x, y, z body → NED;
    /// `lat_int`/`lon_int` degE7, `alt` m above mean sea level).
    ArduPilot,
    /// PX4 SIH: HIGHRES_IMU mag (gauss, body FRD), HIL_STATE_QUATERNION truth (`attitude_quaternion`
    /// w, x, y, z body → NED; lat/lon degE7, `alt` mm above mean sea level). The recording ground
    /// station (system 255) is skipped.
    Px4,
}

/// Averages, over the records whose receive time is `window_s` (seconds after the first record),
/// each magnetometer sample rotated to NED by the latest truth attitude. Altitudes are above mean sea
/// level; the WMM needs ellipsoidal height, but the ≈ 20–30 m geoid height at these sites changes
/// the field by well under 1 nT, so MSL is used as is.
fn simulated_field(path: &str, simulator: Simulator, window_s: (f64, f64)) -> SimulatedField {
    let reader = TlogReader::open(path).unwrap_or_else(|e| panic!("{e}"));
    let (mut first_us, mut truth) = (None, None::<(UnitQuaternion<f64>, f64, f64, f64)>);
    let (mut sum, mut samples, mut unix_sum_s) = (Vector3::zeros(), 0usize, 0.0);
    let mut last = (0.0, 0.0, 0.0);
    for frame in reader {
        let t_s = (frame.rx_us - *first_us.get_or_insert(frame.rx_us)) as f64 * 1e-6;
        let q = |w: f32, x: f32, y: f32, z: f32| {
            UnitQuaternion::from_quaternion(Quaternion::new(w as f64, x as f64, y as f64, z as f64))
        };
        let deg_e7 = |v: i32| (v as f64 * 1e-7).to_radians();
        let body_gauss = match (simulator, &frame.msg) {
            (Simulator::ArduPilot, MavMessage::SIM_STATE(s)) => {
                truth = Some((
                    q(s.q1, s.q2, s.q3, s.q4),
                    deg_e7(s.lat_int),
                    deg_e7(s.lon_int),
                    s.alt as f64,
                ));
                None
            }
            (Simulator::Px4, MavMessage::HIL_STATE_QUATERNION(s)) => {
                let [w, x, y, z] = s.attitude_quaternion;
                truth = Some((
                    q(w, x, y, z),
                    deg_e7(s.lat),
                    deg_e7(s.lon),
                    s.alt as f64 * 1e-3,
                ));
                None
            }
            (Simulator::ArduPilot, MavMessage::RAW_IMU(m)) => {
                Some(Vector3::new(m.xmag as f64, m.ymag as f64, m.zmag as f64) * 1e-3)
            }
            (Simulator::Px4, MavMessage::HIGHRES_IMU(m)) if frame.header.system_id != 255 => {
                Some(Vector3::new(m.xmag as f64, m.ymag as f64, m.zmag as f64))
            }
            _ => None,
        };
        if let (Some(body), Some((q_nb, lat, lon, alt))) = (body_gauss, truth) {
            if (window_s.0..window_s.1).contains(&t_s) {
                sum += q_nb * body;
                samples += 1;
                unix_sum_s += frame.rx_us as f64 * 1e-6;
                last = (lat, lon, alt);
            }
        }
    }
    assert!(
        samples > 1000,
        "{path}: only {samples} magnetometer samples with truth"
    );
    SimulatedField {
        mean_ned_gauss: sum / samples as f64,
        samples,
        lat_rad: last.0,
        lon_rad: last.1,
        alt_m: last.2,
        unix_s: unix_sum_s / samples as f64,
    }
}

/// Declination, inclination (degrees) and intensity (gauss) of the simulator's mean field and of the
/// WMM at the same place and date, printed; returns the differences (deg, deg, relative).
fn compare_with_wmm(name: &str, sim: &SimulatedField) -> (f64, f64, f64) {
    let year = wmm::decimal_year_from_unix_seconds(sim.unix_s).expect("finite");
    let model = wmm::field(sim.lat_rad, sim.lon_rad, sim.alt_m, year).expect("in range");
    let b = sim.mean_ned_gauss;
    let declination_deg = b.y.atan2(b.x).to_degrees();
    let inclination_deg = b.z.atan2(b.x.hypot(b.y)).to_degrees();
    let d = declination_deg - model.declination_rad.to_degrees();
    let i = inclination_deg - model.inclination_rad.to_degrees();
    let f = (b.norm() - model.intensity_gauss) / model.intensity_gauss;
    println!(
        "{name}: {} samples, year {year:.3}: simulator D {declination_deg:.3}° I {inclination_deg:.3}° F {:.4} G; \
         WMM D {:.3}° I {:.3}° F {:.4} G; Δ D {d:+.3}° Δ I {i:+.3}° Δ F {:+.2} %",
        sim.samples,
        b.norm(),
        model.declination_rad.to_degrees(),
        model.inclination_rad.to_degrees(),
        model.intensity_gauss,
        f * 100.0
    );
    (d, i, f)
}

#[test]
fn ardupilot_sitl_field_at_cmac_is_the_wmm_field() {
    // On the ground before take-off (tlog seconds 10–40; in the first ~10 s the simulated compass is
    // still settling and scatters by several degrees). Flight samples are not used: over the whole
    // flight the mean comes out 0.9° further east (13.59°), which fits the 50 Hz truth quaternion,
    // placed on receipt time, lagging the 200 Hz RAW_IMU while the vehicle spins.
    let sim = simulated_field("tests/data/box.tlog", Simulator::ArduPilot, (10.0, 40.0));
    let (d, i, f) = compare_with_wmm("box.tlog (ArduPilot SITL, CMAC)", &sim);
    // Measured (simulator − WMM, 2026.949): Δ D −0.04°, Δ I +0.30°, Δ F −0.28 %; ArduPilot SITL
    // interpolates its own gridded field tables (AP_Declination), not a degree-12 synthesis.
    assert!(
        d.abs() < 0.25 && i.abs() < 0.6 && f.abs() < 0.01,
        "{d} {i} {f}"
    );
}

#[test]
fn px4_sih_field_at_montreal_is_the_wmm_field() {
    // The whole disarmed log: SIH's magnetometer noise is large (±5° of declination per sample), the mean is not.
    let sim = simulated_field(
        "tests/data/px4-static.tlog",
        Simulator::Px4,
        (0.0, f64::INFINITY),
    );
    let (d, i, f) = compare_with_wmm("px4-static.tlog (PX4 SIH, Montreal)", &sim);
    // Measured: Δ D +0.05°, Δ I +0.07°, Δ F +0.13 % (simulator − WMM, 2026.949).
    assert!(
        d.abs() < 0.5 && i.abs() < 0.5 && f.abs() < 0.01,
        "{d} {i} {f}"
    );
}
