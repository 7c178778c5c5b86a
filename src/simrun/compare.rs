//! The scenario comparison: for each scenario and seed, one simulated flight in fast mode,
//! replayed with each aiding scheme, scored against truth (airborne RMSE, NEES, 3-σ coverage).
//! With `eskf` against `reset` this is the notes' Fig. 6.21 (Kalman-aided INS) against
//! Fig. 6.20 (INS position reset to each GPS fix); `ins` is the unaided inertial solution.

use super::fast::{replay_bytes, simulate_tlog};
use super::SimRunError;
use crate::config::Config;
use crate::filter::FilterKind;
use crate::report::score::{score, Score, RMSE_COLUMNS};
use mavins_sitl::{Scenario, SimConfig};
use std::fmt::Write as _;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// Estimates kept for scoring, Hz on the autopilot clock.
const SCORE_RATE_HZ: f64 = 10.0;

#[derive(Debug, Clone)]
pub struct CompareOptions {
    pub scenarios: Vec<Scenario>,
    pub seeds: Vec<u64>,
    pub kinds: Vec<FilterKind>,
    /// Everything else of each flight (noise, faults, duration); scenario and seed are replaced.
    pub base: SimConfig,
    /// Worker threads (flights run in parallel).
    pub threads: usize,
}

/// One scenario × filter line of the table.
#[derive(Debug, Clone, PartialEq)]
pub struct CompareRow {
    pub scenario: Scenario,
    pub kind: FilterKind,
    /// Flights scored (a flight on which the estimator never aligned is not).
    pub runs: usize,
    /// Airborne RMSE over all flights, √(mean of each flight's RMSE²), in `RMSE_COLUMNS` order.
    pub rmse: [f64; 7],
    /// Mean NEES of position, velocity, attitude (χ²₃: mean 3), averaged over the flights.
    pub mean_nees: [f64; 3],
    /// Fraction of airborne time with truth inside ±3σ, averaged over the flights.
    pub within_3sigma: [f64; 3],
}

pub fn kind_name(k: FilterKind) -> &'static str {
    match k {
        FilterKind::Eskf => "eskf",
        FilterKind::Reset => "reset",
        FilterKind::Ins => "ins",
    }
}

/// Score one flight with every scheme.
fn one_flight(
    cfg: &Config,
    sim: &SimConfig,
    kinds: &[FilterKind],
) -> Result<Vec<Option<Score>>, SimRunError> {
    let bytes = simulate_tlog(sim)?;
    kinds
        .iter()
        .map(|&k| {
            let mut c = cfg.clone();
            c.filter.kind = k;
            let res = replay_bytes(&bytes, &c, SCORE_RATE_HZ)?;
            Ok(score(&res.track))
        })
        .collect()
}

/// Run the whole table.
pub fn compare(cfg: &Config, opts: &CompareOptions) -> Result<Vec<CompareRow>, SimRunError> {
    let jobs: Vec<(usize, u64)> = (0..opts.scenarios.len())
        .flat_map(|i| opts.seeds.iter().map(move |&s| (i, s)))
        .collect();
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<(usize, Vec<Option<Score>>)>> = Mutex::new(Vec::new());
    let failure: Mutex<Option<SimRunError>> = Mutex::new(None);
    std::thread::scope(|scope| {
        for _ in 0..opts.threads.max(1) {
            scope.spawn(|| loop {
                let j = next.fetch_add(1, Ordering::Relaxed);
                let Some(&(si, seed)) = jobs.get(j) else {
                    break;
                };
                let mut sim = opts.base.clone();
                sim.scenario = opts.scenarios[si];
                sim.seed = seed;
                match one_flight(cfg, &sim, &opts.kinds) {
                    Ok(scores) => {
                        tracing::info!(scenario = %sim.scenario, seed, "flight scored");
                        if let Ok(mut r) = results.lock() {
                            r.push((si, scores));
                        }
                    }
                    Err(e) => {
                        if let Ok(mut f) = failure.lock() {
                            f.get_or_insert(e);
                        }
                        break;
                    }
                }
            });
        }
    });
    if let Some(e) = failure.into_inner().ok().flatten() {
        return Err(e);
    }
    let results = results.into_inner().unwrap_or_default();
    let mut rows = Vec::new();
    for (si, &scenario) in opts.scenarios.iter().enumerate() {
        for (ki, &kind) in opts.kinds.iter().enumerate() {
            let scores: Vec<&Score> = results
                .iter()
                .filter(|(s, _)| *s == si)
                .filter_map(|(_, v)| v.get(ki).and_then(|s| s.as_ref()))
                .collect();
            rows.push(row(scenario, kind, &scores));
        }
    }
    Ok(rows)
}

fn row(scenario: Scenario, kind: FilterKind, scores: &[&Score]) -> CompareRow {
    let n = scores.len();
    let mean = |f: &dyn Fn(&Score) -> f64| {
        if n == 0 {
            f64::NAN
        } else {
            scores.iter().map(|s| f(s)).sum::<f64>() / n as f64
        }
    };
    CompareRow {
        scenario,
        kind,
        runs: n,
        rmse: std::array::from_fn(|i| mean(&|s| s.mavins_airborne.values[i].powi(2)).sqrt()),
        mean_nees: std::array::from_fn(|i| mean(&|s| s.consistency.mean_nees[i])),
        within_3sigma: std::array::from_fn(|i| mean(&|s| s.consistency.within_3sigma[i])),
    }
}

/// The table in markdown.
pub fn markdown(rows: &[CompareRow]) -> String {
    let mut s = String::new();
    let _ = write!(s, "| scenario | filter | runs |");
    for (c, unit) in RMSE_COLUMNS
        .iter()
        .zip(["°", "°", "°", "m", "m", "m/s", "m/s"])
    {
        let _ = write!(s, " {c} {unit} |");
    }
    let _ = writeln!(s, " NEES pos / vel / att | in 3σ pos / vel / att |");
    let _ = writeln!(s, "|---|---|---:|{}---:|---:|", "---:|".repeat(7));
    for r in rows {
        let _ = write!(s, "| {} | {} | {} |", r.scenario, kind_name(r.kind), r.runs);
        for v in r.rmse {
            let _ = write!(s, " {} |", sig3(v));
        }
        let _ = writeln!(
            s,
            " {} / {} / {} | {:.0} / {:.0} / {:.0} % |",
            sig3(r.mean_nees[0]),
            sig3(r.mean_nees[1]),
            sig3(r.mean_nees[2]),
            100.0 * r.within_3sigma[0],
            100.0 * r.within_3sigma[1],
            100.0 * r.within_3sigma[2]
        );
    }
    s
}

/// Three significant figures, without exponent for ordinary magnitudes.
fn sig3(v: f64) -> String {
    if !v.is_finite() {
        return "–".into();
    }
    let a = v.abs();
    if a >= 1e5 {
        format!("{v:.2e}")
    } else if a >= 100.0 {
        format!("{v:.0}")
    } else if a >= 10.0 {
        format!("{v:.1}")
    } else if a >= 1.0 {
        format!("{v:.2}")
    } else {
        format!("{v:.3}")
    }
}
