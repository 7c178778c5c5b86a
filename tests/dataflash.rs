//! The DataFlash reader on hostile input (random bytes, bit flips, deletions, insertions,
//! truncation of a real log: never panics, every byte accounted for, every untouched record
//! recovered), its record counts and values against pymavlink's DFReader, the units the log
//! declares for the columns the mapper reads, and the mapped GPS against the same flight's tlog.

#[path = "support/damage.rs"]
mod damage;
#[path = "support/pymavlink.rs"]
mod pymavlink;

use std::collections::{BTreeMap, HashSet};

use damage::{check_bytes_accounted, damage, read_file};
use mavins::link::dataflash::{DataFlashReader, DfMapConfig, DfMapper, DfRecord, DfStats};
use mavins::link::{DecodeConfig, Decoder, TlogReader};
use mavins::sample::{GpsVelocity, SampleData};
use proptest::prelude::*;

fn read_all(bytes: &[u8]) -> (Vec<DfRecord>, DfStats) {
    let mut r = DataFlashReader::new(bytes);
    let recs: Vec<_> = r.by_ref().collect();
    (recs, r.stats().clone())
}

fn check_accounting(s: &DfStats, input_len: usize) {
    let detail = format!("skipped {} resyncs {}", s.skipped_bytes, s.resyncs);
    check_bytes_accounted(s.bytes, s.record_bytes, s.skipped_bytes, input_len, &detail);
}

/// A prefix of ap47-box.BIN cut at a record boundary: its records with their byte ranges, and
/// the offset after the last FMT (the type definitions the rest depends on).
struct Prefix {
    bytes: Vec<u8>,
    ranges: Vec<(usize, usize)>,
    after_formats: usize,
}

/// Record boundaries of a clean log, walked from its FMT lengths alone (independent of the
/// reader's resynchronisation rules): (start, end, is FMT).
fn walk(b: &[u8]) -> Vec<(usize, usize, bool)> {
    let mut len = [0usize; 256];
    len[128] = 89;
    let mut out = Vec::new();
    let mut at = 0;
    while at + 3 <= b.len() && b[at] == 0xA3 && b[at + 1] == 0x95 {
        let l = len[usize::from(b[at + 2])];
        if l == 0 || at + l > b.len() {
            break;
        }
        if b[at + 2] == 128 {
            len[usize::from(b[at + 3])] = usize::from(b[at + 4]);
        }
        out.push((at, at + l, b[at + 2] == 128));
        at += l;
    }
    out
}

fn prefix(len: usize) -> Prefix {
    let all = read_file("ap47-box.BIN");
    let mut ranges = Vec::new();
    let mut after_formats = 0;
    for (a, b, fmt) in walk(&all[..len.min(all.len())]) {
        if fmt {
            after_formats = b;
        }
        ranges.push((a, b));
    }
    let end = ranges.last().map_or(0, |r| r.1);
    Prefix {
        bytes: all[..end].to_vec(),
        ranges,
        after_formats,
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
    fn random_bytes_with_headers_between_real_records(junk in proptest::collection::vec(any::<u8>(), 0..1024), split in any::<usize>()) {
        // Junk that starts with a real header stresses the resync harder.
        let p = prefix(150_000);
        let cut = p.ranges[p.ranges.len() / 2 + split % (p.ranges.len() / 2)].0;
        let mut bytes = p.bytes[..cut].to_vec();
        bytes.extend_from_slice(&p.bytes[cut..cut + 3]);
        bytes.extend_from_slice(&junk);
        bytes.extend_from_slice(&p.bytes[cut..]);
        let (recs, stats) = read_all(&bytes);
        check_accounting(&stats, bytes.len());
        prop_assert!(recs.len() >= p.ranges.len(), "{} of {} records", recs.len(), p.ranges.len());
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn damaged_real_log_recovers_every_undamaged_record(
        damages in proptest::collection::vec((damage(), any::<usize>()), 1..4),
    ) {
        let p = prefix(200_000);
        let (reference, _) = read_all(&p.bytes);
        prop_assert_eq!(reference.len(), p.ranges.len());
        // The damage lands after the type definitions (a damaged FMT loses its type's records,
        // which no reader can recover); damage i in the i-th of n equal segments, applied from
        // the last to the first so that positions stay valid in the clean buffer's coordinates.
        let span = p.bytes.len() - p.after_formats;
        let seg = span / damages.len();
        let mut bytes = p.bytes.clone();
        let mut damaged: Vec<(usize, usize)> = Vec::new();
        for (i, (d, at)) in damages.iter().enumerate().rev() {
            let at = p.after_formats + i * seg + at % (seg - 500);
            let (b, lo, hi) = d.apply(&bytes, at);
            damaged.push((lo, hi));
            bytes = b;
        }
        let (recs, stats) = read_all(&bytes);
        check_accounting(&stats, bytes.len());
        let touched = |(a, b): (usize, usize)| damaged.iter().any(|&(lo, hi)| a < hi.max(lo + 1) && lo < b);
        let got: HashSet<(&str, &[u8])> = recs.iter().map(|r| (r.name(), r.payload.as_slice())).collect();
        let lost: Vec<_> = reference
            .iter()
            .zip(&p.ranges)
            .filter(|(r, range)| !touched(**range) && !got.contains(&(r.name(), r.payload.as_slice())))
            .map(|(r, range)| (r.name().to_owned(), *range))
            .collect();
        prop_assert!(lost.is_empty(), "undamaged records lost: {:?}; damages {:?} at {:?}", lost, damages, damaged);
    }
}

#[test]
fn truncation_inside_the_last_record_is_flagged() {
    let p = prefix(100_000);
    let (a, b) = p.ranges[p.ranges.len() - 1];
    let cut = &p.bytes[..(a + b) / 2];
    let (recs, stats) = read_all(cut);
    assert_eq!(recs.len(), p.ranges.len() - 1);
    assert!(stats.truncated_tail);
    assert_eq!(stats.skipped_bytes, ((a + b) / 2 - a) as u64);
    check_accounting(&stats, cut.len());
}

/// pymavlink's DFReader on the first `len` bytes: per-type counts, and the sum of IMU GyrX and
/// of GPS Lat (values through its own FMT/format-character decoding).
fn pymavlink_reference(path: &str) -> (BTreeMap<String, u64>, f64, f64) {
    let script = r#"
import sys, collections
from pymavlink import DFReader
r = DFReader.DFReader_binary(sys.argv[1])
c = collections.Counter()
gyr = 0.0
lat = 0.0
while True:
    m = r.recv_msg()
    if m is None:
        break
    t = m.get_type()
    c[t] += 1
    if t == "IMU":
        gyr += m.GyrX
    if t == "GPS":
        lat += m.Lat
for k, v in sorted(c.items()):
    print("count", k, v)
print("gyr", repr(gyr))
print("lat", repr(lat))
"#;
    let out = pymavlink::run(script, &[path]);
    let mut counts = BTreeMap::new();
    let (mut gyr, mut lat) = (f64::NAN, f64::NAN);
    for l in out.lines() {
        let f: Vec<&str> = l.split_whitespace().collect();
        match f.as_slice() {
            ["count", k, v] => {
                counts.insert((*k).to_owned(), v.parse().expect("count"));
            }
            ["gyr", v] => gyr = v.parse().expect("gyr"),
            ["lat", v] => lat = v.parse().expect("lat"),
            _ => {}
        }
    }
    (counts, gyr, lat)
}

#[test]
fn records_and_values_match_pymavlink() {
    let p = prefix(1_500_000);
    let path = std::env::temp_dir().join(format!("mavins-df-{}.BIN", std::process::id()));
    std::fs::write(&path, &p.bytes).expect("write");
    let (recs, stats) = read_all(&p.bytes);
    assert_eq!(stats.skipped_bytes, 0);
    let (counts, gyr, lat) = pymavlink_reference(&path.to_string_lossy());
    let _ = std::fs::remove_file(&path);
    // pymavlink hides FMT/FMTU records' own count under the same names.
    let ours: BTreeMap<String, u64> = stats.counts.clone();
    for (k, v) in &counts {
        assert_eq!(ours.get(k), Some(v), "{k}");
    }
    assert!(counts.values().sum::<u64>() > 30_000, "a real log");
    let our_gyr: f64 = recs
        .iter()
        .filter(|r| r.name() == "IMU")
        .filter_map(|r| r.num("GyrX"))
        .sum();
    let our_lat: f64 = recs
        .iter()
        .filter(|r| r.name() == "GPS")
        .filter_map(|r| r.num("Lat"))
        .sum();
    assert!((our_gyr - gyr).abs() < 1e-9, "{our_gyr} vs {gyr}");
    assert!(
        (our_lat - lat).abs() < 1e-6 * lat.abs(),
        "{our_lat} vs {lat}"
    );
}

#[test]
fn declared_units_are_the_ones_the_mapper_assumes() {
    let bytes = read_file("ap47-box.BIN");
    let mut r = DataFlashReader::new(bytes.as_slice());
    for _ in r.by_ref().take(5000) {}
    let units = r.units();
    let formats: Vec<_> = r.formats().cloned().collect();
    let unit = |ty: &str, col: &str| -> (String, Option<f64>) {
        let f = formats
            .iter()
            .find(|f| f.name == ty)
            .unwrap_or_else(|| panic!("{ty}"));
        let i = f.index(col).unwrap_or_else(|| panic!("{ty}.{col}"));
        let (u, m) = units.of(f.type_id, i);
        (u.unwrap_or("").to_owned(), m.map(|m| (m as f32) as f64))
    };
    assert_eq!(unit("IMU", "GyrX").0, "rad/s");
    assert_eq!(unit("IMU", "AccZ").0, "m/s/s");
    assert_eq!(unit("BARO", "Press").0, "Pa");
    assert_eq!(unit("GPS", "Spd").0, "m/s");
    assert_eq!(unit("GPS", "VZ").0, "m/s");
    assert_eq!(unit("GPA", "HAcc").0, "m");
    assert_eq!(unit("XKF1", "VD").0, "m/s");
    // MagX is an integer in milligauss: Gauss × 0.001, the mapper's scale.
    let (u, m) = unit("MAG", "MagX");
    assert_eq!((u.as_str(), m), ("Gauss", Some(f64::from(0.001f32))));
    // GPA.SMS is milliseconds: the mapper's fix time × 1000 → µs.
    let (u, m) = unit("GPA", "SMS");
    assert_eq!((u.as_str(), m), ("s", Some(f64::from(0.001f32))));
}

#[test]
fn mapped_gps_fixes_are_the_tlogs_gps_raw_int_fixes() {
    // The same fix appears in both files: GPA.SMS × 1000 = GPS_RAW_INT.time_usec (boot µs),
    // and the same position, which checks the clock and the units of the mapping.
    let mut m = DfMapper::new(DfMapConfig { emit_truth: false });
    let mut out = Vec::new();
    let bytes = read_file("ap47-box.BIN");
    for rec in DataFlashReader::new(bytes.as_slice()) {
        m.map(&rec, &mut out);
    }
    let bin: BTreeMap<u64, (f64, f64, f64, GpsVelocity)> = out
        .iter()
        .filter_map(|s| match &s.data {
            SampleData::Gps(g) => Some((s.t_us, (g.lat_rad, g.lon_rad, g.alt_msl_m, g.velocity))),
            _ => None,
        })
        .collect();
    let mut dec = Decoder::new(DecodeConfig::default());
    let mut matched = 0;
    let mut with_vz = 0;
    let tlog = read_file("ap47-box.tlog");
    for f in TlogReader::new(tlog.as_slice()) {
        for s in dec.decode(f.rx_us, &f.header, &f.msg) {
            let SampleData::Gps(g) = s.data else {
                continue;
            };
            let Some(&(lat, lon, alt, vel)) = bin.get(&s.t_us) else {
                continue;
            };
            matched += 1;
            // degE7 in the tlog, 1e-7 deg in the BIN; alt mm vs cm.
            assert!((lat - g.lat_rad).abs() < 2e-9 && (lon - g.lon_rad).abs() < 2e-9);
            assert!(
                (alt - g.alt_msl_m).abs() < 0.011,
                "{alt} vs {}",
                g.alt_msl_m
            );
            if let (GpsVelocity::Ned(v), GpsVelocity::SpeedCourse { speed_mps, .. }) =
                (vel, g.velocity)
            {
                assert!((v.xy().norm() - speed_mps).abs() < 0.011);
                with_vz += 1;
            }
        }
    }
    assert!(matched > 600, "{matched} of {} fixes matched", bin.len());
    assert_eq!(with_vz, matched, "every BIN fix has its vertical velocity");
}

#[test]
fn whole_logs_read_exactly_their_records() {
    for name in ["ap47-box.BIN", "ap47-fig8-noisy.BIN"] {
        let all = read_file(name);
        let walked = walk(&all);
        let (recs, stats) = read_all(&all);
        check_accounting(&stats, all.len());
        assert_eq!(recs.len(), walked.len(), "{name}");
        assert!(recs
            .iter()
            .zip(&walked)
            .all(|(r, w)| r.offset as usize == w.0));
        // ap47-fig8-noisy.BIN ends inside a record (SITL stopped while writing).
        let tail = all.len() - walked.last().map_or(0, |w| w.1);
        assert_eq!(stats.skipped_bytes, tail as u64, "{name}");
        assert_eq!(stats.truncated_tail, tail > 0, "{name}");
    }
}

#[test]
fn deletion_next_to_a_record_without_time_keeps_it() {
    // Found by the property test: a record whose header survives a deletion runs on into a FILE
    // record (a type without TimeUS) and must not swallow it.
    let p = prefix(200_000);
    let mut bytes = p.bytes.clone();
    bytes.drain(163_779..163_839);
    let (recs, stats) = read_all(&bytes);
    check_accounting(&stats, bytes.len());
    let clean = read_all(&p.bytes).0;
    let have: HashSet<&[u8]> = recs.iter().map(|r| r.payload.as_slice()).collect();
    let file_rec = clean
        .iter()
        .find(|r| r.offset == 163_894)
        .expect("the FILE record");
    assert_eq!(file_rec.name(), "FILE");
    assert!(have.contains(file_rec.payload.as_slice()));
}
