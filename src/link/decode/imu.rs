//! IMU messages → `Imu` samples (and the `Mag` sample carried in the same message, converted by
//! [`super::air_data`]).
//!
//! | message | fields | conversion |
//! |---|---|---|
//! | RAW_IMU (27) | accel mG, gyro mrad/s, mag mGauss, temperature cdegC (ArduPilot's scaled use of a "raw" message) | × 9.80665e-3, × 1e-3, × 1e-3 (configurable `raw_imu_*_scale`), × 0.01 |
//! | SCALED_IMU/2/3 (26/116/129) | the same units, `time_boot_ms` | the same, fixed by the spec |
//!
//! From ArduPilot, the accel, gyro and mag counts of both are truncated toward zero by the sender,
//! so each count is read as the centre of its interval, q + ½·sign(q) ([`super::truncated`]);
//! from other senders as is. Their samples carry the size of one count (`Imu::truncated_lsb`):
//! a count 0 hides anything within ±1 count, which the filter's gyro bias must not forget.
//! | HIGHRES_IMU (105) | accel m/s², gyro rad/s, temperature °C; mag gauss (PX4) or mGauss × 1000 (ArduPilot) | as is; mag see `air_data` |
//!
//! Body axes forward-right-down, specific force (z ≈ −g at rest). Only the primary stream
//! ([`super::Decoder::primary_imu`]) is emitted unless `emit_secondary_imus`; the primary stream's
//! clock defines autopilot reboots.

use mavlink::dialects::ardupilotmega::{
    HIGHRES_IMU_DATA, RAW_IMU_DATA, SCALED_IMU2_DATA, SCALED_IMU3_DATA, SCALED_IMU_DATA,
};

use super::air_data::{highres_mag, mag_counts};
use super::ctx::Ctx;
use super::truncated::centre3;
use super::units::{v3, STANDARD_GRAVITY};
use super::{AutopilotKind, ImuStream};
use crate::link::timeline::StreamKey;
use crate::sample::{Imu, ImuLsb, Mag, SampleData};
use nalgebra::Vector3;

/// RAW_IMU (27): scales from `[decode] raw_imu_*_scale` (ArduPilot: mG, mrad/s, mGauss).
pub fn raw_imu(ctx: &mut Ctx, d: &RAW_IMU_DATA) {
    let Some(primary) = emitted(ctx, ImuStream::RawImu) else {
        return;
    };
    let c = ctx.cfg();
    let (a, g, m) = (
        c.raw_imu_accel_scale,
        c.raw_imu_gyro_scale,
        c.raw_imu_mag_scale,
    );
    let counts = Counts::read(ctx, [d.xacc, d.yacc, d.zacc], [d.xgyro, d.ygyro, d.zgyro]);
    let imu = Imu {
        accel_mps2: counts.acc * a,
        gyro_rps: counts.gyro * g,
        temperature_c: temperature_cdeg(d.temperature),
        truncated_lsb: counts.lsb(a, g),
    };
    let mag = counts.mag([d.xmag, d.ymag, d.zmag], m);
    emit(ctx, primary, (27, d.id), d.time_usec, imu, mag);
}

/// HIGHRES_IMU (105): SI floats; the mag bits of `fields_updated` say whether mag is new.
pub fn highres_imu(ctx: &mut Ctx, d: &HIGHRES_IMU_DATA) {
    let Some(primary) = emitted(ctx, ImuStream::HighresImu) else {
        return;
    };
    let imu = Imu {
        accel_mps2: v3(d.xacc, d.yacc, d.zacc),
        gyro_rps: v3(d.xgyro, d.ygyro, d.zgyro),
        temperature_c: Some(f64::from(d.temperature)),
        truncated_lsb: None,
    };
    let mag = highres_mag(ctx.kind(), ctx.cfg(), d);
    emit(ctx, primary, (105, d.id), d.time_usec, imu, mag);
}

/// One SCALED_IMU, SCALED_IMU2 or SCALED_IMU3 (one field layout, three message types).
pub struct Scaled {
    stream: ImuStream,
    msg_id: u32,
    /// Sample instance when emitted as a secondary IMU: 0, 1, 2 for SCALED_IMU, 2, 3.
    instance: u8,
    time_boot_ms: u32,
    acc: [i16; 3],
    gyro: [i16; 3],
    mag: [i16; 3],
    temperature: i16,
}

/// SCALED_IMU* → [`Scaled`] with the message's stream, id and instance.
macro_rules! scaled_from {
    ($($data:ty => ($stream:expr, $id:expr, $instance:expr)),*) => {$(
        impl From<&$data> for Scaled {
            fn from(d: &$data) -> Self {
                Scaled {
                    stream: $stream,
                    msg_id: $id,
                    instance: $instance,
                    time_boot_ms: d.time_boot_ms,
                    acc: [d.xacc, d.yacc, d.zacc],
                    gyro: [d.xgyro, d.ygyro, d.zgyro],
                    mag: [d.xmag, d.ymag, d.zmag],
                    temperature: d.temperature,
                }
            }
        }
    )*};
}

scaled_from!(
    SCALED_IMU_DATA => (ImuStream::ScaledImu, 26, 0),
    SCALED_IMU2_DATA => (ImuStream::ScaledImu2, 116, 1),
    SCALED_IMU3_DATA => (ImuStream::ScaledImu3, 129, 2)
);

/// SCALED_IMU* (mG, mrad/s, mGauss, cdegC per the spec) → SI.
pub fn scaled(ctx: &mut Ctx, s: Scaled) {
    let Some(primary) = emitted(ctx, s.stream) else {
        return;
    };
    let counts = Counts::read(ctx, s.acc, s.gyro);
    let (a, g) = (STANDARD_GRAVITY * 1e-3, 1e-3);
    let imu = Imu {
        accel_mps2: counts.acc * a,
        gyro_rps: counts.gyro * g,
        temperature_c: temperature_cdeg(s.temperature),
        truncated_lsb: counts.lsb(a, g),
    };
    let mag = counts.mag(s.mag, 1e-3);
    let raw_us = u64::from(s.time_boot_ms) * 1000;
    emit(ctx, primary, (s.msg_id, s.instance), raw_us, imu, mag);
}

/// The int16 accel and gyro counts of RAW_IMU / SCALED_IMU* as expected values, counts; with
/// whether the sender truncates (ArduPilot, [`super::truncated`]) for the mag counts.
struct Counts {
    acc: Vector3<f64>,
    gyro: Vector3<f64>,
    truncating: bool,
}

impl Counts {
    fn read(ctx: &Ctx, acc: [i16; 3], gyro: [i16; 3]) -> Self {
        let truncating = ctx.kind() == Some(AutopilotKind::ArduPilot);
        let read = |q: [i16; 3]| {
            let c = if truncating {
                centre3(q)
            } else {
                q.map(f64::from)
            };
            Vector3::from(c)
        };
        Self {
            acc: read(acc),
            gyro: read(gyro),
            truncating,
        }
    }

    /// One count (accel m/s², gyro rad/s per count) when the sender truncates: the reading's
    /// dead zone for the filter (`Imu::truncated_lsb`).
    fn lsb(&self, accel_mps2: f64, gyro_rps: f64) -> Option<ImuLsb> {
        self.truncating.then_some(ImuLsb {
            accel_mps2,
            gyro_rps,
        })
    }

    /// The mag counts → gauss (`scale` gauss per count); all zero = no compass
    /// ([`mag_counts`], here read as interval centres when the sender truncates).
    fn mag(&self, q: [i16; 3], scale: f64) -> Option<Mag> {
        if !self.truncating {
            return mag_counts(q, scale);
        }
        (q != [0, 0, 0]).then(|| Mag {
            field_gauss: Vector3::from(centre3(q)) * scale,
        })
    }
}

/// IMU temperature in cdegC → °C; 0 means "not provided" (RAW_IMU/SCALED_IMU.temperature: a sensor
/// at exactly 0 °C sends 1).
fn temperature_cdeg(t: i16) -> Option<f64> {
    (t != 0).then(|| f64::from(t) * 0.01)
}

/// Whether `stream`'s samples are emitted (`Some`), and if so whether it is the primary stream:
/// asked before converting, since the others yield nothing (neither emitted nor placed).
fn emitted(ctx: &Ctx, stream: ImuStream) -> Option<bool> {
    let primary = stream == ctx.primary_imu();
    (primary || ctx.cfg().emit_secondary_imus).then_some(primary)
}

/// Place and push an IMU sample (and its mag) of an emitted stream ([`emitted`]); `key` is its
/// message id and the instance it has as a secondary stream.
#[inline(always)]
fn emit(ctx: &mut Ctx, primary: bool, key: StreamKey, raw_us: u64, imu: Imu, mag: Option<Mag>) {
    let Some(t) = ctx.place_imu(primary, key, raw_us) else {
        return;
    };
    let instance = if primary { 0 } else { key.1 };
    ctx.push(t, instance, SampleData::Imu(imu));
    if let Some(m) = mag {
        ctx.push(t, instance, SampleData::Mag(m));
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::{
        ardupilot_decoder, decoder_with, from_autopilot, only, px4_decoder,
    };
    use super::super::DecodeConfig;
    use super::*;
    use mavlink::dialects::ardupilotmega::{HighresImuUpdatedFlags, MavAutopilot, MavMessage};

    #[test]
    fn raw_imu_units_and_missing_mag() {
        let mut d = ardupilot_decoder();
        let m = MavMessage::RAW_IMU(RAW_IMU_DATA {
            time_usec: 5000,
            zacc: -1000,
            xgyro: 100,
            temperature: 4512,
            ..Default::default()
        });
        let s = from_autopilot(&mut d, 7, m);
        let SampleData::Imu(imu) = only(&s) else {
            panic!("not imu (all-zero mag is not emitted)")
        };
        // ArduPilot truncates: −1000 mG stands for (−1001, −1000] mG, centre −1000.5 mG
        // = −9.8115533 m/s²; 100 mrad/s for [100, 101), centre 0.1005 rad/s; 4512 cdegC = 45.12 °C.
        assert!((imu.accel_mps2.z + 1.0005 * 9.80665).abs() < 1e-12);
        assert!((imu.gyro_rps.x - 0.1005).abs() < 1e-12);
        assert_eq!(imu.accel_mps2.x, 0.0, "0 stands for (−1, 1): centre 0");
        assert_eq!(imu.temperature_c, Some(45.12));
        assert_eq!((s[0].t_us, s[0].rx_us), (5000, 7));
        // One count, the dead zone's half-width: 1 mG, 1 mrad/s at the default scales.
        let lsb = imu.truncated_lsb.expect("ArduPilot truncates");
        assert!((lsb.accel_mps2 - 9.80665e-3).abs() < 1e-15 && (lsb.gyro_rps - 1e-3).abs() < 1e-15);
    }

    #[test]
    fn raw_imu_mag_is_milligauss() {
        let mut d = ardupilot_decoder();
        let m = MavMessage::RAW_IMU(RAW_IMU_DATA {
            time_usec: 5000,
            xmag: 230,
            ymag: -40,
            zmag: 520,
            ..Default::default()
        });
        let s = from_autopilot(&mut d, 0, m);
        assert_eq!(s.len(), 2);
        let SampleData::Mag(mag) = s[1].data else {
            panic!("not mag")
        };
        // Truncated by ArduPilot: the centres 230.5, −40.5, 520.5 mGauss.
        let centre = nalgebra::Vector3::new(0.2305, -0.0405, 0.5205);
        assert!((mag.field_gauss - centre).norm() < 1e-12);
        assert_eq!(s[1].t_us, s[0].t_us, "mag shares the IMU stamp");
    }

    #[test]
    fn scaled_imu2_is_a_secondary_stream_with_time_boot_ms() {
        let m = MavMessage::SCALED_IMU2(SCALED_IMU2_DATA {
            time_boot_ms: 1234,
            xacc: 500,
            zgyro: -20,
            ..Default::default()
        });
        let mut d = ardupilot_decoder();
        assert!(
            from_autopilot(&mut d, 0, m.clone()).is_empty(),
            "RAW_IMU is primary"
        );
        let cfg = DecodeConfig {
            emit_secondary_imus: true,
            ..DecodeConfig::default()
        };
        let mut d = decoder_with(MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA, cfg);
        let s = from_autopilot(&mut d, 0, m);
        let SampleData::Imu(imu) = only(&s) else {
            panic!("not imu")
        };
        assert_eq!((s[0].t_us, s[0].source.instance), (1_234_000, 1));
        // ArduPilot's send_scaled_imu truncates like send_raw_imu: centres 500.5 mG, −20.5 mrad/s.
        assert!((imu.accel_mps2.x - 0.5005 * STANDARD_GRAVITY).abs() < 1e-12);
        assert!((imu.gyro_rps.z + 0.0205).abs() < 1e-12);
        assert_eq!(imu.temperature_c, None, "0 cdegC means not provided");
    }

    #[test]
    fn counts_from_other_autopilots_are_read_as_sent() {
        // The MAVLink spec does not say how the sender rounds; only ArduPilot is known to truncate.
        let m = MavMessage::RAW_IMU(RAW_IMU_DATA {
            time_usec: 5000,
            zacc: -1000,
            xgyro: 100,
            xmag: 230,
            ..Default::default()
        });
        for autopilot in [
            MavAutopilot::MAV_AUTOPILOT_PX4,
            MavAutopilot::MAV_AUTOPILOT_GENERIC,
        ] {
            // RAW_IMU as the primary stream whatever the autopilot (PX4's default is HIGHRES_IMU).
            let cfg = DecodeConfig {
                primary_imu: ImuStream::RawImu,
                ..DecodeConfig::default()
            };
            let mut d = decoder_with(autopilot, cfg);
            let s = from_autopilot(&mut d, 0, m.clone());
            assert_eq!(s.len(), 2, "{autopilot:?}: IMU and mag");
            let SampleData::Imu(imu) = s[0].data else {
                panic!("not imu")
            };
            assert!((imu.accel_mps2.z + 9.80665).abs() < 1e-12, "{autopilot:?}");
            assert!((imu.gyro_rps.x - 0.1).abs() < 1e-12, "{autopilot:?}");
            let SampleData::Mag(mag) = s[1].data else {
                panic!("not mag")
            };
            assert!((mag.field_gauss.x - 0.23).abs() < 1e-12, "{autopilot:?}");
            assert_eq!(imu.truncated_lsb, None, "{autopilot:?}: no dead zone known");
        }
    }

    #[test]
    fn highres_imu_is_si_and_px4_mag_is_gauss_when_updated() {
        let mut d = px4_decoder();
        let mut h = HIGHRES_IMU_DATA {
            time_usec: 10_000,
            zacc: -9.81,
            ygyro: 0.25,
            xmag: 0.21,
            zmag: 0.43,
            temperature: 31.5,
            fields_updated: HighresImuUpdatedFlags::from_bits_truncate(0x3F),
            ..Default::default()
        };
        let s = from_autopilot(&mut d, 0, MavMessage::HIGHRES_IMU(h.clone()));
        let SampleData::Imu(imu) = only(&s) else {
            panic!("0x3F: accel and gyro only, no new mag")
        };
        assert!((imu.accel_mps2.z + 9.81).abs() < 1e-6 && (imu.gyro_rps.y - 0.25).abs() < 1e-7);
        assert!((imu.temperature_c.expect("°C") - 31.5).abs() < 1e-9);
        h.time_usec = 15_000;
        h.fields_updated = HighresImuUpdatedFlags::from_bits_truncate(0x1FF);
        let s = from_autopilot(&mut d, 0, MavMessage::HIGHRES_IMU(h));
        let SampleData::Mag(m) = s[1].data else {
            panic!("not mag")
        };
        assert!((m.field_gauss.x - 0.21).abs() < 1e-7 && (m.field_gauss.z - 0.43).abs() < 1e-7);
    }

    #[test]
    fn imu_repeats_are_out_of_order() {
        let mut d = ardupilot_decoder();
        let m = MavMessage::RAW_IMU(RAW_IMU_DATA {
            time_usec: 5000,
            ..Default::default()
        });
        assert_eq!(from_autopilot(&mut d, 0, m.clone()).len(), 1);
        assert!(from_autopilot(&mut d, 0, m).is_empty());
        assert_eq!(d.stats().out_of_order, 1);
    }
}
