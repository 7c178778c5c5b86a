//! The session's bounds on the wall clock, so that no input can make it grow or shout without
//! limit: a token bucket ([`Bucket`]), the STATUSTEXT budget ([`TEXTS_PER_S`], burst
//! [`TEXT_BURST`]), the per-source decode limit ([`DecodeLimiter`]) and the event ring
//! ([`EventRing`], [`EVENTS_KEPT`]).

use std::collections::{HashMap, VecDeque};
use std::time::Instant;

use super::DaemonEvent;

/// STATUSTEXT frames per second, sustained, to the ground stations (a person reads a few a
/// second at most; QGroundControl and Mission Planner show each one). A long text is several
/// frames (50 characters each) and costs that many.
pub const TEXTS_PER_S: f64 = 2.0;
/// STATUSTEXT frames allowed at once above the sustained rate (one event and its neighbours).
pub const TEXT_BURST: f64 = 5.0;
/// Characters per STATUSTEXT chunk (the message's `text` field).
const STATUSTEXT_CHUNK: usize = 50;
/// Events kept for the summary (the oldest are counted and dropped beyond this).
pub const EVENTS_KEPT: usize = 256;
/// Sources tracked by the decode limiter before its table is started afresh.
const DECODE_KEYS: usize = 1024;

/// A token bucket on the wall clock: `rate` tokens per second, at most `burst` saved.
#[derive(Debug, Clone)]
pub struct Bucket {
    rate: f64,
    burst: f64,
    tokens: f64,
    at: Instant,
}

impl Bucket {
    pub fn new(rate: f64, burst: f64, now: Instant) -> Self {
        Self {
            rate,
            burst,
            tokens: burst,
            at: now,
        }
    }

    /// Take one token if there is one.
    pub fn take(&mut self, now: Instant) -> bool {
        self.take_n(1.0, now)
    }

    /// Take `n` tokens if there are that many.
    pub fn take_n(&mut self, n: f64, now: Instant) -> bool {
        let dt = now.saturating_duration_since(self.at).as_secs_f64();
        self.at = now;
        self.tokens = (self.tokens + dt * self.rate).min(self.burst);
        if self.tokens >= n {
            self.tokens -= n;
            true
        } else {
            false
        }
    }
}

/// The STATUSTEXT budget: texts over it are counted, and the next one sent says how many.
#[derive(Debug, Clone)]
pub struct TextBudget {
    bucket: Bucket,
    suppressed_since: u64,
    pub suppressed: u64,
}

impl TextBudget {
    pub fn new(now: Instant) -> Self {
        Self {
            bucket: Bucket::new(TEXTS_PER_S, TEXT_BURST, now),
            suppressed_since: 0,
            suppressed: 0,
        }
    }

    /// The text to send for `text` now, or `None` when over budget (a text of several
    /// STATUSTEXT chunks costs one token per chunk).
    pub fn admit(&mut self, text: &str, now: Instant) -> Option<String> {
        let n = self.suppressed_since;
        let full = if n == 0 {
            text.to_string()
        } else {
            format!("{text} (+{n} texts suppressed)")
        };
        let chunks = full.len().div_ceil(STATUSTEXT_CHUNK).clamp(1, 5);
        if !self.bucket.take_n(chunks as f64, now) {
            self.suppressed += 1;
            self.suppressed_since += 1;
            return None;
        }
        self.suppressed_since = 0;
        Some(full)
    }
}

/// Per (system, component, message id) decode limit: beyond `max_hz` frames in one wall-clock
/// second, the rest of that second is shed (counted).
#[derive(Debug, Clone)]
pub struct DecodeLimiter {
    max_per_s: u64,
    window_start: Instant,
    counts: HashMap<(u32, u8, u32), u64>,
    pub shed: u64,
    /// Shed frames per message id.
    pub shed_by_id: HashMap<u32, u64>,
}

impl DecodeLimiter {
    /// `max_hz` 0 = no limit.
    pub fn new(max_hz: f64, now: Instant) -> Self {
        Self {
            max_per_s: if max_hz > 0.0 {
                max_hz.ceil() as u64
            } else {
                u64::MAX
            },
            window_start: now,
            counts: HashMap::new(),
            shed: 0,
            shed_by_id: HashMap::new(),
        }
    }

    /// True if this frame may be decoded.
    pub fn admit(&mut self, system: u32, component: u8, msg_id: u32, now: Instant) -> bool {
        if self.max_per_s == u64::MAX {
            return true;
        }
        if now
            .saturating_duration_since(self.window_start)
            .as_secs_f64()
            >= 1.0
            || self.counts.len() >= DECODE_KEYS
        {
            self.window_start = now;
            self.counts.clear();
        }
        let n = self.counts.entry((system, component, msg_id)).or_insert(0);
        *n += 1;
        if *n <= self.max_per_s {
            return true;
        }
        self.shed += 1;
        if self.shed_by_id.len() < DECODE_KEYS || self.shed_by_id.contains_key(&msg_id) {
            *self.shed_by_id.entry(msg_id).or_insert(0) += 1;
        }
        false
    }
}

/// The last [`EVENTS_KEPT`] events, and how many older ones were dropped.
#[derive(Debug, Clone, Default)]
pub struct EventRing {
    events: VecDeque<DaemonEvent>,
    pub dropped: u64,
}

impl EventRing {
    pub fn push(&mut self, ev: DaemonEvent) {
        if self.events.len() >= EVENTS_KEPT {
            self.events.pop_front();
            self.dropped += 1;
        }
        self.events.push_back(ev);
    }

    pub fn into_vec(self) -> Vec<DaemonEvent> {
        self.events.into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::Severity;
    use std::time::Duration;

    #[test]
    fn text_budget_holds_its_rate_and_says_what_it_dropped() {
        let t0 = Instant::now();
        let mut b = TextBudget::new(t0);
        let mut sent = Vec::new();
        // 1000 texts/s for 10 s.
        for i in 0..10_000u64 {
            let now = t0 + Duration::from_millis(i);
            if let Some(t) = b.admit("x", now) {
                sent.push(t);
            }
        }
        let max = TEXT_BURST + 10.0 * TEXTS_PER_S + 1.0;
        assert!(sent.len() as f64 <= max, "{} texts", sent.len());
        assert!(sent.len() >= 20);
        assert_eq!(b.suppressed, 10_000 - sent.len() as u64);
        assert!(sent.last().is_some_and(|t| t.contains("texts suppressed")));
    }

    #[test]
    fn decode_limit_sheds_beyond_the_rate_per_source() {
        let t0 = Instant::now();
        let mut l = DecodeLimiter::new(100.0, t0);
        let ok = (0..1000).filter(|_| l.admit(1, 1, 27, t0)).count();
        assert_eq!(ok, 100);
        assert!(l.admit(1, 1, 24, t0), "another message has its own budget");
        assert!(
            l.admit(1, 1, 27, t0 + Duration::from_secs(1)),
            "next second"
        );
        assert_eq!(l.shed, 900);
    }

    #[test]
    fn ring_keeps_the_latest() {
        let mut r = EventRing::default();
        for i in 0..1000 {
            r.push(DaemonEvent::new(Severity::Info, format!("{i}")));
        }
        assert_eq!(r.dropped, 1000 - EVENTS_KEPT as u64);
        let v = r.into_vec();
        assert_eq!(v.len(), EVENTS_KEPT);
        assert_eq!(v.last().map(|e| e.text.as_str()), Some("999"));
    }
}
