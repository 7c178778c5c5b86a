//! The MAVLink edge: everything between bytes on a wire (or in a .tlog) and the estimator's
//! vocabulary ([`crate::sample::Sample`] in, [`crate::estimate::Estimate`] out).
//!
//! - [`frame`]: MAVLink 1/2 framing — magic, header, CRC-16/MCRF4XX with CRC_EXTRA, signatures,
//!   payload truncation; parse one frame (or every frame of a UDP datagram) from a byte buffer
//!   without copying; serialise a message into a MAVLink 2 frame.
//! - [`parse_in_place`]: a frame's payload decoded straight into the reader's message slot.
//! - [`tlog`]: `.tlog` reader (keeps each record's receive time, resynchronises after corruption,
//!   counts what it skipped in [`tlog::ReadStats`]) and writer.
//! - [`decode`]: [`decode::Decoder`] turns messages from the autopilot into SI-unit samples on one
//!   monotonic boot-time timeline; learns the autopilot from HEARTBEAT and ignores other senders.
//!   One file per message family (`decode/imu.rs`, `gnss.rs`, `air_data.rs`, `aiding.rs`,
//!   `autopilot.rs`, `truth.rs`), each with its units; another log format's decoder (DataFlash)
//!   goes beside it as its own module here.
//! - [`covariance`]: MAVLink covariance array layouts (upper triangle / full, row-major).
//! - [`wanted`]: the message ids the decoder reads (a replay steps over the others unchecked).
//! - [`small_hash`]: a fast hasher for the decoder's small maps.
//! - [`timeline`]: the autopilot-clock → monotonic-timeline mapping (reboot detection).
//! - [`signing`]: MAVLink 2 message signing (sign outgoing frames, verify incoming ones).
//! - [`encode`]: an estimate → the output messages (covariance messages, ODOMETRY,
//!   ESTIMATOR_STATUS, HEARTBEAT, STATUSTEXT).
//! - [`flight_file`]: which flight-log format a file is (tlog, DataFlash, ULog) and a sample stream
//!   over the self-describing ones; [`dataflash`] and [`ulog`] hold their readers and mappers
//!   (over the [`logbuf`] read-ahead window).

pub mod covariance;
pub mod dataflash;
pub mod decode;
pub mod encode;
pub mod flight_file;
pub mod frame;
pub mod logbuf;
pub mod parse_in_place;
pub mod signing;
pub mod small_hash;
pub mod timeline;
pub mod tlog;
pub mod ulog;
pub mod wanted;

pub use decode::{AutopilotInfo, AutopilotKind, DecodeConfig, DecodeStats, Decoder, ImuStream};
pub use frame::{frames_in, parse_frame, FrameError, ParsedFrame, RawFrame};
pub use tlog::{ReadStats, TlogError, TlogFrame, TlogReader, TlogRecord, TlogWriter};
