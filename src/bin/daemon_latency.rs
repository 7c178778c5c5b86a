//! Benchmark of `mavins run` on loopback UDP (prints figures; nothing is timed by a test).
//!
//! ```sh
//! cargo build --release --bins && target/release/daemon_latency
//! MAVINS_BASELINE=/path/to/other/mavins target/release/daemon_latency   # + the same on another build
//! ```
//!
//! Input: the built-in simulator (`mavins-sitl`, box scenario, realistic noise) — RAW_IMU 200 Hz,
//! GPS_RAW_INT, SCALED_PRESSURE, ATTITUDE, SIM_STATE, HEARTBEAT, SYSTEM_TIME, one datagram per
//! frame, into the release `mavins` binary next to this one, with `[output] estimate_hz = 200` so
//! that every IMU sample produces an estimate cycle.
//!
//! Each binary runs twice (one daemon process per run, each from the start of the flight):
//!
//! - ordinary priority: (1) lock-step — send one frame; after an IMU frame wait for the first
//!   datagram of the estimate cycle it causes (ATTITUDE_QUATERNION_COV with that IMU's
//!   `time_usec`); the time from `send` returning to `recv` returning is an upper bound of the
//!   daemon's arrival-to-output latency (two loopback hops included), over ≥ 100 000 IMU samples.
//!   (2) 30 s paced in real time at 200 Hz: CPU share from /proc/PID/stat (utime + stime over
//!   wall time), RSS from /proc/PID/status (VmRSS, VmHWM), and the same latency without lock-step.
//!   (3) the same 200 Hz run beside a competing CPU load this benchmark starts itself: one
//!   busy-looping thread per core at the daemon's own priority.
//! - real-time (when the kernel allows `SCHED_FIFO`): the daemon with `--realtime-priority 10`
//!   (a baseline without that option under `chrt -f 10`), the bench's own sender and receiver at
//!   the same priority; a short lock-step warm-up (lock, align), then the 200 Hz run with no extra
//!   load and beside the same busy threads.
//!
//! Every run ends with the daemon's own figure from its session summary (reader got the datagram
//! → last output frame handed to the socket). With `MAVINS_BASELINE`, both binaries run in the
//! same command, alternating (baseline ordinary, this build ordinary, baseline real-time, this
//! build real-time), and a table of ratios baseline / this build closes the output.
#[path = "support/stopped_child.rs"]
mod stopped_child;
use std::collections::HashMap;
use std::net::UdpSocket;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use stopped_child::StoppedChild;

use mavins::daemon::realtime;
use mavins::link::frame::{encode_v2, frames_in};
use mavins_sitl::{NoiseProfile, Scenario, SimConfig, Simulator};
use mavlink::dialects::ardupilotmega::MavMessage;

/// Lock-step part of the ordinary run, simulated seconds (≥ 100 000 IMU samples at 200 Hz).
const LOCKSTEP_S: f64 = 530.0;
/// Each real-time part, s.
const PACED_S: f64 = 30.0;
/// Lock-step warm-up of the real-time run (autopilot lock, alignment, first fixes), s.
const WARMUP_S: f64 = 30.0;
/// `SCHED_FIFO` priority of the real-time run: ArduPilot's Linux I/O threads
/// (AP_HAL_Linux/Scheduler.cpp APM_LINUX_IO_PRIORITY), below its main loop (12).
const RT_PRIORITY: u32 = 10;
/// After alignment, this many IMU frames in a row without their estimate: the daemon has stopped
/// answering and the run is abandoned (rather than waiting 20 ms per sample for ever).
const MAX_UNANSWERED: usize = 400;

/// One input frame: simulation time, the datagram, and the RAW_IMU time when it is one.
type Frame = (f64, Vec<u8>, Option<u64>);

/// p50 / p99 / max of one measure, µs.
#[derive(Debug, Clone, Copy, Default)]
struct Figures {
    n: usize,
    p50: f64,
    p99: f64,
    max: f64,
}

fn figures(mut v: Vec<f64>) -> Figures {
    if v.is_empty() {
        return Figures::default();
    }
    v.sort_by(f64::total_cmp);
    let p = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    Figures {
        n: v.len(),
        p50: p(0.5),
        p99: p(0.99),
        max: v[v.len() - 1],
    }
}

impl std::fmt::Display for Figures {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.n == 0 {
            return write!(f, "no samples");
        }
        write!(
            f,
            "n = {}, p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs",
            self.n, self.p50, self.p99, self.max
        )
    }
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

/// Threads spinning on arithmetic until dropped: a competing CPU load. Created at the bench's
/// ordinary priority and started later (a thread inherits its creator's policy, and the
/// real-time run's probe is SCHED_FIFO).
struct BusyLoad {
    stop: Arc<AtomicBool>,
    go: Arc<AtomicBool>,
    threads: Vec<std::thread::JoinHandle<u64>>,
}

impl BusyLoad {
    fn paused(n: usize) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let go = Arc::new(AtomicBool::new(false));
        let threads = (0..n)
            .map(|i| {
                let (stop, go) = (stop.clone(), go.clone());
                std::thread::spawn(move || {
                    while !go.load(Ordering::Relaxed) && !stop.load(Ordering::Relaxed) {
                        std::thread::sleep(Duration::from_millis(1));
                    }
                    let mut x = i as u64 + 1;
                    while !stop.load(Ordering::Relaxed) {
                        for _ in 0..10_000 {
                            x = x.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
                        }
                    }
                    x
                })
            })
            .collect();
        Self { stop, go, threads }
    }

    fn start(n: usize) -> Self {
        let load = Self::paused(n);
        load.go();
        load
    }

    fn go(&self) {
        self.go.store(true, Ordering::Relaxed);
    }
}

impl Drop for BusyLoad {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

/// The sockets of one daemon run and the process's id.
struct Rig {
    sock: UdpSocket,
    gcs: UdpSocket,
    pid: u32,
    tick: f64,
    /// The bench's own sender and receiver run under SCHED_FIFO too.
    rt_probe: bool,
}

/// One real-time part's figures.
#[derive(Debug, Clone, Copy, Default)]
struct Paced {
    cpu_pct: f64,
    rss_kib: u64,
    hwm_kib: u64,
    lat: Figures,
}

/// Send `part` paced in real time; measure the daemon's CPU share, RSS and the latency.
fn paced(rig: &Rig, part: Vec<Frame>) -> anyhow::Result<Paced> {
    let mut buf = vec![0_u8; 2048];
    let t_start = part.first().map_or(0.0, |f| f.0);
    rig.gcs.set_read_timeout(Some(Duration::from_millis(200)))?;
    let sock = rig.sock.try_clone()?;
    let rt = rig.rt_probe;
    let (tx, rx) = std::sync::mpsc::channel::<(u64, Instant)>();
    let sender = std::thread::spawn(move || -> std::io::Result<()> {
        if rt {
            // Inherited from the probe thread already; said again in case it was not.
            let _ = realtime::set_fifo(RT_PRIORITY);
        }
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
    let cpu0 = cpu_s(rig.pid, rig.tick);
    let wall0 = Instant::now();
    let mut sent_at = HashMap::new();
    let mut lat = Vec::new();
    let mut idle = 0;
    while idle < 5 {
        match rig.gcs.recv(&mut buf) {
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
    let cpu1 = cpu_s(rig.pid, rig.tick);
    let _ = sender.join();
    Ok(Paced {
        cpu_pct: match (cpu0, cpu1) {
            (Some(c0), Some(c1)) => 100.0 * (c1 - c0) / wall,
            _ => f64::NAN,
        },
        rss_kib: status_kib(rig.pid, "VmRSS:").unwrap_or(0),
        hwm_kib: status_kib(rig.pid, "VmHWM:").unwrap_or(0),
        lat: figures(lat),
    })
}

/// Lock-step over `frames`: latency of each IMU frame to the first datagram of its estimate.
fn lockstep(rig: &Rig, frames: &[Frame]) -> anyhow::Result<Figures> {
    let mut buf = vec![0_u8; 2048];
    let mut lat = Vec::new();
    let mut aligned = false;
    let mut unanswered = 0;
    for (_, frame, imu) in frames {
        rig.sock.send(frame)?;
        let sent = Instant::now();
        let Some(t_imu) = imu else { continue };
        // Before the first estimate there is nothing to wait for: a short look keeps the warm-up
        // (autopilot lock: two HEARTBEATs within the liveness timeout) quick.
        let deadline = sent + Duration::from_millis(if aligned { 20 } else { 1 });
        let mut answered = false;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                break;
            }
            rig.gcs.set_read_timeout(Some(left))?;
            let Ok(n) = rig.gcs.recv(&mut buf) else {
                break;
            };
            if output_time(&buf[..n]) == Some(*t_imu) {
                lat.push(sent.elapsed().as_secs_f64() * 1e6);
                aligned = true;
                answered = true;
                break;
            }
        }
        unanswered = if answered { 0 } else { unanswered + 1 };
        anyhow::ensure!(
            !aligned || unanswered < MAX_UNANSWERED,
            "the daemon stopped answering ({MAX_UNANSWERED} IMU frames in a row without an estimate)"
        );
        // Drain the rest of this cycle so it is not mistaken for the next one.
        rig.gcs.set_nonblocking(true)?;
        while rig.gcs.recv(&mut buf).is_ok() {}
        rig.gcs.set_nonblocking(false)?;
    }
    Ok(figures(lat))
}

/// Which binary, and how it is started.
struct Build<'a> {
    label: &'a str,
    exe: &'a Path,
    /// Has `mavins run --realtime-priority` (else `chrt -f` is used for the real-time run).
    realtime_flag: bool,
}

/// Figures of one binary.
#[derive(Debug, Default)]
struct Results {
    lockstep: Figures,
    idle: Paced,
    busy: Paced,
    rt_idle: Option<Paced>,
    rt_busy: Option<Paced>,
}

fn start_daemon(build: &Build, rt: bool, config: &Path) -> anyhow::Result<(StoppedChild, Rig)> {
    let gcs = UdpSocket::bind("127.0.0.1:0")?;
    let ap_port = UdpSocket::bind("127.0.0.1:0")?.local_addr()?.port();
    let mut cmd = if rt && !build.realtime_flag {
        let mut c = Command::new("chrt");
        c.args(["-f", &RT_PRIORITY.to_string()]).arg(build.exe);
        c
    } else {
        Command::new(build.exe)
    };
    cmd.args(["run", "--autopilot", &format!("udpin:127.0.0.1:{ap_port}")])
        .args(["--gcs", &format!("udpout:{}", gcs.local_addr()?)])
        .arg("--config")
        .arg(config);
    if rt && build.realtime_flag {
        cmd.args(["--realtime-priority", &RT_PRIORITY.to_string()]);
    }
    let child = cmd
        .env(
            "RUST_LOG",
            std::env::var("MAVINS_BENCH_LOG").unwrap_or_else(|_| "warn".into()),
        )
        .stdout(Stdio::piped())
        .spawn()?;
    let pid = child.id();
    let daemon = StoppedChild(Some(child));
    std::thread::sleep(Duration::from_millis(300));
    let sock = UdpSocket::bind("127.0.0.1:0")?;
    sock.connect(("127.0.0.1", ap_port))?;
    Ok((
        daemon,
        Rig {
            sock,
            gcs,
            pid,
            tick: clock_ticks(),
            rt_probe: rt,
        },
    ))
}

fn part(frames: &[Frame], from: f64, to: f64) -> Vec<Frame> {
    frames
        .iter()
        .filter(|f| f.0 > from && f.0 <= to)
        .cloned()
        .collect()
}

fn print_paced(label: &str, p: &Paced) {
    println!("  200 Hz real time, {label}:");
    println!(
        "    CPU {:.2} % of one core, RSS {} KiB (peak {} KiB)",
        p.cpu_pct, p.rss_kib, p.hwm_kib
    );
    println!(
        "    latency, IMU datagram sent → its output datagram received: {}",
        p.lat
    );
}

fn own_lines(summary: &str) -> Vec<String> {
    summary
        .lines()
        .filter(|l| l.contains("latency") || l.starts_with("frames in"))
        .map(str::to_string)
        .collect()
}

/// Print the heading of one run; returns the number of busy threads to start (one per core).
fn heading(build: &Build, what: &str) -> usize {
    println!("== {}, {what} ({})", build.label, build.exe.display());
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// The ordinary-priority run of one binary: lock-step, 200 Hz, 200 Hz beside the busy threads.
fn measure_ordinary(
    build: &Build,
    frames: &[Frame],
    config: &Path,
    r: &mut Results,
) -> anyhow::Result<()> {
    let cores = heading(build, "ordinary priority");
    {
        let (mut daemon, rig) = start_daemon(build, false, config)?;
        r.lockstep = lockstep(&rig, &part(frames, f64::NEG_INFINITY, LOCKSTEP_S))?;
        println!(
            "  lock-step, input datagram sent → first output datagram received: {}",
            r.lockstep
        );
        r.idle = paced(&rig, part(frames, LOCKSTEP_S, LOCKSTEP_S + PACED_S))?;
        print_paced("no extra load", &r.idle);
        let load = BusyLoad::start(cores);
        r.busy = paced(
            &rig,
            part(frames, LOCKSTEP_S + PACED_S, LOCKSTEP_S + 2.0 * PACED_S),
        )?;
        drop(load);
        print_paced(&format!("beside {cores} busy threads"), &r.busy);
        for l in own_lines(&daemon.stop()) {
            println!("  daemon summary: {l}");
        }
    }
    Ok(())
}

/// The SCHED_FIFO run of one binary: warm-up, 200 Hz, 200 Hz beside the busy threads.
fn measure_rt(
    build: &Build,
    frames: &[Frame],
    config: &Path,
    r: &mut Results,
) -> anyhow::Result<()> {
    let cores = heading(build, &format!("SCHED_FIFO {RT_PRIORITY}"));
    {
        let load = BusyLoad::paused(cores);
        // Started from this ordinary thread: the daemon's policy is its own doing (a child
        // inherits its parent thread's policy).
        let (mut daemon, rig) = start_daemon(build, true, config)?;
        // The probe (lock-step, receiver, and the sender it spawns) on a SCHED_FIFO thread of
        // its own, so that the bench is not what the busy threads delay.
        let run = std::thread::scope(|s| {
            s.spawn(|| -> anyhow::Result<(Figures, Paced, Paced, String)> {
                realtime::set_fifo(RT_PRIORITY)?;
                let warm = lockstep(&rig, &part(frames, f64::NEG_INFINITY, WARMUP_S))?;
                let idle = paced(&rig, part(frames, WARMUP_S, WARMUP_S + PACED_S))?;
                load.go();
                let busy = paced(
                    &rig,
                    part(frames, WARMUP_S + PACED_S, WARMUP_S + 2.0 * PACED_S),
                )?;
                Ok((warm, idle, busy, daemon.stop()))
            })
            .join()
        });
        drop(load);
        let (warm, idle, busy, summary) =
            run.map_err(|_| anyhow::anyhow!("real-time run panicked"))??;
        println!("  SCHED_FIFO {RT_PRIORITY}: lock-step warm-up ({WARMUP_S} s): {warm}");
        print_paced(
            &format!("no extra load, daemon and probe at SCHED_FIFO {RT_PRIORITY}"),
            &idle,
        );
        print_paced(
            &format!("beside {cores} busy threads, daemon and probe at SCHED_FIFO {RT_PRIORITY}"),
            &busy,
        );
        r.rt_idle = Some(idle);
        r.rt_busy = Some(busy);
        for l in own_lines(&summary) {
            println!("  daemon summary (SCHED_FIFO run): {l}");
        }
    }
    Ok(())
}

fn ratio(base: f64, new: f64) -> String {
    if base > 0.0 && new > 0.0 {
        format!("{:.2}×", base / new)
    } else {
        "–".into()
    }
}

fn compare(base: &Results, new: &Results) {
    println!("== baseline / this build (above 1: this build is faster)");
    println!("| measure | p50 | p99 | max |");
    println!("| --- | --- | --- | --- |");
    let row = |name: &str, b: &Figures, n: &Figures| {
        println!(
            "| {name} | {} | {} | {} |",
            ratio(b.p50, n.p50),
            ratio(b.p99, n.p99),
            ratio(b.max, n.max)
        );
    };
    row("lock-step", &base.lockstep, &new.lockstep);
    row("200 Hz, no extra load", &base.idle.lat, &new.idle.lat);
    row("200 Hz, busy threads", &base.busy.lat, &new.busy.lat);
    if let (Some(b), Some(n)) = (&base.rt_idle, &new.rt_idle) {
        row("200 Hz, no extra load, SCHED_FIFO", &b.lat, &n.lat);
    }
    if let (Some(b), Some(n)) = (&base.rt_busy, &new.rt_busy) {
        row("200 Hz, busy threads, SCHED_FIFO", &b.lat, &n.lat);
    }
    println!(
        "CPU at 200 Hz: {:.2} % → {:.2} % of one core; RSS {} → {} KiB",
        base.idle.cpu_pct, new.idle.cpu_pct, base.idle.rss_kib, new.idle.rss_kib
    );
}

fn main() -> anyhow::Result<()> {
    let exe = std::env::current_exe()?;
    let mavins = exe.with_file_name("mavins");
    anyhow::ensure!(
        mavins.exists(),
        "{} not found: build it first (cargo build --release --bins)",
        mavins.display()
    );
    let baseline = std::env::var_os("MAVINS_BASELINE").map(PathBuf::from);
    if let Some(b) = &baseline {
        anyhow::ensure!(b.exists(), "MAVINS_BASELINE {} not found", b.display());
    }
    let mut cfg = SimConfig::new(Scenario::Box, 1, NoiseProfile::Realistic);
    let total_s = LOCKSTEP_S.max(WARMUP_S) + 2.0 * PACED_S;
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

    let dir = std::env::temp_dir().join(format!("mavins-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let config = dir.join("bench.toml");
    // The simulator's IMU is not low-pass filtered ([delays] imu_ms 0), so each estimate carries the
    // time_usec of the IMU sample that produced it, which is what the latency is matched on.
    std::fs::write(
        &config,
        "[delays]\nimu_ms = 0.0\n[output]\nestimate_hz = 200.0\n[daemon]\nrequest_streams = false\nstatus_interval_s = 0.0\n",
    )?;
    // May this process (and so the daemon it starts) take SCHED_FIFO? Asked on a scratch thread.
    let rt_ok = std::thread::spawn(|| realtime::set_fifo(RT_PRIORITY))
        .join()
        .is_ok_and(|r| r.is_ok());
    if !rt_ok {
        println!("SCHED_FIFO not permitted here (needs CAP_SYS_NICE or root): no real-time run");
    }
    let this = Build {
        label: "this build",
        exe: &mavins,
        realtime_flag: true,
    };
    let base = baseline.as_deref().map(|exe| Build {
        label: "baseline",
        exe,
        realtime_flag: false,
    });
    // Baseline and this build alternate part by part, so that both see the machine's load alike.
    let (mut rb, mut rn) = (Results::default(), Results::default());
    if let Some(b) = &base {
        measure_ordinary(b, &frames, &config, &mut rb)?;
    }
    measure_ordinary(&this, &frames, &config, &mut rn)?;
    if rt_ok {
        if let Some(b) = &base {
            measure_rt(b, &frames, &config, &mut rb)?;
        }
        measure_rt(&this, &frames, &config, &mut rn)?;
    }
    if base.is_some() {
        compare(&rb, &rn);
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}
