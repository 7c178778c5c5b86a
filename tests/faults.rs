//! Faults in flight, on the built-in simulator's figure-eight flight (copter at up to ~10 m/s;
//! truth known): an autopilot reboot (3 s of silence, then a new boot clock), a 1 s burst of saturated
//! RAW_IMU samples, a forged RAW_IMU stamped 2^64−1, and an unpaced flood of the stream with 70 %
//! of the datagrams dropped and the stream looping. Each must leave the estimate finite and
//! flowing, back within 5 m of truth within 30 s, and truth inside its 3σ around the fault.
//! (The figure-eight flight: on the box flight, seed 7, attitude coverage from 55 s on is 95.0 %
//! with no fault at all, too close to the bound to tell faults apart.) Also: vision before GPS
//! must not block GPS.

#[path = "support/window.rs"]
mod window;

use mavins::config::Config;
use mavins::link::tlog::{TlogReader, TlogWriter};
use mavins_sitl::faults::{Faults, Reboot, TimeWindow};
use mavins_sitl::scenario::Scenario;
use mavins_sitl::sensors::NoiseProfile;
use mavins_sitl::simulator::{SimConfig, Simulator, DEFAULT_EPOCH_US};
use window::{all_finite, output_gaps, replay_bytes, score_rx_window};

/// Fault time, s of simulation: the box flight is cruising.
const T_FAULT_S: f64 = 80.0;
/// Run length, s.
const DURATION_S: f64 = 150.0;
/// Recovery time allowed, s.
const RECOVER_S: f64 = 30.0;

fn sim_tlog(faults: Faults) -> Vec<u8> {
    let mut cfg = SimConfig::new(Scenario::FigureEight, 7, NoiseProfile::Realistic);
    cfg.duration_s = Some(DURATION_S);
    cfg.faults = faults;
    let mut sim = Simulator::new(cfg).expect("valid config");
    let mut out = Vec::new();
    sim.write_tlog_to(&mut out).expect("tlog to memory");
    out
}

/// Receipt time of simulation time `t_s` (µs), with receipt time compressed by `squeeze`.
fn rx(t_s: f64, squeeze: f64) -> f64 {
    DEFAULT_EPOCH_US as f64 + t_s * 1e6 / squeeze
}

/// Replay, then check finiteness, flow, recovery within 30 s of `t_fault_s` and coverage from
/// the fault to the end. Returns (max error after recovery m, coverage pos/vel/att %).
fn check(name: &str, tlog: &[u8], t_fault_s: f64, t_end_s: f64, squeeze: f64) -> (f64, [f64; 3]) {
    let res = replay_bytes(tlog, &Config::default());
    let track = &res.track;
    assert!(
        all_finite(track),
        "{name}: a non-finite estimate was emitted"
    );
    let (gap_s, last_rx) = output_gaps(track).expect("estimates");
    // Flowing: the longest pause (a re-alignment) is seconds, and output runs to the end.
    assert!(
        gap_s * squeeze < 8.0,
        "{name}: estimates paused {:.1} s",
        gap_s * squeeze
    );
    assert!(
        last_rx > rx(t_end_s - 2.0, squeeze),
        "{name}: estimates stopped at {:.1} s",
        (last_rx - rx(0.0, squeeze)) * 1e-6 * squeeze
    );
    let ground = track.truth.first().copied();
    let after = score_rx_window(
        track,
        ground,
        rx(t_fault_s + RECOVER_S, squeeze),
        rx(t_end_s, squeeze),
        false,
    )
    .expect("scored after recovery");
    let around = score_rx_window(
        track,
        ground,
        rx(t_fault_s - 5.0, squeeze),
        rx(t_end_s, squeeze),
        false,
    )
    .expect("scored around the fault");
    let cov = around.consistency.within_3sigma.map(|c| 100.0 * c);
    println!(
        "| {name} | {:.2} | {:.2} | {:.1} / {:.1} / {:.1} | {:.1} |",
        after.max_horiz_airborne_m,
        around.max_horiz_airborne_m,
        cov[0],
        cov[1],
        cov[2],
        gap_s * squeeze
    );
    for e in &res.events {
        println!("    {:.2} s {}", e.t_us as f64 * 1e-6, e.text);
    }
    assert!(
        after.max_horiz_airborne_m < 5.0,
        "{name}: {:.2} m from truth 30 s after the fault",
        after.max_horiz_airborne_m
    );
    for (g, c) in ["position", "velocity", "attitude"].iter().zip(cov) {
        assert!(c >= 95.0, "{name}: truth inside 3-sigma {c:.1} % for {g}");
    }
    (after.max_horiz_airborne_m, cov)
}

fn header() {
    println!("| fault | max horiz error after 30 s, m | max horiz error from the fault, m | truth in 3σ from the fault pos / vel / att % | longest output pause, s |");
    println!("|---|---|---|---|---|");
}

#[test]
fn autopilot_reboot_in_flight() {
    header();
    let tlog = sim_tlog(Faults {
        reboot: vec![Reboot {
            at_s: T_FAULT_S,
            outage_s: 3.0,
        }],
        ..Default::default()
    });
    check(
        "reboot (3 s, new boot clock)",
        &tlog,
        T_FAULT_S,
        DURATION_S,
        1.0,
    );
}

#[test]
fn one_second_of_saturated_imu() {
    header();
    let tlog = sim_tlog(Faults {
        imu_saturation: vec![TimeWindow {
            start_s: T_FAULT_S,
            end_s: T_FAULT_S + 1.0,
        }],
        ..Default::default()
    });
    check("saturated IMU 1 s", &tlog, T_FAULT_S, DURATION_S, 1.0);
}

#[test]
fn forged_imu_time_2_pow_64_minus_1() {
    header();
    let tlog = sim_tlog(Faults {
        forged_imu_time_s: vec![T_FAULT_S],
        ..Default::default()
    });
    let (err, _) = check("RAW_IMU time 2^64-1", &tlog, T_FAULT_S, DURATION_S, 1.0);
    // Nothing to recover from: the forged frame is simply not used.
    assert!(err < 2.0);
}

/// The stream as an unpaced flood delivers it: receipt time squeezed 50×, 70 % of the frames
/// dropped (a fixed pseudo-random pattern), and the whole stream sent twice in a row (its boot
/// clock jumps back at the loop: a new epoch, the vehicle back on the ground at the start).
#[test]
fn flood_with_drops_and_a_looping_stream() {
    header();
    const SQUEEZE: f64 = 50.0;
    let tlog = sim_tlog(Faults::default());
    let frames: Vec<_> = TlogReader::new(tlog.as_slice()).collect();
    let mut w = TlogWriter::new(Vec::new());
    let mut lcg: u64 = 0x2545_f491_4f6c_dd1d;
    let span_us = DURATION_S * 1e6;
    for lap in 0..2u64 {
        for f in &frames {
            lcg = lcg
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            if (lcg >> 33) % 100 < 70 {
                continue;
            }
            let t = (f.rx_us - DEFAULT_EPOCH_US) as f64 + lap as f64 * span_us;
            w.write_raw(DEFAULT_EPOCH_US + (t / SQUEEZE) as u64, &f.raw)
                .expect("write to memory");
        }
    }
    let flood = w.into_inner();
    // Second lap starts at DURATION_S on the (unsqueezed) receipt clock; the vehicle is in the
    // air from 25 s of the lap: recovery is judged 30 s after the loop, over the lap's cruise.
    check(
        "flood: 70 % dropped, stream looping",
        &flood,
        DURATION_S + T_FAULT_S - RECOVER_S,
        2.0 * DURATION_S,
        SQUEEZE,
    );
}

#[path = "support/still_vehicle.rs"]
mod still_vehicle;

/// Vision arriving before GPS makes up an origin where the vehicle is (latitude and longitude
/// 0 without a fix); when GPS appears, the origin is re-anchored at the fix and GPS fused.
#[test]
fn vision_before_gps_does_not_block_gps() {
    use mavins::estimate::AidKind;
    use mavins::filter::{Estimator, FilterConfig};
    use mavins::sample::{SampleData, VisionPosition};
    use nalgebra::Vector3;
    use still_vehicle::{feed, feed_still, sample, LAT, LON};
    let mut est = Estimator::new(FilterConfig::default());
    let mut vision = |e: &mut Estimator, t: u64| {
        if t.is_multiple_of(100_000) {
            e.push(&sample(
                t,
                SampleData::Vision(VisionPosition {
                    pos_ned_m: Vector3::new(1.0, 2.0, -3.0),
                    sigma_m: Vector3::repeat(0.05),
                }),
            ));
        }
    };
    let t = feed(&mut est, 1_000_000, 15, None, &mut vision);
    assert!(est.estimate().expect("aligned on vision").lat_rad.abs() < 1e-6);
    feed_still(&mut est, t, 10, 0.0);
    let e = est.estimate().expect("aligned");
    let gps = e.aid_status(AidKind::GpsPos);
    assert!(gps.fused_count >= 40, "GPS fused {} times", gps.fused_count);
    let err_m =
        ((e.lat_rad - LAT).powi(2) + ((e.lon_rad - LON) * LAT.cos()).powi(2)).sqrt() * 6.371e6;
    assert!(err_m < 1.0, "{err_m} m from the GPS position");
}
