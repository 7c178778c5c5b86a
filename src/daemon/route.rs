//! Routing (`[daemon] route`, `mavins run --route`): the autopilot's traffic to every
//! ground-station link, the ground stations' traffic to the autopilot, as mavlink-router and
//! MAVProxy forward it. Pure logic and counters: the session hands each received frame's
//! identity and target here and sends the frame's received bytes (signature and all) to the
//! links this returns.
//!
//! The rules (mavlink-router's `Endpoint::accept_msg`, MAVLink's routing guide
//! <https://mavlink.io/en/guide/routing.html>):
//! - Star topology: the autopilot links (the first `n_autopilot`; `mavins run` may name several)
//!   ↔ each routed ground-station link; never back out the link a frame came in on, never from
//!   one ground station to another, nor from one autopilot link to another.
//! - On an autopilot link only frames from an admitted vehicle's source enter the routes (an
//!   unadmitted impostor there is not relayed to the ground stations, nor back to itself). Which
//!   source(s) behind an autopilot link a frame goes to is the session's (the target vehicle's,
//!   or every admitted one's there for a broadcast).
//! - Each (system, component) is bound to the link it is heard on for `route_timeout_s` after
//!   its last frame; the same identity on another link meanwhile is a loop (a frame we sent
//!   coming back) or an impostor: dropped. This is what keeps two ground-station links that
//!   see each other from looping, and a frame from being delivered twice.
//! - A message with a target system (and component) goes only to the links where that target
//!   was heard (component 0 = any component of the system); a target heard nowhere is dropped
//!   (mavlink-router does the same). A message without a target (or target system 0) goes to
//!   every routed link but its own.
//! - Each ground-station link may forward at most `route_gcs_max_hz` frames per second (token
//!   bucket, one second of burst) towards the autopilot: a flood from one ground station is
//!   dropped here and cannot crowd the autopilot's link.

use std::collections::HashMap;
use std::time::{Duration, Instant};

/// Identities remembered at most (oldest forgotten first): far more than a MAVLink network has.
const MAX_ENTRIES: usize = 1024;

/// Routing counters of one link.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RouteCounters {
    /// Frames received on this link and forwarded to at least one other link.
    pub forwarded_in: u64,
    /// Frames sent out on this link on behalf of another.
    pub forwarded_out: u64,
    /// Frames received on this link and not forwarded: loop or impostor identity, rate limit,
    /// target heard nowhere, or not from the locked autopilot (on link 0).
    pub dropped: u64,
    /// Frames meant for this link that it could not take (unsigned frame for a signing link, no
    /// admitted vehicle's source behind an autopilot link). Forwarded frames leave in the link's
    /// batch: one the socket then drops is counted in the session's dropped sends.
    pub send_failed: u64,
}

/// Who sent a frame and whom it is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Addressing {
    pub system: u8,
    pub component: u8,
    /// `Some((system, component))` for messages with target fields (MAVLink's `target_system`,
    /// `target_component`; component 0 when the message has only a system).
    pub target: Option<(u8, u8)>,
}

#[derive(Debug, Clone, Copy)]
struct Entry {
    link: usize,
    last: Instant,
}

#[derive(Debug, Clone, Copy)]
struct Bucket {
    tokens: f64,
    at: Instant,
}

/// The router's state: which identity lives behind which link, and the counters.
#[derive(Debug)]
pub struct Router {
    /// Routed links (index = link; the first `n_autopilot` the autopilot links).
    routed: Vec<bool>,
    n_autopilot: usize,
    table: HashMap<(u8, u8), Entry>,
    buckets: Vec<Bucket>,
    max_gcs_hz: f64,
    timeout: Duration,
    counters: Vec<RouteCounters>,
}

impl Router {
    /// `routed[i]`: link `i` takes part (an autopilot link must, for anything to be
    /// forwarded); links `0..n_autopilot` are the autopilot links.
    pub fn new(
        routed: Vec<bool>,
        n_autopilot: usize,
        max_gcs_hz: f64,
        timeout_s: f64,
        now: Instant,
    ) -> Self {
        let n = routed.len();
        let burst = max_gcs_hz.max(0.0);
        Self {
            routed,
            n_autopilot,
            table: HashMap::new(),
            buckets: vec![
                Bucket {
                    tokens: burst,
                    at: now,
                };
                n
            ],
            max_gcs_hz: burst,
            timeout: Duration::from_secs_f64(timeout_s.clamp(0.1, 3600.0)),
            counters: vec![RouteCounters::default(); n],
        }
    }

    /// Is any link routed (an autopilot link and at least one ground station's).
    pub fn active(&self) -> bool {
        let (ap, gcs) = self
            .routed
            .split_at(self.n_autopilot.min(self.routed.len()));
        ap.iter().any(|&r| r) && gcs.iter().any(|&r| r)
    }

    /// The live-settable rate limit (PARAM_SET of `route_gcs_max_hz`).
    pub fn set_max_gcs_hz(&mut self, hz: f64) {
        self.max_gcs_hz = hz.max(0.0);
    }

    pub fn counters(&self) -> &[RouteCounters] {
        &self.counters
    }

    /// Where a frame received on `link` goes (pushed to `out`, empty when nowhere).
    /// `from_autopilot`: on an autopilot link, the frame comes from an admitted vehicle's source.
    pub fn route(
        &mut self,
        link: usize,
        from_autopilot: bool,
        a: Addressing,
        now: Instant,
        out: &mut Vec<usize>,
    ) {
        out.clear();
        if !self.active() || !self.routed.get(link).copied().unwrap_or(false) {
            return;
        }
        let on_autopilot_link = link < self.n_autopilot;
        if on_autopilot_link && !from_autopilot {
            self.counters[link].dropped += 1;
            return;
        }
        if !self.learn(link, a.system, a.component, now) {
            self.counters[link].dropped += 1;
            return;
        }
        if !on_autopilot_link && !self.take_token(link, now) {
            self.counters[link].dropped += 1;
            return;
        }
        let candidates = if on_autopilot_link {
            self.n_autopilot..self.routed.len()
        } else {
            0..self.n_autopilot.min(self.routed.len())
        };
        for m in candidates {
            if !self.routed[m] {
                continue;
            }
            let wanted = match a.target {
                None | Some((0, _)) => true,
                Some((sys, comp)) => self.heard_behind(m, sys, comp, now),
            };
            if wanted {
                out.push(m);
            }
        }
        if out.is_empty() {
            self.counters[link].dropped += 1;
        } else {
            self.counters[link].forwarded_in += 1;
        }
    }

    /// The outcome of sending a forwarded frame on `link`.
    pub fn sent(&mut self, link: usize, ok: bool) {
        if let Some(c) = self.counters.get_mut(link) {
            if ok {
                c.forwarded_out += 1;
            } else {
                c.send_failed += 1;
            }
        }
    }

    /// Bind (system, component) to `link`; false when it is bound to another link (loop or
    /// impostor) and still fresh there.
    fn learn(&mut self, link: usize, system: u8, component: u8, now: Instant) -> bool {
        let key = (system, component);
        if let Some(e) = self.table.get_mut(&key) {
            if e.link != link && now.duration_since(e.last) < self.timeout {
                return false;
            }
            *e = Entry { link, last: now };
            return true;
        }
        if self.table.len() >= MAX_ENTRIES {
            if let Some(oldest) = self
                .table
                .iter()
                .min_by_key(|(_, e)| e.last)
                .map(|(k, _)| *k)
            {
                self.table.remove(&oldest);
            }
        }
        self.table.insert(key, Entry { link, last: now });
        true
    }

    /// Was (system, component) heard behind `link` lately (component 0: any of the system).
    fn heard_behind(&self, link: usize, system: u8, component: u8, now: Instant) -> bool {
        let fresh = |e: &Entry| e.link == link && now.duration_since(e.last) < self.timeout;
        if component == 0 {
            self.table
                .iter()
                .any(|(&(s, _), e)| s == system && fresh(e))
        } else {
            self.table.get(&(system, component)).is_some_and(fresh)
        }
    }

    /// Token bucket of a ground-station link: `max_gcs_hz` tokens per second, one second's worth
    /// at most.
    fn take_token(&mut self, link: usize, now: Instant) -> bool {
        let rate = self.max_gcs_hz;
        let b = &mut self.buckets[link];
        let dt = now.duration_since(b.at).as_secs_f64();
        b.at = now;
        b.tokens = (b.tokens + dt * rate).min(rate);
        if b.tokens >= 1.0 {
            b.tokens -= 1.0;
            true
        } else {
            false
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const AP: Addressing = Addressing {
        system: 1,
        component: 1,
        target: None,
    };

    fn gcs(target: Option<(u8, u8)>) -> Addressing {
        Addressing {
            system: 255,
            component: 190,
            target,
        }
    }

    fn routed(r: &mut Router, link: usize, from_ap: bool, a: Addressing, t: Instant) -> Vec<usize> {
        let mut out = Vec::new();
        r.route(link, from_ap, a, t, &mut out);
        out
    }

    #[test]
    fn star_topology_by_target_never_back_out() {
        let t = Instant::now();
        let mut r = Router::new(vec![true, true, true], 1, 500.0, 5.0, t);
        // The autopilot's broadcast goes to both ground stations, not back to link 0.
        assert_eq!(routed(&mut r, 0, true, AP, t), vec![1, 2]);
        // A ground station's HEARTBEAT goes to the autopilot only, not to the other station.
        assert_eq!(routed(&mut r, 1, false, gcs(None), t), vec![0]);
        // Its command to the autopilot: link 0; to a component nobody has heard: nowhere.
        assert_eq!(routed(&mut r, 1, false, gcs(Some((1, 1))), t), vec![0]);
        assert_eq!(routed(&mut r, 1, false, gcs(Some((1, 0))), t), vec![0]);
        assert!(routed(&mut r, 1, false, gcs(Some((1, 97))), t).is_empty());
        // The autopilot's reply to 255/190 goes to link 1 only.
        let ack = Addressing {
            target: Some((255, 190)),
            ..AP
        };
        assert_eq!(routed(&mut r, 0, true, ack, t), vec![1]);
        assert_eq!(r.counters()[1].forwarded_in, 3);
        assert_eq!(r.counters()[1].dropped, 1);
    }

    #[test]
    fn loops_impostors_and_unlocked_sources_are_dropped() {
        let t = Instant::now();
        let mut r = Router::new(vec![true, true, true], 1, 500.0, 5.0, t);
        assert_eq!(routed(&mut r, 0, true, AP, t), vec![1, 2]);
        // The autopilot's frame coming back on a ground-station link (two stations bridged):
        // a loop, not forwarded anywhere.
        assert!(routed(&mut r, 2, false, AP, t).is_empty());
        // The ground station heard on link 1, then the same identity on link 2: dropped there.
        assert_eq!(routed(&mut r, 1, false, gcs(None), t), vec![0]);
        assert!(routed(&mut r, 2, false, gcs(None), t).is_empty());
        // After the timeout the identity may move.
        let later = t + Duration::from_secs(6);
        assert_eq!(routed(&mut r, 2, false, gcs(None), later), vec![0]);
        // On the autopilot link, a sender that is not the locked autopilot is not relayed.
        assert!(routed(&mut r, 0, false, gcs(None), later).is_empty());
        assert_eq!(r.counters()[0].dropped, 1);
        assert_eq!(r.counters()[2].dropped, 2);
    }

    #[test]
    fn a_flooding_ground_station_is_limited_and_the_other_is_not() {
        let t = Instant::now();
        let mut r = Router::new(vec![true, true, true], 1, 100.0, 5.0, t);
        let other = Addressing {
            system: 254,
            component: 190,
            target: None,
        };
        let mut sent = 0;
        for i in 0..1000 {
            // 1000 frames in 0.1 s from link 1: 100 of burst + 10 of refill get through.
            let at = t + Duration::from_micros(i * 100);
            sent += routed(&mut r, 1, false, gcs(None), at).len();
        }
        assert!((100..=112).contains(&sent), "{sent} forwarded");
        assert_eq!(
            routed(&mut r, 2, false, other, t + Duration::from_millis(100)),
            vec![0]
        );
        assert_eq!(r.counters()[1].dropped, 1000 - sent as u64);
    }

    #[test]
    fn skipped_links_and_routing_off() {
        let t = Instant::now();
        let mut r = Router::new(vec![true, false, true], 1, 500.0, 5.0, t);
        assert_eq!(routed(&mut r, 0, true, AP, t), vec![2]);
        assert!(routed(&mut r, 1, false, gcs(None), t).is_empty());
        let mut off = Router::new(vec![false, false], 1, 500.0, 5.0, t);
        assert!(!off.active());
        assert!(routed(&mut off, 0, true, AP, t).is_empty());
        assert_eq!(off.counters()[0], RouteCounters::default());
    }

    #[test]
    fn two_autopilot_links_each_target_goes_behind_its_own() {
        let t = Instant::now();
        // Links 0 and 1: autopilot links (vehicles 1 and 2); link 2: a ground station.
        let mut r = Router::new(vec![true, true, true], 2, 500.0, 5.0, t);
        let v2 = Addressing {
            system: 2,
            component: 1,
            target: None,
        };
        // Each vehicle's traffic goes to the ground station only, never to the other autopilot.
        assert_eq!(routed(&mut r, 0, true, AP, t), vec![2]);
        assert_eq!(routed(&mut r, 1, true, v2, t), vec![2]);
        // A command to vehicle 2 goes to link 1 only; a broadcast to both autopilot links.
        assert_eq!(routed(&mut r, 2, false, gcs(Some((2, 1))), t), vec![1]);
        assert_eq!(routed(&mut r, 2, false, gcs(Some((1, 0))), t), vec![0]);
        assert_eq!(routed(&mut r, 2, false, gcs(None), t), vec![0, 1]);
        // An unadmitted sender on the second autopilot link is not relayed.
        assert!(routed(&mut r, 1, false, gcs(None), t).is_empty());
        assert_eq!(r.counters()[1].dropped, 1);
    }

    #[test]
    fn identity_table_is_bounded() {
        let t = Instant::now();
        let mut r = Router::new(vec![true, true], 1, 1e9, 5.0, t);
        for s in 0..=255u8 {
            for c in 0..8u8 {
                let a = Addressing {
                    system: s,
                    component: c,
                    target: None,
                };
                routed(
                    &mut r,
                    1,
                    false,
                    a,
                    t + Duration::from_micros(u64::from(s) * 8 + u64::from(c)),
                );
            }
        }
        assert!(r.table.len() <= MAX_ENTRIES);
    }
}
