//! The GPS latency is learnt from the fixes: the simulated vehicle's receiver reports fixes
//! 200 ms old while the default configuration starts from 80 ms. Scored against the
//! simulator's exact truth (SIM_STATE in the simulated tlog), as `mavins replay` scores it.

use mavins::config::Config;
use mavins::link::tlog::TlogReader;
use mavins::replay::{replay_reader, ReplayOptions, ReplayResult};
use mavins::report::score::score;
use mavins::simrun::fast::simulate_tlog;
use mavins_sitl::{NoiseProfile, Scenario, SimConfig};

const LAG_S: f64 = 0.2;

fn replay(sim: &SimConfig, auto: bool) -> ReplayResult {
    let bytes = simulate_tlog(sim).expect("simulator runs");
    let mut cfg = Config::default();
    cfg.filter.gps_delay_auto = auto;
    // The simulator's IMU is not low-pass filtered.
    cfg.delays.imu_ms = 0.0;
    replay_reader(
        TlogReader::new(&bytes[..]),
        bytes.len() as u64,
        &cfg,
        &ReplayOptions::default(),
    )
    .expect("replay")
}

/// The latency the estimator settled on, from its last "re-estimated" event.
fn learnt_ms(r: &ReplayResult) -> Option<f64> {
    r.events
        .iter()
        .rev()
        .find_map(|e| e.text.split("fixes: ").nth(1))
        .and_then(|t| t.split(" ms").next())
        .and_then(|v| v.parse().ok())
}

#[test]
fn a_late_receiver_is_found_and_fused_at_its_time() {
    for (scenario, seed) in [(Scenario::FigureEight, 11), (Scenario::Box, 12)] {
        let mut sim = SimConfig::new(scenario, seed, NoiseProfile::Realistic);
        sim.sensors.gps.lag_s = LAG_S;
        let fixed = replay(&sim, false);
        let auto = replay(&sim, true);
        let ms = learnt_ms(&auto).expect("a latency event");
        let rmse = |r: &ReplayResult| {
            let s = score(&r.track).expect("truth in the simulated log");
            (s.mavins_airborne.values[3], s.mavins_airborne.values[5])
        };
        let ((h_fixed, v_fixed), (h_auto, v_auto)) = (rmse(&fixed), rmse(&auto));
        println!(
            "{scenario} seed {seed}: receiver lag {:.0} ms, learnt {ms:.0} ms; horizontal RMSE {h_fixed:.3} -> {h_auto:.3} m, velocity {v_fixed:.3} -> {v_auto:.3} m/s",
            LAG_S * 1e3
        );
        assert!(
            (ms - LAG_S * 1e3).abs() <= 30.0,
            "{scenario}: learnt {ms} ms for a {LAG_S} s lag"
        );
        assert!(
            v_auto < v_fixed,
            "{scenario}: velocity RMSE {v_auto:.3} not below {v_fixed:.3} with the fixed 80 ms"
        );
    }
}
