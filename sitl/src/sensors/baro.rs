//! Barometer: the error model acts on altitude (m, so "0.3 m noise" means what it says), and the
//! result is turned into static pressure with the ISA ([`crate::atmosphere`]). The caller passes
//! the truth `lag_s` before the send time.

use rand::Rng;

use crate::atmosphere;
use crate::error_model::ErrorModel;
use crate::truth::Truth;

#[derive(Debug, Clone, PartialEq, Default)]
pub struct BaroModel {
    /// Errors on the pressure altitude, m.
    pub altitude: ErrorModel,
    /// Age of a reading when it is sent, s: the reading is of the truth this much earlier
    /// (ArduPilot filters its baro; its SITL's SCALED_PRESSURE fits truth best 50–60 ms back).
    pub lag_s: f64,
}

/// One barometer sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaroReading {
    pub pressure_pa: f64,
    /// ISA temperature at the true altitude, °C.
    pub temperature_c: f64,
}

impl BaroModel {
    pub fn sample<R: Rng + ?Sized>(
        &mut self,
        truth: &Truth,
        dt_s: f64,
        rng: &mut R,
    ) -> BaroReading {
        let alt = self.altitude.measure(truth.alt_msl_m, dt_s, rng);
        BaroReading {
            pressure_pa: atmosphere::pressure_pa(alt),
            temperature_c: atmosphere::temperature_c(truth.alt_msl_m),
        }
    }
}
