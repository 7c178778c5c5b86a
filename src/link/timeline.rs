//! One monotonic microsecond timeline from the autopilot's boot clock.
//!
//! Messages carry "time since boot" (µs or ms). When the autopilot reboots, that clock starts again
//! from zero; the timeline keeps going by adding an epoch offset, so `t_us = raw_us + offset_us`
//! never steps back on the IMU stream.
//!
//! Rules (primary IMU stream):
//! - A sample is *consistent* with the current epoch when its raw time is later than the last
//!   accepted one and ahead of it by at most the receive-time gap plus `threshold_us` (default
//!   2 s): a boot clock cannot run faster than the wall clock by seconds.
//! - Anything else — the clock going back by more than the threshold (a reboot, or a looping
//!   stream), or forward by hours, or `2^64−1` — is a *candidate* for a new epoch and is not used.
//!   A new epoch starts only after [`CONFIRM_RUN`] candidates in a row that are consistent with
//!   each other; a sample consistent with the current epoch in between drops the candidates. One
//!   forged frame is thus rejected and never ends the session, and a clock alternating between two
//!   values (two senders, a reboot storm) stays on the epoch it has.
//! - The new epoch places its first sample one receive-time gap after the last sample of the old
//!   one (so the timeline stays close to elapsed time) and, after a backward jump, at least its
//!   own boot time after it (so every sample of the new boot, whatever its stream, is later than
//!   every sample of the old one).
//! - IMU samples that repeat or go back by less than the threshold are out of order: rejected.
//!
//! Other streams pass through untouched when slightly older than the IMU (GPS `time_usec` is the
//! fix time, ~100 ms before arrival). A stream whose own time goes back by more than the threshold
//! before the IMU has shown a reboot is rejected (it cannot be placed yet); so is one whose time
//! lands more than the threshold (plus the receive gap) ahead of the IMU's. Until the first IMU
//! sample, any stream's large backward jump counts as a reboot.

use super::small_hash::SmallMap;

/// Candidates in a row, consistent with each other, that start a new epoch: 10 samples, 50 ms
/// of a 200 Hz IMU stream, 0.2 s at ArduPilot's usual 50 Hz RAW_IMU — a longer run of a wrong
/// clock than any single forged or corrupt frame gives, short against a real reboot's outage.
pub const CONFIRM_RUN: u32 = 10;
/// Raw times at or beyond this are never placed (2^62 µs ≈ 146 000 years since boot): such a
/// stamp is corruption or a forgery (`2^64−1`), and accepting it would leave no room on the
/// timeline after it.
const ABSURD_RAW_US: u64 = 1 << 62;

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
    /// Implausible against the current epoch (a jump back before a reboot was confirmed, a jump
    /// ahead, an absurd value): not placed.
    Jumped,
}

/// A run of IMU stamps that disagree with the current epoch but agree with each other.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    last_raw_us: u64,
    last_rx_us: u64,
    run: u32,
}

#[derive(Debug, Clone)]
pub struct Timeline {
    threshold_us: u64,
    /// Mapped minus raw time of the current epoch, µs (negative after a forward jump).
    offset_us: i128,
    epoch: u32,
    /// Last primary-IMU sample: raw time, mapped time, receive time.
    last_imu: Option<(u64, u64, u64)>,
    candidate: Option<Candidate>,
    streams: SmallMap<StreamKey, StreamClock>,
    latest_us: Option<u64>,
    reboots: u64,
}

/// `raw` follows `last_raw` on the same clock: later, and ahead by at most the receive gap plus
/// the threshold.
fn follows(raw_us: u64, last_raw_us: u64, rx_gap_us: u64, threshold_us: u64) -> bool {
    raw_us > last_raw_us && raw_us - last_raw_us <= rx_gap_us.saturating_add(threshold_us)
}

impl Timeline {
    pub fn new(reboot_threshold_us: u64) -> Self {
        Self {
            threshold_us: reboot_threshold_us.max(1),
            offset_us: 0,
            epoch: 0,
            last_imu: None,
            candidate: None,
            streams: SmallMap::default(),
            latest_us: None,
            reboots: 0,
        }
    }

    /// Latest time placed on the timeline so far (any stream), µs.
    pub fn latest_us(&self) -> Option<u64> {
        self.latest_us
    }

    /// Reboots detected so far (new epochs, whatever their cause).
    pub fn reboots(&self) -> u64 {
        self.reboots
    }

    fn seen(&mut self, t_us: u64) {
        self.latest_us = Some(self.latest_us.map_or(t_us, |l| l.max(t_us)));
    }

    /// Raw time mapped on the current epoch; `None` when it would fall outside u64.
    fn map(&self, raw_us: u64) -> Option<u64> {
        u64::try_from(raw_us as i128 + self.offset_us).ok()
    }

    /// Start a new epoch so that `raw_us` lands `gap_us` after `last_mapped_us`, but, after a
    /// backward jump, never so that the new boot (raw time 0) falls before `last_mapped_us`.
    fn new_epoch(&mut self, raw_us: u64, last_mapped_us: u64, gap_us: u64, backward: bool) -> u64 {
        let min_gap = if backward {
            raw_us.saturating_add(1)
        } else {
            1
        };
        let t = last_mapped_us.saturating_add(gap_us.max(min_gap));
        self.offset_us = t as i128 - raw_us as i128;
        self.epoch += 1;
        self.reboots += 1;
        t
    }

    /// Place a primary-IMU timestamp (`raw_us` boot µs, `rx_us` receive µs).
    pub fn place_imu(&mut self, raw_us: u64, rx_us: u64) -> Placed {
        if raw_us >= ABSURD_RAW_US {
            return Placed::Jumped;
        }
        let Some((last_raw, last_mapped, last_rx)) = self.last_imu else {
            return self.accept_imu(raw_us, rx_us, false);
        };
        let gap = rx_us.saturating_sub(last_rx);
        if follows(raw_us, last_raw, gap, self.threshold_us) {
            self.candidate = None;
            return self.accept_imu(raw_us, rx_us, false);
        }
        if raw_us <= last_raw && last_raw - raw_us <= self.threshold_us {
            return Placed::OutOfOrder;
        }
        // Implausible against this epoch: one more of a run, or the start of one.
        let run = match self.candidate {
            Some(c)
                if follows(
                    raw_us,
                    c.last_raw_us,
                    rx_us.saturating_sub(c.last_rx_us),
                    self.threshold_us,
                ) =>
            {
                c.run + 1
            }
            _ => 1,
        };
        self.candidate = Some(Candidate {
            last_raw_us: raw_us,
            last_rx_us: rx_us,
            run,
        });
        if run < CONFIRM_RUN {
            return Placed::Jumped;
        }
        self.candidate = None;
        let backward = raw_us < last_raw;
        let t = self.new_epoch(raw_us, last_mapped, gap, backward);
        tracing::warn!(
            "autopilot clock {} from {last_raw} µs to {raw_us} µs on the IMU stream for {CONFIRM_RUN} \
             samples in a row: new epoch (reboot assumed), timeline continues at {t} µs",
            if backward { "went back" } else { "jumped ahead" }
        );
        self.accept_imu(raw_us, rx_us, true)
    }

    fn accept_imu(&mut self, raw_us: u64, rx_us: u64, rebooted: bool) -> Placed {
        let Some(t) = self.map(raw_us) else {
            return Placed::Jumped;
        };
        self.last_imu = Some((raw_us, t, rx_us));
        self.seen(t);
        if rebooted {
            Placed::AfterReboot(t)
        } else {
            Placed::At(t)
        }
    }

    /// Place a timestamp of any other stream.
    pub fn place(&mut self, key: StreamKey, raw_us: u64) -> Placed {
        if raw_us >= ABSURD_RAW_US {
            return Placed::Jumped;
        }
        let Some(mut t) = self.map(raw_us) else {
            return Placed::Jumped;
        };
        let mut placed = Placed::At(t);
        if let Some((_, imu_mapped, _)) = self.last_imu {
            // Far ahead of the IMU on this epoch: a forged or corrupt stamp.
            if t > imu_mapped.saturating_add(self.threshold_us) {
                return Placed::Jumped;
            }
        }
        if let Some(clock) = self.streams.get_mut(&key) {
            let jumped_back = raw_us.saturating_add(self.threshold_us) < clock.last_raw_us;
            if !(jumped_back && clock.epoch == self.epoch) {
                // The usual case: this stream goes on on the current epoch (one map lookup).
                *clock = StreamClock {
                    last_raw_us: raw_us,
                    epoch: self.epoch,
                };
                self.seen(t);
                return placed;
            }
            // Jumped back on this epoch.
            if self.last_imu.is_some() {
                return Placed::Jumped;
            }
            // No IMU stream to confirm it: this stream's own jump is the reboot.
            let last_mapped = self.latest_us.unwrap_or(0);
            t = self.new_epoch(raw_us, last_mapped, 1, true);
            tracing::warn!(
                "autopilot clock went back on stream {key:?} (no IMU stream): reboot assumed"
            );
            placed = Placed::AfterReboot(t);
        }
        self.streams.insert(
            key,
            StreamClock {
                last_raw_us: raw_us,
                epoch: self.epoch,
            },
        );
        self.seen(t);
        placed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: u64 = 1_000_000;
    /// 200 Hz.
    const DT: u64 = 5_000;

    /// Feed `n` IMU samples from raw `raw0` / receive `rx0` at 200 Hz; the placements.
    fn run(tl: &mut Timeline, raw0: u64, rx0: u64, n: u64) -> Vec<Placed> {
        (0..n)
            .map(|k| tl.place_imu(raw0 + k * DT, rx0 + k * DT))
            .collect()
    }

    #[test]
    fn reboot_keeps_imu_monotonic_and_others_follow() {
        let mut tl = Timeline::new(2 * S);
        let rx0 = 1_700_000_000 * S;
        assert_eq!(tl.place_imu(100 * S, rx0), Placed::At(100 * S));
        assert_eq!(tl.place((24, 0), 99 * S), Placed::At(99 * S));
        // Reboot: boot clock restarts at 1 s, 10 s of wall time later.
        assert_eq!(
            tl.place((24, 0), S),
            Placed::Jumped,
            "GPS cannot be placed before the IMU confirms"
        );
        let placed = run(&mut tl, S, rx0 + 10 * S, CONFIRM_RUN as u64);
        assert!(placed[..CONFIRM_RUN as usize - 1]
            .iter()
            .all(|p| *p == Placed::Jumped));
        let Some(Placed::AfterReboot(t)) = placed.last().copied() else {
            panic!("reboot not detected: {placed:?}")
        };
        // The confirming sample is (CONFIRM_RUN − 1) steps after the first of the new boot, and
        // lands its receive gap after the last sample of the old one.
        let k = (CONFIRM_RUN as u64 - 1) * DT;
        assert_eq!(t, 110 * S + k);
        assert_eq!(tl.reboots(), 1);
        assert_eq!(tl.place((24, 0), S / 2), Placed::At(110 * S - S / 2));
        assert_eq!(
            tl.place_imu(S + k + DT, rx0 + 10 * S + k + DT),
            Placed::At(110 * S + k + DT)
        );
    }

    #[test]
    fn the_new_epoch_starts_after_the_old_one_ends() {
        // The new boot's first IMU message says 5 s since boot but arrives only 1 s after the
        // last one before it: boot time 0 must still land after the old epoch.
        let mut tl = Timeline::new(2 * S);
        tl.place_imu(100 * S, 0);
        let placed = run(&mut tl, 5 * S, S, CONFIRM_RUN as u64);
        let Some(Placed::AfterReboot(t)) = placed.last().copied() else {
            panic!("reboot not detected")
        };
        let raw = 5 * S + (CONFIRM_RUN as u64 - 1) * DT;
        assert_eq!(t, 100 * S + raw + 1);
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

    #[test]
    fn one_forged_stamp_is_rejected_and_the_stream_goes_on() {
        let mut tl = Timeline::new(2 * S);
        let rx0 = 1_700_000_000 * S;
        run(&mut tl, 50 * S, rx0, 100);
        let next = 50 * S + 100 * DT;
        assert!(matches!(tl.place((24, 0), next - S / 10), Placed::At(_)));
        for forged in [u64::MAX, next + 3600 * S, 0] {
            assert_eq!(tl.place_imu(forged, rx0 + 100 * DT), Placed::Jumped);
            assert_eq!(tl.place((24, 0), forged), Placed::Jumped, "{forged}");
        }
        let after = run(&mut tl, next + DT, rx0 + 101 * DT, 50);
        assert!(
            after.iter().all(|p| matches!(p, Placed::At(_))),
            "{after:?}"
        );
        assert_eq!(tl.reboots(), 0);
        assert_eq!(tl.latest_us(), Some(next + 50 * DT));
    }

    #[test]
    fn an_alternating_clock_stays_on_its_epoch() {
        // Two clocks interleaved (100 s and 0 s since boot): never CONFIRM_RUN in a row.
        let mut tl = Timeline::new(2 * S);
        let mut accepted = 0;
        for n in 0..2000u64 {
            let raw = if n % 2 == 0 { 100 * S } else { 0 } + n * DT;
            if let Placed::At(_) = tl.place_imu(raw, n * DT) {
                accepted += 1;
            }
        }
        assert_eq!(tl.reboots(), 0);
        assert_eq!(accepted, 1000);
    }

    #[test]
    fn a_clock_that_jumps_ahead_for_good_gets_a_new_epoch_without_a_hole() {
        let mut tl = Timeline::new(2 * S);
        run(&mut tl, 10 * S, 0, 10);
        let last = 10 * S + 9 * DT;
        let placed = run(&mut tl, 5000 * S, 10 * DT, CONFIRM_RUN as u64 + 5);
        assert_eq!(tl.reboots(), 1);
        let mapped: Vec<u64> = placed
            .iter()
            .filter_map(|p| match p {
                Placed::At(t) | Placed::AfterReboot(t) => Some(*t),
                _ => None,
            })
            .collect();
        assert_eq!(mapped.len(), 6);
        // Continues one receive gap (CONFIRM_RUN samples) after the old epoch's last sample.
        assert_eq!(mapped[0], last + CONFIRM_RUN as u64 * DT);
        assert!(mapped.windows(2).all(|w| w[1] == w[0] + DT));
    }
}
