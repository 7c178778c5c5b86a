//! A truncating sender's zero count hides the gyro bias: the bias variance is kept at least
//! what the dead zone allows.
//!
//! ArduPilot truncates its RAW_IMU / SCALED_IMU counts toward zero (`link/decode/truncated.rs`),
//! so a gyro count 0 stands for any rate in (−1, 1) count. At rest a bias inside that interval
//! (ArduPilot SITL's `SIM_DRIFT_SPEED` drift: 0.87 mrad/s a minute) reads 0 on every sample:
//! the still gyro shows neither noise nor bias, the rate the filter integrates is right only
//! because the true rate is 0, and the bias looks learnt as 0 with a σ that shrinks with every
//! step. Once the vehicle turns, the counts leave the zero count and the bias is all there.
//! Quantisation theory gives what a reading of 0 says about the value behind it: uniform over
//! the interval (−1, 1) count, variance (2 count)²/12 = 1/3 count² (Widrow & Kollár,
//! *Quantization Noise*, 2008, ch. 4: a uniform quantiser's error is uniform over its step;
//! the truncating quantiser's zero step is two counts wide). So while an axis has read 0 for a
//! whole [`HIDDEN_RUN_US`] with the gyro at rest (no axis' count changing), that axis'
//! gyro-bias variance (error state BG, body FRD, (rad/s)²) is raised to at least LSB²/3 on the
//! first sample that is not at rest: at rest the hidden bias moves nothing (true rate and
//! reading are both 0), so neither the bias nor the attitude it would tilt is learnt there; with
//! the motion the bias acts, its σ honest, and it is learnt as soon as the motion shows it. A
//! zero count in motion (a rate crossing zero, a hover holding one axis) hides nothing, so only
//! a gyro at rest counts. Other counts' quantisation (1/12 count²) is white noise
//! far below the gyro noise the filter assumes.

use crate::sample::Imu;

/// How long an axis must read exactly the zero count before its bias counts as hidden, µs:
/// the alignment's still window (1 s, `Leveller::new(1.0)` in estimator.rs), 200 samples at
/// ArduPilot's default 200 Hz RAW_IMU stream, where noise of even a tenth of a count would
/// leave the zero count on some sample.
pub const HIDDEN_RUN_US: u64 = 1_000_000;

/// Variance of a value known only to lie in the truncated zero count (−1, 1) LSB: the uniform
/// distribution's (2·LSB)²/12 = LSB²/3 (Widrow & Kollár 2008, ch. 4). Units: LSB's squared.
pub fn zero_count_variance(lsb: f64) -> f64 {
    lsb * lsb / 3.0
}

/// 1-σ of the quantisation of a count away from zero, LSB/√12 (uniform over one count; Widrow &
/// Kollár 2008, ch. 4). Units: LSB's.
pub fn count_sd(lsb: f64) -> f64 {
    lsb / 12f64.sqrt()
}

/// Per gyro axis, since when its reading has not changed, and what it reads, for a truncating
/// sender; which axes were hidden in the zero count of a gyro at rest, and which just left it.
#[derive(Debug, Clone, Default)]
pub struct ZeroCountRun {
    steady: [Option<(u64, f64)>; 3],
    hidden: [bool; 3],
    released: [bool; 3],
    lsb_rps: Option<f64>,
}

impl ZeroCountRun {
    /// One IMU sample at `t_us` (µs): each axis' run goes on while its count does not change
    /// (the decoder reads count 0 as exactly 0, every other count as its centre). The gyro is at
    /// rest when no axis' count has changed for [`HIDDEN_RUN_US`]; an axis reading the zero
    /// count then hides its bias, and releases it on the first sample that is not at rest.
    pub fn push(&mut self, t_us: u64, imu: &Imu) {
        self.lsb_rps = imu.truncated_lsb.map(|l| l.gyro_rps);
        if self.lsb_rps.is_none() {
            // Not a truncating sender: no runs, nothing hidden, nothing released.
            *self = Self::default();
            return;
        }
        let mut at_rest = true;
        for (run, &w) in self.steady.iter_mut().zip(imu.gyro_rps.iter()) {
            let since = match *run {
                Some((since, v)) if v == w => since,
                _ => {
                    *run = Some((t_us, w));
                    t_us
                }
            };
            at_rest &= t_us.saturating_sub(since) >= HIDDEN_RUN_US;
        }
        for i in 0..3 {
            // The run's value equals this reading (it continues only while they are equal).
            let hidden = at_rest && imu.gyro_rps[i] == 0.0;
            self.released[i] = self.hidden[i] && !hidden;
            self.hidden[i] = hidden;
        }
    }

    /// Per gyro axis, after the latest sample: the floor on its bias variance, (rad/s)², when the
    /// gyro has just left a rest in which this axis read the zero count. At rest the hidden bias
    /// moves nothing (the true rate is 0 and so is the reading), so the filter rightly sees no
    /// attitude error grow; it appears, uncertain by the zero count's LSB²/3, with the motion.
    pub fn bias_variance_floor(&self) -> [Option<f64>; 3] {
        self.released.map(|r| {
            let lsb = self.lsb_rps?;
            r.then(|| zero_count_variance(lsb))
        })
    }

    /// Forget the runs (a new alignment).
    pub fn clear(&mut self) {
        *self = Self::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sample::ImuLsb;
    use nalgebra::Vector3;

    fn imu(gyro: [f64; 3], truncating: bool) -> Imu {
        Imu {
            gyro_rps: Vector3::from(gyro),
            accel_mps2: Vector3::new(0.0, 0.0, -9.8),
            temperature_c: None,
            truncated_lsb: truncating.then_some(ImuLsb {
                accel_mps2: 9.80665e-3,
                gyro_rps: 1e-3,
            }),
        }
    }

    #[test]
    fn uniform_zero_count_variance_matches_a_sampled_uniform() {
        // A value uniform over (−1, 1) LSB: sample variance against LSB²/3.
        let n = 100_000;
        let var = (0..n)
            .map(|k| (2.0 * (f64::from(k) + 0.5) / f64::from(n) - 1.0) * 1e-3)
            .map(|x| x * x)
            .sum::<f64>()
            / f64::from(n);
        assert!(
            (var / zero_count_variance(1e-3) - 1.0).abs() < 1e-4,
            "{var}"
        );
        assert!((count_sd(1.0) - 0.288_675).abs() < 1e-6);
    }

    #[test]
    fn zero_counts_of_a_gyro_at_rest_are_released_uncertain_with_the_motion() {
        let mut z = ZeroCountRun::default();
        // At rest: x and z read 0, y a steady count; 200 Hz for 1.2 s: nothing yet.
        for k in 0..=240u64 {
            z.push(k * 5000, &imu([0.0, 1.5e-3, 0.0], true));
            assert_eq!(z.bias_variance_floor(), [None; 3], "at rest, sample {k}");
        }
        // y moves: x and z leave the rest with the zero count's variance, y showed its bias.
        z.push(241 * 5000, &imu([0.0, 2.5e-3, 0.0], true));
        assert_eq!(
            z.bias_variance_floor(),
            [Some(1e-6 / 3.0), None, Some(1e-6 / 3.0)]
        );
        // Once only; in motion a zero count hides nothing.
        for k in 242..=480u64 {
            let y = if k % 2 == 0 { 2.5e-3 } else { 1.5e-3 };
            z.push(k * 5000, &imu([0.0, y, 0.0], true));
            assert_eq!(z.bias_variance_floor(), [None; 3], "in motion, sample {k}");
        }
        // A float sender's exact 0 hides nothing.
        let mut z = ZeroCountRun::default();
        for k in 0..=240u64 {
            z.push(k * 5000, &imu([0.0; 3], false));
        }
        z.push(241 * 5000, &imu([1e-3, 0.0, 0.0], false));
        assert_eq!(z.bias_variance_floor(), [None; 3]);
    }
}
