//! Receive-to-send latency inside the daemon: from the moment a reader task got a datagram (or
//! stream read) to the moment the last output frame it caused was handed to the sockets.
//! A fixed histogram (1 µs bins to 10 ms, then one overflow bin): constant memory however long
//! the session runs.

use std::time::Duration;

const BINS: usize = 10_000;

#[derive(Debug, Clone)]
pub struct LatencyHistogram {
    bins: Vec<u32>,
    overflow: u64,
    count: u64,
    max_us: f64,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        Self {
            bins: vec![0; BINS],
            overflow: 0,
            count: 0,
            max_us: 0.0,
        }
    }
}

/// p50 / p99 / max of a histogram, µs.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LatencyFigures {
    pub count: u64,
    pub p50_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
}

impl LatencyHistogram {
    pub fn add(&mut self, d: Duration) {
        let us = d.as_secs_f64() * 1e6;
        self.count += 1;
        self.max_us = self.max_us.max(us);
        match self.bins.get_mut(us as usize) {
            Some(b) => *b = b.saturating_add(1),
            None => self.overflow += 1,
        }
    }

    /// Upper edge of the bin holding the `q` quantile, µs (the max when it falls in the overflow).
    fn quantile(&self, q: f64) -> f64 {
        let want = (q * self.count as f64).ceil().max(1.0) as u64;
        let mut seen = 0_u64;
        for (i, &n) in self.bins.iter().enumerate() {
            seen += u64::from(n);
            if seen >= want {
                return (i + 1) as f64;
            }
        }
        self.max_us
    }

    pub fn figures(&self) -> LatencyFigures {
        if self.count == 0 {
            return LatencyFigures::default();
        }
        LatencyFigures {
            count: self.count,
            p50_us: self.quantile(0.5),
            p99_us: self.quantile(0.99),
            max_us: self.max_us,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_of_a_known_spread() {
        let mut h = LatencyHistogram::default();
        for us in 1..=1000_u64 {
            h.add(Duration::from_nanos(us * 1000 - 500));
        }
        h.add(Duration::from_millis(50));
        let f = h.figures();
        assert_eq!(f.count, 1001);
        assert_eq!(f.p50_us, 501.0);
        assert_eq!(f.p99_us, 991.0);
        assert!((f.max_us - 50_000.0).abs() < 1e-6);
    }
}
