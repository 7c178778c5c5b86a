//! `mavins run --realtime-priority N` over real loopback sockets: the daemon's session thread is
//! under SCHED_FIFO at N with its memory locked (read back from /proc, not from the daemon's own
//! word), and it still turns box.tlog into estimates for the ground station. Where the kernel
//! refuses real-time scheduling the daemon must say so and run as usual. Out-of-range priorities
//! are refused by the command line. About 6 s.

#[path = "support/daemon/sender.rs"]
mod sender;

use std::net::{SocketAddr, UdpSocket};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use mavins::link::frame::frames_in;
use mavlink::dialects::ardupilotmega::MavMessage;
use sender::SenderOptions;

const BOX: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/box.tlog");

/// (policy, rt_priority) of a thread: fields 41 and 40 of /proc/PID/task/TID/stat (proc(5)).
fn policy(pid: u32) -> Option<(u32, u32)> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the command name: field 3 is index 0.
    let f: Vec<&str> = stat[stat.rfind(')')? + 2..].split(' ').collect();
    Some((f.get(38)?.parse().ok()?, f.get(37)?.parse().ok()?))
}

fn status_kib(pid: u32, key: &str) -> Option<u64> {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .ok()?
        .lines()
        .find(|l| l.starts_with(key))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

#[test]
fn realtime_daemon_runs_under_sched_fifo_and_still_estimates() {
    let dir = std::env::temp_dir().join(format!("mavins-rt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let log_path = dir.join("daemon.log");
    let gcs = UdpSocket::bind("127.0.0.1:0").expect("gcs socket");
    gcs.set_read_timeout(Some(Duration::from_millis(200)))
        .expect("timeout");
    let ap_port = UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .expect("free port")
        .port();
    let daemon = Command::new(env!("CARGO_BIN_EXE_mavins"))
        .args(["run", "--autopilot", &format!("udpin:127.0.0.1:{ap_port}")])
        .args([
            "--gcs",
            &format!("udpout:{}", gcs.local_addr().expect("addr")),
        ])
        .args(["--realtime-priority", "10"])
        .env("RUST_LOG", "info")
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(&log_path).expect("log file"))
        .spawn()
        .expect("start mavins run");
    let pid = daemon.id();
    std::thread::sleep(Duration::from_millis(300));
    // The session runs on the process's main thread (current-thread runtime).
    let sched = policy(pid).expect("/proc/PID/stat");
    let locked_kib = status_kib(pid, "VmLck:").unwrap_or(0);

    let to: SocketAddr = ([127, 0, 0, 1], ap_port).into();
    let player = std::thread::spawn(move || {
        sender::play(
            Path::new(BOX),
            &SenderOptions {
                to,
                speed: 10.0,
                limit_s: Some(40.0),
                pause_at_s: None,
                pause_s: 0.0,
                skip_s: 0.0,
                deny: Vec::new(),
                garbage: false,
            },
        )
    });
    let mut buf = vec![0_u8; 65_536];
    let mut estimates = 0_u64;
    let t0 = Instant::now();
    while !player.is_finished() && t0.elapsed() < Duration::from_secs(30) {
        if let Ok(n) = gcs.recv(&mut buf) {
            estimates += frames_in(&buf[..n])
                .flatten()
                .filter(|f| matches!(f.msg, MavMessage::ATTITUDE_QUATERNION_COV(_)))
                .count() as u64;
        }
    }
    let report = player.join().expect("sender thread");
    let killed = Command::new("kill")
        .args(["-INT", &pid.to_string()])
        .status();
    assert!(killed.is_ok_and(|s| s.success()), "cannot send SIGINT");
    let out = daemon.wait_with_output().expect("daemon exit");
    let log = std::fs::read_to_string(&log_path).unwrap_or_default();
    let summary = String::from_utf8_lossy(&out.stdout);
    let _ = std::fs::remove_dir_all(&dir);

    assert!(out.status.success(), "daemon failed\n{log}");
    assert!(report.frames_sent > 10_000, "sent {}", report.frames_sent);
    if log.contains("refused") {
        // No CAP_SYS_NICE here: said so, and nothing pretended.
        assert_eq!(sched.0, 0, "refused but the policy is {sched:?}\n{log}");
    } else {
        assert_eq!(
            sched,
            (1, 10),
            "SCHED_FIFO 10 expected, got {sched:?}\n{log}"
        );
        assert!(
            log.contains("SCHED_FIFO priority 10"),
            "not announced\n{log}"
        );
        assert!(
            locked_kib > 0 || log.contains("memory not locked"),
            "VmLck {locked_kib} kB and no word of it\n{log}"
        );
    }
    // 40 s of box.tlog at the default 50 Hz of estimates: the estimator aligns in its first seconds.
    assert!(
        estimates > 100,
        "{estimates} estimates reached the ground station\n{log}\n{summary}"
    );
    assert!(summary.contains("receive → send latency"), "{summary}");
}

#[test]
fn out_of_range_priorities_are_refused_by_the_command_line() {
    for bad in ["0", "100", "high"] {
        let out = Command::new(env!("CARGO_BIN_EXE_mavins"))
            .args(["run", "--autopilot", "udpin:127.0.0.1:0"])
            .args(["--realtime-priority", bad])
            .output()
            .expect("run mavins");
        assert_eq!(out.status.code(), Some(2), "{bad} accepted");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("--realtime-priority"), "{bad}: {err}");
    }
}
