//! A replay's memory does not grow with the log: a one-hour simulated flight (made here with the
//! built-in simulator) replays with a CSV and a full accuracy table in at most 16 MiB peak RSS,
//! and within 2 MiB of what a six-minute flight of the same kind needs.

#[path = "support/peak_rss.rs"]
mod peak_rss;

use mavins_sitl::scenario::Scenario;
use mavins_sitl::sensors::NoiseProfile;
use mavins_sitl::simulator::{SimConfig, Simulator};
use std::path::{Path, PathBuf};
use std::process::Command;

fn make_log(dir: &Path, name: &str, duration_s: f64) -> PathBuf {
    let mut cfg = SimConfig::new(Scenario::FigureEight, 3, NoiseProfile::Realistic);
    cfg.duration_s = Some(duration_s);
    let path = dir.join(name);
    let s = Simulator::new(cfg)
        .expect("sim config")
        .write_tlog(&path)
        .expect("write tlog");
    assert!(s.frames > 0);
    path
}

/// Replay `log` with a CSV as a child process: (stdout, peak RSS KiB, CPU s).
fn replay(log: &Path, csv: &Path) -> (String, u64, f64) {
    let out = peak_rss::run_with_peak_rss(
        Command::new(env!("CARGO_BIN_EXE_mavins"))
            .arg("replay")
            .arg(log)
            .arg("--csv")
            .arg(csv)
            .env("RUST_LOG", "warn"),
    );
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.code == Some(0),
        "replay failed: {stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    (stdout, out.peak_rss_kib, out.cpu_s)
}

#[test]
fn an_hour_long_log_replays_in_constant_memory() {
    let dir = std::env::temp_dir().join(format!("mavins-constmem-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let short = make_log(&dir, "six-minutes.tlog", 360.0);
    let hour = make_log(&dir, "hour.tlog", 3600.0);
    let (short_out, short_rss, _) = replay(&short, &dir.join("short.csv"));
    let (hour_out, hour_rss, hour_cpu) = replay(&hour, &dir.join("hour.csv"));
    let rows = |p: &str| {
        std::fs::read_to_string(dir.join(p))
            .expect("csv")
            .lines()
            .count()
    };
    // 50 Hz rows over the hour (the header line aside): the whole flight was replayed.
    assert!(rows("hour.csv") > 50 * 3500, "{} rows", rows("hour.csv"));
    for out in [&short_out, &hour_out] {
        assert!(out.contains("mavins airborne"), "no accuracy table:\n{out}");
    }
    eprintln!(
        "peak RSS: six minutes {short_rss} KiB, one hour {hour_rss} KiB (its CPU time {hour_cpu:.2} s)"
    );
    assert!(hour_rss <= 16 * 1024, "one hour: {hour_rss} KiB");
    assert!(
        hour_rss <= short_rss + 2 * 1024,
        "memory grows with the log: {short_rss} KiB for 6 min, {hour_rss} KiB for 1 h"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
