//! The live loop: bytes in → frames → [`Pipeline`] → [`OutputStream`] → every ground station;
//! plus the daemon's own wall-clock duties (HEARTBEAT, stream requests, autopilot liveness,
//! status line, recording). Replay drives the same `Pipeline` and `OutputStream` the same way
//! (`crate::replay`), so a recording of a session replays to the same estimate messages.

use std::collections::HashMap;
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::{MavMessage, MavSeverity};
use mavlink::{MavHeader, Message};
use tokio::sync::{mpsc, watch};

use super::connection::{Inbound, Link, Source};
use super::framing::{Framer, FramingStats};
use super::latency::LatencyHistogram;
use super::limits::{DecodeLimiter, EventRing, TextBudget};
use super::record::Recorder;
use super::select::{Held, Selector, Verdict};
use super::streams::StreamRequester;
use super::summary::{MessageCounts, SessionSummary};
use super::DaemonEvent;
use crate::config::Config;
use crate::estimate::{Estimate, Health};
use crate::filter::Severity;
use crate::link::signing::{Signer, Verifier};
use crate::link::{encode, frame};
use crate::output::{is_own_message, mav_severity, OutputStream};
use crate::pipeline::{Emitted, Pipeline};

/// Signing of one link: outgoing frames signed, incoming ones verified.
pub(super) struct LinkSigning {
    pub signer: Signer,
    pub verifier: Verifier,
}

/// Housekeeping tick (heartbeat, requests, liveness, flush, status): 20 Hz.
const TICK: Duration = Duration::from_millis(50);
/// Our STATUSTEXT ids for multi-chunk daemon texts start here, apart from the OutputStream's.
const DAEMON_TEXT_ID0: u16 = 0x8000;

/// Where a message goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Dest {
    /// The estimate stream and daemon texts: ground stations (and the autopilot if configured).
    Outputs,
    /// Commands for the autopilot.
    Autopilot,
    /// HEARTBEAT: every link.
    All,
}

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

/// Autopilot liveness on the wall clock.
struct Liveness {
    last_heartbeat: Option<Instant>,
    lost_since: Option<Instant>,
    losses: u64,
    reboots_seen: u64,
}

pub(super) struct Session {
    cfg: Config,
    /// Link 0 is the autopilot, then the ground stations in order.
    links: Vec<Link>,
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
    /// A stream restart after a reboot waits until this instant (rate limit).
    next_restream: Instant,
    restream_pending: bool,
    /// Estimator restarts after a non-finite estimate, and the estimates withheld before them.
    non_finite_restarts: u64,
    withheld_before: u64,
    /// GCS udpin links: the peer last named (to log a change once).
    gcs_peers: Vec<Option<Source>>,
    inbound: mpsc::Receiver<Inbound>,
    pipeline: Pipeline,
    outputs: OutputStream,
    streams: StreamRequester,
    record: Option<Recorder>,
    estimates: watch::Sender<Option<Estimate>>,
    live: Liveness,
    sequence: u8,
    frame_buf: Vec<u8>,
    msgs: Vec<MavMessage>,
    all_events: EventRing,
    text_id: u16,
    rx_counts: Counts,
    tx_counts: Counts,
    bytes_in: u64,
    send_dropped: u64,
    estimates_out: u64,
    latency: LatencyHistogram,
    started: Instant,
    next_heartbeat: Instant,
    next_status: Instant,
    status_window: (Instant, u64, u64, u64),
}

fn unix_us() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64)
}

fn period(hz: f64) -> Duration {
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
        );
        let limiter = DecodeLimiter::new(d.max_decode_hz, now);
        let gcs_peers = vec![None; links.len()];
        let pipeline = Pipeline::new(&cfg, OutputStream::pipeline_rate_hz(&cfg.output));
        let outputs = OutputStream::new(&cfg.output).without_heartbeat();
        let streams = StreamRequester::new(&cfg.daemon, now);
        let framers = links.iter().map(|_| Framer::default()).collect();
        let status = period(1.0 / cfg.daemon.status_interval_s.max(0.0));
        Self {
            links,
            framers,
            client_framers: HashMap::new(),
            closed_framing: FramingStats::default(),
            signing,
            selector,
            limiter,
            texts: TextBudget::new(now),
            identity_clashes: 0,
            own_echoes: 0,
            next_restream: now,
            restream_pending: false,
            gcs_peers,
            non_finite_restarts: 0,
            withheld_before: 0,
            inbound,
            pipeline,
            outputs,
            streams,
            record,
            estimates,
            live: Liveness {
                last_heartbeat: None,
                lost_since: None,
                losses: 0,
                reboots_seen: 0,
            },
            sequence: 0,
            frame_buf: Vec::with_capacity(frame::MAX_FRAME_LEN),
            msgs: Vec::with_capacity(16),
            all_events: EventRing::default(),
            text_id: DAEMON_TEXT_ID0,
            rx_counts: Counts::default(),
            tx_counts: Counts::default(),
            bytes_in: 0,
            send_dropped: 0,
            estimates_out: 0,
            latency: LatencyHistogram::default(),
            started: now,
            next_heartbeat: now,
            next_status: now + status,
            status_window: (now, 0, 0, 0),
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
        loop {
            tokio::select! {
                biased;
                () = &mut shutdown => break,
                chunk = self.inbound.recv() => match chunk {
                    Some(c) => self.on_bytes(c),
                    None => break,
                },
                _ = tick.tick() => self.on_tick(Instant::now()),
            }
        }
        tracing::info!("stopping");
        self.finish()
    }

    fn on_bytes(&mut self, chunk: Inbound) {
        if chunk.link >= self.framers.len() {
            return;
        }
        let client = match chunk.source {
            Source::Client(id) => Some(id),
            _ => None,
        };
        if chunk.closed {
            if let Some(f) = client.and_then(|id| self.client_framers.remove(&(chunk.link, id))) {
                add_framing(&mut self.closed_framing, f.stats());
            }
            return;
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
        self.flush_links();
        if self.tx_counts.frames > sent_before {
            self.latency.add(chunk.rx_at.elapsed());
        }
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
        let our_system = self.selector.locked().map(|l| u32::from(l.system));
        if header.component_id == self.cfg.output.component_id
            && our_system.is_none_or(|s| s == header.system_id)
        {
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
        if link > 0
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
        let before = self.selector.locked();
        match self
            .selector
            .observe((link, source), rx_us, header, msg, now)
        {
            Verdict::Hold => {}
            Verdict::Forward => {
                let after = self.selector.locked();
                if after.map(|l| l.origin) != before.map(|l| l.origin) {
                    self.peer_changed();
                }
                self.feed(link, rx_us, header, msg);
            }
            Verdict::Lock { frames, previous } => self.on_lock(frames, previous),
        }
    }

    /// The locked autopilot's source is named as the reply peer of its link.
    fn peer_changed(&mut self) {
        if let Some((link, source)) = self.selector.locked().and_then(|l| l.origin) {
            if link == 0 {
                self.links[0].tx.set_peer(source);
                tracing::info!("autopilot link: replies go to {source:?}");
            }
        }
    }

    /// A new autopilot is locked: a fresh pipeline, fed its held frames.
    fn on_lock(&mut self, frames: Vec<Held>, previous: Option<super::select::Locked>) {
        let Some(l) = self.selector.locked() else {
            return;
        };
        let now = Instant::now();
        self.pipeline = Pipeline::new(&self.cfg, OutputStream::pipeline_rate_hz(&self.cfg.output));
        self.outputs = OutputStream::new(&self.cfg.output).without_heartbeat();
        self.streams = StreamRequester::new(&self.cfg.daemon, now);
        self.live.last_heartbeat = None;
        self.live.lost_since = None;
        self.live.reboots_seen = 0;
        self.peer_changed();
        let who = format!("{}/{}", l.system, l.component.unwrap_or(0));
        let text = match previous {
            None => format!("autopilot {who} locked"),
            Some(p) => format!(
                "autopilot switched from {}/{} (lost) to {who}",
                p.system,
                p.component.unwrap_or(0)
            ),
        };
        self.daemon_events(vec![DaemonEvent::new(
            if previous.is_some() {
                Severity::Warning
            } else {
                Severity::Notice
            },
            text,
        )]);
        for h in frames {
            self.feed(h.link, h.rx_us, &h.header, &h.msg);
        }
    }

    /// One frame of the locked system through the pipeline, and the daemon's reactions.
    fn feed(&mut self, link: usize, rx_us: u64, header: &MavHeader, msg: &MavMessage) {
        let id = msg.message_id();
        let known_before = self
            .pipeline
            .decoder()
            .autopilot()
            .and_then(|a| a.kind)
            .is_some();
        // Every received frame goes through the pipeline, in order, as replay of the recording does.
        self.msgs.clear();
        let mut events = Vec::new();
        let (outputs, msgs, estimates, count) = (
            &mut self.outputs,
            &mut self.msgs,
            &self.estimates,
            &mut self.estimates_out,
        );
        self.pipeline.push(rx_us, header, msg, &mut |em| match em {
            Emitted::Sample(_) => {}
            Emitted::Event(ev) => events.push(DaemonEvent::new(ev.severity, ev.text.clone())),
            Emitted::Estimate(est) => {
                let before = outputs.non_finite;
                outputs.on_estimate(est, msgs);
                if outputs.non_finite == before {
                    *count += 1;
                    estimates.send_replace(Some(est.clone()));
                }
            }
        });
        let out = std::mem::take(&mut self.msgs);
        for m in &out {
            self.send(m, Dest::Outputs);
        }
        self.msgs = out;
        for ev in events {
            self.announce(ev, "estimator: ");
        }
        if self.outputs.non_finite > 0 {
            self.restart_estimator();
            return;
        }

        let Some(ap) = self.pipeline.decoder().autopilot() else {
            return;
        };
        let from_ap_system = header.system_id == u32::from(ap.system_id);
        if link == 0 && from_ap_system && header.component_id == ap.component_id {
            self.streams
                .on_message(id, self.pipeline.decoder().latest_us());
            match msg {
                MavMessage::HEARTBEAT(_) if ap.kind.is_some() => {
                    self.on_autopilot_heartbeat(known_before)
                }
                MavMessage::COMMAND_ACK(ack) => {
                    let mut ev = Vec::new();
                    self.streams.on_ack(ack, &mut ev);
                    self.daemon_events(ev);
                }
                _ => {}
            }
        }
        let reboots = self.pipeline.decoder().stats().reboots;
        if reboots > self.live.reboots_seen {
            let n = reboots - self.live.reboots_seen;
            self.live.reboots_seen = reboots;
            self.daemon_events(vec![DaemonEvent::new(
                Severity::Warning,
                if n == 1 {
                    format!("autopilot reboot detected ({reboots} in all)")
                } else {
                    format!("{n} autopilot reboots detected ({reboots} in all)")
                },
            )]);
            // Streams asked for again, at most every reboot_restream_s.
            self.restream_pending = true;
            self.maybe_restream(Instant::now());
        }
    }

    /// The estimator produced a non-finite estimate (withheld by the output stream): it cannot
    /// recover by itself, so it is started afresh on the same autopilot (counted, reported).
    fn restart_estimator(&mut self) {
        self.non_finite_restarts += 1;
        self.withheld_before += self.outputs.non_finite;
        let known = self.pipeline.decoder().autopilot();
        self.pipeline = Pipeline::new(&self.cfg, OutputStream::pipeline_rate_hz(&self.cfg.output));
        self.outputs = OutputStream::new(&self.cfg.output).without_heartbeat();
        self.live.reboots_seen = 0;
        if known.is_some() {
            // The fresh decoder learns the autopilot again from its next HEARTBEAT.
            self.live.last_heartbeat = None;
        }
        self.announce(
            DaemonEvent::new(
                Severity::Error,
                format!(
                    "non-finite estimate withheld: estimator restarted ({} restarts)",
                    self.non_finite_restarts
                ),
            ),
            "",
        );
    }

    fn maybe_restream(&mut self, now: Instant) {
        if self.restream_pending && now >= self.next_restream {
            self.restream_pending = false;
            self.next_restream =
                now + Duration::from_secs_f64(self.cfg.daemon.reboot_restream_s.clamp(0.1, 3600.0));
            self.streams
                .start(self.pipeline.decoder().primary_imu(), now, "after a reboot");
        }
    }

    fn on_autopilot_heartbeat(&mut self, known_before: bool) {
        let now = Instant::now();
        self.live.last_heartbeat = Some(now);
        let imu = self.pipeline.decoder().primary_imu();
        if !known_before && self.non_finite_restarts > 0 {
            // Found again after an estimator restart: asked again, rate-limited like a reboot.
            self.restream_pending = true;
            self.maybe_restream(now);
        } else if !known_before {
            self.streams.start(imu, now, "autopilot found");
        } else if let Some(since) = self.live.lost_since.take() {
            let gone =
                now.duration_since(since).as_secs_f64() + self.cfg.daemon.autopilot_timeout_s;
            self.daemon_events(vec![DaemonEvent::new(
                Severity::Notice,
                format!("autopilot back after {gone:.1} s"),
            )]);
            self.streams.start(imu, now, "autopilot back");
        }
    }

    fn on_tick(&mut self, now: Instant) {
        self.maybe_restream(now);
        let ap = self.pipeline.decoder().autopilot();
        if let Some(ap) = ap {
            if now >= self.next_heartbeat {
                self.next_heartbeat = now + period(self.cfg.daemon.heartbeat_hz);
                let health = self
                    .pipeline
                    .estimator()
                    .estimate()
                    .map_or_else(Health::default, |e| e.health);
                self.send(
                    &MavMessage::HEARTBEAT(encode::heartbeat(&health)),
                    Dest::All,
                );
            }
            if self.live.lost_since.is_none() {
                let (mut out, mut ev) = (Vec::new(), Vec::new());
                self.streams
                    .poll(now, (ap.system_id, ap.component_id), &mut out, &mut ev);
                for m in &out {
                    self.send(m, Dest::Autopilot);
                }
                self.daemon_events(ev);
            }
            let timeout = Duration::from_secs_f64(self.cfg.daemon.autopilot_timeout_s.max(0.1));
            let silent = self
                .live
                .last_heartbeat
                .is_some_and(|t| now.duration_since(t) > timeout);
            if silent && self.live.lost_since.is_none() {
                self.live.lost_since = Some(now);
                self.live.losses += 1;
                self.daemon_events(vec![DaemonEvent::new(
                    Severity::Warning,
                    format!(
                        "autopilot lost: no HEARTBEAT for {:.1} s, waiting",
                        self.cfg.daemon.autopilot_timeout_s
                    ),
                )]);
            }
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
        let state = match self.pipeline.estimator().estimate() {
            None => "aligning".to_string(),
            Some(e) => {
                let sd = e.sd();
                let h = &e.health;
                format!(
                    "aligned{}{}{}, σ pos {:.1} m, σ vel {:.2} m/s",
                    if h.has_origin {
                        ", origin"
                    } else {
                        ", no origin"
                    },
                    if h.dead_reckoning {
                        ", DEAD RECKONING"
                    } else {
                        ""
                    },
                    if h.gps_glitch { ", GPS GLITCH" } else { "" },
                    (sd[0] * sd[0] + sd[1] * sd[1]).sqrt(),
                    (sd[3] * sd[3] + sd[4] * sd[4]).sqrt()
                )
            }
        };
        let ap = match (self.pipeline.decoder().autopilot(), self.live.lost_since) {
            (None, _) => "no autopilot yet",
            (Some(_), Some(_)) => "autopilot LOST",
            (Some(_), None) => "autopilot ok",
        };
        tracing::info!(
            "in {:.0} frames/s, out {:.0} frames/s, {:.0} estimates/s; {ap}; {state}",
            (self.rx_counts.frames - rx0) as f64 / dt,
            (self.tx_counts.frames - tx0) as f64 / dt,
            (self.estimates_out - est0) as f64 / dt
        );
        self.status_window = (
            now,
            self.rx_counts.frames,
            self.tx_counts.frames,
            self.estimates_out,
        );
    }

    /// Log daemon events and announce them with STATUSTEXT.
    fn daemon_events(&mut self, events: Vec<DaemonEvent>) {
        for ev in events {
            self.announce(ev, "");
        }
    }

    /// Log an event, keep it (bounded) and send it as STATUSTEXT within the text budget.
    fn announce(&mut self, ev: DaemonEvent, prefix: &str) {
        match ev.severity {
            Severity::Critical | Severity::Error => tracing::error!("{prefix}{}", ev.text),
            Severity::Warning => tracing::warn!("{prefix}{}", ev.text),
            Severity::Notice | Severity::Info => tracing::info!("{prefix}{}", ev.text),
        }
        if let Some(text) = self
            .texts
            .admit(&format!("mavins: {}", ev.text), Instant::now())
        {
            self.text_id = self.text_id.wrapping_add(1).max(DAEMON_TEXT_ID0);
            let sev: MavSeverity = mav_severity(ev.severity);
            for chunk in encode::statustext(sev, &text, self.text_id) {
                self.send(&MavMessage::STATUSTEXT(chunk), Dest::Outputs);
            }
        }
        self.all_events.push(ev);
    }

    /// Frame `msg` from (autopilot system, our component), record it, send it where it goes.
    fn send(&mut self, msg: &MavMessage, dest: Dest) {
        let system_id = self.selector.locked().map_or(0, |a| a.system);
        if system_id == 0 {
            return;
        }
        let header = MavHeader {
            system_id: system_id.into(),
            component_id: self.cfg.output.component_id,
            sequence: self.sequence,
        };
        self.sequence = self.sequence.wrapping_add(1);
        frame::encode_v2(&header, msg, &mut self.frame_buf);
        self.tx_counts.add(msg.message_id());
        if let Some(r) = self.record.as_mut() {
            r.write(unix_us(), &self.frame_buf);
        }
        let to_autopilot = match dest {
            Dest::Outputs => self.cfg.daemon.send_to_autopilot,
            Dest::Autopilot | Dest::All => true,
        };
        let extra = MavMessage::extra_crc(msg.message_id());
        for i in 0..self.links.len() {
            let wanted = if i == 0 {
                to_autopilot
            } else {
                dest != Dest::Autopilot
            };
            if !wanted {
                continue;
            }
            self.send_dropped += match self.signing[i].as_mut() {
                Some(sg) => {
                    let mut signed = self.frame_buf.clone();
                    sg.signer.sign(&mut signed, extra);
                    self.links[i].queue(&signed)
                }
                None => self.links[i].queue(&self.frame_buf),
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
        let est = self.pipeline.estimator();
        SessionSummary {
            duration_s: self.started.elapsed().as_secs_f64(),
            autopilot: self.pipeline.decoder().autopilot(),
            frames_in: self.rx_counts.frames,
            bytes_in: self.bytes_in,
            frames_out: self.tx_counts.frames,
            messages_in: self.rx_counts.named(),
            messages_out: self.tx_counts.named(),
            framing,
            send_dropped: self.send_dropped,
            decode: self.pipeline.decoder().stats().clone(),
            counters: est.counters(),
            aid: est.estimate().map(|e| e.aid),
            estimates: self.estimates_out,
            latency: self.latency.figures(),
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
            non_finite_withheld: self.withheld_before + self.outputs.non_finite,
            non_finite_restarts: self.non_finite_restarts,
            own_echoes: self.own_echoes,
            identity_clashes: self.identity_clashes,
            select: self.selector.stats().clone(),
            signing: self
                .signing
                .iter()
                .map(|s| s.as_ref().map(|s| s.verifier.stats().clone()))
                .collect(),
            autopilot_losses: self.live.losses,
            streams: self.streams.reports(),
            record: self.record.as_ref().map(|r| {
                (
                    r.path().to_path_buf(),
                    r.frames(),
                    r.error().map(str::to_string),
                )
            }),
        }
    }
}

fn add_framing(total: &mut FramingStats, s: &FramingStats) {
    total.frames += s.frames;
    total.bad_bytes += s.bad_bytes;
    total.crc_errors += s.crc_errors;
    total.unknown_ids += s.unknown_ids;
    total.undecodable += s.undecodable;
}
