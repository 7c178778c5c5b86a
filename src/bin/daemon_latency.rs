//! Benchmark of `mavins run` on loopback UDP (prints figures; nothing is timed by a test).
//!
//! ```sh
//! cargo build --release --bins && target/release/daemon_latency
//! MAVINS_BASELINE=/path/to/other/mavins target/release/daemon_latency   # + the same on another build
//! MAVINS_BASELINE_OPTIONS=1 ...   # the baseline has --busy-poll etc. too: run it in every mode
//! MAVINS_BENCH_SHORT=1 target/release/daemon_latency                    # a ~3 min version
//! MAVINS_BENCH_MODES=realtime,realtime-busy-poll ...   # only these modes (also `ordinary`, `busy-poll`)
//! MAVINS_BENCH_GCS_POLL=1 ...   # the ground station polls instead of sleeping (nobody to wake)
//! ```
//!
//! Input: the built-in simulator (`mavins-sitl`, box scenario, realistic noise) — RAW_IMU 200 Hz,
//! GPS_RAW_INT, SCALED_PRESSURE, ATTITUDE, SIM_STATE, HEARTBEAT, SYSTEM_TIME, one datagram per
//! frame, into the release `mavins` binary next to this one, with `[output] estimate_hz = 200` so
//! that every IMU sample produces an estimate cycle.
//!
//! Each binary runs in several modes (see [`modes`]): this build at the ordinary priority, with
//! `--busy-poll`, with `--realtime-priority` (SCHED_FIFO), and with both (+ `--cpu`, the last
//! CPU); a baseline at the ordinary priority and under `chrt -f` (every mode with
//! `MAVINS_BASELINE_OPTIONS=1`). The first mode starts with a lock-step part in a daemon of its
//! own: send one frame; after an IMU frame wait for the first datagram of the estimate cycle it
//! causes (ATTITUDE_QUATERNION_COV with that IMU's `time_usec`), over ≥ 100 000 IMU samples.
//! Then every mode runs two more daemons, each from the start of the flight paced in real time
//! at 200 Hz: a warm-up (lock, alignment), then 30 s measured — once with no extra load, once
//! beside a competing CPU load this benchmark starts itself (one busy-looping thread per core,
//! at the ordinary priority). Under SCHED_FIFO the bench's own sender and receiver are
//! SCHED_FIFO too.
//!
//! Figures, per part, all from kernel stamps (`CLOCK_REALTIME`, one clock for both):
//! - **daemon receive → send**: from the kernel's transmit stamp of the IMU datagram on the
//!   bench's autopilot socket (`SO_TIMESTAMPING`, software, [`tx_stamp`]: taken as the loopback
//!   device hands the datagram to the receive path, ≈ 2 µs before the daemon's socket has it) to
//!   the kernel's receive stamp (`SO_TIMESTAMPNS`) of its estimate's datagram on the bench's
//!   ground-station socket, taken inside the daemon's `sendto` as the datagram enters loopback's
//!   receive path, before the bench's receiver is woken. So: the daemon's wake-up, work and
//!   own part of the send; not the bench's send, not the bench's wake-up;
//! - **the bench's own send**: its `send()` called → the transmit stamp (the bench's way into the
//!   kernel, after its sleep; not the daemon's);
//! - **the bench's `send()` called → the estimate's receive stamp**: the two above together;
//! - **round trip**: `send()` called → the bench's `recv` returned (adds the bench's wake-up);
//! - **sender lateness**: how far behind its 200 Hz schedule the bench's sender sent;
//! - CPU share from /proc/PID/stat (utime + stime over wall time), RSS from /proc/PID/status.
//!
//! Every daemon's own figures from its session summary follow (its kernel arrival stamp → last
//! output frame handed to the socket, i.e. its `sendto` returned — on loopback that includes
//! the ground station's receive path and wake-up —, over its whole session, warm-up included,
//! and the stages: wake-up, hand-over, work, send; with `--busy-poll`, what spinning did). With
//! `MAVINS_BASELINE`, both binaries run in the same command, alternating, and a table of ratios
//! baseline / this build closes the output.
#[path = "support/proc_status.rs"]
mod proc_status;
#[path = "support/stopped_child.rs"]
mod stopped_child;
#[path = "support/tx_stamp.rs"]
mod tx_stamp;
use std::collections::HashMap;
use std::net::UdpSocket;
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime};
use stopped_child::StoppedChild;

use mavins::daemon::{realtime, stamp};
use mavins::link::frame::{encode_v2, frames_in};
use mavins_sitl::{NoiseProfile, Scenario, SimConfig, Simulator};
use mavlink::dialects::ardupilotmega::MavMessage;

/// Part lengths, simulated s.
#[derive(Debug, Clone, Copy)]
struct Lengths {
    /// Lock-step part of the first mode (≥ 100 000 IMU samples at 200 Hz in full).
    lockstep_s: f64,
    /// Each paced part.
    paced_s: f64,
    /// Paced warm-up before each measured paced part (autopilot lock, alignment, first fixes).
    warmup_s: f64,
}

const FULL: Lengths = Lengths {
    lockstep_s: 530.0,
    paced_s: 30.0,
    warmup_s: 8.0,
};
/// `MAVINS_BENCH_SHORT=1`: for development, the same runs shortened.
const SHORT: Lengths = Lengths {
    lockstep_s: 60.0,
    paced_s: 8.0,
    warmup_s: 8.0,
};
/// `SCHED_FIFO` priority of the real-time modes: ArduPilot's Linux I/O threads
/// (AP_HAL_Linux/Scheduler.cpp APM_LINUX_IO_PRIORITY), below its main loop (12).
const RT_PRIORITY: u32 = 10;
/// `--busy-poll` of the spinning modes, µs: the spin window opens this long before each IMU
/// datagram is due, more than the p99 of the bench sender's jitter (≈ 150–350 µs here) and of
/// a SCHED_FIFO timer wake-up on this 2-vCPU guest (≈ 150 µs).
const BUSY_POLL_US: u32 = 500;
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
    /// The bench's autopilot socket, with kernel transmit stamps on ([`tx_stamp`]).
    sock: UdpSocket,
    /// Datagrams sent on `sock` so far: the number of the next one's transmit stamp.
    sends: AtomicU32,
    /// The ground-station socket, with kernel receive stamps on.
    gcs: UdpSocket,
    pid: u32,
    tick: f64,
    /// The bench's own sender and receiver run under SCHED_FIFO too.
    rt_probe: bool,
    /// `MAVINS_BENCH_GCS_POLL=1`: the ground-station receiver polls (non-blocking `recvmsg` in
    /// a loop, at the ordinary priority) instead of sleeping in `recvmsg`.
    gcs_poll: bool,
}

/// `MAVINS_BENCH_GCS_POLL=1`: the bench's ground station polls instead of sleeping, so that no
/// receiver is waiting on its socket and the daemon's `sendto` has nobody to wake.
fn gcs_poll() -> bool {
    std::env::var_os("MAVINS_BENCH_GCS_POLL").is_some_and(|v| v != "0")
}

/// The calling thread at the ordinary priority (`SCHED_OTHER`, sched_setscheduler(2)).
fn set_ordinary() {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: `param` is a live, initialised sched_param; pid 0 is the calling thread.
    unsafe {
        libc::sched_setscheduler(0, libc::SCHED_OTHER, &param);
    }
}

/// One output datagram: its IMU time (when it carries an estimate), the kernel's receive stamp
/// and when `recv` returned.
struct Output {
    t_imu: Option<u64>,
    stamp: Option<SystemTime>,
    got: Instant,
}

fn recv_output(gcs: &UdpSocket, buf: &mut [u8]) -> std::io::Result<Output> {
    let (n, _, stamp) = stamp::recv_from(gcs.as_raw_fd(), buf, false)?;
    let got = Instant::now();
    Ok(Output {
        t_imu: output_time(&buf[..n]),
        stamp,
        got,
    })
}

/// `later − earlier` of two kernel stamps, µs (negative if `later` is before `earlier`).
fn stamp_us(earlier: SystemTime, later: SystemTime) -> f64 {
    match later.duration_since(earlier) {
        Ok(d) => d.as_secs_f64() * 1e6,
        Err(e) => -e.duration().as_secs_f64() * 1e6,
    }
}

/// One IMU datagram the bench sent: when `send` was called (both clocks) and the kernel's
/// transmit stamp of the datagram (none if the kernel did not give one).
struct Sent {
    t_imu: u64,
    at: Instant,
    at_wall: SystemTime,
    tx: Option<SystemTime>,
}

/// The figures of IMU datagrams matched with their estimates' first datagrams.
#[derive(Debug, Clone, Copy, Default)]
struct Matched {
    /// The IMU datagram's transmit stamp → its estimate's receive stamp on the ground-station
    /// socket: the daemon's receive → send, kernel stamps at both ends.
    daemon: Figures,
    /// The bench's `send` called → its IMU datagram's transmit stamp (the bench's own path into
    /// the kernel, not the daemon's).
    bench_send: Figures,
    /// The bench's `send` called → the estimate's receive stamp (the two above together).
    from_send_call: Figures,
    /// The bench's `send` called → the bench's `recv` returned (adds the bench's wake-up).
    round_trip: Figures,
    /// IMU datagrams without a transmit stamp (left out of `daemon` and `bench_send`).
    unstamped: usize,
}

fn matched(sent: &[Sent], outputs: &[Output]) -> Matched {
    let mut first: HashMap<u64, &Output> = HashMap::new();
    for o in outputs {
        if let Some(t) = o.t_imu {
            first.entry(t).or_insert(o);
        }
    }
    let (mut daemon, mut bench_send, mut from_call, mut round_trip) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut unstamped = 0;
    for s in sent {
        let Some(o) = first.get(&s.t_imu) else {
            continue;
        };
        round_trip.push(o.got.saturating_duration_since(s.at).as_secs_f64() * 1e6);
        let Some(rx) = o.stamp else { continue };
        from_call.push(stamp_us(s.at_wall, rx));
        match s.tx {
            Some(tx) => {
                daemon.push(stamp_us(tx, rx));
                bench_send.push(stamp_us(s.at_wall, tx));
            }
            None => unstamped += 1,
        }
    }
    Matched {
        daemon: figures(daemon),
        bench_send: figures(bench_send),
        from_send_call: figures(from_call),
        round_trip: figures(round_trip),
        unstamped,
    }
}

/// The transmit stamps queued on the bench's autopilot socket, by send number; also empties its
/// receive queue (the daemon's HEARTBEATs to the autopilot link), whose fill would otherwise
/// crowd the stamps out of the socket's memory.
fn drain_stamps(sock: &UdpSocket, stamps: &mut HashMap<u32, SystemTime>) {
    let mut got = Vec::new();
    tx_stamp::drain(sock.as_raw_fd(), &mut got);
    stamps.extend(got);
    let mut buf = [0_u8; 512];
    while stamp::recv_from(sock.as_raw_fd(), &mut buf, true).is_ok() {}
}

/// One paced part's figures.
#[derive(Debug, Clone, Copy, Default)]
struct Paced {
    cpu_pct: f64,
    rss_kib: u64,
    hwm_kib: u64,
    /// IMU datagrams sent.
    imu_sent: usize,
    latency: Matched,
    /// Sender behind its schedule.
    late: Figures,
    /// The daemon's thread during the part: times it was preempted (involuntary context
    /// switches) and moved between CPUs.
    preempted: Option<u64>,
    migrated: Option<u64>,
}

/// (involuntary context switches, migrations) of the daemon's thread so far.
fn sched_counts(pid: u32) -> (Option<u64>, Option<u64>) {
    (
        proc_status::status_number(Some(pid), "nonvoluntary_ctxt_switches"),
        proc_status::migrations(pid),
    )
}

/// Send `part` paced in real time; measure the daemon's CPU share, RSS and the latencies.
fn paced(rig: &Rig, part: Vec<Frame>, length_s: f64) -> anyhow::Result<Paced> {
    let mut buf = vec![0_u8; 2048];
    let t_start = part.first().map_or(0.0, |f| f.0);
    let imu_sent = part.iter().filter(|f| f.2.is_some()).count();
    rig.gcs.set_read_timeout(Some(Duration::from_millis(200)))?;
    let sock = rig.sock.try_clone()?;
    let rt = rig.rt_probe;
    let first_send = rig.sends.load(Ordering::Relaxed);
    let sender = std::thread::spawn(move || -> std::io::Result<(Vec<Sent>, Vec<f64>, u32)> {
        if rt {
            // Inherited from the probe thread already; said again in case it was not.
            let _ = realtime::set_fifo(RT_PRIORITY);
        }
        let (mut late, mut sent, mut ids) = (Vec::new(), Vec::new(), Vec::new());
        let mut stamps = HashMap::new();
        let mut n = first_send;
        let start = Instant::now();
        for (t, frame, imu) in part {
            let due = start + Duration::from_secs_f64(t - t_start);
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            }
            // The stamps of the previous datagrams, read now rather than right after their
            // send, while the daemon may still be at work.
            drain_stamps(&sock, &mut stamps);
            let at_wall = SystemTime::now();
            let at = Instant::now();
            sock.send(&frame)?;
            if let Some(t_imu) = imu {
                late.push(at.saturating_duration_since(due).as_secs_f64() * 1e6);
                ids.push(n);
                sent.push(Sent {
                    t_imu,
                    at,
                    at_wall,
                    tx: None,
                });
            }
            n = n.wrapping_add(1);
        }
        std::thread::sleep(Duration::from_millis(20));
        drain_stamps(&sock, &mut stamps);
        for (s, id) in sent.iter_mut().zip(ids) {
            s.tx = stamps.get(&id).copied();
        }
        Ok((sent, late, n))
    });
    let cpu0 = cpu_s(rig.pid, rig.tick);
    let sched0 = sched_counts(rig.pid);
    let wall0 = Instant::now();
    let mut outputs = Vec::new();
    if rig.gcs_poll {
        // Polling at a real-time priority would starve the bench's sender on this CPU.
        set_ordinary();
        rig.gcs.set_nonblocking(true)?;
    }
    let mut last = Instant::now();
    loop {
        match recv_output(&rig.gcs, &mut buf) {
            Ok(o) => {
                last = o.got;
                outputs.push(o);
            }
            Err(e) if rig.gcs_poll && e.kind() == std::io::ErrorKind::WouldBlock => {
                if sender.is_finished() && last.elapsed() > Duration::from_millis(200) {
                    break;
                }
                std::hint::spin_loop();
            }
            // A 200 ms silence once the sender is done: the part is over.
            Err(_) if sender.is_finished() => break,
            Err(_) => {}
        }
        if wall0.elapsed().as_secs_f64() > length_s + 1.0 {
            break;
        }
    }
    if rig.gcs_poll {
        rig.gcs.set_nonblocking(false)?;
        if rig.rt_probe {
            realtime::set_fifo(RT_PRIORITY)?;
        }
    }
    let wall = wall0.elapsed().as_secs_f64();
    let cpu1 = cpu_s(rig.pid, rig.tick);
    let sched1 = sched_counts(rig.pid);
    let (sent, late) = match sender.join() {
        Ok(Ok((s, l, n))) => {
            rig.sends.store(n, Ordering::Relaxed);
            (s, l)
        }
        _ => anyhow::bail!("the bench's sender failed"),
    };
    Ok(Paced {
        cpu_pct: match (cpu0, cpu1) {
            (Some(c0), Some(c1)) => 100.0 * (c1 - c0) / wall,
            _ => f64::NAN,
        },
        rss_kib: proc_status::status_kib(Some(rig.pid), "VmRSS").unwrap_or(0),
        hwm_kib: proc_status::status_kib(Some(rig.pid), "VmHWM").unwrap_or(0),
        imu_sent,
        latency: matched(&sent, &outputs),
        late: figures(late),
        preempted: sched0.0.zip(sched1.0).map(|(a, b)| b.saturating_sub(a)),
        migrated: sched0.1.zip(sched1.1).map(|(a, b)| b.saturating_sub(a)),
    })
}

/// Lock-step over `frames`: latency of each IMU frame to the first datagram of its estimate
/// (kernel stamps, as in [`paced`]).
fn lockstep(rig: &Rig, frames: &[Frame]) -> anyhow::Result<Matched> {
    let mut buf = vec![0_u8; 2048];
    let (mut sent, mut outputs, mut ids) = (Vec::new(), Vec::new(), Vec::new());
    let mut stamps = HashMap::new();
    let mut aligned = false;
    let mut unanswered = 0;
    for (_, frame, imu) in frames {
        let at_wall = SystemTime::now();
        let at = Instant::now();
        rig.sock.send(frame)?;
        let id = rig.sends.fetch_add(1, Ordering::Relaxed);
        let Some(t_imu) = imu else { continue };
        ids.push(id);
        sent.push(Sent {
            t_imu: *t_imu,
            at,
            at_wall,
            tx: None,
        });
        // Before the first estimate there is nothing to wait for: a short look keeps the warm-up
        // (autopilot lock: two HEARTBEATs within the liveness timeout) quick.
        let deadline = at + Duration::from_millis(if aligned { 20 } else { 1 });
        let mut answered = false;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                break;
            }
            rig.gcs.set_read_timeout(Some(left))?;
            let Ok(o) = recv_output(&rig.gcs, &mut buf) else {
                break;
            };
            if o.t_imu == Some(*t_imu) {
                outputs.push(o);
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
        drain_stamps(&rig.sock, &mut stamps);
    }
    std::thread::sleep(Duration::from_millis(20));
    drain_stamps(&rig.sock, &mut stamps);
    for (s, id) in sent.iter_mut().zip(ids) {
        s.tx = stamps.get(&id).copied();
    }
    // Only the outputs matched above count: a late one is another cycle's.
    Ok(matched(&sent, &outputs))
}

/// Which binary, and how it is started.
struct Build<'a> {
    label: &'a str,
    exe: &'a Path,
    /// Has `mavins run --realtime-priority`, `--busy-poll`, `--cpu` (else `chrt -f` is used for
    /// the real-time mode, and the other options are not run).
    options: bool,
}

/// How one daemon is run.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Mode {
    realtime: bool,
    busy_poll: bool,
    /// `--cpu` (with busy polling under SCHED_FIFO: the last CPU).
    cpu: Option<usize>,
    /// Starts with the long lock-step part (the first mode).
    long_lockstep: bool,
}

impl std::fmt::Display for Mode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.realtime {
            write!(f, "SCHED_FIFO {RT_PRIORITY}")?;
        } else {
            write!(f, "ordinary priority")?;
        }
        if self.busy_poll {
            write!(f, ", --busy-poll {BUSY_POLL_US}")?;
        }
        if let Some(c) = self.cpu {
            write!(f, ", --cpu {c}")?;
        }
        Ok(())
    }
}

impl Mode {
    /// The mode's name in `MAVINS_BENCH_MODES` (a comma-separated list runs those modes only).
    fn key(&self) -> &'static str {
        match (self.realtime, self.busy_poll) {
            (false, false) => "ordinary",
            (false, true) => "busy-poll",
            (true, false) => "realtime",
            (true, true) => "realtime-busy-poll",
        }
    }
}

/// The modes a build is run in, in order (a baseline: the first and third only).
fn modes(cores: usize, rt_ok: bool) -> Vec<Mode> {
    let m = |realtime, busy_poll, cpu, long_lockstep| Mode {
        realtime,
        busy_poll,
        cpu,
        long_lockstep,
    };
    let mut v = vec![m(false, false, None, true), m(false, true, None, false)];
    if rt_ok {
        v.push(m(true, false, None, false));
        v.push(m(true, true, (cores > 1).then(|| cores - 1), false));
    }
    v
}

/// Figures of one mode.
#[derive(Debug, Default, Clone)]
struct Results {
    lockstep: Matched,
    idle: Paced,
    busy: Paced,
}

fn start_daemon(build: &Build, mode: &Mode, config: &Path) -> anyhow::Result<(StoppedChild, Rig)> {
    let gcs = UdpSocket::bind("127.0.0.1:0")?;
    anyhow::ensure!(
        stamp::enable(gcs.as_raw_fd()),
        "kernel receive timestamps (SO_TIMESTAMPNS) refused"
    );
    let ap_port = UdpSocket::bind("127.0.0.1:0")?.local_addr()?.port();
    let mut cmd = if mode.realtime && !build.options {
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
    if build.options {
        if mode.realtime {
            cmd.args(["--realtime-priority", &RT_PRIORITY.to_string()]);
        }
        if mode.busy_poll {
            cmd.args(["--busy-poll", &BUSY_POLL_US.to_string()]);
        }
        if let Some(c) = mode.cpu {
            cmd.args(["--cpu", &c.to_string()]);
        }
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
    tx_stamp::enable(sock.as_raw_fd()).map_err(|e| {
        anyhow::anyhow!("kernel transmit timestamps (SO_TIMESTAMPING) refused: {e}")
    })?;
    Ok((
        daemon,
        Rig {
            sock,
            sends: AtomicU32::new(0),
            gcs,
            pid,
            tick: clock_ticks(),
            rt_probe: mode.realtime,
            gcs_poll: gcs_poll(),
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
        "    CPU {:.2} % of one core, RSS {} KiB (peak {} KiB); {} IMU datagrams sent",
        p.cpu_pct, p.rss_kib, p.hwm_kib, p.imu_sent
    );
    print_matched(&p.latency);
    println!("    bench sender behind its schedule: {}", p.late);
    let n = |v: Option<u64>| v.map_or("?".to_string(), |v| v.to_string());
    println!(
        "    the daemon's thread in the part: preempted {} times (involuntary context switches), moved between CPUs {} times",
        n(p.preempted),
        n(p.migrated)
    );
}

fn print_matched(m: &Matched) {
    println!(
        "    daemon receive → send (kernel stamps: the IMU datagram's transmit on loopback → its estimate's receive): {}",
        m.daemon
    );
    println!(
        "    the bench's own send (its send() called → its IMU datagram's transmit stamp; not the daemon's): {}",
        m.bench_send
    );
    println!(
        "    the bench's send() called → the estimate's receive stamp (the two above): {}",
        m.from_send_call
    );
    println!(
        "    round trip (the bench's send() called → its recv returned; adds its wake-up): {}",
        m.round_trip
    );
    if m.unstamped > 0 {
        println!(
            "    {} answered IMU datagrams had no transmit stamp (left out of the first two)",
            m.unstamped
        );
    }
}

fn own_lines(summary: &str) -> Vec<String> {
    summary
        .lines()
        .filter(|l| l.contains("latency") || l.starts_with("busy polling"))
        .map(str::to_string)
        .collect()
}

/// Start a daemon in `mode`, run `probe` against it on a thread of its own (under SCHED_FIFO in
/// the real-time modes, so that the busy threads do not delay the bench), stop it; returns what
/// the probe measured and the daemon's summary.
fn session<T: Send>(
    build: &Build,
    mode: &Mode,
    config: &Path,
    probe: impl FnOnce(&Rig) -> anyhow::Result<T> + Send,
) -> anyhow::Result<(T, String)> {
    // Started from this ordinary thread: the daemon's policy is its own doing (a child inherits
    // its parent thread's policy).
    let (mut daemon, rig) = start_daemon(build, mode, config)?;
    let run = std::thread::scope(|s| {
        s.spawn(|| -> anyhow::Result<T> {
            if mode.realtime {
                realtime::set_fifo(RT_PRIORITY)?;
            }
            probe(&rig)
        })
        .join()
    });
    let summary = daemon.stop();
    let got = run.map_err(|_| anyhow::anyhow!("the probe panicked"))??;
    Ok((got, summary))
}

/// One mode: the lock-step part (first mode only), then 200 Hz without and beside busy threads,
/// each in a daemon of its own (from the start of the flight: a paced warm-up for the lock and
/// the alignment, then the measured part), so that each summary covers one regime only.
fn measure(
    build: &Build,
    mode: &Mode,
    frames: &[Frame],
    config: &Path,
    len: &Lengths,
) -> anyhow::Result<Results> {
    println!("== {}, {mode} ({})", build.label, build.exe.display());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut r = Results::default();
    if mode.long_lockstep {
        let (lock, summary) = session(build, mode, config, |rig| {
            lockstep(rig, &part(frames, f64::NEG_INFINITY, len.lockstep_s))
        })?;
        r.lockstep = lock;
        println!("  lock-step ({} s):", len.lockstep_s);
        print_matched(&r.lockstep);
        for l in own_lines(&summary) {
            println!("    daemon summary: {l}");
        }
    }
    for busy in [false, true] {
        // Created on this ordinary thread (a thread inherits its creator's policy).
        let load = BusyLoad::paused(cores);
        let (p, summary) = session(build, mode, config, |rig| {
            if busy {
                load.go();
            }
            paced(
                rig,
                part(frames, f64::NEG_INFINITY, len.warmup_s),
                len.warmup_s,
            )?;
            paced(
                rig,
                part(frames, len.warmup_s, len.warmup_s + len.paced_s),
                len.paced_s,
            )
        })?;
        drop(load);
        if busy {
            print_paced(&format!("beside {cores} busy threads"), &p);
            r.busy = p;
        } else {
            print_paced("no extra load", &p);
            r.idle = p;
        }
        for l in own_lines(&summary) {
            println!(
                "    daemon summary ({} s warm-up included): {l}",
                len.warmup_s
            );
        }
    }
    Ok(r)
}

fn ratio(base: f64, new: f64) -> String {
    if base > 0.0 && new > 0.0 {
        format!("{:.2}×", base / new)
    } else {
        "–".into()
    }
}

/// Ratios baseline / this build: each of this build's modes against the baseline's mode at the
/// same priority.
fn compare(base: &[(Mode, Results)], new: &[(Mode, Results)]) {
    println!("== baseline / this build, daemon receive → send (above 1: this build is faster)");
    println!("| this build's mode | load | p50 | p99 | max |");
    println!("| --- | --- | --- | --- | --- |");
    for (m, n) in new {
        let Some((_, b)) = base
            .iter()
            .find(|(bm, _)| *bm == *m)
            .or_else(|| base.iter().find(|(bm, _)| bm.realtime == m.realtime))
        else {
            continue;
        };
        let row = |load: &str, b: &Figures, n: &Figures| {
            println!(
                "| {m} | {load} | {} | {} | {} |",
                ratio(b.p50, n.p50),
                ratio(b.p99, n.p99),
                ratio(b.max, n.max)
            );
        };
        if m.long_lockstep {
            row("lock-step", &b.lockstep.daemon, &n.lockstep.daemon);
        }
        row(
            "200 Hz, no extra load",
            &b.idle.latency.daemon,
            &n.idle.latency.daemon,
        );
        row(
            "200 Hz, busy threads",
            &b.busy.latency.daemon,
            &n.busy.latency.daemon,
        );
    }
    for (m, n) in new {
        if let Some((_, b)) = base
            .iter()
            .find(|(bm, _)| *bm == *m)
            .or_else(|| base.iter().find(|(bm, _)| bm.realtime == m.realtime))
        {
            println!(
                "CPU at 200 Hz, {m}: {:.2} % → {:.2} % of one core; RSS {} → {} KiB",
                b.idle.cpu_pct, n.idle.cpu_pct, b.idle.rss_kib, n.idle.rss_kib
            );
        }
    }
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
    if gcs_poll() {
        println!(
            "MAVINS_BENCH_GCS_POLL: the ground station POLLS in the 200 Hz parts (a non-blocking recvmsg loop at the ordinary priority, one more busy thread): the daemon's sendto wakes nobody"
        );
    }
    let len = if std::env::var_os("MAVINS_BENCH_SHORT").is_some_and(|v| v != "0") {
        println!("MAVINS_BENCH_SHORT: shortened parts {SHORT:?}");
        SHORT
    } else {
        FULL
    };
    let mut cfg = SimConfig::new(Scenario::Box, 1, NoiseProfile::Realistic);
    let total_s = len.lockstep_s.max(len.warmup_s + len.paced_s);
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
        println!("SCHED_FIFO not permitted here (needs CAP_SYS_NICE or root): no real-time modes");
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let this = Build {
        label: "this build",
        exe: &mavins,
        options: true,
    };
    // `MAVINS_BASELINE_OPTIONS=1`: the baseline has `--realtime-priority`, `--busy-poll` and
    // `--cpu` too, and runs every mode this build runs.
    let base_options = std::env::var_os("MAVINS_BASELINE_OPTIONS").is_some_and(|v| v != "0");
    let base = baseline.as_deref().map(|exe| Build {
        label: "baseline",
        exe,
        options: base_options,
    });
    // Baseline and this build alternate priority by priority, so both see the machine's load alike.
    let (mut rb, mut rn) = (Vec::new(), Vec::new());
    let only = std::env::var("MAVINS_BENCH_MODES").ok();
    for mode in modes(cores, rt_ok) {
        if only
            .as_deref()
            .is_some_and(|o| !o.split(',').any(|k| k == mode.key()))
        {
            continue;
        }
        if let Some(b) = &base {
            if !mode.busy_poll || b.options {
                rb.push((mode, measure(b, &mode, &frames, &config, &len)?));
            }
        }
        rn.push((mode, measure(&this, &mode, &frames, &config, &len)?));
    }
    if base.is_some() {
        compare(&rb, &rn);
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}
