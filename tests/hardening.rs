//! `mavins run` under hostile or broken senders, over real loopback sockets, with the built-in
//! simulator (`mavins_sitl`, box scenario) as the autopilot: an impostor's HEARTBEAT first, an
//! idle TCP client first, a udpin impostor listening for our replies, a forged reboot storm, an
//! unpaced flood of a real log, bad configurations, MAVLink 2 signing against pymavlink, and
//! refused connection strings. Each test runs its own daemon process for at most ~25 s.

#[path = "support/pymavlink.rs"]
mod pymavlink;

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use mavins::daemon::forge::{count_waiting, frame, send_storm_frame, vehicle_heartbeat};
use mavins::link::frame::frames_in;
use mavlink::dialects::ardupilotmega::{MavMessage, RAW_IMU_DATA};
use mavlink::Message;

const BOX: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/box.tlog");
/// Our component id (the `[output] component_id` default).
const OURS: u8 = 97;
/// ATTITUDE_QUATERNION_COV, LOCAL_POSITION_NED_COV, GLOBAL_POSITION_INT_COV, ODOMETRY.
const ESTIMATE_IDS: [u32; 4] = [61, 64, 63, 331];

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mavins-hard-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

fn free_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .map(|a| a.port())
        .expect("free port")
}

/// The daemon under test, its stderr in a file.
struct Daemon {
    child: Child,
    log: PathBuf,
}

impl Daemon {
    fn start(dir: &Path, args: &[String], config: &str) -> Daemon {
        let cfg = dir.join("mavins.toml");
        std::fs::write(&cfg, config).expect("config");
        let log = dir.join("daemon.log");
        let child = Command::new(env!("CARGO_BIN_EXE_mavins"))
            .arg("run")
            .args(args)
            .arg("--config")
            .arg(&cfg)
            .env("RUST_LOG", "info")
            .stdout(Stdio::piped())
            .stderr(std::fs::File::create(&log).expect("log"))
            .spawn()
            .expect("start mavins run");
        std::thread::sleep(Duration::from_millis(300));
        Daemon { child, log }
    }

    fn rss_kb(&self) -> u64 {
        let status = std::fs::read_to_string(format!("/proc/{}/status", self.child.id()))
            .unwrap_or_default();
        status
            .lines()
            .find(|l| l.starts_with("VmRSS:"))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|v| v.parse().ok())
            .unwrap_or(0)
    }

    /// SIGINT, wait, and return (summary on stdout, stderr log).
    fn stop(mut self) -> (String, String) {
        let _ = Command::new("kill")
            .args(["-INT", &self.child.id().to_string()])
            .status();
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(10) {
            if let Ok(Some(_)) = self.child.try_wait() {
                break;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = self.child.kill();
        let mut out = String::new();
        if let Some(mut s) = self.child.stdout.take() {
            let _ = s.read_to_string(&mut out);
        }
        let _ = self.child.wait();
        let log = std::fs::read_to_string(&self.log).unwrap_or_default();
        (out, log)
    }
}

/// One frame as a listener decoded it.
#[derive(Debug, Clone)]
struct Got {
    at: Instant,
    system: u32,
    component: u8,
    msg: MavMessage,
}

/// A UDP listener (a ground station, or an impostor's socket) decoding everything it gets.
struct Listener {
    socket: Arc<UdpSocket>,
    got: Arc<Mutex<Vec<Got>>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Listener {
    fn bind() -> Listener {
        let socket = Arc::new(UdpSocket::bind("127.0.0.1:0").expect("bind"));
        socket
            .set_read_timeout(Some(Duration::from_millis(100)))
            .expect("timeout");
        let (got, stop) = (
            Arc::new(Mutex::new(Vec::new())),
            Arc::new(AtomicBool::new(false)),
        );
        let (s, g, st) = (socket.clone(), got.clone(), stop.clone());
        let thread = std::thread::spawn(move || {
            let mut buf = vec![0_u8; 65_536];
            while !st.load(Ordering::Relaxed) {
                let Ok((n, _)) = s.recv_from(&mut buf) else {
                    continue;
                };
                let at = Instant::now();
                let mut v = g.lock().expect("lock");
                for f in frames_in(&buf[..n]).flatten() {
                    v.push(Got {
                        at,
                        system: f.header.system_id,
                        component: f.header.component_id,
                        msg: f.msg,
                    });
                }
            }
        });
        Listener {
            socket,
            got,
            stop,
            thread: Some(thread),
        }
    }

    fn port(&self) -> u16 {
        self.socket.local_addr().expect("addr").port()
    }

    fn snapshot(&self) -> Vec<Got> {
        self.got.lock().expect("lock").clone()
    }

    fn finish(mut self) -> Vec<Got> {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        self.snapshot()
    }
}

fn estimates(got: &[Got]) -> impl Iterator<Item = &Got> {
    got.iter()
        .filter(|g| g.component == OURS && ESTIMATE_IDS.contains(&g.msg.message_id()))
}

/// Every number of an estimate message that must be finite is, checked independently of the
/// daemon's own guard (MAVLink's NaN markers aside: LOCAL_POSITION_NED_COV's acceleration and
/// its covariance rows, an unknown covariance marked by a NaN first element).
fn finite(msg: &MavMessage) -> bool {
    let cov = |c: &[f32]| c.first().is_some_and(|x| x.is_nan()) || c.iter().all(|x| x.is_finite());
    let all = |v: &[f32]| v.iter().all(|x| x.is_finite());
    match msg {
        MavMessage::ATTITUDE_QUATERNION_COV(m) => {
            all(&m.q) && all(&[m.rollspeed, m.pitchspeed, m.yawspeed]) && cov(&m.covariance)
        }
        MavMessage::LOCAL_POSITION_NED_COV(m) => {
            // The position/velocity entries of the 9×9 upper triangle, row by row.
            let rows = [0usize, 9, 17, 24, 30, 35];
            all(&[m.x, m.y, m.z, m.vx, m.vy, m.vz])
                && rows
                    .iter()
                    .enumerate()
                    .all(|(i, &r)| all(&m.covariance[r..r + 6 - i]))
        }
        MavMessage::GLOBAL_POSITION_INT_COV(m) => all(&[m.vx, m.vy, m.vz]) && cov(&m.covariance),
        MavMessage::ODOMETRY(m) => {
            all(&[m.x, m.y, m.z, m.vx, m.vy, m.vz])
                && all(&m.q)
                && cov(&m.pose_covariance)
                && cov(&m.velocity_covariance)
        }
        _ => true,
    }
}

/// The built-in simulator streaming to `target` at `speedup` on its own thread.
struct Sitl {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<mavins_sitl::UdpSummary>>,
}

impl Sitl {
    fn start(target: SocketAddr, bind: SocketAddr, speedup: f64) -> Sitl {
        let stop = Arc::new(AtomicBool::new(false));
        let opts = mavins_sitl::UdpOptions {
            target,
            bind,
            speedup,
            stop: Some(stop.clone()),
        };
        let thread = std::thread::spawn(move || {
            let cfg = mavins_sitl::SimConfig::new(
                mavins_sitl::Scenario::Box,
                1,
                mavins_sitl::NoiseProfile::Realistic,
            );
            let mut sim = mavins_sitl::Simulator::new(cfg).expect("simulator");
            sim.run_udp(&opts).expect("sitl run")
        });
        Sitl {
            stop,
            thread: Some(thread),
        }
    }

    fn finish(mut self) -> mavins_sitl::UdpSummary {
        self.stop.store(true, Ordering::Relaxed);
        self.thread
            .take()
            .and_then(|t| t.join().ok())
            .unwrap_or_default()
    }
}

impl Drop for Sitl {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

fn udp_args(ap_port: u16, gcs_port: u16) -> Vec<String> {
    vec![
        "--autopilot".into(),
        format!("udpin:127.0.0.1:{ap_port}"),
        "--gcs".into(),
        format!("udpout:127.0.0.1:{gcs_port}"),
    ]
}

#[test]
fn impostor_heartbeat_first_does_not_capture_the_daemon() {
    let dir = temp_dir("impostor-first");
    let gcs = Listener::bind();
    let ap_port = free_port();
    let daemon = Daemon::start(&dir, &udp_args(ap_port, gcs.port()), "");
    let ap: SocketAddr = ([127, 0, 0, 1], ap_port).into();
    // System 42 claims to be an ArduPilot quad, first, and keeps doing so at 1 Hz (no IMU).
    let impostor = UdpSocket::bind("127.0.0.1:0").expect("bind");
    let hb = frame(42, 1, &vehicle_heartbeat());
    impostor.send_to(&hb, ap).expect("send");
    std::thread::sleep(Duration::from_millis(500));
    let sitl = Sitl::start(ap, "127.0.0.1:0".parse().expect("addr"), 4.0);
    let started = Instant::now();
    let mut first = None;
    while started.elapsed() < Duration::from_secs(8) && first.is_none() {
        let _ = impostor.send_to(&hb, ap);
        std::thread::sleep(Duration::from_millis(250));
        first = estimates(&gcs.snapshot()).next().map(|g| (g.at, g.system));
    }
    let summary = sitl.finish();
    let (out, log) = daemon.stop();
    let got = gcs.finish();
    let (at, system) = first.unwrap_or_else(|| panic!("no estimate in 8 s\n{out}\n{log}"));
    let after = at.duration_since(started).as_secs_f64();
    eprintln!("first estimate {after:.2} s after the simulator started (system {system})");
    assert_eq!(system, 1, "estimates must come from the real autopilot");
    assert!(after < 5.0, "first estimate after {after:.2} s");
    assert!(
        got.iter().all(|g| g.system == 1),
        "everything we send is as system 1"
    );
    assert!(
        summary.frames_received > 0,
        "the simulator got our requests"
    );
    assert!(log.contains("autopilot 1/1 locked"), "{log}");
}

#[test]
fn udpin_impostor_never_receives_our_replies() {
    let dir = temp_dir("udpin-impostor");
    let gcs = Listener::bind();
    let ap_port = free_port();
    let daemon = Daemon::start(&dir, &udp_args(ap_port, gcs.port()), "");
    let ap: SocketAddr = ([127, 0, 0, 1], ap_port).into();
    let sitl = Sitl::start(ap, "127.0.0.1:0".parse().expect("addr"), 4.0);
    let t0 = Instant::now();
    while estimates(&gcs.snapshot()).next().is_none() && t0.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(100));
    }
    // Then the impostor, from its own port, 50 Hz: HEARTBEATs of system 42, and RAW_IMU and
    // HEARTBEATs claiming to be the real autopilot 1/1; it listens for anything we send it.
    let impostor = Listener::bind();
    let t0 = Instant::now();
    let mut k = 0_u64;
    while t0.elapsed() < Duration::from_secs(10) {
        k += 1;
        let imu = MavMessage::RAW_IMU(RAW_IMU_DATA {
            time_usec: k * 20_000,
            zacc: -1000,
            ..Default::default()
        });
        for f in [
            frame(42, 1, &vehicle_heartbeat()),
            frame(1, 1, &imu),
            frame(1, 1, &vehicle_heartbeat()),
        ] {
            let _ = impostor.socket.send_to(&f, ap);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let summary = sitl.finish();
    let (out, log) = daemon.stop();
    let heard = impostor.finish();
    let got = gcs.finish();
    eprintln!(
        "impostor received {} frames; simulator received {}",
        heard.len(),
        summary.frames_received
    );
    assert!(
        heard.is_empty(),
        "the impostor received {:?}",
        heard.first()
    );
    assert!(
        summary.frames_received > 0,
        "the real autopilot got our requests\n{log}"
    );
    assert!(estimates(&got).count() > 100, "estimates flow\n{out}");
    assert!(out.contains("claiming the autopilot"), "{out}");
    let spoofed: u64 = out
        .split("locks, ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .unwrap_or(0);
    assert!(spoofed > 100, "spoofed frames counted: {out}");
}

/// Forward between a local UDP socket (the simulator's side) and a TCP connection (the daemon).
fn udp_tcp_bridge(udp: UdpSocket, tcp: TcpStream, stop: Arc<AtomicBool>) -> JoinHandle<u64> {
    udp.set_read_timeout(Some(Duration::from_millis(50)))
        .expect("timeout");
    let mut tcp_rd = tcp.try_clone().expect("clone");
    tcp_rd
        .set_read_timeout(Some(Duration::from_millis(50)))
        .expect("timeout");
    let udp2 = udp.try_clone().expect("clone");
    let stop2 = stop.clone();
    let back = std::thread::spawn(move || {
        let mut buf = vec![0_u8; 65_536];
        let mut peer = None;
        let mut n_back = 0_u64;
        while !stop2.load(Ordering::Relaxed) {
            if peer.is_none() {
                peer = udp2.peek_from(&mut buf).ok().map(|(_, a)| a);
            }
            match tcp_rd.read(&mut buf) {
                Ok(0) => break,
                Ok(n) => {
                    n_back += n as u64;
                    if let Some(p) = peer {
                        let _ = udp2.send_to(&buf[..n], p);
                    }
                }
                Err(_) => {}
            }
        }
        n_back
    });
    let mut tcp_wr = tcp;
    std::thread::spawn(move || {
        let mut buf = vec![0_u8; 65_536];
        while !stop.load(Ordering::Relaxed) {
            if let Ok(n) = udp.recv(&mut buf) {
                if tcp_wr.write_all(&buf[..n]).is_err() {
                    break;
                }
            }
        }
        back.join().unwrap_or(0)
    })
}

#[test]
fn idle_first_tcp_client_does_not_block_the_autopilot() {
    let dir = temp_dir("tcp-idle");
    let gcs = Listener::bind();
    // A free TCP port for tcpin.
    let tcp_port = TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("port");
    let daemon = Daemon::start(
        &dir,
        &[
            "--autopilot".into(),
            format!("tcpin:127.0.0.1:{tcp_port}"),
            "--gcs".into(),
            format!("udpout:127.0.0.1:{}", gcs.port()),
        ],
        "",
    );
    // First: a client that connects and says nothing (and one that sends garbage).
    let idle = TcpStream::connect(("127.0.0.1", tcp_port)).expect("idle client");
    idle.set_read_timeout(Some(Duration::from_millis(100)))
        .expect("timeout");
    let mut noisy = TcpStream::connect(("127.0.0.1", tcp_port)).expect("noisy client");
    let _ = noisy.write_all(&[0xFD; 3000]);
    std::thread::sleep(Duration::from_millis(300));
    // Then the autopilot: the simulator, bridged onto a third TCP connection.
    let ap_tcp = TcpStream::connect(("127.0.0.1", tcp_port)).expect("autopilot client");
    let bridge_udp = UdpSocket::bind("127.0.0.1:0").expect("bind");
    let bridge_addr = bridge_udp.local_addr().expect("addr");
    let stop = Arc::new(AtomicBool::new(false));
    let bridge = udp_tcp_bridge(bridge_udp, ap_tcp, stop.clone());
    let sitl = Sitl::start(bridge_addr, "127.0.0.1:0".parse().expect("addr"), 4.0);
    let started = Instant::now();
    let mut first = None;
    while started.elapsed() < Duration::from_secs(10) && first.is_none() {
        std::thread::sleep(Duration::from_millis(200));
        first = estimates(&gcs.snapshot()).next().map(|g| g.at);
    }
    std::thread::sleep(Duration::from_secs(2));
    let summary = sitl.finish();
    stop.store(true, Ordering::Relaxed);
    let back = bridge.join().unwrap_or(0);
    let mut idle_buf = [0_u8; 4096];
    let idle_got = (&idle).read(&mut idle_buf).unwrap_or(0);
    let (out, log) = daemon.stop();
    let _ = gcs.finish();
    let at = first.unwrap_or_else(|| panic!("no estimate with an idle first client\n{out}\n{log}"));
    eprintln!(
        "first estimate {:.2} s after the autopilot connected; {back} bytes back to it, {idle_got} to the idle client",
        at.duration_since(started).as_secs_f64()
    );
    assert!(
        back > 0 && summary.frames_received > 0,
        "our requests reached the autopilot"
    );
    assert_eq!(idle_got, 0, "the idle client is not the peer");
}

/// Send the reboot storm to `ap` for `secs`; returns (RAW_IMU sent, COMMAND_LONG received).
fn reboot_storm(ap: SocketAddr, secs: f64) -> (u64, u64) {
    let s = UdpSocket::bind("127.0.0.1:0").expect("bind");
    s.set_nonblocking(true).expect("nonblocking");
    let (mut n, mut commands) = (0_u64, 0_u64);
    let t0 = Instant::now();
    let mut buf = vec![0_u8; 65_536];
    while t0.elapsed().as_secs_f64() < secs {
        send_storm_frame(&s, ap, n);
        n += 1;
        if n % 20 == 0 {
            commands += count_waiting(&s, &mut buf, 76);
            std::thread::sleep(Duration::from_millis(10));
        }
    }
    (n, commands)
}

#[test]
fn forged_reboot_storm_is_bounded() {
    let dir = temp_dir("storm");
    let gcs = Listener::bind();
    let ap_port = free_port();
    let daemon = Daemon::start(&dir, &udp_args(ap_port, gcs.port()), "");
    let ap: SocketAddr = ([127, 0, 0, 1], ap_port).into();
    let secs = 20.0;
    let rss = Arc::new(Mutex::new(Vec::new()));
    let pid_rss = {
        let rss = rss.clone();
        let pid = daemon.child.id();
        std::thread::spawn(move || {
            let t0 = Instant::now();
            while t0.elapsed().as_secs_f64() < secs {
                std::thread::sleep(Duration::from_secs(1));
                let status =
                    std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
                let kb: u64 = status
                    .lines()
                    .find(|l| l.starts_with("VmRSS:"))
                    .and_then(|l| l.split_whitespace().nth(1))
                    .and_then(|v| v.parse().ok())
                    .unwrap_or(0);
                rss.lock().expect("lock").push(kb);
            }
        })
    };
    let (sent, commands) = reboot_storm(ap, secs);
    let _ = pid_rss.join();
    let rss_end = daemon.rss_kb();
    let (out, log) = daemon.stop();
    let got = gcs.finish();
    let rss = rss.lock().expect("lock").clone();
    let texts = got
        .iter()
        .filter(|g| matches!(g.msg, MavMessage::STATUSTEXT(_)))
        .count();
    // Growth after the first two seconds (start-up, lock, first alignment attempt).
    let base = rss.get(1).copied().unwrap_or(0);
    let peak = rss.iter().copied().chain([rss_end]).max().unwrap_or(0);
    let stderr_bytes = log.len();
    eprintln!(
        "storm: {sent} RAW_IMU sent in {secs} s; RSS {base} -> {peak} kB ({rss:?}); stderr {stderr_bytes} B; {texts} STATUSTEXT ({:.2}/s); {commands} COMMAND_LONG to the autopilot",
        texts as f64 / secs
    );
    let reboots_line = out.lines().find(|l| l.contains("reboots")).unwrap_or("");
    eprintln!("{reboots_line}");
    assert!(
        out.contains("autopilot: system 1"),
        "the storm's sender was locked\n{out}"
    );
    assert!(
        peak.saturating_sub(base) < 4 * 1024,
        "RSS grew {base} -> {peak} kB"
    );
    assert!(stderr_bytes < 1 << 20, "stderr {stderr_bytes} bytes");
    assert!(
        (texts as f64 / secs) < 5.0,
        "{texts} STATUSTEXT in {secs} s"
    );
    assert!(commands < 100, "{commands} stream requests");
    let reboots: u64 = reboots_line
        .split(" reboots")
        .next()
        .and_then(|s| s.rsplit(' ').next())
        .and_then(|v| v.parse().ok())
        .unwrap_or(0);
    // The storm was delivered, and the timeline did not take each alternation for a reboot (a
    // new epoch needs a run of consistent stamps): what it did count stays far below what was sent.
    assert!(sent > 10_000, "only {sent} forged RAW_IMU sent");
    assert!(
        reboots < sent / 100,
        "{reboots} reboots believed of {sent} forged frames: {reboots_line}"
    );
}

/// Every frame of a tlog, each as its own datagram, unpaced, looping for `secs`.
fn flood(path: &str, to: SocketAddr, secs: f64) -> u64 {
    let bytes = std::fs::read(path).expect("tlog");
    let frames: Vec<Vec<u8>> = mavins::link::tlog::TlogReader::new(bytes.as_slice())
        .map(|f| f.raw)
        .collect();
    let s = UdpSocket::bind("127.0.0.1:0").expect("bind");
    let t0 = Instant::now();
    let mut n = 0_u64;
    while t0.elapsed().as_secs_f64() < secs {
        for f in &frames {
            if s.send_to(f, to).is_ok() {
                n += 1;
            }
        }
    }
    n
}

#[test]
fn unpaced_flood_keeps_outputs_finite_and_flowing() {
    let dir = temp_dir("flood");
    let gcs = Listener::bind();
    let ap_port = free_port();
    let daemon = Daemon::start(&dir, &udp_args(ap_port, gcs.port()), "");
    let secs = 20.0;
    let t0 = Instant::now();
    let sent = flood(BOX, ([127, 0, 0, 1], ap_port).into(), secs);
    let rss = daemon.rss_kb();
    let (out, log) = daemon.stop();
    let got = gcs.finish();
    let est: Vec<&Got> = estimates(&got).collect();
    let bad = est.iter().filter(|g| !finite(&g.msg)).count();
    // Estimates per wall second over the flood.
    let mut per_s = vec![0_u32; secs as usize + 1];
    for g in &est {
        let i = g.at.duration_since(t0).as_secs() as usize;
        if let Some(c) = per_s.get_mut(i) {
            *c += 1;
        }
    }
    let shed = out.lines().find(|l| l.starts_with("bounds:")).unwrap_or("");
    eprintln!(
        "flood: {sent} datagrams in {secs} s; {} estimate messages ({bad} non-finite), per s {per_s:?}; RSS {rss} kB\n{shed}",
        est.len()
    );
    assert_eq!(bad, 0, "non-finite estimates reached the ground station");
    let first = per_s
        .iter()
        .position(|&c| c > 0)
        .unwrap_or_else(|| panic!("no estimate\n{out}\n{log}"));
    assert!(first <= 5, "first estimates after {first} s");
    let silent: Vec<usize> = (first..secs as usize - 1)
        .filter(|&i| per_s[i] == 0)
        .collect();
    assert!(
        silent.is_empty(),
        "no estimates in seconds {silent:?}: {per_s:?}"
    );
    assert!(shed.contains("frames shed"), "{out}");
}

fn mavins(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_mavins"))
        .args(args)
        .output()
        .expect("run mavins")
}

#[test]
fn nonsense_configs_are_refused_with_the_key_named() {
    let dir = temp_dir("config");
    for (text, key) in [
        (
            "[filter]\ngyro_noise_rps = inf\n",
            "filter.gyro_noise_rps = inf",
        ),
        (
            "[filter]\naccel_noise_mps2 = nan\n",
            "filter.accel_noise_mps2 = NaN",
        ),
        ("[filter]\nbaro_sd_m = -1.0\n", "filter.baro_sd_m = -1"),
        ("[output]\nestimate_hz = 0.0\n", "output.estimate_hz = 0"),
        ("[daemon]\nheartbeat_hz = 0.0\n", "daemon.heartbeat_hz = 0"),
        (
            "[daemon]\nstatus_interval_s = -1.0\n",
            "daemon.status_interval_s = -1",
        ),
        (
            "[decode]\nbaro_delay_ardupilot_m = 60.0\n",
            "decode.baro_delay_ardupilot_m",
        ),
    ] {
        let path = dir.join("bad.toml");
        std::fs::write(&path, text).expect("write");
        let p = path.to_string_lossy().into_owned();
        for args in [
            vec!["config", "--check", p.as_str()],
            vec![
                "run",
                "--config",
                p.as_str(),
                "--autopilot",
                "udpin:127.0.0.1:0",
            ],
            vec!["replay", BOX, "--config", p.as_str()],
        ] {
            let o = mavins(&args);
            let err = String::from_utf8_lossy(&o.stderr);
            assert!(!o.status.success(), "{args:?} accepted {text:?}");
            assert!(err.contains(key), "{args:?} {text:?}: {err}");
        }
    }
}

#[test]
fn refused_connection_strings_say_why() {
    for (ep, why) in [
        ("udpout:127.0.0.1:0", "port 0"),
        ("serial:/dev/ttyS0:0", "baud rate 0"),
    ] {
        let o = mavins(&["run", "--autopilot", ep]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{ep} accepted");
        assert!(err.contains(why), "{ep}: {err}");
    }
}

#[test]
fn full_disk_recording_counts_what_the_file_holds() {
    let dir = temp_dir("full-disk");
    let gcs = Listener::bind();
    let ap_port = free_port();
    let mut args = udp_args(ap_port, gcs.port());
    args.extend(["--record".to_string(), "/dev/full".to_string()]);
    let daemon = Daemon::start(&dir, &args, "");
    let ap: SocketAddr = ([127, 0, 0, 1], ap_port).into();
    let sitl = Sitl::start(ap, "127.0.0.1:0".parse().expect("addr"), 4.0);
    std::thread::sleep(Duration::from_secs(3));
    let _ = sitl.finish();
    let (out, _) = daemon.stop();
    let _ = gcs.finish();
    let line = out
        .lines()
        .find(|l| l.starts_with("recorded "))
        .unwrap_or("");
    assert!(line.starts_with("recorded 0 frames"), "{out}");
    assert!(out.contains("No space left"), "{out}");
}

/// pymavlink as a signing autopilot and ground station: phases of wrong-key, unsigned and
/// correctly signed frames, then a replay of frames already accepted.
const SIGNING_PEER: &str = r#"
import sys, time, socket, os
os.environ['MAVLINK20'] = '1'
from pymavlink.dialects.v20 import ardupilotmega as mav
ap_port, gcs_port, key_hex = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
key = bytes.fromhex(key_hex)
ap = ('127.0.0.1', ap_port)
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.bind(('127.0.0.1', 0)); s.setblocking(False)
g = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); g.bind(('127.0.0.1', gcs_port)); g.setblocking(False)
def signer(system, k):
    m = mav.MAVLink(None, srcSystem=system, srcComponent=1)
    if k is not None:
        m.signing.secret_key = k; m.signing.link_id = 0; m.signing.sign_outgoing = True
        m.signing.timestamp = int((time.time() - 1420070400) * 1e5)
    return m
# What we receive, checked with the same key (pymavlink rejects bad signatures).
rx = mav.MAVLink(None); rx.robust_parsing = True
rx.signing.secret_key = key; rx.signing.sign_outgoing = False
rx.signing.allow_unsigned_callback = lambda m, msgId: False
counts = {'ap_cmd': 0, 'ap_hb': 0, 'gcs_est': 0, 'bad': 0}
def drain():
    for name, sock in (('ap', s), ('gcs', g)):
        while True:
            try: d, _ = sock.recvfrom(65536)
            except (BlockingIOError, OSError): break
            for m in (rx.parse_buffer(d) or []):
                t = m.get_type()
                if t == 'BAD_DATA': counts['bad'] += 1
                elif name == 'ap' and t == 'COMMAND_LONG': counts['ap_cmd'] += 1
                elif name == 'ap' and t == 'HEARTBEAT': counts['ap_hb'] += 1
                elif name == 'gcs' and t == 'HEARTBEAT': counts['gcs_est'] += 1
sent = {}
def phase(name, m, secs, keep=None):
    n = 0; t0 = time.time(); k = 0
    while time.time() - t0 < secs:
        k += 1
        frames = [mav.MAVLink_raw_imu_message(k * 10000, 0, 0, -1000, 0, 0, 0, 200, 50, 400).pack(m)]
        if k % 10 == 0:
            frames.append(mav.MAVLink_heartbeat_message(2, 3, 0, 0, 4, 3).pack(m))
        for f in frames:
            s.sendto(f, ap); n += 1
            if keep is not None and len(keep) < 50: keep.append(f)
        drain(); time.sleep(0.01)
    sent[name] = n
phase('wrong_key', signer(7, os.urandom(32)), 2.0)
phase('unsigned', signer(8, None), 2.0)
before = dict(counts)
kept = []
phase('good', signer(1, key), 4.0, kept)
for f in kept: s.sendto(f, ap)
sent['replayed'] = len(kept)
t0 = time.time()
while time.time() - t0 < 1.0: drain(); time.sleep(0.05)
print(' '.join('%s=%d' % kv for kv in sorted(list(sent.items()) + [('before_' + k, v) for k, v in before.items()] + list(counts.items()))))
print('sigstats good=%d bad=%d unsigned=%d reject=%d' % (rx.signing.goodsig_count, rx.signing.badsig_count, rx.signing.unsigned_count, rx.signing.reject_count))
"#;

#[test]
fn signed_links_interoperate_with_pymavlink_and_refuse_bad_frames() {
    let dir = temp_dir("signing");
    let key: [u8; 32] = std::array::from_fn(|i| (i as u8).wrapping_mul(37).wrapping_add(11));
    let key_hex: String = key.iter().map(|b| format!("{b:02x}")).collect();
    let key_file = dir.join("link.key");
    std::fs::write(&key_file, key).expect("key");
    let (ap_port, gcs_port) = (free_port(), free_port());
    let k = key_file.to_string_lossy().into_owned();
    let mut args = udp_args(ap_port, gcs_port);
    args.extend(["--signing-key".to_string(), k.clone()]);
    let daemon = Daemon::start(
        &dir,
        &args,
        &format!("[daemon]\nsigning_key_files = [\"\", {k:?}]\nlock_imu_frames = 5\n"),
    );
    let report = pymavlink::run(
        SIGNING_PEER,
        &[&ap_port.to_string(), &gcs_port.to_string(), &key_hex],
    );
    let (out, log) = daemon.stop();
    eprintln!("{report}");
    let val = |name: &str| -> u64 {
        report
            .split_whitespace()
            .find_map(|kv| kv.strip_prefix(&format!("{name}=")))
            .and_then(|v| v.parse().ok())
            .unwrap_or(u64::MAX)
    };
    let line = out
        .lines()
        .find(|l| l.starts_with("signing on link 0"))
        .unwrap_or_else(|| panic!("no signing line\n{out}\n{log}"));
    eprintln!("{line}");
    let num = |what: &str| -> u64 {
        line.split(&format!(" {what}"))
            .next()
            .and_then(|s| s.rsplit(' ').next())
            .and_then(|v| v.parse().ok())
            .unwrap_or(u64::MAX)
    };
    // Nothing answered the wrong-key and unsigned senders.
    assert_eq!(
        (val("before_ap_cmd"), val("before_ap_hb")),
        (0, 0),
        "{report}"
    );
    // The signed autopilot was locked and answered with frames pymavlink verified.
    assert!(val("ap_cmd") > 0 && val("ap_hb") > 0, "{report}\n{log}");
    assert!(
        val("gcs_est") > 0,
        "signed HEARTBEAT at the ground station: {report}"
    );
    assert!(report.contains("bad=0"), "{report}");
    assert_eq!(num("bad signature"), val("wrong_key"), "{line}");
    assert_eq!(num("unsigned"), val("unsigned"), "{line}");
    assert_eq!(num("replayed"), val("replayed"), "{line}");
    assert_eq!(num("accepted;"), val("good"), "{line}");
    assert!(
        !log.contains(&key_hex) && !out.contains(&key_hex),
        "the key was printed"
    );
}
