//! ArduPilot's integer IMU fields are truncated, not rounded: the reading's expected value.
//!
//! ArduPilot fills RAW_IMU (27) and SCALED_IMU/2/3 (26/116/129) by passing floats straight to the
//! generated `mavlink_msg_*_send(…, int16_t xacc, …)`: `accel.x * 1000.0f / GRAVITY_MSS`,
//! `gyro.x * 1000.0f`, `mag.x` (libraries/GCS_MAVLink/GCS_Common.cpp, `send_raw_imu`,
//! `send_scaled_imu`). C's implicit float → int16 conversion discards the fraction (C11 6.3.1.4:
//! truncation toward zero), so a count q ≠ 0 stands for a value in [q, q + 1) when q > 0 and in
//! (q − 1, q] when q < 0, and 0 for (−1, 1). Reading q as q (a rounding encoder's centre) biases
//! every axis by half a count toward zero: on a hovering ArduCopter 0.5 mG on each horizontal
//! accelerometer axis whose sign follows the tilt, and 0.5 mrad/s on every turning gyro axis
//! (measured on `tests/data/ap47-box`: RAW_IMU minus the DataFlash log's float IMU at the same loop,
//! −0.45 to −0.53 counts toward zero on all six axes).
//!
//! The centre of each count's interval (uniform within it) is the unbiased reading:
//! E[x | q] = q + ½·sign(q) for q ≠ 0, and 0 for q = 0 (an interval two counts wide, symmetric).
//! Its quantisation variance is 1/12 count² (4/12 for q = 0; Widrow & Kollár, *Quantization Noise*,
//! 2008, ch. 4) — at 1 mG and 200 Hz a white density of 2·10⁻⁴ m/s²/√Hz, an order below the
//! accelerometer noise the filter assumes, so it needs no separate term. The zero count is
//! different: at rest it hides a bias of up to a count, which the filter's gyro bias must not
//! forget (the samples carry the count size, `Imu::truncated_lsb`; `filter/guard/dead_zone.rs`).
//!
//! Only senders known to be ArduPilot (HEARTBEAT autopilot MAV_AUTOPILOT_ARDUPILOTMEGA) are read
//! this way: the MAVLink spec does not say how to round, and other senders may round.

/// Expected value of an int16 count written by C's truncating float → int conversion, counts.
pub fn centre_of_truncated(q: i16) -> f64 {
    let q = f64::from(q);
    q + 0.5 * q.signum() * f64::from(q != 0.0)
}

/// Three truncated counts → their expected values, counts.
pub fn centre3(q: [i16; 3]) -> [f64; 3] {
    q.map(centre_of_truncated)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// C truncation toward zero, as the ArduPilot sender does it (`(int16_t)x`).
    fn c_truncate(x: f64) -> i16 {
        x.trunc() as i16
    }

    #[test]
    fn centre_is_half_a_count_away_from_zero() {
        assert_eq!(centre_of_truncated(0), 0.0);
        assert_eq!(centre_of_truncated(1), 1.5);
        assert_eq!(centre_of_truncated(-1), -1.5);
        assert_eq!(centre_of_truncated(-1001), -1001.5);
    }

    #[test]
    fn centred_truncated_readings_are_unbiased_where_plain_counts_are_not() {
        // A slowly swept signal away from zero on both signs: values uniform within each count.
        for offset in [3.0, -3.0, 250.0, -1001.0] {
            let n = 10_000;
            let xs: Vec<f64> = (0..n)
                .map(|i| offset + f64::from(i) / f64::from(n))
                .collect();
            let truth = xs.iter().sum::<f64>() / f64::from(n);
            let plain = xs.iter().map(|&x| f64::from(c_truncate(x))).sum::<f64>() / f64::from(n);
            let centred = xs
                .iter()
                .map(|&x| centre_of_truncated(c_truncate(x)))
                .sum::<f64>()
                / f64::from(n);
            assert!(
                (plain - truth).abs() > 0.45,
                "plain counts are biased toward zero"
            );
            assert!(
                (centred - truth).abs() < 1e-3,
                "{offset}: {centred} vs {truth}"
            );
        }
    }
}
