//! A file replay spreads over threads (reading and decoding, the estimator, CSV and scoring, the
//! clock-fit pass); with an output tlog the reading stays on the estimator's thread. Both
//! arrangements must give the one-thread bytes: here at every IMU step (`--rate 0`, the most
//! estimates crossing between threads) against the one-pass in-memory replay, which runs
//! everything on the calling thread. And a CSV that cannot be written ends the replay with
//! that error instead of hanging a thread.

use mavins::config::Config;
use mavins::link::tlog::TlogReader;
use mavins::replay::{replay_file, replay_reader, ReplayError, ReplayOptions};
use mavins::report::score::score;
use std::path::{Path, PathBuf};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn opts(csv: &Path, out_tlog: Option<PathBuf>) -> ReplayOptions {
    ReplayOptions {
        csv_rate_hz: 0.0,
        csv: Some(csv.to_path_buf()),
        out_tlog,
    }
}

#[test]
fn every_thread_arrangement_gives_the_one_thread_bytes_at_every_imu_step() {
    let dir = std::env::temp_dir().join(format!("mavins-threads-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let cfg = Config::default();
    // gpsglitch: events and rejected fixes; px4-box: another autopilot's clock and stream; a
    // simulated plane: the vehicle type (HEARTBEAT.type, which switches sideslip fusion on) must
    // reach the estimator's thread too.
    let plane = dir.join("plane.tlog");
    let made = std::process::Command::new(env!("CARGO_BIN_EXE_mavins"))
        .args(["sim", "--scenario", "plane", "--duration", "120", "--tlog"])
        .arg(&plane)
        .output()
        .expect("run mavins sim");
    assert!(made.status.success(), "mavins sim: {made:?}");
    for name in ["gpsglitch.tlog", "px4-box.tlog", "plane.tlog"] {
        let data = |n: &str| {
            if n == "plane.tlog" {
                plane.clone()
            } else {
                data(n)
            }
        };
        let apart_csv = dir.join(format!("{name}.apart.csv"));
        let with_out_csv = dir.join(format!("{name}.with-out.csv"));
        let one_csv = dir.join(format!("{name}.one.csv"));
        let apart = replay_file(&data(name), &cfg, &opts(&apart_csv, None)).expect("replay");
        let out = dir.join(format!("{name}.out.tlog"));
        let with_out =
            replay_file(&data(name), &cfg, &opts(&with_out_csv, Some(out))).expect("replay");
        let bytes = std::fs::read(data(name)).expect("log");
        let one = replay_reader(
            TlogReader::new(bytes.as_slice()),
            bytes.len() as u64,
            &cfg,
            &opts(&one_csv, None),
        )
        .expect("one-thread replay");
        let one_bytes = std::fs::read(&one_csv).expect("csv");
        assert!(
            one.estimates_written > 10_000,
            "{name}: {} rows",
            one.estimates_written
        );
        let table = |r: &mavins::replay::ReplayResult| score(&r.track).map(|s| s.table());
        assert!(table(&one).is_some(), "{name}: no accuracy table");
        for (label, r, csv) in [
            ("decoding apart", &apart, &apart_csv),
            ("with an output tlog", &with_out, &with_out_csv),
        ] {
            assert!(
                std::fs::read(csv).expect("csv") == one_bytes,
                "{name} {label}: CSV differs"
            );
            assert_eq!(table(r), table(&one), "{name} {label}: accuracy table");
            assert_eq!(r.estimates_written, one.estimates_written, "{name} {label}");
            assert_eq!(
                r.counters.imu_steps, one.counters.imu_steps,
                "{name} {label}"
            );
            assert_eq!(r.events_total, one.events_total, "{name} {label}");
            assert_eq!(r.decode.imu, one.decode.imu, "{name} {label}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_csv_write_error_ends_the_replay_with_that_error() {
    let full = Path::new("/dev/full");
    if !full.exists() {
        eprintln!("no /dev/full here: nothing to test");
        return;
    }
    let cfg = Config::default();
    let res = replay_file(&data("box.tlog"), &cfg, &opts(full, None));
    match res {
        Err(ReplayError::Write { path, source }) => {
            assert_eq!(path, full);
            assert_eq!(source.kind(), std::io::ErrorKind::StorageFull, "{source}");
        }
        Err(e) => panic!("wrong error: {e}"),
        Ok(r) => panic!(
            "replay to /dev/full succeeded ({} rows)",
            r.estimates_written
        ),
    }
}
