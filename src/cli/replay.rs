//! `mavins replay FILE`: the log through the estimator as fast as the CPU allows, a CSV,
//! an output tlog, and the summary against truth and the autopilot's own estimate. FILE is a
//! tlog, an ArduPilot DataFlash log or a PX4 ULog, recognised by its content.

use anyhow::Context;
use mavins::config::Config;
use mavins::estimate::AidKind;
use mavins::filter::FilterKind;
use mavins::link::flight_file::{detect, FlightFormat};
use mavins::replay::{replay_file, ReplayOptions, ReplayResult};
use mavins::replay_samples::{log_line, replay_log_file};
use mavins::report::score::score;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// The flight log to replay: .tlog, DataFlash .BIN or ULog .ulg (recognised by content).
    pub tlog: PathBuf,
    /// Write the estimate CSV here.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Write a tlog of the input frames plus mavins' own output messages here.
    #[arg(long)]
    pub out_tlog: Option<PathBuf>,
    /// CSV rate on the autopilot clock, Hz (0 = every IMU step).
    #[arg(long, default_value_t = 50.0)]
    pub rate: f64,
    /// TOML configuration (see `mavins config --print-default`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Aiding scheme, overriding the config: eskf (default), reset (Fig. 6.20), ins (unaided).
    #[arg(long, value_enum)]
    pub filter: Option<FilterKind>,
}

pub fn load_config(
    path: Option<&std::path::Path>,
    kind: Option<FilterKind>,
) -> anyhow::Result<Config> {
    let mut cfg = Config::load_or_default(path)?;
    if let Some(k) = kind {
        cfg.filter.kind = k;
    }
    Ok(cfg)
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let cfg = load_config(a.config.as_deref(), a.filter)?;
    let opts = ReplayOptions {
        csv_rate_hz: a.rate,
        csv: a.csv.clone(),
        out_tlog: a.out_tlog.clone(),
    };
    let started = std::time::Instant::now();
    let format = detect(&a.tlog)?;
    if format != FlightFormat::Tlog {
        let log = replay_log_file(&a.tlog, format, &cfg, &opts)
            .with_context(|| format!("replaying {}", a.tlog.display()))?;
        println!("{}", log_line(&log));
        print_summary(&a, &cfg, &log.result, started.elapsed().as_secs_f64());
        return Ok(());
    }
    let res = replay_file(&a.tlog, &cfg, &opts)
        .with_context(|| format!("replaying {}", a.tlog.display()))?;
    let wall = started.elapsed().as_secs_f64();
    print_summary(&a, &cfg, &res, wall);
    Ok(())
}

fn print_summary(a: &Args, cfg: &Config, res: &ReplayResult, wall_s: f64) {
    let r = &res.read;
    let log_s = match (r.first_rx_us, r.last_rx_us) {
        (Some(f), Some(l)) => (l - f) as f64 * 1e-6,
        _ => 0.0,
    };
    println!(
        "replayed {} ({:?} filter): {} frames, {:.1} s of log in {:.2} s ({:.0}x real time), {} IMU steps, skipped {} bytes ({} CRC errors, {} unknown ids)",
        a.tlog.display(),
        cfg.filter.kind,
        r.frames,
        log_s,
        wall_s,
        if wall_s > 0.0 { log_s / wall_s } else { f64::NAN },
        res.counters.imu_steps,
        r.skipped_bytes,
        r.crc_errors,
        r.unknown_ids
    );
    if let Some(p) = &a.csv {
        println!("csv: {} ({} rows)", p.display(), res.estimates_written);
    }
    if let Some(p) = &a.out_tlog {
        println!(
            "output tlog: {} ({} mavins messages added)",
            p.display(),
            res.messages_out
        );
    }
    if let Some(aid) = &res.aid {
        println!("measurements fused / rejected per source:");
        for k in AidKind::ALL {
            let s = &aid[k.index()];
            if s.fused_count + s.rejected_count > 0 {
                println!(
                    "  {:<10} {:>7} fused {:>6} rejected",
                    k.name(),
                    s.fused_count,
                    s.rejected_count
                );
            }
        }
    } else {
        println!("the estimator never aligned (no still IMU window, GPS or magnetometer?)");
    }
    let warnings: Vec<_> = res
        .events
        .iter()
        .filter(|e| e.severity <= mavins::filter::Severity::Warning)
        .collect();
    println!("{} events ({} warnings)", res.events.len(), warnings.len());
    for e in res.events.iter().take(12) {
        println!("  {:>8.2} s  {}", e.t_us as f64 * 1e-6, e.text);
    }
    match score(&res.track) {
        Some(s) => print!("{}", s.table()),
        None => println!("no simulator truth in this log: no accuracy table"),
    }
}
