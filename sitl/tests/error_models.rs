//! Each error model of the notes ("Common error models": bias, scale factor, nonlinearity,
//! ± asymmetry, dead zone, quantization; plus saturation, white noise, random walk and
//! Gauss–Markov drift) against its definition. Statistical checks use bounds of ≥ 5 standard
//! errors of the estimator, with fixed seeds.

use mavins_sitl::{Deterministic, ErrorModel, Stochastic};
use rand::rngs::StdRng;
use rand::SeedableRng;

fn det(d: Deterministic) -> ErrorModel {
    ErrorModel::new(d, Stochastic::default())
}

fn rng(seed: u64) -> StdRng {
    StdRng::seed_from_u64(seed)
}

fn sweep() -> impl Iterator<Item = f64> {
    (-200..=200).map(|i| i as f64 * 0.37)
}

#[test]
fn bias_adds_a_constant() {
    let mut m = det(Deterministic {
        bias: 0.25,
        ..Default::default()
    });
    for x in sweep() {
        assert!((m.measure(x, 0.01, &mut rng(1)) - (x + 0.25)).abs() < 1e-12);
    }
}

#[test]
fn scale_factor_multiplies_by_one_plus_k() {
    let mut m = det(Deterministic {
        scale_factor: 0.03,
        ..Default::default()
    });
    for x in sweep() {
        assert!((m.measure(x, 0.01, &mut rng(1)) - 1.03 * x).abs() < 1e-12);
    }
}

#[test]
fn nonlinearity_adds_a_quadratic_term() {
    let mut m = det(Deterministic {
        nonlinearity: 1e-3,
        ..Default::default()
    });
    // The error y − x is exactly k₂ x²: even in x, growing with the square.
    for x in sweep() {
        let e = m.measure(x, 0.01, &mut rng(1)) - x;
        assert!((e - 1e-3 * x * x).abs() < 1e-12);
    }
}

#[test]
fn asymmetry_gives_different_slopes_for_positive_and_negative_inputs() {
    let mut m = det(Deterministic {
        scale_factor: 0.01,
        asymmetry: 0.04,
        ..Default::default()
    });
    let r = &mut rng(1);
    let pos = (m.measure(10.0, 0.01, r) - m.measure(5.0, 0.01, r)) / 5.0;
    let neg = (m.measure(-5.0, 0.01, r) - m.measure(-10.0, 0.01, r)) / 5.0;
    assert!((pos - 1.03).abs() < 1e-12, "{pos}");
    assert!((neg - 0.99).abs() < 1e-12, "{neg}");
}

#[test]
fn dead_zone_outputs_zero_inside_the_band_and_the_input_outside() {
    let mut m = det(Deterministic {
        dead_zone: 0.5,
        ..Default::default()
    });
    let r = &mut rng(1);
    for x in [-0.5, -0.3, -1e-9, 0.0, 0.2, 0.4999, 0.5] {
        assert_eq!(m.measure(x, 0.01, r), 0.0, "x = {x}");
    }
    for x in [-3.0, -0.5001, 0.51, 2.0] {
        assert_eq!(m.measure(x, 0.01, r), x);
    }
}

#[test]
fn quantization_rounds_to_the_step_with_uniform_error() {
    let q = 0.1;
    let mut m = det(Deterministic {
        quantization: q,
        ..Default::default()
    });
    let r = &mut rng(1);
    let n = 100_000;
    let mut sum_sq = 0.0;
    for i in 0..n {
        let x = -50.0 + 100.0 * (i as f64 + 0.5) / n as f64;
        let y = m.measure(x, 0.01, r);
        let steps = y / q;
        assert!(
            (steps - steps.round()).abs() < 1e-9,
            "{y} is not a multiple of {q}"
        );
        assert!((y - x).abs() <= q / 2.0 + 1e-12);
        sum_sq += (y - x).powi(2);
    }
    // Uniform quantization error: variance q²/12.
    let var = sum_sq / n as f64;
    assert!((var / (q * q / 12.0) - 1.0).abs() < 0.01, "{var}");
}

#[test]
fn saturation_clamps_the_output() {
    let mut m = det(Deterministic {
        saturation: 2.0,
        bias: 0.5,
        ..Default::default()
    });
    let r = &mut rng(1);
    assert_eq!(m.measure(10.0, 0.01, r), 2.0);
    assert_eq!(m.measure(-10.0, 0.01, r), -2.0);
    assert_eq!(m.measure(1.0, 0.01, r), 1.5);
}

fn white(density: f64) -> ErrorModel {
    ErrorModel::new(
        Deterministic::default(),
        Stochastic {
            white_noise_density: density,
            ..Default::default()
        },
    )
}

#[test]
fn white_noise_has_variance_n2_over_dt_and_allan_deviation_n_over_sqrt_tau() {
    let (density, dt, n) = (0.02, 0.005, 400_000usize);
    let mut m = white(density);
    let r = &mut rng(7);
    let xs: Vec<f64> = (0..n).map(|_| m.measure(0.0, dt, r)).collect();
    let mean = xs.iter().sum::<f64>() / n as f64;
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    let expected = density * density / dt;
    // Standard error of a sample variance: √(2/n) ≈ 0.22 %.
    assert!(
        (var / expected - 1.0).abs() < 5.0 * (2.0 / n as f64).sqrt(),
        "{var} vs {expected}"
    );
    assert!(mean.abs() < 5.0 * (expected / n as f64).sqrt());
    // Non-overlapping Allan deviation at τ = m dt: σ_A² = ½ ⟨(ȳ_{k+1} − ȳ_k)²⟩ = N²/τ.
    for cluster in [1usize, 10, 100] {
        let means: Vec<f64> = xs
            .chunks_exact(cluster)
            .map(|c| c.iter().sum::<f64>() / cluster as f64)
            .collect();
        let k = means.len() - 1;
        let avar = means.windows(2).map(|w| (w[1] - w[0]).powi(2)).sum::<f64>() / (2.0 * k as f64);
        let tau = cluster as f64 * dt;
        let rel = avar.sqrt() / (density / tau.sqrt());
        // Relative standard error of the Allan deviation ≈ 1/√(2k).
        assert!(
            (rel - 1.0).abs() < 5.0 / (2.0 * k as f64).sqrt(),
            "τ={tau}: {rel}"
        );
    }
}

#[test]
fn random_walk_variance_grows_linearly_with_time() {
    let (k_rw, dt, paths) = (0.01, 0.1, 4000usize);
    let checkpoints = [100usize, 400, 1000]; // steps → t = 10, 40, 100 s
    let mut sums = [0.0f64; 3];
    let r = &mut rng(11);
    for _ in 0..paths {
        let mut m = ErrorModel::new(
            Deterministic::default(),
            Stochastic {
                random_walk: k_rw,
                ..Default::default()
            },
        );
        for step in 1..=1000 {
            let y = m.measure(0.0, dt, r);
            if let Some(i) = checkpoints.iter().position(|&c| c == step) {
                sums[i] += y * y;
            }
        }
    }
    for (i, &steps) in checkpoints.iter().enumerate() {
        let t = steps as f64 * dt;
        let var = sums[i] / paths as f64;
        let expected = k_rw * k_rw * t;
        // Zero-mean paths: Var estimate has relative standard error √(2/M) ≈ 2.2 %.
        assert!(
            (var / expected - 1.0).abs() < 5.0 * (2.0 / paths as f64).sqrt(),
            "t={t}: {var} vs {expected}"
        );
    }
}

#[test]
fn gauss_markov_is_stationary_with_exponential_autocorrelation() {
    let (sigma, tau, dt, paths) = (0.3, 20.0, 0.5, 5000usize);
    let lag_steps = (tau / dt) as usize;
    let (mut s00, mut s0l, mut sll) = (0.0, 0.0, 0.0);
    let r = &mut rng(13);
    for _ in 0..paths {
        let mut m = ErrorModel::new(
            Deterministic::default(),
            Stochastic {
                gauss_markov_sigma: sigma,
                gauss_markov_tau_s: tau,
                ..Default::default()
            },
        );
        let y0 = m.measure(0.0, dt, r);
        let mut y = y0;
        for _ in 0..lag_steps {
            y = m.measure(0.0, dt, r);
        }
        s00 += y0 * y0;
        s0l += y0 * y;
        sll += y * y;
    }
    let m = paths as f64;
    let (v0, vl) = (s00 / m, sll / m);
    let rho = s0l / m / (v0 * vl).sqrt();
    let bound = 5.0 * (2.0 / m).sqrt();
    assert!(
        (v0 / (sigma * sigma) - 1.0).abs() < bound,
        "start variance {v0}"
    );
    assert!(
        (vl / (sigma * sigma) - 1.0).abs() < bound,
        "variance after τ {vl}"
    );
    let e1 = (-1.0f64).exp();
    assert!(
        (rho - e1).abs() < 5.0 * (1.0 - e1 * e1) / m.sqrt(),
        "ρ(τ) = {rho}, expected {e1}"
    );
}

#[test]
fn composed_model_is_deterministic_part_plus_zero_mean_noise_and_seeded() {
    let model = ErrorModel::new(
        Deterministic {
            bias: 0.1,
            scale_factor: 0.02,
            ..Default::default()
        },
        Stochastic {
            white_noise_density: 0.01,
            gauss_markov_sigma: 0.001,
            gauss_markov_tau_s: 5.0,
            ..Default::default()
        },
    );
    let run = |seed| {
        let mut m = model.clone();
        let r = &mut rng(seed);
        (0..20_000)
            .map(|_| m.measure(3.0, 0.01, r))
            .collect::<Vec<f64>>()
    };
    let a = run(5);
    assert_eq!(a, run(5), "same seed, same samples");
    assert_ne!(a, run(6), "different seed, different samples");
    let mean = a.iter().sum::<f64>() / a.len() as f64;
    assert!((mean - (1.02 * 3.0 + 0.1)).abs() < 0.005, "{mean}");
}
