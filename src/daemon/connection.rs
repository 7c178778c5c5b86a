//! Connection strings and transports.
//!
//! Connection strings are spelled as rust-mavlink and MAVProxy spell them:
//!
//! | string | meaning |
//! |---|---|
//! | `udpin:0.0.0.0:14551` | listen on a UDP port; replies go to the last sender |
//! | `udpout:127.0.0.1:14550` | send to a UDP address (from an ephemeral local port); replies come back on it |
//! | `tcpout:127.0.0.1:5760` | connect to a TCP server (reconnects every second when it drops) |
//! | `tcpin:0.0.0.0:5762` | accept TCP clients (the latest one is the peer) |
//! | `serial:/dev/ttyACM0:115200` | a serial port at a baud rate (8N1, no flow control) |
//!
//! `udp:` is accepted as MAVProxy's `--out udp:` spelling, i.e. `udpout:`.
//!
//! Every link has a reader task that hands the received bytes (one datagram, or what a stream read
//! returned) with their receive time to the session over one channel; frames are cut out there
//! (`framing`). Sending never blocks the session: UDP sends are `try_send_to`, stream transports
//! have a writer task behind a bounded queue; a full queue or socket drops the frame and counts it.

use std::fmt;
use std::io;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream, UdpSocket};
use tokio::sync::mpsc;

/// Largest UDP datagram we read (MAVLink routers pack several frames per datagram).
const MAX_DATAGRAM: usize = 65_536;
/// Frames queued for a stream transport's writer before new ones are dropped.
const WRITE_QUEUE: usize = 1024;
/// Wait between reconnection attempts of `tcpout`, and after a serial error.
const RECONNECT: Duration = Duration::from_secs(1);

/// A parsed connection string.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Endpoint {
    UdpIn(SocketAddr),
    UdpOut(SocketAddr),
    TcpIn(SocketAddr),
    TcpOut(String),
    Serial { port: String, baud: u32 },
}

#[derive(Debug, thiserror::Error)]
pub enum ConnectionError {
    #[error("bad connection string {0:?}: expected udpin:HOST:PORT, udpout:HOST:PORT, tcpin:HOST:PORT, tcpout:HOST:PORT or serial:PORT:BAUD")]
    Syntax(String),
    #[error("bad address in {text:?}: {reason}")]
    Address { text: String, reason: String },
    #[error("cannot open {endpoint}: {source}")]
    Open { endpoint: String, source: io::Error },
}

impl std::str::FromStr for Endpoint {
    type Err = ConnectionError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (scheme, rest) = s
            .split_once(':')
            .ok_or_else(|| ConnectionError::Syntax(s.to_string()))?;
        let addr = |rest: &str| -> Result<SocketAddr, ConnectionError> {
            use std::net::ToSocketAddrs;
            rest.to_socket_addrs()
                .map_err(|e| ConnectionError::Address {
                    text: s.to_string(),
                    reason: e.to_string(),
                })?
                .next()
                .ok_or_else(|| ConnectionError::Address {
                    text: s.to_string(),
                    reason: "no address".into(),
                })
        };
        match scheme {
            "udpin" => Ok(Endpoint::UdpIn(addr(rest)?)),
            "udpout" | "udp" => Ok(Endpoint::UdpOut(addr(rest)?)),
            "tcpin" => Ok(Endpoint::TcpIn(addr(rest)?)),
            "tcpout" | "tcp" => {
                addr(rest)?;
                Ok(Endpoint::TcpOut(rest.to_string()))
            }
            "serial" => {
                let (port, baud) = rest
                    .rsplit_once(':')
                    .ok_or_else(|| ConnectionError::Syntax(s.to_string()))?;
                let baud = baud.parse().map_err(|_| ConnectionError::Address {
                    text: s.to_string(),
                    reason: format!("baud rate {baud:?} is not a number"),
                })?;
                if port.is_empty() {
                    return Err(ConnectionError::Syntax(s.to_string()));
                }
                Ok(Endpoint::Serial {
                    port: port.to_string(),
                    baud,
                })
            }
            _ => Err(ConnectionError::Syntax(s.to_string())),
        }
    }
}

impl fmt::Display for Endpoint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Endpoint::UdpIn(a) => write!(f, "udpin:{a}"),
            Endpoint::UdpOut(a) => write!(f, "udpout:{a}"),
            Endpoint::TcpIn(a) => write!(f, "tcpin:{a}"),
            Endpoint::TcpOut(a) => write!(f, "tcpout:{a}"),
            Endpoint::Serial { port, baud } => write!(f, "serial:{port}:{baud}"),
        }
    }
}

impl Endpoint {
    /// Datagram transports deliver whole frames per read; stream transports may split them.
    pub fn is_datagram(&self) -> bool {
        matches!(self, Endpoint::UdpIn(_) | Endpoint::UdpOut(_))
    }
}

/// Bytes received on one link.
#[derive(Debug)]
pub struct Inbound {
    pub link: usize,
    /// Receive time, µs since the Unix epoch (the tlog stamp and the pipeline's `rx_us`).
    pub rx_us: u64,
    /// Monotonic receive instant (latency measurement).
    pub rx_at: std::time::Instant,
    pub data: Vec<u8>,
}

/// Why a frame was not sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SendOutcome {
    Sent,
    /// No peer yet (udpin before the first datagram, tcp not connected).
    NoPeer,
    /// Socket buffer or writer queue full, or a socket error: dropped.
    Dropped,
}

/// The sending half of a link.
#[derive(Debug, Clone)]
pub enum LinkTx {
    Udp {
        socket: Arc<UdpSocket>,
        /// Fixed (udpout) or learned from the last datagram received (udpin).
        peer: Arc<Mutex<Option<SocketAddr>>>,
    },
    Stream(mpsc::Sender<Vec<u8>>),
}

impl LinkTx {
    pub fn send(&self, frame: &[u8]) -> SendOutcome {
        match self {
            LinkTx::Udp { socket, peer } => {
                let Some(to) = peer.lock().ok().and_then(|p| *p) else {
                    return SendOutcome::NoPeer;
                };
                match socket.try_send_to(frame, to) {
                    Ok(_) => SendOutcome::Sent,
                    Err(e) => {
                        tracing::debug!("send to {to} failed: {e}");
                        SendOutcome::Dropped
                    }
                }
            }
            LinkTx::Stream(tx) => match tx.try_send(frame.to_vec()) {
                Ok(()) => SendOutcome::Sent,
                Err(mpsc::error::TrySendError::Full(_)) => SendOutcome::Dropped,
                Err(mpsc::error::TrySendError::Closed(_)) => SendOutcome::NoPeer,
            },
        }
    }
}

/// An open link: its sending half and where it is bound (UDP/TCP listeners; port 0 resolved).
#[derive(Debug)]
pub struct Link {
    pub endpoint: Endpoint,
    pub local_addr: Option<SocketAddr>,
    pub tx: LinkTx,
}

fn now_unix_us() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64)
}

fn inbound(link: usize, data: Vec<u8>) -> Inbound {
    Inbound {
        link,
        rx_us: now_unix_us(),
        rx_at: std::time::Instant::now(),
        data,
    }
}

/// Open `endpoint` as link number `link`, spawning its reader (and writer) tasks, which feed `sink`.
pub async fn open(
    endpoint: &Endpoint,
    link: usize,
    sink: mpsc::Sender<Inbound>,
) -> Result<Link, ConnectionError> {
    let open_err = |source| ConnectionError::Open {
        endpoint: endpoint.to_string(),
        source,
    };
    match endpoint {
        Endpoint::UdpIn(bind) => {
            let socket = Arc::new(UdpSocket::bind(bind).await.map_err(open_err)?);
            udp_link(endpoint, link, socket, None, sink)
        }
        Endpoint::UdpOut(to) => {
            let any: SocketAddr = if to.is_ipv4() {
                ([0, 0, 0, 0], 0).into()
            } else {
                (std::net::Ipv6Addr::UNSPECIFIED, 0).into()
            };
            let socket = Arc::new(UdpSocket::bind(any).await.map_err(open_err)?);
            udp_link(endpoint, link, socket, Some(*to), sink)
        }
        Endpoint::TcpOut(addr) => {
            let (tx, rx) = mpsc::channel(WRITE_QUEUE);
            tokio::spawn(tcp_out(addr.clone(), link, sink, rx));
            Ok(Link {
                endpoint: endpoint.clone(),
                local_addr: None,
                tx: LinkTx::Stream(tx),
            })
        }
        Endpoint::TcpIn(bind) => {
            let listener = TcpListener::bind(bind).await.map_err(open_err)?;
            let local_addr = listener.local_addr().ok();
            let (tx, rx) = mpsc::channel(WRITE_QUEUE);
            tokio::spawn(tcp_in(listener, link, sink, rx));
            Ok(Link {
                endpoint: endpoint.clone(),
                local_addr,
                tx: LinkTx::Stream(tx),
            })
        }
        Endpoint::Serial { port, baud } => {
            let serial = serialport::new(port.as_str(), *baud)
                .timeout(Duration::from_millis(100))
                .open()
                .map_err(|e| open_err(io::Error::other(e.to_string())))?;
            let (tx, rx) = mpsc::channel(WRITE_QUEUE);
            serial_threads(serial, port.clone(), link, sink, rx).map_err(open_err)?;
            Ok(Link {
                endpoint: endpoint.clone(),
                local_addr: None,
                tx: LinkTx::Stream(tx),
            })
        }
    }
}

fn udp_link(
    endpoint: &Endpoint,
    link: usize,
    socket: Arc<UdpSocket>,
    fixed_peer: Option<SocketAddr>,
    sink: mpsc::Sender<Inbound>,
) -> Result<Link, ConnectionError> {
    let local_addr = socket.local_addr().ok();
    let peer = Arc::new(Mutex::new(fixed_peer));
    let learn = fixed_peer.is_none();
    let (rx_socket, rx_peer) = (socket.clone(), peer.clone());
    let name = endpoint.to_string();
    tokio::spawn(async move {
        let mut buf = vec![0_u8; MAX_DATAGRAM];
        loop {
            match rx_socket.recv_from(&mut buf).await {
                Ok((n, from)) => {
                    if learn {
                        if let Ok(mut p) = rx_peer.lock() {
                            if *p != Some(from) {
                                tracing::info!("{name}: peer is {from}");
                                *p = Some(from);
                            }
                        }
                    }
                    if sink.send(inbound(link, buf[..n].to_vec())).await.is_err() {
                        return;
                    }
                }
                // ICMP port unreachable after sending to a closed port shows up here: not fatal.
                Err(e) => {
                    tracing::debug!("{name}: receive error {e}");
                    tokio::time::sleep(Duration::from_millis(10)).await;
                }
            }
        }
    });
    Ok(Link {
        endpoint: endpoint.clone(),
        local_addr,
        tx: LinkTx::Udp { socket, peer },
    })
}

/// Pump one TCP connection until it closes: reads go to `sink`, `outgoing` is written.
/// Returns false when the session has gone (stop for good).
async fn pump_tcp(
    stream: TcpStream,
    link: usize,
    sink: &mpsc::Sender<Inbound>,
    outgoing: &mut mpsc::Receiver<Vec<u8>>,
) -> bool {
    let _ = stream.set_nodelay(true);
    let (mut rd, mut wr) = stream.into_split();
    let mut buf = vec![0_u8; MAX_DATAGRAM];
    loop {
        tokio::select! {
            r = rd.read(&mut buf) => match r {
                Ok(0) | Err(_) => return true,
                Ok(n) => {
                    if sink.send(inbound(link, buf[..n].to_vec())).await.is_err() {
                        return false;
                    }
                }
            },
            frame = outgoing.recv() => match frame {
                Some(f) => {
                    if wr.write_all(&f).await.is_err() {
                        return true;
                    }
                }
                None => return false,
            },
        }
    }
}

async fn tcp_out(
    addr: String,
    link: usize,
    sink: mpsc::Sender<Inbound>,
    mut outgoing: mpsc::Receiver<Vec<u8>>,
) {
    let mut warned = false;
    loop {
        match TcpStream::connect(&addr).await {
            Ok(stream) => {
                tracing::info!("tcpout:{addr}: connected");
                warned = false;
                if !pump_tcp(stream, link, &sink, &mut outgoing).await {
                    return;
                }
                tracing::warn!("tcpout:{addr}: connection closed, reconnecting");
            }
            Err(e) if !warned => {
                tracing::warn!("tcpout:{addr}: cannot connect ({e}), retrying every second");
                warned = true;
            }
            Err(_) => {}
        }
        // Frames queued while disconnected are stale: drop them.
        while outgoing.try_recv().is_ok() {}
        if sink.is_closed() {
            return;
        }
        tokio::time::sleep(RECONNECT).await;
    }
}

async fn tcp_in(
    listener: TcpListener,
    link: usize,
    sink: mpsc::Sender<Inbound>,
    mut outgoing: mpsc::Receiver<Vec<u8>>,
) {
    loop {
        tokio::select! {
            accepted = listener.accept() => match accepted {
                Ok((stream, from)) => {
                    tracing::info!("tcpin: client {from} connected");
                    if !pump_tcp(stream, link, &sink, &mut outgoing).await {
                        return;
                    }
                    tracing::info!("tcpin: client {from} gone");
                }
                Err(e) => {
                    tracing::warn!("tcpin: accept failed: {e}");
                    tokio::time::sleep(RECONNECT).await;
                }
            },
            // No client: drop what the session sends.
            frame = outgoing.recv() => if frame.is_none() { return },
        }
    }
}

/// Serial ports are blocking: one thread reads, one writes.
fn serial_threads(
    port: Box<dyn serialport::SerialPort>,
    name: String,
    link: usize,
    sink: mpsc::Sender<Inbound>,
    mut outgoing: mpsc::Receiver<Vec<u8>>,
) -> io::Result<()> {
    let mut reader = port
        .try_clone()
        .map_err(|e| io::Error::other(e.to_string()))?;
    let mut writer = port;
    let rname = name.clone();
    std::thread::Builder::new()
        .name("mavins-serial-rx".into())
        .spawn(move || {
            let mut buf = vec![0_u8; 4096];
            loop {
                match reader.read(&mut buf) {
                    Ok(0) => {}
                    Ok(n) => {
                        if sink
                            .blocking_send(inbound(link, buf[..n].to_vec()))
                            .is_err()
                        {
                            return;
                        }
                    }
                    Err(e) if e.kind() == io::ErrorKind::TimedOut => {
                        if sink.is_closed() {
                            return;
                        }
                    }
                    Err(e) => {
                        tracing::warn!("serial {rname}: read error {e}");
                        std::thread::sleep(RECONNECT);
                    }
                }
            }
        })?;
    std::thread::Builder::new()
        .name("mavins-serial-tx".into())
        .spawn(move || {
            while let Some(frame) = outgoing.blocking_recv() {
                if let Err(e) = writer.write_all(&frame) {
                    tracing::warn!("serial {name}: write error {e}");
                }
            }
        })?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn connection_strings_parse_as_mavproxy_spells_them() {
        let p = |s: &str| s.parse::<Endpoint>();
        assert_eq!(
            p("udpin:0.0.0.0:14551").ok(),
            Some(Endpoint::UdpIn(([0, 0, 0, 0], 14551).into()))
        );
        assert_eq!(
            p("udp:127.0.0.1:14550").ok(),
            Some(Endpoint::UdpOut(([127, 0, 0, 1], 14550).into()))
        );
        assert_eq!(
            p("tcpout:127.0.0.1:5760").ok(),
            Some(Endpoint::TcpOut("127.0.0.1:5760".into()))
        );
        assert_eq!(
            p("serial:/dev/ttyACM0:115200").ok(),
            Some(Endpoint::Serial {
                port: "/dev/ttyACM0".into(),
                baud: 115_200
            })
        );
        assert!(p("serial:/dev/ttyACM0:fast").is_err());
        assert!(p("udpin:nowhere").is_err());
        assert!(p("bogus:1.2.3.4:5").is_err());
        assert!(p("14550").is_err());
        assert_eq!(
            p("udpout:127.0.0.1:14550").map(|e| e.to_string()).ok(),
            Some("udpout:127.0.0.1:14550".to_string())
        );
    }
}
