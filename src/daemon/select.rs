//! Which autopilots (vehicles) the session listens to, admitted so that no single sender can
//! capture one.
//!
//! A sender becomes a *candidate* with its first vehicle HEARTBEAT (autopilot ≠ INVALID, type ≠
//! GCS / onboard controller, as the decoder's rule). It *qualifies* after `lock_heartbeats`
//! HEARTBEATs, none more than `autopilot_timeout_s` apart, **and** `lock_sensor_frames` IMU
//! frames (RAW_IMU, SCALED_IMU*, HIGHRES_IMU) from the same (system, component) since its first
//! HEARTBEAT: a stray or forged HEARTBEAT alone never wins. The first to qualify is *locked*: the
//! pipeline is started afresh and fed that system's frames, from the candidate's first HEARTBEAT
//! on (held meanwhile, at most [`MAX_HELD`] frames), then everything from that system as it comes.
//! Up to `[daemon] max_vehicles` systems are locked at once, each a vehicle of its own. When that
//! many are locked, one that qualifies takes the place of a *lost* one only (no HEARTBEAT for
//! `autopilot_timeout_s`; the one lost longest): established vehicles are never evicted by
//! newcomers, forged or not (with `max_vehicles = 1`, the single-autopilot *switch*). A vehicle
//! lost for `vehicle_drop_s` is forgotten ([`Selector::drop_lost`]).
//!
//! Each locked (system, component) is accepted only from the link and source (UDP address, TCP
//! client) that carried it when it qualified; frames claiming its identity from elsewhere are
//! dropped and counted, and replies go to that source only. The source moves only after the old
//! one has been silent for `autopilot_timeout_s`.
//!
//! `[decode] system_id` pins the system: it is locked from the start and nothing else is
//! considered. Everything here is bounded: at most `max_vehicles` locked, [`MAX_CANDIDATES`]
//! (or twice `max_vehicles`) candidates, HEARTBEAT-only ones forgotten first, and [`MAX_HELD`]
//! held frames (oldest dropped first, counted).

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::{MavAutopilot, MavMessage, MavType};
use mavlink::MavHeader;

use super::connection::Source;

/// Candidates tracked at once, at least (the stalest HEARTBEAT-only one is forgotten beyond this;
/// the bound is twice `max_vehicles` when that is more, so a whole swarm can qualify at once).
pub const MAX_CANDIDATES: usize = 16;
/// Frames of candidates held until one is locked (about 2 s of a 200 Hz IMU stream with the rest).
pub const MAX_HELD: usize = 4096;

/// Where a frame came from: link number and the source on that link.
pub type Origin = (usize, Source);

/// A frame held while its sender is a candidate.
#[derive(Debug, Clone)]
pub struct Held {
    pub link: usize,
    pub origin: Origin,
    pub rx_us: u64,
    pub header: MavHeader,
    pub msg: MavMessage,
}

#[derive(Debug, Clone)]
struct Candidate {
    last_heartbeat: Instant,
    heartbeats: u32,
    imu_frames: u32,
}

/// The locked autopilot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Locked {
    pub system: u8,
    /// `None` only when pinned by `[decode] system_id` without a component and not yet heard.
    pub component: Option<u8>,
    /// Where its own (system, component) frames come from; `None` until heard (pinned).
    pub origin: Option<Origin>,
}

/// What to do with a frame.
#[derive(Debug)]
pub enum Verdict {
    /// Feed it to the pipeline of this locked system.
    Forward(u8),
    /// Not for a pipeline (a candidate's frame held, another system, or a spoofed identity).
    Hold,
    /// A new autopilot is locked: start a fresh pipeline for it and feed it these frames (the
    /// current one included, last). `previous` is the lost one whose place it takes.
    Lock {
        locked: Locked,
        frames: Vec<Held>,
        previous: Option<Locked>,
    },
}

/// One locked autopilot and its liveness at its origin.
#[derive(Debug, Clone, Copy)]
struct LockedState {
    id: Locked,
    /// Last HEARTBEAT from its origin.
    heartbeat: Option<Instant>,
    /// Last frame of its (system, component) from its origin.
    seen: Option<Instant>,
}

/// Counters for the summary.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SelectStats {
    /// Locks (the first one included).
    pub locks: u64,
    /// Frames claiming the locked autopilot's identity from another link or source, dropped.
    pub spoofed: u64,
    /// Held frames dropped because the hold was full.
    pub held_dropped: u64,
    /// Qualified autopilots not locked because `max_vehicles` were locked and none was lost.
    pub full_refused: u64,
    /// Locked autopilots forgotten after `vehicle_drop_s` lost.
    pub dropped: u64,
}

pub struct Selector {
    lock_heartbeats: u32,
    lock_imu_frames: u32,
    timeout: Duration,
    pinned: bool,
    max_locked: usize,
    max_candidates: usize,
    locked: BTreeMap<u8, LockedState>,
    /// By (system, component, origin): the same identity from two sources is two candidates,
    /// so a spoofer cannot keep resetting the real one's run.
    candidates: HashMap<(u8, u8, Origin), Candidate>,
    held: VecDeque<Held>,
    stats: SelectStats,
}

/// A vehicle HEARTBEAT by the decoder's rule.
pub fn is_vehicle_heartbeat(msg: &MavMessage) -> bool {
    match msg {
        MavMessage::HEARTBEAT(hb) => {
            !matches!(
                hb.mavtype,
                MavType::MAV_TYPE_GCS | MavType::MAV_TYPE_ONBOARD_CONTROLLER
            ) && hb.autopilot != MavAutopilot::MAV_AUTOPILOT_INVALID
        }
        _ => false,
    }
}

fn is_imu(msg: &MavMessage) -> bool {
    matches!(
        msg,
        MavMessage::RAW_IMU(_)
            | MavMessage::SCALED_IMU(_)
            | MavMessage::SCALED_IMU2(_)
            | MavMessage::SCALED_IMU3(_)
            | MavMessage::HIGHRES_IMU(_)
    )
}

impl Selector {
    /// `pinned`: `[decode] system_id` (and `component_id`): that one system only.
    /// `max_locked`: `[daemon] max_vehicles` (at least 1).
    pub fn new(
        lock_heartbeats: u32,
        lock_imu_frames: u32,
        timeout: Duration,
        pinned: Option<(u8, Option<u8>)>,
        max_locked: usize,
    ) -> Self {
        let max_locked = if pinned.is_some() {
            1
        } else {
            max_locked.max(1)
        };
        let locked = pinned
            .map(|(system, component)| {
                let id = Locked {
                    system,
                    component,
                    origin: None,
                };
                (
                    system,
                    LockedState {
                        id,
                        heartbeat: None,
                        seen: None,
                    },
                )
            })
            .into_iter()
            .collect();
        Self {
            lock_heartbeats: lock_heartbeats.max(1),
            lock_imu_frames,
            timeout,
            pinned: pinned.is_some(),
            max_locked,
            max_candidates: MAX_CANDIDATES.max(2 * max_locked),
            locked,
            candidates: HashMap::new(),
            held: VecDeque::new(),
            stats: SelectStats::default(),
        }
    }

    /// The locked autopilot of `system`.
    pub fn locked_system(&self, system: u8) -> Option<Locked> {
        self.locked.get(&system).map(|l| l.id)
    }

    /// Is any autopilot locked (a pinned one counts from the start).
    pub fn any_locked(&self) -> bool {
        !self.locked.is_empty()
    }

    pub fn stats(&self) -> &SelectStats {
        &self.stats
    }

    /// A locked autopilot has sent no HEARTBEAT for `after` (or never did).
    fn lost_for(l: &LockedState, now: Instant, after: Duration) -> bool {
        l.heartbeat.is_none_or(|t| now.duration_since(t) > after)
    }

    /// Forget the locked autopilots (not a pinned one) without a HEARTBEAT for `after`; returns
    /// them, so that their vehicles are dropped too.
    pub fn drop_lost(&mut self, now: Instant, after: Duration) -> Vec<Locked> {
        if self.pinned {
            return Vec::new();
        }
        let gone: Vec<u8> = self
            .locked
            .iter()
            .filter(|(_, l)| Self::lost_for(l, now, after))
            .map(|(s, _)| *s)
            .collect();
        self.stats.dropped += gone.len() as u64;
        gone.iter()
            .filter_map(|s| self.locked.remove(s).map(|l| l.id))
            .collect()
    }

    /// Classify one frame received at `now` on `origin`.
    pub fn observe(
        &mut self,
        origin: Origin,
        rx_us: u64,
        header: &MavHeader,
        msg: &MavMessage,
        now: Instant,
    ) -> Verdict {
        let (Ok(system), component) = (u8::try_from(header.system_id), header.component_id) else {
            return Verdict::Hold;
        };
        if self.locked.contains_key(&system) {
            return self.locked_frame(system, origin, component, msg, now);
        }
        if self.pinned {
            return Verdict::Hold;
        }
        self.candidate_frame(origin, rx_us, header, msg, now)
    }

    fn locked_frame(
        &mut self,
        system: u8,
        origin: Origin,
        component: u8,
        msg: &MavMessage,
        now: Instant,
    ) -> Verdict {
        let timeout = self.timeout;
        let Some(l) = self.locked.get_mut(&system) else {
            return Verdict::Hold;
        };
        let own = match l.id.component {
            Some(c) => c == component,
            // Pinned without a component: the first vehicle HEARTBEAT names it.
            None if is_vehicle_heartbeat(msg) => {
                l.id.component = Some(component);
                true
            }
            None => false,
        };
        if !own {
            // Companion components of the locked system (vision, odometry, …): from anywhere.
            return Verdict::Forward(system);
        }
        let current = l.id.origin;
        let source_silent = l.seen.is_none_or(|t| now.duration_since(t) > timeout);
        if current != Some(origin) {
            if current.is_some() && !source_silent {
                self.stats.spoofed += 1;
                return Verdict::Hold;
            }
            l.id.origin = Some(origin);
        }
        l.seen = Some(now);
        if is_vehicle_heartbeat(msg) {
            l.heartbeat = Some(now);
        }
        Verdict::Forward(system)
    }

    fn candidate_frame(
        &mut self,
        origin: Origin,
        rx_us: u64,
        header: &MavHeader,
        msg: &MavMessage,
        now: Instant,
    ) -> Verdict {
        let (system, component) = (header.system_id as u8, header.component_id);
        let key = (system, component, origin);
        if is_vehicle_heartbeat(msg) {
            let timeout = self.timeout;
            match self.candidates.get_mut(&key) {
                Some(c) if now.duration_since(c.last_heartbeat) <= timeout => {
                    c.heartbeats += 1;
                    c.last_heartbeat = now;
                }
                _ => {
                    if self.candidates.len() >= self.max_candidates
                        && !self.candidates.contains_key(&key)
                    {
                        self.forget_stalest();
                    }
                    // A new run (new sender, or after a gap): held frames of the old run no
                    // longer lead up to a first HEARTBEAT.
                    self.held.retain(|h| {
                        !(h.header.system_id == header.system_id
                            && h.header.component_id == component
                            && h.origin == origin)
                    });
                    self.candidates.insert(
                        key,
                        Candidate {
                            last_heartbeat: now,
                            heartbeats: 1,
                            imu_frames: 0,
                        },
                    );
                }
            }
        } else if is_imu(msg) {
            if let Some(c) = self.candidates.get_mut(&key) {
                c.imu_frames = c.imu_frames.saturating_add(1);
            }
        }
        // Hold the frames of any system that has a candidate (its companions' too).
        if !self.candidates.keys().any(|(s, _, _)| *s == system) {
            return Verdict::Hold;
        }
        if self.held.len() >= MAX_HELD {
            self.held.pop_front();
            self.stats.held_dropped += 1;
        }
        self.held.push_back(Held {
            link: origin.0,
            origin,
            rx_us,
            header: *header,
            msg: msg.clone(),
        });
        let qualified = self.candidates.get(&key).is_some_and(|c| {
            c.heartbeats >= self.lock_heartbeats
                && c.imu_frames >= self.lock_imu_frames
                && now.duration_since(c.last_heartbeat) <= self.timeout
        });
        if !qualified {
            return Verdict::Hold;
        }
        // Room for it, or the place of the vehicle lost longest; established ones stay.
        let previous = if self.locked.len() < self.max_locked {
            None
        } else {
            let timeout = self.timeout;
            let lost = self
                .locked
                .iter()
                .filter(|(_, l)| Self::lost_for(l, now, timeout))
                .min_by_key(|(_, l)| l.heartbeat)
                .map(|(s, _)| *s);
            match lost.and_then(|s| self.locked.remove(&s)) {
                Some(l) => Some(l.id),
                None => {
                    self.stats.full_refused += 1;
                    return Verdict::Hold;
                }
            }
        };
        self.lock(key, origin, now, previous)
    }

    fn lock(
        &mut self,
        key: (u8, u8, Origin),
        origin: Origin,
        now: Instant,
        previous: Option<Locked>,
    ) -> Verdict {
        let (system, component, _) = key;
        self.candidates.retain(|(s, _, _), _| *s != system);
        let held = std::mem::take(&mut self.held);
        let (frames, rest): (Vec<Held>, Vec<Held>) = held
            .into_iter()
            .partition(|h| h.header.system_id == u32::from(system));
        self.held = rest.into();
        // The locked component's frames must come from its origin; its companions' from anywhere.
        let frames = frames
            .into_iter()
            .filter(|h| h.header.component_id != component || h.origin == origin)
            .collect();
        let locked = Locked {
            system,
            component: Some(component),
            origin: Some(origin),
        };
        self.locked.insert(
            system,
            LockedState {
                id: locked,
                heartbeat: Some(now),
                seen: Some(now),
            },
        );
        self.stats.locks += 1;
        Verdict::Lock {
            locked,
            frames,
            previous,
        }
    }

    /// Forget a candidate: one that sent no IMU frame yet first (a HEARTBEAT-only flood cannot
    /// push out a real vehicle on its way to qualifying), the stalest among them.
    fn forget_stalest(&mut self) {
        if let Some(k) = self
            .candidates
            .iter()
            .min_by_key(|(_, c)| (c.imu_frames > 0, c.last_heartbeat))
            .map(|(k, _)| *k)
        {
            self.candidates.remove(&k);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::RAW_IMU_DATA;

    fn hdr(system_id: u32, component_id: u8) -> MavHeader {
        MavHeader {
            system_id,
            component_id,
            sequence: 0,
        }
    }

    fn hb() -> MavMessage {
        crate::daemon::forge::vehicle_heartbeat()
    }

    fn imu() -> MavMessage {
        MavMessage::RAW_IMU(RAW_IMU_DATA::default())
    }

    const A: Origin = (0, Source::Fixed);

    #[test]
    fn one_heartbeat_does_not_capture_and_the_real_one_locks_with_its_history() {
        let t0 = Instant::now();
        let mut s = Selector::new(2, 10, Duration::from_secs(3), None, 1);
        let ms = |n: u64| t0 + Duration::from_millis(n);
        assert!(matches!(
            s.observe(A, 0, &hdr(42, 1), &hb(), ms(0)),
            Verdict::Hold
        ));
        assert!(matches!(
            s.observe(A, 0, &hdr(1, 1), &hb(), ms(10)),
            Verdict::Hold
        ));
        for i in 0..10 {
            s.observe(A, 0, &hdr(1, 1), &imu(), ms(20 + i));
        }
        let Verdict::Lock {
            frames, previous, ..
        } = s.observe(A, 0, &hdr(1, 1), &hb(), ms(1000))
        else {
            panic!("no lock")
        };
        assert_eq!(previous, None);
        assert_eq!(
            frames.len(),
            12,
            "first HEARTBEAT, 10 IMU frames, the second HEARTBEAT"
        );
        assert!(frames.iter().all(|h| h.header.system_id == 1));
        assert_eq!(s.locked_system(1).map(|l| l.system), Some(1));
        assert!(matches!(
            s.observe(A, 0, &hdr(42, 1), &imu(), ms(1001)),
            Verdict::Hold
        ));
        assert!(matches!(
            s.observe(A, 0, &hdr(1, 1), &imu(), ms(1002)),
            Verdict::Forward(_)
        ));
        // The locked identity from another source is dropped while the real one talks.
        let b: Origin = (0, Source::Addr(([127, 0, 0, 1], 9).into()));
        assert!(matches!(
            s.observe(b, 0, &hdr(1, 1), &imu(), ms(1003)),
            Verdict::Hold
        ));
        assert_eq!(s.stats().spoofed, 1);
    }

    #[test]
    fn another_autopilot_takes_over_only_when_the_locked_one_is_lost() {
        let t0 = Instant::now();
        let mut s = Selector::new(2, 1, Duration::from_secs(3), None, 1);
        let at = |n: u64| t0 + Duration::from_millis(n);
        s.observe(A, 0, &hdr(1, 1), &hb(), at(0));
        s.observe(A, 0, &hdr(1, 1), &imu(), at(1));
        assert!(matches!(
            s.observe(A, 0, &hdr(1, 1), &hb(), at(900)),
            Verdict::Lock { .. }
        ));
        // System 2 qualifies while 1 is alive: no switch.
        s.observe(A, 0, &hdr(2, 1), &hb(), at(1000));
        s.observe(A, 0, &hdr(2, 1), &imu(), at(1001));
        assert!(matches!(
            s.observe(A, 0, &hdr(2, 1), &hb(), at(1500)),
            Verdict::Hold
        ));
        // 1 goes silent; 2 goes on: it takes over once 1 is lost.
        for k in 2..8 {
            let t = 1500 + k * 700;
            let v = s.observe(A, 0, &hdr(2, 1), &hb(), at(t));
            if t > 900 + 3000 {
                let Verdict::Lock { previous, .. } = v else {
                    panic!("no switch at {t} ms")
                };
                assert_eq!(previous.map(|l| l.system), Some(1));
                return;
            }
            assert!(matches!(v, Verdict::Hold), "switched at {t} ms");
        }
        panic!("never switched");
    }

    #[test]
    fn pinned_system_is_locked_from_the_start() {
        let mut s = Selector::new(2, 10, Duration::from_secs(3), Some((1, None)), 1);
        let now = Instant::now();
        assert!(matches!(
            s.observe(A, 0, &hdr(1, 1), &imu(), now),
            Verdict::Forward(_)
        ));
        assert!(matches!(
            s.observe(A, 0, &hdr(42, 1), &hb(), now),
            Verdict::Hold
        ));
        assert!(matches!(
            s.observe(A, 0, &hdr(1, 1), &hb(), now),
            Verdict::Forward(_)
        ));
        assert_eq!(s.locked_system(1).and_then(|l| l.component), Some(1));
    }

    #[test]
    fn a_full_fleet_keeps_its_live_vehicles_and_forgets_lost_ones() {
        let t0 = Instant::now();
        let mut s = Selector::new(2, 1, Duration::from_secs(3), None, 2);
        let at = |n: u64| t0 + Duration::from_millis(n);
        let qualify = |s: &mut Selector, sys: u32, t: u64| {
            s.observe(A, 0, &hdr(sys, 1), &hb(), at(t));
            s.observe(A, 0, &hdr(sys, 1), &imu(), at(t + 1));
            s.observe(A, 0, &hdr(sys, 1), &hb(), at(t + 900))
        };
        assert!(matches!(
            qualify(&mut s, 1, 0),
            Verdict::Lock { previous: None, .. }
        ));
        assert!(matches!(
            qualify(&mut s, 2, 0),
            Verdict::Lock { previous: None, .. }
        ));
        // Both alive: a third that qualifies is refused (counted), and both still forward.
        assert!(matches!(qualify(&mut s, 3, 1000), Verdict::Hold));
        assert_eq!(s.stats().full_refused, 1);
        for sys in [1, 2] {
            s.observe(A, 0, &hdr(sys, 1), &hb(), at(1800));
            assert!(matches!(
                s.observe(A, 0, &hdr(sys, 1), &imu(), at(1801)),
                Verdict::Forward(x) if u32::from(x) == sys
            ));
        }
        // 2 goes on; 1 falls silent: 3 takes 1's place once 1 is lost.
        s.observe(A, 0, &hdr(2, 1), &hb(), at(4500));
        let v = qualify(&mut s, 3, 4000);
        assert!(
            matches!(v, Verdict::Lock { previous: Some(p), .. } if p.system == 1),
            "{v:?}"
        );
        // 2 silent for 10 s: dropped; 3 (heard at 4900) is kept.
        let dropped = s.drop_lost(at(13_700), Duration::from_secs(9));
        assert_eq!(
            dropped.iter().map(|l| l.system).collect::<Vec<_>>(),
            vec![2]
        );
        assert!(s.locked_system(2).is_none() && s.locked_system(3).is_some());
        assert_eq!(s.stats().dropped, 1);
    }
}
