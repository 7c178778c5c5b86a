//! Start-anywhere helpers for tests: a tlog cut part-way through (a tlog cut between records
//! is a valid tlog), its replay from memory, and a score over the estimates from a given time.
//!
//! Scoring a cut log needs the flight's ground height (the airborne test in
//! `report::score` measures height above the first truth sample): the first truth row of the
//! whole log is put in front of the cut's truth. It lies far from every estimate in time, so it
//! is never interpolated across (truth holes > 0.5 s are not), it only sets the ground.

#![allow(dead_code)]

use mavins::config::Config;
use mavins::link::tlog::{TlogReader, TlogWriter};
use mavins::replay::{replay_reader, ReplayOptions, ReplayResult};
use mavins::report::score::{score, Score};
use mavins::report::track::{Track, TruthRow};

/// The records of `tlog` received at or after `t_cut_us` (receipt time, µs).
pub fn cut_tlog_at(tlog: &[u8], t_cut_us: u64) -> Vec<u8> {
    let frames: Vec<_> = TlogReader::new(tlog).collect();
    let mut w = TlogWriter::new(Vec::new());
    for f in frames.iter().filter(|f| f.rx_us >= t_cut_us) {
        w.write_raw(f.rx_us, &f.raw).expect("write to memory");
    }
    w.into_inner()
}

/// Receipt times (µs) of the first and last airborne truth row: more than 0.5 m above the
/// first truth row or faster than 1 m/s (the airborne rule of `report::score`).
pub fn airborne_span(truth: &[TruthRow]) -> Option<(u64, u64)> {
    let ground = truth.first()?.alt_msl_m;
    let air = |t: &&TruthRow| t.alt_msl_m - ground > 0.5 || t.vel_ned.xy().norm() > 1.0;
    Some((
        truth.iter().find(air)?.rx_us,
        truth.iter().rev().find(air)?.rx_us,
    ))
}

/// Replay tlog bytes with estimates kept at 50 Hz.
pub fn replay_bytes(tlog: &[u8], cfg: &Config) -> ReplayResult {
    replay_reader(
        TlogReader::new(tlog),
        0,
        cfg,
        &ReplayOptions {
            csv_rate_hz: 50.0,
            ..Default::default()
        },
    )
    .expect("replay from memory")
}

/// Score the estimates from `skip_s` seconds after the first one, with `ground` (the whole
/// log's first truth row) setting the ground height. With `all_rows` every estimate counts as
/// airborne (the ground is put 10 km down): for a cut that leaves little flight after the
/// settling time, the landing and the time on the ground are scored too.
pub fn score_from(
    track: &Track,
    ground: Option<TruthRow>,
    skip_s: f64,
    all_rows: bool,
) -> Option<Score> {
    let t0 = track.estimates.first()?.t_us;
    let from = t0 + (skip_s * 1e6) as u64;
    let mut t = track.clone();
    t.estimates.retain(|e| e.t_us >= from);
    if let Some(g) = ground {
        let early = TruthRow {
            rx_us: g
                .rx_us
                .min(t.truth.first()?.rx_us.saturating_sub(10_000_000)),
            alt_msl_m: g.alt_msl_m - if all_rows { 1e4 } else { 0.0 },
            ..g
        };
        t.truth.insert(0, early);
    }
    score(&t)
}

/// Score the estimates whose receipt time (through the track's clock fit) lies in
/// [`rx_from_us`, `rx_to_us`).
pub fn score_rx_window(
    track: &Track,
    ground: Option<TruthRow>,
    rx_from_us: f64,
    rx_to_us: f64,
    all_rows: bool,
) -> Option<Score> {
    let clock = mavins::report::clock::ClockFit::fit(&track.clock_pairs)?;
    let mut t = track.clone();
    t.estimates.retain(|e| {
        let rx = clock.rx_of(e.t_us);
        rx >= rx_from_us && rx < rx_to_us
    });
    score_from(&t, ground, 0.0, all_rows)
}

/// Every estimate kept is finite (state and covariance).
pub fn all_finite(track: &Track) -> bool {
    track.estimates.iter().all(|e| {
        [e.lat_rad, e.lon_rad, e.alt_msl_m]
            .iter()
            .chain(e.vel_ned.iter())
            .chain(e.q_nb.coords.iter())
            .chain(e.cov.iter())
            .all(|v| v.is_finite())
    })
}

/// Largest gap between successive estimates on receipt time, s, and the receipt time of the
/// last one (µs).
pub fn output_gaps(track: &Track) -> Option<(f64, f64)> {
    let clock = mavins::report::clock::ClockFit::fit(&track.clock_pairs)?;
    let rx: Vec<f64> = track
        .estimates
        .iter()
        .map(|e| clock.rx_of(e.t_us))
        .collect();
    let gap = rx.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max) * 1e-6;
    Some((gap, *rx.last()?))
}
