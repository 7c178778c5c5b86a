//! The vehicle class the estimator models, from the autopilot's HEARTBEAT.type (MAV_TYPE,
//! MAVLink common.xml): which air-data aids apply (multirotor drag, aiding/drag.rs). The edge
//! (pipeline.rs) tells the estimator once the decoder has seen the HEARTBEAT; logs without one
//! (DataFlash, ULog) leave it unknown, and no vehicle-specific aid runs.

/// What the air does to the vehicle, as far as the estimator models it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum VehicleClass {
    /// No HEARTBEAT seen (or a log without one).
    #[default]
    Unknown,
    /// Lift from rotors whose thrust is along body z only: the specific force along body x/y is
    /// the air's drag (quad-, hexa-, octo-, tri-, coaxial, deca-, dodecarotor).
    Multirotor,
    /// Lift from a wing.
    FixedWing,
    /// Anything else (helicopter, VTOL hybrids, rovers, boats, …).
    Other,
}

impl VehicleClass {
    /// From MAV_TYPE (MAVLink common.xml enum MAV_TYPE): 1 fixed wing; 2 quadrotor,
    /// 3 coaxial, 13 hexarotor, 14 octorotor, 15 tricopter, 29 dodecarotor, 35 decarotor.
    pub fn from_mav_type(mav_type: u8) -> Self {
        match mav_type {
            1 => Self::FixedWing,
            2 | 3 | 13 | 14 | 15 | 29 | 35 => Self::Multirotor,
            _ => Self::Other,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mav_types_map_to_classes() {
        assert_eq!(VehicleClass::from_mav_type(2), VehicleClass::Multirotor);
        assert_eq!(VehicleClass::from_mav_type(14), VehicleClass::Multirotor);
        assert_eq!(VehicleClass::from_mav_type(1), VehicleClass::FixedWing);
        // MAV_TYPE_VTOL_TILTROTOR and MAV_TYPE_HELICOPTER are neither.
        assert_eq!(VehicleClass::from_mav_type(21), VehicleClass::Other);
        assert_eq!(VehicleClass::from_mav_type(4), VehicleClass::Other);
    }
}
