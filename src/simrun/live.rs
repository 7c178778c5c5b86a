//! Live mode: the simulated vehicle streams over real loopback UDP (`Simulator::run_udp` in its
//! own thread, wall clock × speedup) into the `mavins run` daemon session ([`Daemon`]: the same
//! links, pipeline, output schedule and stream requests as beside a real autopilot), which sends
//! its messages to the ground stations. Every estimate the session publishes is scored against
//! the vehicle's exact truth.

use super::exact::{ExactTruth, NavErrors};
use super::SimRunError;
use crate::config::Config;
use crate::daemon::{Daemon, Endpoint, RunOptions, SessionSummary};
use crate::estimate::Estimate;
use crate::report::track::Track;
use mavins_sitl::{SimConfig, Simulator, UdpOptions, UdpSummary};
use std::net::{Ipv4Addr, SocketAddr};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// After the vehicle has stopped, how long the session keeps running so the last datagrams are
/// processed and sent on.
const DRAIN: Duration = Duration::from_millis(300);
/// How often the stop flags are looked at.
const POLL: Duration = Duration::from_millis(20);

#[derive(Debug, Clone)]
pub struct LiveOptions {
    pub sim: SimConfig,
    /// Sim seconds per wall second.
    pub speedup: f64,
    /// Local address of the vehicle's socket (`0.0.0.0:0`: any port).
    pub vehicle_bind: SocketAddr,
    /// Where mavins listens for the vehicle (port 0: any free port).
    pub listen: SocketAddr,
    /// Ground stations, each receiving the whole output stream.
    pub gcs: Vec<Endpoint>,
    /// Record every frame in and out (the daemon's `--record`).
    pub record: Option<PathBuf>,
    /// Period of the error line, sim seconds.
    pub report_every_s: f64,
}

/// What a live run produced.
pub struct LiveReport {
    /// The published estimates with exact truth, for `report::score::score`.
    pub track: Track,
    pub vehicle: UdpSummary,
    pub session: SessionSummary,
    /// The run was stopped by the caller (Ctrl-C) before the flight ended.
    pub stopped: bool,
}

/// Run the flight; `on_line` gets the errors of the first estimate of every report period.
/// Setting `stop` ends the run cleanly (the vehicle stops, the session drains and reports).
pub async fn run_live(
    cfg: Config,
    opts: LiveOptions,
    stop: Arc<AtomicBool>,
    on_line: &mut dyn FnMut(&NavErrors, &Estimate),
) -> Result<LiveReport, SimRunError> {
    if !(opts.speedup.is_finite() && opts.speedup > 0.0) {
        return Err(SimRunError::Setup(format!(
            "speedup must be > 0, got {}",
            opts.speedup
        )));
    }
    if !(opts.report_every_s.is_finite() && opts.report_every_s > 0.0) {
        return Err(SimRunError::Setup("report period must be > 0".into()));
    }
    let truth = ExactTruth::new(&opts.sim)?;
    let mut sim = Simulator::new(opts.sim.clone())?;
    let daemon = Daemon::bind(
        cfg,
        RunOptions {
            autopilot: Endpoint::UdpIn(opts.listen),
            gcs: opts.gcs.clone(),
            record: opts.record.clone(),
            signing_key: None,
            more_autopilots: Vec::new(),
        },
    )
    .await?;
    let bound = daemon
        .local_addrs()
        .autopilot
        .ok_or_else(|| SimRunError::Setup("the vehicle link has no local address".into()))?;
    let target = if bound.ip().is_unspecified() {
        SocketAddr::from((Ipv4Addr::LOCALHOST, bound.port()))
    } else {
        bound
    };
    tracing::info!(%target, speedup = opts.speedup, "vehicle streaming to mavins");
    let mut estimates = daemon.estimates();

    let vehicle_done = Arc::new(AtomicBool::new(false));
    let udp = UdpOptions {
        target,
        bind: opts.vehicle_bind,
        speedup: opts.speedup,
        stop: Some(stop.clone()),
    };
    let done = vehicle_done.clone();
    let vehicle = std::thread::Builder::new()
        .name("sim-vehicle".into())
        .spawn(move || {
            let r = sim.run_udp(&udp);
            done.store(true, Ordering::Relaxed);
            r
        })
        .map_err(|e| SimRunError::Setup(format!("cannot start the vehicle thread: {e}")))?;

    let session_done = AtomicBool::new(false);
    let session = async {
        let shutdown = async {
            while !vehicle_done.load(Ordering::Relaxed) {
                tokio::time::sleep(POLL).await;
            }
            tokio::time::sleep(DRAIN).await;
        };
        let s = daemon.run(shutdown).await;
        session_done.store(true, Ordering::Relaxed);
        s
    };
    let period_us = (opts.report_every_s * 1e6).round().max(1.0) as u64;
    let watch = async {
        let mut track = Track::default();
        let mut next_line_us = 0u64;
        loop {
            tokio::select! {
                r = estimates.changed() => {
                    if r.is_err() {
                        break;
                    }
                    let latest = estimates.borrow_and_update().clone();
                    if let Some(est) = latest {
                        truth.add_to_track(&mut track, &est);
                        if est.t_us >= next_line_us {
                            on_line(&truth.errors(&est), &est);
                            next_line_us = (est.t_us / period_us + 1) * period_us;
                        }
                    }
                }
                _ = tokio::time::sleep(POLL) => {
                    if session_done.load(Ordering::Relaxed) {
                        break;
                    }
                }
            }
        }
        track
    };
    let (session, mut track) = tokio::join!(session, watch);
    truth.close_track(&mut track);
    let vehicle = vehicle
        .join()
        .map_err(|_| SimRunError::Setup("the vehicle thread panicked".into()))??;
    Ok(LiveReport {
        track,
        vehicle,
        session,
        stopped: stop.load(Ordering::Relaxed),
    })
}
