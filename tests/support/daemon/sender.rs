//! A pacing "autopilot" for the daemon tests: plays a tlog's frames as UDP datagrams faster than
//! real time, answers MAV_CMD_SET_MESSAGE_INTERVAL with COMMAND_ACK (DENIED for chosen message
//! ids, ACCEPTED otherwise), can go silent for a while, and keeps what the daemon sent back.
//!
//! Included with `#[path = "support/daemon/sender.rs"] mod sender;`.

use std::net::{SocketAddr, UdpSocket};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use mavins::link::frame::{encode_v2, frames_in};
use mavins::link::tlog::TlogReader;
use mavlink::dialects::ardupilotmega::{
    MavCmd, MavMessage, MavResult, COMMAND_ACK_DATA, COMMAND_LONG_DATA, HEARTBEAT_DATA,
};
use mavlink::MavHeader;

#[derive(Debug, Clone)]
pub struct SenderOptions {
    pub to: SocketAddr,
    /// Playback speed (10 = ten times real time).
    pub speed: f64,
    /// Stop after this much log time, s.
    pub limit_s: Option<f64>,
    /// Go silent at this log time (s from the first frame) for `pause_s` wall seconds, dropping
    /// `skip_s` seconds of log (the data an autopilot link loses while it is down).
    pub pause_at_s: Option<f64>,
    pub pause_s: f64,
    pub skip_s: f64,
    /// SET_MESSAGE_INTERVAL for these message ids is DENIED.
    pub deny: Vec<u32>,
    /// Send a few garbage datagrams and a corrupted frame first.
    pub garbage: bool,
}

/// What the daemon sent to the "autopilot".
#[derive(Debug, Default)]
pub struct SenderReport {
    pub commands: Vec<(Instant, MavHeader, COMMAND_LONG_DATA)>,
    pub heartbeats: Vec<(Instant, MavHeader, HEARTBEAT_DATA)>,
    /// Wall instants the pause began and ended, and the RAW_IMU boot time (µs) at its start.
    pub pause: Option<(Instant, Instant, u64)>,
    pub frames_sent: u64,
    pub garbage_bytes: u64,
}

fn ack_for(cmd: &COMMAND_LONG_DATA, requester: &MavHeader, deny: &[u32]) -> MavMessage {
    let result = if deny.contains(&(cmd.param1 as u32)) {
        MavResult::MAV_RESULT_DENIED
    } else {
        MavResult::MAV_RESULT_ACCEPTED
    };
    MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
        command: cmd.command,
        result,
        progress: 0,
        result_param2: 0,
        target_system: requester.system_id as u8,
        target_component: requester.component_id,
    })
}

/// Play `tlog` into the daemon; returns when the log (or `limit_s`) is done.
pub fn play(tlog: &Path, opts: &SenderOptions) -> SenderReport {
    let sock = UdpSocket::bind("127.0.0.1:0").expect("bind the sender");
    sock.set_read_timeout(Some(Duration::from_millis(20)))
        .expect("timeout");
    let report = Arc::new(Mutex::new(SenderReport::default()));
    let silent = Arc::new(AtomicBool::new(false));
    let done = Arc::new(AtomicBool::new(false));
    let listener = {
        let (sock, report, silent, done) = (
            sock.try_clone().expect("clone"),
            report.clone(),
            silent.clone(),
            done.clone(),
        );
        let (to, deny) = (opts.to, opts.deny.clone());
        std::thread::spawn(move || {
            let mut buf = vec![0_u8; 65_536];
            let ap = MavHeader {
                system_id: 1,
                component_id: 1,
                sequence: 0,
            };
            let mut out = Vec::new();
            while !done.load(Ordering::Relaxed) {
                let Ok((n, _)) = sock.recv_from(&mut buf) else {
                    continue;
                };
                let now = Instant::now();
                for f in frames_in(&buf[..n]).flatten() {
                    match f.msg {
                        MavMessage::COMMAND_LONG(c) => {
                            let lost = silent.load(Ordering::Relaxed);
                            if !lost && c.command == MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL {
                                encode_v2(&ap, &ack_for(&c, &f.header, &deny), &mut out);
                                let _ = sock.send_to(&out, to);
                            }
                            report.lock().unwrap().commands.push((now, f.header, c));
                        }
                        MavMessage::HEARTBEAT(h) => {
                            report.lock().unwrap().heartbeats.push((now, f.header, h))
                        }
                        _ => {}
                    }
                }
            }
        })
    };
    if opts.garbage {
        let mut g = 0;
        for i in 0..50_u8 {
            let junk: Vec<u8> = (0..(40 + i as usize))
                .map(|k| (k as u8).wrapping_mul(37) ^ i)
                .collect();
            g += junk.len() as u64;
            let _ = sock.send_to(&junk, opts.to);
        }
        // A well-formed frame with one payload byte flipped: a CRC error, not a crash.
        let mut bad = Vec::new();
        encode_v2(
            &MavHeader {
                system_id: 1,
                component_id: 1,
                sequence: 0,
            },
            &MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()),
            &mut bad,
        );
        bad[12] ^= 0x5A;
        g += bad.len() as u64;
        let _ = sock.send_to(&bad, opts.to);
        report.lock().unwrap().garbage_bytes = g;
    }
    let reader = TlogReader::open(tlog).expect("open the tlog");
    let started = Instant::now();
    let mut first_us = None;
    let mut offset = Duration::ZERO;
    let mut paused = false;
    let mut boot_us = 0_u64;
    let mut sent = 0;
    for frame in reader {
        let first = *first_us.get_or_insert(frame.rx_us);
        let log_s = (frame.rx_us - first) as f64 * 1e-6;
        if opts.limit_s.is_some_and(|l| log_s > l) {
            break;
        }
        if let MavMessage::RAW_IMU(d) = &frame.msg {
            boot_us = d.time_usec;
        }
        if let Some(at) = opts.pause_at_s {
            if !paused && log_s >= at {
                paused = true;
                silent.store(true, Ordering::Relaxed);
                let t0 = Instant::now();
                std::thread::sleep(Duration::from_secs_f64(opts.pause_s));
                silent.store(false, Ordering::Relaxed);
                report.lock().unwrap().pause = Some((t0, Instant::now(), boot_us));
                offset += Duration::from_secs_f64(opts.pause_s);
            }
            if paused && log_s < at + opts.skip_s {
                continue;
            }
        }
        let log_shift = if paused { opts.skip_s } else { 0.0 };
        let due =
            started + offset + Duration::from_secs_f64((log_s - log_shift).max(0.0) / opts.speed);
        let now = Instant::now();
        if due > now + Duration::from_millis(1) {
            std::thread::sleep(due - now);
        }
        if sock.send_to(&frame.raw, opts.to).is_ok() {
            sent += 1;
        }
    }
    std::thread::sleep(Duration::from_millis(300));
    done.store(true, Ordering::Relaxed);
    let _ = listener.join();
    let mut r = Arc::try_unwrap(report)
        .map(|m| m.into_inner().unwrap())
        .unwrap_or_default();
    r.frames_sent = sent;
    r
}
