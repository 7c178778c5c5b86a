//! Benchmark of `mavins run` on loopback UDP (prints figures; nothing is timed by a test).
//!
//! ```sh
//! cargo build --release --bins && target/release/daemon_latency
//! ```
//!
//! Input: the built-in simulator (`mavins-sitl`, box scenario extended to 560 s, realistic
//! noise) — RAW_IMU 200 Hz, GPS_RAW_INT, SCALED_PRESSURE, ATTITUDE, SIM_STATE, HEARTBEAT,
//! SYSTEM_TIME, one datagram per frame, into the release `mavins` binary next to this one, with
//! `[output] estimate_hz = 200` so that every IMU sample produces an estimate cycle.
//!
//! 1. Latency, lock-step: send one frame; after an IMU frame wait for the first datagram of the
//!    estimate cycle it causes (ATTITUDE_QUATERNION_COV with that IMU's `time_usec`). The time
//!    from `send_to` returning to `recv` returning is an upper bound of the daemon's
//!    arrival-to-output latency (it includes two loopback hops). Over ≥ 100 000 IMU samples.
//! 2. Load at 200 Hz: the next 30 s of the simulation paced in real time; CPU share from
//!    /proc/PID/stat (utime + stime over wall time), RSS from /proc/PID/status (VmRSS, VmHWM),
//!    and the same latency measure without lock-step.
//! 3. The same 200 Hz real-time run again beside a competing CPU load this benchmark starts
//!    itself: one busy-looping thread per core (at the daemon's own priority), so the daemon
//!    has to win the CPU back from the scheduler for every datagram.
//! 4. The daemon's own figure for the whole run (its session summary): reader task got the
//!    datagram → last output frame handed to the socket.

use std::collections::HashMap;
use std::net::UdpSocket;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use mavins::link::frame::{encode_v2, frames_in};
use mavins_sitl::{NoiseProfile, Scenario, SimConfig, Simulator};
use mavlink::dialects::ardupilotmega::MavMessage;

const LOCKSTEP_S: f64 = 530.0;
const PACED_S: f64 = 30.0;
/// Real-time runs: idle machine, then beside the competing load.
const PACED_RUNS: usize = 2;

/// One input frame: simulation time, the datagram, and the RAW_IMU time when it is one.
type Frame = (f64, Vec<u8>, Option<u64>);

fn percentiles(mut v: Vec<f64>) -> String {
    if v.is_empty() {
        return "no samples".into();
    }
    v.sort_by(f64::total_cmp);
    let p = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    format!(
        "n = {}, p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs",
        v.len(),
        p(0.5),
        p(0.99),
        v[v.len() - 1]
    )
}

/// utime + stime of a process, s (fields 14 and 15 of /proc/PID/stat, in clock ticks).
fn cpu_s(pid: u32, tick_hz: f64) -> Option<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let after = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = after.split(' ').collect();
    // `after` starts at field 3 (state): utime is field 14, stime 15.
    let ut: f64 = f.get(11)?.parse().ok()?;
    let st: f64 = f.get(12)?.parse().ok()?;
    Some((ut + st) / tick_hz)
}

fn status_kib(pid: u32, key: &str) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    s.lines()
        .find(|l| l.starts_with(key))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

fn clock_ticks() -> f64 {
    Command::new("getconf")
        .arg("CLK_TCK")
        .output()
        .ok()
        .and_then(|o| String::from_utf8_lossy(&o.stdout).trim().parse().ok())
        .unwrap_or(100.0)
}

/// The IMU time of an output datagram's ATTITUDE_QUATERNION_COV, if it is one.
fn output_time(buf: &[u8]) -> Option<u64> {
    frames_in(buf).flatten().find_map(|f| match f.msg {
        MavMessage::ATTITUDE_QUATERNION_COV(a) => Some(a.time_usec),
        _ => None,
    })
}

/// The daemon process; stopped with SIGINT (also when the benchmark bails out early).
struct Daemon(Option<Child>);

impl Daemon {
    /// SIGINT, wait, and return what it printed (the session summary).
    fn stop(&mut self) -> String {
        let Some(child) = self.0.take() else {
            return String::new();
        };
        let _ = Command::new("kill")
            .args(["-INT", &child.id().to_string()])
            .status();
        child
            .wait_with_output()
            .map(|o| String::from_utf8_lossy(&o.stdout).into_owned())
            .unwrap_or_default()
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        self.stop();
    }
}

/// Threads spinning on arithmetic until dropped: a competing CPU load.
struct BusyLoad {
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    threads: Vec<std::thread::JoinHandle<u64>>,
}

impl BusyLoad {
    fn start(n: usize) -> Self {
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let threads = (0..n)
            .map(|i| {
                let stop = stop.clone();
                std::thread::spawn(move || {
                    let mut x = i as u64 + 1;
                    while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                        for _ in 0..10_000 {
                            x = x.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
                        }
                    }
                    x
                })
            })
            .collect();
        Self { stop, threads }
    }
}

impl Drop for BusyLoad {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

/// Send `part` paced in real time; print the daemon's CPU share, RSS and the latency.
fn paced(
    label: &str,
    part: Vec<Frame>,
    sock: &UdpSocket,
    gcs: &UdpSocket,
    pid: u32,
    tick: f64,
) -> anyhow::Result<()> {
    let mut buf = vec![0_u8; 2048];
    let t_start = part.first().map_or(0.0, |f| f.0);
    gcs.set_read_timeout(Some(Duration::from_millis(200)))?;
    let sock = sock.try_clone()?;
    let (tx, rx) = std::sync::mpsc::channel::<(u64, Instant)>();
    let sender = std::thread::spawn(move || -> std::io::Result<()> {
        let start = Instant::now();
        for (t, frame, imu) in part {
            let due = start + Duration::from_secs_f64(t - t_start);
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            }
            sock.send(&frame)?;
            if let Some(t_imu) = imu {
                let _ = tx.send((t_imu, Instant::now()));
            }
        }
        Ok(())
    });
    let cpu0 = cpu_s(pid, tick);
    let wall0 = Instant::now();
    let mut sent_at = HashMap::new();
    let mut lat = Vec::new();
    let mut idle = 0;
    while idle < 5 {
        match gcs.recv(&mut buf) {
            Ok(n) => {
                idle = 0;
                let got = Instant::now();
                while let Ok((t, at)) = rx.try_recv() {
                    sent_at.insert(t, at);
                }
                if let Some(at) = output_time(&buf[..n]).and_then(|t| sent_at.remove(&t)) {
                    lat.push(got.duration_since(at).as_secs_f64() * 1e6);
                }
            }
            Err(_) => idle += 1,
        }
        if wall0.elapsed().as_secs_f64() > PACED_S + 0.5 {
            break;
        }
    }
    let wall = wall0.elapsed().as_secs_f64();
    let cpu1 = cpu_s(pid, tick);
    let _ = sender.join();
    println!("200 Hz real time, {label}:");
    if let (Some(c0), Some(c1)) = (cpu0, cpu1) {
        println!(
            "  CPU {:.2} % of one core ({:.2} s in {:.1} s)",
            100.0 * (c1 - c0) / wall,
            c1 - c0,
            wall
        );
    }
    println!(
        "  RSS {} KiB (peak {} KiB)",
        status_kib(pid, "VmRSS:").unwrap_or(0),
        status_kib(pid, "VmHWM:").unwrap_or(0)
    );
    println!(
        "  latency, IMU datagram sent → its output datagram received: {}",
        percentiles(lat)
    );
    Ok(())
}

fn main() -> anyhow::Result<()> {
    let exe = std::env::current_exe()?;
    let mavins = exe.with_file_name("mavins");
    anyhow::ensure!(
        mavins.exists(),
        "{} not found: build it first (cargo build --release --bins)",
        mavins.display()
    );
    let mut cfg = SimConfig::new(Scenario::Box, 1, NoiseProfile::Realistic);
    let total_s = LOCKSTEP_S + PACED_RUNS as f64 * PACED_S;
    cfg.duration_s = Some(total_s + 1.0);
    let mut sim = Simulator::new(cfg)?;
    let frames: Vec<Frame> = sim
        .step_until(total_s)
        .into_iter()
        .map(|(t, h, m)| {
            let imu = match &m {
                MavMessage::RAW_IMU(d) => Some(d.time_usec),
                _ => None,
            };
            let mut buf = Vec::new();
            encode_v2(&h, &m, &mut buf);
            (t, buf, imu)
        })
        .collect();

    let gcs = UdpSocket::bind("127.0.0.1:0")?;
    let ap_port = UdpSocket::bind("127.0.0.1:0")?.local_addr()?.port();
    let dir = std::env::temp_dir().join(format!("mavins-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let config = dir.join("bench.toml");
    // The simulator's IMU is not low-pass filtered ([delays] imu_ms 0), so each estimate carries the
    // time_usec of the IMU sample that produced it, which is what the latency is matched on.
    std::fs::write(
        &config,
        "[delays]\nimu_ms = 0.0\n[output]\nestimate_hz = 200.0\n[daemon]\nrequest_streams = false\nstatus_interval_s = 0.0\n",
    )?;
    let child = Command::new(&mavins)
        .args(["run", "--autopilot", &format!("udpin:127.0.0.1:{ap_port}")])
        .args(["--gcs", &format!("udpout:{}", gcs.local_addr()?)])
        .arg("--config")
        .arg(&config)
        .env("RUST_LOG", "warn")
        .stdout(Stdio::piped())
        .spawn()?;
    let pid = child.id();
    let mut daemon = Daemon(Some(child));
    std::thread::sleep(Duration::from_millis(300));
    let sock = UdpSocket::bind("127.0.0.1:0")?;
    sock.connect(("127.0.0.1", ap_port))?;
    let mut buf = vec![0_u8; 2048];

    // 1. Lock-step latency.
    gcs.set_read_timeout(Some(Duration::from_millis(20)))?;
    let mut lat = Vec::new();
    let mut split = frames.len();
    let mut aligned = false;
    for (i, (t, frame, imu)) in frames.iter().enumerate() {
        if *t > LOCKSTEP_S {
            split = i;
            break;
        }
        sock.send(frame)?;
        let sent = Instant::now();
        let Some(t_imu) = imu else { continue };
        let deadline = sent + Duration::from_millis(if aligned { 20 } else { 2 });
        while Instant::now() < deadline {
            let Ok(n) = gcs.recv(&mut buf) else { break };
            if output_time(&buf[..n]) == Some(*t_imu) {
                lat.push(sent.elapsed().as_secs_f64() * 1e6);
                aligned = true;
                break;
            }
        }
        // Drain the rest of this cycle so it is not mistaken for the next one.
        gcs.set_nonblocking(true)?;
        while gcs.recv(&mut buf).is_ok() {}
        gcs.set_nonblocking(false)?;
    }
    println!(
        "lock-step latency, input datagram sent → first output datagram received: {}",
        percentiles(lat)
    );

    // 2./3. Real time at 200 Hz: CPU, RSS, latency; then the same beside a busy CPU.
    let tick = clock_ticks();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    for run in 0..PACED_RUNS {
        let from = LOCKSTEP_S + run as f64 * PACED_S;
        let part: Vec<Frame> = frames[split..]
            .iter()
            .filter(|f| f.0 > from && f.0 <= from + PACED_S)
            .cloned()
            .collect();
        let label = if run == 0 {
            "idle machine".to_string()
        } else {
            format!("beside {cores} busy threads (one per core)")
        };
        let load = (run > 0).then(|| BusyLoad::start(cores));
        paced(&label, part, &sock, &gcs, pid, tick)?;
        drop(load);
    }
    let summary = daemon.stop();
    for line in summary
        .lines()
        .filter(|l| l.contains("latency") || l.starts_with("frames in"))
    {
        println!("daemon summary: {line}");
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}
