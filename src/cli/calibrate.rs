//! `mavins calibrate`: static IMU calibration from a tlog (or a CSV of samples): bias and drift by
//! least squares, noise σ, temperature slope, Allan deviation with N / B / K, and the filter's
//! noise parameters as a TOML `[filter]` snippet.
use std::path::{Path, PathBuf};

use anyhow::Context;

use mavins::calib::imu_calibration::{AxisCalibration, ImuCalibration};
use mavins::calib::series::ImuSeries;
use mavins::calib::stationary::{longest_still, StillnessThresholds};
use mavins::link::decode::{DecodeConfig, Decoder, ImuStream};
use mavins::link::tlog::TlogReader;
use mavins::report::plot::{Figure, Mark, Series};

#[derive(clap::Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct Args {
    /// `drag FLIGHT.tlog`: fit the multirotor drag model instead (see `calibrate drag --help`).
    #[command(subcommand)]
    pub what: Option<Kind>,
    /// A .tlog, or a .csv with columns t_s,gx,gy,gz,ax,ay,az[,temp_c] (s, rad/s, m/s², °C).
    #[arg(required = true)]
    pub input: Option<PathBuf>,
    /// IMU instance (0 = the primary stream; 1/2 = SCALED_IMU2/3).
    #[arg(long, default_value_t = 0)]
    pub imu: u8,
    /// IMU message for instance 0 (tlog input).
    #[arg(long, value_enum, default_value_t = ImuStream::Auto)]
    pub stream: ImuStream,
    /// Start of the stretch, s after the first IMU sample (default: the longest still stretch).
    #[arg(long)]
    pub from: Option<f64>,
    /// End of the stretch, s after the first IMU sample.
    #[arg(long)]
    pub to: Option<f64>,
    /// Window of the stillness detector, s.
    #[arg(long, default_value_t = 2.0)]
    pub window: f64,
    /// Largest per-axis gyro standard deviation in a still window, rad/s.
    #[arg(long, default_value_t = 0.05)]
    pub gyro_std_max: f64,
    /// Largest per-axis accelerometer standard deviation in a still window, m/s².
    #[arg(long, default_value_t = 0.5)]
    pub accel_std_max: f64,
    /// Relative stillness threshold: this many times the quietest window's σ (whichever is larger).
    #[arg(long, default_value_t = 3.0)]
    pub noise_factor: f64,
    /// Write the `[filter]` TOML snippet to this file too.
    #[arg(long)]
    pub config_out: Option<PathBuf>,
    /// Directory for the Allan deviation plots.
    #[arg(long, default_value = "out/calibrate")]
    pub out: PathBuf,
}

/// What else `mavins calibrate` fits.
#[derive(clap::Subcommand)]
pub enum Kind {
    /// The multirotor drag model ([drag] bcoef_x, bcoef_y, mcoef, noise_mps2) and the mean wind
    /// from a flight with GPS.
    Drag(super::calibrate_drag::Args),
}

fn load(a: &Args, input: &Path) -> anyhow::Result<ImuSeries> {
    let is_csv = input
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("csv"));
    if is_csv {
        let f =
            std::fs::File::open(input).with_context(|| format!("opening {}", input.display()))?;
        return ImuSeries::from_csv(std::io::BufReader::new(f))
            .with_context(|| format!("reading {}", input.display()));
    }
    let mut reader = TlogReader::open(input)?;
    let mut decoder = Decoder::new(DecodeConfig {
        primary_imu: a.stream,
        emit_secondary_imus: a.imu != 0,
        emit_truth: false,
        ..DecodeConfig::default()
    });
    let mut samples = Vec::new();
    let mut batch = Vec::new();
    for frame in reader.by_ref() {
        decoder.decode_into(frame.rx_us, &frame.header, &frame.msg, &mut batch);
        samples.extend(batch.drain(..).filter(|s| {
            s.source.instance == a.imu && matches!(s.data, mavins::sample::SampleData::Imu(_))
        }));
    }
    if let Some(e) = reader.io_error() {
        anyhow::bail!("reading {}: {e}", input.display());
    }
    let st = reader.stats();
    if st.skipped_bytes > 0 {
        tracing::warn!(
            skipped = st.skipped_bytes,
            resyncs = st.resyncs,
            "tlog had corrupt stretches"
        );
    }
    ImuSeries::from_samples(&samples, a.imu).context("collecting IMU samples")
}

fn choose_stretch(a: &Args, all: &ImuSeries) -> anyhow::Result<(ImuSeries, String)> {
    if a.from.is_some() || a.to.is_some() {
        let (from, to) = (a.from.unwrap_or(0.0), a.to.unwrap_or(f64::INFINITY));
        anyhow::ensure!(from < to, "--from {from} must be before --to {to}");
        return Ok((
            all.slice_relative(from, to),
            format!("--from {from} --to {to}"),
        ));
    }
    let th = StillnessThresholds {
        window_s: a.window,
        gyro_std_max: a.gyro_std_max,
        accel_std_max: a.accel_std_max,
        noise_factor: a.noise_factor,
    };
    anyhow::ensure!(th.window_s > 0.0, "--window must be positive");
    let (i, j) = longest_still(all, &th).with_context(|| {
        format!(
            "no still window of {} s (gyro σ ≤ {} rad/s, accel σ ≤ {} m/s², or {} × the quietest window): use --from/--to or raise the thresholds",
            th.window_s, th.gyro_std_max, th.accel_std_max, th.noise_factor
        )
    })?;
    Ok((
        all.select(i, j),
        format!("longest still stretch ({} s windows)", th.window_s),
    ))
}

fn opt(v: Option<f64>) -> String {
    v.map_or_else(|| "—".to_string(), |x| format!("{x:.3e}"))
}

fn print_sensor(name: &str, unit: &str, axes: &[AxisCalibration; 3]) {
    println!(
        "{name} ({unit}): {:>11} {:>9} {:>11} {:>9} {:>10} {:>11} {:>10} {:>10} {:>10} {:>10}",
        "mean", "±se", "drift/s", "±se", "noise σ", "per °C", "N", "B", "K", "R"
    );
    for (ax, c) in ["x", "y", "z"].iter().zip(axes) {
        let t = &c.terms;
        let b = t.bias_instability.map(|b| {
            if b.upper_bound {
                format!("≤{:.2e}", b.value)
            } else {
                format!("{:.3e}", b.value)
            }
        });
        println!(
            "  {ax} {:>+19.4e} {:>9.1e} {:>+11.3e} {:>9.1e} {:>10.3e} {:>11} {:>10} {:>10} {:>10} {:>10}",
            c.fit.bias,
            c.fit.bias_se,
            c.fit.drift,
            c.fit.drift_se,
            c.fit.residual_sigma,
            c.temp_fit
                .map_or_else(|| "—".to_string(), |f| format!("{:+.3e}", f.drift)),
            opt(t.white.map(|w| w.value)),
            b.unwrap_or_else(|| "—".into()),
            opt(t.random_walk.map(|w| w.value)),
            opt(t.ramp.map(|w| w.value)),
        );
    }
}

/// When the curve ends in a rate ramp instead of a random walk, say what random walk would
/// cover that drift over the stretch (σ of a random walk after T: K √T = R T ⇒ K = R √T).
fn ramp_hint(name: &str, unit: &str, axes: &[AxisCalibration; 3], duration_s: f64) {
    let no_rw = axes.iter().all(|a| a.terms.random_walk.is_none());
    let ramps: Vec<f64> = axes
        .iter()
        .filter_map(|a| a.terms.ramp.map(|r| r.value))
        .collect();
    if no_rw && !ramps.is_empty() {
        let r = ramps.iter().fold(0.0f64, |m, v| m.max(*v));
        println!(
            "# note: the {name} shows no +½ slope but a rate ramp R up to {r:.3e} {unit} (a drift such as warm-up);"
        );
        println!(
            "#   a random walk K ≈ R √T = {:.3e} {unit}/√Hz would cover it over this T = {duration_s:.0} s stretch",
            r * duration_s.sqrt()
        );
    }
}

/// σ(τ) of one noise term with coefficient v: (v, τ) → σ.
type SigmaOfTau = fn(f64, f64) -> f64;

/// The axes' Allan deviation curves with reference lines for the axis-RMS N, B, K (the values
/// written to the TOML) and the rate ramp R.
fn allan_figure(
    title: &str,
    unit: &str,
    axes: &[AxisCalibration; 3],
    (n, b, k): (Option<f64>, Option<f64>, Option<f64>),
) -> Figure {
    let mut fig = Figure::new(
        title,
        "cluster time τ (s)",
        &format!("Allan deviation σ(τ) ({unit})"),
    )
    .log_log();
    for (ax, c) in ["x", "y", "z"].iter().zip(axes) {
        let taus = c.adev.iter().map(|p| p.tau_s).collect();
        let devs = c.adev.iter().map(|p| p.adev).collect();
        fig = fig.with(Series::new(ax, taus, devs, Mark::LinePoints));
    }
    let ramps: Vec<f64> = axes
        .iter()
        .filter_map(|a| a.terms.ramp.map(|r| r.value))
        .collect();
    let r = (!ramps.is_empty())
        .then(|| (ramps.iter().map(|v| v * v).sum::<f64>() / ramps.len() as f64).sqrt());
    // IEEE 952 Table C.2: σ = N/√τ, K √(τ/3), 0.664 B, R τ/√2.
    let lines: [(Option<f64>, &str, SigmaOfTau); 4] = [
        (n, "N = {v} (slope −½)", |v, t| v / t.sqrt()),
        (k, "K = {v} (slope +½)", |v, t| v * (t / 3.0).sqrt()),
        (b, "0.664 B, B = {v}", |v, _| 0.664 * v),
        (r, "R = {v} (slope +1)", |v, t| v * t / 2f64.sqrt()),
    ];
    let taus: Vec<f64> = axes[0].adev.iter().map(|p| p.tau_s).collect();
    for (value, label, sigma) in lines {
        if let Some(v) = value {
            let name = label.replace("{v}", &format!("{v:.2e}"));
            let ys = taus.iter().map(|t| sigma(v, *t)).collect();
            fig = fig.with(Series::new(&name, taus.clone(), ys, Mark::Dashed));
        }
    }
    fig
}

fn write_plot(fig: Figure, path: &Path) {
    match fig.write_svg(path) {
        Ok(()) => println!("wrote {}", path.display()),
        Err(e) => tracing::warn!(path = %path.display(), "no plot: {e}"),
    }
}

pub fn run(a: Args) -> anyhow::Result<()> {
    if let Some(Kind::Drag(d)) = a.what {
        return super::calibrate_drag::run(d);
    }
    let input = a.input.clone().context("an input file is needed")?;
    let input = input.as_path();
    let all = load(&a, input)?;
    anyhow::ensure!(
        all.len() >= 3,
        "{}: only {} IMU samples of instance {}",
        input.display(),
        all.len(),
        a.imu
    );
    let (stretch, how) = choose_stretch(&a, &all)?;
    anyhow::ensure!(
        stretch.len() >= 16,
        "the chosen stretch has only {} samples",
        stretch.len()
    );
    let cal = ImuCalibration::compute(&stretch).context("calibrating")?;
    println!(
        "mavins calibrate {} (IMU {}, stream {:?})",
        input.display(),
        a.imu,
        a.stream
    );
    println!(
        "  {} IMU samples over {:.2} s; using {:.2} … {:.2} s after the first ({how}): {} samples, τ₀ = {:.3} ms, gaps {:.2} %",
        all.len(),
        all.duration_s(),
        cal.t_from_s - all.t_s[0],
        cal.t_to_s - all.t_s[0],
        cal.samples,
        cal.dt_s * 1e3,
        100.0 * cal.gap_fraction
    );
    match cal.temperature {
        Some(t) => println!(
            "  temperature {:.2} … {:.2} °C (mean {:.2})",
            t.min_c, t.max_c, t.mean_c
        ),
        None => println!("  no temperature in the samples"),
    }
    println!("  mean/drift: least squares (mean at mid-stretch); N at τ = 1 s (slope −½), B = flat minimum / 0.664,");
    println!("  K at τ = 3 s (slope +½), R = rate ramp (slope +1; a deterministic drift such as warm-up); — = not seen");
    print_sensor("gyro", "rad/s", &cal.gyro);
    print_sensor("accel", "m/s²", &cal.accel);
    let noise = cal.filter_noise();
    let toml = noise.to_toml(&input.display().to_string());
    println!();
    print!("{toml}");
    for (name, unit, axes) in [("gyro", "rad/s²", &cal.gyro), ("accel", "m/s³", &cal.accel)] {
        ramp_hint(name, unit, axes, cal.t_to_s - cal.t_from_s);
    }
    if let Some(path) = &a.config_out {
        std::fs::write(path, &toml).with_context(|| format!("writing {}", path.display()))?;
        println!("wrote {}", path.display());
    }
    write_plot(
        allan_figure(
            "Gyro Allan deviation",
            "rad/s",
            &cal.gyro,
            (
                noise.gyro_noise_rps,
                noise.gyro_bias_instability_rps,
                noise.gyro_bias_rw_rps2,
            ),
        ),
        &a.out.join("allan-gyro.svg"),
    );
    write_plot(
        allan_figure(
            "Accelerometer Allan deviation",
            "m/s²",
            &cal.accel,
            (
                noise.accel_noise_mps2,
                noise.accel_bias_instability_mps2,
                noise.accel_bias_rw_mps3,
            ),
        ),
        &a.out.join("allan-accel.svg"),
    );
    Ok(())
}
