//! The ULog reader on hostile input (random bytes, bit flips, deletions, insertions, truncation
//! of a real log: never panics, every byte accounted for, every untouched data message
//! recovered), appended data, its per-topic counts and values against pyulog (PX4's reference
//! parser), and the mapped samples' clocks against the same flight's tlog.

#[path = "support/damage.rs"]
mod damage;

use std::collections::{BTreeMap, HashMap, HashSet};
use std::process::Command;
use std::sync::Once;

use damage::{check_bytes_accounted, damage, read_file, DATA};
use mavins::link::ulog::{ULogData, ULogReader, ULogStats, UlogMapConfig, UlogMapper};
use mavins::sample::SampleData;
use proptest::prelude::*;

fn read_all(bytes: &[u8]) -> (Vec<ULogData>, ULogStats) {
    let mut r = ULogReader::new(bytes);
    let d: Vec<_> = r.by_ref().collect();
    (d, r.stats().clone())
}

fn check_accounting(s: &ULogStats, input_len: usize) {
    let detail = format!("skipped {} resyncs {}", s.skipped_bytes, s.resyncs);
    check_bytes_accounted(
        s.bytes,
        s.message_bytes,
        s.skipped_bytes,
        input_len,
        &detail,
    );
}

/// One message of a clean log, walked from the sizes alone (independent of the reader's rules).
#[derive(Debug, Clone, Copy)]
struct Msg {
    start: usize,
    end: usize,
    kind: u8,
    /// `A`: the message id it subscribes; `D`: its message id.
    msg_id: Option<u16>,
}

fn walk(b: &[u8]) -> Vec<Msg> {
    let mut out = Vec::new();
    let mut at = 16;
    while at + 3 <= b.len() {
        let size = usize::from(u16::from_le_bytes([b[at], b[at + 1]]));
        let end = at + 3 + size;
        if end > b.len() {
            break;
        }
        let kind = b[at + 2];
        let msg_id = match kind {
            b'A' => Some(u16::from_le_bytes([b[at + 4], b[at + 5]])),
            b'D' => Some(u16::from_le_bytes([b[at + 3], b[at + 4]])),
            _ => None,
        };
        out.push(Msg {
            start: at,
            end,
            kind,
            msg_id,
        });
        at = end;
    }
    out
}

/// A prefix of px4-box2.ulg cut at a message boundary, its messages, and where the definitions
/// end (the first data message).
struct Prefix {
    bytes: Vec<u8>,
    msgs: Vec<Msg>,
    data_start: usize,
}

fn prefix(len: usize) -> Prefix {
    let all = read_file("px4-box2.ulg");
    let msgs = walk(&all[..len]);
    let end = msgs.last().map_or(16, |m| m.end);
    let data_start = msgs
        .iter()
        .find(|m| m.kind == b'D')
        .map_or(end, |m| m.start);
    Prefix {
        bytes: all[..end].to_vec(),
        msgs,
        data_start,
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic_and_are_accounted_for(bytes in proptest::collection::vec(any::<u8>(), 0..4096)) {
        let (_, stats) = read_all(&bytes);
        check_accounting(&stats, bytes.len());
    }

    #[test]
    fn random_bytes_after_a_real_header_never_panic(junk in proptest::collection::vec(any::<u8>(), 0..4096)) {
        let p = prefix(400_000);
        let mut bytes = p.bytes[..p.data_start].to_vec();
        bytes.extend_from_slice(&junk);
        let (_, stats) = read_all(&bytes);
        check_accounting(&stats, bytes.len());
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn damaged_real_log_recovers_every_undamaged_message(
        damages in proptest::collection::vec((damage(), any::<usize>()), 1..4),
    ) {
        let p = prefix(600_000);
        let (reference, _) = read_all(&p.bytes);
        let data: Vec<&Msg> = p.msgs.iter().filter(|m| m.kind == b'D').collect();
        prop_assert_eq!(reference.len(), data.len());
        prop_assert!(data.len() > 1000, "a data section to damage: {}", data.len());
        // Damage only in the data section, i-th damage in the i-th of n segments, applied from
        // the last to the first (positions stay valid in the clean buffer's coordinates).
        let span = p.bytes.len() - p.data_start;
        let seg = span / damages.len();
        let mut bytes = p.bytes.clone();
        let mut damaged: Vec<(usize, usize)> = Vec::new();
        for (i, (d, at)) in damages.iter().enumerate().rev() {
            let at = p.data_start + i * seg + at % (seg - 500);
            let (b, lo, hi) = d.apply(&bytes, at);
            damaged.push((lo, hi));
            bytes = b;
        }
        let (got, stats) = read_all(&bytes);
        check_accounting(&stats, bytes.len());
        let touched = |a: usize, b: usize| damaged.iter().any(|&(lo, hi)| a < hi.max(lo + 1) && lo < b);
        // A data message is untouched when neither it nor its subscription was damaged (PX4 adds
        // subscriptions in the data section as topics appear).
        let sub_damaged: HashSet<u16> = p
            .msgs
            .iter()
            .filter(|m| m.kind == b'A' && touched(m.start, m.end))
            .filter_map(|m| m.msg_id)
            .collect();
        let have: HashSet<(&str, &[u8])> = got.iter().map(|d| (d.sub.topic.as_str(), d.payload.as_slice())).collect();
        let lost: Vec<_> = reference
            .iter()
            .zip(&data)
            .filter(|(_, m)| !touched(m.start, m.end) && !m.msg_id.is_some_and(|id| sub_damaged.contains(&id)))
            .filter(|(d, _)| !have.contains(&(d.sub.topic.as_str(), d.payload.as_slice())))
            .map(|(d, m)| (d.sub.topic.clone(), m.start))
            .collect();
        prop_assert!(lost.is_empty(), "undamaged messages lost: {:?}; damages {:?} at {:?}", lost, damages, damaged);
    }
}

#[test]
fn whole_log_reads_exactly_its_messages() {
    let all = read_file("px4-box2.ulg");
    let msgs = walk(&all);
    let (got, stats) = read_all(&all);
    check_accounting(&stats, all.len());
    assert_eq!(stats.skipped_bytes, 0);
    assert_eq!(stats.messages as usize, msgs.len());
    assert_eq!(
        got.len(),
        msgs.iter().filter(|m| m.kind == b'D').count(),
        "every data message"
    );
    assert_eq!(stats.version, Some(1));
}

#[test]
fn truncation_inside_the_last_message_is_flagged() {
    let p = prefix(300_000);
    let last = p.msgs[p.msgs.len() - 1];
    let cut = &p.bytes[..(last.start + last.end) / 2];
    let (_, stats) = read_all(cut);
    assert!(stats.truncated_tail);
    assert_eq!(
        stats.skipped_bytes,
        ((last.start + last.end) / 2 - last.start) as u64
    );
    check_accounting(&stats, cut.len());
}

#[test]
fn appended_data_after_a_gap_is_read() {
    // A log whose main section ends in a half-written message, with more data appended after
    // it: the flag bits point at the appended section (PX4's ULog "DATA_APPENDED").
    let p = prefix(400_000);
    let flags = p.msgs.iter().find(|m| m.kind == b'B').expect("flag bits");
    let cut = p.msgs[p.msgs.len() / 2];
    let mut bytes = p.bytes[..cut.start].to_vec();
    bytes.extend_from_slice(&p.bytes[cut.start..cut.start + 7]); // a torn message
    let appended_at = bytes.len() as u64;
    bytes.extend_from_slice(&p.bytes[cut.start..]);
    // incompat_flags[0] bit 0, appended_offsets[0] (flag bits payload: 8 + 8 + 3 × u64).
    let payload = flags.start + 3;
    bytes[payload + 8] |= 1;
    bytes[payload + 16..payload + 24].copy_from_slice(&appended_at.to_le_bytes());
    let (got, stats) = read_all(&bytes);
    let (reference, _) = read_all(&p.bytes);
    assert!(stats.appended_data);
    assert_eq!(got.len(), reference.len(), "{stats:?}");
    assert_eq!(stats.skipped_bytes, 7);
    check_accounting(&stats, bytes.len());
}

static PYULOG: Once = Once::new();

/// pyulog, PX4's reference parser: installed with pip if missing (the check must not skip).
fn pyulog(script: &str, arg: &str) -> String {
    PYULOG.call_once(|| {
        let import = || {
            Command::new("python3")
                .args(["-c", "import pyulog"])
                .status()
                .is_ok_and(|s| s.success())
        };
        if !import() {
            let pip = Command::new("python3")
                .args(["-m", "pip", "install", "--quiet", "pyulog"])
                .status();
            assert!(pip.is_ok_and(|s| s.success()) && import(), "pyulog missing");
        }
    });
    let out = Command::new("python3")
        .args(["-c", script, arg])
        .output()
        .expect("python3");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn topic_counts_and_values_match_pyulog() {
    let script = r#"
import sys
from pyulog import ULog
u = ULog(sys.argv[1])
for d in u.data_list:
    name = d.name if d.multi_id == 0 else "%s/%d" % (d.name, d.multi_id)
    print("count", name, len(d.data["timestamp"]))
    if d.name == "sensor_combined":
        print("gyro", repr(float(d.data["gyro_rad[0]"].astype("float64").sum())))
    if d.name == "vehicle_gps_position":
        print("lat", repr(float(d.data["latitude_deg"].sum())))
"#;
    let path = format!("{DATA}/px4-box2.ulg");
    let out = pyulog(script, &path);
    let mut counts = BTreeMap::new();
    let mut vals = HashMap::new();
    for l in out.lines() {
        let f: Vec<&str> = l.split_whitespace().collect();
        match f.as_slice() {
            ["count", k, v] => {
                counts.insert((*k).to_owned(), v.parse::<u64>().expect("count"));
            }
            [k, v] => {
                vals.insert((*k).to_owned(), v.parse::<f64>().expect("value"));
            }
            _ => {}
        }
    }
    let bytes = read_file("px4-box2.ulg");
    let (got, stats) = read_all(&bytes);
    assert_eq!(stats.counts, counts, "per topic and instance");
    let sum = |topic: &str, field: &str| -> f64 {
        got.iter()
            .filter(|d| d.sub.topic == topic && d.sub.multi_id == 0)
            .filter_map(|d| d.num(field))
            .sum()
    };
    let g = sum("sensor_combined", "gyro_rad[0]");
    assert!((g - vals["gyro"]).abs() < 1e-6, "{g} vs {}", vals["gyro"]);
    let lat = sum("vehicle_gps_position", "latitude_deg");
    assert!((lat - vals["lat"]).abs() < 1e-6, "{lat}");
}

#[test]
fn mapped_samples_are_on_the_tlogs_clock() {
    // ULog timestamps and the tlog's time_usec are the same PX4 boot clock: the GPS fixes of the
    // ULog (vehicle_gps_position.timestamp_sample) are the tlog's GPS_RAW_INT fixes.
    let bytes = read_file("px4-box2.ulg");
    let mut m = UlogMapper::new(UlogMapConfig {
        baro_age_us: 0,
        range_sigma_m: 0.05,
        emit_truth: true,
    });
    let mut out = Vec::new();
    for d in ULogReader::new(bytes.as_slice()) {
        m.map(&d, &mut out);
    }
    let ulog_gps: BTreeMap<u64, f64> = out
        .iter()
        .filter_map(|s| match &s.data {
            SampleData::Gps(g) => Some((s.t_us, g.lat_rad)),
            _ => None,
        })
        .collect();
    let imu = out
        .iter()
        .filter(|s| matches!(s.data, SampleData::Imu(_)))
        .count();
    let truth = out.iter().filter(|s| s.is_truth()).count();
    assert!(imu > 29_000, "400 Hz sensor_combined: {imu}");
    assert!(truth > 3_600, "50 Hz ground truth: {truth}");
    let tlog = read_file("px4-box2.tlog");
    let mut dec = mavins::link::Decoder::new(mavins::link::DecodeConfig::default());
    let (mut matched, mut fixes) = (0, 0);
    for f in mavins::link::TlogReader::new(tlog.as_slice()) {
        for s in dec.decode(f.rx_us, &f.header, &f.msg) {
            if let SampleData::Gps(g) = s.data {
                fixes += 1;
                // Nearest ULog fix within 1 ms (the tlog's time_usec is the same instant).
                let near = ulog_gps
                    .range(s.t_us.saturating_sub(1000)..=s.t_us + 1000)
                    .next();
                if let Some((_, lat)) = near {
                    assert!((lat - g.lat_rad).abs() < 2e-9, "fix at {}", s.t_us);
                    matched += 1;
                }
            }
        }
    }
    assert!(
        fixes > 400 && matched * 10 >= fixes * 9,
        "{matched} of {fixes} tlog fixes found in the ULog"
    );
}
