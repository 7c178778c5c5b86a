//! `mavins replay` with several logs: `--jobs`, `--summary` JSON lines that carry the same figures
//! as the library's own replay, a failed log that fails the exit code without stopping the
//! others, clear errors for a directory or a missing file, and a log whose receive times go
//! backwards reported as such.

use mavins::config::Config;
use mavins::link::tlog::{TlogReader, TlogWriter};
use mavins::replay::{replay_file, ReplayOptions};
use mavins::report::score::score;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn mavins(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mavins"))
        .args(args)
        .env("RUST_LOG", "warn")
        .output()
        .expect("run mavins")
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mavins-batch-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir.join(name)
}

fn lines(path: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(path)
        .expect("summary")
        .lines()
        .map(|l| serde_json::from_str(l).expect("a JSON line"))
        .collect()
}

#[test]
fn a_batch_writes_one_json_line_per_log_with_the_librarys_figures() {
    let summary = temp("ok.jsonl");
    let csv_dir = temp("csv");
    let (a, b) = (data("box.tlog"), data("px4-box.tlog"));
    let out = mavins(&[
        "replay",
        a.to_str().expect("utf-8"),
        b.to_str().expect("utf-8"),
        "--jobs",
        "2",
        "--csv",
        csv_dir.to_str().expect("utf-8"),
        "--summary",
        summary.to_str().expect("utf-8"),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}");
    assert!(stdout.contains("batch: 2 logs (0 failed)"), "{stdout}");
    let got = lines(&summary);
    assert_eq!(got.len(), 2);
    for log in [&a, &b] {
        let line = got
            .iter()
            .find(|l| l["file"] == log.display().to_string())
            .unwrap_or_else(|| panic!("no line for {}", log.display()));
        assert_eq!(line["ok"], true);
        let res = replay_file(
            log,
            &Config::default(),
            &ReplayOptions {
                csv_rate_hz: 50.0,
                csv: None,
                out_tlog: None,
            },
        )
        .expect("library replay");
        let s = score(&res.track).expect("simulated log: truth");
        assert_eq!(line["imu_steps"], res.counters.imu_steps);
        assert_eq!(line["events"], res.events_total);
        // The same figures (serde_json's default float parsing may differ in the last bit).
        let same = |v: &serde_json::Value, want: f64| {
            v.as_f64()
                .is_some_and(|got| (got - want).abs() <= 1e-12 * want.abs())
        };
        let rmse = &line["score"]["rmse"]["mavins_airborne"];
        assert!(same(&rmse["horiz"], s.mavins_airborne.values[3]), "{rmse}");
        assert!(same(&rmse["yaw"], s.mavins_airborne.values[2]), "{rmse}");
        assert!(same(
            &line["score"]["mean_nees"]["position"],
            s.consistency.mean_nees[0]
        ));
        // Each log got its own CSV in the directory, as many rows as the library wrote.
        let stem = log.file_stem().expect("stem").to_string_lossy();
        let csv = std::fs::read_to_string(csv_dir.join(format!("{stem}.csv"))).expect("csv");
        assert_eq!(csv.lines().count() as u64, res.estimates_written + 1);
    }
}

#[test]
fn a_failed_log_fails_the_batch_but_not_the_others() {
    let summary = temp("failed.jsonl");
    let missing = temp("no-such.tlog");
    let out = mavins(&[
        "replay",
        data("static.tlog").to_str().expect("utf-8"),
        missing.to_str().expect("utf-8"),
        "--summary",
        summary.to_str().expect("utf-8"),
    ]);
    assert!(!out.status.success());
    let got = lines(&summary);
    assert_eq!(got.len(), 2);
    let bad: Vec<_> = got.iter().filter(|l| l["ok"] == false).collect();
    assert_eq!(bad.len(), 1);
    assert!(bad[0]["error"]
        .as_str()
        .is_some_and(|e| e.contains("no-such.tlog")));
    assert!(got
        .iter()
        .any(|l| l["ok"] == true && l["imu_steps"].as_u64() > Some(1000)));
}

#[test]
fn a_directory_or_a_missing_file_is_a_clear_error() {
    let dir = data("");
    let out = mavins(&["replay", dir.to_str().expect("utf-8")]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("is a directory"));
    let out = mavins(&["replay", "/nonexistent/x.tlog"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no such file"));
}

#[test]
fn receive_times_that_go_backwards_are_reported_not_wrapped() {
    // The first 3000 records of box.tlog restamped so that time runs backwards 1 ms a record.
    let mut w = TlogWriter::new(Vec::new());
    let frames: Vec<_> = TlogReader::open(data("box.tlog"))
        .expect("open")
        .take(3000)
        .collect();
    let t0 = frames[0].rx_us;
    for (i, f) in frames.iter().enumerate() {
        w.write_raw(t0 - 1_000 * i as u64, &f.raw)
            .expect("vec write");
    }
    let path = temp("backwards.tlog");
    std::fs::write(&path, w.into_inner()).expect("write log");
    let out = mavins(&["replay", path.to_str().expect("utf-8")]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}");
    assert!(
        stdout.contains("-3.0 s of log (receive times go backwards)"),
        "{stdout}"
    );
    assert!(!stdout.contains("18446744"), "{stdout}");
}
