//! Injected GPS faults, on simulation (boot) time in seconds.

use nalgebra::Vector2;

/// A closed-open interval [start, end), s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeWindow {
    pub start_s: f64,
    pub end_s: f64,
}

impl TimeWindow {
    pub fn contains(&self, t_s: f64) -> bool {
        t_s >= self.start_s && t_s < self.end_s
    }
}

/// A step offset of the reported position (m, north and east) while the window lasts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GpsGlitch {
    pub window: TimeWindow,
    pub offset_ne_m: Vector2<f64>,
}

/// A spoofer dragging the reported position away at `rate_ne_mps` (m/s, north and east) from the
/// window's start; the offset (rate × elapsed) vanishes when the spoofer stops at the window's end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpoofRamp {
    pub window: TimeWindow,
    pub rate_ne_mps: Vector2<f64>,
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct Faults {
    pub gps_glitch: Vec<GpsGlitch>,
    /// Intervals with no fix (GPS_RAW_INT still sent, fix_type NO_FIX).
    pub gps_loss: Vec<TimeWindow>,
    pub spoof_ramp: Vec<SpoofRamp>,
}

impl Faults {
    /// Total injected horizontal offset at fix time `t_s`, m (north, east).
    pub fn gps_offset_ne_m(&self, t_s: f64) -> Vector2<f64> {
        let glitch: Vector2<f64> = self
            .gps_glitch
            .iter()
            .filter(|g| g.window.contains(t_s))
            .map(|g| g.offset_ne_m)
            .sum();
        let spoof: Vector2<f64> = self
            .spoof_ramp
            .iter()
            .filter(|s| s.window.contains(t_s))
            .map(|s| s.rate_ne_mps * (t_s - s.window.start_s))
            .sum();
        glitch + spoof
    }

    pub fn gps_lost(&self, t_s: f64) -> bool {
        self.gps_loss.iter().any(|w| w.contains(t_s))
    }
}
