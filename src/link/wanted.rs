//! The message ids the decoder turns into samples (or needs to learn the autopilot): the
//! `ardupilotmega` ids of every message [`super::decode::Decoder`] matches on. A replay that
//! writes no output tlog steps over every other frame by its length, without a checksum or a
//! payload decode (see [`super::tlog::TlogReader::only`]).
//!
//! Keep this list in step with the decoder's `match`: `tests/replay_fast.rs` feeds every other
//! message of the dialect to a decoder and checks it yields nothing, and replays every shared log
//! both ways to the same bytes.

/// Ids (<https://mavlink.io/en/messages/common.html>, `ardupilotmega.xml`) of the messages the
/// decoder reads, in id order.
pub const DECODER_IDS: [u32; 19] = [
    0,    // HEARTBEAT: which system is the autopilot, and which firmware
    24,   // GPS_RAW_INT
    26,   // SCALED_IMU
    27,   // RAW_IMU
    29,   // SCALED_PRESSURE
    30,   // ATTITUDE (the autopilot's own, for scoring)
    33,   // GLOBAL_POSITION_INT (the autopilot's own, for scoring)
    102,  // VISION_POSITION_ESTIMATE
    105,  // HIGHRES_IMU
    106,  // OPTICAL_FLOW_RAD
    108,  // SIM_STATE (truth)
    115,  // HIL_STATE_QUATERNION (truth)
    116,  // SCALED_IMU2
    129,  // SCALED_IMU3
    132,  // DISTANCE_SENSOR
    164,  // SIMSTATE (truth)
    232,  // GPS_INPUT
    331,  // ODOMETRY
    9000, // WHEEL_DISTANCE
];

/// Ids below this are answered from a bit table, the rest from the list.
const TABLE_IDS: usize = 512;

/// One bit per id below `TABLE_IDS`: set for the decoder's ids.
const TABLE: [u64; TABLE_IDS / 64] = {
    let mut t = [0_u64; TABLE_IDS / 64];
    let mut i = 0;
    while i < DECODER_IDS.len() {
        let id = DECODER_IDS[i] as usize;
        if id < TABLE_IDS {
            t[id / 64] |= 1 << (id % 64);
        }
        i += 1;
    }
    t
};

/// Does the decoder read messages with this id?
pub fn decoder_wants(msg_id: u32) -> bool {
    let id = msg_id as usize;
    if id < TABLE_IDS {
        TABLE[id / 64] & (1 << (id % 64)) != 0
    } else {
        DECODER_IDS.binary_search(&msg_id).is_ok()
    }
}

/// HEARTBEAT and the IMU messages: all a decoder needs, once it has placed its first IMU
/// sample, to put later IMU samples on the same timeline (the primary IMU stream alone defines
/// reboots from then on: `timeline`). A replay's clock-fit pass reads only these after that.
pub fn imu_clock_wants(msg_id: u32) -> bool {
    matches!(msg_id, 0 | 26 | 27 | 105 | 116 | 129)
}

/// [`imu_clock_wants`] narrowed to what a decoder with `cfg` places on its timeline: HEARTBEAT
/// and the messages that can carry its primary IMU stream (RAW_IMU or HIGHRES_IMU with `auto`,
/// the one named otherwise). The other IMU messages are not emitted, nor placed, unless
/// `emit_secondary_imus` (then this is [`imu_clock_wants`]): a clock-fit pass reads the same IMU
/// samples without them.
pub fn imu_clock_ids(cfg: &super::decode::DecodeConfig) -> fn(u32) -> bool {
    use super::decode::ImuStream;
    if cfg.emit_secondary_imus {
        return imu_clock_wants;
    }
    match cfg.primary_imu {
        ImuStream::Auto => |id| matches!(id, 0 | 27 | 105),
        ImuStream::RawImu => |id| matches!(id, 0 | 27),
        ImuStream::ScaledImu => |id| matches!(id, 0 | 26),
        ImuStream::ScaledImu2 => |id| matches!(id, 0 | 116),
        ImuStream::ScaledImu3 => |id| matches!(id, 0 | 129),
        ImuStream::HighresImu => |id| matches!(id, 0 | 105),
    }
}

/// [`decoder_wants`] without the IMU messages a decoder with this primary stream (resolved,
/// [`super::decode::Decoder::primary_imu`]) neither emits nor places: the ids a replay's decoding
/// thread reads once the autopilot's firmware (hence the primary stream) is known. With
/// `emit_secondary_imus` every IMU message yields samples: then this is [`decoder_wants`].
pub fn decoder_ids_for(primary: super::decode::ImuStream, emit_secondary: bool) -> fn(u32) -> bool {
    use super::decode::ImuStream;
    /// The IMU ids (SCALED_IMU, RAW_IMU, HIGHRES_IMU, SCALED_IMU2, SCALED_IMU3).
    const fn is_imu(id: u32) -> bool {
        matches!(id, 26 | 27 | 105 | 116 | 129)
    }
    if emit_secondary {
        return decoder_wants;
    }
    match primary {
        ImuStream::Auto => decoder_wants,
        ImuStream::RawImu => |id| decoder_wants(id) && (id == 27 || !is_imu(id)),
        ImuStream::ScaledImu => |id| decoder_wants(id) && (id == 26 || !is_imu(id)),
        ImuStream::ScaledImu2 => |id| decoder_wants(id) && (id == 116 || !is_imu(id)),
        ImuStream::ScaledImu3 => |id| decoder_wants(id) && (id == 129 || !is_imu(id)),
        ImuStream::HighresImu => |id| decoder_wants(id) && (id == 105 || !is_imu(id)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_are_sorted_unique_and_name_the_decoders_messages() {
        assert!(DECODER_IDS.windows(2).all(|w| w[0] < w[1]));
        use mavlink::dialects::ardupilotmega::MavMessage;
        use mavlink::Message;
        let names: Vec<&str> = DECODER_IDS
            .iter()
            .map(|&id| MavMessage::default_message_from_id(id).map_or("?", |m| m.message_name()))
            .collect();
        assert_eq!(
            names,
            [
                "HEARTBEAT",
                "GPS_RAW_INT",
                "SCALED_IMU",
                "RAW_IMU",
                "SCALED_PRESSURE",
                "ATTITUDE",
                "GLOBAL_POSITION_INT",
                "VISION_POSITION_ESTIMATE",
                "HIGHRES_IMU",
                "OPTICAL_FLOW_RAD",
                "SIM_STATE",
                "HIL_STATE_QUATERNION",
                "SCALED_IMU2",
                "SCALED_IMU3",
                "DISTANCE_SENSOR",
                "SIMSTATE",
                "GPS_INPUT",
                "ODOMETRY",
                "WHEEL_DISTANCE"
            ]
        );
        let table: Vec<u32> = (0..20_000).filter(|&id| decoder_wants(id)).collect();
        assert_eq!(table, DECODER_IDS);
    }
}
