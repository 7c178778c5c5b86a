//! `mavins inspect` on the recorded flights (counts against pymavlink) and on a copy damaged in
//! known ways (the skipped-byte and CRC figures are exact).

#[path = "support/pymavlink.rs"]
mod pymavlink;

use std::collections::BTreeMap;
use std::process::Command;

const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data");

fn inspect(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_mavins"))
        .arg("inspect")
        .args(args)
        .env("RUST_LOG", "warn")
        .output()
        .expect("run mavins");
    assert!(
        out.status.success(),
        "mavins inspect {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The "messages" table of the text output: id → count.
fn counts_by_id(text: &str) -> BTreeMap<u32, u64> {
    let mut in_table = false;
    let mut out = BTreeMap::new();
    for line in text.lines() {
        if line.starts_with("messages") {
            in_table = true;
            continue;
        }
        if in_table && !line.starts_with("  ") {
            break;
        }
        if in_table {
            let cols: Vec<&str> = line.split_whitespace().collect();
            // NAME ID COUNT RATE Hz  (or "(unknown id)" as two words)
            let n = cols.len();
            let id: u32 = cols[n - 4].parse().expect("id column");
            let count: u64 = cols[n - 3].parse().expect("count column");
            *out.entry(id).or_insert(0) += count;
        }
    }
    out
}

/// pymavlink's per-id counts and the first-to-last receive time span (s).
fn reference(path: &str) -> (BTreeMap<u32, u64>, f64) {
    let script = r#"
import sys, collections
from pymavlink import mavutil
m = mavutil.mavlink_connection(sys.argv[1], dialect="ardupilotmega")
c = collections.Counter()
first = last = None
while True:
    msg = m.recv_match()
    if msg is None:
        break
    t = msg.get_type()
    c[int(t[8:]) if t.startswith("UNKNOWN_") else msg.get_msgId()] += 1
    first = msg._timestamp if first is None else first
    last = msg._timestamp
print("span", last - first)
for k, v in sorted(c.items()):
    print(k, v)
"#;
    let out = pymavlink::run(script, &[path]);
    let mut span = 0.0;
    let mut counts = BTreeMap::new();
    for line in out.lines() {
        let (k, v) = line.split_once(' ').expect("two columns");
        if k == "span" {
            span = v.parse().expect("span");
        } else {
            counts.insert(k.parse().expect("id"), v.parse().expect("count"));
        }
    }
    (counts, span)
}

fn field<'a>(text: &'a str, label: &str) -> &'a str {
    text.lines()
        .find_map(|l| l.strip_prefix(label))
        .unwrap_or_else(|| panic!("no {label} line in\n{text}"))
        .trim()
}

#[test]
fn recorded_flights_match_pymavlink() {
    for (name, autopilot) in [
        ("box.tlog", "ArduPilot, MAV_TYPE_QUADROTOR"),
        ("px4-box.tlog", "Px4, MAV_TYPE_QUADROTOR"),
    ] {
        let path = format!("{DATA}/{name}");
        let text = inspect(&[&path]);
        let (counts, span_s) = reference(&path);
        assert_eq!(counts_by_id(&text), counts, "{name}: per-id counts");
        let duration: f64 = field(&text, "duration")
            .trim_end_matches(" s")
            .parse()
            .expect("duration");
        assert!(
            (duration - span_s).abs() < 0.05,
            "{name}: {duration} s vs pymavlink {span_s} s"
        );
        assert!(
            field(&text, "autopilot").ends_with(autopilot),
            "{name}: {}",
            field(&text, "autopilot")
        );
        assert!(
            field(&text, "skipped").starts_with("0 bytes, 0 CRC errors"),
            "{name}"
        );
        // The rate column: RAW_IMU ~198 Hz (ArduPilot), HIGHRES_IMU ~197 Hz (PX4), per tests/data/README.md.
        let imu = if name.starts_with("px4") {
            "HIGHRES_IMU"
        } else {
            "RAW_IMU"
        };
        let line = text
            .lines()
            .find(|l| l.trim_start().starts_with(&format!("{imu} ")))
            .expect("imu line");
        let rate: f64 = line
            .split_whitespace()
            .nth(3)
            .expect("rate")
            .parse()
            .expect("rate");
        assert!((195.0..200.0).contains(&rate), "{name}: {imu} at {rate} Hz");
    }
    let px4 = inspect(&[&format!("{DATA}/px4-box.tlog")]);
    assert!(
        px4.contains("255/190"),
        "the recording station shows up as a sender"
    );
    assert!(px4.contains("MAV_TYPE_GCS"));
}

#[test]
fn damaged_copy_reports_exactly_what_was_skipped() {
    let bytes = std::fs::read(format!("{DATA}/box.tlog")).expect("box.tlog");
    // Record boundaries of the first 500 records (stamp + MAVLink 2 frame: 8 + 12 + payload length).
    let mut bounds = vec![0_usize];
    for _ in 0..500 {
        let at = bounds[bounds.len() - 1];
        bounds.push(at + 8 + 12 + usize::from(bytes[at + 9]));
    }
    let end = bounds[500];
    let rec = |i: usize| (bounds[i], bounds[i + 1]);
    // 1. 100 zero bytes between records 100 and 101; 2. one payload byte of record 300 flipped;
    // 3. the last record cut in half.
    let (r300, r300_end) = rec(300);
    let (last, last_end) = rec(499);
    let cut = last + (last_end - last) / 2;
    let mut damaged = Vec::new();
    damaged.extend_from_slice(&bytes[..bounds[101]]);
    damaged.extend_from_slice(&[0_u8; 100]);
    damaged.extend_from_slice(&bytes[bounds[101]..cut]);
    let flip_at = r300 + 8 + 10 + 100;
    damaged[flip_at] ^= 0x55;
    assert!(cut < end);
    let dir = std::env::temp_dir().join(format!("mavins-inspect-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("damaged.tlog");
    std::fs::write(&path, &damaged).expect("write damaged copy");
    let p = path.to_str().expect("utf-8 path");

    let expected_skipped = 100 + (r300_end - r300) + (cut - last);
    let json = inspect(&["--json", p]);
    for (key, value) in [
        ("frames", (500 - 2).to_string()),
        ("skipped_bytes", expected_skipped.to_string()),
        ("crc_errors", "1".to_owned()),
        ("truncated_tail", "true".to_owned()),
        ("bytes", damaged.len().to_string()),
    ] {
        let needle = format!("\"{key}\":{value},");
        assert!(json.contains(&needle), "expected {needle} in {json}");
    }
    let text = inspect(&[p]);
    assert!(
        field(&text, "skipped").starts_with(&format!("{expected_skipped} bytes, 1 CRC errors")),
        "{}",
        field(&text, "skipped")
    );
    assert!(field(&text, "skipped").ends_with("truncated tail: yes"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn missing_file_is_a_clear_error() {
    let out = Command::new(env!("CARGO_BIN_EXE_mavins"))
        .args(["inspect", "/nonexistent/flight.tlog"])
        .output()
        .expect("run mavins");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/nonexistent/flight.tlog"), "{err}");
}
