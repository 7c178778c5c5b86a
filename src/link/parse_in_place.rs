//! Decode a frame's payload straight into a message slot the caller keeps.
//!
//! `MavMessage::parse` returns the message by value: a dialect message is a few hundred bytes
//! (the size of its largest variant), so storing the result copies all of them for every frame,
//! however small the message. For the messages the decoder reads ([`super::wanted`]) this writes
//! the variant in place instead, so only the message's own fields are stored; every other id goes
//! through `MavMessage::parse`. Each arm is what `MavMessage::parse` does for that id
//! (`DATA::deser(version, payload).map(MavMessage::VARIANT)`, the dialect's generated code), so
//! the result is the same message, or the same error.

use mavlink::dialects::ardupilotmega::{
    MavMessage, ATTITUDE_DATA, DISTANCE_SENSOR_DATA, GLOBAL_POSITION_INT_DATA, GPS_INPUT_DATA,
    GPS_RAW_INT_DATA, HEARTBEAT_DATA, HIGHRES_IMU_DATA, HIL_STATE_QUATERNION_DATA, ODOMETRY_DATA,
    OPTICAL_FLOW_RAD_DATA, RAW_IMU_DATA, SCALED_IMU2_DATA, SCALED_IMU3_DATA, SCALED_IMU_DATA,
    SCALED_PRESSURE_DATA, SIMSTATE_DATA, SIM_STATE_DATA, VISION_POSITION_ESTIMATE_DATA,
    WHEEL_DISTANCE_DATA,
};
use mavlink::error::ParserError;
use mavlink::{MavlinkVersion, Message, MessageData};

/// Generates [`parse_into`] for the listed variants (and the list the tests check).
macro_rules! in_place {
    ($($variant:ident => $data:ident),* $(,)?) => {
        /// Decode the payload of a frame of `msg_id` into `slot`; on an error `slot` is left as
        /// it was (and must not be read as this frame's message).
        #[inline]
        pub fn parse_into(
            slot: &mut MavMessage,
            version: MavlinkVersion,
            msg_id: u32,
            payload: &[u8],
        ) -> Result<(), ParserError> {
            match msg_id {
                $(<$data as MessageData>::ID => {
                    *slot = MavMessage::$variant($data::deser(version, payload)?);
                })*
                _ => *slot = MavMessage::parse(version, msg_id, payload)?,
            }
            Ok(())
        }

        /// The ids [`parse_into`] writes in place.
        #[cfg(test)]
        const IN_PLACE_IDS: &[u32] = &[$(<$data as MessageData>::ID),*];
    };
}

in_place!(
    HEARTBEAT => HEARTBEAT_DATA,
    GPS_RAW_INT => GPS_RAW_INT_DATA,
    SCALED_IMU => SCALED_IMU_DATA,
    RAW_IMU => RAW_IMU_DATA,
    SCALED_PRESSURE => SCALED_PRESSURE_DATA,
    ATTITUDE => ATTITUDE_DATA,
    GLOBAL_POSITION_INT => GLOBAL_POSITION_INT_DATA,
    VISION_POSITION_ESTIMATE => VISION_POSITION_ESTIMATE_DATA,
    HIGHRES_IMU => HIGHRES_IMU_DATA,
    OPTICAL_FLOW_RAD => OPTICAL_FLOW_RAD_DATA,
    SIM_STATE => SIM_STATE_DATA,
    HIL_STATE_QUATERNION => HIL_STATE_QUATERNION_DATA,
    SCALED_IMU2 => SCALED_IMU2_DATA,
    SCALED_IMU3 => SCALED_IMU3_DATA,
    DISTANCE_SENSOR => DISTANCE_SENSOR_DATA,
    SIMSTATE => SIMSTATE_DATA,
    GPS_INPUT => GPS_INPUT_DATA,
    ODOMETRY => ODOMETRY_DATA,
    WHEEL_DISTANCE => WHEEL_DISTANCE_DATA,
);

/// A slot's value before any frame was decoded into it.
pub fn empty_slot() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA::default())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::wanted::DECODER_IDS;

    #[test]
    fn the_decoder_ids_are_written_in_place() {
        let mut ids = IN_PLACE_IDS.to_vec();
        ids.sort_unstable();
        assert_eq!(ids, DECODER_IDS);
    }

    /// Same message, or the same error, as `MavMessage::parse`, for every id written in place
    /// and a few that are not, on pseudo-random payloads of every length up to past the
    /// largest (too long is an error; short ones are zero-filled; some bytes are invalid
    /// enum values).
    #[test]
    fn in_place_equals_the_dialect_parse() {
        let mut x = 0x9E37_79B9_u32;
        let mut next = || {
            x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (x >> 24) as u8
        };
        let others = [
            1_u32, 2, 22, 31, 32, 36, 62, 74, 163, 178, 193, 241, 253, 60_000,
        ];
        let mut slot = empty_slot();
        let mut errors = 0;
        for &id in IN_PLACE_IDS.iter().chain(&others) {
            for version in [MavlinkVersion::V1, MavlinkVersion::V2] {
                for len in 0..=260_usize {
                    for _ in 0..3 {
                        let payload: Vec<u8> = (0..len).map(|_| next()).collect();
                        let want = MavMessage::parse(version, id, &payload);
                        let got = parse_into(&mut slot, version, id, &payload).map(|()| &slot);
                        match (&want, got) {
                            // Debug text, not `==`: random payloads hold NaNs.
                            (Ok(w), Ok(g)) => {
                                assert_eq!(format!("{w:?}"), format!("{g:?}"), "id {id} len {len}");
                            }
                            (Err(w), Err(g)) => {
                                errors += 1;
                                assert_eq!(format!("{w:?}"), format!("{g:?}"), "id {id}");
                            }
                            (w, g) => panic!("id {id} len {len}: {w:?} vs {g:?}"),
                        }
                    }
                }
            }
        }
        assert!(errors > 0, "the errors were compared too");
    }
}
