//! The live loop: bytes in → frames → the admitted vehicle's [`super::vehicle::Vehicle`]
//! (its `Pipeline` → `OutputStream`) → every ground station, sent from that vehicle's system id;
//! plus the daemon's own wall-clock duties (each vehicle's HEARTBEAT, stream requests and
//! liveness, dropping lost vehicles, status line, recording); what ground stations address to
//! our component of a vehicle (`commands`) and, with `--route`, forwarding (`route`). Output
//! frames are queued per link and destination and flushed once per handled input or tick
//! (`connection::Link::flush`). Replay drives the same `Pipeline`
//! and `OutputStream` the same way (`crate::replay`), so a recording of a one-vehicle session
//! replays to the same estimate messages.

use std::collections::HashMap;
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::{MavMessage, MavSeverity};
use mavlink::{MavHeader, Message};
use tokio::sync::{broadcast, mpsc, watch};

use super::commands::{Action, Component};
use super::connection::{Inbound, Link, Source};
use super::fleet::Fleet;
use super::framing::{Framer, FramingStats};
use super::latency::{LatencyStages, StageTimes};
use super::limits::{DecodeLimiter, EventRing, TextBudget};
use super::record::Recorder;
use super::route::{Addressing, Router};
use super::select::{Held, Locked, Selector, Verdict};
use super::spin::{SpinPlan, SpinTimer};
use super::summary::{MessageCounts, SessionSummary};
use super::vehicle::{Dest, Outbox, Vehicle};
use super::DaemonEvent;
use crate::config::Config;
use crate::estimate::Estimate;
use crate::filter::Severity;
use crate::link::signing::{Signer, Verifier};
use crate::link::{encode, frame};
use crate::output::{is_own_message, mav_severity};

/// Signing of one link: outgoing frames signed, incoming ones verified.
pub(super) struct LinkSigning {
    pub signer: Signer,
    pub verifier: Verifier,
}

/// Housekeeping tick (heartbeat, requests, liveness, flush, status): 20 Hz.
const TICK: Duration = Duration::from_millis(50);
/// Busy polling: looks straight at the autopilot links' UDP sockets per turn of the loop
/// before it yields to the runtime (whose `epoll_wait` serves the other links and the timers).
/// A look is one `recvmsg`, ≈ 4 µs on this project's 2-vCPU guest, so the runtime still runs
/// every few tens of µs.
const DIRECT_LOOKS: usize = 8;
/// Our STATUSTEXT ids for multi-chunk daemon texts start here, apart from the OutputStream's.
const DAEMON_TEXT_ID0: u16 = 0x8000;

/// Frame counts per message id (names resolved at the end).
#[derive(Default)]
struct Counts {
    frames: u64,
    by_id: HashMap<u32, u64>,
}

impl Counts {
    fn add(&mut self, id: u32) {
        self.frames += 1;
        *self.by_id.entry(id).or_insert(0) += 1;
    }

    fn named(&self) -> MessageCounts {
        self.by_id
            .iter()
            .map(|(&id, &n)| {
                let name =
                    MavMessage::default_message_from_id(id).map_or("unknown", |m| m.message_name());
                (name, n)
            })
            .collect()
    }
}

pub(super) struct Session {
    cfg: Config,
    /// The autopilot links first (`n_autopilot` of them), then the ground stations in order.
    links: Vec<Link>,
    n_autopilot: usize,
    framers: Vec<Framer>,
    /// tcpin clients' framers (a stream each), by (link, client).
    client_framers: HashMap<(usize, u64), Framer>,
    /// Framing counts of closed clients.
    closed_framing: FramingStats,
    signing: Vec<Option<LinkSigning>>,
    selector: Selector,
    limiter: DecodeLimiter,
    texts: TextBudget,
    /// Frames from another sender with our (system, component) but not our messages.
    identity_clashes: u64,
    /// Our own frames echoed back (our identity and one of our message ids), dropped.
    own_echoes: u64,
    /// GCS udpin links: the peer last named (to log a change once).
    gcs_peers: Vec<Option<Source>>,
    inbound: mpsc::Receiver<Inbound>,
    /// The vehicles estimated, by system id.
    fleet: Fleet,
    /// The primary vehicle whose origin is the reply peer of its link (`send` without a source).
    peer_of: Option<(u8, Option<super::select::Origin>)>,
    outbox: Outbox,
    record: Option<Recorder>,
    /// The primary vehicle's latest estimate.
    estimates: watch::Sender<Option<Estimate>>,
    /// Every vehicle's estimates, when someone asked for them ([`super::Daemon::fleet_estimates`]).
    pub(super) fleet_estimates: Option<broadcast::Sender<(u8, Estimate)>>,
    frame_buf: Vec<u8>,
    all_events: EventRing,
    text_id: u16,
    rx_counts: Counts,
    tx_counts: Counts,
    bytes_in: u64,
    send_dropped: u64,
    estimates_out: u64,
    latency: LatencyStages,
    started: Instant,
    next_status: Instant,
    status_window: (Instant, u64, u64, u64),
    /// `[daemon] route`: forwarding between the autopilot links and the ground stations.
    router: Router,
    /// Our component's parameters and commands (answering as every admitted vehicle).
    component: Component,
    /// `mavins run --busy-poll`: when to poll without sleeping.
    pub(super) spin: Option<SpinPlan>,
    /// Busy polling's receive buffer (allocated at the first spin window).
    spin_buf: Vec<u8>,
}

fn unix_us() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64)
}

pub(super) fn period(hz: f64) -> Duration {
    if hz > 0.0 && hz.is_finite() {
        Duration::from_secs_f64(1.0 / hz)
    } else {
        Duration::from_secs(3600 * 24 * 365)
    }
}

impl Session {
    pub(super) fn new(
        cfg: Config,
        links: Vec<Link>,
        n_autopilot: usize,
        signing: Vec<Option<LinkSigning>>,
        inbound: mpsc::Receiver<Inbound>,
        record: Option<Recorder>,
        estimates: watch::Sender<Option<Estimate>>,
    ) -> Self {
        let now = Instant::now();
        let d = &cfg.daemon;
        let selector = Selector::new(
            d.lock_heartbeats,
            d.lock_imu_frames,
            Duration::from_secs_f64(d.autopilot_timeout_s.clamp(0.1, 3600.0)),
            cfg.decode.system_id.map(|s| (s, cfg.decode.component_id)),
            d.max_vehicles as usize,
        );
        let limiter = DecodeLimiter::new(d.max_decode_hz, now);
        let gcs_peers = vec![None; links.len()];
        let framers = links.iter().map(|_| Framer::default()).collect();
        let status = period(1.0 / cfg.daemon.status_interval_s.max(0.0));
        // `route_skip_gcs` numbers the ground-station links from 1 (the first `--gcs`).
        let routed = (0..links.len())
            .map(|i| {
                d.route
                    && (i < n_autopilot
                        || !d.route_skip_gcs.contains(&((i - n_autopilot + 1) as u32)))
            })
            .collect();
        let router = Router::new(
            routed,
            n_autopilot,
            d.route_gcs_max_hz,
            d.route_timeout_s,
            now,
        );
        let component = Component::new(&cfg);
        Self {
            router,
            component,
            links,
            n_autopilot,
            framers,
            client_framers: HashMap::new(),
            closed_framing: FramingStats::default(),
            signing,
            selector,
            limiter,
            texts: TextBudget::new(now),
            identity_clashes: 0,
            own_echoes: 0,
            gcs_peers,
            inbound,
            fleet: Fleet::default(),
            peer_of: None,
            outbox: Outbox::default(),
            record,
            estimates,
            fleet_estimates: None,
            frame_buf: Vec::with_capacity(frame::MAX_FRAME_LEN),
            all_events: EventRing::default(),
            text_id: DAEMON_TEXT_ID0,
            rx_counts: Counts::default(),
            tx_counts: Counts::default(),
            bytes_in: 0,
            send_dropped: 0,
            estimates_out: 0,
            latency: LatencyStages::default(),
            started: now,
            next_status: now + status,
            status_window: (now, 0, 0, 0),
            spin: None,
            spin_buf: Vec::new(),
            cfg,
        }
    }

    /// Run until `shutdown` resolves (or every link's reader is gone).
    pub(super) async fn run(
        mut self,
        shutdown: impl std::future::Future<Output = ()>,
    ) -> SessionSummary {
        tokio::pin!(shutdown);
        let mut tick = tokio::time::interval(TICK);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        let mut timer = match self.spin.is_some().then(SpinTimer::new) {
            Some(Ok(t)) => Some(t),
            Some(Err(e)) => {
                tracing::warn!("no precise timer for --busy-poll ({e}): not busy polling");
                self.spin = None;
                None
            }
            None => None,
        };
        let mut spin_since: Option<Instant> = None;
        loop {
            // Busy polling (`spin`): inside the window around the next due input the loop does
            // not sleep; each turn yields to the runtime, which then polls its sockets without
            // blocking (`epoll_wait` with a zero timeout) and runs the readers, so the input is
            // taken as soon as it is queued. Before the window, a precise timer wakes the loop.
            let now = Instant::now();
            let window = self.spin.as_ref().and_then(SpinPlan::window);
            let spinning = window.is_some_and(|(from, to)| now >= from && now < to);
            let wait_for_window = match (window, timer.as_mut()) {
                (Some((from, _)), Some(t)) if now < from => {
                    t.arm(from);
                    true
                }
                _ => false,
            };
            if let Some(plan) = self.spin.as_mut() {
                match (spinning, spin_since) {
                    (true, None) => {
                        spin_since = Some(now);
                        plan.stats.windows += 1;
                        // Warm the caches for the cycle about to come (rehearse.rs).
                        let period = plan.period();
                        let primary = self.fleet.primary();
                        if let (Some(p), Some(v)) =
                            (period, primary.and_then(|s| self.fleet.get_mut(s)))
                        {
                            if v.rehearse(u64::try_from(p.as_micros()).unwrap_or(u64::MAX)) {
                                plan.stats.rehearsed += 1;
                            }
                        }
                    }
                    (false, Some(since)) => {
                        plan.stats.spin_s += now.duration_since(since).as_secs_f64();
                        spin_since = None;
                    }
                    _ => {}
                }
            }
            if spinning {
                // Take the due input the moment it is queued: from the channel first (the
                // readers' datagrams come before any read now), then from the sockets.
                if let Some(c) = self.take_queued_now() {
                    if let (Some(arrived), Some(plan)) = (self.on_bytes(c), self.spin.as_mut()) {
                        plan.observe(arrived, true);
                    }
                    continue;
                }
            }
            tokio::select! {
                biased;
                () = &mut shutdown => break,
                chunk = self.inbound.recv() => match chunk {
                    Some(c) => {
                        if let (Some(arrived), Some(plan)) = (self.on_bytes(c), self.spin.as_mut()) {
                            plan.observe(arrived, spinning);
                        }
                    }
                    None => break,
                },
                _ = tick.tick() => self.on_tick(Instant::now()),
                () = tokio::task::yield_now(), if spinning => {}
                () = fired(&mut timer), if wait_for_window => {}
            }
        }
        tracing::info!("stopping");
        self.finish()
    }

    /// Busy polling: what the readers have queued, else a datagram already on an autopilot
    /// link's UDP socket, read without the runtime ([`DIRECT_LOOKS`] looks).
    fn take_queued_now(&mut self) -> Option<Inbound> {
        if let Ok(c) = self.inbound.try_recv() {
            return Some(c);
        }
        if self.spin_buf.is_empty() {
            self.spin_buf = vec![0; super::connection::MAX_DATAGRAM];
        }
        for _ in 0..DIRECT_LOOKS {
            for i in 0..self.n_autopilot {
                if let Some(c) = self.links[i].try_recv_now(i, &mut self.spin_buf) {
                    return Some(c);
                }
            }
        }
        None
    }

    /// Handle one received chunk; returns its arrival when it produced output.
    fn on_bytes(&mut self, chunk: Inbound) -> Option<Instant> {
        let taken = Instant::now();
        if chunk.link >= self.framers.len() {
            return None;
        }
        let client = match chunk.source {
            Source::Client(id) => Some(id),
            _ => None,
        };
        if chunk.closed {
            if let Some(f) = client.and_then(|id| self.client_framers.remove(&(chunk.link, id))) {
                add_framing(&mut self.closed_framing, f.stats());
            }
            return None;
        }
        self.bytes_in += chunk.data.len() as u64;
        let datagram = self.links[chunk.link].endpoint.is_datagram();
        let framer = match client {
            Some(id) => self.client_framers.entry((chunk.link, id)).or_default(),
            None => &mut self.framers[chunk.link],
        };
        // Frames are cut out first (borrowing the framer), then handled one by one.
        let mut frames: Vec<(Vec<u8>, MavHeader, MavMessage)> = Vec::new();
        framer.push(&chunk.data, datagram, &mut |raw, msg| {
            frames.push((raw.bytes.to_vec(), raw.header, msg));
        });
        let sent_before = self.tx_counts.frames;
        for (raw, header, msg) in frames {
            self.on_frame(chunk.link, chunk.source, chunk.rx_us, &raw, &header, &msg);
        }
        let worked = Instant::now();
        self.flush_links();
        if self.tx_counts.frames > sent_before {
            self.latency.add(&StageTimes {
                arrived: chunk.arrived,
                read: chunk.rx_at,
                taken,
                worked,
                sent: Instant::now(),
            });
            return Some(chunk.arrived);
        }
        None
    }

    fn on_frame(
        &mut self,
        link: usize,
        source: Source,
        rx_us: u64,
        raw: &[u8],
        header: &MavHeader,
        msg: &MavMessage,
    ) {
        let id = msg.message_id();
        if let Some(sg) = self.signing[link].as_mut() {
            if let Err(why) = sg.verifier.check(raw) {
                tracing::warn!(
                    "link {link}: {} frame {} from {}/{} refused ({why:?})",
                    if why == crate::link::signing::Rejected::Unsigned {
                        "unsigned"
                    } else {
                        "badly signed"
                    },
                    msg.message_name(),
                    header.system_id,
                    header.component_id
                );
                return;
            }
        }
        self.rx_counts.add(id);
        if let Some(r) = self.record.as_mut() {
            r.write(rx_us, raw);
        }
        let now = Instant::now();
        // Our own identity: our echo is dropped; anyone else using it is reported.
        let one_of_ours = !self.selector.any_locked()
            || u8::try_from(header.system_id)
                .is_ok_and(|s| self.selector.locked_system(s).is_some());
        if header.component_id == self.cfg.output.component_id && one_of_ours {
            if is_own_message(id) {
                self.own_echoes += 1;
                return;
            }
            self.identity_clashes += 1;
            tracing::warn!(
                "another sender uses our identity {}/{} ({}; {} frames so far)",
                header.system_id,
                header.component_id,
                msg.message_name(),
                self.identity_clashes
            );
        }
        if !self
            .limiter
            .admit(header.system_id, header.component_id, id, now)
        {
            return;
        }
        if link >= self.n_autopilot
            && self.links[link].endpoint.is_datagram()
            && self.gcs_peers[link] != Some(source)
        {
            // A ground-station udpin link answers whoever last sent it a valid frame.
            if self.gcs_peers[link].is_none() {
                tracing::info!("{}: peer is {source:?}", self.links[link].endpoint);
            }
            self.gcs_peers[link] = Some(source);
            self.links[link].tx.set_peer(source);
        }
        self.serve_and_route(link, source, raw, msg, header, now);
        match self
            .selector
            .observe((link, source), rx_us, header, msg, now)
        {
            Verdict::Hold => {}
            Verdict::Forward(system) => {
                if self.fleet.get(system).is_none() {
                    // A pinned system (`[decode] system_id`), heard for the first time.
                    self.fleet.admit(&self.cfg, system, now);
                }
                self.feed(system, link, rx_us, header, msg);
            }
            Verdict::Lock {
                locked,
                frames,
                previous,
            } => self.on_lock(locked, frames, previous),
        }
    }

    /// The primary vehicle's source is named as the reply peer of its link (for anything sent
    /// on that link without a source); every vehicle's own frames go to its own source.
    fn peer_changed(&mut self) {
        let primary = self.fleet.primary();
        let origin = primary
            .and_then(|s| self.selector.locked_system(s))
            .and_then(|l| l.origin);
        if primary.map(|p| (p, origin)) == self.peer_of {
            return;
        }
        self.peer_of = primary.map(|p| (p, origin));
        if let Some((link, source)) = origin {
            if link < self.n_autopilot {
                self.links[link].tx.set_peer(source);
                tracing::info!("autopilot link {link}: replies go to {source:?}");
            }
        }
    }

    /// A new autopilot is locked: a fresh vehicle, fed its held frames.
    fn on_lock(&mut self, l: Locked, frames: Vec<Held>, previous: Option<Locked>) {
        let now = Instant::now();
        if let Some(p) = previous {
            self.fleet.remove(p.system);
        }
        self.fleet.admit(&self.cfg, l.system, now);
        let who = format!("{}/{}", l.system, l.component.unwrap_or(0));
        let text = match previous {
            None => format!("autopilot {who} locked"),
            Some(p) => format!(
                "autopilot switched from {}/{} (lost) to {who}",
                p.system,
                p.component.unwrap_or(0)
            ),
        };
        self.announce(
            l.system,
            DaemonEvent::new(
                if previous.is_some() {
                    Severity::Warning
                } else {
                    Severity::Notice
                },
                text,
            ),
            "",
        );
        for h in frames {
            self.feed(l.system, h.link, h.rx_us, &h.header, &h.msg);
        }
    }

    /// One frame of an admitted vehicle through its pipeline, and the reactions.
    fn feed(&mut self, system: u8, link: usize, rx_us: u64, header: &MavHeader, msg: &MavMessage) {
        let from_autopilot = link < self.n_autopilot;
        let mut out = std::mem::take(&mut self.outbox);
        if let Some(v) = self.fleet.get_mut(system) {
            v.feed(&self.cfg, from_autopilot, rx_us, header, msg, &mut out);
            if self.spin.is_some() {
                v.note_for_rehearsal(rx_us, header, msg);
            }
        }
        self.deliver(system, &mut out);
        self.outbox = out;
        self.peer_changed();
    }

    /// What is addressed to our component of an admitted vehicle is answered (`commands`) from
    /// that vehicle's system id; the rest is routed (`route`) as received, signature and all.
    /// Frames from our own identity never are.
    fn serve_and_route(
        &mut self,
        link: usize,
        source: Source,
        raw: &[u8],
        msg: &MavMessage,
        header: &MavHeader,
        now: Instant,
    ) {
        if self.fleet.len() == 0 {
            return;
        }
        let our_comp = self.cfg.output.component_id;
        let from = (header.system_id.min(255) as u8, header.component_id);
        let target = msg
            .target_system_id()
            .map(|s| (s, msg.target_component_id().unwrap_or(0)));
        // Our component as the target vehicle, or as every vehicle for a broadcast (system 0).
        let as_systems = match target {
            Some((0, _)) => self.fleet.systems(),
            Some((s, _)) if self.fleet.get(s).is_some() => vec![s],
            _ => Vec::new(),
        };
        // The estimate is looked up only for a command (MAV_CMD_REQUEST_MESSAGE may need it).
        let command = matches!(
            msg,
            MavMessage::COMMAND_LONG(_) | MavMessage::COMMAND_INT(_)
        );
        let (mut out, mut actions) = (Vec::new(), Vec::new());
        for system in as_systems {
            let estimate = if command {
                self.fleet.get(system).and_then(Vehicle::estimate)
            } else {
                None
            };
            self.component.handle(
                (system, our_comp),
                from,
                msg,
                &mut self.cfg,
                estimate.as_ref(),
                now,
                &mut out,
                &mut actions,
            );
            for m in out.drain(..) {
                self.send(system, &m, Dest::Outputs);
            }
            for a in actions.drain(..) {
                self.on_component_action(system, a);
            }
        }
        // What is addressed to one of our components exactly is ours, answered or not (e.g. the
        // ACKs of our stream requests); a broadcast we answered (component 0) is routed on too.
        let to_us = target.is_some_and(|(s, c)| c == our_comp && self.fleet.get(s).is_some());
        if to_us || from.1 == our_comp || !self.router.active() {
            return;
        }
        let addressing = Addressing {
            system: from.0,
            component: from.1,
            target,
        };
        let from_autopilot =
            link < self.n_autopilot && self.vehicle_sources(link, None).contains(&source);
        let mut dests = Vec::new();
        self.router
            .route(link, from_autopilot, addressing, now, &mut dests);
        // A signing link takes only frames already signed (MAVLink 2, incompat flag 0x01): we
        // never sign on behalf of another sender.
        let signed =
            raw.first() == Some(&frame::MAGIC_V2) && raw.get(2).is_some_and(|f| f & 1 == 1);
        // Queued like our own frames: they leave in the same datagram per link and destination
        // (a batch the socket then drops is counted in `send_dropped`).
        for m in dests {
            let mut ok = signed || self.signing[m].is_none();
            if ok && m < self.n_autopilot {
                // Behind an autopilot link: the target vehicle's source, or every admitted
                // vehicle's there.
                let to = self.vehicle_sources(m, target.map(|t| t.0));
                ok = !to.is_empty();
                for s in to {
                    self.send_dropped += self.links[m].queue(raw, Some(s));
                }
            } else if ok {
                self.send_dropped += self.links[m].queue(raw, None);
            }
            self.router.sent(m, ok);
        }
    }

    /// The sources of the admitted vehicles heard on autopilot link `link` (only `system`'s when
    /// it is one of them), each once.
    fn vehicle_sources(&self, link: usize, system: Option<u8>) -> Vec<Source> {
        let origins: Vec<(u8, Source)> = self
            .fleet
            .systems()
            .into_iter()
            .filter_map(|s| {
                let (l, src) = self.selector.locked_system(s)?.origin?;
                (l == link).then_some((s, src))
            })
            .collect();
        let only = system.filter(|&t| origins.iter().any(|&(s, _)| s == t));
        let mut sources = Vec::new();
        for (s, src) in origins {
            if only.is_none_or(|t| t == s) && !sources.contains(&src) {
                sources.push(src);
            }
        }
        sources
    }

    fn on_component_action(&mut self, system: u8, a: Action) {
        match a {
            Action::ResetEstimator { system, from } => {
                // The vehicle's own restart path, without its non-finite count.
                if let Some(v) = self.fleet.get_mut(system) {
                    v.fresh_estimator(&self.cfg);
                }
                self.announce(
                    system,
                    DaemonEvent::new(
                        Severity::Notice,
                        format!("estimator reset by command from {}/{}", from.0, from.1),
                    ),
                    "",
                );
            }
            Action::Applied { key, value } => {
                if key == "daemon.route_gcs_max_hz" {
                    self.router.set_max_gcs_hz(value);
                }
                tracing::info!("parameter {key} set to {value}");
            }
            Action::Refused { text } => {
                self.announce(system, DaemonEvent::new(Severity::Notice, text), "")
            }
        }
    }

    /// Publish, send and announce what a vehicle asked for, as that vehicle.
    fn deliver(&mut self, system: u8, out: &mut Outbox) {
        let primary = self.fleet.primary() == Some(system);
        for est in out.estimates.drain(..) {
            self.estimates_out += 1;
            if let Some(tx) = &self.fleet_estimates {
                // No receiver left is not an error of ours.
                let _ = tx.send((system, est.clone()));
            }
            if primary {
                self.estimates.send_replace(Some(est));
            }
        }
        let msgs = std::mem::take(&mut out.msgs);
        for (m, dest) in &msgs {
            self.send(system, m, *dest);
        }
        out.msgs = msgs;
        out.msgs.clear();
        let events = std::mem::take(&mut out.events);
        for (ev, prefix) in events {
            self.announce(system, ev, prefix);
        }
    }

    fn on_tick(&mut self, now: Instant) {
        for system in self.fleet.systems() {
            let mut out = std::mem::take(&mut self.outbox);
            if let Some(v) = self.fleet.get_mut(system) {
                v.on_tick(&self.cfg, now, &mut out);
            }
            self.deliver(system, &mut out);
            self.outbox = out;
        }
        let mut params = Vec::new();
        self.component.poll(&mut params);
        for (system, m) in &params {
            self.send(*system, m, Dest::Outputs);
        }
        let d = &self.cfg.daemon;
        let drop_after = Duration::from_secs_f64(
            d.vehicle_drop_s
                .max(d.autopilot_timeout_s)
                .clamp(0.1, 86_400.0 * 365.0),
        );
        for l in self.selector.drop_lost(now, drop_after) {
            self.announce(
                l.system,
                DaemonEvent::new(
                    Severity::Warning,
                    format!(
                        "vehicle {} dropped: lost for {:.0} s",
                        l.system,
                        drop_after.as_secs_f64()
                    ),
                ),
                "",
            );
            self.fleet.remove(l.system);
            self.peer_changed();
        }
        if let Some(r) = self.record.as_mut() {
            r.maybe_flush(now);
        }
        if now >= self.next_status {
            self.next_status = now + period(1.0 / self.cfg.daemon.status_interval_s.max(0.0));
            self.status_line(now);
        }
        self.flush_links();
    }

    fn status_line(&mut self, now: Instant) {
        let (t0, rx0, tx0, est0) = self.status_window;
        let dt = now.duration_since(t0).as_secs_f64().max(1e-3);
        let rates = format!(
            "in {:.0} frames/s, out {:.0} frames/s, {:.0} estimates/s",
            (self.rx_counts.frames - rx0) as f64 / dt,
            (self.tx_counts.frames - tx0) as f64 / dt,
            (self.estimates_out - est0) as f64 / dt
        );
        let routed = if self.router.active() {
            let c = self.router.counters();
            let sum = |f: fn(&super::route::RouteCounters) -> u64| c.iter().map(f).sum::<u64>();
            format!(
                "; routed {} in, {} out, {} dropped",
                sum(|c| c.forwarded_in),
                sum(|c| c.forwarded_out),
                sum(|c| c.dropped + c.send_failed)
            )
        } else {
            String::new()
        };
        let rates = format!("{rates}{routed}");
        match self.fleet.len() {
            0 => tracing::info!("{rates}; no autopilot yet; aligning"),
            1 => {
                for v in self.fleet.iter() {
                    tracing::info!("{rates}; {}; {}", v.link_state(), v.state());
                }
            }
            n => {
                let lost = self.fleet.iter().filter(|v| v.is_lost()).count();
                tracing::info!("{rates}; {n} vehicles ({lost} lost)");
                for v in self.fleet.iter() {
                    tracing::info!(
                        "  vehicle {}: {}; {}; {} frames in",
                        v.system,
                        v.link_state(),
                        v.state(),
                        v.frames_in
                    );
                }
            }
        }
        self.status_window = (
            now,
            self.rx_counts.frames,
            self.tx_counts.frames,
            self.estimates_out,
        );
    }

    /// Log an event, keep it (bounded) and send it as STATUSTEXT from `system` within the text
    /// budget (one budget for the whole session: the ground stations' reader is one person).
    fn announce(&mut self, system: u8, ev: DaemonEvent, prefix: &str) {
        match ev.severity {
            Severity::Critical | Severity::Error => {
                tracing::error!(vehicle = system, "{prefix}{}", ev.text)
            }
            Severity::Warning => tracing::warn!(vehicle = system, "{prefix}{}", ev.text),
            Severity::Notice | Severity::Info => {
                tracing::info!(vehicle = system, "{prefix}{}", ev.text)
            }
        }
        if let Some(text) = self
            .texts
            .admit(&format!("mavins: {}", ev.text), Instant::now())
        {
            self.text_id = self.text_id.wrapping_add(1).max(DAEMON_TEXT_ID0);
            let sev: MavSeverity = mav_severity(ev.severity);
            for chunk in encode::statustext(sev, &text, self.text_id) {
                self.send(system, &MavMessage::STATUSTEXT(chunk), Dest::Outputs);
            }
        }
        self.all_events.push(ev);
    }

    /// Frame `msg` from (`system`, our component), record it, send it where it goes: the ground
    /// stations, and on the autopilot links to that vehicle's own source only.
    fn send(&mut self, system: u8, msg: &MavMessage, dest: Dest) {
        let Some(v) = self.fleet.get_mut(system) else {
            return;
        };
        let header = MavHeader {
            system_id: system.into(),
            component_id: self.cfg.output.component_id,
            sequence: v.next_sequence(),
        };
        frame::encode_v2(&header, msg, &mut self.frame_buf);
        self.tx_counts.add(msg.message_id());
        if let Some(r) = self.record.as_mut() {
            r.write(unix_us(), &self.frame_buf);
        }
        let to_autopilot = match dest {
            Dest::Outputs => self.cfg.daemon.send_to_autopilot,
            Dest::Autopilot | Dest::All => true,
        };
        let origin = self.selector.locked_system(system).and_then(|l| l.origin);
        let extra = MavMessage::extra_crc(msg.message_id());
        for i in 0..self.links.len() {
            let to = if i < self.n_autopilot {
                match origin {
                    Some((link, source)) if to_autopilot && link == i => Some(source),
                    _ => continue,
                }
            } else if dest == Dest::Autopilot {
                continue;
            } else {
                None
            };
            self.send_dropped += match self.signing[i].as_mut() {
                Some(sg) => {
                    let mut signed = self.frame_buf.clone();
                    sg.signer.sign(&mut signed, extra);
                    self.links[i].queue(&signed, to)
                }
                None => self.links[i].queue(&self.frame_buf, to),
            };
        }
    }

    /// Send what [`Session::send`] queued: one datagram (stream write) per link.
    fn flush_links(&mut self) {
        for l in &mut self.links {
            self.send_dropped += l.flush();
        }
    }

    fn finish(mut self) -> SessionSummary {
        self.flush_links();
        if let Some(r) = self.record.as_mut() {
            r.flush();
        }
        let mut framing = self.closed_framing.clone();
        for f in self.framers.iter().chain(self.client_framers.values()) {
            add_framing(&mut framing, f.stats());
        }
        let (primary, vehicles) = self.fleet.summaries();
        let mut summary = SessionSummary {
            duration_s: self.started.elapsed().as_secs_f64(),
            vehicles_dropped: self.fleet.dropped,
            frames_in: self.rx_counts.frames,
            bytes_in: self.bytes_in,
            frames_out: self.tx_counts.frames,
            messages_in: self.rx_counts.named(),
            messages_out: self.tx_counts.named(),
            framing,
            send_dropped: self.send_dropped,
            latency: self.latency.total.figures(),
            latency_stages: self.latency.figures(),
            busy_poll: self.spin.as_ref().map(|p| p.stats),
            events_dropped: self.all_events.dropped,
            events: self.all_events.into_vec(),
            statustext_suppressed: self.texts.suppressed,
            shed: self.limiter.shed,
            shed_by_id: self
                .limiter
                .shed_by_id
                .iter()
                .map(|(&id, &n)| (id, n))
                .collect(),
            own_echoes: self.own_echoes,
            identity_clashes: self.identity_clashes,
            select: self.selector.stats().clone(),
            signing: self
                .signing
                .iter()
                .map(|s| s.as_ref().map(|s| s.verifier.stats().clone()))
                .collect(),
            routes: self
                .router
                .active()
                .then(|| self.router.counters().to_vec()),
            component: self.component.counters.clone(),
            autopilot_links: self.n_autopilot,
            record: self.record.as_ref().map(|r| {
                (
                    r.path().to_path_buf(),
                    r.frames(),
                    r.error().map(str::to_string),
                )
            }),
            ..SessionSummary::default()
        };
        summary.set_vehicles(primary.as_ref(), vehicles);
        summary
    }
}

/// Resolves when the spin timer fires (never without one).
async fn fired(timer: &mut Option<SpinTimer>) {
    match timer {
        Some(t) => t.fired().await,
        None => std::future::pending().await,
    }
}

fn add_framing(total: &mut FramingStats, s: &FramingStats) {
    total.frames += s.frames;
    total.bad_bytes += s.bad_bytes;
    total.crc_errors += s.crc_errors;
    total.unknown_ids += s.unknown_ids;
    total.undecodable += s.undecodable;
}
