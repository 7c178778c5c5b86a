//! The interface between an aiding source and the estimator: a source takes the samples that
//! are its own, fuses them through the filter core, and reports its status records and health
//! flags. Sources are registered in `aiding::all`.

use crate::estimate::{AidStatus, Health};
use crate::filter::core::FilterCore;
use crate::sample::SampleData;

/// How the filter aligned, for the aiding sources (`AidingSource::on_aligned`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Aligned {
    /// The IMU noise was adapted to the still window's spread.
    pub adapted_still: bool,
    /// Aligned in motion (guard/motion_align.rs): the vehicle is already flying or moving.
    pub in_motion: bool,
}

/// The kind of a sample, one per `SampleData` variant: the estimator offers a sample only to
/// the sources that take its kind ([`AidingSource::takes`]), from a table indexed by it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum SampleKind {
    Imu,
    Gps,
    Baro,
    Mag,
    Attitude,
    AutopilotPosition,
    Vision,
    Flow,
    Range,
    Odometry,
    WheelSpeed,
    Airspeed,
    /// The simulator's reference state (scoring only, never fused).
    Reference,
}

impl SampleKind {
    /// Number of kinds (the length of a table indexed by `kind as usize`).
    pub(crate) const COUNT: usize = 13;

    pub(crate) fn of(data: &SampleData) -> Self {
        match data {
            SampleData::Imu(_) => Self::Imu,
            SampleData::Gps(_) => Self::Gps,
            SampleData::Baro(_) => Self::Baro,
            SampleData::Mag(_) => Self::Mag,
            SampleData::Attitude(_) => Self::Attitude,
            SampleData::AutopilotPosition(_) => Self::AutopilotPosition,
            SampleData::Vision(_) => Self::Vision,
            SampleData::Flow(_) => Self::Flow,
            SampleData::Range(_) => Self::Range,
            SampleData::Odometry(_) => Self::Odometry,
            SampleData::WheelSpeed(_) => Self::WheelSpeed,
            SampleData::Airspeed(_) => Self::Airspeed,
            SampleData::Truth(_) => Self::Reference,
        }
    }
}

/// One aiding source, as the estimator sees it.
pub(crate) trait AidingSource: SourceClone + std::fmt::Debug + Send + Sync {
    /// Take `data` (stamped `t_us`) if it is this source's, returning whether it was. The
    /// estimator offers a sample only to the sources whose [`AidingSource::takes`] is its kind,
    /// in registration order, until one takes it.
    fn on_sample(&mut self, core: &mut FilterCore, t_us: u64, data: &SampleData) -> bool;
    /// The kind of sample [`AidingSource::on_sample`] takes (it refuses every other kind and
    /// does nothing with it), `None` for a source that takes no sample (one built on the IMU
    /// steps): the estimator offers each sample only to the sources of its kind.
    fn takes(&self) -> Option<SampleKind>;
    /// Copy this source's status records into their slots (`AidKind::index`).
    fn status(&self, aid: &mut [AidStatus; 11]);
    /// An IMU step advanced the aligned solution to `t_us` (sources built on the IMU itself,
    /// such as multirotor drag, drag.rs, take their measurement here). Called only for a source
    /// whose [`AidingSource::takes_imu_steps`] is true.
    fn on_imu_step(&mut self, _core: &mut FilterCore, _t_us: u64) {}
    /// Whether this source implements [`AidingSource::on_imu_step`] (the estimator calls it on
    /// every IMU step only for the sources that do).
    fn takes_imu_steps(&self) -> bool {
        false
    }
    /// Set this source's health flags.
    fn health(&self, _h: &mut Health) {}
    /// The filter has just aligned: `how.adapted_still` when it adapted the IMU noise to the
    /// still window (a source may adapt its own noise the same way), `how.in_motion` when it
    /// aligned in motion (the vehicle is already flying).
    fn on_aligned(&mut self, _how: Aligned) {}
    /// The filter is unaligned again (a lost state, an autopilot reboot): forget what belonged
    /// to the old solution.
    fn on_unaligned(&mut self) {}
}

/// Cloning behind the trait object (every source is `Clone`).
pub(crate) trait SourceClone {
    fn clone_box(&self) -> Box<dyn AidingSource>;
}

impl<T: AidingSource + Clone + 'static> SourceClone for T {
    fn clone_box(&self) -> Box<dyn AidingSource> {
        Box::new(self.clone())
    }
}

impl Clone for Box<dyn AidingSource> {
    fn clone(&self) -> Self {
        self.clone_box()
    }
}
