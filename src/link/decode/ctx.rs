//! One message being decoded: the narrow view of the [`Decoder`] that the family files use —
//! the settings, the autopilot kind, placing a stamp on the timeline (with the reboot, repeat and
//! jump bookkeeping in [`DecodeStats`]), the per-boot memory, and pushing a sample.

use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::MavHeader;

use super::finite::sample_is_finite;
use super::units::UNIX_TIME_US;
use super::{AutopilotKind, DecodeConfig, DecodeStats, Decoder, ImuStream};
use crate::link::timeline::{Placed, StreamKey};
use crate::sample::{Sample, SampleData, Source};

/// What the family decoders remember within one autopilot boot; forgotten on a reboot.
#[derive(Debug, Clone, Default)]
pub struct EpochMemory {
    /// GPS_RAW_INT `time_usec` of the last emitted fix per instance (its repeats are dropped).
    pub last_gps_fix_us: crate::link::small_hash::SmallMap<u8, u64>,
    /// WHEEL_DISTANCE: timeline µs and cumulative distances of the previous message.
    pub last_wheels: Option<(u64, [f64; 16])>,
}

/// One message being decoded: borrows the decoder and the output.
pub struct Ctx<'a> {
    dec: &'a mut Decoder,
    rx_us: u64,
    system: u8,
    component: u8,
    /// The message being decoded (named when one of its samples is rejected).
    msg: &'a MavMessage,
    out: &'a mut Vec<Sample>,
}

impl<'a> Ctx<'a> {
    pub(super) fn new(
        dec: &'a mut Decoder,
        rx_us: u64,
        header: &MavHeader,
        msg: &'a MavMessage,
        out: &'a mut Vec<Sample>,
    ) -> Self {
        Self {
            dec,
            rx_us,
            system: header.system_id as u8,
            component: header.component_id,
            msg,
            out,
        }
    }

    pub fn cfg(&self) -> &DecodeConfig {
        &self.dec.cfg
    }

    /// The autopilot family, once its HEARTBEAT is seen.
    pub fn kind(&self) -> Option<AutopilotKind> {
        self.dec.autopilot.and_then(|a| a.kind)
    }

    /// The sending component of this message.
    pub fn component(&self) -> u8 {
        self.component
    }

    /// The message comes from the autopilot component itself.
    pub fn sent_by_autopilot(&self) -> bool {
        self.dec
            .autopilot
            .is_some_and(|a| a.component_id == self.component)
    }

    /// The IMU stream in use ([`Decoder::primary_imu`]).
    pub fn primary_imu(&self) -> ImuStream {
        self.dec.primary_imu()
    }

    /// Latest autopilot time placed on the timeline, µs.
    pub fn latest_us(&self) -> Option<u64> {
        self.dec.timeline.latest_us()
    }

    pub fn stats(&mut self) -> &mut DecodeStats {
        &mut self.dec.stats
    }

    pub fn epoch(&mut self) -> &mut EpochMemory {
        &mut self.dec.epoch
    }

    fn source(&self, instance: u8) -> Source {
        Source {
            system: self.system,
            component: self.component,
            instance,
        }
    }

    /// Push a sample when every field the estimator reads is finite (counted by kind), else
    /// count and drop it ([`sample_is_finite`]).
    #[inline(always)]
    pub fn push(&mut self, t_us: u64, instance: u8, data: SampleData) {
        if !sample_is_finite(&data) {
            self.dec.reject_non_finite(&data, self.msg);
            return;
        }
        self.dec.stats.count(&data);
        let s = Sample::new(t_us, self.rx_us, self.source(instance), data);
        self.out.push(s);
    }

    /// Place a boot-time stamp of a non-IMU stream; `None` (counted) when it cannot be placed.
    pub fn place(&mut self, key: StreamKey, raw_us: u64) -> Option<u64> {
        if raw_us >= UNIX_TIME_US {
            return Some(self.dec.timeline.latest_us().unwrap_or(0));
        }
        let placed = self.dec.timeline.place(key, raw_us);
        self.settle(placed)
    }

    /// Place an IMU stamp: the primary stream defines reboots; secondaries are ordinary streams.
    pub fn place_imu(&mut self, primary: bool, key: StreamKey, raw_us: u64) -> Option<u64> {
        if !primary {
            return self.place(key, raw_us);
        }
        let placed = self.dec.timeline.place_imu(raw_us, self.rx_us);
        self.settle(placed)
    }

    /// Count what the timeline said; after a reboot the per-epoch memory (GPS repeats, wheel
    /// distances) starts again.
    fn settle(&mut self, placed: Placed) -> Option<u64> {
        let stats = &mut self.dec.stats;
        match placed {
            Placed::At(t) => Some(t),
            Placed::AfterReboot(t) => {
                stats.reboots += 1;
                self.dec.epoch = EpochMemory::default();
                Some(t)
            }
            Placed::OutOfOrder => {
                stats.out_of_order += 1;
                None
            }
            Placed::Jumped => {
                stats.time_jumps += 1;
                None
            }
        }
    }

    /// A message of a handled type that cannot be used (counted).
    pub fn unusable(&mut self) {
        self.dec.stats.unusable += 1;
    }
}
