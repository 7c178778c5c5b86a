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

/// Does the decoder read messages with this id?
pub fn decoder_wants(msg_id: u32) -> bool {
    DECODER_IDS.binary_search(&msg_id).is_ok()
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
        assert!(decoder_wants(27) && !decoder_wants(1) && !decoder_wants(9001));
    }
}
