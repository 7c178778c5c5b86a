//! IMU messages → `Imu` samples (and the `Mag` sample carried in the same message, converted by
//! [`super::air_data`]).
//!
//! | message | fields | conversion |
//! |---|---|---|
//! | RAW_IMU (27) | accel mG, gyro mrad/s, mag mGauss, temperature cdegC (ArduPilot's scaled use of a "raw" message) | × 9.80665e-3, × 1e-3, × 1e-3 (configurable `raw_imu_*_scale`), × 0.01 |
//! | SCALED_IMU/2/3 (26/116/129) | the same units, `time_boot_ms` | the same, fixed by the spec |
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
use super::units::{v3, STANDARD_GRAVITY};
use super::ImuStream;
use crate::sample::{Imu, Mag, SampleData};

/// RAW_IMU (27): scales from `[decode] raw_imu_*_scale` (ArduPilot: mG, mrad/s, mGauss).
pub fn raw_imu(ctx: &mut Ctx, d: &RAW_IMU_DATA) {
    let c = ctx.cfg();
    let (a, g, m) = (
        c.raw_imu_accel_scale,
        c.raw_imu_gyro_scale,
        c.raw_imu_mag_scale,
    );
    let imu = Imu {
        accel_mps2: v3(d.xacc, d.yacc, d.zacc) * a,
        gyro_rps: v3(d.xgyro, d.ygyro, d.zgyro) * g,
        temperature_c: temperature_cdeg(d.temperature),
    };
    let mag = mag_counts([d.xmag, d.ymag, d.zmag], m);
    emit(ctx, ImuStream::RawImu, 27, d.id, d.time_usec, imu, mag);
}

/// HIGHRES_IMU (105): SI floats; the mag bits of `fields_updated` say whether mag is new.
pub fn highres_imu(ctx: &mut Ctx, d: &HIGHRES_IMU_DATA) {
    let imu = Imu {
        accel_mps2: v3(d.xacc, d.yacc, d.zacc),
        gyro_rps: v3(d.xgyro, d.ygyro, d.zgyro),
        temperature_c: Some(f64::from(d.temperature)),
    };
    let mag = highres_mag(ctx.kind(), ctx.cfg(), d);
    emit(ctx, ImuStream::HighresImu, 105, d.id, d.time_usec, imu, mag);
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
    let acc = s.acc;
    let gyro = s.gyro;
    let imu = Imu {
        accel_mps2: v3(acc[0], acc[1], acc[2]) * (STANDARD_GRAVITY * 1e-3),
        gyro_rps: v3(gyro[0], gyro[1], gyro[2]) * 1e-3,
        temperature_c: temperature_cdeg(s.temperature),
    };
    let mag = mag_counts(s.mag, 1e-3);
    let raw_us = u64::from(s.time_boot_ms) * 1000;
    emit(ctx, s.stream, s.msg_id, s.instance, raw_us, imu, mag);
}

/// IMU temperature in cdegC → °C; 0 means "not provided" (RAW_IMU/SCALED_IMU.temperature: a sensor
/// at exactly 0 °C sends 1).
fn temperature_cdeg(t: i16) -> Option<f64> {
    (t != 0).then(|| f64::from(t) * 0.01)
}

/// Place and push an IMU sample (and its mag) when its stream is emitted.
fn emit(
    ctx: &mut Ctx,
    stream: ImuStream,
    msg_id: u32,
    instance: u8,
    raw_us: u64,
    imu: Imu,
    mag: Option<Mag>,
) {
    let primary = stream == ctx.primary_imu();
    if !primary && !ctx.cfg().emit_secondary_imus {
        return;
    }
    let Some(t) = ctx.place_imu(stream, (msg_id, instance), raw_us) else {
        return;
    };
    let instance = if primary { 0 } else { instance };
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
        // −1000 mG = −1 g = −9.80665 m/s²; 100 mrad/s = 0.1 rad/s; 4512 cdegC = 45.12 °C.
        assert!((imu.accel_mps2.z + 9.80665).abs() < 1e-12);
        assert!((imu.gyro_rps.x - 0.1).abs() < 1e-12);
        assert_eq!(imu.temperature_c, Some(45.12));
        assert_eq!((s[0].t_us, s[0].rx_us), (5000, 7));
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
        assert!((mag.field_gauss - nalgebra::Vector3::new(0.23, -0.04, 0.52)).norm() < 1e-12);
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
        assert!((imu.accel_mps2.x - 0.5 * STANDARD_GRAVITY).abs() < 1e-12);
        assert!((imu.gyro_rps.z + 0.02).abs() < 1e-12);
        assert_eq!(imu.temperature_c, None, "0 cdegC means not provided");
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
