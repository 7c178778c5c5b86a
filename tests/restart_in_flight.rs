//! `mavins run` killed and restarted mid-flight beside the built-in simulator: the simulated
//! copter flies its figure-eights at 4× real time over loopback UDP; the daemon is stopped with
//! SIGINT while the vehicle cruises and started again 1 s later (4 s of flight missed). The
//! restarted daemon aligns in motion and must be within 5 m of truth from 30 s after its start,
//! with truth inside its 3σ ≥ 95 % there. Its `--record` (input as received, with simulator
//! truth) is replayed through `mavins::replay` — the same pipeline, bit for bit — for scoring.

#[path = "support/window.rs"]
mod window;

use mavins::config::Config;
use mavins_sitl::{NoiseProfile, Scenario, SimConfig, Simulator, UdpOptions};
use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;
use window::{all_finite, replay_bytes, score_from};

/// Sim seconds per wall second.
const SPEEDUP: f64 = 4.0;
/// Wall time of the first daemon (sim 24 s on the ground + take-off, then cruise), s.
const FIRST_S: f64 = 18.0;
/// Wall time between stop and restart, s.
const DOWN_S: f64 = 1.0;
/// Wall time of the restarted daemon: 30 s of sim to settle plus 30 s scored.
const SECOND_S: f64 = 15.0;

fn free_udp_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .expect("a free port")
        .port()
}

fn start_daemon(ap_port: u16, gcs_port: u16, record: &Path, log: &Path) -> Child {
    Command::new(env!("CARGO_BIN_EXE_mavins"))
        .args(["run", "--autopilot", &format!("udpin:127.0.0.1:{ap_port}")])
        .args(["--gcs", &format!("udpout:127.0.0.1:{gcs_port}")])
        .arg("--record")
        .arg(record)
        .env("RUST_LOG", "info")
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(log).expect("log file"))
        .spawn()
        .expect("start mavins run")
}

fn stop(daemon: Child) {
    let pid = daemon.id().to_string();
    let killed = Command::new("kill").args(["-INT", &pid]).status();
    assert!(killed.is_ok_and(|s| s.success()), "cannot send SIGINT");
    let out = daemon.wait_with_output().expect("daemon exit");
    assert!(out.status.success(), "daemon exit status {:?}", out.status);
}

#[test]
fn a_daemon_restarted_in_flight_recovers_within_30_s() {
    let dir: PathBuf = std::env::temp_dir().join(format!("mavins-restart-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    let (ap_port, gcs_port) = (free_udp_port(), free_udp_port());
    let first = start_daemon(
        ap_port,
        gcs_port,
        &dir.join("first.tlog"),
        &dir.join("first.log"),
    );
    std::thread::sleep(Duration::from_millis(300));
    let stop_sim = Arc::new(AtomicBool::new(false));
    let sim = {
        let stop_sim = stop_sim.clone();
        std::thread::spawn(move || {
            let mut cfg = SimConfig::new(Scenario::FigureEight, 5, NoiseProfile::Realistic);
            cfg.duration_s = Some(200.0);
            let mut sim = Simulator::new(cfg).expect("valid config");
            let target: SocketAddr = ([127, 0, 0, 1], ap_port).into();
            sim.run_udp(&UdpOptions {
                target,
                bind: ([127, 0, 0, 1], 0).into(),
                speedup: SPEEDUP,
                stop: Some(stop_sim),
            })
            .expect("simulator over UDP")
        })
    };
    std::thread::sleep(Duration::from_secs_f64(FIRST_S));
    stop(first);
    std::thread::sleep(Duration::from_secs_f64(DOWN_S));
    let record = dir.join("second.tlog");
    let second = start_daemon(ap_port, gcs_port, &record, &dir.join("second.log"));
    std::thread::sleep(Duration::from_secs_f64(SECOND_S));
    stop(second);
    stop_sim.store(true, Ordering::Relaxed);
    let summary = sim.join().expect("simulator thread");
    println!(
        "simulator: {} frames sent, sim time {:.1} s",
        summary.frames_sent, summary.sim_time_s
    );

    // Replayed from memory: `replay_reader` keeps the whole track for windowed scoring.
    let bytes = std::fs::read(&record).expect("the restarted daemon's record");
    let res = replay_bytes(&bytes, &Config::default());
    for e in &res.events {
        println!("    {:.2} s {}", e.t_us as f64 * 1e-6, e.text);
    }
    assert!(
        res.events
            .iter()
            .any(|e| e.text.starts_with("aligned in motion")),
        "the restarted daemon did not align in motion"
    );
    assert!(all_finite(&res.track), "a non-finite estimate");
    let s = score_from(&res.track, res.track.truth.first().copied(), 30.0, false)
        .expect("scored after 30 s");
    println!("{}", s.table());
    assert!(s.airborne_s > 10.0, "only {:.1} s scored", s.airborne_s);
    assert!(
        s.max_horiz_airborne_m < 5.0,
        "{:.2} m from truth 30 s after the restart",
        s.max_horiz_airborne_m
    );
    for (g, c) in ["position", "velocity", "attitude"]
        .iter()
        .zip(s.consistency.within_3sigma)
    {
        assert!(c >= 0.95, "truth inside 3-sigma {:.1} % for {g}", 100.0 * c);
    }
    let _ = std::fs::remove_dir_all(&dir);
}
