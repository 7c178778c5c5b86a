//! Finding the longest stationary stretch of an IMU record: the record is cut into windows of
//! `window_s`; a window is still when every gyro axis's standard deviation is below
//! `gyro_std_max` (rad/s) and every accelerometer axis's below `accel_std_max` (m/s²); the longest
//! run of consecutive still windows is the stretch (the usual variance-threshold zero-velocity
//! detector, e.g. Skog et al., "Zero-velocity detection — an algorithm evaluation",
//! *IEEE Trans. Biomed. Eng.* 57(11), 2010, §II-A).

use crate::calib::series::ImuSeries;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StillnessThresholds {
    pub window_s: f64,
    pub gyro_std_max: f64,
    pub accel_std_max: f64,
}

impl Default for StillnessThresholds {
    fn default() -> Self {
        Self {
            window_s: 2.0,
            gyro_std_max: 0.05,
            accel_std_max: 0.5,
        }
    }
}

fn std_dev(v: &[f64]) -> f64 {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt()
}

/// Sample index range `a..b` of the longest still stretch, or `None` when no window is still.
pub fn longest_still(series: &ImuSeries, th: &StillnessThresholds) -> Option<(usize, usize)> {
    let dt = series.median_dt_s()?;
    let w = ((th.window_s / dt).round() as usize).max(2);
    let mut best: Option<(usize, usize)> = None;
    let mut run_start: Option<usize> = None;
    let mut start = 0;
    while start + w <= series.len() {
        let end = start + w;
        let still = (0..3).all(|i| {
            std_dev(&series.gyro_rps[i][start..end]) <= th.gyro_std_max
                && std_dev(&series.accel_mps2[i][start..end]) <= th.accel_std_max
        });
        match (still, run_start) {
            (true, None) => run_start = Some(start),
            (false, Some(s)) => {
                if best.is_none_or(|(a, b)| start - s > b - a) {
                    best = Some((s, start));
                }
                run_start = None;
            }
            _ => {}
        }
        start = end;
    }
    if let Some(s) = run_start {
        if best.is_none_or(|(a, b)| start - s > b - a) {
            best = Some((s, start));
        }
    }
    best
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
}
