//! Kernel receive timestamps of UDP datagrams (`SO_TIMESTAMPNS`, socket(7)): the moment the
//! kernel queued a datagram on the socket, before any process was woken for it. The daemon's
//! receive → send latency starts there, so that it includes the wake-up of the daemon itself
//! (the part a process's own clock reading after `recv` cannot see). The `daemon_latency`
//! benchmark reads the same stamp on its ground-station socket, which leaves its own wake-up out.
//!
//! The stamp is `CLOCK_REALTIME`; [`arrival_instant`] maps it onto the monotonic clock at once
//! (one reading of each clock) so that a later clock step cannot distort a latency.

use std::io;
use std::net::SocketAddr;
use std::time::{Duration, Instant, SystemTime};

/// Ask the kernel to stamp every datagram received on `fd` (`SO_TIMESTAMPNS`); `false` when refused.
/// The first socket to ask turns stamping on for the whole system a moment later (the kernel does
/// it from a work item); datagrams received before that are stamped when they are read.
#[cfg(target_os = "linux")]
pub fn enable(fd: std::os::fd::RawFd) -> bool {
    set_socket_option(fd, libc::SO_TIMESTAMPNS, 1).is_ok()
}

/// Set the `SOL_SOCKET`-level integer option `name` of `fd` to `value` (setsockopt(2)).
#[cfg(target_os = "linux")]
pub fn set_socket_option(
    fd: std::os::fd::RawFd,
    name: libc::c_int,
    value: libc::c_int,
) -> io::Result<()> {
    // SAFETY: setsockopt(2) reads `size_of::<c_int>()` bytes from `&value`, which lives across
    // the call; an invalid fd only makes the call fail.
    let rc = unsafe {
        libc::setsockopt(
            fd,
            libc::SOL_SOCKET,
            name,
            (&value as *const libc::c_int).cast(),
            std::mem::size_of::<libc::c_int>() as libc::socklen_t,
        )
    };
    if rc == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

#[cfg(not(target_os = "linux"))]
pub fn enable(_fd: i32) -> bool {
    false
}

/// One datagram received on `fd`: its length, sender and kernel arrival stamp (when the socket
/// has [`enable`]d stamps). `nonblocking`: `MSG_DONTWAIT` (a `WouldBlock` error when nothing is
/// queued); otherwise the socket's own mode and receive timeout apply.
#[cfg(target_os = "linux")]
pub fn recv_from(
    fd: std::os::fd::RawFd,
    buf: &mut [u8],
    nonblocking: bool,
) -> io::Result<(usize, SocketAddr, Option<SystemTime>)> {
    // Room for one SCM_TIMESTAMPNS control message (a timespec) and its header, aligned.
    let mut control = [0_u64; 8];
    // SAFETY: all-zero is a valid sockaddr_storage.
    let mut addr: libc::sockaddr_storage = unsafe { std::mem::zeroed() };
    let mut iov = libc::iovec {
        iov_base: buf.as_mut_ptr().cast(),
        iov_len: buf.len(),
    };
    // SAFETY: all-zero is a valid msghdr; the pointers are set below.
    let mut msg: libc::msghdr = unsafe { std::mem::zeroed() };
    msg.msg_name = (&mut addr as *mut libc::sockaddr_storage).cast();
    msg.msg_namelen = std::mem::size_of::<libc::sockaddr_storage>() as libc::socklen_t;
    msg.msg_iov = &mut iov;
    msg.msg_iovlen = 1;
    msg.msg_control = control.as_mut_ptr().cast();
    msg.msg_controllen = std::mem::size_of_val(&control) as _;
    let flags = if nonblocking { libc::MSG_DONTWAIT } else { 0 };
    // SAFETY: every pointer in `msg` refers to a live local (`addr`, `iov` → `buf`, `control`)
    // with the length given beside it; recvmsg(2) writes at most those lengths.
    let n = unsafe { libc::recvmsg(fd, &mut msg, flags) };
    if n < 0 {
        return Err(io::Error::last_os_error());
    }
    let from = sockaddr(&addr).ok_or_else(|| io::Error::other("datagram from a non-IP sender"))?;
    let mut stamp = None;
    // SAFETY: CMSG_FIRSTHDR / CMSG_NXTHDR walk the control buffer the kernel filled, within
    // `msg.msg_controllen`; CMSG_DATA of an SCM_TIMESTAMPNS message holds one timespec, read
    // unaligned.
    unsafe {
        let mut c = libc::CMSG_FIRSTHDR(&msg);
        while !c.is_null() {
            if (*c).cmsg_level == libc::SOL_SOCKET && (*c).cmsg_type == libc::SCM_TIMESTAMPNS {
                let ts: libc::timespec = std::ptr::read_unaligned(libc::CMSG_DATA(c).cast());
                stamp = timespec_time(ts.tv_sec as i64, ts.tv_nsec as i64);
            }
            c = libc::CMSG_NXTHDR(&msg, c);
        }
    }
    Ok((n as usize, from, stamp))
}

/// Without stamps elsewhere: a plain `recvfrom`.
#[cfg(not(target_os = "linux"))]
pub fn recv_from(
    _fd: i32,
    _buf: &mut [u8],
    _nonblocking: bool,
) -> io::Result<(usize, SocketAddr, Option<SystemTime>)> {
    Err(io::Error::new(
        io::ErrorKind::Unsupported,
        "kernel receive timestamps are only read on Linux",
    ))
}

#[cfg(target_os = "linux")]
fn sockaddr(a: &libc::sockaddr_storage) -> Option<SocketAddr> {
    match libc::c_int::from(a.ss_family) {
        libc::AF_INET => {
            // SAFETY: the family says the storage holds a sockaddr_in (smaller, same alignment).
            let v4: &libc::sockaddr_in =
                unsafe { &*(a as *const libc::sockaddr_storage).cast::<libc::sockaddr_in>() };
            Some(SocketAddr::from((
                u32::from_be(v4.sin_addr.s_addr).to_be_bytes(),
                u16::from_be(v4.sin_port),
            )))
        }
        libc::AF_INET6 => {
            // SAFETY: the family says the storage holds a sockaddr_in6.
            let v6: &libc::sockaddr_in6 =
                unsafe { &*(a as *const libc::sockaddr_storage).cast::<libc::sockaddr_in6>() };
            Some(SocketAddr::V6(std::net::SocketAddrV6::new(
                v6.sin6_addr.s6_addr.into(),
                u16::from_be(v6.sin6_port),
                v6.sin6_flowinfo,
                v6.sin6_scope_id,
            )))
        }
        _ => None,
    }
}

fn timespec_time(sec: i64, nsec: i64) -> Option<SystemTime> {
    let sec = u64::try_from(sec).ok()?;
    let nsec = u32::try_from(nsec).ok().filter(|&n| n < 1_000_000_000)?;
    SystemTime::UNIX_EPOCH.checked_add(Duration::new(sec, nsec))
}

/// The kernel's arrival stamp as an [`Instant`]: now, less how long ago the stamp was on the
/// real-time clock (`now` when there is no stamp, or it is in the future after a clock step).
pub fn arrival_instant(stamp: Option<SystemTime>, now: Instant) -> Instant {
    let ago = stamp
        .and_then(|s| SystemTime::now().duration_since(s).ok())
        .unwrap_or(Duration::ZERO);
    now.checked_sub(ago).unwrap_or(now)
}

#[cfg(all(test, target_os = "linux"))]
mod tests {
    use super::*;
    use std::os::fd::AsRawFd;

    #[test]
    fn a_loopback_datagram_carries_its_kernel_arrival_stamp_and_sender() {
        let rx = std::net::UdpSocket::bind("127.0.0.1:0").expect("bind");
        let tx = std::net::UdpSocket::bind("127.0.0.1:0").expect("bind");
        assert!(enable(rx.as_raw_fd()));
        // The kernel turns stamping on from a work item (net_enable_timestamp): until it has
        // run, datagrams are stamped when read. Give it a moment.
        std::thread::sleep(Duration::from_millis(100));
        // Nothing queued yet: a nonblocking receive says so instead of waiting.
        let mut buf = [0_u8; 64];
        let e = recv_from(rx.as_raw_fd(), &mut buf, true).expect_err("empty socket");
        assert_eq!(e.kind(), io::ErrorKind::WouldBlock);
        let before = SystemTime::now();
        tx.send_to(b"stamped", rx.local_addr().expect("addr"))
            .expect("send");
        std::thread::sleep(Duration::from_millis(30));
        let (n, from, stamp) = recv_from(rx.as_raw_fd(), &mut buf, true).expect("datagram");
        let after = SystemTime::now();
        assert_eq!(&buf[..n], b"stamped");
        assert_eq!(from, tx.local_addr().expect("addr"));
        let stamp = stamp.expect("SO_TIMESTAMPNS stamp");
        // Stamped when the kernel queued it (at the send), not when it was read 30 ms later.
        assert!(
            stamp >= before - Duration::from_millis(1),
            "{stamp:?} {before:?}"
        );
        let waited = after.duration_since(stamp).expect("stamp before the read");
        assert!(waited >= Duration::from_millis(29), "{waited:?}");
        let arrived = arrival_instant(Some(stamp), Instant::now());
        assert!(arrived.elapsed() >= Duration::from_millis(29));
    }
}
