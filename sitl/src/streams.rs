//! Which messages go out when: per-stream intervals on a 400 Hz scheduler loop, changed at run
//! time by MAV_CMD_SET_MESSAGE_INTERVAL (511) as ArduPilot does (param1 message id, param2
//! interval µs; −1 disables, 0 restores the default; intervals shorter than the loop can serve —
//! faster than 0.8 × SCHED_LOOP_RATE = 320 Hz — are DENIED).

use mavlink::dialects::ardupilotmega::MavResult;

/// ArduPilot's default SCHED_LOOP_RATE for copters, Hz.
pub const LOOP_RATE_HZ: u64 = 400;
/// One scheduler tick, µs.
pub const TICK_US: u64 = 1_000_000 / LOOP_RATE_HZ;
/// Shortest interval accepted: 1 / (0.8 × 400 Hz) = 3125 µs.
pub const MIN_INTERVAL_US: u64 = 1_000_000 * 10 / (8 * LOOP_RATE_HZ);

/// The messages this vehicle can stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stream {
    Heartbeat,
    SystemTime,
    RawImu,
    GpsRawInt,
    ScaledPressure,
    Attitude,
    SimState,
}

impl Stream {
    pub const ALL: [Stream; 7] = [
        Stream::Heartbeat,
        Stream::SystemTime,
        Stream::RawImu,
        Stream::GpsRawInt,
        Stream::ScaledPressure,
        Stream::Attitude,
        Stream::SimState,
    ];

    /// MAVLink message id.
    pub fn message_id(self) -> u32 {
        match self {
            Stream::Heartbeat => 0,
            Stream::SystemTime => 2,
            Stream::RawImu => 27,
            Stream::GpsRawInt => 24,
            Stream::ScaledPressure => 29,
            Stream::Attitude => 30,
            Stream::SimState => 108,
        }
    }

    pub fn from_message_id(id: u32) -> Option<Stream> {
        Stream::ALL.into_iter().find(|s| s.message_id() == id)
    }

    /// Default interval (µs) and phase within it (µs), like ArduPilot's SITL streams: HEARTBEAT
    /// and SYSTEM_TIME 1 Hz, RAW_IMU 200 Hz, GPS_RAW_INT 10 Hz (each 5 Hz fix sent twice),
    /// SCALED_PRESSURE 20 Hz, ATTITUDE and SIM_STATE 50 Hz.
    fn default_schedule(self) -> (Option<u64>, u64) {
        match self {
            Stream::Heartbeat => (Some(1_000_000), 0),
            Stream::SystemTime => (Some(1_000_000), 2_500),
            Stream::RawImu => (Some(5_000), 0),
            Stream::GpsRawInt => (Some(100_000), 50_000),
            Stream::ScaledPressure => (Some(50_000), 10_000),
            Stream::Attitude => (Some(20_000), 5_000),
            Stream::SimState => (Some(20_000), 5_000),
        }
    }

    fn index(self) -> usize {
        Stream::ALL.iter().position(|s| *s == self).unwrap_or(0)
    }
}

/// Intervals of every stream (µs, `None` = off) and when each is next due.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamRates {
    interval_us: [Option<u64>; 7],
    next_due_us: [u64; 7],
}

impl Default for StreamRates {
    fn default() -> Self {
        let mut r = Self {
            interval_us: [None; 7],
            next_due_us: [0; 7],
        };
        for s in Stream::ALL {
            let (interval, phase) = s.default_schedule();
            r.interval_us[s.index()] = interval;
            r.next_due_us[s.index()] = phase;
        }
        r
    }
}

impl StreamRates {
    pub fn interval_us(&self, s: Stream) -> Option<u64> {
        self.interval_us[s.index()]
    }

    /// Set a stream's interval directly (config time; no loop-rate check beyond one tick).
    pub fn set_interval_us(&mut self, s: Stream, interval: Option<u64>) {
        self.interval_us[s.index()] = interval.map(|i| i.max(TICK_US));
    }

    /// Handle SET_MESSAGE_INTERVAL(`message_id`, `interval_us`) at boot time `now_us`.
    pub fn request(&mut self, message_id: f32, interval_us: f32, now_us: u64) -> MavResult {
        if !message_id.is_finite() || !interval_us.is_finite() || message_id < 0.0 {
            return MavResult::MAV_RESULT_DENIED;
        }
        let Some(s) = Stream::from_message_id(message_id.round() as u32) else {
            return MavResult::MAV_RESULT_UNSUPPORTED;
        };
        let interval = match interval_us.round() as i64 {
            -1 => None,
            0 => s.default_schedule().0,
            i if i < 0 => return MavResult::MAV_RESULT_DENIED,
            i if (i as u64) < MIN_INTERVAL_US => return MavResult::MAV_RESULT_DENIED,
            i => Some(i as u64),
        };
        self.interval_us[s.index()] = interval;
        self.next_due_us[s.index()] = now_us;
        MavResult::MAV_RESULT_ACCEPTED
    }

    /// Streams due at scheduler tick `now_us`, in [`Stream::ALL`] order; each one's next due
    /// time advances by its interval (re-anchored if the loop fell more than one interval behind).
    pub fn due(&mut self, now_us: u64) -> Vec<Stream> {
        let mut out = Vec::new();
        for s in Stream::ALL {
            let i = s.index();
            let Some(interval) = self.interval_us[i] else {
                continue;
            };
            if now_us >= self.next_due_us[i] {
                out.push(s);
                self.next_due_us[i] += interval;
                if self.next_due_us[i] <= now_us {
                    self.next_due_us[i] = now_us + interval;
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_rates_and_interval_requests() {
        let mut r = StreamRates::default();
        let n_imu = (0..400u64)
            .filter(|k| r.due(k * TICK_US).contains(&Stream::RawImu))
            .count();
        assert_eq!(n_imu, 200);
        assert_eq!(r.request(27.0, 4000.0, 0), MavResult::MAV_RESULT_ACCEPTED);
        assert_eq!(r.request(27.0, 2500.0, 0), MavResult::MAV_RESULT_DENIED);
        assert_eq!(
            r.request(9999.0, 5000.0, 0),
            MavResult::MAV_RESULT_UNSUPPORTED
        );
        assert_eq!(r.request(27.0, -1.0, 0), MavResult::MAV_RESULT_ACCEPTED);
        assert_eq!(r.interval_us(Stream::RawImu), None);
        assert_eq!(r.request(27.0, 0.0, 0), MavResult::MAV_RESULT_ACCEPTED);
        assert_eq!(r.interval_us(Stream::RawImu), Some(5000));
    }
}
