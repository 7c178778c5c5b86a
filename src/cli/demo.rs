//! `mavins demo simon|thermometers`: the lecture notes' Kalman filter examples, printed and
//! plotted as SVG.
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Subcommand;

use mavins::calib::thermometers::{
    observability_rank, run_dynamic, run_static, DynamicCase, StaticCase,
};
use mavins::kalman::dare;
use mavins::kalman::simon::{rms_diff, simulate, SimonParams};
use mavins::report::plot::{Figure, Mark, Series};

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub demo: Demo,
}

#[derive(Subcommand)]
pub enum Demo {
    /// Dan Simon's vehicle (Embedded Systems Programming, June 2001): position measured with 10 ft
    /// noise, velocity estimated; prints RMS errors and the Riccati steady-state σ, writes 4 SVGs.
    Simon {
        /// Simulated time, s.
        #[arg(long, default_value_t = 60.0)]
        duration: f64,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long, default_value = "out/demo-simon")]
        out: PathBuf,
    },
    /// The notes' two thermometers: bias vs noise by curve fit, then a drifting bias tracked by a
    /// Kalman filter; writes 3 SVGs.
    Thermometers {
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long, default_value = "out/demo-thermometers")]
        out: PathBuf,
    },
}

pub fn run(a: Args) -> anyhow::Result<()> {
    match a.demo {
        Demo::Simon {
            duration,
            seed,
            out,
        } => simon(duration, seed, &out),
        Demo::Thermometers { seed, out } => thermometers(seed, &out),
    }
}

fn write(fig: Figure, dir: &Path, name: &str) -> anyhow::Result<PathBuf> {
    let path = dir.join(name);
    fig.write_svg(&path)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(path)
}

fn simon(duration: f64, seed: u64, out: &Path) -> anyhow::Result<()> {
    anyhow::ensure!(
        duration.is_finite() && duration > 0.0 && duration <= 1e6,
        "--duration must be in (0, 1e6] s, got {duration}"
    );
    let params = SimonParams {
        duration_s: duration,
        ..SimonParams::default()
    };
    let run = simulate(&params, seed).context("simulating Simon's vehicle")?;
    let ss = dare::solve(&params.system()).context("solving the Riccati equation")?;
    println!("Simon's vehicle (Embedded Systems Programming, June 2001)");
    println!(
        "  T = {} s, u = {} ft/s², acceleration noise {} ft/s², position noise {} ft, {} s, seed {}",
        params.dt_s, params.accel_cmd_ftps2, params.accel_noise_ftps2, params.meas_noise_ft, duration, seed
    );
    let (tp, tv) = (&run.true_pos_ft, &run.true_vel_ftps);
    println!(
        "RMS position measurement error: {:.3} ft",
        rms_diff(&run.meas_pos_ft, tp, 0)
    );
    println!(
        "filter x̂(k|k):    RMS position error {:.3} ft, velocity error {:.3} ft/s   steady-state σ (DARE, a posteriori) {:.3} ft, {:.3} ft/s",
        rms_diff(&run.est_pos_ft, tp, 0),
        rms_diff(&run.est_vel_ftps, tv, 0),
        ss.p_post[(0, 0)].sqrt(),
        ss.p_post[(1, 1)].sqrt()
    );
    println!(
        "predictor x̂(k|k-1): RMS position error {:.3} ft, velocity error {:.3} ft/s   steady-state σ (DARE, a priori) {:.3} ft, {:.3} ft/s",
        rms_diff(&run.pred_pos_ft, tp, 0),
        rms_diff(&run.pred_vel_ftps, tv, 0),
        ss.p_prior[(0, 0)].sqrt(),
        ss.p_prior[(1, 1)].sqrt()
    );
    println!(
        "steady-state gain K = A P Cᵀ (C P Cᵀ + Sz)⁻¹ = [{:.4}, {:.4}]ᵀ; mean NIS {:.3} (1 expected)",
        ss.gain_predictor[0], ss.gain_predictor[1], run.nis_mean
    );
    let t = &run.t_s;
    let err = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x - y).collect::<Vec<f64>>();
    let paths = [
        write(
            Figure::new(
                "Vehicle position: true, measured, estimated",
                "time (s)",
                "position (ft)",
            )
            .with(Series::points(
                "measured",
                t.clone(),
                run.meas_pos_ft.clone(),
            ))
            .with(Series::line("true", t.clone(), tp.clone()))
            .with(Series::line("estimated", t.clone(), run.est_pos_ft.clone())),
            out,
            "position.svg",
        )?,
        write(
            Figure::new(
                "Position measurement error and estimation error",
                "time (s)",
                "error (ft)",
            )
            .with(Series::line(
                "measurement error",
                t.clone(),
                err(&run.meas_pos_ft, tp),
            ))
            .with(
                Series::line("estimation error", t.clone(), err(&run.est_pos_ft, tp))
                    .with_band(run.est_pos_sigma_ft.clone()),
            ),
            out,
            "position-error.svg",
        )?,
        write(
            Figure::new(
                "Vehicle velocity: true and estimated",
                "time (s)",
                "velocity (ft/s)",
            )
            .with(Series::line("true", t.clone(), tv.clone()))
            .with(Series::line(
                "estimated",
                t.clone(),
                run.est_vel_ftps.clone(),
            )),
            out,
            "velocity.svg",
        )?,
        write(
            Figure::new(
                "Velocity estimation error (±3σ band)",
                "time (s)",
                "error (ft/s)",
            )
            .with(
                Series::line("estimation error", t.clone(), err(&run.est_vel_ftps, tv))
                    .with_band(run.est_vel_sigma_ftps.clone()),
            ),
            out,
            "velocity-error.svg",
        )?,
    ];
    for p in paths {
        println!("wrote {}", p.display());
    }
    Ok(())
}

fn thermometers(seed: u64, out: &Path) -> anyhow::Result<()> {
    let case = StaticCase::default();
    let st = run_static(&case, seed).context("static thermometer case")?;
    println!(
        "Two thermometers, {} samples each at {} s, input held at {} units (seed {seed})",
        case.samples, case.dt_s, case.input
    );
    println!(
        "  used: A bias {} noise σ {}; B bias {} noise σ {}",
        case.biased.bias, case.biased.noise_sigma, case.noisy.bias, case.noisy.noise_sigma
    );
    println!("static case, least-squares fit of reading − input = bias + drift·(t − t̄):");
    for (name, f) in [("A", st.biased_fit), ("B", st.noisy_fit)] {
        println!(
            "  {name}: bias {:+.4} ± {:.4} ({:.1} standard errors from 0), drift {:+.2e} ± {:.2e} /s, residual σ {:.4}",
            f.bias,
            f.bias_se,
            (f.bias / f.bias_se).abs(),
            f.drift,
            f.drift_se,
            f.residual_sigma
        );
    }
    println!("  → A is biased but precise, B unbiased but noisy: a constant offset and a spread are told apart.");
    let fit_line = |f: &mavins::calib::static_fit::LineFit| {
        st.t_s
            .iter()
            .map(|t| case.input + f.at(*t))
            .collect::<Vec<_>>()
    };
    let p_static = write(
        Figure::new(
            "Two thermometers at a held input of 5 units",
            "time (s)",
            "reading (units)",
        )
        .with(Series::points(
            "A (biased)",
            st.t_s.clone(),
            st.biased_readings.clone(),
        ))
        .with(Series::points(
            "B (noisy)",
            st.t_s.clone(),
            st.noisy_readings.clone(),
        ))
        .with(Series::new(
            "true input",
            st.t_s.clone(),
            vec![case.input; st.t_s.len()],
            Mark::Dashed,
        ))
        .with(Series::line(
            "A fit",
            st.t_s.clone(),
            fit_line(&st.biased_fit),
        ))
        .with(Series::line(
            "B fit",
            st.t_s.clone(),
            fit_line(&st.noisy_fit),
        )),
        out,
        "static.svg",
    )?;

    let dc = DynamicCase::default();
    let sys = dc.system();
    let only_a = nalgebra::Matrix1x2::new(1.0, 1.0);
    println!(
        "dynamic case: the input changes and A's bias drifts (random walk {} units/√s from {});",
        dc.bias_rw, dc.bias0
    );
    println!(
        "  state [temperature, bias]: with A alone (C = [1 1]) the observability rank is {} of 2 (only T + b is seen);",
        observability_rank(&sys.a, &only_a)
    );
    println!(
        "  with B as an unbiased reference (C = [[1 1], [1 0]]) it is {}: the filter takes T's changes from A and the bias from A − B over time.",
        observability_rank(&sys.a, &sys.c)
    );
    let dy = run_dynamic(&dc, seed).context("dynamic thermometer case")?;
    let from = dy.t_s.len() / 6;
    let mean_sigma =
        |v: &[f64]| (v[from..].iter().map(|s| s * s).sum::<f64>() / (v.len() - from) as f64).sqrt();
    println!(
        "  after {:.0} s: bias RMS error {:.3} (filter σ {:.3}); temperature RMS error {:.3} (σ {:.3}) vs raw A {:.3}, raw B {:.3}; mean NIS {:.2} (2 for a matched model: lower, as the temperature random walk is tuned for the steps and over-states the smooth changes)",
        dy.t_s[from],
        rms_diff(&dy.est_bias, &dy.true_bias, from),
        mean_sigma(&dy.est_bias_sigma),
        rms_diff(&dy.est_temp, &dy.true_temp, from),
        mean_sigma(&dy.est_temp_sigma),
        rms_diff(&dy.biased_readings, &dy.true_temp, from),
        rms_diff(&dy.noisy_readings, &dy.true_temp, from),
        dy.nis_mean
    );
    let t = &dy.t_s;
    let p_bias = write(
        Figure::new(
            "Drifting bias of thermometer A tracked by the Kalman filter",
            "time (s)",
            "bias (units)",
        )
        .with(Series::line("true bias", t.clone(), dy.true_bias.clone()))
        .with(
            Series::line("estimated bias (±3σ)", t.clone(), dy.est_bias.clone())
                .with_band(dy.est_bias_sigma.clone()),
        ),
        out,
        "dynamic-bias.svg",
    )?;
    let p_temp = write(
        Figure::new(
            "Changing temperature: readings and estimate",
            "time (s)",
            "temperature (units)",
        )
        .with(Series::points(
            "B (noisy)",
            t.clone(),
            dy.noisy_readings.clone(),
        ))
        .with(Series::points(
            "A (biased)",
            t.clone(),
            dy.biased_readings.clone(),
        ))
        .with(Series::line("true", t.clone(), dy.true_temp.clone()))
        .with(Series::line("estimated", t.clone(), dy.est_temp.clone())),
        out,
        "dynamic-temperature.svg",
    )?;
    for p in [p_static, p_bias, p_temp] {
        println!("wrote {}", p.display());
    }
    Ok(())
}
