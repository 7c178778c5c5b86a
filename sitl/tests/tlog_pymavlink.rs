//! A tlog written in fast mode is read by pymavlink (the reference MAVLink implementation) with
//! no bad data, the receipt stamps are the fake epoch + sim time + transport delay, and every
//! stream has its ArduPilot rate.

use std::collections::HashMap;
use std::process::Command;

use mavins_sitl::{NoiseProfile, Scenario, SimConfig, Simulator, DEFAULT_EPOCH_US};

const READER: &str = r#"
import os, sys
os.environ['MAVLINK20'] = '1'
from pymavlink import mavutil
m = mavutil.mavlink_connection(sys.argv[1], dialect='ardupilotmega')
counts, gps, first, last, simlat = {}, set(), None, None, None
while True:
    msg = m.recv_match()
    if msg is None:
        break
    t = msg.get_type()
    counts[t] = counts.get(t, 0) + 1
    first = msg._timestamp if first is None else first
    last = msg._timestamp
    if t == 'GPS_RAW_INT':
        gps.add(msg.time_usec)
    if t == 'SIM_STATE' and simlat is None:
        simlat = (msg.lat_int, msg.lon_int, msg.lat)
for k, v in sorted(counts.items()):
    print('count', k, v)
print('gpsfixes', len(gps))
print('first', repr(first))
print('last', repr(last))
print('simlat', *simlat)
"#;

fn python_with_pymavlink() {
    let has = || {
        Command::new("python3")
            .args(["-c", "import pymavlink"])
            .status()
            .is_ok_and(|s| s.success())
    };
    if !has() {
        let _ = Command::new("python3")
            .args(["-m", "pip", "install", "--quiet", "pymavlink"])
            .status();
    }
    assert!(
        has(),
        "python3 with pymavlink is needed (python3 -m pip install pymavlink)"
    );
}

#[test]
fn pymavlink_reads_the_tlog_with_ardupilot_rates() {
    python_with_pymavlink();
    let dir = std::env::temp_dir().join(format!("mavins-sitl-tlog-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("box.tlog");
    let mut cfg = SimConfig::new(Scenario::Box, 9, NoiseProfile::Realistic);
    cfg.duration_s = Some(100.0);
    cfg.transport_delay_s = 0.02;
    let mut sim = Simulator::new(cfg).expect("cfg");
    let summary = sim.write_tlog(&path).expect("write tlog");
    let out = Command::new("python3")
        .args(["-c", READER])
        .arg(&path)
        .output()
        .expect("run python3");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let mut counts: HashMap<String, f64> = HashMap::new();
    let mut values: HashMap<String, Vec<String>> = HashMap::new();
    for line in text.lines() {
        let w: Vec<&str> = line.split_whitespace().collect();
        match w.as_slice() {
            ["count", name, n] => {
                counts.insert(name.to_string(), n.parse().expect("count"));
            }
            [key, rest @ ..] => {
                values.insert(
                    key.to_string(),
                    rest.iter().map(|s| s.to_string()).collect(),
                );
            }
            [] => {}
        }
    }
    let total: f64 = counts.values().sum();
    assert_eq!(
        total as u64, summary.frames,
        "pymavlink decoded every frame: {counts:?}"
    );
    assert!(!counts.contains_key("BAD_DATA"));
    let num = |k: &str| -> f64 { values[k][0].parse().expect("number") };
    let first = num("first");
    assert!(
        (first - (DEFAULT_EPOCH_US as f64 * 1e-6 + 0.02)).abs() < 1e-5,
        "first stamp {first}"
    );
    let span = num("last") - first;
    assert!((span - 100.0).abs() < 0.01, "{span}");
    for (name, hz) in [
        ("RAW_IMU", 200.0),
        ("ATTITUDE", 50.0),
        ("SIM_STATE", 50.0),
        ("SCALED_PRESSURE", 20.0),
        ("GPS_RAW_INT", 10.0),
        ("HEARTBEAT", 1.0),
        ("SYSTEM_TIME", 1.0),
    ] {
        let rate = counts.get(name).copied().unwrap_or(0.0) / span;
        println!("{name:16} {rate:7.2} Hz (ArduPilot {hz} Hz)");
        assert!((rate / hz - 1.0).abs() < 0.02, "{name}: {rate} Hz");
    }
    assert!(
        (num("gpsfixes") / span - 5.0).abs() < 0.05,
        "new GPS fixes at 5 Hz"
    );
    // SIM_STATE position: lat_int degE7, and the float lat holds degE7 too (ArduPilot quirk).
    let truth = sim.truth_at(0.0);
    let lat_e7 = (truth.lat_rad.to_degrees() * 1e7).round();
    assert_eq!(num("simlat"), lat_e7);
    let lat_float: f64 = values["simlat"][2].parse().expect("float lat");
    assert!((lat_float - lat_e7).abs() < 100.0, "{lat_float}");
    std::fs::remove_dir_all(&dir).ok();
}
