//! Static IMU calibration of one stretch: per axis, the least-squares bias and linear drift
//! ([`crate::calib::static_fit`]) with the residual noise σ, the slope against temperature when
//! the temperature moved, the overlapping Allan deviation and the noise terms read from it
//! ([`crate::calib::allan`]); and from those the filter's noise parameters as a TOML `[filter]`
//! snippet.
//!
//! Units of the filter keys (continuous-time densities, as the filter's Q uses them; IEEE 952
//! Table C.2): `gyro_noise_rps` = N of the gyro (rad/s/√Hz = rad/√s), `accel_noise_mps2` = N of
//! the accelerometer (m/s²/√Hz), `gyro_bias_rw_rps2` = K of the gyro (rad/s²/√Hz),
//! `accel_bias_rw_mps3` = K of the accelerometer (m/s³/√Hz), `gyro_bias_instability_rps` and
//! `accel_bias_instability_mps2` = B (rad/s, m/s²). Each is the RMS over the three axes on which
//! the term was identified. The gyro bias includes the earth rate (7.29e-5 rad/s) projected on
//! the body axes, and the accelerometer "bias" is the mean specific force with gravity still in
//! it (the attitude is not known here).

use thiserror::Error;

use crate::calib::allan::{identify, overlapping_adev, AllanError, AllanPoint, NoiseTerms};
use crate::calib::series::ImuSeries;
use crate::calib::static_fit::{fit_line, FitError, LineFit};

#[derive(Debug, Error)]
pub enum CalibError {
    #[error("the stretch has no usable sample interval (fewer than 2 distinct times)")]
    NoInterval,
    #[error(transparent)]
    Fit(#[from] FitError),
    #[error(transparent)]
    Allan(#[from] AllanError),
}

/// Temperature is used for a per-axis slope only when it spans at least this, °C.
const MIN_TEMP_SPAN_C: f64 = 0.5;

#[derive(Debug, Clone, PartialEq)]
pub struct AxisCalibration {
    /// Value vs time: `bias` at mid time, `drift` per second, `residual_sigma` = noise σ.
    pub fit: LineFit,
    /// Value vs temperature (`drift` = per °C), when the temperature moved.
    pub temp_fit: Option<LineFit>,
    pub adev: Vec<AllanPoint>,
    pub terms: NoiseTerms,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TemperatureSummary {
    pub mean_c: f64,
    pub min_c: f64,
    pub max_c: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ImuCalibration {
    pub samples: usize,
    /// Start and end time of the stretch, s on the series' clock.
    pub t_from_s: f64,
    pub t_to_s: f64,
    /// Median sample interval used as τ₀, s.
    pub dt_s: f64,
    /// Share of sample intervals more than 1.5 τ₀ (gaps the Allan deviation ignores).
    pub gap_fraction: f64,
    pub gyro: [AxisCalibration; 3],
    pub accel: [AxisCalibration; 3],
    pub temperature: Option<TemperatureSummary>,
}

fn calibrate_axis(
    t: &[f64],
    y: &[f64],
    temp: Option<&[f64]>,
    dt: f64,
) -> Result<AxisCalibration, CalibError> {
    let fit = fit_line(t, y)?;
    let temp_fit = match temp {
        Some(tc) => fit_line(tc, y).ok(),
        None => None,
    };
    let adev = overlapping_adev(y, dt)?;
    let terms = identify(&adev);
    Ok(AxisCalibration {
        fit,
        temp_fit,
        adev,
        terms,
    })
}

impl ImuCalibration {
    /// Calibrate the whole of `series` (cut it to the still stretch first).
    pub fn compute(series: &ImuSeries) -> Result<Self, CalibError> {
        let dt = series.median_dt_s().ok_or(CalibError::NoInterval)?;
        let gaps = series
            .t_s
            .windows(2)
            .filter(|w| w[1] - w[0] > 1.5 * dt)
            .count();
        let temperature = series.temp_c.as_ref().and_then(|tc| {
            let min = tc.iter().copied().fold(f64::INFINITY, f64::min);
            let max = tc.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            (!tc.is_empty()).then(|| TemperatureSummary {
                mean_c: tc.iter().sum::<f64>() / tc.len() as f64,
                min_c: min,
                max_c: max,
            })
        });
        let temp = match (&series.temp_c, temperature) {
            (Some(tc), Some(s)) if s.max_c - s.min_c >= MIN_TEMP_SPAN_C => Some(tc.as_slice()),
            _ => None,
        };
        let axis = |v: &Vec<f64>| calibrate_axis(&series.t_s, v, temp, dt);
        let gyro = [
            axis(&series.gyro_rps[0])?,
            axis(&series.gyro_rps[1])?,
            axis(&series.gyro_rps[2])?,
        ];
        let accel = [
            axis(&series.accel_mps2[0])?,
            axis(&series.accel_mps2[1])?,
            axis(&series.accel_mps2[2])?,
        ];
        Ok(Self {
            samples: series.len(),
            t_from_s: series.t_s.first().copied().unwrap_or(0.0),
            t_to_s: series.t_s.last().copied().unwrap_or(0.0),
            dt_s: dt,
            gap_fraction: gaps as f64 / series.len().saturating_sub(1).max(1) as f64,
            gyro,
            accel,
            temperature,
        })
    }

    /// The filter's noise parameters (RMS over the axes where each term was found).
    pub fn filter_noise(&self) -> FilterNoise {
        let rms = |axes: &[AxisCalibration; 3], pick: &dyn Fn(&NoiseTerms) -> Option<f64>| {
            let vals: Vec<f64> = axes.iter().filter_map(|a| pick(&a.terms)).collect();
            (!vals.is_empty())
                .then(|| (vals.iter().map(|v| v * v).sum::<f64>() / vals.len() as f64).sqrt())
        };
        let white = |t: &NoiseTerms| t.white.map(|w| w.value);
        let rw = |t: &NoiseTerms| t.random_walk.map(|w| w.value);
        let bi = |t: &NoiseTerms| t.bias_instability.map(|w| w.value);
        FilterNoise {
            gyro_noise_rps: rms(&self.gyro, &white),
            accel_noise_mps2: rms(&self.accel, &white),
            gyro_bias_rw_rps2: rms(&self.gyro, &rw),
            accel_bias_rw_mps3: rms(&self.accel, &rw),
            gyro_bias_instability_rps: rms(&self.gyro, &bi),
            accel_bias_instability_mps2: rms(&self.accel, &bi),
            gyro_bias_instability_is_bound: any_bound(&self.gyro),
            accel_bias_instability_is_bound: any_bound(&self.accel),
        }
    }
}

/// The `[filter]` noise keys (see the module docs for units); `None` = not identified.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FilterNoise {
    pub gyro_noise_rps: Option<f64>,
    pub accel_noise_mps2: Option<f64>,
    pub gyro_bias_rw_rps2: Option<f64>,
    pub accel_bias_rw_mps3: Option<f64>,
    pub gyro_bias_instability_rps: Option<f64>,
    pub accel_bias_instability_mps2: Option<f64>,
    /// On some axis the curve had not turned up by its last usable point: B is an upper bound.
    pub gyro_bias_instability_is_bound: bool,
    pub accel_bias_instability_is_bound: bool,
}

fn any_bound(axes: &[AxisCalibration; 3]) -> bool {
    axes.iter()
        .any(|a| a.terms.bias_instability.is_some_and(|b| b.upper_bound))
}

impl FilterNoise {
    /// A TOML snippet with a `[filter]` table; terms that were not identified are left out
    /// with a comment saying so (the filter keeps its defaults for them).
    pub fn to_toml(&self, source: &str) -> String {
        let bound = |b: bool| {
            if b {
                " (upper bound: the curve had not turned up yet)"
            } else {
                ""
            }
        };
        let gb = bound(self.gyro_bias_instability_is_bound);
        let ab = bound(self.accel_bias_instability_is_bound);
        let rows: [(&str, Option<f64>, String); 6] = [
            (
                "gyro_noise_rps",
                self.gyro_noise_rps,
                "gyro white noise N, rad/s/√Hz (angle random walk)".into(),
            ),
            (
                "accel_noise_mps2",
                self.accel_noise_mps2,
                "accel white noise N, m/s²/√Hz (velocity random walk)".into(),
            ),
            (
                "gyro_bias_rw_rps2",
                self.gyro_bias_rw_rps2,
                "gyro rate random walk K, rad/s²/√Hz".into(),
            ),
            (
                "accel_bias_rw_mps3",
                self.accel_bias_rw_mps3,
                "accel bias random walk K, m/s³/√Hz".into(),
            ),
            (
                "gyro_bias_instability_rps",
                self.gyro_bias_instability_rps,
                format!("gyro bias instability B, rad/s{gb}"),
            ),
            (
                "accel_bias_instability_mps2",
                self.accel_bias_instability_mps2,
                format!("accel bias instability B, m/s²{ab}"),
            ),
        ];
        let mut out = format!(
            "# mavins calibrate: noise parameters from the Allan deviation of {source}\n[filter]\n"
        );
        for (key, val, what) in rows {
            match val {
                Some(v) if v.is_finite() => out.push_str(&format!("{key} = {v:.4e}  # {what}\n")),
                _ => out.push_str(&format!(
                    "# {key}: not identified on this stretch ({what})\n"
                )),
            }
        }
        out
    }
}
