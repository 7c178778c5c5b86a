//! The live loop: bytes in → frames → [`Pipeline`] → [`OutputStream`] → every ground station;
//! plus the daemon's own wall-clock duties (HEARTBEAT, stream requests, autopilot liveness,
//! status line, recording). Replay drives the same `Pipeline` and `OutputStream` the same way
//! (`crate::replay`), so a recording of a session replays to the same estimate messages.

use std::collections::HashMap;
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::{MavMessage, MavSeverity};
use mavlink::{MavHeader, Message};
use tokio::sync::{mpsc, watch};

use super::connection::{Inbound, Link, SendOutcome};
use super::framing::{Framer, FramingStats};
use super::latency::LatencyHistogram;
use super::record::Recorder;
use super::streams::StreamRequester;
use super::summary::{MessageCounts, SessionSummary};
use super::DaemonEvent;
use crate::config::Config;
use crate::estimate::{Estimate, Health};
use crate::filter::Severity;
use crate::link::{encode, frame};
use crate::output::{mav_severity, OutputStream};
use crate::pipeline::{Emitted, Pipeline};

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
    all_events: Vec<DaemonEvent>,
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
        inbound: mpsc::Receiver<Inbound>,
        record: Option<Recorder>,
        estimates: watch::Sender<Option<Estimate>>,
    ) -> Self {
        let now = Instant::now();
        let pipeline = Pipeline::new(&cfg, OutputStream::pipeline_rate_hz(&cfg.output));
        let outputs = OutputStream::new(&cfg.output).without_heartbeat();
        let streams = StreamRequester::new(&cfg.daemon, now);
        let framers = links.iter().map(|_| Framer::default()).collect();
        let status = period(1.0 / cfg.daemon.status_interval_s.max(0.0));
        Self {
            links,
            framers,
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
            all_events: Vec::new(),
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
        let Some(framer) = self.framers.get_mut(chunk.link) else {
            return;
        };
        self.bytes_in += chunk.data.len() as u64;
        let datagram = self.links[chunk.link].endpoint.is_datagram();
        // Frames are cut out first (borrowing the framer), then handled one by one.
        let mut frames: Vec<(Vec<u8>, MavHeader, MavMessage)> = Vec::new();
        framer.push(&chunk.data, datagram, &mut |raw, msg| {
            frames.push((raw.bytes.to_vec(), raw.header, msg));
        });
        let sent_before = self.tx_counts.frames;
        for (raw, header, msg) in frames {
            self.on_frame(chunk.link, chunk.rx_us, &raw, &header, &msg);
        }
        if self.tx_counts.frames > sent_before {
            self.latency.add(chunk.rx_at.elapsed());
        }
    }

    fn on_frame(
        &mut self,
        link: usize,
        rx_us: u64,
        raw: &[u8],
        header: &MavHeader,
        msg: &MavMessage,
    ) {
        let id = msg.message_id();
        self.rx_counts.add(id);
        if let Some(r) = self.record.as_mut() {
            r.write(rx_us, raw);
        }
        let known_before = self
            .pipeline
            .decoder()
            .autopilot()
            .and_then(|a| a.kind)
            .is_some();
        // Every received frame goes through the pipeline, in order, as replay of the recording does.
        self.msgs.clear();
        let (outputs, msgs, estimates, count, events) = (
            &mut self.outputs,
            &mut self.msgs,
            &self.estimates,
            &mut self.estimates_out,
            &mut self.all_events,
        );
        self.pipeline.push(rx_us, header, msg, &mut |em| match em {
            Emitted::Sample(_) => {}
            Emitted::Event(ev) => {
                tracing::info!("estimator: {}", ev.text);
                events.push(DaemonEvent::new(ev.severity, ev.text.clone()));
                outputs.on_event(ev, msgs);
            }
            Emitted::Estimate(est) => {
                *count += 1;
                estimates.send_replace(Some(est.clone()));
                outputs.on_estimate(est, msgs);
            }
        });
        let out = std::mem::take(&mut self.msgs);
        for m in &out {
            self.send(m, Dest::Outputs);
        }
        self.msgs = out;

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
            self.live.reboots_seen = reboots;
            self.daemon_events(vec![DaemonEvent::new(
                Severity::Warning,
                "autopilot reboot detected".into(),
            )]);
            self.streams.start(
                self.pipeline.decoder().primary_imu(),
                Instant::now(),
                "after a reboot",
            );
        }
    }

    fn on_autopilot_heartbeat(&mut self, known_before: bool) {
        let now = Instant::now();
        self.live.last_heartbeat = Some(now);
        let imu = self.pipeline.decoder().primary_imu();
        if !known_before {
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
            match ev.severity {
                Severity::Critical | Severity::Error => tracing::error!("{}", ev.text),
                Severity::Warning => tracing::warn!("{}", ev.text),
                Severity::Notice | Severity::Info => tracing::info!("{}", ev.text),
            }
            self.text_id = self.text_id.wrapping_add(1).max(DAEMON_TEXT_ID0);
            let text = format!("mavins: {}", ev.text);
            let sev: MavSeverity = mav_severity(ev.severity);
            for chunk in encode::statustext(sev, &text, self.text_id) {
                self.send(&MavMessage::STATUSTEXT(chunk), Dest::Outputs);
            }
            self.all_events.push(ev);
        }
    }

    /// Frame `msg` from (autopilot system, our component), record it, send it where it goes.
    fn send(&mut self, msg: &MavMessage, dest: Dest) {
        let system_id = self
            .pipeline
            .decoder()
            .autopilot()
            .map_or(0, |a| a.system_id);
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
        for (i, link) in self.links.iter().enumerate() {
            let wanted = if i == 0 {
                to_autopilot
            } else {
                dest != Dest::Autopilot
            };
            if wanted && link.tx.send(&self.frame_buf) == SendOutcome::Dropped {
                self.send_dropped += 1;
            }
        }
    }

    fn finish(mut self) -> SessionSummary {
        if let Some(r) = self.record.as_mut() {
            r.flush();
        }
        let mut framing = FramingStats::default();
        for f in &self.framers {
            let s = f.stats();
            framing.frames += s.frames;
            framing.bad_bytes += s.bad_bytes;
            framing.crc_errors += s.crc_errors;
            framing.unknown_ids += s.unknown_ids;
            framing.undecodable += s.undecodable;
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
            events: self.all_events,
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
