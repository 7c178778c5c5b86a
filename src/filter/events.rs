//! Things worth telling a person: alignment, GPS rejected/accepted, resets, time jumps.
//! The daemon turns them into STATUSTEXT; replay logs them.

/// The `tracing` target every estimator event is logged under, whichever file raised it
/// (`mavins sim` prints these between the lines of its error table).
pub const LOG_TARGET: &str = "mavins::estimator";

/// Severity on MAVLink's MAV_SEVERITY scale (0 emergency … 7 debug).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Severity {
    Critical = 2,
    Error = 3,
    Warning = 4,
    Notice = 5,
    Info = 6,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// Autopilot time, µs.
    pub t_us: u64,
    pub severity: Severity,
    pub text: String,
}
