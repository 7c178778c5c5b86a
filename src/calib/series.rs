//! A recorded IMU stretch as plain columns (what calibration works on), built from decoded
//! [`Sample`]s of one IMU instance or from a CSV file
//! `t_s,gx,gy,gz,ax,ay,az[,temp_c]` (s; rad/s body FRD; m/s² specific force body FRD; °C).

use std::io::BufRead;

use thiserror::Error;

use crate::sample::{Sample, SampleData};

#[derive(Debug, Error)]
pub enum SeriesError {
    #[error("line {line}: {msg}")]
    Csv { line: usize, msg: String },
    #[error("reading samples: {0}")]
    Io(#[from] std::io::Error),
    #[error("time goes backwards at sample {0}")]
    NotMonotonic(usize),
}

/// Columns of one IMU: time, gyro (rad/s) and specific force (m/s²) per body axis.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ImuSeries {
    pub t_s: Vec<f64>,
    pub gyro_rps: [Vec<f64>; 3],
    pub accel_mps2: [Vec<f64>; 3],
    /// Sensor temperature, °C, when every sample has one.
    pub temp_c: Option<Vec<f64>>,
}

impl ImuSeries {
    pub fn len(&self) -> usize {
        self.t_s.len()
    }
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    fn push(
        &mut self,
        t: f64,
        g: [f64; 3],
        a: [f64; 3],
        temp: Option<f64>,
        temps: &mut Vec<Option<f64>>,
    ) {
        self.t_s.push(t);
        for i in 0..3 {
            self.gyro_rps[i].push(g[i]);
            self.accel_mps2[i].push(a[i]);
        }
        temps.push(temp);
    }

    fn finish(mut self, temps: Vec<Option<f64>>) -> Result<Self, SeriesError> {
        if let Some(i) = self.t_s.windows(2).position(|w| w[1] < w[0]) {
            return Err(SeriesError::NotMonotonic(i + 1));
        }
        self.temp_c = temps
            .iter()
            .copied()
            .collect::<Option<Vec<f64>>>()
            .filter(|v| !v.is_empty());
        Ok(self)
    }

    /// The IMU samples of `instance`, time in seconds since boot (autopilot clock).
    pub fn from_samples<'a>(
        samples: impl IntoIterator<Item = &'a Sample>,
        instance: u8,
    ) -> Result<Self, SeriesError> {
        let mut s = Self::default();
        let mut temps = Vec::new();
        for smp in samples {
            if smp.source.instance != instance {
                continue;
            }
            if let SampleData::Imu(imu) = &smp.data {
                let g = imu.gyro_rps;
                let a = imu.accel_mps2;
                s.push(
                    smp.t_us as f64 * 1e-6,
                    [g.x, g.y, g.z],
                    [a.x, a.y, a.z],
                    imu.temperature_c,
                    &mut temps,
                );
            }
        }
        s.finish(temps)
    }

    /// Parse `t_s,gx,gy,gz,ax,ay,az[,temp_c]`; a first line that is not numeric is a header;
    /// blank lines and lines starting with `#` are skipped.
    pub fn from_csv(reader: impl BufRead) -> Result<Self, SeriesError> {
        let mut s = Self::default();
        let mut temps = Vec::new();
        for (idx, line) in reader.lines().enumerate() {
            let line = line?;
            let text = line.trim();
            if text.is_empty() || text.starts_with('#') {
                continue;
            }
            let fields: Result<Vec<f64>, _> =
                text.split(',').map(|f| f.trim().parse::<f64>()).collect();
            let v = match fields {
                Ok(v) => v,
                Err(_) if s.is_empty() && temps.is_empty() && idx == 0 => continue, // header
                Err(e) => {
                    return Err(SeriesError::Csv {
                        line: idx + 1,
                        msg: format!("not a number ({e})"),
                    })
                }
            };
            if v.len() != 7 && v.len() != 8 {
                return Err(SeriesError::Csv {
                    line: idx + 1,
                    msg: format!("expected 7 or 8 columns, got {}", v.len()),
                });
            }
            if let Some(k) = v.iter().position(|x| !x.is_finite()) {
                return Err(SeriesError::Csv {
                    line: idx + 1,
                    msg: format!("column {} is not finite", k + 1),
                });
            }
            s.push(
                v[0],
                [v[1], v[2], v[3]],
                [v[4], v[5], v[6]],
                v.get(7).copied(),
                &mut temps,
            );
        }
        s.finish(temps)
    }

    /// The samples with `from_s ≤ t − t₀ ≤ to_s` (t₀ = first sample time).
    pub fn slice_relative(&self, from_s: f64, to_s: f64) -> Self {
        let t0 = self.t_s.first().copied().unwrap_or(0.0);
        let keep: Vec<usize> = (0..self.len())
            .filter(|&i| {
                let r = self.t_s[i] - t0;
                r >= from_s && r <= to_s
            })
            .collect();
        self.select(
            keep.first().copied().unwrap_or(0),
            keep.last().map_or(0, |l| l + 1),
        )
    }

    /// Samples `a..b` (clamped).
    pub fn select(&self, a: usize, b: usize) -> Self {
        let b = b.min(self.len());
        let a = a.min(b);
        let cut = |v: &Vec<f64>| v[a..b].to_vec();
        Self {
            t_s: cut(&self.t_s),
            gyro_rps: [
                cut(&self.gyro_rps[0]),
                cut(&self.gyro_rps[1]),
                cut(&self.gyro_rps[2]),
            ],
            accel_mps2: [
                cut(&self.accel_mps2[0]),
                cut(&self.accel_mps2[1]),
                cut(&self.accel_mps2[2]),
            ],
            temp_c: self.temp_c.as_ref().map(cut),
        }
    }

    /// Median sample interval, s (robust to the odd dropped or doubled sample).
    pub fn median_dt_s(&self) -> Option<f64> {
        let mut d: Vec<f64> = self
            .t_s
            .windows(2)
            .map(|w| w[1] - w[0])
            .filter(|d| *d > 0.0)
            .collect();
        if d.is_empty() {
            return None;
        }
        d.sort_by(f64::total_cmp);
        Some(d[d.len() / 2])
    }

    /// Duration from the first to the last sample, s.
    pub fn duration_s(&self) -> f64 {
        match (self.t_s.first(), self.t_s.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_with_header_and_temperature() {
        let text = "t_s,gx,gy,gz,ax,ay,az,temp_c\n0.0,0.1,0.2,0.3,0,0,-9.8,25\n# comment\n0.01,0.1,0.2,0.3,0,0,-9.8,25.1\n";
        let s = ImuSeries::from_csv(text.as_bytes()).unwrap();
        assert_eq!(s.len(), 2);
        assert_eq!(s.gyro_rps[2], vec![0.3, 0.3]);
        assert_eq!(s.temp_c, Some(vec![25.0, 25.1]));
        assert!((s.median_dt_s().unwrap() - 0.01).abs() < 1e-12);
    }

    #[test]
    fn csv_errors_name_the_line() {
        let e = ImuSeries::from_csv("0,1,2,3,4,5,6\n0.1,1,2,x,4,5,6\n".as_bytes()).unwrap_err();
        assert!(e.to_string().contains("line 2"), "{e}");
        let e = ImuSeries::from_csv("0,1,2,3\n".as_bytes()).unwrap_err();
        assert!(e.to_string().contains("7 or 8"), "{e}");
        let e = ImuSeries::from_csv("1,1,2,3,4,5,6\n0,1,2,3,4,5,6\n".as_bytes()).unwrap_err();
        assert!(matches!(e, SeriesError::NotMonotonic(1)));
        let e = ImuSeries::from_csv("0,1,2,3,4,5,NaN\n".as_bytes()).unwrap_err();
        assert!(e.to_string().contains("not finite"), "{e}");
    }

    #[test]
    fn relative_slice() {
        let text: String = (0..10)
            .map(|k| format!("{},0,0,0,0,0,0\n", 100.0 + k as f64))
            .collect();
        let s = ImuSeries::from_csv(text.as_bytes())
            .unwrap()
            .slice_relative(2.0, 5.0);
        assert_eq!(s.t_s, vec![102.0, 103.0, 104.0, 105.0]);
        assert!(s.temp_c.is_none());
    }
}
