//! `mavins sim`: the built-in simulated vehicle and the estimator together over real loopback
//! UDP, the estimates streamed to a ground station and scored against exact truth; `--tlog FILE`
//! for the same flight in fast mode (no sockets); `--compare` for the scenario × filter table.

use anyhow::Context;
use mavins::daemon::Endpoint;
use mavins::estimate::Estimate;
use mavins::filter::FilterKind;
use mavins::replay::{replay_file, ReplayOptions};
use mavins::report::score::{score, Rmse, Score, RMSE_COLUMNS};
use mavins::simrun::compare::{compare, markdown, CompareOptions};
use mavins::simrun::exact::NavErrors;
use mavins::simrun::live::{run_live, LiveOptions};
use mavins_sitl::cli::SimArgs;
use mavins_sitl::{Scenario, Simulator};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub sim: SimArgs,
    /// A ground station to stream the estimates to (repeatable), e.g. QGroundControl or MAVProxy.
    #[arg(long, default_value = "udpout:127.0.0.1:14550")]
    pub gcs: Vec<Endpoint>,
    /// Aiding scheme, overriding the config: eskf (default), reset (Fig. 6.20), ins (unaided).
    #[arg(long, value_enum)]
    pub filter: Option<FilterKind>,
    /// TOML configuration (see `mavins config --print-default`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Where mavins listens for the vehicle (port 0: any free port).
    #[arg(long, default_value = "127.0.0.1:0")]
    pub listen: SocketAddr,
    /// Record every frame in and out of mavins to this .tlog.
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Period of the error line, sim seconds.
    #[arg(long, default_value_t = 1.0)]
    pub report_every: f64,
    /// Instead of one flight: the scenario comparison table (fast mode, eskf / reset / ins).
    #[arg(long)]
    pub compare: bool,
    /// Number of seeds per scenario in --compare, starting at --seed.
    #[arg(long, default_value_t = 3)]
    pub seeds: u64,
    /// Scenarios of --compare.
    #[arg(long, value_delimiter = ',', default_value = "box,fig8,plane")]
    pub compare_scenarios: Vec<Scenario>,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    if a.sim.udpout.is_some() {
        anyhow::bail!(
            "--udpout is for the standalone mavins-sitl; mavins sim sends the vehicle to its own \
             port (--listen) and the estimates to --gcs"
        );
    }
    let cfg = super::replay::load_config(a.config.as_deref(), a.filter)?;
    if a.compare {
        return run_compare(&a, &cfg);
    }
    if let Some(path) = &a.sim.tlog {
        return run_fast(&a, &cfg, path);
    }
    run_udp(&a, cfg)
}

fn run_compare(a: &Args, cfg: &mavins::config::Config) -> anyhow::Result<()> {
    let opts = CompareOptions {
        scenarios: a.compare_scenarios.clone(),
        seeds: (a.sim.seed..a.sim.seed.saturating_add(a.seeds.max(1))).collect(),
        kinds: vec![FilterKind::Eskf, FilterKind::Reset, FilterKind::Ins],
        base: a.sim.config(),
        threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let started = std::time::Instant::now();
    let rows = compare(cfg, &opts)?;
    println!(
        "airborne RMSE against truth, {} seed(s) from {} per scenario ({:.1} s):\n",
        opts.seeds.len(),
        a.sim.seed,
        started.elapsed().as_secs_f64()
    );
    print!("{}", markdown(&rows));
    Ok(())
}

fn run_fast(a: &Args, cfg: &mavins::config::Config, path: &std::path::Path) -> anyhow::Result<()> {
    let sim = a.sim.config();
    // Straight to the file and replayed from it: a long flight never has to fit in memory.
    Simulator::new(sim.clone())?.write_tlog(path)?;
    let opts = ReplayOptions {
        csv_rate_hz: 50.0,
        ..ReplayOptions::default()
    };
    let res =
        replay_file(path, cfg, &opts).with_context(|| format!("replaying {}", path.display()))?;
    println!(
        "{} seed {}: {:.1} s of flight, {} frames written to {}, {} IMU steps, {} events",
        sim.scenario,
        sim.seed,
        sim.duration(),
        res.read.frames,
        path.display(),
        res.counters.imu_steps,
        res.events.len()
    );
    for e in &res.events {
        println!("  {:>8.2} s  {}", e.t_us as f64 * 1e-6, e.text);
    }
    match score(&res.track) {
        Some(s) => print!("{}", summary_table(&s)),
        None => println!("the estimator never aligned: no accuracy table"),
    }
    Ok(())
}

fn run_udp(a: &Args, cfg: mavins::config::Config) -> anyhow::Result<()> {
    let opts = LiveOptions {
        sim: a.sim.config(),
        speedup: a.sim.speedup,
        vehicle_bind: a.sim.bind,
        listen: a.listen,
        gcs: a.gcs.clone(),
        record: a.record.clone(),
        report_every_s: a.report_every,
    };
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("starting the tokio runtime")?;
    let stop = Arc::new(AtomicBool::new(false));
    let report = rt.block_on(async {
        let flag = stop.clone();
        tokio::spawn(async move {
            if tokio::signal::ctrl_c().await.is_ok() {
                tracing::info!("Ctrl-C: stopping the vehicle");
                flag.store(true, Ordering::Relaxed);
            }
        });
        println!(
            "{:>7} {:>9} {:>8} {:>9} {:>8} {:>8} {:>8}  flags",
            "t s", "horiz m", "3σ", "down m", "3σ", "att °", "3σ"
        );
        run_live(cfg, opts, stop.clone(), &mut print_line).await
    })?;
    let v = &report.vehicle;
    println!(
        "vehicle: {:.1} s of flight{}, {} frames sent ({} refused), {} received",
        v.sim_time_s,
        if report.stopped { " (stopped)" } else { "" },
        v.frames_sent,
        v.frames_refused,
        v.frames_received
    );
    print!("{}", report.session);
    match score(&report.track) {
        Some(s) => print!("{}", summary_table(&s)),
        None => println!("no estimate was published: no accuracy table"),
    }
    Ok(())
}

/// One line per report period: errors against truth and the filter's 3σ.
fn print_line(e: &NavErrors, est: &Estimate) {
    let h = &est.health;
    let mut flags = Vec::new();
    if !h.aligned {
        flags.push("not-aligned");
    }
    if h.gps_glitch {
        flags.push("GPS-GLITCH");
    }
    if h.dead_reckoning {
        flags.push("dead-reckoning");
    }
    println!(
        "{:>7.1} {:>9.2} {:>8.2} {:>9.2} {:>8.2} {:>8.2} {:>8.2}  {}",
        e.t_s,
        e.horizontal_m(),
        e.horizontal_3sd_m(),
        e.vertical_m(),
        e.vertical_3sd_m(),
        e.attitude_deg(),
        e.attitude_3sd_deg(),
        flags.join(" ")
    );
}

/// mavins' RMSE (airborne and whole flight) and consistency against truth.
fn summary_table(s: &Score) -> String {
    let mut out = format!(
        "RMSE against truth (attitude deg, position m, velocity m/s); airborne {:.0} s\n{:<14}",
        s.airborne_s, ""
    );
    for c in RMSE_COLUMNS {
        out += &format!(" {c:>7}");
    }
    out.push('\n');
    for (name, r) in [
        ("airborne", &s.mavins_airborne),
        ("whole flight", &s.mavins_whole),
    ] {
        out += &format!("{name:<14}{}\n", row(r));
    }
    let c = &s.consistency;
    out += &format!(
        "truth within 3σ (airborne): position {:.1} %, velocity {:.1} %, attitude {:.1} %\n\
         mean NEES (χ²₃ mean 3): position {:.2}, velocity {:.2}, attitude {:.2}\n",
        100.0 * c.within_3sigma[0],
        100.0 * c.within_3sigma[1],
        100.0 * c.within_3sigma[2],
        c.mean_nees[0],
        c.mean_nees[1],
        c.mean_nees[2]
    );
    out
}

fn row(r: &Rmse) -> String {
    r.values.iter().map(|v| format!(" {v:>7.3}")).collect()
}
