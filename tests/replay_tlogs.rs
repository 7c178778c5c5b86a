//! `mavins replay` on the recorded SITL flights, scored against simulator truth and against the
//! autopilot's own EKF in the same run (the numbers in tests/data come from real ArduCopter and
//! PX4 SITL; see docs/accuracy.md).

use mavins::config::Config;
use mavins::estimate::AidKind;
use mavins::replay::{replay_file, ReplayOptions, ReplayResult};
use mavins::report::score::{score, Score};
use std::path::PathBuf;

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn run(name: &str) -> (ReplayResult, Score) {
    let res = replay_file(
        &data(name),
        &Config::default(),
        &ReplayOptions {
            csv_rate_hz: 50.0,
            ..Default::default()
        },
    )
    .unwrap_or_else(|e| panic!("{name}: {e}"));
    let s = score(&res.track).unwrap_or_else(|| panic!("{name}: no truth"));
    println!("{name}\n{}", s.table());
    (res, s)
}

/// Columns of `Rmse::values`: roll, pitch, yaw, horiz, vert, vel_h, vel_d.
const ROLL: usize = 0;
const PITCH: usize = 1;
const YAW: usize = 2;
const HORIZ: usize = 3;
const NAMES: [&str; 7] = ["roll", "pitch", "yaw", "horiz", "vert", "vel_h", "vel_d"];

/// The accuracy targets against the autopilot's own estimate from the same log (issue 2):
/// position and velocity RMSE at or below it, attitude within 1.5× (it sees the full-rate IMU).
fn check_against_autopilot(name: &str, s: &Score) {
    let m = s.mavins_airborne.values;
    let a = s.autopilot_airborne.values;
    assert!(
        s.airborne_s > 30.0,
        "{name}: only {} s airborne",
        s.airborne_s
    );
    println!(
        "{name}: mavins / autopilot {}",
        (0..7)
            .map(|c| format!("{} {:.4}/{:.4}", NAMES[c], m[c], a[c]))
            .collect::<Vec<_>>()
            .join(", ")
    );
    for c in 0..7 {
        let limit = match c {
            ROLL | PITCH | YAW => 1.5,
            _ => 1.0,
        };
        assert!(
            m[c] <= limit * a[c],
            "{name}: {} {:.4} > {limit} x autopilot {:.4}",
            NAMES[c],
            m[c],
            a[c]
        );
    }
}

fn check_covariance_honest(name: &str, s: &Score) {
    for (g, frac) in ["position", "velocity", "attitude"]
        .iter()
        .zip(s.consistency.within_3sigma)
    {
        assert!(
            frac >= 0.95,
            "{name}: truth inside 3-sigma only {:.1} % of the airborne time for {g}",
            100.0 * frac
        );
    }
}

#[test]
fn box_beats_ekf3_with_honest_covariance() {
    let (res, s) = run("box.tlog");
    check_against_autopilot("box", &s);
    check_covariance_honest("box", &s);
    let aid = res.aid.expect("aligned");
    assert!(
        aid[AidKind::GpsPos.index()].rejected_count == 0,
        "clean GPS rejected"
    );
}

#[test]
fn fig8_beats_ekf3_with_honest_covariance() {
    let (_, s) = run("fig8.tlog");
    check_against_autopilot("fig8", &s);
    check_covariance_honest("fig8", &s);
}

#[test]
fn gps_glitches_are_rejected_and_gps_taken_back() {
    let (res, s) = run("gpsglitch.tlog");
    check_against_autopilot("gpsglitch", &s);
    check_covariance_honest("gpsglitch", &s);
    assert!(
        s.max_horiz_airborne_m < 3.0,
        "horizontal error reached {} m",
        s.max_horiz_airborne_m
    );
    // EKF3 resets onto the glitched fix: its RMSE over the flight is metres.
    assert!(s.autopilot_airborne.values[HORIZ] > 5.0);
    let aid = res.aid.expect("aligned");
    let gps = aid[AidKind::GpsPos.index()];
    // Two glitches of ~20 s at 5 Hz, each refused one consistency window (5 s) longer: ~250
    // fixes rejected, the rest fused.
    assert!(
        (150..=280).contains(&gps.rejected_count),
        "rejected {}",
        gps.rejected_count
    );
    let warned = res
        .events
        .iter()
        .filter(|e| {
            e.severity == mavins::filter::Severity::Warning && e.text.contains("GPS position")
        })
        .count();
    let back = res
        .events
        .iter()
        .filter(|e| e.text.contains("accepted again"))
        .count();
    assert_eq!((warned, back), (2, 2), "{:?}", res.events);
    assert!(gps.fused, "GPS taken back at the end");
}

#[test]
fn noisy_box_beats_ekf3_with_honest_covariance() {
    // ~1 m of time-correlated GPS error, 0.4 m baro noise, noisy IMU, wind.
    let (_, s) = run("noisy-box.tlog");
    check_against_autopilot("noisy-box", &s);
    check_covariance_honest("noisy-box", &s);
}

#[test]
fn px4_box_beats_ekf2_with_honest_covariance() {
    let (_, s) = run("px4-box.tlog");
    check_against_autopilot("px4-box", &s);
    check_covariance_honest("px4-box", &s);
}

#[test]
fn replay_is_byte_identical_twice() {
    let dir = std::env::temp_dir().join(format!("mavins-det-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let mut outs = Vec::new();
    for k in 0..2 {
        let csv = dir.join(format!("run{k}.csv"));
        let tlog = dir.join(format!("run{k}.tlog"));
        let opts = ReplayOptions {
            csv_rate_hz: 0.0,
            csv: Some(csv.clone()),
            out_tlog: Some(tlog.clone()),
        };
        replay_file(&data("box.tlog"), &Config::default(), &opts).expect("replay");
        outs.push((
            std::fs::read(&csv).expect("csv"),
            std::fs::read(&tlog).expect("tlog"),
        ));
    }
    assert!(
        outs[0].0.len() > 1_000_000,
        "CSV at every IMU step is large"
    );
    assert!(outs[0].0 == outs[1].0, "CSV differs between runs");
    assert!(outs[0].1 == outs[1].1, "output tlog differs between runs");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn damaged_tlog_replays_without_panic_and_counts_the_damage() {
    let mut bytes = std::fs::read(data("box.tlog")).expect("read");
    bytes.truncate(bytes.len() / 2 + 3); // cut mid-record
    for i in (200_000..bytes.len()).step_by(50_000) {
        bytes[i] ^= 0x5A; // corrupt a byte every 50 kB
    }
    let reader = mavins::link::tlog::TlogReader::new(std::io::Cursor::new(bytes));
    let res = mavins::replay::replay_reader(
        reader,
        0,
        &Config::default(),
        &ReplayOptions {
            csv_rate_hz: 50.0,
            ..Default::default()
        },
    )
    .expect("replay");
    assert!(res.read.truncated_tail);
    assert!(res.read.skipped_bytes > 0 && res.read.crc_errors > 0);
    assert!(
        res.counters.imu_steps > 10_000,
        "the undamaged records are all used"
    );
    assert!(score(&res.track).is_some());
}

#[test]
fn a_two_second_imu_gap_in_flight_is_bridged_and_gps_taken_back() {
    use mavins::link::tlog::{TlogReader, TlogWriter};
    use mavlink::dialects::ardupilotmega::MavMessage;
    // Drop 2 s of RAW_IMU in the middle of the box flight (other messages keep coming).
    let reader = TlogReader::open(data("box.tlog")).expect("open");
    let mut w = TlogWriter::new(Vec::new());
    let mut dropped = 0;
    for f in reader {
        if let MavMessage::RAW_IMU(m) = &f.msg {
            if (100_000_000..102_000_000).contains(&m.time_usec) {
                dropped += 1;
                continue;
            }
        }
        w.write_raw(f.rx_us, &f.raw).expect("write");
    }
    assert!(dropped > 350);
    let bytes = w.into_inner();
    let res = mavins::replay::replay_reader(
        TlogReader::new(std::io::Cursor::new(bytes)),
        0,
        &Config::default(),
        &ReplayOptions {
            csv_rate_hz: 50.0,
            ..Default::default()
        },
    )
    .expect("replay");
    assert_eq!(res.counters.imu_gaps, 1);
    let s = score(&res.track).expect("truth");
    println!("{}", s.table());
    assert!(
        s.max_horiz_airborne_m < 10.0,
        "max horizontal error {} m",
        s.max_horiz_airborne_m
    );
    assert!(
        s.mavins_airborne.values[HORIZ] < 1.0,
        "RMSE {}",
        s.mavins_airborne.values[HORIZ]
    );
    let gps = res.aid.expect("aligned")[AidKind::GpsPos.index()];
    assert!(
        gps.fused && gps.rejected_count < 20,
        "GPS taken back: {gps:?}"
    );
}
