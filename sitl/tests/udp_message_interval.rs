//! Over loopback UDP, as a ground station would: the vehicle streams to our socket, a
//! SET_MESSAGE_INTERVAL for RAW_IMU gets a COMMAND_ACK and changes the RAW_IMU rate (measured on
//! the messages' own boot-time stamps), and a request faster than the 400 Hz loop allows is
//! DENIED; junk datagrams are ignored.

use std::net::UdpSocket;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use mavins_sitl::{NoiseProfile, Scenario, SimConfig, Simulator, UdpOptions};
use mavlink::dialects::ardupilotmega::{MavCmd, MavMessage, MavResult, COMMAND_LONG_DATA};
use mavlink::{MavHeader, MavlinkReader};

fn receive(sock: &UdpSocket) -> Vec<(std::net::SocketAddr, MavHeader, MavMessage)> {
    let mut buf = [0u8; 2048];
    let mut out = Vec::new();
    for _ in 0..200 {
        let Ok((n, from)) = sock.recv_from(&mut buf) else {
            break;
        };
        let mut r = MavlinkReader::new(&buf[..n]);
        while let Ok((h, m)) = r.read_any_message::<MavMessage>() {
            out.push((from, h, m));
        }
    }
    out
}

fn set_interval(sock: &UdpSocket, to: std::net::SocketAddr, msg_id: f32, interval_us: f32) {
    let header = MavHeader {
        system_id: 255,
        component_id: 190,
        sequence: 0,
    };
    let cmd = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: msg_id,
        param2: interval_us,
        command: MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        target_system: 1,
        target_component: 1,
        ..Default::default()
    });
    let mut frame = Vec::new();
    mavlink::write_v2_msg(&mut frame, header, &cmd).expect("encode");
    sock.send_to(&frame, to).expect("send");
}

/// Median spacing of RAW_IMU `time_usec` among messages, µs.
fn imu_spacing(msgs: &[(std::net::SocketAddr, MavHeader, MavMessage)]) -> Option<u64> {
    let t: Vec<u64> = msgs
        .iter()
        .filter_map(|(_, _, m)| match m {
            MavMessage::RAW_IMU(d) => Some(d.time_usec),
            _ => None,
        })
        .collect();
    let mut d: Vec<u64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    d.sort_unstable();
    d.get(d.len() / 2).copied()
}

fn wait_for<F: FnMut(&[(std::net::SocketAddr, MavHeader, MavMessage)]) -> bool>(
    sock: &UdpSocket,
    all: &mut Vec<(std::net::SocketAddr, MavHeader, MavMessage)>,
    mut done: F,
) {
    let deadline = Instant::now() + Duration::from_secs(20);
    while Instant::now() < deadline {
        all.extend(receive(sock));
        if done(all) {
            return;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    panic!("timed out; got {} messages", all.len());
}

#[test]
fn set_message_interval_over_udp_is_acked_and_changes_raw_imu_rate() {
    let gcs = UdpSocket::bind("127.0.0.1:0").expect("bind");
    gcs.set_read_timeout(Some(Duration::from_millis(20)))
        .expect("timeout");
    let mut cfg = SimConfig::new(Scenario::Static, 1, NoiseProfile::Realistic);
    cfg.duration_s = Some(600.0);
    let mut sim = Simulator::new(cfg).expect("cfg");
    let stop = Arc::new(AtomicBool::new(false));
    let opts = UdpOptions {
        target: gcs.local_addr().expect("addr"),
        bind: "127.0.0.1:0".parse().expect("addr"),
        speedup: 4.0,
        stop: Some(stop.clone()),
    };
    let vehicle = std::thread::spawn(move || sim.run_udp(&opts));

    // Default stream: RAW_IMU every 5000 µs, from system 1 component 1.
    let mut before = Vec::new();
    wait_for(&gcs, &mut before, |m| {
        m.iter()
            .filter(|(_, _, m)| matches!(m, MavMessage::RAW_IMU(_)))
            .count()
            > 200
    });
    assert_eq!(imu_spacing(&before), Some(5000));
    assert!(before
        .iter()
        .all(|(_, h, _)| h.system_id == 1 && h.component_id == 1));
    let vehicle_addr = before[0].0;

    // Junk first (a truncated MAVLink 2 header, then noise): ignored, the vehicle carries on.
    gcs.send_to(&[0xFD, 0x09, 0, 0, 0, 1, 1, 0x4C, 0], vehicle_addr)
        .expect("send");
    let noise: Vec<u8> = (0..1500u32)
        .map(|i| ((i * 2_654_435_761u32) >> 24) as u8)
        .collect();
    gcs.send_to(&noise, vehicle_addr).expect("send");

    // 100 Hz: accepted, and the spacing becomes 10 000 µs.
    set_interval(&gcs, vehicle_addr, 27.0, 10_000.0);
    let mut after = Vec::new();
    wait_for(&gcs, &mut after, |m| {
        let acked = m
            .iter()
            .position(|(_, _, m)| matches!(m, MavMessage::COMMAND_ACK(_)));
        acked.is_some_and(|i| {
            m[i..]
                .iter()
                .filter(|(_, _, m)| matches!(m, MavMessage::RAW_IMU(_)))
                .count()
                > 100
        })
    });
    let i = after
        .iter()
        .position(|(_, _, m)| matches!(m, MavMessage::COMMAND_ACK(_)))
        .expect("ack");
    let MavMessage::COMMAND_ACK(ack) = &after[i].2 else {
        unreachable!()
    };
    assert_eq!(ack.command, MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL);
    assert_eq!(ack.result, MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!((ack.target_system, ack.target_component), (255, 190));
    assert_eq!(imu_spacing(&after[i + 1..]), Some(10_000));

    // 400 Hz: denied (faster than 0.8 × the 400 Hz loop), rate unchanged.
    set_interval(&gcs, vehicle_addr, 27.0, 2_500.0);
    let mut denied = Vec::new();
    wait_for(&gcs, &mut denied, |m| {
        m.iter().any(|(_, _, m)| matches!(m, MavMessage::COMMAND_ACK(a) if a.result == MavResult::MAV_RESULT_DENIED))
    });
    assert_eq!(imu_spacing(&denied), Some(10_000));

    stop.store(true, Ordering::Relaxed);
    let summary = vehicle.join().expect("thread").expect("run_udp");
    assert!(
        summary.frames_received >= 2 && summary.frames_sent > 400,
        "{summary:?}"
    );
}
