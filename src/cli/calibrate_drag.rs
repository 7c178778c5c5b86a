//! `mavins calibrate drag FLIGHT.tlog`: the multirotor drag coefficients from a flight with GPS.
//!
//! The flight is replayed with drag fusion off (the GPS-aided solution gives attitude, ground
//! velocity and the accelerometer bias); every `WINDOW_HZ`-th of a second while airborne
//! (`calib::drag_fit` takes the same "more than 2 m above the lowest height" rule as the filter's
//! drag source) the mean bias-corrected body x/y specific force and the state at the window's
//! middle make one observation; `calib::drag_fit::fit` fits the coefficients and a constant wind,
//! and the `[drag]` lines are printed (and written with `--config-out`).

use std::path::PathBuf;

use anyhow::Context;
use mavins::calib::drag_fit::{fit, DragObservation};
use mavins::filter::aiding::drag::isa_density;
use mavins::filter::config::DragConfig;
use mavins::pipeline::Emitted;
use mavins::replay::{replay_file_with, Hooks, ReplayOptions};
use mavins::sample::SampleData;
use nalgebra::{Vector2, Vector3};

#[derive(clap::Args)]
pub struct Args {
    /// A .tlog of a multirotor flight with GPS, flown at several speeds and headings.
    pub flight: PathBuf,
    /// TOML configuration for the replay (its `[drag]` is ignored: the fit runs without drag).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Write the `[drag]` TOML lines to this file too.
    #[arg(long)]
    pub config_out: Option<PathBuf>,
}

/// Averaging windows per second (the filter's drag source averages over 0.1 s too).
const WINDOW_HZ: f64 = 10.0;
/// Height above the lowest height of the flight from which it counts as airborne, m (as the
/// filter's air-data aids, filter/aiding/airborne.rs).
const AIRBORNE_M: f64 = 2.0;

/// The IMU sums of one window: Σ body x/y specific force and the count.
#[derive(Default)]
struct Window {
    sum: Vector2<f64>,
    n: u32,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let mut cfg = super::replay::load_config(a.config.as_deref(), None)?;
    cfg.drag = DragConfig {
        bcoef_x: 0.0,
        bcoef_y: 0.0,
        mcoef: 0.0,
        ..cfg.drag
    };
    // One estimate per window (the pipeline runs at the fastest output rate).
    cfg.output.estimate_hz = WINDOW_HZ;
    cfg.output.status_hz = cfg.output.status_hz.min(WINDOW_HZ);
    cfg.output.wind_hz = cfg.output.wind_hz.min(WINDOW_HZ);
    let opts = ReplayOptions {
        csv_rate_hz: WINDOW_HZ,
        ..ReplayOptions::default()
    };
    let mut obs = Vec::new();
    let mut window = Window::default();
    let mut prev: Option<(Vector3<f64>, nalgebra::UnitQuaternion<f64>)> = None;
    let mut ground_m = f64::INFINITY;
    let mut observe = |em: &Emitted<'_>| match em {
        Emitted::Sample(s) => {
            if let (SampleData::Imu(imu), 0) = (&s.data, s.source.instance) {
                window.sum += imu.accel_mps2.xy();
                window.n += 1;
            }
        }
        Emitted::Estimate(e) => {
            let w = std::mem::take(&mut window);
            ground_m = ground_m.min(e.alt_msl_m);
            let airborne = e.alt_msl_m - ground_m > AIRBORNE_M && !e.health.dead_reckoning;
            if let (Some((v0, q0)), true, true) = (prev, airborne, w.n > 0) {
                let f = w.sum / f64::from(w.n) - e.accel_bias_mps2.xy();
                obs.push(DragObservation {
                    f_xy: f,
                    c_nb: q0.slerp(&e.q_nb, 0.5).to_rotation_matrix().into_inner(),
                    v_ned: (v0 + e.vel_ned_mps) / 2.0,
                    rho: isa_density(e.alt_msl_m),
                });
            }
            prev = Some((e.vel_ned_mps, e.q_nb));
        }
        Emitted::Event(_) => {}
    };
    let hooks = Hooks {
        observer: Some(&mut observe),
        ..Hooks::default()
    };
    replay_file_with(&a.flight, &cfg, &opts, hooks)
        .with_context(|| format!("replaying {}", a.flight.display()))?;
    let got = fit(&obs).with_context(|| format!("fitting the drag of {}", a.flight.display()))?;
    println!(
        "mavins calibrate drag {}: {} airborne windows of {:.1} s",
        a.flight.display(),
        got.n,
        1.0 / WINDOW_HZ
    );
    println!(
        "  ballistic x {:.2} ± {:.2} kg/m², y {:.2} ± {:.2} kg/m² (0 = not seen); momentum {:.4} ± {:.4} 1/s\n  (± as if the windows were independent: a lower bound)",
        got.bcoef_x, got.bcoef_x_se, got.bcoef_y, got.bcoef_y_se, got.mcoef, got.mcoef_se
    );
    println!(
        "  mean wind N {:.2} E {:.2} m/s (blowing towards); residual RMS {:.3} m/s²",
        got.wind_ne_mps.x, got.wind_ne_mps.y, got.residual_rms_mps2
    );
    // The measurement noise: the residual, but no less than EKF3's EK3_DRAG_M_NSE default (the
    // fit's wind is constant; gusts and the model's error on other days add to it).
    let noise = got.residual_rms_mps2.max(DragConfig::default().noise_mps2);
    let toml = format!(
        "# mavins calibrate drag {}: {} windows, residual RMS {:.3} m/s²\n[drag]\nbcoef_x = {:.3}\nbcoef_y = {:.3}\nmcoef = {:.4}\nnoise_mps2 = {:.3}\n",
        a.flight.display(),
        got.n,
        got.residual_rms_mps2,
        got.bcoef_x,
        got.bcoef_y,
        got.mcoef,
        noise
    );
    println!("\n{toml}");
    if let Some(p) = &a.config_out {
        std::fs::write(p, &toml).with_context(|| format!("writing {}", p.display()))?;
        println!("written to {}", p.display());
    }
    Ok(())
}
