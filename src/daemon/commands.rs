//! Our component as a MAVLink peer: what a ground station addresses to (vehicle system, our
//! component id) is answered here — the parameter protocol over [`ParamTable`] and the command
//! protocol (<https://mavlink.io/en/services/command.html>). Pure logic: the session passes
//! each message in and sends the replies; wall-clock pacing comes in through [`Component::poll`].
//!
//! - Our component is (vehicle system id, our component id) for every admitted vehicle: the
//!   session hands a message in once per vehicle it may address (`us`), and the replies go out
//!   from that vehicle's system id. The parameter table is the daemon's one configuration.
//! - PARAM_REQUEST_LIST (to our component or to component 0, "all components", as the
//!   parameter protocol asks): every parameter once, [`PARAMS_PER_TICK`] per session tick (all
//!   lists going out together share it).
//! - PARAM_REQUEST_READ: by index, or by name when the index is -1 (unknown names unanswered, as
//!   the protocol asks of a component that does not own them); at most [`READS_QUEUED`] waiting.
//! - PARAM_SET (to our component only): applied with `allow_param_set` for the settings that can
//!   change live; otherwise refused. Either way answered with PARAM_VALUE of the value in force,
//!   and a refusal also with a STATUSTEXT (at most one per [`REFUSAL_TEXT_EVERY`]).
//! - COMMAND_LONG / COMMAND_INT to our component only (commands to the autopilot, or to
//!   component 0, are the autopilot's to answer): COMMAND_ACK to the sender.
//!   MAV_CMD_REQUEST_MESSAGE (512) for HEARTBEAT, ESTIMATOR_STATUS and the estimate messages
//!   (ACCEPTED and the message; TEMPORARILY_REJECTED before the estimator has one);
//!   MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN (246) with param1 = 1 ("reboot the autopilot", here: our
//!   estimator) restarts the estimator from alignment; anything else UNSUPPORTED.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::{
    MavCmd, MavMessage, MavResult, COMMAND_ACK_DATA, PARAM_VALUE_DATA,
};

use super::params::{ParamTable, SetError};
use crate::config::Config;
use crate::estimate::{Estimate, Health};
use crate::link::encode;
use crate::output::message_is_finite;

/// PARAM_VALUE sent per 50 ms session tick while a list is going out: 100 a second, ≈ 2.5 kB/s
/// of 25-byte frames, half of what a 57600-baud telemetry radio carries (5.76 kB/s), so the
/// estimate stream keeps its share; the ≈ 110 parameters go out in about a second.
pub const PARAMS_PER_TICK: usize = 5;
/// PARAM_REQUEST_READ answers waiting at most (more are dropped: a ground station asks again).
pub const READS_QUEUED: usize = 64;
/// A refused PARAM_SET is explained in a STATUSTEXT at most this often.
pub const REFUSAL_TEXT_EVERY: Duration = Duration::from_secs(5);

/// Message ids MAV_CMD_REQUEST_MESSAGE may ask of us.
const REQUESTABLE: [u32; 6] = [0, 61, 63, 64, 230, 331];

/// What the session must do besides sending the replies.
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    /// Restart vehicle `system`'s estimator (MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN param1 = 1),
    /// asked by `from`.
    ResetEstimator { system: u8, from: (u8, u8) },
    /// A parameter was set: `key` (`table.key`) now has `value`.
    Applied { key: String, value: f64 },
    /// A PARAM_SET was refused; to be announced (rate-limited already).
    Refused { text: String },
}

/// Counts of what we answered.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ComponentCounters {
    pub param_lists: u64,
    pub params_sent: u64,
    pub params_set: u64,
    pub params_refused: u64,
    pub commands: u64,
    pub commands_unsupported: u64,
}

/// The parameter and command server of our component.
#[derive(Debug)]
pub struct Component {
    params: ParamTable,
    allow_set: bool,
    /// The lists going out: (as system, next index), one per system at most.
    lists: VecDeque<(u8, usize)>,
    /// Single reads waiting: (as system, index).
    reads: VecDeque<(u8, usize)>,
    last_refusal_text: Option<Instant>,
    pub counters: ComponentCounters,
}

/// Is a message with this target for us: exactly our component, or (`broadcast_ok`) any
/// component of our system or of every system.
fn addressed(us: (u8, u8), target: (u8, u8), broadcast_ok: bool) -> bool {
    let system = target.0 == us.0 || (broadcast_ok && target.0 == 0);
    let component = target.1 == us.1 || (broadcast_ok && target.1 == 0);
    system && component
}

impl Component {
    pub fn new(cfg: &Config) -> Self {
        Self {
            params: ParamTable::new(cfg),
            allow_set: cfg.daemon.allow_param_set,
            lists: VecDeque::new(),
            reads: VecDeque::new(),
            last_refusal_text: None,
            counters: ComponentCounters::default(),
        }
    }

    pub fn params(&self) -> &ParamTable {
        &self.params
    }

    /// Handle `msg` from `from` if it is addressed to `us` (true then); replies are pushed to
    /// `out`, actions to `actions`. `estimate`/`health`: the estimator's latest, for
    /// MAV_CMD_REQUEST_MESSAGE.
    #[allow(clippy::too_many_arguments)]
    pub fn handle(
        &mut self,
        us: (u8, u8),
        from: (u8, u8),
        msg: &MavMessage,
        cfg: &mut Config,
        estimate: Option<&Estimate>,
        now: Instant,
        out: &mut Vec<MavMessage>,
        actions: &mut Vec<Action>,
    ) -> bool {
        match msg {
            MavMessage::PARAM_REQUEST_LIST(m)
                if addressed(us, (m.target_system, m.target_component), true) =>
            {
                self.counters.param_lists += 1;
                // Asked again while going out: started again (at most one list per system).
                self.lists.retain(|&(s, _)| s != us.0);
                self.lists.push_back((us.0, 0));
            }
            MavMessage::PARAM_REQUEST_READ(m)
                if addressed(us, (m.target_system, m.target_component), true) =>
            {
                let index = if m.param_index >= 0 {
                    Some(m.param_index as usize).filter(|&i| i < self.params.len())
                } else {
                    m.param_id.to_str().ok().and_then(|n| self.params.find(n))
                };
                if let Some(i) = index {
                    if self.reads.len() < READS_QUEUED {
                        self.reads.push_back((us.0, i));
                    }
                }
            }
            MavMessage::PARAM_SET(m)
                if addressed(us, (m.target_system, m.target_component), false) =>
            {
                let name = m.param_id.to_str().unwrap_or("").trim_end_matches('\0');
                let Some(i) = self.params.find(name) else {
                    return true;
                };
                let result = if self.allow_set {
                    self.params.set(cfg, i, m.param_value)
                } else {
                    Err(SetError::Disabled)
                };
                match result {
                    Ok(()) => {
                        self.counters.params_set += 1;
                        if let Some(p) = self.params.get(i) {
                            actions.push(Action::Applied {
                                key: p.key.clone(),
                                value: p.value,
                            });
                        }
                    }
                    Err(why) => {
                        self.counters.params_refused += 1;
                        let due = self
                            .last_refusal_text
                            .is_none_or(|t| now.duration_since(t) >= REFUSAL_TEXT_EVERY);
                        if due {
                            self.last_refusal_text = Some(now);
                            actions.push(Action::Refused {
                                text: format!("PARAM_SET {name} refused: {why}"),
                            });
                        }
                    }
                }
                out.extend(self.value(i));
            }
            MavMessage::COMMAND_LONG(c)
                if addressed(us, (c.target_system, c.target_component), false) =>
            {
                let p = [c.param1, c.param2, c.param3, c.param4];
                self.command(c.command, p, us.0, from, estimate, out, actions);
            }
            MavMessage::COMMAND_INT(c)
                if addressed(us, (c.target_system, c.target_component), false) =>
            {
                let p = [c.param1, c.param2, c.param3, c.param4];
                self.command(c.command, p, us.0, from, estimate, out, actions);
            }
            _ => return false,
        }
        true
    }

    /// The paced part of the parameter protocol: call once per session tick. Pushes
    /// (system to send as, PARAM_VALUE); the lists of several systems take turns.
    pub fn poll(&mut self, out: &mut Vec<(u8, MavMessage)>) {
        for _ in 0..PARAMS_PER_TICK {
            let (system, index) = match self.reads.pop_front() {
                Some(r) => r,
                None => loop {
                    match self.lists.pop_front() {
                        Some((s, i)) if i < self.params.len() => {
                            self.lists.push_back((s, i + 1));
                            break (s, i);
                        }
                        Some(_) => {}
                        None => return,
                    }
                },
            };
            out.extend(self.value(index).map(|m| (system, m)));
        }
    }

    fn value(&mut self, index: usize) -> Option<MavMessage> {
        let m: PARAM_VALUE_DATA = self.params.message(index)?;
        self.counters.params_sent += 1;
        Some(MavMessage::PARAM_VALUE(m))
    }

    #[allow(clippy::too_many_arguments)]
    fn command(
        &mut self,
        command: MavCmd,
        p: [f32; 4],
        system: u8,
        from: (u8, u8),
        estimate: Option<&Estimate>,
        out: &mut Vec<MavMessage>,
        actions: &mut Vec<Action>,
    ) {
        self.counters.commands += 1;
        let mut then = Vec::new();
        let result = match command {
            MavCmd::MAV_CMD_REQUEST_MESSAGE => {
                let id = p[0];
                if id.fract() != 0.0 || !REQUESTABLE.contains(&(id as u32)) || id < 0.0 {
                    MavResult::MAV_RESULT_UNSUPPORTED
                } else {
                    then = requested(id as u32, estimate);
                    if then.is_empty() {
                        MavResult::MAV_RESULT_TEMPORARILY_REJECTED
                    } else {
                        MavResult::MAV_RESULT_ACCEPTED
                    }
                }
            }
            MavCmd::MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN if p[0] == 1.0 => {
                actions.push(Action::ResetEstimator { system, from });
                MavResult::MAV_RESULT_ACCEPTED
            }
            _ => MavResult::MAV_RESULT_UNSUPPORTED,
        };
        if result == MavResult::MAV_RESULT_UNSUPPORTED {
            self.counters.commands_unsupported += 1;
        }
        // The ACK first, then what was asked for (the command protocol's order).
        out.push(MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
            command,
            result,
            progress: 0,
            result_param2: 0,
            target_system: from.0,
            target_component: from.1,
        }));
        out.extend(then);
    }
}

/// The message `id` for MAV_CMD_REQUEST_MESSAGE from the latest estimate (none before the
/// estimator has aligned, or when the estimate lacks it, e.g. no origin yet).
fn requested(id: u32, estimate: Option<&Estimate>) -> Vec<MavMessage> {
    use mavlink::Message;
    if id == 0 {
        let health = estimate.map_or_else(Health::default, |e| e.health);
        return vec![MavMessage::HEARTBEAT(encode::heartbeat(&health))];
    }
    let Some(est) = estimate else {
        return Vec::new();
    };
    let mut all = encode::estimate_messages(est);
    all.push(MavMessage::ESTIMATOR_STATUS(encode::estimator_status(est)));
    all.into_iter()
        .filter(|m| m.message_id() == id && message_is_finite(m))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::{
        COMMAND_LONG_DATA, PARAM_REQUEST_LIST_DATA, PARAM_SET_DATA,
    };

    const US: (u8, u8) = (1, 97);
    const GCS: (u8, u8) = (255, 190);

    fn serve(
        c: &mut Component,
        cfg: &mut Config,
        msg: MavMessage,
    ) -> (bool, Vec<MavMessage>, Vec<Action>) {
        let (mut out, mut act) = (Vec::new(), Vec::new());
        let handled = c.handle(US, GCS, &msg, cfg, None, Instant::now(), &mut out, &mut act);
        (handled, out, act)
    }

    fn long(target: (u8, u8), command: MavCmd, p1: f32) -> MavMessage {
        MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            param1: p1,
            command,
            target_system: target.0,
            target_component: target.1,
            ..Default::default()
        })
    }

    #[test]
    fn lists_are_paced_and_complete_from_each_vehicle() {
        let mut cfg = Config::default();
        let mut c = Component::new(&cfg);
        let list = |system| {
            MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
                target_system: system,
                target_component: 0,
            })
        };
        // To vehicle 1 (component 0: all its components), and a broadcast answered as vehicle 2.
        assert!(serve(&mut c, &mut cfg, list(1)).0);
        let (mut out, mut act) = (Vec::new(), Vec::new());
        let now = Instant::now();
        assert!(c.handle(
            (2, 97),
            GCS,
            &list(0),
            &mut cfg,
            None,
            now,
            &mut out,
            &mut act
        ));
        let mut seen: [Vec<usize>; 2] = [Vec::new(), Vec::new()];
        let mut ticks = 0;
        loop {
            let mut out = Vec::new();
            c.poll(&mut out);
            assert!(out.len() <= PARAMS_PER_TICK);
            if out.is_empty() {
                break;
            }
            ticks += 1;
            for (system, m) in out {
                if let MavMessage::PARAM_VALUE(v) = m {
                    assert_eq!(usize::from(v.param_count), c.params().len());
                    seen[usize::from(system) - 1].push(usize::from(v.param_index));
                }
            }
        }
        let all: Vec<usize> = (0..c.params().len()).collect();
        assert_eq!(seen[0], all);
        assert_eq!(seen[1], all);
        assert!(ticks >= 2 * c.params().len() / PARAMS_PER_TICK);
    }

    #[test]
    fn set_is_refused_without_permission_and_applied_with_it() {
        let mut cfg = Config::default();
        let mut c = Component::new(&cfg);
        let set = |v: f32| {
            MavMessage::PARAM_SET(PARAM_SET_DATA {
                param_value: v,
                target_system: 1,
                target_component: 97,
                param_id: "DMN_HEARTBEAT_HZ".into(),
                ..Default::default()
            })
        };
        let (_, out, act) = serve(&mut c, &mut cfg, set(4.0));
        assert!(matches!(&out[..], [MavMessage::PARAM_VALUE(v)] if v.param_value == 1.0));
        assert!(matches!(&act[..], [Action::Refused { .. }]));
        // The second refusal within REFUSAL_TEXT_EVERY is answered but not announced.
        let (_, out, act) = serve(&mut c, &mut cfg, set(4.0));
        assert_eq!(out.len(), 1);
        assert!(act.is_empty());
        assert_eq!(cfg.daemon.heartbeat_hz, 1.0);

        cfg.daemon.allow_param_set = true;
        let mut c = Component::new(&cfg);
        let (_, out, act) = serve(&mut c, &mut cfg, set(4.0));
        assert!(matches!(&out[..], [MavMessage::PARAM_VALUE(v)] if v.param_value == 4.0));
        assert!(matches!(&act[..], [Action::Applied { key, .. }] if key == "daemon.heartbeat_hz"));
        assert_eq!(cfg.daemon.heartbeat_hz, 4.0);
    }

    #[test]
    fn commands_only_for_our_component() {
        let mut cfg = Config::default();
        let mut c = Component::new(&cfg);
        // To the autopilot, or to every component: not ours to answer.
        let (h, out, _) = serve(&mut c, &mut cfg, long((1, 1), MavCmd::MAV_CMD_USER_1, 0.0));
        assert!(!h && out.is_empty());
        let (h, _, _) = serve(&mut c, &mut cfg, long((1, 0), MavCmd::MAV_CMD_USER_1, 0.0));
        assert!(!h);
        let ack = |out: &[MavMessage]| match out.first() {
            Some(MavMessage::COMMAND_ACK(a)) => {
                assert_eq!((a.target_system, a.target_component), GCS);
                a.result
            }
            other => panic!("no ACK first: {other:?}"),
        };
        let (_, out, _) = serve(&mut c, &mut cfg, long(US, MavCmd::MAV_CMD_USER_1, 0.0));
        assert_eq!(ack(&out), MavResult::MAV_RESULT_UNSUPPORTED);
        let (_, out, _) = serve(
            &mut c,
            &mut cfg,
            long(US, MavCmd::MAV_CMD_REQUEST_MESSAGE, 0.0),
        );
        assert_eq!(ack(&out), MavResult::MAV_RESULT_ACCEPTED);
        assert!(matches!(out.get(1), Some(MavMessage::HEARTBEAT(_))));
        // An estimate message before any estimate: not yet.
        let (_, out, _) = serve(
            &mut c,
            &mut cfg,
            long(US, MavCmd::MAV_CMD_REQUEST_MESSAGE, 230.0),
        );
        assert_eq!(ack(&out), MavResult::MAV_RESULT_TEMPORARILY_REJECTED);
        let (_, out, act) = serve(
            &mut c,
            &mut cfg,
            long(US, MavCmd::MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1.0),
        );
        assert_eq!(ack(&out), MavResult::MAV_RESULT_ACCEPTED);
        assert_eq!(
            act,
            vec![Action::ResetEstimator {
                system: US.0,
                from: GCS
            }]
        );
    }
}
