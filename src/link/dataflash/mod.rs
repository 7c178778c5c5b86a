//! ArduPilot DataFlash (`.BIN`) logs: [`reader`] parses the self-describing record stream
//! (FMT/FMTU/UNIT/MULT, resynchronising after corruption), [`map`] turns its records into the
//! estimator's [`crate::sample::Sample`]s (replay IMU or IMU, GPS+GPA, BARO, MAG, the autopilot's
//! ATT/POS/XKF1 and SIM/SIM2 truth).

pub mod map;
pub mod reader;

pub use map::{DfImu, DfMapConfig, DfMapper};
pub use reader::{DataFlashReader, DfRecord, DfStats, Format, Units};
