//! 3-axis compass fusion (src/filter/aiding/mag_field.rs) on the built-in simulator, whose
//! compass has a known hard-iron offset and field: what the filter learns is checked against
//! the simulator's own values, and against heading-only fusion of the same flight.
//!
//! The simulated compass here has no soft iron (the 3-axis model has none either, so a
//! soft-iron residual would leak into the learnt offset) and a hard iron of (8, −6, 5) mG,
//! about 1.6× the default prior's 5 mG per axis; the figure-eight's turns make it observable.

use mavins::config::Config;
use mavins::filter::config::MagFusion;
use mavins::filter::estimator::CompassLearnt;
use mavins::simrun::fast::{replay_bytes, simulate_tlog};
use mavins_sitl::{NoiseProfile, Scenario, SimConfig};
use nalgebra::{Matrix3, Vector3};

const HARD_IRON: [f64; 3] = [0.008, -0.006, 0.005];

fn flight(seed: u64) -> (SimConfig, Vec<u8>) {
    let mut sim = SimConfig::new(Scenario::FigureEight, seed, NoiseProfile::Realistic);
    sim.sensors.mag.hard_iron_gauss = Vector3::from(HARD_IRON);
    sim.sensors.mag.soft_iron = Matrix3::identity();
    let bytes = simulate_tlog(&sim).expect("simulator runs");
    (sim, bytes)
}

fn learnt(bytes: &[u8], fusion: MagFusion) -> CompassLearnt {
    let mut cfg = Config::default();
    cfg.filter.mag_fusion = fusion;
    let res = replay_bytes(bytes, &cfg, 10.0).expect("replay of the simulated flight");
    res.compass.expect("the estimator aligned")
}

/// Per axis: |estimate − truth| in units of the estimate's σ.
fn z_scores(est: &[f64; 3], sd: &[f64; 3], truth: &[f64; 3]) -> [f64; 3] {
    std::array::from_fn(|i| (est[i] - truth[i]).abs() / sd[i])
}

#[test]
fn field_fusion_learns_the_offset_and_the_earth_field() {
    for seed in [1, 2] {
        let (sim, bytes) = flight(seed);
        let c = learnt(&bytes, MagFusion::Auto);
        println!("seed {seed} auto:    {c}");
        // The earth field was learnt (3-axis fusion started once airborne) and agrees with
        // the simulator's within 3σ; the offset likewise, and both σ shrank from their priors.
        let (Some(earth), Some(earth_sd)) = (c.earth_ned_gauss, c.earth_sd_gauss) else {
            panic!("seed {seed}: 3-axis fusion never started");
        };
        let field = sim.magnetic_field.ned_gauss();
        let ze = z_scores(&earth, &earth_sd, &field.into());
        let zb = z_scores(&c.bias_gauss, &c.bias_sd_gauss, &HARD_IRON);
        assert!(
            ze.iter().all(|&z| z < 3.0),
            "seed {seed}: earth field off by {ze:?} σ"
        );
        assert!(
            zb.iter().all(|&z| z < 3.0),
            "seed {seed}: offset off by {zb:?} σ"
        );
        let prior = Config::default().filter;
        assert!(
            c.bias_sd_gauss
                .iter()
                .all(|&s| s < 0.6 * prior.mag_bias_init_sd_gauss),
            "seed {seed}: offset σ {:?} barely below the prior",
            c.bias_sd_gauss
        );
        assert!(
            earth_sd
                .iter()
                .all(|&s| s < 0.6 * prior.mag_earth_init_sd_gauss),
            "seed {seed}: earth-field σ {earth_sd:?} barely below the prior"
        );
        // Heading-only fusion of the same flight learns no earth field, and the vertical
        // offset (which turns only the tilt terms of a heading) less well than the 3-axis.
        let h = learnt(&bytes, MagFusion::Heading);
        println!("seed {seed} heading: {h}");
        assert!(
            h.earth_ned_gauss.is_none(),
            "seed {seed}: heading fusion set a field"
        );
        assert!(
            c.bias_sd_gauss[2] < h.bias_sd_gauss[2],
            "seed {seed}: vertical offset σ {} (3-axis) not below {} (heading)",
            c.bias_sd_gauss[2],
            h.bias_sd_gauss[2]
        );
    }
}
