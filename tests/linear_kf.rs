//! The notes' linear Kalman filter on Simon's vehicle, checked by Monte Carlo against the
//! Riccati steady state, and the notes' printed covariance recursion shown to under-report.
use mavins::kalman::chi2;
use mavins::kalman::dare;
use mavins::kalman::linear::{LinearSystem, PredictorKf};
use mavins::kalman::simon::{simulate, SimonParams};
use nalgebra::{Matrix2, Vector1, Vector2};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;

const RUNS: u64 = 200;
/// Transient skipped before collecting errors, s (the gains settle in ~10 s).
const SETTLE_S: f64 = 20.0;

#[test]
fn monte_carlo_rms_matches_riccati_sigma() {
    let params = SimonParams::default();
    let ss = dare::solve(&params.system()).unwrap();
    let from = (SETTLE_S / params.dt_s) as usize;
    let (mut sp, mut sv, mut spp, mut spv, mut nis, mut n) = (0.0, 0.0, 0.0, 0.0, 0.0, 0usize);
    for seed in 0..RUNS {
        let r = simulate(&params, 1000 + seed).unwrap();
        for k in from..r.t_s.len() {
            sp += (r.est_pos_ft[k] - r.true_pos_ft[k]).powi(2);
            sv += (r.est_vel_ftps[k] - r.true_vel_ftps[k]).powi(2);
            spp += (r.pred_pos_ft[k] - r.true_pos_ft[k]).powi(2);
            spv += (r.pred_vel_ftps[k] - r.true_vel_ftps[k]).powi(2);
            n += 1;
        }
        nis += r.nis[from..].iter().sum::<f64>();
    }
    let rms = |s: f64| (s / n as f64).sqrt();
    let checks = [
        ("filter position", rms(sp), ss.p_post[(0, 0)].sqrt()),
        ("filter velocity", rms(sv), ss.p_post[(1, 1)].sqrt()),
        ("predictor position", rms(spp), ss.p_prior[(0, 0)].sqrt()),
        ("predictor velocity", rms(spv), ss.p_prior[(1, 1)].sqrt()),
    ];
    for (what, got, sigma) in checks {
        println!("{what}: Monte Carlo RMS {got:.4}, DARE σ {sigma:.4}");
        assert!(
            (got / sigma - 1.0).abs() < 0.10,
            "{what}: RMS {got} vs σ {sigma}"
        );
    }
    // Mean NIS after the transient inside its 99 % interval: n·NIS̄ ~ χ²(n) for white innovations.
    let (lo, hi) = chi2::average_interval(0.99, 1.0, n);
    let nis = nis / n as f64;
    assert!(nis > lo && nis < hi, "mean NIS {nis} outside [{lo}, {hi}]");
}

#[test]
fn dare_is_a_fixed_point_and_matches_plain_iteration() {
    let sys = SimonParams::default().system();
    let ss = dare::solve(&sys).unwrap();
    let res = dare::relative_residual(&sys, &ss.p_prior).unwrap();
    assert!(res < 1e-10, "relative residual {res}");
    assert!(ss.iterations < 40, "doubling took {} steps", ss.iterations);
    // 20 000 plain Riccati steps from P = Sw reach the same P.
    let mut p = sys.sw;
    for _ in 0..20_000 {
        p = sys.riccati_step(&p).unwrap();
    }
    let rel = (p - ss.p_prior).norm() / ss.p_prior.norm();
    assert!(rel < 1e-8, "iteration vs doubling: {rel}");
    // Gains: K = A L, and P⁺ = (I − L C) P.
    assert!((ss.gain_predictor - sys.a * ss.gain_filter).norm() < 1e-12);
    let ppost = (Matrix2::identity() - ss.gain_filter * sys.c) * ss.p_prior;
    assert!((ppost - ss.p_post).norm() < 1e-9 * ss.p_post.norm());
    // Positive definite.
    assert!(ss.p_prior.symmetric_eigenvalues().iter().all(|e| *e > 0.0));
}

/// Reported variance (from the recursion) and observed variance (of x − x̂ across runs) of
/// position and velocity at one step.
#[derive(Debug)]
struct Consistency {
    step: usize,
    reported: [f64; 2],
    observed: [f64; 2],
}

/// Run the notes' predictor (K = A P Cᵀ (C P Cᵀ + Sz)⁻¹ with whatever P `step` carries) on
/// Simon's vehicle started from x₀ ~ N(0, P₀), x̂₀ = 0; compare at the `checkpoints`.
fn consistency(
    sys: &LinearSystem<2, 1, 1>,
    p0: Matrix2<f64>,
    step: impl Fn(&Matrix2<f64>) -> Matrix2<f64>,
    checkpoints: &[usize],
) -> Vec<Consistency> {
    let runs = 1000;
    let u = Vector1::new(1.0);
    let sigma_a = (sys.sw[(1, 1)]).sqrt() / sys.b[1]; // Sw = σ_a² B Bᵀ
    let mut out: Vec<Consistency> = checkpoints
        .iter()
        .map(|&k| Consistency {
            step: k,
            reported: [0.0; 2],
            observed: [0.0; 2],
        })
        .collect();
    for seed in 0..runs {
        let mut rng = StdRng::seed_from_u64(77 + seed);
        let mut g = || rng.sample::<f64, _>(StandardNormal);
        let mut x = Vector2::new(p0[(0, 0)].sqrt() * g(), p0[(1, 1)].sqrt() * g());
        let mut xh = Vector2::zeros();
        let mut p = p0;
        for k in 1..=*checkpoints.iter().max().unwrap_or(&0) {
            let y = sys.c * x + Vector1::new(sys.sz[0].sqrt() * g());
            let s = (sys.c * p * sys.c.transpose() + sys.sz)[0];
            let gain = sys.a * p * sys.c.transpose() / s;
            xh = sys.propagate(&xh, &u) + gain * (y - sys.c * xh);
            p = step(&p);
            x = sys.propagate(&x, &u) + sys.b * (sigma_a * g());
            for c in out.iter_mut().filter(|c| c.step == k) {
                c.observed[0] += (x[0] - xh[0]).powi(2) / runs as f64;
                c.observed[1] += (x[1] - xh[1]).powi(2) / runs as f64;
                c.reported = [p[(0, 0)], p[(1, 1)]];
            }
        }
    }
    out
}

#[test]
fn notes_literal_recursion_under_reports_and_correct_one_does_not() {
    // Simon's vehicle, the start known to ±10 ft and ±2 ft/s: P₀ = diag(100, 4).
    let sys = SimonParams::default().system();
    let p0 = Matrix2::new(100.0, 0.0, 0.0, 4.0);
    let checkpoints = [10, 50, 100, 200];
    let good = consistency(&sys, p0, |p| sys.riccati_step(p).unwrap(), &checkpoints);
    let bad = consistency(
        &sys,
        p0,
        |p| sys.riccati_step_notes_literal(p).unwrap(),
        &checkpoints,
    );
    for (g, b) in good.iter().zip(&bad) {
        println!(
            "step {:3}: correct reported {:8.3} {:6.3} observed {:8.3} {:6.3} | literal reported {:8.3} {:6.3} observed {:8.3} {:6.3}",
            g.step, g.reported[0], g.reported[1], g.observed[0], g.observed[1],
            b.reported[0], b.reported[1], b.observed[0], b.observed[1]
        );
        // 1000 runs: the sample variance is within ±20 % of the true one (> 4.4 σ).
        for i in 0..2 {
            let r = g.observed[i] / g.reported[i];
            assert!(
                (r - 1.0).abs() < 0.2,
                "correct, step {}, state {i}: observed/reported {r}",
                g.step
            );
        }
    }
    // The printed recursion claims a position variance several times smaller than the errors
    // really have, all through the first 10 s (and 1000× at the first step).
    for b in &bad[..3] {
        let r = b.observed[0] / b.reported[0];
        assert!(
            r > 2.5,
            "literal, step {}: observed/reported position variance only {r}",
            b.step
        );
    }
    // And on Simon's numbers it still claims too little at steady state.
    let mut p_lit = sys.sw;
    for _ in 0..5000 {
        p_lit = sys.riccati_step_notes_literal(&p_lit).unwrap();
    }
    let ss = dare::solve(&sys).unwrap();
    assert!(p_lit[(0, 0)] < ss.p_prior[(0, 0)] && p_lit[(1, 1)] < ss.p_prior[(1, 1)]);
}

#[test]
fn predictor_form_matches_filter_form_on_simon() {
    // The predictor's x̂(k|k−1) is the filter form's prediction; both forms carry the same P.
    let params = SimonParams::default();
    let r = simulate(&params, 5).unwrap();
    let sys = params.system();
    let mut pred = PredictorKf::new(sys, Vector2::zeros(), sys.sw);
    let u = Vector1::new(params.accel_cmd_ftps2);
    for k in 0..r.t_s.len() {
        assert!((pred.x[0] - r.pred_pos_ft[k]).abs() < 1e-9);
        pred.step(&u, &Vector1::new(r.meas_pos_ft[k])).unwrap();
    }
}
