//! `mavins inspect FLIGHT.BIN` / `FLIGHT.ulg`: what is in a DataFlash or ULog file — duration,
//! records per type (topics), their rates, the units the log declares for the columns mavins
//! reads, the autopilot's events, what the reader skipped, and the samples mavins makes of it.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use anyhow::Context;
use mavins::link::dataflash::{DataFlashReader, DfMapConfig, DfMapper};
use mavins::link::flight_file::{FileStats, FlightFormat};
use mavins::link::ulog::{ULogReader, UlogMapConfig, UlogMapper};
use mavins::link::DecodeConfig;
use mavins::sample::Sample;

use super::inspect::{count_kinds, per_second, span_s};

/// DataFlash types whose column units are listed (the ones the mapper reads).
const DF_MAPPED: [&str; 12] = [
    "RISI", "IMU", "GPS", "GPA", "BARO", "MAG", "ATT", "POS", "XKF1", "SIM", "SIM2", "RFRH",
];

struct LogSummary {
    format: FlightFormat,
    file: FileStats,
    samples: BTreeMap<&'static str, u64>,
    /// Extra lines: units, events, info.
    details: Vec<String>,
}

impl LogSummary {
    fn duration_s(&self) -> f64 {
        span_s(self.file.first_us, self.file.last_us)
    }

    fn rate_hz(&self, n: u64) -> f64 {
        per_second(n, self.duration_s())
    }
}

fn count_samples(out: &mut Vec<Sample>, samples: &mut BTreeMap<&'static str, u64>) {
    count_kinds(out, samples);
    out.clear();
}

fn dataflash(path: &Path) -> anyhow::Result<LogSummary> {
    let f = File::open(path).with_context(|| format!("inspect {}", path.display()))?;
    let mut r = DataFlashReader::new(BufReader::new(f));
    let mut m = DfMapper::new(DfMapConfig { emit_truth: true });
    let mut samples = BTreeMap::new();
    let mut out = Vec::new();
    let mut events = Vec::new();
    for rec in r.by_ref() {
        m.map(&rec, &mut out);
        count_samples(&mut out, &mut samples);
        let t = rec.time_us().unwrap_or(0) as f64 * 1e-6;
        let ev = match rec.name() {
            "ARM" => rec
                .num("ArmState")
                .map(|s| if s > 0.0 { "armed" } else { "disarmed" }.to_owned()),
            "MODE" => rec.num("Mode").map(|x| format!("mode {x}")),
            "EV" => rec.num("Id").map(|x| format!("event id {x}")),
            "MSG" => rec
                .format
                .index("Message")
                .and_then(|i| rec.format.text(&rec.payload, i)),
            _ => None,
        };
        if let Some(e) = ev {
            events.push(format!("  {t:>9.3} s  {} {e}", rec.name()));
        }
    }
    m.finish(&mut out);
    count_samples(&mut out, &mut samples);
    if let Some(e) = r.io_error() {
        anyhow::bail!("reading {} failed: {e}", path.display());
    }
    let s = r.stats();
    let mut details = vec![format!(
        "formats     {} types defined ({} FMT records refused)",
        r.formats().count(),
        s.bad_formats
    )];
    details.push("units       (FMTU/UNIT/MULT) of the columns mavins reads".into());
    for f in r.formats().filter(|f| DF_MAPPED.contains(&f.name.as_str())) {
        let cols: Vec<String> = f
            .columns
            .iter()
            .enumerate()
            .map(|(i, c)| match r.units().of(f.type_id, i) {
                // MULT values are stored as doubles of decimal constants: print them at f32 precision.
                (Some(u), Some(mult)) if mult != 0.0 && mult != 1.0 => {
                    format!("{c} {u}×{}", mult as f32)
                }
                (Some(u), _) if !u.is_empty() => format!("{c} {u}"),
                _ => c.clone(),
            })
            .collect();
        details.push(format!("  {:<5} {}", f.name, cols.join(", ")));
    }
    details.push(format!("events      ({})", events.len()));
    details.extend(events.into_iter().take(40));
    Ok(LogSummary {
        format: FlightFormat::DataFlash,
        file: s.into(),
        samples,
        details,
    })
}

fn ulog(path: &Path) -> anyhow::Result<LogSummary> {
    let f = File::open(path).with_context(|| format!("inspect {}", path.display()))?;
    let mut r = ULogReader::new(BufReader::new(f));
    let dc = DecodeConfig::default();
    let mut m = UlogMapper::new(UlogMapConfig {
        baro_age_us: mavins::filter::timing::Delays::us(dc.delays.baro_px4_ms),
        range_sigma_m: dc.range_sigma_m,
        emit_truth: true,
    });
    let mut samples = BTreeMap::new();
    let mut out = Vec::new();
    for d in r.by_ref() {
        m.map(&d, &mut out);
        count_samples(&mut out, &mut samples);
    }
    if let Some(e) = r.io_error() {
        anyhow::bail!("reading {} failed: {e}", path.display());
    }
    let s = r.stats();
    let mut details = vec![format!(
        "ulog        version {}, {} parameters, {} dropouts ({} ms), appended data: {}, {} topics without a usable format",
        s.version.map_or("?".to_owned(), |v| v.to_string()),
        r.params().len(),
        s.dropouts,
        s.dropout_ms,
        if s.appended_data { "yes" } else { "no" },
        s.unusable_subscriptions
    )];
    for key in ["sys_name", "ver_hw", "ver_sw", "ver_sw_release"] {
        if let Some(v) = r.info().get(key) {
            details.push(format!("  {key:<14} {v}"));
        }
    }
    details.push(format!("log strings ({} kept)", r.log_lines().len()));
    for (t, level, text) in r.log_lines().iter().take(20) {
        details.push(format!(
            "  {:>9.3} s  [{}] {text}",
            *t as f64 * 1e-6,
            *level as char
        ));
    }
    let file = FileStats::from(s);
    Ok(LogSummary {
        format: FlightFormat::ULog,
        file,
        samples,
        details,
    })
}

fn text(path: &Path, s: &LogSummary) -> String {
    let f = &s.file;
    let mut o = String::new();
    let _ = writeln!(o, "file        {}", path.display());
    let _ = writeln!(o, "format      {}", s.format.name());
    let _ = writeln!(o, "duration    {:.1} s (log time)", s.duration_s());
    let _ = writeln!(o, "records     {}, {} bytes", f.records, f.bytes);
    let _ = writeln!(
        o,
        "skipped     {} bytes, {} resyncs, truncated tail: {}",
        f.skipped_bytes,
        f.resyncs,
        if f.truncated_tail { "yes" } else { "no" }
    );
    let word = match s.format {
        FlightFormat::ULog => "topics",
        _ => "messages",
    };
    let _ = writeln!(o, "{word:<11} (count, rate over the log's duration)");
    let mut counts: Vec<_> = f.counts.iter().collect();
    counts.sort_by(|a, b| b.1.cmp(a.1).then(a.0.cmp(b.0)));
    for (name, n) in counts {
        let _ = writeln!(o, "  {name:<40} {n:>8} {:>8.2} Hz", s.rate_hz(*n));
    }
    for d in &s.details {
        let _ = writeln!(o, "{d}");
    }
    let _ = writeln!(o, "samples     (decoded, SI units)");
    for (kind, n) in &s.samples {
        let _ = writeln!(o, "  {kind:<28} {n:>12} {:>8.2} Hz", s.rate_hz(*n));
    }
    o
}

fn json(path: &Path, s: &LogSummary) -> String {
    let js = |x: &str| format!("{x:?}");
    let f = &s.file;
    let counts: Vec<String> = f
        .counts
        .iter()
        .map(|(k, n)| format!("{}:{n}", js(k)))
        .collect();
    let samples: Vec<String> = s
        .samples
        .iter()
        .map(|(k, n)| format!("{}:{n}", js(k)))
        .collect();
    format!(
        "{{\"file\":{},\"format\":{},\"duration_s\":{:.3},\"records\":{},\"bytes\":{},\"skipped_bytes\":{},\
         \"resyncs\":{},\"truncated_tail\":{},\"counts\":{{{}}},\"samples\":{{{}}}}}",
        js(&path.display().to_string()),
        js(s.format.name()),
        s.duration_s(),
        f.records,
        f.bytes,
        f.skipped_bytes,
        f.resyncs,
        f.truncated_tail,
        counts.join(","),
        samples.join(",")
    )
}

/// Summarise a DataFlash or ULog file (`format` from detection).
pub fn run(path: &Path, format: FlightFormat, as_json: bool) -> anyhow::Result<()> {
    let s = match format {
        FlightFormat::DataFlash => dataflash(path)?,
        FlightFormat::ULog => ulog(path)?,
        FlightFormat::Tlog => anyhow::bail!("{} is a tlog", path.display()),
    };
    if as_json {
        println!("{}", json(path, &s));
    } else {
        print!("{}", text(path, &s));
    }
    Ok(())
}
