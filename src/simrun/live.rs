//! Live mode: the simulated vehicle streams over real loopback UDP (`Simulator::run_udp` in its
//! own thread, wall clock × speedup) into the `mavins run` daemon session ([`Daemon`]: the same
//! links, pipeline, output schedule and stream requests as beside a real autopilot), which sends
//! its messages to the ground stations. Every estimate the session publishes is scored against
//! the vehicle's exact truth. With `vehicles > 1` a swarm (`mavins_sitl::fleet`: system ids
//! 1..N, own seeds and homes) streams over the one socket into the one daemon, and each
//! vehicle's estimates (by system id) are scored against that vehicle's truth.

use super::exact::{ExactTruth, NavErrors};
use super::SimRunError;
use crate::config::Config;
use crate::daemon::{Daemon, Endpoint, RunOptions, SessionSummary};
use crate::estimate::Estimate;
use crate::report::track::Track;
use mavins_sitl::udp::run_fleet_udp;
use mavins_sitl::{fleet_configs, SimConfig, Simulator, UdpOptions, UdpSummary};
use std::net::{Ipv4Addr, SocketAddr};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::broadcast::error::RecvError;

/// After the vehicle has stopped, how long the session keeps running so the last datagrams are
/// processed and sent on.
const DRAIN: Duration = Duration::from_millis(300);
/// How often the stop flags are looked at.
const POLL: Duration = Duration::from_millis(20);

#[derive(Debug, Clone)]
pub struct LiveOptions {
    /// The vehicle (the first one of a swarm).
    pub sim: SimConfig,
    /// Vehicles streamed at once (`mavins_sitl::fleet_configs`).
    pub vehicles: usize,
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
    /// The published estimates of the first vehicle (system id 1) with exact truth, for
    /// `report::score::score`.
    pub track: Track,
    /// Every vehicle's track, by system id (the first one included).
    pub tracks: Vec<(u8, Track)>,
    /// Estimates the scoring could not keep up with (skipped).
    pub estimates_skipped: u64,
    pub vehicle: UdpSummary,
    pub session: SessionSummary,
    /// The run was stopped by the caller (Ctrl-C) before the flight ended.
    pub stopped: bool,
}

/// Run the flight; `on_line` gets the errors of the first vehicle's first estimate of every
/// report period.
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
    let configs = fleet_configs(&opts.sim, opts.vehicles)?;
    let truths = configs
        .iter()
        .map(|c| Ok((c.system_id, ExactTruth::new(c)?)))
        .collect::<Result<Vec<_>, SimRunError>>()?;
    let mut sims = configs
        .into_iter()
        .map(Simulator::new)
        .collect::<Result<Vec<_>, _>>()?;
    let mut daemon = Daemon::bind(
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
    let mut estimates = daemon.fleet_estimates();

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
            let r = run_fleet_udp(&mut sims, &udp);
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
    let first = truths.first().map(|(s, _)| *s);
    let watch = async {
        let mut tracks: Vec<Track> = truths.iter().map(|_| Track::default()).collect();
        let mut skipped = 0u64;
        let mut next_line_us = 0u64;
        loop {
            tokio::select! {
                r = estimates.recv() => match r {
                    Ok((system, est)) => {
                        let Some(k) = truths.iter().position(|(s, _)| *s == system) else {
                            continue;
                        };
                        let truth = &truths[k].1;
                        truth.add_to_track(&mut tracks[k], &est);
                        if Some(system) == first && est.t_us >= next_line_us {
                            on_line(&truth.errors(&est), &est);
                            next_line_us = (est.t_us / period_us + 1) * period_us;
                        }
                    }
                    Err(RecvError::Lagged(n)) => skipped += n,
                    Err(RecvError::Closed) => break,
                },
                _ = tokio::time::sleep(POLL) => {
                    if session_done.load(Ordering::Relaxed) {
                        break;
                    }
                }
            }
        }
        (tracks, skipped)
    };
    let (session, (mut tracks, estimates_skipped)) = tokio::join!(session, watch);
    for ((_, truth), track) in truths.iter().zip(tracks.iter_mut()) {
        truth.close_track(track);
    }
    let vehicle = vehicle
        .join()
        .map_err(|_| SimRunError::Setup("the vehicle thread panicked".into()))??;
    let tracks: Vec<(u8, Track)> = truths.iter().map(|(s, _)| *s).zip(tracks).collect();
    Ok(LiveReport {
        track: tracks.first().map(|(_, t)| t.clone()).unwrap_or_default(),
        tracks,
        estimates_skipped,
        vehicle,
        session,
        stopped: stop.load(Ordering::Relaxed),
    })
}

/// One vehicle's accuracy against its exact truth (`mavins sim --vehicles N`, one line each).
#[derive(Debug, Clone, Copy)]
pub struct VehicleScore {
    pub system_id: u8,
    /// Airborne RMSE: horizontal and vertical position, m; attitude (roll, pitch, yaw combined:
    /// √(r² + p² + y²)), degrees.
    pub horizontal_m: f64,
    pub vertical_m: f64,
    pub attitude_deg: f64,
    /// Share of the 1 s intervals of the flight after the ground alignment with an estimate.
    pub coverage: f64,
    pub estimates: usize,
}

/// Score one vehicle's track (`None`: no estimate was published).
pub fn vehicle_score(system_id: u8, track: &Track, sim: &SimConfig) -> Option<VehicleScore> {
    let s = crate::report::score::score(track)?;
    let v = s.mavins_airborne.values;
    // Columns: roll, pitch, yaw (deg), horiz, vert (m), … (report::score::RMSE_COLUMNS).
    let (from_s, to_s) = (
        mavins_sitl::GROUND_ALIGN_S,
        sim.duration().min(sim.scenario.path().end_s()),
    );
    let bins = (to_s - from_s).floor().max(1.0) as usize;
    let mut hit = vec![false; bins];
    for e in &track.estimates {
        let t = e.t_us as f64 * 1e-6 - from_s;
        if t >= 0.0 && (t as usize) < bins {
            hit[t as usize] = true;
        }
    }
    Some(VehicleScore {
        system_id,
        horizontal_m: v[3],
        vertical_m: v[4],
        attitude_deg: (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt(),
        coverage: hit.iter().filter(|h| **h).count() as f64 / bins as f64,
        estimates: track.estimates.len(),
    })
}
