//! Placing receipt-stamped truth on the autopilot clock: a least-squares line
//! rx_us ≈ a + b · t_boot_us through (autopilot time, receipt time) pairs. A constant offset is
//! not enough: PX4 SIH's clock runs ~1.4 % slow against the recorder's. The fit is built from
//! running sums ([`ClockSums`]), so a replay can fit it in one pass over the log and score in a
//! second without keeping the pairs.

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClockFit {
    /// Receipt time at autopilot time 0, µs.
    pub a: f64,
    /// Receipt µs per autopilot µs.
    pub b: f64,
    /// RMS residual of the fit, µs.
    pub rms_us: f64,
}

/// Running sums of the least-squares line, one pair at a time (centred on the first pair to
/// keep f64 sums exact enough for Unix microseconds).
#[derive(Debug, Clone, Copy, Default)]
pub struct ClockSums {
    origin: Option<(u64, u64)>,
    n: usize,
    sx: f64,
    sy: f64,
    sxx: f64,
    sxy: f64,
}

impl ClockSums {
    /// Add one `(t_boot_us, rx_us)` pair.
    pub fn add(&mut self, t: u64, r: u64) {
        let (t0, r0) = *self.origin.get_or_insert((t, r));
        let x = t as f64 - t0 as f64;
        let y = r as f64 - r0 as f64;
        self.sx += x;
        self.sy += y;
        self.sxx += x * x;
        self.sxy += x * y;
        self.n += 1;
    }

    /// The fitted line; `None` with fewer than two distinct times.
    pub fn line(&self) -> Option<ClockLine> {
        let (t0, r0) = self.origin?;
        let n = self.n as f64;
        let den = n * self.sxx - self.sx * self.sx;
        if den.abs() < 1e-9 {
            return None;
        }
        let b = (n * self.sxy - self.sx * self.sy) / den;
        let a_c = (self.sy - b * self.sx) / n;
        Some(ClockLine {
            t0,
            r0,
            a_c,
            a: r0 as f64 + a_c - b * t0 as f64,
            b,
            n,
            ss: 0.0,
        })
    }
}

/// A fitted line, collecting the residuals of the same pairs (a second pass over them) for
/// its RMS.
#[derive(Debug, Clone, Copy)]
pub struct ClockLine {
    t0: u64,
    r0: u64,
    /// Receipt time at the first pair's autopilot time, relative to its receipt time, µs.
    a_c: f64,
    a: f64,
    b: f64,
    n: f64,
    ss: f64,
}

impl ClockLine {
    /// Add the residual of one of the pairs the line was fitted through.
    pub fn add_residual(&mut self, t: u64, r: u64) {
        let res = (r as f64 - self.r0 as f64) - (self.a_c + self.b * (t as f64 - self.t0 as f64));
        self.ss += res * res;
    }

    /// Receipt time of an autopilot time.
    pub fn rx_of(&self, t_boot_us: u64) -> f64 {
        self.a + self.b * t_boot_us as f64
    }

    /// The fit, with the RMS of the residuals added so far.
    pub fn fit(&self) -> ClockFit {
        ClockFit {
            a: self.a,
            b: self.b,
            rms_us: (self.ss / self.n).sqrt(),
        }
    }
}

impl ClockFit {
    /// Fit through `(t_boot_us, rx_us)` pairs; `None` with fewer than two distinct times.
    pub fn fit(pairs: &[(u64, u64)]) -> Option<Self> {
        let mut sums = ClockSums::default();
        for &(t, r) in pairs {
            sums.add(t, r);
        }
        let mut line = sums.line()?;
        for &(t, r) in pairs {
            line.add_residual(t, r);
        }
        Some(line.fit())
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
