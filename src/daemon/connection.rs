//! Connection strings and transports.
//!
//! Connection strings are spelled as rust-mavlink and MAVProxy spell them:
//!
//! | string | meaning |
//! |---|---|
//! | `udpin:0.0.0.0:14551` | listen on a UDP port; replies go to the peer the session names (the source of the locked autopilot; on a ground-station link, the last sender of a valid frame) |
//! | `udpout:127.0.0.1:14550` | send to a UDP address (from an ephemeral local port); replies come back on it |
//! | `tcpout:127.0.0.1:5760` | connect to a TCP server (reconnects every second when it drops) |
//! | `tcpin:0.0.0.0:5762` | accept TCP clients, every one read; replies go to the client the session names, or to all |
//! | `serial:/dev/ttyACM0:115200` | a serial port at a baud rate (8N1, no flow control) |
//!
//! `udp:` is accepted as MAVProxy's `--out udp:` spelling, i.e. `udpout:`.
//!
//! Every link has a reader task that hands the received bytes (one datagram, or what a stream read
//! returned) with their receive time and [`Source`] to the session over one channel; frames are
//! cut out there (`framing`). Output frames are queued on the [`Link`] ([`Link::queue`]) and sent
//! together when the session has handled what it received ([`Link::flush`]): one datagram (one
//! stream write) per estimate cycle, at most [`MAX_BATCH`] bytes, as MAVLink routers and ArduPilot
//! pack theirs. Every MAVLink parser reads several frames from one datagram, and one send instead
//! of five per cycle means the receiver is woken once: each extra wake-up could preempt the daemon
//! before its next send. Sending never blocks the session: UDP sends are `try_send_to`, stream
//! transports have a writer task behind a bounded queue; a full queue or socket drops the batch
//! and counts its frames.
//!
//! `tcpin` accepts every connection and reads each in its own task, so an idle client cannot
//! stall another: a client that sends nothing for `tcp_idle_timeout_s` is closed, and at most
//! `tcp_max_clients` are kept (a new one evicts the one silent longest). UDP sockets ask the
//! kernel for a [`UDP_RCVBUF`] receive buffer (200 Hz of IMU plus the rest, with bursts).

use std::fmt;
use std::io;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream, UdpSocket};
use tokio::sync::mpsc;

/// Largest UDP datagram we read (MAVLink routers pack several frames per datagram).
pub const MAX_DATAGRAM: usize = 65_536;
/// Largest batch of output frames sent as one datagram or stream write, bytes: the UDP payload of
/// an Ethernet frame (1500 MTU − 20 IPv4 − 8 UDP), so that a batch is never IP-fragmented. Holds
/// a whole estimate cycle (the four estimate messages + ESTIMATOR_STATUS ≈ 700 bytes).
pub const MAX_BATCH: usize = 1472;
/// Batches queued for a stream transport's writer before new ones are dropped.
const WRITE_QUEUE: usize = 1024;
/// Wait between reconnection attempts of `tcpout`, and after a serial error.
const RECONNECT: Duration = Duration::from_secs(1);
/// UDP receive buffer asked of the kernel: 1 s of a 200 Hz IMU stream and everything else an
/// autopilot sends (≈ 600 frames/s × ≤ 300 B incl. kernel overhead ≈ 0.2 MB), × 2 for bursts.
pub const UDP_RCVBUF: usize = 512 * 1024;

/// `tcpin` limits (from `[daemon]`).
#[derive(Debug, Clone, Copy)]
pub struct TcpLimits {
    /// A client silent for this long is closed.
    pub idle_timeout: Duration,
    /// Clients kept at once.
    pub max_clients: usize,
}

impl Default for TcpLimits {
    fn default() -> Self {
        Self {
            idle_timeout: Duration::from_secs(10),
            max_clients: 8,
        }
    }
}

/// Who sent the bytes, on one link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Source {
    /// A link with one fixed peer (udpout, tcpout, serial).
    Fixed,
    /// A udpin datagram's sender.
    Addr(SocketAddr),
    /// A tcpin client, numbered from 1 in order of connection.
    Client(u64),
}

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
            "udpout" | "udp" => {
                let to = addr(rest)?;
                if to.port() == 0 {
                    return Err(ConnectionError::Address {
                        text: s.to_string(),
                        reason: "port 0: nothing can be sent to it".into(),
                    });
                }
                Ok(Endpoint::UdpOut(to))
            }
            "tcpin" => Ok(Endpoint::TcpIn(addr(rest)?)),
            "tcpout" | "tcp" => {
                addr(rest)?;
                Ok(Endpoint::TcpOut(rest.to_string()))
            }
            "serial" => {
                let (port, baud) = rest
                    .rsplit_once(':')
                    .ok_or_else(|| ConnectionError::Syntax(s.to_string()))?;
                let baud: u32 = baud.parse().map_err(|_| ConnectionError::Address {
                    text: s.to_string(),
                    reason: format!("baud rate {baud:?} is not a number"),
                })?;
                if baud == 0 {
                    return Err(ConnectionError::Address {
                        text: s.to_string(),
                        reason: "baud rate 0".into(),
                    });
                }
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

    /// Who sent a datagram received from `from` on this endpoint: the one fixed peer of a
    /// `udpout` link, otherwise the address itself (a `udpin` link answers whoever wrote).
    fn udp_source(&self, from: SocketAddr) -> Source {
        match self {
            Endpoint::UdpOut(_) => Source::Fixed,
            _ => Source::Addr(from),
        }
    }
}

/// Bytes received on one link.
#[derive(Debug)]
pub struct Inbound {
    pub link: usize,
    /// Receive time, µs since the Unix epoch (the tlog stamp and the pipeline's `rx_us`).
    pub rx_us: u64,
    /// Monotonic instant the reader got the bytes (latency measurement).
    pub rx_at: std::time::Instant,
    /// When the kernel queued them, on the same clock: its UDP receive stamp
    /// (`stamp`, `SO_TIMESTAMPNS`), `rx_at` where there is none (streams, serial).
    pub arrived: std::time::Instant,
    pub source: Source,
    pub data: Vec<u8>,
    /// The source has gone (a tcpin client closed or dropped): `data` is empty.
    pub closed: bool,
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
        /// Fixed (udpout) or named by the session (udpin).
        peer: Arc<Mutex<Option<SocketAddr>>>,
    },
    Stream(mpsc::Sender<Vec<u8>>),
    /// tcpin: every connected client; frames go to the named one, or to all when none is named.
    Clients(Arc<Mutex<Clients>>),
}

/// The connected tcpin clients.
#[derive(Debug, Default)]
pub struct Clients {
    next_id: u64,
    by_id: std::collections::BTreeMap<u64, Client>,
    peer: Option<u64>,
    /// Once a peer has been named, frames go to it only (none while it is gone).
    named: bool,
}

#[derive(Debug)]
struct Client {
    tx: mpsc::Sender<Vec<u8>>,
    last_rx: std::time::Instant,
    reader: tokio::task::AbortHandle,
}

impl LinkTx {
    /// Name the peer replies go to (udpin address, tcpin client); ignored on fixed links.
    pub fn set_peer(&self, source: Source) {
        match (self, source) {
            (LinkTx::Udp { peer, .. }, Source::Addr(a)) => {
                if let Ok(mut p) = peer.lock() {
                    *p = Some(a);
                }
            }
            (LinkTx::Clients(c), Source::Client(id)) => {
                if let Ok(mut c) = c.lock() {
                    c.peer = Some(id);
                    c.named = true;
                }
            }
            _ => {}
        }
    }

    /// The peer replies go to now (udp links), for logs and tests.
    pub fn udp_peer(&self) -> Option<SocketAddr> {
        match self {
            LinkTx::Udp { peer, .. } => peer.lock().ok().and_then(|p| *p),
            _ => None,
        }
    }

    /// Send to one source of this link: a udpin sender, a tcpin client (fixed links: their peer).
    /// One link may carry several vehicles, each answered at its own source.
    pub fn send_to(&self, frame: &[u8], source: Source) -> SendOutcome {
        match (self, source) {
            (LinkTx::Udp { socket, .. }, Source::Addr(to)) => match socket.try_send_to(frame, to) {
                Ok(_) => SendOutcome::Sent,
                Err(e) => {
                    tracing::debug!("send to {to} failed: {e}");
                    SendOutcome::Dropped
                }
            },
            (LinkTx::Clients(clients), Source::Client(id)) => {
                let Ok(c) = clients.lock() else {
                    return SendOutcome::NoPeer;
                };
                match c.by_id.get(&id) {
                    None => SendOutcome::NoPeer,
                    Some(client) => match client.tx.try_send(frame.to_vec()) {
                        Ok(()) => SendOutcome::Sent,
                        Err(_) => SendOutcome::Dropped,
                    },
                }
            }
            _ => self.send(frame),
        }
    }

    pub fn send(&self, frame: &[u8]) -> SendOutcome {
        match self {
            LinkTx::Clients(clients) => {
                let Ok(c) = clients.lock() else {
                    return SendOutcome::NoPeer;
                };
                let mut outcome = SendOutcome::NoPeer;
                if c.named && c.peer.is_none() {
                    return outcome;
                }
                for (id, client) in &c.by_id {
                    if c.peer.is_some_and(|p| p != *id) {
                        continue;
                    }
                    outcome = match client.tx.try_send(frame.to_vec()) {
                        Ok(()) if outcome != SendOutcome::Dropped => SendOutcome::Sent,
                        Ok(()) => outcome,
                        Err(_) => SendOutcome::Dropped,
                    };
                }
                outcome
            }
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
    /// Frames queued by [`Link::queue`] since the last [`Link::flush`], back to back, per
    /// destination (`None`: the link's peer; `Some`: one source behind it, e.g. one of several
    /// vehicles on an autopilot `udpin`). A handful at most: one per vehicle on the link.
    batches: Vec<Batch>,
}

/// Frames for one destination of a link, sent as one datagram (one stream write).
#[derive(Debug)]
struct Batch {
    to: Option<Source>,
    bytes: Vec<u8>,
    frames: u64,
}

impl Batch {
    /// Send the batch (emptied); returns the frames dropped.
    fn send(&mut self, tx: &LinkTx) -> u64 {
        if self.bytes.is_empty() {
            return 0;
        }
        let n = std::mem::take(&mut self.frames);
        let outcome = match self.to {
            Some(source) => tx.send_to(&self.bytes, source),
            None => tx.send(&self.bytes),
        };
        self.bytes.clear();
        if outcome == SendOutcome::Dropped {
            n
        } else {
            0
        }
    }
}

impl Link {
    fn new(endpoint: &Endpoint, local_addr: Option<SocketAddr>, tx: LinkTx) -> Self {
        Self {
            endpoint: endpoint.clone(),
            local_addr,
            tx,
            batches: Vec::new(),
        }
    }

    /// Add `frame` to the batch for `to` (`None`: the link's peer) that [`Link::flush`] sends; a
    /// full batch is sent first. Returns the frames dropped by that send (socket buffer or
    /// writer queue full).
    pub fn queue(&mut self, frame: &[u8], to: Option<Source>) -> u64 {
        let i = match self.batches.iter().position(|b| b.to == to) {
            Some(i) => i,
            None => {
                self.batches.push(Batch {
                    to,
                    bytes: Vec::with_capacity(MAX_BATCH),
                    frames: 0,
                });
                self.batches.len() - 1
            }
        };
        let b = &mut self.batches[i];
        let dropped = if !b.bytes.is_empty() && b.bytes.len() + frame.len() > MAX_BATCH {
            b.send(&self.tx)
        } else {
            0
        };
        b.bytes.extend_from_slice(frame);
        b.frames += 1;
        dropped
    }

    /// Send the queued frames, one datagram (one write on a stream) per destination; returns the
    /// frames dropped. The destinations seen stay (a handful), their buffers reused.
    pub fn flush(&mut self) -> u64 {
        let tx = &self.tx;
        self.batches.iter_mut().map(|b| b.send(tx)).sum()
    }

    /// A datagram already queued on this link's UDP socket (link number `link`), read at once,
    /// past the runtime and the reader task, as that task would have handed it over; `None` when
    /// nothing is queued, on error (left to the reader task, which sees it again) or when the
    /// link is not UDP. For busy polling (`spin`): one `recvmsg` per look instead of the
    /// runtime's `epoll_wait` and then the reader's `recvmsg`.
    #[cfg(target_os = "linux")]
    pub fn try_recv_now(&self, link: usize, buf: &mut [u8]) -> Option<Inbound> {
        use std::os::fd::AsRawFd;
        let LinkTx::Udp { socket, .. } = &self.tx else {
            return None;
        };
        let (n, from, kernel) = super::stamp::recv_from(socket.as_raw_fd(), buf, true).ok()?;
        let source = self.endpoint.udp_source(from);
        Some(stamped_inbound(link, source, buf[..n].to_vec(), kernel))
    }

    #[cfg(not(target_os = "linux"))]
    pub fn try_recv_now(&self, _link: usize, _buf: &mut [u8]) -> Option<Inbound> {
        None
    }
}

fn now_unix_us() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64)
}

fn inbound(link: usize, source: Source, data: Vec<u8>) -> Inbound {
    stamped_inbound(link, source, data, None)
}

/// Bytes received, with the kernel's arrival stamp when there is one.
fn stamped_inbound(
    link: usize,
    source: Source,
    data: Vec<u8>,
    kernel: Option<std::time::SystemTime>,
) -> Inbound {
    let rx_at = std::time::Instant::now();
    Inbound {
        link,
        rx_us: now_unix_us(),
        rx_at,
        arrived: super::stamp::arrival_instant(kernel, rx_at),
        source,
        data,
        closed: false,
    }
}

/// Receive one datagram with its kernel arrival stamp (Linux; elsewhere none).
async fn recv_stamped(
    socket: &UdpSocket,
    buf: &mut [u8],
) -> io::Result<(usize, SocketAddr, Option<std::time::SystemTime>)> {
    #[cfg(target_os = "linux")]
    {
        use std::os::fd::AsRawFd;
        let fd = socket.as_raw_fd();
        socket
            .async_io(tokio::io::Interest::READABLE, || {
                super::stamp::recv_from(fd, buf, true)
            })
            .await
    }
    #[cfg(not(target_os = "linux"))]
    {
        let (n, from) = socket.recv_from(buf).await?;
        Ok((n, from, None))
    }
}

/// Open `endpoint` as link number `link`, spawning its reader (and writer) tasks, which feed `sink`.
pub async fn open(
    endpoint: &Endpoint,
    link: usize,
    sink: mpsc::Sender<Inbound>,
    tcp: TcpLimits,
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
            Ok(Link::new(endpoint, None, LinkTx::Stream(tx)))
        }
        Endpoint::TcpIn(bind) => {
            let listener = TcpListener::bind(bind).await.map_err(open_err)?;
            let local_addr = listener.local_addr().ok();
            let clients = Arc::new(Mutex::new(Clients::default()));
            tokio::spawn(tcp_in(listener, link, sink, clients.clone(), tcp));
            Ok(Link::new(endpoint, local_addr, LinkTx::Clients(clients)))
        }
        Endpoint::Serial { port, baud } => {
            let serial = serialport::new(port.as_str(), *baud)
                .timeout(Duration::from_millis(100))
                .open()
                .map_err(|e| open_err(io::Error::other(e.to_string())))?;
            let (tx, rx) = mpsc::channel(WRITE_QUEUE);
            serial_threads(serial, port.clone(), link, sink, rx).map_err(open_err)?;
            Ok(Link::new(endpoint, None, LinkTx::Stream(tx)))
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
    set_recv_buffer(&socket, UDP_RCVBUF);
    #[cfg(target_os = "linux")]
    if !super::stamp::enable(std::os::fd::AsRawFd::as_raw_fd(&*socket)) {
        tracing::debug!("{endpoint}: no kernel receive timestamps (SO_TIMESTAMPNS refused)");
    }
    let peer = Arc::new(Mutex::new(fixed_peer));
    let rx_endpoint = endpoint.clone();
    let rx_socket = socket.clone();
    let name = endpoint.to_string();
    tokio::spawn(async move {
        let mut buf = vec![0_u8; MAX_DATAGRAM];
        loop {
            match recv_stamped(&rx_socket, &mut buf).await {
                Ok((n, from, kernel)) => {
                    let source = rx_endpoint.udp_source(from);
                    // The session was waiting for this datagram (nothing queued before it).
                    let idle = sink.capacity() == sink.max_capacity();
                    if sink
                        .send(stamped_inbound(link, source, buf[..n].to_vec(), kernel))
                        .await
                        .is_err()
                    {
                        return;
                    }
                    if idle {
                        // Let the session handle it (and send its output) before this task
                        // reads again: that read is a system call that finds the socket empty.
                        // In a flood the queue is not empty and the reader keeps reading.
                        tokio::task::yield_now().await;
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
    Ok(Link::new(
        endpoint,
        local_addr,
        LinkTx::Udp { socket, peer },
    ))
}

/// Ask the kernel for a larger receive buffer (it may cap it at `net.core.rmem_max`).
fn set_recv_buffer(socket: &UdpSocket, bytes: usize) {
    if let Err(e) = socket2::SockRef::from(socket).set_recv_buffer_size(bytes) {
        tracing::debug!("cannot set the UDP receive buffer to {bytes} B: {e}");
    }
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
                    if sink.send(inbound(link, Source::Fixed, buf[..n].to_vec())).await.is_err() {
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

/// Tell the session a tcpin client has gone (its partial frame is dropped).
async fn client_closed(link: usize, id: u64, sink: &mpsc::Sender<Inbound>) {
    let mut c = inbound(link, Source::Client(id), Vec::new());
    c.closed = true;
    let _ = sink.send(c).await;
}

/// Register a new tcpin client (evicting the one silent longest when full) and start its
/// reader; returns its id and write queue, the client evicted, and how many are connected.
fn admit_client(
    clients: &Arc<Mutex<Clients>>,
    rd: tokio::net::tcp::OwnedReadHalf,
    link: usize,
    sink: &mpsc::Sender<Inbound>,
    limits: TcpLimits,
) -> Option<Admitted> {
    let (tx, rx) = mpsc::channel(WRITE_QUEUE);
    let mut table = clients.lock().ok()?;
    table.next_id += 1;
    let id = table.next_id;
    let mut evicted = None;
    if table.by_id.len() >= limits.max_clients.max(1) {
        if let Some((&old, _)) = table.by_id.iter().min_by_key(|(_, c)| c.last_rx) {
            if let Some(c) = table.by_id.remove(&old) {
                c.reader.abort();
                if table.peer == Some(old) {
                    table.peer = None;
                }
            }
            evicted = Some(old);
        }
    }
    let reader = tokio::spawn(tcp_client_reader(
        rd,
        link,
        id,
        sink.clone(),
        clients.clone(),
        limits.idle_timeout,
    ));
    table.by_id.insert(
        id,
        Client {
            tx,
            last_rx: std::time::Instant::now(),
            reader: reader.abort_handle(),
        },
    );
    Some(Admitted {
        id,
        rx,
        evicted,
        connected: table.by_id.len(),
    })
}

/// A client just registered by [`admit_client`].
struct Admitted {
    id: u64,
    rx: mpsc::Receiver<Vec<u8>>,
    evicted: Option<u64>,
    connected: usize,
}

/// Accept every client; each is read by its own task and written by another.
async fn tcp_in(
    listener: TcpListener,
    link: usize,
    sink: mpsc::Sender<Inbound>,
    clients: Arc<Mutex<Clients>>,
    limits: TcpLimits,
) {
    loop {
        let (stream, from) = match listener.accept().await {
            Ok(a) => a,
            Err(e) => {
                tracing::warn!("tcpin: accept failed: {e}");
                tokio::time::sleep(Duration::from_millis(100)).await;
                continue;
            }
        };
        if sink.is_closed() {
            return;
        }
        let _ = stream.set_nodelay(true);
        let (rd, wr) = stream.into_split();
        let Some(Admitted {
            id,
            rx,
            evicted,
            connected: n,
        }) = admit_client(&clients, rd, link, &sink, limits)
        else {
            return;
        };
        tokio::spawn(tcp_client_writer(wr, rx));
        tracing::info!("tcpin: client {id} ({from}) connected, {n} connected");
        if let Some(old) = evicted {
            tracing::warn!(
                "tcpin: {} clients already: closed client {old}, silent the longest",
                limits.max_clients
            );
            client_closed(link, old, &sink).await;
        }
    }
}

async fn tcp_client_reader(
    mut rd: tokio::net::tcp::OwnedReadHalf,
    link: usize,
    id: u64,
    sink: mpsc::Sender<Inbound>,
    clients: Arc<Mutex<Clients>>,
    idle: Duration,
) {
    let mut buf = vec![0_u8; MAX_DATAGRAM];
    let why = loop {
        match tokio::time::timeout(idle, rd.read(&mut buf)).await {
            Err(_) => break format!("silent for {:.0} s, closed", idle.as_secs_f64()),
            Ok(Ok(0)) => break "gone".to_string(),
            Ok(Err(e)) => break format!("gone ({e})"),
            Ok(Ok(n)) => {
                if let Ok(mut t) = clients.lock() {
                    if let Some(c) = t.by_id.get_mut(&id) {
                        c.last_rx = std::time::Instant::now();
                    }
                }
                if sink
                    .send(inbound(link, Source::Client(id), buf[..n].to_vec()))
                    .await
                    .is_err()
                {
                    return;
                }
            }
        }
    };
    if let Ok(mut t) = clients.lock() {
        t.by_id.remove(&id);
        if t.peer == Some(id) {
            t.peer = None;
        }
    }
    tracing::info!("tcpin: client {id} {why}");
    client_closed(link, id, &sink).await;
}

async fn tcp_client_writer(
    mut wr: tokio::net::tcp::OwnedWriteHalf,
    mut rx: mpsc::Receiver<Vec<u8>>,
) {
    while let Some(f) = rx.recv().await {
        if wr.write_all(&f).await.is_err() {
            return;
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
                            .blocking_send(inbound(link, Source::Fixed, buf[..n].to_vec()))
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
