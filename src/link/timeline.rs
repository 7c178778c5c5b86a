//! One monotonic microsecond timeline from the autopilot's boot clock.
//!
//! Messages carry "time since boot" (µs or ms). When the autopilot reboots, that clock starts again
//! from zero; the timeline keeps going by adding an epoch offset, so `t_us = raw_us + offset_us`
//! never steps back on the IMU stream.
//!
//! Rules:
//! - A reboot is detected on the primary IMU stream when its time goes back by more than
//!   `reboot_threshold_us` (default 2 s). The new offset places the first post-reboot sample one
//!   receive-time gap after the last pre-reboot sample (so the timeline stays close to elapsed
//!   time), and at least its own boot time after it (so the new epoch starts after the old one).
//! - IMU samples that repeat or go back by less than the threshold are out of order: rejected.
//! - Other streams pass through untouched when slightly older than the IMU (GPS `time_usec` is the
//!   fix time, ~100 ms before arrival). A stream whose own time goes back by more than the threshold
//!   before the IMU has shown a reboot is rejected (it cannot be placed yet). Until the first IMU
//!   sample, any stream's large backward jump counts as a reboot.

use std::collections::HashMap;

/// Identifies one timestamped stream: MAVLink message id and sensor instance.
pub type StreamKey = (u32, u8);

/// Per-stream memory: last raw time and the epoch it belonged to.
#[derive(Debug, Clone, Copy)]
struct StreamClock {
    last_raw_us: u64,
    epoch: u32,
}

/// Result of placing one timestamp.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Placed {
    /// On the timeline at this µs.
    At(u64),
    /// At this µs, and it started a new epoch (reboot detected).
    AfterReboot(u64),
    /// Repeated or out of order on a stream that must be monotonic.
    OutOfOrder,
    /// Went back by more than the threshold before a reboot was confirmed.
    Jumped,
}

#[derive(Debug, Clone)]
pub struct Timeline {
    threshold_us: u64,
    offset_us: u64,
    epoch: u32,
    /// Last primary-IMU sample: raw time, mapped time, receive time.
    last_imu: Option<(u64, u64, u64)>,
    streams: HashMap<StreamKey, StreamClock>,
    latest_us: Option<u64>,
    reboots: u64,
}

impl Timeline {
    pub fn new(reboot_threshold_us: u64) -> Self {
        Self {
            threshold_us: reboot_threshold_us.max(1),
            offset_us: 0,
            epoch: 0,
            last_imu: None,
            streams: HashMap::new(),
            latest_us: None,
            reboots: 0,
        }
    }

    /// Latest time placed on the timeline so far (any stream), µs.
    pub fn latest_us(&self) -> Option<u64> {
        self.latest_us
    }

    /// Reboots detected so far.
    pub fn reboots(&self) -> u64 {
        self.reboots
    }

    fn seen(&mut self, t_us: u64) {
        self.latest_us = Some(self.latest_us.map_or(t_us, |l| l.max(t_us)));
    }

    /// Start a new epoch so that `raw_us` lands `gap_us` after `last_mapped_us`, but never so that
    /// the new boot (raw time 0) falls before `last_mapped_us`: every sample of the new epoch,
    /// whatever its stream, is then later than every sample of the old one.
    fn new_epoch(&mut self, raw_us: u64, last_mapped_us: u64, gap_us: u64) -> u64 {
        let t = last_mapped_us.saturating_add(gap_us.max(raw_us.saturating_add(1)));
        self.offset_us = t.saturating_sub(raw_us);
        self.epoch += 1;
        self.reboots += 1;
        t
    }

    /// Place a primary-IMU timestamp (`raw_us` boot µs, `rx_us` receive µs).
    pub fn place_imu(&mut self, raw_us: u64, rx_us: u64) -> Placed {
        let placed = match self.last_imu {
            Some((last_raw, last_mapped, last_rx))
                if raw_us.saturating_add(self.threshold_us) < last_raw =>
            {
                let t = self.new_epoch(raw_us, last_mapped, rx_us.saturating_sub(last_rx));
                tracing::warn!(
                    "autopilot clock went back from {last_raw} µs to {raw_us} µs on the IMU stream: \
                     reboot assumed, timeline continues at {t} µs"
                );
                Placed::AfterReboot(t)
            }
            Some((last_raw, _, _)) if raw_us <= last_raw => return Placed::OutOfOrder,
            _ => Placed::At(raw_us.saturating_add(self.offset_us)),
        };
        let t = match placed {
            Placed::At(t) | Placed::AfterReboot(t) => t,
            Placed::OutOfOrder | Placed::Jumped => return placed,
        };
        self.last_imu = Some((raw_us, t, rx_us));
        self.seen(t);
        placed
    }

    /// Place a timestamp of any other stream.
    pub fn place(&mut self, key: StreamKey, raw_us: u64) -> Placed {
        let mut placed = Placed::At(raw_us.saturating_add(self.offset_us));
        if let Some(clock) = self.streams.get(&key).copied() {
            let jumped_back = raw_us.saturating_add(self.threshold_us) < clock.last_raw_us;
            if jumped_back && clock.epoch == self.epoch {
                if self.last_imu.is_some() {
                    return Placed::Jumped;
                }
                // No IMU stream to confirm it: this stream's own jump is the reboot.
                let last_mapped = self.latest_us.unwrap_or(0);
                let t = self.new_epoch(raw_us, last_mapped, 1);
                tracing::warn!(
                    "autopilot clock went back on stream {key:?} (no IMU stream): reboot assumed"
                );
                placed = Placed::AfterReboot(t);
            }
        }
        self.streams.insert(
            key,
            StreamClock {
                last_raw_us: raw_us,
                epoch: self.epoch,
            },
        );
        if let Placed::At(t) | Placed::AfterReboot(t) = placed {
            self.seen(t);
        }
        placed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: u64 = 1_000_000;

    #[test]
    fn reboot_keeps_imu_monotonic_and_others_follow() {
        let mut tl = Timeline::new(2 * S);
        let rx0 = 1_700_000_000 * S;
        assert_eq!(tl.place_imu(100 * S, rx0), Placed::At(100 * S));
        assert_eq!(tl.place((24, 0), 99 * S), Placed::At(99 * S));
        // Reboot: boot clock restarts at 1 s, 10 s of wall time later.
        let before = tl.place((24, 0), S);
        assert_eq!(
            before,
            Placed::Jumped,
            "GPS cannot be placed before the IMU confirms"
        );
        let Placed::AfterReboot(t) = tl.place_imu(S, rx0 + 10 * S) else {
            panic!("reboot not detected")
        };
        assert_eq!(t, 110 * S);
        assert_eq!(tl.reboots(), 1);
        assert_eq!(tl.place((24, 0), S / 2), Placed::At(110 * S - S / 2));
        assert_eq!(
            tl.place_imu(S + 5000, rx0 + 10 * S + 5000),
            Placed::At(110 * S + 5000)
        );
    }

    #[test]
    fn the_new_epoch_starts_after_the_old_one_ends() {
        // The first IMU message after the reboot says 5 s since boot but arrives only 1 s after the
        // last one before it: boot time 0 must still land after the old epoch.
        let mut tl = Timeline::new(2 * S);
        tl.place_imu(100 * S, 0);
        let Placed::AfterReboot(t) = tl.place_imu(5 * S, S) else {
            panic!("reboot not detected")
        };
        assert_eq!(t, 105 * S + 1);
        assert_eq!(tl.place((24, 0), 0), Placed::At(100 * S + 1));
    }

    #[test]
    fn small_backsteps_pass_on_other_streams_but_not_on_the_imu() {
        let mut tl = Timeline::new(2 * S);
        assert_eq!(tl.place_imu(10 * S, 0), Placed::At(10 * S));
        assert_eq!(tl.place_imu(10 * S, 0), Placed::OutOfOrder);
        assert_eq!(tl.place_imu(10 * S - 1000, 0), Placed::OutOfOrder);
        assert_eq!(
            tl.place((24, 0), 10 * S - 150_000),
            Placed::At(10 * S - 150_000)
        );
        assert_eq!(tl.latest_us(), Some(10 * S));
    }
}
