//! Forged traffic for the hardening tests and the `reboot_storm` benchmark: a vehicle
//! HEARTBEAT as ArduPilot sends it, and the reboot-storm RAW_IMU frame (`time_usec` alternating
//! 100 s / 0, so every frame is a backward clock step the decoder takes for a reboot), and the
//! storm's sending and reply counting over UDP that both run.

use std::net::{SocketAddr, UdpSocket};

use mavlink::dialects::ardupilotmega::{
    MavAutopilot, MavMessage, MavModeFlag, MavState, MavType, HEARTBEAT_DATA, RAW_IMU_DATA,
};
use mavlink::{MavHeader, Message};

use crate::link::frame::{encode_v2, frames_in};

/// An ArduPilot quadrotor's HEARTBEAT.
pub fn vehicle_heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_QUADROTOR,
        autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_STANDBY,
        mavlink_version: 3,
    })
}

/// Frame `msg` as MAVLink 2 from (system, component).
pub fn frame(system: u8, component: u8, msg: &MavMessage) -> Vec<u8> {
    let mut out = Vec::new();
    encode_v2(
        &MavHeader {
            system_id: system.into(),
            component_id: component,
            sequence: 0,
        },
        msg,
        &mut out,
    );
    out
}

/// Frame `n` of the reboot storm from 1/1: a HEARTBEAT before every 400th RAW_IMU (so the
/// sender is locked onto), then RAW_IMU at rest (1 g up, a plausible field) with `time_usec`
/// 100 s + n mod 1000 µs for even `n` and n mod 1000 µs for odd `n`.
pub fn reboot_storm_frames(n: u64) -> Vec<Vec<u8>> {
    let mut out = Vec::with_capacity(2);
    if n.is_multiple_of(400) {
        out.push(frame(1, 1, &vehicle_heartbeat()));
    }
    let t = if n.is_multiple_of(2) { 100_000_000 } else { 0 } + n % 1000;
    let imu = MavMessage::RAW_IMU(RAW_IMU_DATA {
        time_usec: t,
        zacc: -1000,
        xmag: 200,
        ymag: 50,
        zmag: 400,
        ..Default::default()
    });
    out.push(frame(1, 1, &imu));
    out
}

/// Send frame `n` of the reboot storm from `s` to `ap` (a datagram lost is part of the storm).
pub fn send_storm_frame(s: &UdpSocket, ap: SocketAddr, n: u64) {
    for f in reboot_storm_frames(n) {
        let _ = s.send_to(&f, ap);
    }
}

/// Frames with message id `id` in the datagrams waiting on the non-blocking socket `s`, read
/// through `buf` (until nothing more is waiting).
pub fn count_waiting(s: &UdpSocket, buf: &mut [u8], id: u32) -> u64 {
    let mut count = 0;
    while let Ok(k) = s.recv(buf) {
        count += frames_in(&buf[..k])
            .flatten()
            .filter(|f| f.msg.message_id() == id)
            .count() as u64;
    }
    count
}
