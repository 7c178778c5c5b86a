//! Real-time mode: stream the vehicle over UDP to a target address (like ArduPilot's
//! `--out udp:HOST:PORT`) and take commands arriving on the same socket. Sim time advances with
//! the wall clock times `speedup`. Several vehicles ([`crate::fleet`]) share one socket
//! ([`run_fleet_udp`]).

use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::error::MessageReadError;
use mavlink::MavlinkReader;
use tracing::{debug, info, warn};

use crate::error::SitlError;
use crate::simulator::Simulator;
use crate::tlog::encode_frame;

/// Where to send, where to listen, how fast.
#[derive(Debug, Clone)]
pub struct UdpOptions {
    /// Destination of every frame (the daemon's `udpin` port).
    pub target: SocketAddr,
    /// Local address of our socket (`0.0.0.0:0` for any port); replies come back here.
    pub bind: SocketAddr,
    /// Sim seconds per wall second (1 = real time).
    pub speedup: f64,
    /// Set to true from another thread to stop early.
    pub stop: Option<Arc<AtomicBool>>,
}

/// Counters of a UDP run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct UdpSummary {
    pub frames_sent: u64,
    /// Frames that could not be delivered (nobody listening yet: ICMP port unreachable).
    pub frames_refused: u64,
    pub frames_received: u64,
    pub sim_time_s: f64,
}

/// Most frames accepted from one datagram, and most datagrams read per loop pass (flood guards:
/// a flooding peer cannot starve the outgoing stream).
const MAX_FRAMES_PER_DATAGRAM: usize = 64;
const MAX_DATAGRAMS_PER_PASS: usize = 256;

impl Simulator {
    /// Stream until the configured duration has elapsed in sim time or `stop` is set.
    pub fn run_udp(&mut self, opts: &UdpOptions) -> Result<UdpSummary, SitlError> {
        run_fleet_udp(std::slice::from_mut(self), opts)
    }
}

/// Stream several vehicles (distinct system ids, see [`crate::fleet`]) over one socket until
/// each has flown its duration or `stop` is set; every command received is offered to every
/// vehicle, and each answers only what is addressed to its own system id (or broadcast).
pub fn run_fleet_udp(sims: &mut [Simulator], opts: &UdpOptions) -> Result<UdpSummary, SitlError> {
    if !(opts.speedup.is_finite() && opts.speedup > 0.0) {
        return Err(SitlError::Config(format!(
            "speedup must be > 0, got {}",
            opts.speedup
        )));
    }
    let socket = UdpSocket::bind(opts.bind)?;
    socket.set_nonblocking(true)?;
    info!(local = %socket.local_addr()?, target = %opts.target, speedup = opts.speedup, vehicles = sims.len(), "streaming over UDP");
    let wall_now_us = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_micros() as u64)
        .unwrap_or(0);
    let t0: Vec<f64> = sims.iter().map(Simulator::time_s).collect();
    for (sim, t) in sims.iter_mut().zip(&t0) {
        sim.set_unix_epoch_us(wall_now_us.saturating_sub((t * 1e6) as u64));
    }
    let start = Instant::now();
    let mut summary = UdpSummary::default();
    let mut buf = [0u8; 2048];
    loop {
        if opts
            .stop
            .as_ref()
            .is_some_and(|s| s.load(Ordering::Relaxed))
        {
            info!("stop requested");
            break;
        }
        let elapsed = start.elapsed().as_secs_f64() * opts.speedup;
        for (sim, t) in sims.iter_mut().zip(&t0) {
            for (_, header, msg) in sim.step_until(t + elapsed) {
                let frame = encode_frame(header, &msg)?;
                match socket.send_to(&frame, opts.target) {
                    Ok(_) => summary.frames_sent += 1,
                    Err(e) if e.kind() == ErrorKind::ConnectionRefused => {
                        summary.frames_refused += 1
                    }
                    Err(e) if e.kind() == ErrorKind::WouldBlock => summary.frames_refused += 1,
                    Err(e) => return Err(e.into()),
                }
            }
        }
        summary.frames_received += drain_commands(sims, &socket, &mut buf)?;
        if sims.iter().all(Simulator::finished) {
            break;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    summary.sim_time_s = sims.iter().map(Simulator::time_s).fold(0.0, f64::max);
    info!(?summary, "UDP run finished");
    Ok(summary)
}

/// Read every datagram waiting on the socket and offer its frames to every vehicle.
fn drain_commands(
    sims: &mut [Simulator],
    socket: &UdpSocket,
    buf: &mut [u8],
) -> Result<u64, SitlError> {
    let mut received = 0;
    for _ in 0..MAX_DATAGRAMS_PER_PASS {
        let n = match socket.recv_from(buf) {
            Ok((n, from)) => {
                debug!(%from, bytes = n, "datagram");
                n
            }
            Err(e) if e.kind() == ErrorKind::WouldBlock => return Ok(received),
            // A previous send bounced (Linux reports it on the next call): not fatal.
            Err(e) if e.kind() == ErrorKind::ConnectionRefused => continue,
            Err(e) => return Err(e.into()),
        };
        let mut reader = MavlinkReader::new(&buf[..n]);
        for _ in 0..MAX_FRAMES_PER_DATAGRAM {
            match reader.read_any_message::<MavMessage>() {
                Ok((header, msg)) => {
                    received += 1;
                    for sim in sims.iter_mut() {
                        sim.handle_message(&header, &msg);
                    }
                }
                Err(MessageReadError::Io(_)) => break,
                Err(MessageReadError::Parse(e)) => warn!("ignoring undecodable frame: {e}"),
            }
        }
    }
    Ok(received)
}
