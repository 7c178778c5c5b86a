//! Finding the longest stationary stretch of an IMU record: the record is cut into windows of
//! `window_s`; a window is still when its largest per-axis gyro standard deviation is below the
//! gyro threshold and its largest per-axis accelerometer standard deviation below the accel
//! threshold; the longest run of consecutive still windows is the stretch (the usual
//! variance-threshold zero-velocity detector, e.g. Skog et al., "Zero-velocity detection — an
//! algorithm evaluation", *IEEE Trans. Biomed. Eng.* 57(11), 2010, §II-A).
//!
//! Each threshold is the larger of an absolute value and `noise_factor` × the quietest window's
//! standard deviation, so that a noisy sensor (PX4's SIH gyro has σ ≈ 0.1 rad/s at rest) is still
//! found still while motion, which stands well above the sensor's own noise, is not.

use crate::calib::series::ImuSeries;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StillnessThresholds {
    pub window_s: f64,
    /// Absolute gyro threshold, rad/s (per-axis standard deviation in a window).
    pub gyro_std_max: f64,
    /// Absolute accelerometer threshold, m/s².
    pub accel_std_max: f64,
    /// Relative threshold: this many times the quietest window's standard deviation.
    pub noise_factor: f64,
}

impl Default for StillnessThresholds {
    fn default() -> Self {
        Self {
            window_s: 2.0,
            gyro_std_max: 0.05,
            accel_std_max: 0.5,
            noise_factor: 3.0,
        }
    }
}

fn std_dev(v: &[f64]) -> f64 {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt()
}

/// Per window: (largest gyro axis σ, largest accel axis σ).
fn window_sigmas(series: &ImuSeries, w: usize) -> Vec<(f64, f64)> {
    let worst = |axes: &[Vec<f64>; 3], a: usize, b: usize| {
        axes.iter().map(|v| std_dev(&v[a..b])).fold(0.0, f64::max)
    };
    (0..series.len() / w)
        .map(|i| {
            let (a, b) = (i * w, (i + 1) * w);
            (
                worst(&series.gyro_rps, a, b),
                worst(&series.accel_mps2, a, b),
            )
        })
        .collect()
}

/// Sample index range `a..b` of the longest still stretch, or `None` when no window is still.
pub fn longest_still(series: &ImuSeries, th: &StillnessThresholds) -> Option<(usize, usize)> {
    let dt = series.median_dt_s()?;
    let w = ((th.window_s / dt).round() as usize).max(2);
    let sig = window_sigmas(series, w);
    let quietest =
        |pick: fn(&(f64, f64)) -> f64| sig.iter().map(pick).fold(f64::INFINITY, f64::min);
    let gyro_max = th.gyro_std_max.max(th.noise_factor * quietest(|s| s.0));
    let accel_max = th.accel_std_max.max(th.noise_factor * quietest(|s| s.1));
    let mut best: Option<(usize, usize)> = None;
    let mut run_start: Option<usize> = None;
    for (i, (g, a)) in sig
        .iter()
        .chain(std::iter::once(&(f64::INFINITY, f64::INFINITY)))
        .enumerate()
    {
        let still = *g <= gyro_max && *a <= accel_max;
        match (still, run_start) {
            (true, None) => run_start = Some(i),
            (false, Some(s)) => {
                if best.is_none_or(|(a, b)| i - s > b - a) {
                    best = Some((s, i));
                }
                run_start = None;
            }
            _ => {}
        }
    }
    best.map(|(a, b)| (a * w, b * w))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_quiet_middle() {
        // 100 Hz: 10 s shaking, 30 s still, 5 s shaking, 8 s still.
        let mut s = ImuSeries::default();
        let mut t = 0.0;
        for (secs, amp) in [(10, 1.0), (30, 0.0), (5, 1.0), (8, 0.0)] {
            for k in 0..secs * 100 {
                let wobble = amp * ((k as f64) * 0.7).sin();
                s.t_s.push(t);
                t += 0.01;
                for i in 0..3 {
                    s.gyro_rps[i].push(wobble);
                    s.accel_mps2[i].push(if i == 2 { -9.8 } else { 0.0 } + wobble);
                }
            }
        }
        let (a, b) = longest_still(&s, &StillnessThresholds::default()).unwrap();
        let (ta, tb) = (s.t_s[a], s.t_s[b - 1]);
        assert!(
            (ta - 10.0).abs() <= 2.01 && (tb - 40.0).abs() <= 2.01,
            "{ta}..{tb}"
        );
        assert!(b - a >= 2600);
    }

    #[test]
    fn a_noisy_sensor_at_rest_is_still() {
        // σ 0.1 rad/s of pseudo-noise everywhere, above the absolute threshold: still by the
        // relative one; a 2 rad/s swing in the middle is not.
        let mut s = ImuSeries::default();
        for k in 0..6000 {
            let t = k as f64 * 0.01;
            let noise = 0.1 * 2f64.sqrt() * (k as f64 * 2.39).sin();
            let swing = if (20.0..25.0).contains(&t) {
                2.0 * (t * 3.0).sin()
            } else {
                0.0
            };
            s.t_s.push(t);
            for i in 0..3 {
                s.gyro_rps[i].push(noise + swing);
                s.accel_mps2[i].push(noise);
            }
        }
        let (a, b) = longest_still(&s, &StillnessThresholds::default()).unwrap();
        assert!(
            s.t_s[a] >= 24.0 && b == 6000,
            "{}..{}",
            s.t_s[a],
            s.t_s[b - 1]
        );
    }
}
