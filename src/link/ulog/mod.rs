//! PX4 ULog (`.ulg`) logs: [`reader`] parses the self-describing message stream (formats with
//! nested types and arrays, subscriptions, multi-instance topics, appended data, resynchronising
//! after corruption), [`map`] turns its topics into the estimator's [`crate::sample::Sample`]s
//! (sensor_combined, GPS, magnetometer, air data, distance sensor, EKF2's attitude and position,
//! SIH's ground truth).
//!
//! Our own reader rather than a crate: `yule_log` 0.4 stops at the first appended-data offset
//! (the appended section is not read) and does not resynchronise after corrupt bytes (no SYNC
//! handling); `px4-ulog` 0.6 is callback-driven and its streaming parser also ends on corrupt
//! data. Both fail the robustness this project asks of every reader (tests/ulog.rs).

pub mod map;
pub mod reader;

pub use map::{UlogMapConfig, UlogMapper};
pub use reader::{Layout, Subscription, ULogData, ULogReader, ULogStats};
