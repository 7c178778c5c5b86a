//! Asking the autopilot for the streams the estimator needs, and watching what arrives.
//!
//! Requests are COMMAND_LONG MAV_CMD_SET_MESSAGE_INTERVAL (511): param1 = message id, param2 =
//! interval in µs (common.xml). COMMAND_ACK does not say which message it answers, so requests go
//! one at a time: the next is sent when the previous is answered or timed out. A refused request
//! (ArduPilot DENIES intervals shorter than 1/(0.8 × SCHED_LOOP_RATE), e.g. 400 Hz at the default
//! 400 Hz loop) is logged and not repeated: the daemon uses whatever rate the autopilot sends.
//! Received rates are measured on the wall clock over `rate_check_s`; a stream below
//! `rate_short_fraction` of its asked rate is reported and asked again (up to `request_attempts`).
//! Everything starts over after an autopilot reboot or when a lost autopilot comes back.

use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::{
    MavCmd, MavMessage, MavResult, COMMAND_ACK_DATA, COMMAND_LONG_DATA,
};

use super::DaemonEvent;
use crate::config::DaemonConfig;
use crate::filter::Severity;
use crate::link::decode::ImuStream;

/// Where a request stands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RequestState {
    /// To be sent.
    Queued,
    /// Sent, waiting for COMMAND_ACK.
    Pending,
    Accepted,
    /// Answered with something other than ACCEPTED (DENIED, UNSUPPORTED, FAILED, …).
    Refused(MavResult),
    /// No answer after every attempt.
    NoAnswer,
}

/// One stream's request and what came of it (the session summary prints these).
#[derive(Debug, Clone, PartialEq)]
pub struct StreamReport {
    pub name: &'static str,
    pub msg_id: u32,
    pub asked_hz: f64,
    pub state: RequestState,
    /// Requests sent so far.
    pub requests: u32,
    /// Rate received over the last full check window, Hz, on the autopilot's clock (so that a
    /// simulator run at `--speedup N` reads the rate it was asked for, not N×; the wall clock
    /// when the autopilot time did not advance); NaN before the first window.
    pub measured_hz: f64,
}

#[derive(Debug)]
struct Tracked {
    report: StreamReport,
    /// Messages counted in the current window.
    count: u64,
    /// Rate-shortfall attempts used since the last (re)start.
    short_retries: u32,
    /// The result has been logged since it last changed.
    logged: bool,
}

/// The stream-request state machine of one autopilot.
#[derive(Debug)]
pub struct StreamRequester {
    cfg: DaemonConfig,
    streams: Vec<Tracked>,
    /// Index of the request waiting for its ACK, and when it was sent.
    pending: Option<(usize, Instant)>,
    window_start: Instant,
    /// Autopilot time (µs) at the window's start and the latest seen.
    window_ap_start_us: Option<u64>,
    last_ap_us: Option<u64>,
    confirmation: u8,
}

/// MAVLink id and name of an IMU stream.
pub fn imu_message(stream: ImuStream) -> (u32, &'static str) {
    match stream {
        ImuStream::HighresImu => (105, "HIGHRES_IMU"),
        ImuStream::ScaledImu => (26, "SCALED_IMU"),
        ImuStream::ScaledImu2 => (116, "SCALED_IMU2"),
        ImuStream::ScaledImu3 => (129, "SCALED_IMU3"),
        ImuStream::RawImu | ImuStream::Auto => (27, "RAW_IMU"),
    }
}

fn secs(s: f64) -> Duration {
    Duration::from_secs_f64(if s.is_finite() { s.max(0.01) } else { 1.0 })
}

impl StreamRequester {
    pub fn new(cfg: &DaemonConfig, now: Instant) -> Self {
        Self {
            cfg: cfg.clone(),
            streams: Vec::new(),
            pending: None,
            window_start: now,
            window_ap_start_us: None,
            last_ap_us: None,
            confirmation: 0,
        }
    }

    /// (Re)start: queue every configured stream (`imu` from the decoder's primary stream).
    pub fn start(&mut self, imu: ImuStream, now: Instant, why: &str) {
        if !self.cfg.request_streams {
            return;
        }
        let (imu_id, imu_name) = imu_message(imu);
        let wanted = [
            (imu_id, imu_name, self.cfg.imu_hz),
            (24, "GPS_RAW_INT", self.cfg.gps_hz),
            (29, "SCALED_PRESSURE", self.cfg.baro_hz),
            (30, "ATTITUDE", self.cfg.attitude_hz),
            (2, "SYSTEM_TIME", self.cfg.system_time_hz),
        ];
        tracing::info!("requesting streams ({why})");
        self.streams = wanted
            .iter()
            .filter(|(_, _, hz)| *hz > 0.0 && hz.is_finite())
            .map(|&(msg_id, name, asked_hz)| Tracked {
                report: StreamReport {
                    name,
                    msg_id,
                    asked_hz,
                    state: RequestState::Queued,
                    requests: 0,
                    measured_hz: f64::NAN,
                },
                count: 0,
                short_retries: 0,
                logged: false,
            })
            .collect();
        self.pending = None;
        self.window_start = now;
    }

    /// Count one message received from the autopilot.
    /// A message from the autopilot, with the autopilot time reached so far (µs), if any.
    pub fn on_message(&mut self, msg_id: u32, autopilot_us: Option<u64>) {
        if let Some(t) = autopilot_us {
            self.window_ap_start_us.get_or_insert(t);
            self.last_ap_us = Some(t);
        }
        if let Some(t) = self.streams.iter_mut().find(|t| t.report.msg_id == msg_id) {
            t.count += 1;
        }
    }

    /// A COMMAND_ACK from the autopilot.
    pub fn on_ack(&mut self, ack: &COMMAND_ACK_DATA, events: &mut Vec<DaemonEvent>) {
        if ack.command != MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL {
            return;
        }
        let Some((i, _)) = self.pending else {
            tracing::debug!("COMMAND_ACK for SET_MESSAGE_INTERVAL with no request pending");
            return;
        };
        if ack.result == MavResult::MAV_RESULT_IN_PROGRESS {
            return;
        }
        self.pending = None;
        let t = &mut self.streams[i];
        let r = &mut t.report;
        if ack.result == MavResult::MAV_RESULT_ACCEPTED {
            r.state = RequestState::Accepted;
            tracing::info!("{} at {} Hz: ACCEPTED", r.name, r.asked_hz);
        } else if ack.result == MavResult::MAV_RESULT_TEMPORARILY_REJECTED {
            r.state = RequestState::Queued;
            tracing::info!(
                "{} at {} Hz: TEMPORARILY_REJECTED, will ask again",
                r.name,
                r.asked_hz
            );
        } else {
            r.state = RequestState::Refused(ack.result);
            events.push(DaemonEvent::new(
                Severity::Warning,
                format!("{} {} Hz refused: {:?}", r.name, r.asked_hz, ack.result),
            ));
        }
        t.logged = false;
    }

    /// Send what is due, time out what is not answered, check the rates at the end of each window.
    pub fn poll(
        &mut self,
        now: Instant,
        target: (u8, u8),
        out: &mut Vec<MavMessage>,
        events: &mut Vec<DaemonEvent>,
    ) {
        if let Some((i, sent)) = self.pending {
            if now.duration_since(sent) >= secs(self.cfg.ack_timeout_s) {
                self.pending = None;
                let r = &mut self.streams[i].report;
                if r.requests >= self.cfg.request_attempts.max(1) {
                    r.state = RequestState::NoAnswer;
                    events.push(DaemonEvent::new(
                        Severity::Warning,
                        format!(
                            "no COMMAND_ACK for {} after {} requests",
                            r.name, r.requests
                        ),
                    ));
                } else {
                    r.state = RequestState::Queued;
                }
            }
        }
        // Rates first, so a short stream is asked again in this same poll.
        let window = now.duration_since(self.window_start);
        if window >= secs(self.cfg.rate_check_s) {
            // The window's length on the autopilot clock when that clock moved forward in it.
            let span_s = match (self.window_ap_start_us, self.last_ap_us) {
                (Some(a), Some(b)) if b > a => (b - a) as f64 * 1e-6,
                _ => window.as_secs_f64(),
            };
            self.check_rates(span_s, events);
            self.window_start = now;
            self.window_ap_start_us = self.last_ap_us;
        }
        if self.pending.is_none() {
            if let Some(i) = self
                .streams
                .iter()
                .position(|t| t.report.state == RequestState::Queued)
            {
                let r = &mut self.streams[i].report;
                r.requests += 1;
                r.state = RequestState::Pending;
                self.confirmation = self.confirmation.wrapping_add(1);
                out.push(set_message_interval(
                    target,
                    r.msg_id,
                    r.asked_hz,
                    self.confirmation,
                ));
                tracing::debug!("SET_MESSAGE_INTERVAL {} {} Hz sent", r.name, r.asked_hz);
                self.pending = Some((i, now));
            }
        }
    }

    fn check_rates(&mut self, window_s: f64, events: &mut Vec<DaemonEvent>) {
        let attempts = self.cfg.request_attempts.max(1);
        for t in &mut self.streams {
            let r = &mut t.report;
            r.measured_hz = t.count as f64 / window_s;
            t.count = 0;
            let short = r.measured_hz < self.cfg.rate_short_fraction * r.asked_hz;
            match r.state {
                RequestState::Accepted if short => {
                    let again = t.short_retries + 1 < attempts;
                    if again || !t.logged {
                        events.push(DaemonEvent::new(
                            Severity::Warning,
                            format!(
                                "{} short: {:.1} Hz of {} asked{}",
                                r.name,
                                r.measured_hz,
                                r.asked_hz,
                                if again { ", asking again" } else { "" }
                            ),
                        ));
                        t.logged = true;
                    }
                    if again {
                        t.short_retries += 1;
                        r.state = RequestState::Queued;
                        t.logged = false;
                    }
                }
                RequestState::Accepted | RequestState::Refused(_) | RequestState::NoAnswer
                    if !t.logged =>
                {
                    tracing::info!(
                        "{}: receiving {:.1} Hz (asked {} Hz, {:?})",
                        r.name,
                        r.measured_hz,
                        r.asked_hz,
                        r.state
                    );
                    t.logged = true;
                }
                _ => {}
            }
        }
    }

    pub fn reports(&self) -> Vec<StreamReport> {
        self.streams.iter().map(|t| t.report.clone()).collect()
    }
}

/// COMMAND_LONG MAV_CMD_SET_MESSAGE_INTERVAL: param1 message id, param2 interval µs (common.xml).
pub fn set_message_interval(
    target: (u8, u8),
    msg_id: u32,
    hz: f64,
    confirmation: u8,
) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: msg_id as f32,
        param2: (1e6 / hz).round() as f32,
        command: MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        target_system: target.0,
        target_component: target.1,
        confirmation,
        ..Default::default()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ack(result: MavResult) -> COMMAND_ACK_DATA {
        COMMAND_ACK_DATA {
            command: MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            result,
            ..Default::default()
        }
    }

    fn requested(out: &[MavMessage]) -> Vec<(u32, f32)> {
        out.iter()
            .filter_map(|m| match m {
                MavMessage::COMMAND_LONG(c) => Some((c.param1 as u32, c.param2)),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn requests_go_one_at_a_time_and_refusals_are_not_repeated() {
        let t0 = Instant::now();
        let cfg = DaemonConfig::default();
        let mut s = StreamRequester::new(&cfg, t0);
        s.start(ImuStream::RawImu, t0, "test");
        let (mut out, mut ev) = (Vec::new(), Vec::new());
        s.poll(t0, (1, 1), &mut out, &mut ev);
        s.poll(t0, (1, 1), &mut out, &mut ev);
        assert_eq!(
            requested(&out),
            vec![(27, 5000.0)],
            "one request until answered"
        );
        s.on_ack(&ack(MavResult::MAV_RESULT_DENIED), &mut ev);
        assert_eq!(ev.len(), 1, "the refusal is reported");
        out.clear();
        s.poll(t0, (1, 1), &mut out, &mut ev);
        assert_eq!(requested(&out), vec![(24, 100_000.0)]);
        // No answer: asked again after the timeout, then given up.
        for k in 1..=3 {
            out.clear();
            s.poll(
                t0 + Duration::from_millis(1100 * k),
                (1, 1),
                &mut out,
                &mut ev,
            );
        }
        let r = s.reports();
        assert_eq!(
            r[0].state,
            RequestState::Refused(MavResult::MAV_RESULT_DENIED)
        );
        assert_eq!(r[0].requests, 1);
        assert_eq!(r[1].state, RequestState::NoAnswer);
        assert_eq!(r[1].requests, 3);
    }

    #[test]
    fn short_rates_are_reported_and_asked_again() {
        let t0 = Instant::now();
        let cfg = DaemonConfig::default();
        let mut s = StreamRequester::new(&cfg, t0);
        s.start(ImuStream::HighresImu, t0, "test");
        let (mut out, mut ev) = (Vec::new(), Vec::new());
        for _ in 0..5 {
            s.poll(t0, (1, 1), &mut out, &mut ev);
            s.on_ack(&ack(MavResult::MAV_RESULT_ACCEPTED), &mut ev);
        }
        assert_eq!(requested(&out)[0], (105, 5000.0), "PX4 IMU stream");
        for _ in 0..(120 * 5) {
            s.on_message(105, None);
        }
        out.clear();
        s.poll(t0 + Duration::from_secs(5), (1, 1), &mut out, &mut ev);
        let r = &s.reports()[0];
        assert!((r.measured_hz - 120.0).abs() < 1.0, "{}", r.measured_hz);
        assert!(
            ev.iter().any(|e| e.text.contains("HIGHRES_IMU short")),
            "{ev:?}"
        );
        assert_eq!(requested(&out), vec![(105, 5000.0)], "asked again");
    }

    #[test]
    fn rates_are_measured_on_the_autopilot_clock() {
        // A simulator at 10× speed: 200 Hz of autopilot time arrives as 2000 messages per
        // wall second. The report must say 200 Hz, the rate that was asked for.
        let t0 = Instant::now();
        let cfg = DaemonConfig::default();
        let mut s = StreamRequester::new(&cfg, t0);
        s.start(ImuStream::RawImu, t0, "test");
        let (mut out, mut ev) = (Vec::new(), Vec::new());
        for _ in 0..5 {
            s.poll(t0, (1, 1), &mut out, &mut ev);
            s.on_ack(&ack(MavResult::MAV_RESULT_ACCEPTED), &mut ev);
        }
        let wall_s = cfg.rate_check_s.max(0.01);
        let n = (2000.0 * wall_s) as u64;
        for k in 0..=n {
            s.on_message(27, Some(1_000_000 + k * 5_000));
        }
        s.poll(
            t0 + Duration::from_secs_f64(wall_s),
            (1, 1),
            &mut out,
            &mut ev,
        );
        let r = &s.reports()[0];
        assert_eq!(r.name, "RAW_IMU");
        assert!((r.measured_hz - 200.0).abs() < 1.0, "{}", r.measured_hz);
        assert!(
            !ev.iter().any(|e| e.text.contains("RAW_IMU short")),
            "{ev:?}"
        );
    }
}
