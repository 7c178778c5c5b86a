//! Filter settings: noise densities, aiding noise floors, gates (the sensor delays are in
//! timing.rs, `[delays]`); also the `[drag]` table of the multirotor drag model (aiding/drag.rs). Every field has a
//! default that works for ArduPilot and PX4 copters and planes without per-log tuning; the
//! `[filter]` table of the TOML config overrides any of them.

use super::timing::Delays;
use serde::{Deserialize, Serialize};

/// Which aiding scheme runs (the notes' Fig. 6.21 against Fig. 6.20, and no aiding at all).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum FilterKind {
    /// Error-state Kalman filter aided by GPS, baro, magnetometer and any auxiliary sources (Fig. 6.21).
    #[default]
    Eskf,
    /// Free inertial solution whose position is reset to each GPS fix (Fig. 6.20).
    Reset,
    /// Unaided inertial navigation after alignment.
    Ins,
}

/// How the compass is fused (EKF3's `EK3_MAG_CAL` choices, AP_NavEKF3_MagFusion.cpp).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum MagFusion {
    /// Heading on the ground, the 3-axis field in flight: from the first time the vehicle is
    /// 2.5 m above where it aligned (EK3_MAG_CAL = 3, "after first climb yaw reset", at
    /// EKF3_MAG_FINAL_RESET_ALT = 2.5 m), to the end of the flight.
    #[default]
    Auto,
    /// Heading only, never the 3-axis field (EK3_MAG_CAL = 2, "never").
    Heading,
    /// The 3-axis field from alignment on (EK3_MAG_CAL = 4, "always").
    Field,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FilterConfig {
    /// Aiding scheme: "eskf", "reset" or "ins".
    /// Source: the notes' Kalman-aided INS (Fig. 6.21), the scheme the whole test suite scores;
    /// `reset` and `ins` are the notes' comparisons.
    pub kind: FilterKind,
    /// Gyro white-noise density (angle random walk), rad/s/√Hz: EKF3's EK3_GYRO_P_NSE default
    /// (0.015 rad/s, applied per 12 ms filter step, EKF_TARGET_DT) as a density, 0.015 √0.012.
    /// Raised at alignment to what the still window shows (`adapt_imu_noise`).
    /// Source: EK3_GYRO_P_NSE (above).
    pub gyro_noise_rps: f64,
    /// Accelerometer white-noise density (velocity random walk), m/s²/√Hz: the sensor's own.
    /// Raised at alignment to what the still window shows and in flight to what each 1 s window
    /// of first differences shows (vibration; `adapt_imu_noise`, guard/flight_noise.rs). EKF3's
    /// fixed EK3_ACC_P_NSE (0.35 m/s² per 12 ms step, 0.038 as a density) is ten times this for
    /// the vibration of a typical airframe, which the in-flight measurement sees instead.
    /// Source: sensor class: the MPU-6000/6050 product specification's accelerometer noise power
    /// spectral density, 400 µg/√Hz (the classic flight-controller IMU; newer ICM-206xx/42688
    /// and BMI088 parts are quieter); the realistic simulator's 0.0035 sits below it and its
    /// flights stay honest (tests/honesty.rs).
    pub accel_noise_mps2: f64,
    /// Gyro bias random walk (rate random walk), rad/s²/√Hz.
    /// Source: sensor class: consumer MEMS gyros drift by a few °/h within minutes (rate random
    /// walk of order 1e-5–1e-4 rad/s²/√Hz); EKF3's EK3_GBIAS_P_NSE default 1e-3 rad/s² per 12 ms
    /// step is 1.1e-4 as a density, and this is half of it, which the simulator's realistic gyro
    /// (2e-5) sits well inside (tests/honesty.rs).
    pub gyro_bias_rw_rps2: f64,
    /// Accelerometer bias random walk, m/s³/√Hz.
    /// Source: sensor class: MEMS accelerometer bias drift with temperature (about 1 mg over a
    /// flight); EKF3's EK3_ABIAS_P_NSE default 0.02 m/s³ per 12 ms step is 2.2e-3 as a density,
    /// this is half of it (the realistic simulator's accelerometer drift is inside it,
    /// tests/honesty.rs).
    pub accel_bias_rw_mps3: f64,
    /// Gyro bias instability (informational, from `mavins calibrate`), rad/s.
    /// Source: written by `mavins calibrate` from an Allan deviation (IEEE Std 952); 0 = not
    /// measured, unused by the filter.
    pub gyro_bias_instability_rps: f64,
    /// Accelerometer bias instability (informational), m/s².
    /// Source: written by `mavins calibrate` from an Allan deviation (IEEE Std 952); 0 = not
    /// measured, unused by the filter.
    pub accel_bias_instability_mps2: f64,
    /// Raise the gyro/accelerometer noise densities to what the still alignment window shows
    /// (sample σ · √Δt), when that is larger than the configured values (noisy IMUs, vibration),
    /// and in flight the accelerometer's to what each 1 s window of first differences shows
    /// (guard/flight_noise.rs; the airframe's vibration starts with the motors).
    /// Source: physical argument: vibration raises the IMU's noise far above the datasheet and
    /// EKF3's defaults, and a still window measures it directly (Groves 2013, §4.4: noise from
    /// static data); in flight, first differences remove the slow motion and keep the vibration.
    pub adapt_imu_noise: bool,
    /// Initial 1-σ of the gyro bias, rad/s.
    /// Source: sensor class: the turn-on bias of a consumer MEMS gyro left after the autopilot's
    /// own gyro calibration at boot, about 0.3 °/s (ArduPilot INS_GYR_CAL, PX4 in-run bias): 5
    /// mrad/s covers it at 1σ.
    pub gyro_bias_init_sd_rps: f64,
    /// Initial 1-σ of the accelerometer bias, m/s² (autopilots send calibrated IMU data; PX4
    /// even subtracts its EKF2's bias estimates).
    /// Source: sensor class: a calibrated MEMS accelerometer's residual offset, a few mg
    /// (ArduPilot's INS_ACCOFFS calibration; PX4's CAL_ACC*), 0.05 m/s² ≈ 5 mg at 1σ.
    pub accel_bias_init_sd_mps2: f64,
    /// Initial 1-σ of roll and pitch after levelling, deg.
    /// Source: physical argument: levelling from a still window's mean specific force is good to
    /// better than 1° with a few mg of accelerometer bias (tilt error ≈ bias / g); 2° also covers a
    /// start on a slope or a slightly moving deck.
    pub tilt_init_sd_deg: f64,
    /// Initial 1-σ of heading after magnetometer alignment, deg.
    /// Source: sensor class: a calibrated compass's heading error, a few degrees (ArduPilot accepts
    /// calibrations with a 16 mG fit residual, COMPASS_CAL_FIT, ≈ 3–4° of heading in a 0.25 G
    /// horizontal field).
    pub yaw_init_sd_deg: f64,
    /// Use the WGS-84 gravity model (true) or the constant 9.80665 m/s² (false).
    /// Source: the WGS-84 normal gravity formula (NIMA TR8350.2, the notes' navigation equations);
    /// the constant is kept for the notes' flat-earth comparisons.
    pub wgs84_gravity: bool,
    /// Include earth rate and transport rate in the mechanization.
    /// Source: the notes' navigation equations in the NED frame (earth rate 7.292115e-5 rad/s,
    /// WGS-84); off only for comparing with a flat-earth mechanization.
    pub earth_rate: bool,

    /// Use the receiver's reported accuracies (h_acc, v_acc, vel_acc) when they exceed the floors.
    /// Source: the MAVLink GPS_RAW_INT h_acc/v_acc/vel_acc fields are the receiver's own error
    /// estimate (u-blox hAcc/vAcc/sAcc); EKF3 uses them the same way (EK3_GPS_CHECK,
    /// gpsSpdAccuracy).
    pub gps_use_reported_accuracy: bool,
    /// GPS horizontal position white-noise 1-σ floor, m.
    /// Source: a floor below any standalone receiver's real error, so an over-optimistic h_acc
    /// cannot make the filter overconfident (EKF3's EK3_POSNE_M_NSE is 0.5 m and acts as its floor
    /// the same way).
    pub gps_pos_sd_min_m: f64,
    /// GPS vertical position 1-σ floor, m (v_acc is used when larger); wide, so the baro carries
    /// short-term height and GPS only its long-term bias, as on ArduPilot.
    /// Source: ArduPilot EKF3 uses the baro as its primary height (EK3_SRC1_POSZ = baro) and GPS
    /// height only slowly; 5 m keeps GPS height from pulling the short-term height, near EKF3's
    /// ALT_M_NSE (2 m) × its 5σ height gate.
    pub gps_alt_sd_min_m: f64,
    /// GPS velocity 1-σ floor, m/s (vel_acc is used when larger): the Doppler velocity noise of
    /// a standalone receiver (ArduPilot's noisy SITL adds 0.15 m/s). A receiver noisier than
    /// that (or than its report) raises the variance through `gps_vel_noise_max_scale`.
    /// Source: sensor class: Doppler velocity noise of a standalone u-blox M8/M9 receiver
    /// (datasheet velocity accuracy 0.05 m/s 50 %), raised to ArduPilot's noisy-SITL velocity noise
    /// (SIM_GPS_VERR) so that those flights are not overconfident; EKF3's EK3_VELNE_M_NSE floor is
    /// 0.3 m/s.
    pub gps_vel_sd_min_mps: f64,
    /// Smallest scale of the GPS velocity noise variance learnt from the velocity innovations
    /// (innovation-based adaptive estimation, Mohamed & Schwarz 1999): the reported accuracy (or
    /// the floor above) is an upper bound, and a receiver that delivers better than it reports
    /// gets down to this fraction of it (0.5: σ / √2; the realistic simulator reports 0.2 m/s for
    /// 0.1 m/s of noise, but its vibration-free IMU also makes the velocity look better than a
    /// real vehicle's, and the honesty tests, tests/honesty.rs, keep position NEES ≤ 6 at 0.5 and
    /// not at 0.25). 1 turns it off.
    /// Source: the honesty tests (tests/honesty.rs) that set it, as explained above.
    pub gps_vel_noise_min_scale: f64,
    /// Largest scale of the GPS velocity noise variance learnt from the velocity innovations:
    /// a receiver noisier than its report or the floor (ArduPilot's SITL sends no `vel_acc`)
    /// gets up to this many times the floor's variance (4: σ × 2, so 0.3 m/s over the 0.15 m/s
    /// floor). 1 keeps the reported accuracy as an upper bound.
    /// Source: physical argument: 2× the 0.15 m/s floor reaches EKF3's EK3_VELNE_M_NSE floor of
    /// 0.3 m/s, the noisiest receiver its defaults are sized for.
    pub gps_vel_noise_max_scale: f64,
    /// Smallest scale of the horizontal GPS wander variance (`gps_bias_sd_m`²) learnt from the
    /// receiver's own position-minus-Doppler residual (an upper bound of the wander,
    /// aiding/gps/wander.rs). 0.1 keeps σ ≥ 0.22 m at the 0.7 m default: the wander state also
    /// absorbs what the residual cannot see, the along-track error of the latency's
    /// uncertainty (`[delays] sd_ms` 30 ms at a multicopter's 7 m/s cruise, 0.21 m; the
    /// noise-free `box.tlog` replay keeps its horizontal RMSE at 0.09 m with it, 0.12 m at
    /// 0.02) and errors constant over minutes. 1 (with the maximum at 1) turns it off.
    /// Source: physical argument: the along-track error of the `[delays] sd_ms` latency
    /// uncertainty at a multicopter's cruise speed, as above; the data and test that set it:
    /// tests/replay_tlogs.rs (box.tlog no worse than EKF3) and tests/honesty.rs.
    pub gps_bias_noise_min_scale: f64,
    /// Largest scale of the horizontal GPS wander variance: above 1, a receiver whose position
    /// wanders more than modelled widens the model.
    /// Source: physical argument: at the learning window (a fifth of `gps_bias_tau_s`) a wander
    /// that decorrelates faster than the model's looks up to 5× larger, so a ratio above 1 does
    /// not prove a larger wander; 1 keeps the configured wander as the upper bound.
    pub gps_bias_noise_max_scale: f64,
    /// Horizontal 1-σ of the slowly wandering part of the GPS position error (multipath,
    /// atmosphere), m: a first-order Gauss–Markov state per axis, so errors that do not
    /// average out keep the position covariance honest. The white part is `gps_pos_sd_min_m`
    /// or what `h_acc` leaves beyond this.
    /// Source: sensor class: the slowly varying part of a standalone L1 receiver's error
    /// (ionosphere, troposphere, ephemeris, multipath) is about 0.5–1 m per horizontal axis over
    /// minutes (Groves 2013, §9.4 and Table 9.4); 0.7 m.
    pub gps_bias_sd_m: f64,
    /// Vertical 1-σ of the wandering GPS error, m.
    /// Source: sensor class: vertical GPS error is about 1.5× the horizontal (poorer vertical
    /// geometry, VDOP > HDOP; Groves 2013, §9.4).
    pub gps_bias_vert_sd_m: f64,
    /// Correlation time of the wandering GPS error, s.
    /// Source: sensor class: correlation time of the atmospheric and multipath errors of a
    /// standalone receiver, minutes (Groves 2013, §9.4); 60 s is the short end, which keeps the
    /// state honest when the error changes faster.
    pub gps_bias_tau_s: f64,
    /// Estimate the GPS latency online from the fixes' velocities during accelerations
    /// (`[delays] gps_ms` is then the starting value).
    /// Source: physical argument: real receivers' latency (100–250 ms) differs per receiver and
    /// setting; EKF3 needs EK3_GPS_DELAY set by hand, here it is learnt from the data.
    pub gps_delay_auto: bool,
    /// Minimum fix type accepted (3 = 3D).
    /// Source: MAVLink GPS_FIX_TYPE: 3 = 3D fix, the least EKF3 accepts for aiding (its GPS checks
    /// require a 3D fix).
    pub gps_min_fix: u8,
    /// Horizontal accuracy needed to set the origin, m.
    /// Source: EKF3's EK3_GPS_CHECK accuracy test: a fix with hAcc above 5 m (the default
    /// EK3_CHECK_SCALE 100 % of its 5 m limit) is not good enough to start from.
    pub gps_origin_max_hacc_m: f64,
    /// Chi-square gate probability for GPS position and velocity.
    /// Source: χ² gate at 1 − 1e-4 (≈ 3.9σ for one degree of freedom), close to EKF3's 5σ
    /// innovation gates (EK3_POS_I_GATE, EK3_VEL_I_GATE 500 %) but on a proper χ² of the whole
    /// vector.
    pub gps_gate_prob: f64,
    /// GPS position rejected this long (s) raises the glitch flag and a STATUSTEXT.
    /// Source: physical argument: 3 s is 15 fixes in a row at 5 Hz rejected by a gate that passes
    /// all but 1 in 10 000 good ones, which is never noise; short enough to warn an operator before
    /// the position error grows far (inertial drift in 3 s is metres at most).
    pub gps_glitch_timeout_s: f64,
    /// Spoofing check: over `gps_consistency_window_s`, the change of GPS position must match the
    /// integral of GPS velocity within this many metres (horizontal); a slow position-only
    /// ramp fails it and GPS position is refused until the two agree again. 0 disables.
    /// Source: physical argument: a genuine receiver's position change and the integral of its
    /// Doppler velocity agree to a few decimetres over seconds (Doppler is independent of the
    /// ranging errors), so 3 m over 5 s flags a position-only spoof while real noise never comes
    /// near it (tests/faults.rs spoof scenarios).
    pub gps_consistency_max_m: f64,
    /// Window of the spoofing check, s.
    /// Source: physical argument: long enough that the integrated velocity noise (0.2 m/s × √5 s ≈
    /// 0.45 m) stays well under the threshold, short enough to catch a ramp within seconds.
    pub gps_consistency_window_s: f64,
    /// If > 0: after GPS position has been rejected this long (s) with velocity still agreeing,
    /// reset position onto GPS (EKF3-like). 0 disables: a spoofer cannot drag the filter.
    /// Source: GPS is treated as spoofable (the project's threat model): a reset would let whoever
    /// controls the GPS drag the estimate, so it is off; EKF3's behaviour is one setting away.
    pub gps_reset_after_s: f64,

    /// Baro height 1-σ, m.
    /// Source: sensor class: a MEMS baro's (MS5611, BMP388 class) noise is 0.1–0.5 m of height, and
    /// 0.5 m covers its filtered short-term noise with margin; EKF3's EK3_ALT_M_NSE default 2 m
    /// also allows for propwash and ground effect.
    pub baro_sd_m: f64,
    /// Baro bias random walk, m/√s.
    /// Source: sensor class: MEMS baro drift with temperature and weather, about 1 m over ten
    /// minutes (0.02 m/√s × √600 s ≈ 0.5 m); the realistic simulator's 0.5 m / 300 s drift sits
    /// inside it.
    pub baro_bias_rw_mps: f64,
    /// Chi-square gate probability for baro.
    /// Source: the same χ² gate as the GPS's (1 − 1e-4), as EKF3 gates height with its 5σ
    /// EK3_HGT_I_GATE.
    pub baro_gate_prob: f64,

    /// Fuse magnetometer heading.
    /// Source: every autopilot carries a compass and EKF3/EKF2 fuse it by default (EK3_SRC1_YAW =
    /// compass, EKF2_MAG_TYPE auto).
    pub use_mag: bool,
    /// Magnetometer heading 1-σ, deg.
    /// Source: sensor class: a well calibrated compass's heading error, 3° (ArduPilot's
    /// COMPASS_CAL_FIT 16 mG ≈ 3.7° in a 0.25 G horizontal field); EKF3's EK3_YAW_M_NSE 0.5 rad and
    /// PX4's EKF2_HEAD_NOISE 0.3 rad are worst-case defaults.
    pub mag_heading_sd_deg: f64,
    /// Declination random walk, deg/√s (lets GPS-velocity heading refine the magnetic model).
    /// Source: physical argument: the declination does not change over a flight; a slow walk lets
    /// GPS-derived heading correct the model's error over minutes without the compass being able to
    /// drag it.
    pub declination_rw_deg: f64,
    /// Initial 1-σ of the compass heading offset the declination state carries, deg: the World
    /// Magnetic Model's declination error at the origin (GPS gives the position the model is
    /// evaluated at). WMM2025 technical report error model: √(0.26² + (5417 nT / H)²)°, 0.35° at
    /// CMAC (H ≈ 23.8 µT) and ≤ 0.5° wherever H > 12 µT (everywhere but near the magnetic poles).
    /// The compass's own offset is the hard-iron state's (`mag_bias_init_sd_gauss`).
    /// Source: the WMM2025 technical report's declination error model (above).
    pub declination_init_sd_deg: f64,
    /// The same where the autopilot is PX4 (HEARTBEAT.autopilot): PX4 takes its EKF2's
    /// still-converging compass bias out of HIGHRES_IMU, so the heading offset left is EKF2's,
    /// not the model's. 10° keeps tests/data/px4-box.tlog's attitude inside 3σ 99.6 % of the
    /// airborne time (tests/replay_tlogs.rs; 5° gives 90 %, 0.5° 81 %).
    /// Source: the data and test that set it, px4-box.tlog in tests/replay_tlogs.rs (above).
    pub declination_init_sd_px4_deg: f64,
    /// Amplitude of the compass's heading-dependent residual error (hard and soft iron left
    /// after calibration), deg: the declination state, which absorbs it, is let wander by
    /// this much per quarter turn of heading. 0 suits SITL's ideal compass; 1–2 a real one.
    /// Source: 0 for a compass whose hard iron is estimated by the filter's own offset states;
    /// `mag_residual_deg` > 0 only for heading-only setups.
    pub mag_residual_deg: f64,
    /// Initial 1-σ of each axis of the compass's offset left after calibration, body FRD, gauss:
    /// one state per axis, learnt as the heading changes (EKF3's body magnetic field states, PX4
    /// EKF2's mag_B). It carries every body-fixed error of a calibrated compass with the motors
    /// off: the hard iron left (5 mG per axis, a third of ArduPilot's COMPASS_CAL_FIT 16 mG RMS
    /// fit acceptance) and the soft iron left acting on the steady field (cross terms 0.5 % of
    /// the 0.53 G vertical field and scale 1 % of the 0.24 G horizontal one, ≈ 3.5 mG):
    /// √(5² + 3.5²) ≈ 6 mG on the horizontal axes, the ones that turn the heading (≈ 1.5° over
    /// a 0.24 G horizontal field); in flight `mag_motor_sd_gauss` adds to it. The realistic
    /// simulator's compass draws each of them per seed from these σ (sitl CompassResidual).
    /// Source: ArduPilot's COMPASS_CAL_FIT acceptance and the soft-iron class (above).
    pub mag_bias_init_sd_gauss: f64,
    /// Motor and current interference per axis at hover thrust, gauss: a calibrated vehicle's
    /// compass with ArduPilot's default COMPASS_MOTCT = 0 (no compensation) on a GPS mast, 5 mG
    /// (1.5 % of the field, far inside COMPASSMOT's "acceptable" band). It comes and goes with
    /// the motors, so the offset's variance grows by its square at each lift-off and touch-down
    /// (and starts with it when aligned in flight). The realistic simulator draws its compass's
    /// interference from this σ (sitl CompassResidual).
    /// Source: ArduPilot's COMPASS_MOTCT default 0 and COMPASSMOT's acceptable band (above).
    pub mag_motor_sd_gauss: f64,
    /// Soft-iron scale left after calibration, as a fraction of the field: the compass reads
    /// (I + S) m with S's entries of about this size, so the error S m changes with the
    /// attitude and no offset state holds it. It is added to the compass noise per axis as
    /// k·|B| (3-axis fusion) and as k·|B| / |B_h| rad (heading fusion). 0.01: ArduPilot accepts
    /// a calibration's COMPASS_DIA_* / COMPASS_ODI_* anywhere in 0.8–1.2 / ±0.2, and a good
    /// calibration on a GPS mast leaves about 1 % (the realistic simulator's compass: diagonal
    /// 1 %, cross terms 0.5 %, sitl CompassResidual).
    /// Source: ArduPilot's COMPASS_DIA_* / COMPASS_ODI_* calibration class (above).
    pub mag_soft_iron_frac: f64,
    /// Random walk of the hard-iron offset, gauss/√s: EKF3's EK3_MAGB_P_NSE default 1e-4.
    /// Source: EK3_MAGB_P_NSE (above).
    pub mag_bias_rw_gauss: f64,
    /// Initial 1-σ of each horizontal wind component (NED north/east), m/s: a breeze of up to
    /// 10 m/s (Beaufort 5, about the limit small multirotors fly in) at 2σ. The wind states learn
    /// only from an air-data aid (multirotor drag, `[drag]`); without one their variance only grows.
    /// Source: physical argument, above (Beaufort scale).
    pub wind_init_sd_mps: f64,
    /// Horizontal wind random walk, m/s²/√Hz, sized for gusty air: the wind states carry the gusts
    /// as well as the mean wind. EKF3 adds (dt · EK3_WIND_P_NSE)² per 12 ms step (0.2 m/s² by
    /// default, 0.022 as a density, raised with the height rate) and PX4 EKF2_WIND_NSD is 0.05:
    /// both suit steady air, and a steady-wind flight would do better with them.
    /// Source: the simulator's box with drag fusion and 1.5 m/s gusts, whose GPS-loss error is
    /// lowest here (tests/wind_drag.rs).
    pub wind_rw_mps2: f64,
    /// Compass fusion: "auto" (heading on the ground, the 3-axis field once 2.5 m above the
    /// alignment height: EKF3's EK3_MAG_CAL = 3 and EKF3_MAG_FINAL_RESET_ALT), "heading"
    /// (EK3_MAG_CAL = 2) or "field" (3-axis from alignment, EK3_MAG_CAL = 4).
    /// Source: EK3_MAG_CAL default 3 for copters (above).
    pub mag_fusion: MagFusion,
    /// 3-axis compass noise per axis, gauss: the weight heading fusion gives the compass,
    /// mag_heading_sd_deg (3°) over a 0.3 G horizontal field, so the compass counts the same
    /// on both sides of the switch (EKF3's EK3_MAG_M_NSE default 0.05 G is 3× larger). Raised
    /// at alignment to the still window's spread when that is larger.
    /// Source: matched to `mag_heading_sd_deg`, as explained above.
    pub mag_field_sd_gauss: f64,
    /// Initial 1-σ of the earth-field state along the field, gauss, about the World Magnetic
    /// Model at the origin turned to the learnt declination: 0.02 G = 4 % of a 0.5 G field, the
    /// scale error a compass calibration may leave (ArduPilot accepts diagonal soft-iron
    /// COMPASS_DIA_* 0.8–1.2). A scale error does not turn the field: across it the state starts
    /// with the model's own direction error (WMM2025 inclination 0.20°; the horizontal direction
    /// is the declination state's), mag_field.rs.
    /// Source: ArduPilot's COMPASS_DIA_* limits and the WMM2025 inclination error (above).
    pub mag_earth_init_sd_gauss: f64,
    /// Random walk of the earth-field state, gauss/√s: the body offset's, EK3_MAGB_P_NSE 1e-4
    /// (the earth's field does not change over a flight; EKF3's EK3_MAGE_P_NSE 1e-3 would let
    /// its direction, and with it the heading in a hover, wander 5° in five minutes).
    /// Source: EK3_MAGB_P_NSE (above), with the physical argument given.
    pub mag_earth_rw_gauss: f64,
    /// Magnetic-anomaly check against the World Magnetic Model at the origin: a field whose
    /// strength differs by more than this (gauss) is not fused (PX4 EKF2_MAG_CHK_STR default 0.2).
    /// 0 turns it off.
    /// Source: PX4 EKF2_MAG_CHK_STR (above).
    pub mag_check_strength_gauss: f64,
    /// The same for the inclination, deg (PX4 EKF2_MAG_CHK_INC default 20). 0 turns it off.
    /// Source: PX4 EKF2_MAG_CHK_INC (above).
    pub mag_check_incl_deg: f64,
    /// Decimal year for the World Magnetic Model.
    /// Source: the epoch of the World Magnetic Model in use (WMM2025, valid 2025.0–2030.0), at the
    /// middle of the current year.
    pub wmm_year: f64,
    /// Chi-square gate probability for magnetometer heading.
    /// Source: the same χ² gate as the GPS's; EKF3 gates the compass tighter (EK3_MAG_I_GATE 300 %
    /// = 3σ) because it fuses the raw field.
    pub mag_gate_prob: f64,

    /// Fuse synthetic zero sideslip on fixed-wing aircraft (from HEARTBEAT.type): on, as
    /// ArduPilot EKF3 always does for planes (PX4 EKF2 has it behind EKF2_FUSE_BETA).
    /// Source: EKF3's FuseSideslip for planes (above).
    pub use_sideslip: bool,
    /// 1-σ of the synthetic sideslip, rad: ArduPilot EKF3's R_BETA = 0.03 rad² in FuseSideslip
    /// (√0.03 ≈ 0.17 rad, ~10°; PX4's EKF2_BETA_NOISE is 0.3 rad).
    /// Source: EKF3's R_BETA (above).
    pub sideslip_sd_rad: f64,
    /// Fuse the true airspeed from a pitot's measured differential pressure
    /// (SCALED_PRESSURE.press_diff, ArduPlane's and PX4's first airspeed sensor) when the
    /// autopilot sends one, learning the pitot's scale in flight. Off by default: in steady wind
    /// it lowers a plane's wind error ~3× and its error over a 30 s GPS loss 2–20 %, but in gusty
    /// air (`mavins sim --wind 4,60,1.5`) the wind states' random walk (`wind_rw_mps2`) cannot
    /// follow the gusts, the learnt scale absorbs them and a 30 s GPS loss grew 2.8 → 18.6 m
    /// (tests/airspeed.rs, docs/estimator-sensors.md).
    /// Source: the simulated plane's tests (tests/airspeed.rs: steady wind) and its gusty-air runs
    /// (docs/estimator-sensors.md).
    pub use_airspeed: bool,
    /// 1-σ of the true airspeed, m/s: EKF3's EK3_EAS_M_NSE and PX4's EKF2_EAS_NOISE default.
    /// Source: EK3_EAS_M_NSE / EKF2_EAS_NOISE (above).
    pub airspeed_sd_mps: f64,
    /// Prior 1-σ of the pitot's airspeed scale factor k (TAS_pitot = k |v − w|, learnt in flight
    /// from GPS, as PX4's airspeed_selector scale and ArduPilot's ARSPD_AUTOCAL learn theirs):
    /// 0.1 covers ArduPilot's default ARSPD_RATIO 1.9936 against Bernoulli's 2/ρ₀ = 1.633
    /// (a pitot that needs the default ratio reads k = √(1.633/1.9936) = 0.905).
    /// Source: ArduPilot's ARSPD_RATIO default (above).
    pub airspeed_scale_init_sd: f64,
    /// Random walk of the pitot's airspeed scale factor, 1/√s: PX4's ASPD_SCALE_NSD (1e-4).
    /// Source: PX4's ASPD_SCALE_NSD default.
    pub airspeed_scale_rw: f64,
    /// Fuse the autopilot's own ATTITUDE as a measurement (off: keeps the comparison independent).
    /// Source: the daemon's purpose: a second opinion independent of the autopilot's EKF.
    pub use_attitude: bool,
    /// 1-σ of the autopilot attitude when fused, deg.
    /// Source: the accuracy ArduPilot and PX4 claim for their attitude in flight (EKF3's tilt error
    /// estimate, typically well under 1°), so the autopilot counts as one good sensor, never as
    /// truth.
    pub attitude_sd_deg: f64,
    /// Fuse vision position, odometry / wheel speed and ranges (UWB anchors, rangefinder)
    /// when the link delivers them.
    /// Source: these sources exist only when the vehicle has the sensor, and EKF3/EKF2 fuse them
    /// when configured (EK3_SRC options, EKF2_EV_CTRL).
    pub use_aux_aiding: bool,
    /// Chi-square gate probability for vision, odometry, wheel speed, range and flow.
    /// Source: the same χ² gate as the GPS's.
    pub aux_gate_prob: f64,
    /// Optical-flow rate noise 1-σ, rad/s.
    /// Source: EKF3's EK3_FLOW_M_NSE default 0.25 rad/s and PX4's EKF2_OF_N_MIN 0.15 rad/s are for
    /// worst-case textures; 0.1 rad/s is a PX4Flow/PMW3901 class sensor over good texture, with the
    /// quality gate below rejecting the rest.
    pub flow_sd_rps: f64,
    /// Lowest OPTICAL_FLOW_RAD quality (0–255) that is fused.
    /// Source: sensor class: PX4Flow / PMW3901 sensors report 0–255 from the image texture; 50 (20
    /// %) keeps out the low-texture frames, where PX4's EKF2_OF_QMIN default 1 is the permissive
    /// end.
    pub flow_min_quality: u8,

    /// IMU gaps longer than this (s) are not integrated across.
    /// Source: physical argument: 0.25 s is 50 samples of a 200 Hz stream; integrating across a
    /// longer gap would assume constant motion for longer than a multirotor's attitude time
    /// constant.
    pub imu_max_gap_s: f64,
    /// Length of the state history used to fuse delayed measurements, s.
    /// Source: physical argument: the slowest delayed sensor (a GPS receiver, 100–250 ms, plus the
    /// timing uncertainty) must fit with margin; EKF3 keeps obs buffers sized for EK3_GPS_DELAY up
    /// to 250 ms the same way.
    pub history_s: f64,
    /// Longest interval between two covariance predictions, s: the mechanization runs every IMU
    /// step and accumulates the prediction, which runs when this much IMU time has passed, when
    /// the body has turned through `cov_max_angle_rad`, and before every measurement update
    /// (at a 50 Hz IMU, one step of 0.02 s may already exceed it: then every step predicts).
    /// Source: ArduPilot EKF2/EKF3's covTimeStepMax (0.1 s, AP_NavEKF2.h/AP_NavEKF3.h), which
    /// accumulates its covariance prediction the same way; physical argument: with the second-order
    /// transition (predict.rs) the truncation error over 0.1 s is the third-order position ×
    /// gyro-bias term, [f×] C T³/6 (1.6 mm of position per rad/s of gyro-bias error), and the shared logs and the
    /// simulator suites score the same at 0.02, 0.05 and 0.1 s.
    pub cov_max_interval_s: f64,
    /// Largest body rotation between two covariance predictions, rad (|Δθ| of the bias-corrected
    /// gyro increments summed, about all three axes): the prediction uses the end attitude for
    /// the whole interval, so a fast turn predicts sooner.
    /// Source: ArduPilot EKF2/EKF3's covDelAngMax (0.05 rad, AP_NavEKF2.h/AP_NavEKF3.h), which
    /// bounds the length of the summed delta angle (the sum of magnitudes here is never smaller);
    /// physical argument: 0.05 rad of rotation moves the C_nb · bias terms of F by 5 %.
    pub cov_max_angle_rad: f64,
    /// Largest fraction of a position or velocity variance the pending covariance prediction
    /// may hold back before it runs (the growth T² P_vel of position and T² [f×] P_att [f×]ᵀ of
    /// velocity over the pending interval T, core.rs): what is read between predictions (the
    /// 50 Hz outputs, their NEES) lacks at most this much of the growth.
    /// Source: physical argument: a variance read up to 10 % short inflates the NEES by at most
    /// 10 %; the simulator's reset scheme (tests/sim_cli.rs, a velocity uncertain to metres per
    /// second) read 10× its position NEES with 0.1 s between predictions and no such bound,
    /// while the aided filter never reaches it.
    pub cov_max_growth: f64,
    /// Accelerometer/gyro thresholds for the stationary test used by alignment.
    /// Source: physical argument: a vehicle on the ground with motors off shows well under 0.05
    /// m/s² of accelerometer noise (a MEMS accelerometer's 100–400 µg/√Hz at a 100 Hz bandwidth);
    /// 0.15 m/s² accepts vibration from idling motors while walking or carrying the vehicle exceeds
    /// it.
    pub static_accel_sd_mps2: f64,
    /// Source: physical argument: a still vehicle's gyro noise is a few mrad/s; 0.02 rad/s (≈ 1
    /// °/s) accepts idling-motor vibration while any real rotation exceeds it.
    pub static_gyro_sd_rps: f64,
    /// Align anyway after this long (s) without a stationary window.
    /// Source: physical argument: a vehicle started in motion never shows a still window; after 10
    /// s (a few periods of any pattern flight's turns) it aligns in motion with wide priors
    /// (docs/robustness.md).
    pub align_timeout_s: f64,
    /// Sensor delays (`[delays]`, not part of this table; the pipeline copies them in).
    #[serde(skip)]
    pub delays: Delays,
    /// Multirotor drag model (`[drag]`, not part of this table; the pipeline copies it in).
    #[serde(skip)]
    pub drag: DragConfig,
}

impl Default for FilterConfig {
    fn default() -> Self {
        Self {
            kind: FilterKind::Eskf,
            gyro_noise_rps: 0.0016,
            accel_noise_mps2: 0.0039,
            gyro_bias_rw_rps2: 5e-5,
            accel_bias_rw_mps3: 1e-3,
            gyro_bias_instability_rps: 0.0,
            accel_bias_instability_mps2: 0.0,
            adapt_imu_noise: true,
            gyro_bias_init_sd_rps: 0.005,
            accel_bias_init_sd_mps2: 0.05,
            tilt_init_sd_deg: 2.0,
            yaw_init_sd_deg: 5.0,
            wgs84_gravity: true,
            earth_rate: true,
            gps_use_reported_accuracy: true,
            gps_pos_sd_min_m: 0.3,
            gps_alt_sd_min_m: 5.0,
            gps_vel_sd_min_mps: 0.15,
            gps_vel_noise_min_scale: 0.5,
            gps_vel_noise_max_scale: 4.0,
            gps_bias_noise_min_scale: 0.1,
            gps_bias_noise_max_scale: 1.0,
            gps_bias_sd_m: 0.7,
            gps_bias_vert_sd_m: 1.0,
            gps_bias_tau_s: 60.0,
            gps_delay_auto: true,
            gps_min_fix: 3,
            gps_origin_max_hacc_m: 5.0,
            gps_gate_prob: 0.9999,
            gps_glitch_timeout_s: 3.0,
            gps_consistency_max_m: 3.0,
            gps_consistency_window_s: 5.0,
            gps_reset_after_s: 0.0,
            baro_sd_m: 0.5,
            baro_bias_rw_mps: 0.02,
            baro_gate_prob: 0.9999,
            use_mag: true,
            mag_heading_sd_deg: 3.0,
            declination_rw_deg: 0.005,
            declination_init_sd_deg: 0.5,
            declination_init_sd_px4_deg: 10.0,
            mag_residual_deg: 0.0,
            mag_bias_init_sd_gauss: 0.006,
            mag_motor_sd_gauss: 0.005,
            mag_soft_iron_frac: 0.01,
            mag_bias_rw_gauss: 1e-4,
            mag_fusion: MagFusion::Auto,
            mag_field_sd_gauss: 0.015,
            mag_earth_init_sd_gauss: 0.02,
            mag_earth_rw_gauss: 1e-4,
            wind_init_sd_mps: 5.0,
            wind_rw_mps2: 0.2,
            mag_check_strength_gauss: 0.2,
            mag_check_incl_deg: 20.0,
            wmm_year: 2026.5,
            mag_gate_prob: 0.9999,
            use_sideslip: true,
            sideslip_sd_rad: 0.17,
            use_airspeed: false,
            airspeed_sd_mps: 1.4,
            airspeed_scale_init_sd: 0.1,
            airspeed_scale_rw: 1e-4,
            use_attitude: false,
            attitude_sd_deg: 1.0,
            use_aux_aiding: true,
            aux_gate_prob: 0.9999,
            flow_sd_rps: 0.1,
            flow_min_quality: 50,
            imu_max_gap_s: 0.25,
            history_s: 2.0,
            cov_max_interval_s: 0.1,
            cov_max_angle_rad: 0.05,
            cov_max_growth: 0.1,
            static_accel_sd_mps2: 0.15,
            static_gyro_sd_rps: 0.02,
            align_timeout_s: 10.0,
            delays: Delays::default(),
            drag: DragConfig::default(),
        }
    }
}

/// The `[drag]` table: the multirotor drag model and its measurement noise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DragConfig {
    /// Ballistic coefficient along body x, kg/m² (EK3_DRAG_BCOEF_X, PX4 EKF2_BCOEF_X); 0 leaves
    /// the bluff-body term out. Default 0 = off, as EKF3 ships it (drag fusion runs when any
    /// coefficient is > 0). `mavins calibrate drag FLIGHT.tlog` fits it.
    /// Source: EK3_DRAG_BCOEF_X (above).
    pub bcoef_x: f64,
    /// Ballistic coefficient along body y, kg/m² (EK3_DRAG_BCOEF_Y, PX4 EKF2_BCOEF_Y); default 0.
    /// Source: EK3_DRAG_BCOEF_Y (above).
    pub bcoef_y: f64,
    /// Rotor momentum-drag coefficient, 1/s (EK3_DRAG_MCOEF, PX4 EKF2_MCOEF); default 0 as EKF3's.
    /// Source: EK3_DRAG_MCOEF (above).
    pub mcoef: f64,
    /// 1-σ of the averaged specific-force measurement, m/s² (EK3_DRAG_M_NSE default).
    /// Source: EK3_DRAG_M_NSE default 0.5 m/s².
    pub noise_mps2: f64,
}

impl Default for DragConfig {
    fn default() -> Self {
        Self {
            bcoef_x: 0.0,
            bcoef_y: 0.0,
            mcoef: 0.0,
            noise_mps2: 0.5,
        }
    }
}

impl DragConfig {
    /// Drag fusion runs when a coefficient is set (EKF3: EK3_DRAG_BCOEF_X/Y or MCOEF > 0).
    pub fn enabled(&self) -> bool {
        self.bcoef_x > 0.0 || self.bcoef_y > 0.0 || self.mcoef > 0.0
    }
}
