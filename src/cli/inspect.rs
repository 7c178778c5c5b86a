//! `mavins inspect FILE.tlog`: what is in a tlog — duration, per-message counts and rates, the
//! system/component ids seen, the autopilot and vehicle from HEARTBEAT, what the reader skipped,
//! and how many samples the decoder makes of it. DataFlash and ULog files (recognised by
//! content) go to `inspect_log`; anything else is an error naming what the file looks like.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Context;
use mavins::link::decode::kind_name;
use mavins::link::flight_file::{detect, FlightFormat};
use mavins::link::{DecodeConfig, Decoder, ReadStats, TlogReader};
use mavins::sample::Sample;
use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::Message;

#[derive(clap::Args)]
pub struct Args {
    /// The flight log to summarise: .tlog, DataFlash .BIN or ULog .ulg (recognised by content).
    pub file: PathBuf,
    /// Print the summary as one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Per message type: id, count.
#[derive(Default)]
struct MsgCount {
    id: u32,
    count: u64,
}

/// Per sender (system, component): frames and what its HEARTBEAT says.
#[derive(Default)]
struct Sender {
    frames: u64,
    heartbeat: Option<(String, String)>,
}

/// Seconds from the first to the last time stamp (µs); 0 without both.
pub(super) fn span_s(first_us: Option<u64>, last_us: Option<u64>) -> f64 {
    match (first_us, last_us) {
        (Some(a), Some(b)) => b.saturating_sub(a) as f64 * 1e-6,
        _ => 0.0,
    }
}

/// `n` events over `duration_s` seconds, per second; 0 over an empty span.
pub(super) fn per_second(n: u64, duration_s: f64) -> f64 {
    if duration_s > 0.0 {
        n as f64 / duration_s
    } else {
        0.0
    }
}

/// Samples per kind of sample (`kind_name`), counting `samples`.
pub(super) fn count_kinds(samples: &[Sample], counts: &mut BTreeMap<&'static str, u64>) {
    for s in samples {
        *counts.entry(kind_name(&s.data)).or_insert(0) += 1;
    }
}

struct Summary {
    file: String,
    read: ReadStats,
    messages: BTreeMap<&'static str, MsgCount>,
    senders: BTreeMap<(u32, u8), Sender>,
    decoder: Decoder,
    samples: BTreeMap<&'static str, u64>,
}

impl Summary {
    fn duration_s(&self) -> f64 {
        span_s(self.read.first_rx_us, self.read.last_rx_us)
    }

    fn rate_hz(&self, count: u64) -> f64 {
        per_second(count, self.duration_s())
    }

    /// Message names sorted by count (largest first), then name.
    fn sorted_messages(&self) -> Vec<(&'static str, &MsgCount)> {
        let mut v: Vec<_> = self.messages.iter().map(|(k, c)| (*k, c)).collect();
        v.sort_by(|a, b| b.1.count.cmp(&a.1.count).then(a.0.cmp(b.0)));
        v
    }
}

fn summarise(a: &Args) -> anyhow::Result<Summary> {
    let mut reader =
        TlogReader::open(&a.file).with_context(|| format!("inspect {}", a.file.display()))?;
    let mut messages: BTreeMap<&'static str, MsgCount> = BTreeMap::new();
    let mut senders: BTreeMap<(u32, u8), Sender> = BTreeMap::new();
    let mut decoder = Decoder::new(DecodeConfig::default());
    let mut samples: BTreeMap<&'static str, u64> = BTreeMap::new();
    let mut out = Vec::new();
    for f in reader.by_ref() {
        let m = messages.entry(f.msg.message_name()).or_default();
        m.id = f.msg.message_id();
        m.count += 1;
        let s = senders
            .entry((f.header.system_id, f.header.component_id))
            .or_default();
        s.frames += 1;
        if let (None, MavMessage::HEARTBEAT(hb)) = (&s.heartbeat, &f.msg) {
            s.heartbeat = Some((format!("{:?}", hb.autopilot), format!("{:?}", hb.mavtype)));
        }
        out.clear();
        decoder.decode_into(f.rx_us, &f.header, &f.msg, &mut out);
        count_kinds(&out, &mut samples);
    }
    if let Some(e) = reader.io_error() {
        anyhow::bail!("reading {} failed: {e}", a.file.display());
    }
    Ok(Summary {
        file: a.file.display().to_string(),
        read: reader.stats().clone(),
        messages,
        senders,
        decoder,
        samples,
    })
}

fn autopilot_line(s: &Summary) -> String {
    match s.decoder.autopilot() {
        Some(ap) => {
            let kind = ap.kind.map_or("unknown".to_owned(), |k| format!("{k:?}"));
            let vehicle = s
                .senders
                .get(&(u32::from(ap.system_id), ap.component_id))
                .and_then(|x| x.heartbeat.as_ref())
                .map_or("unknown".to_owned(), |(_, t)| t.clone());
            format!(
                "system {} component {}: {kind}, {vehicle}",
                ap.system_id, ap.component_id
            )
        }
        None => "none found (no vehicle HEARTBEAT)".to_owned(),
    }
}

fn text(s: &Summary) -> String {
    let r = &s.read;
    let mut o = String::new();
    let _ = writeln!(o, "file        {}", s.file);
    let _ = writeln!(o, "duration    {:.1} s", s.duration_s());
    let _ = writeln!(
        o,
        "frames      {} (MAVLink 1: {}, signed: {}), {} bytes",
        r.frames, r.v1_frames, r.signed_frames, r.bytes
    );
    let _ = writeln!(
        o,
        "skipped     {} bytes, {} CRC errors, {} resyncs, {} unknown ids, {} undecodable, truncated tail: {}",
        r.skipped_bytes,
        r.crc_errors,
        r.resyncs,
        r.unknown_ids,
        r.undecodable,
        if r.truncated_tail { "yes" } else { "no" }
    );
    let _ = writeln!(o, "autopilot   {}", autopilot_line(s));
    let _ = writeln!(o, "senders");
    for ((sys, comp), x) in &s.senders {
        let hb = x
            .heartbeat
            .as_ref()
            .map_or(String::new(), |(ap, t)| format!("  HEARTBEAT {ap} {t}"));
        let _ = writeln!(o, "  {sys:>3}/{comp:<3} {:>8} frames{hb}", x.frames);
    }
    let _ = writeln!(o, "messages    (count, rate over the file's duration)");
    for (name, m) in s.sorted_messages() {
        let _ = writeln!(
            o,
            "  {:<28} {:>6} {:>8} {:>8.2} Hz",
            name,
            m.id,
            m.count,
            s.rate_hz(m.count)
        );
    }
    for (id, n) in &r.unknown_id_counts {
        let _ = writeln!(
            o,
            "  {:<28} {:>6} {:>8} {:>8.2} Hz",
            "(unknown id)",
            id,
            n,
            s.rate_hz(*n)
        );
    }
    let _ = writeln!(o, "samples     (decoded, SI units)");
    for (kind, n) in &s.samples {
        let _ = writeln!(o, "  {kind:<28} {n:>15} {:>8.2} Hz", s.rate_hz(*n));
    }
    let d = s.decoder.stats();
    let _ = writeln!(
        o,
        "decoder     {} GPS repeats dropped, {} foreign, {} before HEARTBEAT, {} non-finite, {} reboots",
        d.gps_duplicates, d.foreign, d.before_heartbeat, d.non_finite, d.reboots
    );
    o
}

/// JSON string literal (RFC 8259 escapes).
fn js(s: &str) -> String {
    let mut o = String::with_capacity(s.len() + 2);
    o.push('"');
    for c in s.chars() {
        match c {
            '"' => o.push_str("\\\""),
            '\\' => o.push_str("\\\\"),
            c if (c as u32) < 0x20 => {
                let _ = write!(o, "\\u{:04x}", c as u32);
            }
            c => o.push(c),
        }
    }
    o.push('"');
    o
}

fn json(s: &Summary) -> String {
    let r = &s.read;
    let opt = |v: Option<u64>| v.map_or("null".to_owned(), |x| x.to_string());
    let messages: Vec<String> = s
        .sorted_messages()
        .iter()
        .map(|(name, m)| {
            format!(
                "{{\"name\":{},\"id\":{},\"count\":{},\"rate_hz\":{:.3}}}",
                js(name),
                m.id,
                m.count,
                s.rate_hz(m.count)
            )
        })
        .collect();
    let unknown: Vec<String> = r
        .unknown_id_counts
        .iter()
        .map(|(id, n)| format!("{{\"id\":{id},\"count\":{n}}}"))
        .collect();
    let senders: Vec<String> = s
        .senders
        .iter()
        .map(|((sys, comp), x)| {
            let (ap, t) = x
                .heartbeat
                .as_ref()
                .map_or(("null".to_owned(), "null".to_owned()), |(a, t)| (js(a), js(t)));
            format!(
                "{{\"system\":{sys},\"component\":{comp},\"frames\":{},\"autopilot\":{ap},\"type\":{t}}}",
                x.frames
            )
        })
        .collect();
    let autopilot = match s.decoder.autopilot() {
        Some(a) => format!(
            "{{\"system\":{},\"component\":{},\"kind\":{},\"vehicle_type\":{}}}",
            a.system_id,
            a.component_id,
            a.kind.map_or("null".to_owned(), |k| js(&format!("{k:?}"))),
            a.vehicle_type.map_or("null".to_owned(), |t| t.to_string())
        ),
        None => "null".to_owned(),
    };
    let samples: Vec<String> = s
        .samples
        .iter()
        .map(|(k, n)| format!("{}:{n}", js(k)))
        .collect();
    format!(
        "{{\"file\":{},\"duration_s\":{:.3},\"first_rx_us\":{},\"last_rx_us\":{},\"frames\":{},\"v1_frames\":{},\
         \"signed_frames\":{},\"bytes\":{},\"skipped_bytes\":{},\"crc_errors\":{},\"resyncs\":{},\"unknown_ids\":{},\
         \"undecodable\":{},\"truncated_tail\":{},\"autopilot\":{autopilot},\"senders\":[{}],\"messages\":[{}],\
         \"unknown\":[{}],\"samples\":{{{}}}}}",
        js(&s.file),
        s.duration_s(),
        opt(r.first_rx_us),
        opt(r.last_rx_us),
        r.frames,
        r.v1_frames,
        r.signed_frames,
        r.bytes,
        r.skipped_bytes,
        r.crc_errors,
        r.resyncs,
        r.unknown_ids,
        r.undecodable,
        r.truncated_tail,
        senders.join(","),
        messages.join(","),
        unknown.join(","),
        samples.join(",")
    )
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let format = detect(&a.file)?;
    if format != FlightFormat::Tlog {
        return super::inspect_log::run(&a.file, format, a.json);
    }
    let s = summarise(&a)?;
    if a.json {
        println!("{}", json(&s));
    } else {
        print!("{}", text(&s));
    }
    Ok(())
}
