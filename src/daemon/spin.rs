//! `mavins run --busy-poll US`: poll for the next input without sleeping, in a window around
//! the moment it is due, so that the daemon is already awake when it arrives.
//!
//! Waking a sleeping process costs tens to hundreds of µs (on a virtual machine the idle vCPU
//! has halted and the host must run it again), which is most of the receive → send latency at
//! 200 Hz. Spinning all the time would remove it, at the cost of a whole core, and under
//! `SCHED_FIFO` a spinning thread is throttled by the kernel for 50 ms of every second (its
//! `sched_rt_runtime_us` share for ordinary tasks), which is worse. The inputs that produce
//! output (the IMU samples of the estimate cycles) are periodic, so the daemon learns their
//! period (median of the last [`INTERVALS`] intervals) and sleeps until `US` before the next
//! one is due, on a precise timer ([`SpinTimer`]: a `timerfd`, ns resolution, where the
//! runtime's own timer has 1 ms), then spins until it comes or `US` after it was due. The cost is
//! about `US` plus the sender's jitter per period: 500 µs of a 5 ms period ≈ 10 % of a core.
//! While it spins, the session reads the autopilot links' UDP sockets itself
//! (`connection::Link::try_recv_now`, a non-blocking `recvmsg` per look), so the datagram is
//! taken by the call that finds it, without the runtime's `epoll_wait` and the reader task.

use std::time::{Duration, Instant};

/// Intervals kept to learn the period of the inputs that produce output.
pub const INTERVALS: usize = 16;
/// Periods longer than this are not predicted (the stream has stalled; spinning would not pay).
const MAX_PERIOD: Duration = Duration::from_millis(200);

/// Learns when the next output-producing input is due and the spin window around it.
#[derive(Debug, Clone)]
pub struct SpinPlan {
    lead: Duration,
    intervals: [Duration; INTERVALS],
    n: usize,
    last: Option<Instant>,
    pub stats: SpinStats,
}

/// What busy polling did, for the session summary.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SpinStats {
    /// Spin windows opened.
    pub windows: u64,
    /// Output-producing inputs taken while spinning (their wake-up saved).
    pub caught: u64,
    /// Estimate cycles rehearsed at a window's start to warm the caches (rehearse.rs).
    pub rehearsed: u64,
    /// Time spent spinning, s.
    pub spin_s: f64,
}

impl SpinPlan {
    pub fn new(lead: Duration) -> Self {
        Self {
            lead,
            intervals: [Duration::ZERO; INTERVALS],
            n: 0,
            last: None,
            stats: SpinStats::default(),
        }
    }

    /// An input that produced output arrived (kernel arrival instant) at `arrived`.
    pub fn observe(&mut self, arrived: Instant, while_spinning: bool) {
        if let Some(last) = self.last {
            let dt = arrived.saturating_duration_since(last);
            self.intervals[self.n % INTERVALS] = dt;
            self.n += 1;
        }
        self.last = Some(arrived);
        if while_spinning {
            self.stats.caught += 1;
        }
    }

    /// The learnt period: the median of the last intervals, once there are enough of them.
    pub fn period(&self) -> Option<Duration> {
        if self.n < INTERVALS {
            return None;
        }
        let mut v = self.intervals;
        v.sort_unstable();
        let p = v[INTERVALS / 2];
        (!p.is_zero() && p <= MAX_PERIOD).then_some(p)
    }

    /// The spin window around the next due input: from `lead` before it is due to `lead` after.
    pub fn window(&self) -> Option<(Instant, Instant)> {
        let due = self.last? + self.period()?;
        Some((due.checked_sub(self.lead).unwrap_or(due), due + self.lead))
    }
}

/// A precise one-shot timer the runtime can wait on: a `timerfd` (timerfd_create(2), ns
/// resolution, no timer slack) registered with the runtime's poller.
#[cfg(target_os = "linux")]
pub struct SpinTimer {
    fd: tokio::io::unix::AsyncFd<std::os::fd::OwnedFd>,
    armed: Option<Instant>,
}

#[cfg(target_os = "linux")]
impl SpinTimer {
    /// Must be called inside a tokio runtime.
    pub fn new() -> std::io::Result<Self> {
        use std::os::fd::FromRawFd;
        // SAFETY: timerfd_create(2) takes flags only; a non-negative result is a new fd that
        // nothing else owns, so OwnedFd may close it.
        let raw = unsafe {
            libc::timerfd_create(
                libc::CLOCK_MONOTONIC,
                libc::TFD_NONBLOCK | libc::TFD_CLOEXEC,
            )
        };
        if raw < 0 {
            return Err(std::io::Error::last_os_error());
        }
        // SAFETY: `raw` is a valid fd just created and owned by no one else.
        let owned = unsafe { std::os::fd::OwnedFd::from_raw_fd(raw) };
        // SAFETY: an OwnedFd stays open and returns the same fd until dropped, which is what
        // AsyncFd requires of its inner value.
        let fd = unsafe {
            tokio::io::unix::AsyncFd::register_with_interest(owned, tokio::io::Interest::READABLE)
        }?;
        Ok(Self { fd, armed: None })
    }

    /// Arm for `at` (re-armed only when it changes); a time already past fires at once.
    pub fn arm(&mut self, at: Instant) {
        use std::os::fd::AsRawFd;
        if self.armed == Some(at) {
            return;
        }
        let left = at
            .saturating_duration_since(Instant::now())
            .max(Duration::from_nanos(1));
        let spec = libc::itimerspec {
            it_interval: libc::timespec {
                tv_sec: 0,
                tv_nsec: 0,
            },
            it_value: libc::timespec {
                tv_sec: left.as_secs() as libc::time_t,
                tv_nsec: left.subsec_nanos() as libc::c_long,
            },
        };
        // SAFETY: timerfd_settime(2) reads `spec` (a live local) and writes nothing (null old
        // value); the fd is ours.
        let rc =
            unsafe { libc::timerfd_settime(self.fd.as_raw_fd(), 0, &spec, std::ptr::null_mut()) };
        self.armed = (rc == 0).then_some(at);
    }

    /// Resolves when the armed time has come (never when nothing is armed).
    pub async fn fired(&mut self) {
        use std::os::fd::AsRawFd;
        if self.armed.is_none() {
            return std::future::pending().await;
        }
        loop {
            let Ok(mut guard) = self.fd.readable().await else {
                return std::future::pending().await;
            };
            let mut expirations = [0_u8; 8];
            // SAFETY: read(2) of at most 8 bytes into a live 8-byte buffer.
            let n = unsafe {
                libc::read(
                    guard.get_inner().as_raw_fd(),
                    expirations.as_mut_ptr().cast(),
                    expirations.len(),
                )
            };
            if n == 8 {
                self.armed = None;
                return;
            }
            guard.clear_ready();
        }
    }
}

/// Elsewhere: the runtime's timer (1 ms resolution).
#[cfg(not(target_os = "linux"))]
pub struct SpinTimer {
    armed: Option<Instant>,
}

#[cfg(not(target_os = "linux"))]
impl SpinTimer {
    pub fn new() -> std::io::Result<Self> {
        Ok(Self { armed: None })
    }

    pub fn arm(&mut self, at: Instant) {
        self.armed = Some(at);
    }

    pub async fn fired(&mut self) {
        match self.armed {
            Some(at) => {
                tokio::time::sleep_until(at.into()).await;
                self.armed = None;
            }
            None => std::future::pending().await,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_window_opens_lead_before_the_learnt_period_and_skips_outliers() {
        let t0 = Instant::now();
        let mut plan = SpinPlan::new(Duration::from_micros(300));
        let us = |x: u64| t0 + Duration::from_micros(x);
        // 5 ms period with one late and one missing sample among the first 17.
        let mut t = 0;
        for k in 0..=INTERVALS {
            assert!(
                plan.window().is_none(),
                "no window before the period is learnt"
            );
            let jitter = if k == 5 { 400 } else { 0 };
            plan.observe(us(t + jitter), false);
            t += if k == 9 { 10_000 } else { 5_000 };
        }
        assert_eq!(plan.period(), Some(Duration::from_millis(5)));
        let last = us(t - 5_000);
        let (from, to) = plan.window().expect("a window once the period is learnt");
        assert_eq!(from, last + Duration::from_micros(4700));
        assert_eq!(to, last + Duration::from_micros(5300));
    }

    #[test]
    fn a_stalled_stream_is_not_predicted() {
        let t0 = Instant::now();
        let mut plan = SpinPlan::new(Duration::from_micros(300));
        for k in 0..=INTERVALS as u64 {
            plan.observe(t0 + Duration::from_secs(k), true);
        }
        assert_eq!(plan.period(), None);
        assert!(plan.window().is_none());
        assert_eq!(plan.stats.caught, INTERVALS as u64 + 1);
    }
}
