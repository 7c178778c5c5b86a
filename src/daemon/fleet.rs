//! The registry of vehicles estimated at once, by autopilot system id. Admission and its bound
//! (`[daemon] max_vehicles`) are decided by [`super::select::Selector`]; this holds the
//! [`Vehicle`]s it admitted, frees a dropped one's memory at once, and names the *primary*
//! vehicle (the first admitted still present), whose figures fill the single-vehicle fields of
//! the session summary and whose estimates feed [`super::Daemon::estimates`].

use std::collections::BTreeMap;
use std::time::Instant;

use super::summary::VehicleSummary;
use super::vehicle::Vehicle;
use crate::config::Config;

#[derive(Default)]
pub(super) struct Fleet {
    vehicles: BTreeMap<u8, Vehicle>,
    admissions: u64,
    /// Vehicles removed (dropped when lost, or replaced).
    pub dropped: u64,
}

impl Fleet {
    pub fn get(&self, system: u8) -> Option<&Vehicle> {
        self.vehicles.get(&system)
    }

    pub fn get_mut(&mut self, system: u8) -> Option<&mut Vehicle> {
        self.vehicles.get_mut(&system)
    }

    /// A fresh vehicle for `system` (replacing any it had).
    pub fn admit(&mut self, cfg: &Config, system: u8, now: Instant) {
        self.admissions += 1;
        let v = Vehicle::new(cfg, system, self.admissions, now);
        if self.vehicles.insert(system, v).is_some() {
            self.dropped += 1;
        }
    }

    /// Drop `system`'s vehicle (its pipeline and buffers are freed here).
    pub fn remove(&mut self, system: u8) {
        if self.vehicles.remove(&system).is_some() {
            self.dropped += 1;
        }
    }

    pub fn len(&self) -> usize {
        self.vehicles.len()
    }

    pub fn systems(&self) -> Vec<u8> {
        self.vehicles.keys().copied().collect()
    }

    pub fn iter(&self) -> impl Iterator<Item = &Vehicle> {
        self.vehicles.values()
    }

    /// The first admitted vehicle still present.
    pub fn primary(&self) -> Option<u8> {
        self.vehicles
            .values()
            .min_by_key(|v| v.admitted)
            .map(|v| v.system)
    }

    /// The primary vehicle's summary and every vehicle's, by system id.
    pub fn summaries(&self) -> (Option<VehicleSummary>, Vec<VehicleSummary>) {
        let primary = self
            .primary()
            .and_then(|s| self.get(s))
            .map(Vehicle::summary);
        (
            primary,
            self.vehicles.values().map(Vehicle::summary).collect(),
        )
    }
}
