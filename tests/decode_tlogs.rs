//! Decode every recorded flight in tests/data and check the samples against the figures in the
//! tests/data/README.md (rates, static means, GPS against simulator truth) and the decoder's guarantees
//! (monotonic time per stream, ground-station frames ignored).

use std::collections::HashMap;

use mavins::link::{AutopilotKind, DecodeConfig, DecodeStats, Decoder, ReadStats, TlogReader};
use mavins::sample::{Sample, SampleData, Truth};

const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data");
const FILES: [&str; 7] = [
    "box.tlog",
    "fig8.tlog",
    "gpsglitch.tlog",
    "noisy-box.tlog",
    "px4-box.tlog",
    "px4-static.tlog",
    "static.tlog",
];

struct Decoded {
    samples: Vec<Sample>,
    stats: DecodeStats,
    read: ReadStats,
    kind: Option<AutopilotKind>,
    system_id: Option<u8>,
}

fn decode(name: &str) -> Decoded {
    let path = format!("{DATA}/{name}");
    let mut reader = TlogReader::open(&path).unwrap_or_else(|e| panic!("{e}"));
    let mut dec = Decoder::new(DecodeConfig::default());
    let mut samples = Vec::new();
    for f in reader.by_ref() {
        dec.decode_into(f.rx_us, &f.header, &f.msg, &mut samples);
    }
    Decoded {
        samples,
        stats: dec.stats().clone(),
        read: reader.stats().clone(),
        kind: dec.autopilot().and_then(|a| a.kind),
        system_id: dec.autopilot().map(|a| a.system_id),
    }
}

fn kind(s: &Sample) -> &'static str {
    mavins::link::decode::kind_name(&s.data)
}

/// Rate of a sample kind from its median step in autopilot time, Hz (robust to gaps such as the
/// GPS outage before the first fix).
fn median_rate_hz(samples: &[Sample], which: &str) -> f64 {
    let t: Vec<u64> = samples
        .iter()
        .filter(|s| kind(s) == which)
        .map(|s| s.t_us)
        .collect();
    let mut steps: Vec<u64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    assert!(steps.len() > 10, "too few {which} samples");
    steps.sort_unstable();
    1e6 / steps[steps.len() / 2] as f64
}

/// Rate of a sample kind in receive (wall-clock) time, Hz.
fn rate_hz(samples: &[Sample], which: &str) -> f64 {
    let rx: Vec<u64> = samples
        .iter()
        .filter(|s| kind(s) == which)
        .map(|s| s.rx_us)
        .collect();
    assert!(rx.len() > 10, "too few {which} samples: {}", rx.len());
    let span_s = (rx[rx.len() - 1] - rx[0]) as f64 * 1e-6;
    (rx.len() - 1) as f64 / span_s
}

fn assert_between(what: &str, value: f64, lo: f64, hi: f64) {
    assert!(
        (lo..=hi).contains(&value),
        "{what} = {value}, expected in [{lo}, {hi}]"
    );
}

#[test]
fn every_tlog_decodes_with_monotonic_streams_and_no_ground_station_samples() {
    for name in FILES {
        let d = decode(name);
        assert_eq!(
            d.read.skipped_bytes, 0,
            "{name}: clean file has no skipped bytes"
        );
        assert_eq!(d.read.crc_errors, 0, "{name}");
        assert!(d.stats.imu > 10_000, "{name}: {} IMU samples", d.stats.imu);
        assert_eq!(d.stats.non_finite, 0, "{name}");
        assert_eq!(d.stats.reboots, 0, "{name}: no reboot in these flights");
        // Per stream (kind, instance): IMU strictly increasing, every other stream non-decreasing.
        let mut last: HashMap<(&str, u8), u64> = HashMap::new();
        for s in &d.samples {
            assert_ne!(s.source.system, 255, "{name}: ground-station sample leaked");
            let key = (kind(s), s.source.instance);
            if let Some(&prev) = last.get(&key) {
                if key.0 == "imu" {
                    assert!(s.t_us > prev, "{name}: IMU time {} after {prev}", s.t_us);
                } else {
                    assert!(
                        s.t_us >= prev,
                        "{name}: {key:?} time {} after {prev}",
                        s.t_us
                    );
                }
            }
            last.insert(key, s.t_us);
        }
        let px4 = name.starts_with("px4");
        let expected = if px4 {
            AutopilotKind::Px4
        } else {
            AutopilotKind::ArduPilot
        };
        assert_eq!(d.kind, Some(expected), "{name}");
        assert_eq!(
            d.system_id,
            Some(1),
            "{name}: the autopilot, not the recording station (255)"
        );
    }
}

/// How a rate is measured: over receive time, or from the median step in autopilot time.
#[derive(Clone, Copy)]
enum Rate {
    Wall,
    Median,
}

fn check_rates(name: &str, d: &Decoded, table: &[(&str, Rate, f64, f64)]) {
    for &(kind, how, lo, hi) in table {
        let r = match how {
            Rate::Wall => rate_hz(&d.samples, kind),
            Rate::Median => median_rate_hz(&d.samples, kind),
        };
        assert_between(&format!("{name} {kind} Hz"), r, lo, hi);
    }
}

#[test]
fn rates_match_the_readme() {
    // ArduPilot: RAW_IMU ~198 Hz; GPS_RAW_INT ~9.9 Hz of which new fixes 5 Hz; SCALED_PRESSURE
    // ~19.8 Hz; ATTITUDE ~49.7 Hz; SIM_STATE + SIMSTATE both ~49.7 Hz.
    let ardupilot = [
        ("imu", Rate::Wall, 190.0, 205.0),
        ("gps", Rate::Median, 4.9, 5.1),
        ("baro", Rate::Wall, 19.0, 20.5),
        ("attitude", Rate::Wall, 48.0, 51.0),
        ("truth", Rate::Wall, 95.0, 102.0),
    ];
    for name in ["box.tlog", "static.tlog", "fig8.tlog"] {
        let d = decode(name);
        check_rates(name, &d, &ardupilot);
        // Each fix arrives about twice.
        let dup_ratio = d.stats.gps_duplicates as f64 / d.stats.gps as f64;
        assert_between(&format!("{name} GPS repeats per fix"), dup_ratio, 0.8, 1.2);
    }
    // PX4: HIGHRES_IMU ~197 Hz, GPS_RAW_INT ~7.9 Hz (8 Hz receiver), SCALED_PRESSURE ~19.7 Hz,
    // HIL_STATE_QUATERNION ~98.6 Hz.
    let px4 = [
        ("imu", Rate::Wall, 190.0, 202.0),
        ("gps", Rate::Median, 7.9, 8.1),
        ("gps", Rate::Wall, 7.5, 8.2),
        ("baro", Rate::Wall, 19.0, 20.5),
        ("truth", Rate::Wall, 95.0, 100.0),
    ];
    for name in ["px4-box.tlog", "px4-static.tlog"] {
        let d = decode(name);
        check_rates(name, &d, &px4);
        assert_eq!(d.stats.gps_duplicates, 0, "{name}: PX4 sends each fix once");
        assert_eq!(
            d.stats.odometry, 0,
            "{name}: PX4's own EKF2 ODOMETRY is not a sensor"
        );
    }
}

/// Norms of accel (m/s²) and magnetic field (gauss), and pressures (Pa), in sample order.
fn static_series(d: &Decoded) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let (mut acc, mut mag, mut baro) = (Vec::new(), Vec::new(), Vec::new());
    for s in &d.samples {
        match &s.data {
            SampleData::Imu(i) => acc.push(i.accel_mps2.norm()),
            SampleData::Mag(m) => mag.push(m.field_gauss.norm()),
            SampleData::Baro(b) => baro.push(b.pressure_pa),
            _ => {}
        }
    }
    (acc, mag, baro)
}

fn mean(xs: &[f64]) -> f64 {
    xs.iter().sum::<f64>() / xs.len() as f64
}

#[test]
fn static_means_match_gravity_earth_field_and_site_pressure() {
    // tests/data/README.md: z ≈ −1001 mG at rest → 9.816 m/s²; |B| ≈ 573 mGauss; press_abs 945.03 hPa.
    let (acc, mag, baro) = static_series(&decode("static.tlog"));
    assert_between("static |accel| m/s²", mean(&acc), 9.78, 9.83);
    assert_between("static |B| gauss", mean(&mag), 0.56, 0.59);
    assert_between("static baro Pa", mean(&baro), 94_300.0, 94_700.0);

    // PX4 SIH: accel with its EKF2 bias removed; HIGHRES_IMU mag in gauss, emitted only when its
    // fields_updated bits say so (~14 Hz, not 197); site near Montreal at 32 m.
    let (acc, mag, baro) = static_series(&decode("px4-static.tlog"));
    assert_between("px4-static |accel| m/s²", mean(&acc), 9.6, 10.0);
    assert_between("px4-static |B| gauss", mean(&mag), 0.45, 0.65);
    assert!(
        mag.len() < acc.len() / 5,
        "{} mag of {} imu",
        mag.len(),
        acc.len()
    );
    assert_between("px4-static baro Pa", mean(&baro), 100_500.0, 101_300.0);
}

/// Horizontal distance between two lat/lon points (rad), m, on a sphere of the WGS-84 mean radius.
fn horizontal_m(lat1: f64, lon1: f64, lat2: f64, lon2: f64) -> f64 {
    const R: f64 = 6_371_008.8;
    let dn = (lat2 - lat1) * R;
    let de = (lon2 - lon1) * R * lat1.cos();
    dn.hypot(de)
}

#[test]
fn gps_agrees_with_simulator_truth() {
    for name in ["box.tlog", "px4-box.tlog"] {
        let d = decode(name);
        // Truth with altitude (SIM_STATE / HIL_STATE_QUATERNION), placed by receive time.
        let truth: Vec<(u64, Truth)> = d
            .samples
            .iter()
            .filter_map(|s| match &s.data {
                SampleData::Truth(t) if t.alt_msl_m.is_finite() => Some((s.rx_us, *t)),
                _ => None,
            })
            .collect();
        assert!(truth.len() > 1000, "{name}: truth samples {}", truth.len());
        let mut worst_h: f64 = 0.0;
        let mut worst_v: f64 = 0.0;
        let mut n = 0;
        for s in &d.samples {
            let SampleData::Gps(g) = &s.data else {
                continue;
            };
            if g.fix_type < 3 {
                continue;
            }
            let i = truth
                .partition_point(|(rx, _)| *rx < s.rx_us)
                .min(truth.len() - 1);
            let (rx, t) = truth[i];
            if rx.abs_diff(s.rx_us) > 50_000 {
                continue;
            }
            worst_h = worst_h.max(horizontal_m(g.lat_rad, g.lon_rad, t.lat_rad, t.lon_rad));
            worst_v = worst_v.max((g.alt_msl_m - t.alt_msl_m).abs());
            n += 1;
        }
        eprintln!(
            "{name}: {n} fixes vs truth: worst horizontal {worst_h:.2} m, vertical {worst_v:.2} m"
        );
        assert!(n > 300, "{name}: compared {n} fixes");
        // ArduPilot SITL GPS: no noise, ~80 ms lag (≤ 7 m/s × 0.2 s); PX4 SIH GPS: noise ~1 m.
        assert!(
            worst_h < 2.5,
            "{name}: GPS horizontal error up to {worst_h:.2} m"
        );
        assert!(
            worst_v < 3.0,
            "{name}: GPS vertical error up to {worst_v:.2} m"
        );
    }
}

#[test]
fn sensor_frames_from_another_system_are_ignored() {
    // px4-box holds the recorder's own frames (system 255: HEARTBEAT, SET_POSITION_TARGET_LOCAL_NED, …);
    // none is a sensor message, so replay each autopilot SCALED_PRESSURE a second time as if system 255
    // had sent it too, and check that only the autopilot's reach the output.
    let mut reader =
        TlogReader::open(format!("{DATA}/px4-box.tlog")).unwrap_or_else(|e| panic!("{e}"));
    let mut dec = Decoder::new(DecodeConfig::default());
    let mut out = Vec::new();
    let mut baro_frames = 0;
    let mut gcs_heartbeats = 0;
    for f in reader.by_ref() {
        if f.header.system_id == 255
            && matches!(
                f.msg,
                mavlink::dialects::ardupilotmega::MavMessage::HEARTBEAT(_)
            )
        {
            gcs_heartbeats += 1;
        }
        dec.decode_into(f.rx_us, &f.header, &f.msg, &mut out);
        let is_baro = matches!(
            f.msg,
            mavlink::dialects::ardupilotmega::MavMessage::SCALED_PRESSURE(_)
        );
        // Before the autopilot's first HEARTBEAT every sensor frame waits (counted apart).
        if is_baro && dec.autopilot().is_some() {
            baro_frames += 1;
            let mut spoof = f.header;
            spoof.system_id = 255;
            dec.decode_into(f.rx_us, &spoof, &f.msg, &mut out);
        }
    }
    assert!(
        gcs_heartbeats > 50,
        "the log has the ground station's heartbeats"
    );
    assert_eq!(dec.autopilot().map(|a| a.system_id), Some(1));
    assert_eq!(dec.stats().foreign, baro_frames);
    assert!(dec.stats().baro > 1000 && dec.stats().baro <= baro_frames);
    assert!(out.iter().all(|s| s.source.system == 1));
}

#[test]
fn autopilot_reboot_keeps_one_monotonic_timeline() {
    // static.tlog's first 60 s, then the whole flight again as if the autopilot had rebooted:
    // the boot clock restarts while the receive clock carries on (1 s later).
    let frames: Vec<_> = TlogReader::open(format!("{DATA}/static.tlog"))
        .unwrap_or_else(|e| panic!("{e}"))
        .collect();
    let t0 = frames[0].rx_us;
    let first: Vec<_> = frames
        .iter()
        .filter(|f| f.rx_us < t0 + 60_000_000)
        .collect();
    let shift = first[first.len() - 1].rx_us - t0 + 1_000_000;
    let mut dec = Decoder::new(DecodeConfig::default());
    let mut out = Vec::new();
    for f in &first {
        dec.decode_into(f.rx_us, &f.header, &f.msg, &mut out);
    }
    let before = out.len();
    for f in &frames {
        dec.decode_into(f.rx_us + shift, &f.header, &f.msg, &mut out);
    }
    assert_eq!(dec.stats().reboots, 1);
    let imu: Vec<u64> = out
        .iter()
        .filter(|s| matches!(s.data, SampleData::Imu(_)))
        .map(|s| s.t_us)
        .collect();
    assert!(
        imu.windows(2).all(|w| w[1] > w[0]),
        "IMU timeline not monotonic"
    );
    // After the reboot the timeline advances like the new boot clock, and the GPS (deduplicated
    // again from scratch) is on the same timeline, monotonic.
    let gps: Vec<u64> = out[before..]
        .iter()
        .filter(|s| matches!(s.data, SampleData::Gps(_)))
        .map(|s| s.t_us)
        .collect();
    assert!(gps.len() > 800, "post-reboot fixes: {}", gps.len());
    assert!(gps.windows(2).all(|w| w[1] > w[0]));
    let last_before = out[..before]
        .iter()
        .filter(|s| matches!(s.data, SampleData::Imu(_)))
        .map(|s| s.t_us)
        .max()
        .expect("IMU before the reboot");
    assert!(gps[0] > last_before);
    // Across the reboot the timeline steps by the receive-time gap (1 s plus the log's lead-in).
    let first_after = out[before..]
        .iter()
        .find(|s| matches!(s.data, SampleData::Imu(_)))
        .map(|s| s.t_us)
        .expect("IMU after the reboot");
    let step_s = (first_after - last_before) as f64 * 1e-6;
    assert!(
        (1.0..4.0).contains(&step_s),
        "timeline step across the reboot {step_s} s"
    );
    // Only the few samples between the reboot and the first post-reboot IMU sample are dropped.
    assert!(
        dec.stats().time_jumps < 20,
        "{} dropped",
        dec.stats().time_jumps
    );
}

mod fuzz {
    use super::*;
    use mavlink::dialects::ardupilotmega::{
        MavAutopilot, MavMessage, MavModeFlag, MavState, MavType, HEARTBEAT_DATA,
    };
    use mavlink::{MavHeader, MavlinkVersion, Message};
    use proptest::prelude::*;

    /// Every message id the decoder handles.
    const HANDLED: [u32; 18] = [
        27, 26, 116, 129, 105, 24, 232, 30, 33, 29, 102, 331, 106, 132, 9000, 108, 164, 115,
    ];

    fn primed(autopilot: MavAutopilot) -> Decoder {
        let mut d = Decoder::new(DecodeConfig::default());
        let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        });
        d.decode(
            0,
            &MavHeader {
                system_id: 1,
                component_id: 1,
                sequence: 0,
            },
            &hb,
        );
        d
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 2000, failure_persistence: None, ..ProptestConfig::default() })]

        /// Arbitrary payloads of every handled message never panic the decoder, and nothing
        /// non-finite reaches the output (truth may say NaN for "unknown altitude/velocity").
        #[test]
        fn random_payloads_decode_safely(
            which in 0..HANDLED.len(),
            payload in proptest::collection::vec(any::<u8>(), 0..255),
            px4 in any::<bool>(),
            component in prop_oneof![Just(1_u8), Just(197_u8)],
        ) {
            let id = HANDLED[which];
            let Ok(msg) = MavMessage::parse(MavlinkVersion::V2, id, &payload) else {
                return Ok(());
            };
            prop_assert_eq!(msg.message_id(), id);
            let ap = if px4 { MavAutopilot::MAV_AUTOPILOT_PX4 } else { MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA };
            let mut dec = primed(ap);
            let header = MavHeader { system_id: 1, component_id: component, sequence: 0 };
            for rx in [1_u64, 2] {
                for s in dec.decode(rx, &header, &msg) {
                    if !s.is_truth() {
                        let text = format!("{:?}", s.data);
                        prop_assert!(!text.contains("NaN") && !text.contains("inf"), "{}", text);
                    }
                }
            }
        }
    }
}
