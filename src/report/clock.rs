//! Placing receipt-stamped truth on the autopilot clock: a least-squares line
//! rx_us ≈ a + b · t_boot_us through (autopilot time, receipt time) pairs. A constant offset is
//! not enough: PX4 SIH's clock runs ~1.4 % slow against the recorder's.

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClockFit {
    /// Receipt time at autopilot time 0, µs.
    pub a: f64,
    /// Receipt µs per autopilot µs.
    pub b: f64,
    /// RMS residual of the fit, µs.
    pub rms_us: f64,
}

impl ClockFit {
    /// Fit through `(t_boot_us, rx_us)` pairs; `None` with fewer than two distinct times.
    pub fn fit(pairs: &[(u64, u64)]) -> Option<Self> {
        let (&(t0, r0), _) = pairs.split_first()?;
        // Centre on the first pair to keep f64 sums exact enough for Unix microseconds.
        let n = pairs.len() as f64;
        let (mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0);
        for &(t, r) in pairs {
            let x = t as f64 - t0 as f64;
            let y = r as f64 - r0 as f64;
            sx += x;
            sy += y;
            sxx += x * x;
            sxy += x * y;
        }
        let den = n * sxx - sx * sx;
        if den.abs() < 1e-9 {
            return None;
        }
        let b = (n * sxy - sx * sy) / den;
        let a_c = (sy - b * sx) / n;
        let mut ss = 0.0;
        for &(t, r) in pairs {
            let res = (r as f64 - r0 as f64) - (a_c + b * (t as f64 - t0 as f64));
            ss += res * res;
        }
        Some(Self {
            a: r0 as f64 + a_c - b * t0 as f64,
            b,
            rms_us: (ss / n).sqrt(),
        })
    }

    /// Receipt time of an autopilot time.
    pub fn rx_of(&self, t_boot_us: u64) -> f64 {
        self.a + self.b * t_boot_us as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_drifting_clock() {
        let pairs: Vec<(u64, u64)> = (0..1000u64)
            .map(|k| {
                let t = k * 5_000;
                let jitter = (k * 7919 % 13) * 100;
                (
                    t,
                    1_700_000_000_000_000 + (t as f64 * 1.014) as u64 + 40_000 + jitter,
                )
            })
            .collect();
        let f = ClockFit::fit(&pairs).expect("fit");
        assert!((f.b - 1.014).abs() < 1e-5, "{}", f.b);
        assert!((f.rx_of(0) - (1_700_000_000_000_000.0 + 40_600.0)).abs() < 200.0);
        assert!(f.rms_us < 500.0);
    }
}
