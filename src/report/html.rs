//! The report page: `DIR/index.html`, one self-contained file (inline SVG figures drawn by
//! [`super::plot`], inline CSS, a few lines of inline script; nothing fetched from anywhere).
//!
//! It shows the track in north/east (mavins, the autopilot's estimate, GPS, truth), the errors
//! against truth per axis with mavins' ±3σ band and the autopilot's error beside them, the
//! innovation test ratio of every aiding source with the gate at 1, the NEES of position,
//! velocity and attitude with the χ²₃ bounds, the estimator's events on the time axis, and the
//! RMSE and coverage tables (the numbers of [`super::score::Score::table`], same formatting).
//!
//! The inline script checks in the browser that every figure drew data (a line of at least three
//! points or a dot) and writes the result, and any script error, into the page
//! (`<body data-selfcheck=…>`, `<pre id="page-errors">`), where the browser test reads it.

use super::plot::{Figure, Mark, PlotError, Series};
use super::score::{Rmse, Score, RMSE_COLUMNS};
use super::series::{Errors, RatioSeries, ReportSeries};
use crate::estimate::AidKind;
use crate::filter::Severity;
use crate::kalman::chi2;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Test ratios above this are drawn at it (the gate is at 1; the scale stays readable).
const RATIO_CLIP: f64 = 5.0;
/// NEES above this many times the χ²₃ 97.5 % point is drawn at it.
const NEES_CLIP_FACTOR: f64 = 5.0;
/// Pixel size of the time-series figures and of the track.
const TS_SIZE: (u32, u32) = (760, 300);
const TRACK_SIZE: (u32, u32) = (760, 620);

#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("cannot write the report {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Plot(#[from] PlotError),
}

/// What the page is about.
pub struct PageInput<'a> {
    /// e.g. "mavins replay of box.tlog".
    pub title: &'a str,
    /// Lines under the title (source, filter, duration, …).
    pub facts: &'a [String],
    pub series: &'a ReportSeries,
    /// The accuracy tables; `None` without truth.
    pub score: Option<&'a Score>,
}

/// Write `dir/index.html` (creating `dir`); returns the page's path.
pub fn write_page(dir: &Path, input: &PageInput<'_>) -> Result<PathBuf, ReportError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ReportError::Io { path, source }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let path = dir.join("index.html");
    let html = page(input)?;
    std::fs::write(&path, html).map_err(io(&path))?;
    Ok(path)
}

/// Escape text for HTML.
fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The page as text.
pub fn page(input: &PageInput<'_>) -> Result<String, ReportError> {
    let s = input.series;
    let mut h = String::with_capacity(1 << 20);
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta name=\"viewport\" content=\"width=device-width\">\
         <title>{t}</title><style>{CSS}</style></head>\n<body>\n<h1>{t}</h1>\n",
        t = esc(input.title)
    );
    h += "<ul class=\"facts\">";
    for f in input.facts {
        let _ = write!(h, "<li>{}</li>", esc(f));
    }
    h += "</ul>\n<pre id=\"page-errors\"></pre>\n";
    h += "<nav><a href=\"#accuracy\">accuracy</a> · <a href=\"#track\">track</a> · \
          <a href=\"#errors\">errors</a> · <a href=\"#innovations\">innovations</a> · \
          <a href=\"#nees\">NEES</a> · <a href=\"#events\">events</a></nav>\n";

    h += "<section id=\"accuracy\"><h2>Accuracy</h2>\n";
    match input.score {
        Some(sc) => accuracy_tables(&mut h, sc),
        None => h += "<p>No simulator truth in this log: no accuracy table.</p>\n",
    }
    aid_table(&mut h, s);
    h += "</section>\n";

    h += "<section id=\"track\"><h2>Track</h2>\n";
    figure(
        &mut h,
        "track",
        &track_figure(s),
        "North/east about the first position in the log.",
    )?;
    h += "</section>\n";

    h += "<section id=\"errors\"><h2>Errors against truth</h2>\n";
    if s.has_truth() {
        h += "<p>Estimate − truth per axis; the shaded band is mavins' ±3σ.</p>\n<div class=\"grid\">\n";
        let axes = [
            ["north", "east", "down"],
            ["north", "east", "down"],
            ["about north", "about east", "about down"],
        ];
        let groups = [("position", "m"), ("velocity", "m/s"), ("attitude", "deg")];
        for (g, (name, unit)) in groups.iter().enumerate() {
            for (i, axis) in axes[g].iter().enumerate() {
                let ap = if g == 2 {
                    &s.autopilot_att
                } else {
                    &s.autopilot
                };
                let fig = error_figure(&s.mavins, ap, g, i, &format!("{name} error {axis}"), unit);
                figure(&mut h, &format!("err-{name}-{i}"), &fig, "")?;
            }
        }
        h += "</div>\n";
    } else {
        h += "<p>No truth in this log: no error plots.</p>\n";
    }
    h += "</section>\n";

    h += "<section id=\"innovations\"><h2>Innovation test ratios</h2>\n";
    if s.ratios.is_empty() {
        h += "<p>No aiding update was processed.</p>\n";
    } else {
        let _ = write!(h, "<p>Normalised innovation squared over the gate threshold, per aiding source: above the dashed gate at 1 the measurement was rejected. Values above {RATIO_CLIP} are drawn at {RATIO_CLIP}.</p>\n<div class=\"grid\">\n");
        for r in &s.ratios {
            figure(
                &mut h,
                &format!("ratio-{}", r.kind.name()),
                &ratio_figure(r),
                "",
            )?;
        }
        h += "</div>\n";
    }
    h += "</section>\n";

    h += "<section id=\"nees\"><h2>NEES</h2>\n";
    if s.has_truth() {
        figure(
            &mut h,
            "nees",
            &nees_figure(s),
            "Normalised estimation error squared eᵀP⁻¹e of each 3-dof group; a consistent filter stays between the χ²₃ 2.5 % and 97.5 % points 95 % of the time.",
        )?;
    } else {
        h += "<p>No truth in this log: no NEES.</p>\n";
    }
    h += "</section>\n";

    h += "<section id=\"events\"><h2>Events</h2>\n";
    if let Some(fig) = events_figure(s) {
        figure(
            &mut h,
            "events",
            &fig,
            "Severity on the MAVLink scale (lower is more severe).",
        )?;
    }
    events_table(&mut h, s);
    h += "</section>\n";
    let _ = write!(h, "<script>{SCRIPT}</script>\n</body></html>\n");
    Ok(h)
}

fn fmt3(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.3}")
    } else {
        "–".into()
    }
}

fn pct(v: f64) -> String {
    if v.is_finite() {
        format!("{:.1}", 100.0 * v)
    } else {
        "–".into()
    }
}

/// The RMSE table (rows and columns as `Score::table`) and the consistency table.
fn accuracy_tables(h: &mut String, sc: &Score) {
    let _ = write!(
        h,
        "<p>RMSE against truth (attitude deg, position m, velocity m/s); airborne {:.0} s.</p>\n\
         <table id=\"rmse\"><tr><th></th>",
        sc.airborne_s
    );
    for c in RMSE_COLUMNS {
        let _ = write!(h, "<th>{c}</th>");
    }
    h.push_str("</tr>\n");
    let rows: [(&str, &Rmse); 4] = [
        ("mavins airborne", &sc.mavins_airborne),
        ("autopilot airborne", &sc.autopilot_airborne),
        ("mavins whole log", &sc.mavins_whole),
        ("autopilot whole log", &sc.autopilot_whole),
    ];
    // A source without any scored quantity (no autopilot estimate in the log) gets no row.
    for (name, r) in rows
        .iter()
        .filter(|(_, r)| r.values.iter().any(|v| v.is_finite()))
    {
        let _ = write!(h, "<tr data-row=\"{name}\"><th>{name}</th>");
        for v in r.values {
            // The text table's own formatting ({:.3}), NaN included, so the two compare equal.
            let _ = write!(h, "<td>{v:.3}</td>");
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</table>\n");
    let c = &sc.consistency;
    h.push_str("<table id=\"coverage\"><tr><th>airborne</th><th>position</th><th>velocity</th><th>attitude</th></tr>\n");
    let row = |h: &mut String, key: &str, label: &str, v: [String; 3]| {
        let _ = writeln!(
            h,
            "<tr data-row=\"{key}\"><th>{label}</th><td>{}</td><td>{}</td><td>{}</td></tr>",
            v[0], v[1], v[2]
        );
    };
    row(
        h,
        "within 3-sigma %",
        "truth within mavins 3σ, %",
        c.within_3sigma.map(pct),
    );
    row(
        h,
        "mean NEES",
        "mean NEES (χ²₃ mean 3)",
        c.mean_nees.map(|v| format!("{v:.2}")),
    );
    row(
        h,
        "NEES below 97.5 %",
        "NEES below the χ²₃ 97.5 % point, %",
        c.nees_below_975.map(pct),
    );
    h.push_str("</table>\n");
    let _ = writeln!(
        h,
        "<p class=\"small\">Largest airborne horizontal error {} m; clock fit {:.6} receipt µs per autopilot µs, residual {:.0} µs RMS.</p>",
        fmt3(sc.max_horiz_airborne_m),
        sc.clock.b,
        sc.clock.rms_us
    );
}

fn aid_table(h: &mut String, s: &ReportSeries) {
    let Some(aid) = &s.aid else {
        h.push_str(
            "<p>The estimator never aligned (no still IMU window, GPS or magnetometer?).</p>\n",
        );
        return;
    };
    h.push_str(
        "<table id=\"aiding\"><tr><th>aiding source</th><th>fused</th><th>rejected</th></tr>\n",
    );
    for k in AidKind::ALL {
        let a = &aid[k.index()];
        if a.fused_count + a.rejected_count > 0 {
            let _ = writeln!(
                h,
                "<tr data-row=\"{n}\"><th>{n}</th><td>{}</td><td>{}</td></tr>",
                a.fused_count,
                a.rejected_count,
                n = k.name()
            );
        }
    }
    h.push_str("</table>\n");
}

fn events_table(h: &mut String, s: &ReportSeries) {
    let _ = write!(
        h,
        "<p>{} events ({} warnings or worse){}.</p>\n<table id=\"event-list\"><tr><th>t s</th><th>severity</th><th>event</th></tr>\n",
        s.events.len() as u64 + s.events_dropped,
        s.warnings(),
        if s.events_dropped > 0 {
            format!("; the first {} are listed", s.events.len())
        } else {
            String::new()
        }
    );
    for e in &s.events {
        let _ = writeln!(
            h,
            "<tr class=\"{cls}\"><td>{:.2}</td><td>{:?}</td><td>{}</td></tr>",
            e.t_us as f64 * 1e-6,
            e.severity,
            esc(&e.text),
            cls = if e.severity <= Severity::Warning {
                "warn"
            } else {
                "info"
            }
        );
    }
    h.push_str("</table>\n");
}

/// Append one figure; figures without drawable data are replaced by a note.
fn figure(h: &mut String, id: &str, fig: &Figure, caption: &str) -> Result<(), ReportError> {
    match fig.svg_string() {
        Ok(svg) => {
            let _ = writeln!(
                h,
                "<figure class=\"plot\" id=\"fig-{id}\">{svg}<figcaption>{}</figcaption></figure>",
                esc(caption)
            );
            Ok(())
        }
        Err(PlotError::Empty(_)) => {
            let _ = writeln!(
                h,
                "<p class=\"small\">{}: nothing to draw.</p>",
                esc(&fig.title)
            );
            Ok(())
        }
        Err(e) => Err(e.into()),
    }
}

fn track_figure(s: &ReportSeries) -> Figure {
    let mut fig = Figure::new("Track", "east (m)", "north (m)");
    fig.size = TRACK_SIZE;
    for (name, (x, y), mark) in [
        ("truth", &s.truth_ne, Mark::Line),
        ("GPS", &s.gps_ne, Mark::Points),
        ("autopilot", &s.autopilot_ne, Mark::Line),
        ("mavins", &s.mavins_ne, Mark::Line),
    ] {
        if !x.is_empty() {
            fig = fig.with(Series::new(name, x.clone(), y.clone(), mark));
        }
    }
    fig
}

fn error_figure(m: &Errors, ap: &Errors, g: usize, i: usize, title: &str, unit: &str) -> Figure {
    let mut fig = Figure::new(title, "time (s)", unit);
    fig.size = TS_SIZE;
    fig = fig
        .with(
            Series::line("mavins ±3σ", m.t.clone(), vec![0.0; m.t.len()])
                .with_band(m.sd[g][i].clone()),
        )
        .with(Series::line("mavins", m.t.clone(), m.err[g][i].clone()));
    if ap.err[g][i].iter().any(|v| v.is_finite()) {
        fig = fig.with(Series::line(
            "autopilot",
            ap.t.clone(),
            ap.err[g][i].clone(),
        ));
    }
    fig
}

/// One source's test ratios: fused updates, rejected ones, and the gate.
fn ratio_figure(r: &RatioSeries) -> Figure {
    let mut fig = Figure::new(
        &format!("{} test ratio", r.kind.name()),
        "time (s)",
        "test ratio",
    );
    fig.size = TS_SIZE;
    let (t0, t1) = (
        r.t.first().copied().unwrap_or(0.0),
        r.t.last().copied().unwrap_or(0.0),
    );
    for (name, fused) in [("fused", true), ("rejected", false)] {
        let (t, y): (Vec<f64>, Vec<f64>) =
            r.t.iter()
                .zip(&r.ratio)
                .zip(&r.fused)
                .filter(|(_, f)| **f == fused)
                .map(|((t, v), _)| (*t, v.min(RATIO_CLIP)))
                .unzip();
        if !t.is_empty() {
            fig = fig.with(Series::points(name, t, y));
        }
    }
    fig.with(Series::new(
        "gate",
        vec![t0, t1],
        vec![1.0, 1.0],
        Mark::Dashed,
    ))
}

fn nees_figure(s: &ReportSeries) -> Figure {
    let lo = chi2::quantile(0.025, 3.0);
    let hi = chi2::quantile(0.975, 3.0);
    let clip = NEES_CLIP_FACTOR * hi;
    let n = &s.nees;
    let mut fig = Figure::new("NEES (3 dof)", "time (s)", "NEES");
    fig.size = (TS_SIZE.0, 380);
    for (g, name) in ["position", "velocity", "attitude"].iter().enumerate() {
        let y = n.values[g].iter().map(|v| v.min(clip)).collect();
        fig = fig.with(Series::line(name, n.t.clone(), y));
    }
    let (t0, t1) = (
        n.t.first().copied().unwrap_or(0.0),
        n.t.last().copied().unwrap_or(0.0),
    );
    fig.with(Series::new(
        "χ²₃ 97.5 %",
        vec![t0, t1],
        vec![hi, hi],
        Mark::Dashed,
    ))
    .with(Series::new(
        "χ²₃ 2.5 %",
        vec![t0, t1],
        vec![lo, lo],
        Mark::Dashed,
    ))
}

fn events_figure(s: &ReportSeries) -> Option<Figure> {
    if s.events.is_empty() {
        return None;
    }
    let mut fig = Figure::new("Estimator events", "time (s)", "severity");
    fig.size = (TS_SIZE.0, 220);
    // The log's span as a baseline at the debug level (7), so the time axis is the log's.
    let first = s
        .events
        .first()
        .map_or(f64::INFINITY, |e| e.t_us as f64 * 1e-6);
    let last = s
        .events
        .last()
        .map_or(f64::NEG_INFINITY, |e| e.t_us as f64 * 1e-6);
    let (t0, t1) = (s.span_s.0.min(first), s.span_s.1.max(last));
    if t0 < t1 {
        fig = fig.with(Series::new(
            "log",
            vec![t0, t1],
            vec![7.0, 7.0],
            Mark::Dashed,
        ));
    }
    for (name, warn) in [("warning or worse", true), ("info", false)] {
        let (t, y): (Vec<f64>, Vec<f64>) = s
            .events
            .iter()
            .filter(|e| (e.severity <= Severity::Warning) == warn)
            .map(|e| (e.t_us as f64 * 1e-6, e.severity as u8 as f64))
            .unzip();
        if !t.is_empty() {
            fig = fig.with(Series::points(name, t, y));
        }
    }
    Some(fig)
}

const CSS: &str = "body{font-family:system-ui,sans-serif;max-width:1580px;margin:1em auto;padding:0 1em;color:#222}\
h1{font-size:1.5em}h2{border-bottom:1px solid #ccc;margin-top:1.6em}\
table{border-collapse:collapse;margin:.6em 0}td,th{border:1px solid #ccc;padding:.2em .6em;text-align:right}\
th:first-child{text-align:left}#event-list td:last-child{text-align:left}tr.warn td{color:#a40}\
figure{margin:.4em;display:inline-block}figure svg{max-width:100%;height:auto}\
figcaption{font-size:.85em;color:#555;max-width:760px}.grid{display:flex;flex-wrap:wrap}\
.small{font-size:.85em;color:#555}.facts{color:#444}#page-errors:empty{display:none}#page-errors{color:#b00}";

/// Self-check: every figure must hold a data mark (a polyline of ≥ 3 points or a dot; legend
/// entries are 2-point polylines); the result and any script error land in the DOM.
const SCRIPT: &str = r#"
(function(){
  var errs=document.getElementById('page-errors');
  window.addEventListener('error',function(e){errs.textContent+='error: '+e.message+'\n';});
  var bad=[],n=0;
  document.querySelectorAll('figure.plot').forEach(function(f){
    n++;
    var ok=f.querySelectorAll('svg circle').length>0;
    f.querySelectorAll('svg polyline').forEach(function(p){
      var pts=(p.getAttribute('points')||'').trim().split(/\s+/).filter(function(s){return s.length>0;});
      if(pts.length>=3){ok=true;}
    });
    if(!ok){bad.push(f.id);}
  });
  document.body.setAttribute('data-selfcheck', bad.length===0 ? ('ok '+n+' plots') : ('empty: '+bad.join(',')));
})();
"#;
