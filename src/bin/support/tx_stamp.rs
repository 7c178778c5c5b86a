//! Kernel transmit stamps of the datagrams a UDP socket sends (`SO_TIMESTAMPING` with
//! `SOF_TIMESTAMPING_TX_SOFTWARE`, Linux Documentation/networking/timestamping.rst): the
//! moment the device took the datagram, read back from the socket's error queue. On loopback
//! the device is `lo`, whose transmit (drivers/net/loopback.c, `loopback_xmit`: the stamp,
//! then `__netif_rx`) hands the datagram straight to the receive path, so the stamp is when
//! the datagram entered the receiver's side of the kernel, about 2 µs before the receiving
//! socket's own `SO_TIMESTAMPNS` stamp on this machine. The stamps are `CLOCK_REALTIME`, the
//! clock of `SO_TIMESTAMPNS`, so the two subtract directly.
//!
//! With `SOF_TIMESTAMPING_OPT_ID` each stamp carries the number of the send it belongs to
//! (0 for the first datagram after stamping was turned on), so a late or missing stamp cannot
//! be matched to the wrong datagram.

use std::io;
use std::time::{Duration, SystemTime};

/// Turn transmit stamps on for `fd` (numbered from 0 at the next send).
pub fn enable(fd: std::os::fd::RawFd) -> io::Result<()> {
    let flags = (libc::SOF_TIMESTAMPING_TX_SOFTWARE
        | libc::SOF_TIMESTAMPING_SOFTWARE
        | libc::SOF_TIMESTAMPING_OPT_TSONLY
        | libc::SOF_TIMESTAMPING_OPT_ID) as libc::c_int;
    mavins::daemon::stamp::set_socket_option(fd, libc::SO_TIMESTAMPING, flags)
}

/// Every transmit stamp queued on `fd` now, as (send number, stamp); never waits.
pub fn drain(fd: std::os::fd::RawFd, into: &mut Vec<(u32, SystemTime)>) {
    loop {
        // Room for SCM_TIMESTAMPING (three timespecs) and IP_RECVERR (sock_extended_err and
        // an address), with their headers, aligned.
        let mut control = [0_u64; 32];
        let mut data = [0_u8; 64];
        let mut iov = libc::iovec {
            iov_base: data.as_mut_ptr().cast(),
            iov_len: data.len(),
        };
        // SAFETY: all-zero is a valid msghdr; the pointers are set below.
        let mut msg: libc::msghdr = unsafe { std::mem::zeroed() };
        msg.msg_iov = &mut iov;
        msg.msg_iovlen = 1;
        msg.msg_control = control.as_mut_ptr().cast();
        msg.msg_controllen = std::mem::size_of_val(&control) as _;
        // SAFETY: `msg` points at live locals (`iov` → `data`, `control`) with their lengths.
        let n = unsafe { libc::recvmsg(fd, &mut msg, libc::MSG_ERRQUEUE | libc::MSG_DONTWAIT) };
        if n < 0 {
            return;
        }
        let (mut id, mut stamp) = (None, None);
        // SAFETY: CMSG_FIRSTHDR / CMSG_NXTHDR walk the control buffer the kernel filled, within
        // `msg.msg_controllen`; SCM_TIMESTAMPING holds three timespecs (the first: software),
        // IP_RECVERR / IPV6_RECVERR a sock_extended_err; both read unaligned.
        unsafe {
            let mut c = libc::CMSG_FIRSTHDR(&msg);
            while !c.is_null() {
                let (level, kind) = ((*c).cmsg_level, (*c).cmsg_type);
                if level == libc::SOL_SOCKET && kind == libc::SCM_TIMESTAMPING {
                    let ts: libc::timespec = std::ptr::read_unaligned(libc::CMSG_DATA(c).cast());
                    stamp = u64::try_from(ts.tv_sec).ok().and_then(|s| {
                        SystemTime::UNIX_EPOCH
                            .checked_add(Duration::new(s, u32::try_from(ts.tv_nsec).ok()?))
                    });
                } else if (level == libc::SOL_IP && kind == libc::IP_RECVERR)
                    || (level == libc::SOL_IPV6 && kind == libc::IPV6_RECVERR)
                {
                    let e: libc::sock_extended_err =
                        std::ptr::read_unaligned(libc::CMSG_DATA(c).cast());
                    if e.ee_origin == libc::SO_EE_ORIGIN_TIMESTAMPING {
                        id = Some(e.ee_data);
                    }
                }
                c = libc::CMSG_NXTHDR(&msg, c);
            }
        }
        if let (Some(id), Some(stamp)) = (id, stamp) {
            into.push((id, stamp));
        }
    }
}
