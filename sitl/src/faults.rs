//! Injected faults, on simulation time in seconds: GPS glitches, loss and spoofing; an
//! autopilot reboot in flight (silence, then a boot clock starting again from zero while the
//! vehicle keeps flying); saturated IMU samples; forged IMU time stamps.

use mavlink::dialects::ardupilotmega::MavMessage;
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

/// The autopilot reboots at `at_s`: nothing is sent for `outage_s`, then every boot-time stamp
/// counts from the restart (`at_s + outage_s` is boot time 0 of the new boot).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reboot {
    pub at_s: f64,
    pub outage_s: f64,
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct Faults {
    pub gps_glitch: Vec<GpsGlitch>,
    /// Intervals with no fix (GPS_RAW_INT still sent, fix_type NO_FIX).
    pub gps_loss: Vec<TimeWindow>,
    pub spoof_ramp: Vec<SpoofRamp>,
    /// Autopilot reboots in flight.
    pub reboot: Vec<Reboot>,
    /// Intervals in which every RAW_IMU field reads its int16 extreme (±32767, sign of the truth).
    pub imu_saturation: Vec<TimeWindow>,
    /// Times at which an extra RAW_IMU stamped `time_usec = 2^64 − 1` follows the real one.
    pub forged_imu_time_s: Vec<f64>,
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

    /// The boot clock at simulation time `t_s` (s), `None` while the autopilot is rebooting
    /// (nothing is sent).
    pub fn boot_time_s(&self, t_s: f64) -> Option<f64> {
        let mut boot = t_s;
        for r in &self.reboot {
            if t_s >= r.at_s && t_s < r.at_s + r.outage_s {
                return None;
            }
            if t_s >= r.at_s + r.outage_s {
                boot = boot.min(t_s - (r.at_s + r.outage_s));
            }
        }
        Some(boot)
    }

    pub fn imu_saturated(&self, t_s: f64) -> bool {
        self.imu_saturation.iter().any(|w| w.contains(t_s))
    }

    /// Whether a forged-time RAW_IMU goes out in the tick [t_s, t_s + tick_s).
    pub fn forge_imu_time(&self, t_s: f64, tick_s: f64) -> bool {
        self.forged_imu_time_s
            .iter()
            .any(|&f| f >= t_s && f < t_s + tick_s)
    }
}

/// Move a message's boot-time stamps back by `shift_s` (a reboot's new clock): RAW_IMU and
/// GPS_RAW_INT `time_usec`, SCALED_PRESSURE, ATTITUDE and SYSTEM_TIME `time_boot_ms`.
pub fn restamp(msg: &mut MavMessage, shift_s: f64) {
    if shift_s <= 0.0 {
        return;
    }
    let us = (shift_s * 1e6).round() as u64;
    let ms = (shift_s * 1e3).round() as u32;
    match msg {
        MavMessage::RAW_IMU(d) => d.time_usec = d.time_usec.saturating_sub(us),
        MavMessage::GPS_RAW_INT(d) => d.time_usec = d.time_usec.saturating_sub(us),
        MavMessage::SCALED_PRESSURE(d) => d.time_boot_ms = d.time_boot_ms.saturating_sub(ms),
        MavMessage::ATTITUDE(d) => d.time_boot_ms = d.time_boot_ms.saturating_sub(ms),
        MavMessage::SYSTEM_TIME(d) => d.time_boot_ms = d.time_boot_ms.saturating_sub(ms),
        _ => {}
    }
}

/// A RAW_IMU with every sensor field at its int16 extreme, keeping each field's sign.
pub fn saturate_raw_imu(msg: &mut MavMessage) {
    if let MavMessage::RAW_IMU(d) = msg {
        let sat = |v: &mut i16| *v = if *v < 0 { i16::MIN } else { i16::MAX };
        for v in [
            &mut d.xacc,
            &mut d.yacc,
            &mut d.zacc,
            &mut d.xgyro,
            &mut d.ygyro,
            &mut d.zgyro,
        ] {
            sat(v);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_reboot_silences_then_restarts_the_boot_clock() {
        let f = Faults {
            reboot: vec![Reboot {
                at_s: 50.0,
                outage_s: 4.0,
            }],
            ..Default::default()
        };
        assert_eq!(f.boot_time_s(49.0), Some(49.0));
        assert_eq!(f.boot_time_s(52.0), None);
        assert_eq!(f.boot_time_s(60.0), Some(6.0));
    }
}
