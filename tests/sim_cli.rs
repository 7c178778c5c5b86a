//! `mavins sim` end to end: the binary flies the simulated vehicle over loopback UDP at a high
//! speedup, and pymavlink (the reference MAVLink implementation) listens on the ground-station
//! port. What it decodes is checked against the simulator's exact truth, computed here from the
//! same flight definition.

#[path = "support/pymavlink.rs"]
mod pymavlink;

use mavins_sitl::{
    CompassErrors, DragModel, NoiseProfile, Scenario, SimConfig, Simulator, TimeWindow, WindConfig,
};
use nalgebra::{Quaternion, UnitQuaternion};
use std::collections::HashMap;
use std::net::UdpSocket;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const LISTENER: &str = r#"
import sys, time
from pymavlink import mavutil
port, secs, ready = int(sys.argv[1]), float(sys.argv[2]), sys.argv[3]
m = mavutil.mavlink_connection('udpin:127.0.0.1:%d' % port, dialect='ardupilotmega')
open(ready, 'w').close()
counts, sources = {}, set()
end, last = time.time() + secs, None
while time.time() < end:
    msg = m.recv_match(blocking=True, timeout=0.5)
    if msg is None:
        if last is not None and time.time() - last > 3.0:
            break
        continue
    last = time.time()
    t = msg.get_type()
    counts[t] = counts.get(t, 0) + 1
    if t == 'BAD_DATA':
        continue
    sources.add((msg.get_srcSystem(), msg.get_srcComponent()))
    if t == 'ATTITUDE_QUATERNION_COV' and counts[t] % 10 == 0:
        print('ATT', msg.time_usec, *msg.q, *msg.covariance)
    if t == 'STATUSTEXT':
        print('TEXT', msg.text)
    if t == 'GLOBAL_POSITION_INT_COV' and counts[t] % 10 == 0:
        print('POS', msg.time_usec, msg.lat, msg.lon, msg.alt, msg.covariance[0], msg.covariance[7])
for k, v in sorted(counts.items()):
    print('COUNT', k, v)
for s, c in sorted(sources):
    print('SRC', s, c)
"#;

/// The live flight and the CPU-heavy comparison do not run at the same time: on a 2-core machine
/// a starved receiver would lose datagrams and the message counts would measure the load.
static HEAVY: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn free_udp_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .expect("a free port")
        .port()
}

/// `mavins sim ARGS --gcs udpout:127.0.0.1:PORT` with its output captured.
fn spawn_sim(args: &[&str], gcs_port: u16) -> Child {
    Command::new(env!("CARGO_BIN_EXE_mavins"))
        .arg("sim")
        .args(args)
        .args(["--gcs", &format!("udpout:127.0.0.1:{gcs_port}")])
        .env("RUST_LOG", "warn")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("mavins runs")
}

fn numbers(fields: &[&str]) -> Vec<f64> {
    fields
        .iter()
        .map(|f| f.parse::<f64>().unwrap_or(f64::NAN))
        .collect()
}

#[test]
fn sim_streams_estimates_that_pymavlink_decodes_and_truth_confirms() {
    let _heavy = HEAVY.lock().unwrap_or_else(|e| e.into_inner());
    let duration_s = 40.0;
    let port = free_udp_port();
    // The listener (until the stream has been quiet for 3 s, at most 30 s) signals with a file
    // once its socket is bound; at 10x a late listener would miss seconds of flight.
    let ready = std::env::temp_dir().join(format!(
        "mavins-sim-cli-{}-{port}.ready",
        std::process::id()
    ));
    let _ = std::fs::remove_file(&ready);
    let ready_arg = ready.to_string_lossy().into_owned();
    let listener = std::thread::spawn(move || {
        pymavlink::run(LISTENER, &[&port.to_string(), "30", &ready_arg])
    });
    let t0 = Instant::now();
    while !ready.exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "the pymavlink listener did not start"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = std::fs::remove_file(&ready);
    let duration = duration_s.to_string();
    let child = spawn_sim(
        &[
            "--scenario",
            "box",
            "--seed",
            "5",
            "--speedup",
            "10",
            "--duration",
            &duration,
        ],
        port,
    );
    let heard = listener.join().expect("listener thread");
    let out = child.wait_with_output().expect("mavins exits");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "mavins sim failed: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");

    // The terminal: one error line per sim second after alignment, then the summary.
    let lines = stdout
        .lines()
        .filter(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            f.len() >= 7 && numbers(&f[..7]).iter().all(|v| v.is_finite())
        })
        .count();
    assert!(
        lines as f64 >= duration_s - 3.0,
        "{lines} error lines:\n{stdout}"
    );
    assert!(stdout.contains("RMSE against truth"), "{stdout}");

    let mut counts = HashMap::new();
    let mut sources = Vec::new();
    let (mut att, mut pos, mut texts) = (Vec::new(), Vec::new(), Vec::new());
    for l in heard.lines() {
        let f: Vec<&str> = l.split_whitespace().collect();
        match f.first().copied() {
            Some("COUNT") if f.len() == 3 => {
                counts.insert(f[1].to_string(), f[2].parse::<u64>().unwrap_or(0));
            }
            Some("SRC") if f.len() == 3 => sources.push((f[1].to_string(), f[2].to_string())),
            Some("ATT") => att.push(numbers(&f[1..])),
            Some("POS") => pos.push(numbers(&f[1..])),
            Some("TEXT") => texts.push(f[1..].join(" ")),
            _ => {}
        }
    }
    println!("pymavlink heard: {counts:?} from {sources:?}");
    let n = |k: &str| counts.get(k).copied().unwrap_or(0);
    // 50 Hz on the autopilot clock from alignment (~1 s) on.
    let expected = 50.0 * (duration_s - 2.0);
    for k in [
        "ATTITUDE_QUATERNION_COV",
        "GLOBAL_POSITION_INT_COV",
        "LOCAL_POSITION_NED_COV",
        "ODOMETRY",
    ] {
        assert!(
            n(k) as f64 >= 0.9 * expected,
            "{k}: {} messages, expected ≈ {expected}",
            n(k)
        );
    }
    assert!(
        n("ESTIMATOR_STATUS") >= 100,
        "ESTIMATOR_STATUS {}",
        n("ESTIMATOR_STATUS")
    );
    assert!(
        n("HEARTBEAT") as f64 >= 0.5 * duration_s / 10.0,
        "HEARTBEAT {}",
        n("HEARTBEAT")
    );
    assert!(
        texts.iter().any(|t| t.starts_with("mavins: aligned")),
        "STATUSTEXT: {texts:?}"
    );
    assert_eq!(n("BAD_DATA"), 0, "pymavlink rejected frames");
    assert!(
        sources.iter().all(|(s, c)| s == "1" && c == "191"),
        "{sources:?}"
    );

    // Independent check of the content: exact truth of the same flight at each message's time.
    let mut cfg = SimConfig::new(Scenario::Box, 5, NoiseProfile::Realistic);
    cfg.duration_s = Some(duration_s);
    let sim = Simulator::new(cfg).expect("simulator");
    let mut worst_att = 0.0_f64;
    for a in &att {
        assert_eq!(a.len(), 14, "{a:?}");
        let t = sim.truth_at(a[0] * 1e-6);
        let q = UnitQuaternion::from_quaternion(Quaternion::new(a[1], a[2], a[3], a[4]));
        assert!((Quaternion::new(a[1], a[2], a[3], a[4]).norm() - 1.0).abs() < 1e-3);
        worst_att = worst_att.max(t.q_nb.angle_to(&q).to_degrees());
        // Roll variance (rad²), first element of the row-major 3×3: finite and positive.
        assert!(a[5].is_finite() && a[5] > 0.0, "{a:?}");
    }
    let mut worst_pos = 0.0_f64;
    for p in &pos {
        let t = sim.truth_at(p[0] * 1e-6);
        let dn = (p[1] * 1e-7 - t.lat_rad.to_degrees()).to_radians() * 6.357e6;
        let de = (p[2] * 1e-7 - t.lon_rad.to_degrees()).to_radians() * 6.378e6 * t.lat_rad.cos();
        worst_pos = worst_pos.max(dn.hypot(de));
        assert!(
            (p[3] * 1e-3 - t.alt_msl_m).abs() < 5.0,
            "alt {} vs {}",
            p[3] * 1e-3,
            t.alt_msl_m
        );
        assert!(p[4] > 0.0 && p[5] > 0.0, "position variances {p:?}");
    }
    println!(
        "{} attitude and {} position messages checked: worst attitude error {worst_att:.2}°, horizontal {worst_pos:.2} m",
        att.len(),
        pos.len()
    );
    assert!(att.len() > 100 && pos.len() > 100);
    assert!(worst_att < 5.0, "attitude error {worst_att:.2}°");
    assert!(worst_pos < 5.0, "horizontal error {worst_pos:.2} m");
}

#[test]
fn ctrl_c_stops_the_flight_cleanly() {
    let port = free_udp_port();
    let child = spawn_sim(&["--scenario", "fig8", "--speedup", "2"], port);
    std::thread::sleep(Duration::from_secs(3));
    let killed = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(killed.success());
    let t0 = Instant::now();
    let out = child.wait_with_output().expect("mavins exits");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    println!("{stdout}");
    assert!(t0.elapsed() < Duration::from_secs(5), "slow to stop");
    assert!(out.status.success(), "{stderr}");
    assert!(stdout.contains("(stopped)"), "{stdout}");
    assert!(stdout.contains("RMSE against truth"), "{stdout}");
}

#[test]
fn bad_options_are_errors_not_panics() {
    for args in [
        vec!["sim", "--speedup", "0"],
        vec!["sim", "--speedup", "NaN", "--duration", "5"],
        vec!["sim", "--duration", "-3"],
        vec!["sim", "--udpout", "127.0.0.1:9"],
        vec!["sim", "--gcs", "udpout:nonsense"],
        vec!["sim", "--wind", "-5", "--duration", "1"],
        vec!["sim", "--wind", "5,0,1,9", "--duration", "1"],
        vec!["sim", "--drag", "1,2", "--duration", "1"],
        vec!["sim", "--compass", "shiny", "--duration", "1"],
        vec![
            "sim",
            "--report-every",
            "0",
            "--duration",
            "1",
            "--speedup",
            "100",
        ],
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_mavins"))
            .args(&args)
            .output()
            .expect("mavins runs");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} succeeded");
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        assert!(!stderr.trim().is_empty(), "{args:?}: no message");
    }
}

/// `mavins sim ARGS` to completion; its standard output (fails on a non-zero exit).
fn sim_ok(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_mavins"))
        .arg("sim")
        .args(args)
        .output()
        .expect("mavins runs");
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn fast_mode_and_the_comparison_table() {
    let _heavy = HEAVY.lock().unwrap_or_else(|e| e.into_inner());
    let dir = std::env::temp_dir().join(format!("mavins-sim-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let tlog = dir.join("box.tlog");
    let tlog_arg = tlog.to_string_lossy().into_owned();
    let stdout = sim_ok(&["--scenario", "box", "--duration", "60", "--tlog", &tlog_arg]);
    assert!(stdout.contains("RMSE against truth"), "{stdout}");
    // 60 s of 200 Hz RAW_IMU alone is 12 000 frames of ≥ 30 bytes.
    let len = std::fs::metadata(&tlog).map(|m| m.len()).unwrap_or(0);
    assert!(len > 12_000 * 30, "tlog of {len} bytes");
    let _ = std::fs::remove_dir_all(&dir);

    let stdout = sim_ok(&["--compare", "--seeds", "1", "--duration", "90"]);
    println!("{stdout}");
    // | scenario | filter | runs | roll | pitch | yaw | horiz | vert | vel_h | ...
    let rows: Vec<Vec<String>> = stdout
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| scenario"))
        .map(|l| l.split('|').map(|c| c.trim().to_string()).collect())
        .collect();
    assert_eq!(rows.len(), 9, "{stdout}");
    let value = |scenario: &str, filter: &str, col: usize| -> f64 {
        rows.iter()
            .find(|r| r[1] == scenario && r[2] == filter)
            .and_then(|r| r.get(col + 1))
            .and_then(|c| c.parse().ok())
            .unwrap_or_else(|| panic!("no {scenario} {filter} column {col}: {stdout}"))
    };
    for scenario in ["box", "fig8", "plane"] {
        let horiz = ["eskf", "reset", "ins"].map(|f| value(scenario, f, 6));
        let vel = ["eskf", "reset", "ins"].map(|f| value(scenario, f, 8));
        // Fig. 6.21 beats Fig. 6.20, which beats no aiding, in position; the reset scheme's
        // velocity is as unaided as the INS's.
        assert!(
            horiz[0] < horiz[1] && horiz[1] < horiz[2],
            "{scenario}: horizontal {horiz:?}"
        );
        assert!(vel[0] < 0.5 * vel[1], "{scenario}: velocity {vel:?}");
    }
}

#[test]
fn wind_gps_loss_and_compass_flags_fly_the_configured_vehicle() {
    let _heavy = HEAVY.lock().unwrap_or_else(|e| e.into_inner());
    let dir = std::env::temp_dir().join(format!("mavins-sim-wind-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let tlog = dir.join("box-wind.tlog");
    let tlog_arg = tlog.to_string_lossy().into_owned();
    let stdout = sim_ok(&[
        "--scenario",
        "box",
        "--wind",
        "5",
        "--gps-loss",
        "60,80",
        "--compass",
        "real",
        "--duration",
        "100",
        "--tlog",
        &tlog_arg,
    ]);
    assert!(stdout.contains("RMSE against truth"), "{stdout}");
    // The file is exactly what the simulator writes for that configuration …
    let mut cfg = SimConfig::new(Scenario::Box, 1, NoiseProfile::Realistic);
    cfg.duration_s = Some(100.0);
    cfg.sensors = cfg.sensors.with_compass(CompassErrors::Real);
    cfg.wind = Some(WindConfig {
        speed_mps: 5.0,
        ..WindConfig::default()
    });
    cfg.drag = Some(DragModel::default());
    cfg.faults.gps_loss.push(TimeWindow {
        start_s: 60.0,
        end_s: 80.0,
    });
    let expected = dir.join("expected.tlog");
    Simulator::new(cfg.clone())
        .and_then(|mut s| s.write_tlog(&expected))
        .expect("simulated");
    let read = |p: &std::path::Path| std::fs::read(p).unwrap_or_default();
    assert!(!read(&tlog).is_empty());
    assert!(
        read(&tlog) == read(&expected),
        "tlog differs from the configured flight"
    );
    // … and the wind really is in it: the calm flight's file differs.
    cfg.wind = None;
    cfg.drag = None;
    Simulator::new(cfg)
        .and_then(|mut s| s.write_tlog(&expected))
        .expect("simulated");
    assert!(read(&tlog) != read(&expected), "--wind changed nothing");
    let _ = std::fs::remove_dir_all(&dir);
}
