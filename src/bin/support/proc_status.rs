//! Lines of a process's `/proc/PID/status` (proc(5)): a memory line, `VmRSS` (resident now) or
//! `VmHWM` (peak resident), in KiB as the kernel prints it, or a count such as
//! `nonvoluntary_ctxt_switches` (of the main thread: how often it was preempted). Shared by the
//! benchmark binaries and the tests that watch a child's memory.

/// The `key` line ("VmRSS", "VmHWM") of process `pid`, KiB; `None` for the calling process's
/// own (`/proc/self`). `None` when the process is gone or the line is missing.
pub fn status_kib(pid: Option<u32>, key: &str) -> Option<u64> {
    status_number(pid, key)
}

/// The first number of the `key` line of process `pid`'s status (`None`: the calling
/// process's own).
pub fn status_number(pid: Option<u32>, key: &str) -> Option<u64> {
    let path = match pid {
        Some(p) => format!("/proc/{p}/status"),
        None => "/proc/self/status".to_string(),
    };
    let status = std::fs::read_to_string(path).ok()?;
    status
        .lines()
        .find_map(|l| l.strip_prefix(key)?.strip_prefix(':'))?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// Migrations of process `pid`'s main thread between CPUs so far (`se.nr_migrations` of
/// `/proc/PID/sched`; `None` without CONFIG_SCHED_DEBUG).
#[allow(dead_code)]
pub fn migrations(pid: u32) -> Option<u64> {
    let sched = std::fs::read_to_string(format!("/proc/{pid}/sched")).ok()?;
    sched
        .lines()
        .find_map(|l| l.trim_start().strip_prefix("se.nr_migrations"))?
        .trim_start()
        .strip_prefix(':')?
        .trim()
        .parse()
        .ok()
}
