//! The aided-INS estimator: the pure core that turns `Sample`s into `Estimate`s.
//!
//! No I/O and no wall clock: the same samples give bit-identical output live and in replay.
//! `Estimator` orchestrates: IMU samples go to the filter core (core.rs) at their time of
//! validity (`[delays] imu_ms` before the stamp), through the alignment (align.rs) until it
//! succeeds; every aiding sample goes to the one aiding source that takes it (aiding/). The
//! estimate is the core's state with the sources' status records and health flags.

use super::aiding::source::SampleKind;
use super::aiding::{self, AidingSource};
use super::align::{try_align, Leveller};
use super::config::FilterConfig;
use super::core::{FilterCore, ImuStep};
use super::events::Event;
use super::guard::dead_zone::ZeroCountRun;
use super::guard::flight_noise::FlightNoise;
use super::guard::motion_align::MotionAligner;
use super::state::{Cov, ASPD, BA, BARO, BG, DECL, MAGB, MAGE, WIND};
use super::timing::Delays;
use super::vehicle::VehicleClass;
use crate::estimate::{AidKind, AidStatus, Estimate, Wind};
use crate::sample::{Imu, Sample, SampleData};
use nalgebra::Vector3;

pub use super::core::Counters;

#[derive(Debug, Clone)]
pub struct Estimator {
    core: FilterCore,
    leveller: Leveller,
    /// Hook (guard/motion_align.rs): IMU and GPS velocity kept for alignment in motion.
    motion: MotionAligner,
    /// Hook (guard/dead_zone.rs): gyro axes whose bias hides in a truncating sender's zero count.
    dead_zone: ZeroCountRun,
    /// Hook (guard/flight_noise.rs): the accelerometer's white noise measured in flight.
    flight_noise: FlightNoise,
    sources: Vec<Box<dyn AidingSource>>,
    /// The indices in `sources` of those that take IMU steps (`AidingSource::takes_imu_steps`),
    /// ascending.
    imu_sources: Vec<usize>,
    /// For each sample kind (`SampleKind as usize`), the indices in `sources` of those that take
    /// it (`AidingSource::takes`), ascending.
    by_kind: [Vec<usize>; SampleKind::COUNT],
}

/// No accepted absolute position for this long (µs) means dead reckoning.
const DEAD_RECKONING_US: u64 = 2_000_000;

impl Estimator {
    pub fn new(cfg: FilterConfig) -> Self {
        let sources = aiding::all(&cfg);
        let mut by_kind: [Vec<usize>; SampleKind::COUNT] = Default::default();
        for (k, src) in sources.iter().enumerate() {
            if let Some(kind) = src.takes() {
                by_kind[kind as usize].push(k);
            }
        }
        let imu_sources = (0..sources.len())
            .filter(|&k| sources[k].takes_imu_steps())
            .collect();
        Self {
            sources,
            imu_sources,
            by_kind,
            leveller: Leveller::new(1.0),
            motion: MotionAligner::new(),
            dead_zone: ZeroCountRun::default(),
            flight_noise: FlightNoise::default(),
            core: FilterCore::new(cfg),
        }
    }

    pub fn config(&self) -> &FilterConfig {
        self.core.cfg()
    }

    pub fn is_aligned(&self) -> bool {
        self.core.is_aligned()
    }

    pub fn counters(&self) -> Counters {
        self.core.counters()
    }

    /// The vehicle class (from the autopilot's HEARTBEAT.type): which air-data aids apply.
    pub fn set_vehicle(&mut self, v: VehicleClass) {
        self.core.set_vehicle(v);
    }

    /// The sender takes its own estimator's learnt compass bias out of the field it sends (PX4):
    /// the declination prior is then `declination_init_sd_px4_deg`.
    pub fn set_compass_bias_removed(&mut self, removed: bool) {
        self.core.set_compass_bias_removed(removed);
    }

    /// Time of the latest IMU sample integrated, autopilot µs.
    pub fn time_us(&self) -> Option<u64> {
        self.core.last_imu().map(|(t, _)| t)
    }

    /// Take the events raised since the last call.
    pub fn drain_events(&mut self) -> Vec<Event> {
        self.core.drain_events()
    }

    /// Feed one sample. Returns true when the sample was an IMU step that advanced an aligned
    /// solution (a new estimate is available from `estimate()`).
    pub fn push(&mut self, s: &Sample) -> bool {
        match &s.data {
            SampleData::Imu(imu) => {
                // The sample describes the motion `[delays] imu_ms` before its stamp (the
                // sender's anti-aliasing low-pass); the inertial timeline runs on that time.
                let t = s
                    .t_us
                    .saturating_sub(Delays::us(self.core.cfg().delays.imu_ms));
                return self.on_imu(t, imu);
            }
            // Truth and the autopilot's own estimate are for scoring only.
            SampleData::Truth(_) | SampleData::AutopilotPosition(_) => self.core.ignored(),
            data => {
                let (core, sources) = (&mut self.core, &mut self.sources);
                // Offered only to the sources of its kind (every other one would refuse it).
                if !self.by_kind[SampleKind::of(data) as usize]
                    .iter()
                    .any(|&k| sources[k].on_sample(core, s.t_us, data))
                {
                    core.ignored();
                }
                // Hook (guard/motion_align.rs): before alignment every new fix's velocity is
                // kept, at its time of validity, and so is every compass sample.
                match (data, core.is_aligned()) {
                    (SampleData::Gps(g), false)
                        if core.latest.gps.is_some_and(|(t, _)| t == s.t_us) =>
                    {
                        let delay = Delays::us(core.cfg().delays.gps_ms);
                        self.motion.push_gps(s.t_us.saturating_sub(delay), g);
                    }
                    (SampleData::Mag(m), false) if core.latest.mag == Some(m.field_gauss) => {
                        let delay = Delays::us(core.cfg().delays.mag_ms);
                        self.motion
                            .push_mag(s.t_us.saturating_sub(delay), &m.field_gauss);
                    }
                    _ => {}
                }
            }
        }
        false
    }

    fn on_imu(&mut self, t_us: u64, imu: &Imu) -> bool {
        self.dead_zone.push(t_us, imu);
        match self.core.imu_step(t_us, imu) {
            ImuStep::Advanced => {
                self.floor_hidden_gyro_bias();
                if let Some(a) = self.flight_noise.push(t_us, imu) {
                    self.core.set_accel_noise(a);
                }
                for &k in &self.imu_sources {
                    self.sources[k].on_imu_step(&mut self.core, t_us);
                }
                true
            }
            ImuStep::Nothing => false,
            ImuStep::Lost => {
                self.restart_alignment();
                false
            }
            ImuStep::Unaligned => {
                self.leveller.push(t_us, imu);
                self.motion.push_imu(t_us, &imu.gyro_rps, &imu.accel_mps2);
                if let Some(how) = try_align(&mut self.core, &self.leveller, &mut self.motion, t_us)
                {
                    for src in &mut self.sources {
                        src.on_aligned(how);
                    }
                    self.core.start_history(t_us);
                    if self.core.cfg().adapt_imu_noise {
                        self.flight_noise.start(self.core.accel_noise());
                    }
                }
                false
            }
        }
    }

    /// Hook (guard/dead_zone.rs): a gyro axis that read a truncating sender's zero count while
    /// at rest has its bias variance (error state BG, body FRD, (rad/s)²) raised to at least
    /// LSB²/3 when the motion starts, the variance of a value uniform over the zero count
    /// (Widrow & Kollár, *Quantization Noise*, 2008, ch. 4).
    fn floor_hidden_gyro_bias(&mut self) {
        for (i, floor) in self.dead_zone.bias_variance_floor().iter().enumerate() {
            if let Some(floor) = *floor {
                let p = self.core.covariance()[(BG + i, BG + i)];
                if p < floor {
                    self.core.add_variance(BG + i, floor - p);
                }
            }
        }
    }

    /// The alignment starts over (the core is unaligned again); the sources forget what
    /// belonged to the old solution.
    fn restart_alignment(&mut self) {
        self.leveller = Leveller::new(1.0);
        self.motion.clear();
        self.dead_zone.clear();
        self.flight_noise.clear();
        for src in &mut self.sources {
            src.on_unaligned();
        }
    }

    /// A new epoch of the autopilot's clock (a reboot): the position prior and the rest of the
    /// state are re-derived by a new alignment (still or in motion) rather than kept.
    pub fn on_new_epoch(&mut self, t_us: u64) {
        if self.core.is_aligned() {
            self.core.unalign(t_us, "autopilot reboot (new boot clock)");
            self.restart_alignment();
        }
    }

    /// The current estimate (at the latest IMU time), or `None` before alignment (or, guard
    /// hook, with a non-finite state: never emitted).
    pub fn estimate(&self) -> Option<Estimate> {
        let core = &self.core;
        if !core.is_aligned() || !core.nav_finite() {
            return None;
        }
        let (t_us, imu) = core.last_imu()?;
        let nominal = core.nominal();
        let nav = &nominal.nav;
        let p = core.covariance();
        let origin = core.origin();
        let pos_ned_m = match origin {
            Some(o) => o.ned_of(nav.lat_rad, nav.lon_rad, nav.h_m),
            None => Vector3::zeros(),
        };
        let mut cov = crate::estimate::NavCovariance::zeros();
        cov.copy_from(&p.fixed_view::<9, 9>(0, 0));
        let sd = |start: usize| {
            Vector3::new(
                p[(start, start)].max(0.0).sqrt(),
                p[(start + 1, start + 1)].max(0.0).sqrt(),
                p[(start + 2, start + 2)].max(0.0).sqrt(),
            )
        };
        let mut aid = [AidStatus::default(); 11];
        let mut health = core.health();
        for src in &self.sources {
            src.status(&mut aid);
            src.health(&mut health);
        }
        health.dead_reckoning = t_us.saturating_sub(core.last_pos_fused_us()) > DEAD_RECKONING_US;
        Some(Estimate {
            t_us,
            lat_rad: nav.lat_rad,
            lon_rad: nav.lon_rad,
            alt_msl_m: nav.h_m,
            pos_ned_m,
            origin,
            vel_ned_mps: nav.v_ned,
            q_nb: nav.q_nb,
            rates_rps: imu.gyro_rps - nominal.gyro_bias,
            gyro_bias_rps: nominal.gyro_bias,
            accel_bias_mps2: nominal.accel_bias,
            cov,
            gyro_bias_sd_rps: sd(BG),
            accel_bias_sd_mps2: sd(BA),
            health,
            aid,
            wind: core.wind_aided().then(|| Wind {
                ne_mps: nominal.wind_ne_mps,
                var_ne: nalgebra::Vector2::new(
                    p[(WIND, WIND)].max(0.0),
                    p[(WIND + 1, WIND + 1)].max(0.0),
                ),
                pitot_scale: (aid[AidKind::Airspeed.index()].fused_count > 0)
                    .then(|| [nominal.airspeed_scale, p[(ASPD, ASPD)].max(0.0).sqrt()]),
            }),
        })
    }

    /// Baro bias (m) and declination (rad) with their 1-σ, for reports.
    pub fn extra_states(&self) -> [(f64, f64); 2] {
        let (n, p) = (self.core.nominal(), self.core.covariance());
        [
            (n.baro_bias_m, p[(BARO, BARO)].max(0.0).sqrt()),
            (n.declination_rad, p[(DECL, DECL)].max(0.0).sqrt()),
        ]
    }

    /// The compass's learnt hard-iron offset (body FRD, gauss) and its 1-σ per axis, for
    /// reports.
    pub fn mag_bias(&self) -> (nalgebra::Vector3<f64>, nalgebra::Vector3<f64>) {
        (self.core.nominal().mag_bias_gauss, self.sd3(MAGB))
    }

    /// What the compass fusion has learnt, for the replay and session summaries.
    pub fn compass(&self) -> CompassLearnt {
        let (b, b_sd) = self.mag_bias();
        let earth = self.mag_earth();
        CompassLearnt {
            bias_gauss: b.into(),
            bias_sd_gauss: b_sd.into(),
            earth_ned_gauss: earth.map(|e| e.0.into()),
            earth_sd_gauss: earth.map(|e| e.1.into()),
        }
    }

    /// The learnt earth magnetic field (NED, gauss) and its 1-σ per axis, for reports; `None`
    /// until the 3-axis compass fusion has started (aiding/mag_field.rs).
    pub fn mag_earth(&self) -> Option<(nalgebra::Vector3<f64>, nalgebra::Vector3<f64>)> {
        let m = self.core.nominal().mag_earth_gauss;
        (m != nalgebra::Vector3::zeros()).then(|| (m, self.sd3(MAGE)))
    }

    /// 1-σ of the three error states from `i`.
    fn sd3(&self, i: usize) -> nalgebra::Vector3<f64> {
        let p = self.core.covariance();
        nalgebra::Vector3::from_fn(|k, _| p[(i + k, i + k)].max(0.0).sqrt())
    }

    /// The full error covariance (for consistency tests).
    pub fn covariance(&self) -> &Cov {
        self.core.covariance()
    }
}

/// The compass's learnt offsets: the hard-iron offset (body FRD, gauss) and, once 3-axis fusion
/// has started, the earth field (NED, gauss), each with its 1-σ per axis.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CompassLearnt {
    pub bias_gauss: [f64; 3],
    pub bias_sd_gauss: [f64; 3],
    pub earth_ned_gauss: Option<[f64; 3]>,
    pub earth_sd_gauss: Option<[f64; 3]>,
}

impl std::fmt::Display for CompassLearnt {
    /// One line, in milligauss: "offset x y z ± sx sy sz mG, earth field N E D ± … mG".
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mg = |v: &[f64; 3]| format!("{:.1} {:.1} {:.1}", v[0] * 1e3, v[1] * 1e3, v[2] * 1e3);
        write!(
            f,
            "compass offset (body FRD) {} ± {} mG",
            mg(&self.bias_gauss),
            mg(&self.bias_sd_gauss)
        )?;
        match (&self.earth_ned_gauss, &self.earth_sd_gauss) {
            (Some(e), Some(sd)) => write!(f, ", earth field (NED) {} ± {} mG", mg(e), mg(sd)),
            _ => write!(f, ", earth field not fused (heading only)"),
        }
    }
}
