//! The live daemon (`mavins run`): beside an ArduPilot or PX4 autopilot, read its MAVLink stream,
//! run the estimator on it and stream estimate + covariance to ground stations.
//!
//! - [`connection`]: connection strings (`udpin:`, `udpout:`, `tcpin:`, `tcpout:`, `serial:`) and
//!   their transports; [`framing`]: frames out of datagrams and byte streams.
//! - [`session`]: the links, the receive → dispatch → send loop, the periodic status line.
//!   Every vehicle (autopilot system id, on any `--autopilot` link) admitted by [`select`] is a
//!   [`vehicle`]: its own [`crate::pipeline::Pipeline`] → [`crate::output::OutputStream`] (the
//!   same pipeline and output schedule as replay), HEARTBEAT at 1 Hz, stream requests and
//!   liveness, everything sent from its system id; [`fleet`] is their registry (bounded by
//!   `max_vehicles`, lost ones dropped after `vehicle_drop_s`).
//! - [`streams`]: SET_MESSAGE_INTERVAL requests, their COMMAND_ACKs, the rates actually received.
//! - [`select`]: which autopilots are listened to (each locked after HEARTBEATs *and* IMU
//!   traffic, only from its source; a lost one's place taken when the fleet is full); [`limits`]: the wall-clock bounds (STATUSTEXT
//!   budget, per-source decode limit, event ring); [`log_limit`]: per-statement log line budget;
//!   [`forge`]: forged traffic (reboot storm) for the hardening tests and benchmark.
//! - [`record`]: `--record` tlog of every frame in and out; [`summary`]: the end-of-session report;
//!   [`DaemonConfig`]: `[daemon]` settings (defined in `config/daemon.rs`, beside the other
//!   tables, so that `config` need not import the daemon); [`latency`]: receive-to-send latency
//!   histograms and their stages, from [`stamp`]'s kernel receive stamps; [`realtime`]:
//!   `SCHED_FIFO` + locked memory for the daemon's thread (`mavins run --realtime-priority`),
//!   which keeps the receive → send tail off a busy machine, and its CPU (`--cpu`); [`spin`]:
//!   busy polling in a window before each due input (`--busy-poll`).
//! - [`route`]: `--route`, forwarding between the autopilot links and the ground stations (by
//!   target, never back where a frame came from, identities bound to their link against loops);
//!   [`commands`]: our component's parameter and command protocols, over [`params`] (the
//!   configuration as MAVLink parameters), answered as every admitted vehicle.
//! - MAVLink 2 signing per link (`crate::link::signing`): keys from `[daemon] signing_key_files`
//!   or `--signing-key` (the autopilot link).
//!
//! Library use (tests, `mavins sim`): [`Daemon::bind`] opens the links (port 0 allowed; the bound
//! addresses are in [`Daemon::local_addrs`]) and hands out a [`tokio::sync::watch`] receiver of the
//! latest estimate; [`Daemon::run`] runs until the shutdown future resolves and returns the
//! [`SessionSummary`]. [`run`] does both.

pub mod commands;
pub mod connection;
mod fleet;
pub mod forge;
pub mod framing;
pub mod latency;
pub mod limits;
pub mod log_limit;
pub mod params;
pub mod realtime;
pub mod record;
mod rehearse;
pub mod route;
pub mod select;
mod session;
pub mod spin;
pub mod stamp;
pub mod streams;
pub mod summary;
mod vehicle;

use std::future::Future;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Instant;

use tokio::sync::{broadcast, mpsc, watch};

pub use crate::config::DaemonConfig;
pub use connection::{ConnectionError, Endpoint};
pub use summary::{SessionSummary, VehicleSummary};

use crate::config::Config;
use crate::estimate::Estimate;
use crate::filter::Severity;

/// Estimates queued per [`Daemon::fleet_estimates`] receiver (a few seconds of 10 vehicles at
/// 50 Hz, sped up 4×); a slower receiver skips the oldest and is told how many.
const FLEET_ESTIMATES_QUEUE: usize = 4096;

/// Received chunks queued between the link readers and the session before readers wait
/// (a flood is slowed at the socket, where the kernel drops what does not fit).
const INBOUND_QUEUE: usize = 4096;

/// What to connect to.
#[derive(Debug, Clone)]
pub struct RunOptions {
    pub autopilot: Endpoint,
    /// More autopilot links (`--autopilot` repeated): every vehicle on any of them is estimated.
    pub more_autopilots: Vec<Endpoint>,
    /// Ground stations; each gets the whole output stream.
    pub gcs: Vec<Endpoint>,
    /// Write every frame in and out to this tlog.
    pub record: Option<PathBuf>,
    /// MAVLink 2 signing key file of the autopilot link (overrides the config's first entry).
    pub signing_key: Option<PathBuf>,
}

#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    #[error(transparent)]
    Connection(#[from] ConnectionError),
    #[error(transparent)]
    Key(#[from] crate::link::signing::KeyError),
    #[error("{0}")]
    Options(String),
    #[error("cannot create the recording {path}: {source}")]
    Record {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// A daemon event (stream rates short, autopilot lost/back, …) or an estimator event, as logged
/// and sent in STATUSTEXT.
#[derive(Debug, Clone, PartialEq)]
pub struct DaemonEvent {
    pub severity: Severity,
    pub text: String,
}

impl DaemonEvent {
    pub fn new(severity: Severity, text: String) -> Self {
        Self { severity, text }
    }
}

/// Bound addresses of the links, in `RunOptions` order.
#[derive(Debug, Clone)]
pub struct LocalAddrs {
    /// The autopilot link's local address (UDP, TCP listener), `None` for serial/tcpout.
    pub autopilot: Option<SocketAddr>,
    /// The further autopilot links'.
    pub more_autopilots: Vec<Option<SocketAddr>>,
    pub gcs: Vec<Option<SocketAddr>>,
}

/// An opened but not yet running daemon.
pub struct Daemon {
    session: session::Session,
    addrs: LocalAddrs,
    estimates: watch::Receiver<Option<Estimate>>,
}

impl Daemon {
    /// Open every link and the recording. Must be called inside a tokio runtime.
    pub async fn bind(cfg: Config, opts: RunOptions) -> Result<Self, DaemonError> {
        let n_autopilot = 1 + opts.more_autopilots.len();
        let n_links = n_autopilot + opts.gcs.len();
        let files = &cfg.daemon.signing_key_files;
        if files.len() > n_links {
            return Err(DaemonError::Options(format!(
                "[daemon] signing_key_files names {} keys for {n_links} links (each --autopilot, then each --gcs)",
                files.len()
            )));
        }
        let mut signing = Vec::with_capacity(n_links);
        for i in 0..n_links {
            let path = match (i, &opts.signing_key) {
                (0, Some(p)) => Some(p.clone()),
                _ => files.get(i).filter(|f| !f.is_empty()).map(PathBuf::from),
            };
            signing.push(match path {
                Some(p) => {
                    let key = crate::link::signing::read_key(&p)?;
                    tracing::info!("link {i}: MAVLink 2 signing on (key {})", p.display());
                    Some(session::LinkSigning {
                        signer: crate::link::signing::Signer::new(key.clone(), i as u8),
                        verifier: crate::link::signing::Verifier::new(key),
                    })
                }
                None => None,
            });
        }
        let tcp = connection::TcpLimits {
            idle_timeout: std::time::Duration::from_secs_f64(
                cfg.daemon.tcp_idle_timeout_s.clamp(0.1, 86_400.0),
            ),
            max_clients: cfg.daemon.tcp_max_clients.max(1) as usize,
        };
        let (tx, rx) = mpsc::channel(INBOUND_QUEUE);
        let mut links = Vec::with_capacity(n_links);
        for (i, ep) in std::iter::once(&opts.autopilot)
            .chain(&opts.more_autopilots)
            .chain(&opts.gcs)
            .enumerate()
        {
            let link = connection::open(ep, i, tx.clone(), tcp).await?;
            tracing::info!(
                "{} {ep}{}",
                if i < n_autopilot {
                    "autopilot"
                } else {
                    "ground station"
                },
                link.local_addr
                    .map_or(String::new(), |a| format!(" (bound to {a})"))
            );
            links.push(link);
        }
        drop(tx);
        let record = match &opts.record {
            Some(path) => Some(
                record::Recorder::create(path, cfg.daemon.record_flush_s, Instant::now()).map_err(
                    |source| DaemonError::Record {
                        path: path.clone(),
                        source,
                    },
                )?,
            ),
            None => None,
        };
        let addrs = LocalAddrs {
            autopilot: links[0].local_addr,
            more_autopilots: links[1..n_autopilot].iter().map(|l| l.local_addr).collect(),
            gcs: links[n_autopilot..].iter().map(|l| l.local_addr).collect(),
        };
        let (est_tx, est_rx) = watch::channel(None);
        Ok(Self {
            session: session::Session::new(cfg, links, n_autopilot, signing, rx, record, est_tx),
            addrs,
            estimates: est_rx,
        })
    }

    pub fn local_addrs(&self) -> &LocalAddrs {
        &self.addrs
    }

    /// The latest estimate on the output schedule (`None` until the estimator has aligned) of
    /// the primary vehicle (the first admitted still estimated).
    pub fn estimates(&self) -> watch::Receiver<Option<Estimate>> {
        self.estimates.clone()
    }

    /// Every vehicle's estimates as (system id, estimate), in order (for scoring several
    /// vehicles; nothing is queued unless this was called).
    pub fn fleet_estimates(&mut self) -> broadcast::Receiver<(u8, Estimate)> {
        match &self.session.fleet_estimates {
            Some(tx) => tx.subscribe(),
            None => {
                let (tx, rx) = broadcast::channel(FLEET_ESTIMATES_QUEUE);
                self.session.fleet_estimates = Some(tx);
                rx
            }
        }
    }

    /// Busy polling (`mavins run --busy-poll`, [`spin`]): poll without sleeping from `lead`
    /// before the next output-producing input is due (its period learnt from the stream) until
    /// it comes or `lead` after; zero: never. It takes the daemon's wake-up out of the receive →
    /// send latency for about `lead` of CPU per input period; the runtime's thread must be the
    /// session's own (a current-thread runtime, as `mavins run` uses).
    pub fn set_busy_poll(&mut self, lead: std::time::Duration) {
        self.session.spin = (!lead.is_zero()).then(|| spin::SpinPlan::new(lead));
    }

    /// Run until `shutdown` resolves; flushes the recording and returns the summary.
    ///
    /// The session loop runs as a task of its own, not as the future the caller awaits: tokio
    /// polls a `block_on` future only after its run queue is empty and it has polled its driver
    /// (an `epoll_wait`), whereas a task woken by a link's reader runs right after the reader.
    /// That takes one system call (several µs on a virtual machine) out of every receive →
    /// send. The shutdown future stays here and stops the task through a channel.
    pub async fn run(self, shutdown: impl Future<Output = ()>) -> SessionSummary {
        let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
        let mut task = tokio::spawn(self.session.run(async {
            // Dropped sender (this future gone) stops the session too.
            let _ = stop_rx.await;
        }));
        tokio::pin!(shutdown);
        let joined = tokio::select! {
            j = &mut task => j,
            () = &mut shutdown => {
                let _ = stop_tx.send(());
                task.await
            }
        };
        match joined {
            Ok(summary) => summary,
            Err(e) if e.is_panic() => std::panic::resume_unwind(e.into_panic()),
            // Cancelled: only when the runtime shuts down under us.
            Err(_) => SessionSummary::default(),
        }
    }
}

/// Open the links and run until `shutdown` resolves.
pub async fn run(
    cfg: Config,
    opts: RunOptions,
    shutdown: impl Future<Output = ()>,
) -> Result<SessionSummary, DaemonError> {
    Ok(Daemon::bind(cfg, opts).await?.run(shutdown).await)
}
