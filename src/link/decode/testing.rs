//! Test helpers for the family decoders' unit tests: headers, heartbeats, a decoder that has
//! seen its autopilot.

use mavlink::dialects::ardupilotmega::{
    MavAutopilot, MavMessage, MavModeFlag, MavState, MavType, HEARTBEAT_DATA,
};
use mavlink::MavHeader;

use super::{DecodeConfig, Decoder};
use crate::sample::{Sample, SampleData};

pub fn hdr(system_id: u32, component_id: u8) -> MavHeader {
    MavHeader {
        system_id,
        component_id,
        sequence: 0,
    }
}

pub fn heartbeat(autopilot: MavAutopilot, mavtype: MavType) -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype,
        autopilot,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_STANDBY,
        mavlink_version: 3,
    })
}

/// A decoder with `cfg` that has seen a quadrotor HEARTBEAT from `autopilot` (system 1, comp. 1).
pub fn decoder_with(autopilot: MavAutopilot, cfg: DecodeConfig) -> Decoder {
    let mut d = Decoder::new(cfg);
    let hb = heartbeat(autopilot, MavType::MAV_TYPE_QUADROTOR);
    assert!(d.decode(0, &hdr(1, 1), &hb).is_empty());
    d
}

pub fn ardupilot_decoder() -> Decoder {
    decoder_with(
        MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        DecodeConfig::default(),
    )
}

pub fn px4_decoder() -> Decoder {
    decoder_with(MavAutopilot::MAV_AUTOPILOT_PX4, DecodeConfig::default())
}

/// Decode `msg` from the autopilot component (system 1, component 1) received at `rx_us`.
pub fn from_autopilot(d: &mut Decoder, rx_us: u64, msg: MavMessage) -> Vec<Sample> {
    d.decode(rx_us, &hdr(1, 1), &msg)
}

/// The one sample's data, panicking (test failure) when there is not exactly one.
pub fn only(samples: &[Sample]) -> &SampleData {
    assert_eq!(samples.len(), 1, "expected one sample: {samples:?}");
    &samples[0].data
}
