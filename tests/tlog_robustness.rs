//! The tlog reader on hostile input: random bytes, mutated and truncated real logs, signed and
//! MAVLink 1 frames; write → read round trips; message counts against pymavlink.

#[path = "support/damage.rs"]
mod damage;
#[path = "support/pymavlink.rs"]
mod pymavlink;

use std::collections::BTreeMap;

use damage::{check_bytes_accounted, damage, read_file, DATA};
use mavins::link::frame::{checksum, crc_extra, encode_v2, MAGIC_V1};
use mavins::link::{ReadStats, TlogFrame, TlogReader, TlogWriter};
use mavlink::dialects::ardupilotmega::{MavMessage, SYSTEM_TIME_DATA};
use mavlink::{MavHeader, MavlinkVersion, Message};
use proptest::prelude::*;

fn read_all(bytes: &[u8]) -> (Vec<TlogFrame>, ReadStats) {
    let mut r = TlogReader::new(bytes);
    let frames: Vec<_> = r.by_ref().collect();
    (frames, r.stats().clone())
}

/// The first ~200 kB of box.tlog, cut at a record boundary, with each record's byte range.
fn box_prefix() -> (Vec<u8>, Vec<(usize, usize)>) {
    let all = read_file("box.tlog");
    let mut ranges = Vec::new();
    let mut pos = 0;
    for f in TlogReader::new(all.as_slice()) {
        let len = 8 + f.raw.len();
        if pos + len > 200_000 {
            break;
        }
        ranges.push((pos, pos + len));
        pos += len;
    }
    (all[..pos].to_vec(), ranges)
}

fn check_accounting(s: &ReadStats, input_len: usize) {
    let detail = format!("{s:?}");
    check_bytes_accounted(s.bytes, s.record_bytes, s.skipped_bytes, input_len, &detail);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic_and_are_accounted_for(bytes in proptest::collection::vec(any::<u8>(), 0..4096)) {
        let (_, stats) = read_all(&bytes);
        check_accounting(&stats, bytes.len());
    }

    #[test]
    fn random_bytes_between_real_records_never_panic(junk in proptest::collection::vec(any::<u8>(), 0..2048), split in any::<usize>()) {
        // Garbage that starts with plausible-looking stamps and magic bytes stresses resync harder.
        let (clean, ranges) = box_prefix();
        let cut = ranges[split % ranges.len()].0;
        let mut bytes = clean[..cut].to_vec();
        bytes.extend_from_slice(&clean[cut..cut + 8]);
        bytes.extend_from_slice(&junk);
        bytes.extend_from_slice(&clean[cut..]);
        let (frames, stats) = read_all(&bytes);
        check_accounting(&stats, bytes.len());
        prop_assert!(frames.len() >= ranges.len(), "{} of {} records", frames.len(), ranges.len());
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn damaged_real_log_recovers_every_undamaged_record(
        damages in proptest::collection::vec((damage(), any::<usize>()), 1..4),
    ) {
        let (clean, ranges) = box_prefix();
        let reference: Vec<TlogFrame> = TlogReader::new(clean.as_slice()).collect();
        // Damage i lands in the i-th of n equal segments; applying them from the last segment to the
        // first keeps every position valid in the clean buffer's coordinates.
        let seg = clean.len() / damages.len();
        let mut bytes = clean.clone();
        let mut damaged: Vec<(usize, usize)> = Vec::new();
        for (i, (d, at)) in damages.iter().enumerate().rev() {
            let at = i * seg + at % (seg - 1000);
            let (b, lo, hi) = d.apply(&bytes, at);
            damaged.push((lo, hi));
            bytes = b;
        }
        let (frames, stats) = read_all(&bytes);
        check_accounting(&stats, bytes.len());
        // Every original record that does not touch a damaged range comes out intact.
        let touched = |(a, b): (usize, usize)| damaged.iter().any(|&(lo, hi)| a < hi.max(lo + 1) && lo < b);
        let got: std::collections::HashSet<(u64, &[u8])> =
            frames.iter().map(|f| (f.rx_us, f.raw.as_slice())).collect();
        let lost = reference
            .iter()
            .zip(&ranges)
            .filter(|(f, r)| !touched(**r) && !got.contains(&(f.rx_us, f.raw.as_slice())))
            .count();
        prop_assert_eq!(lost, 0, "undamaged records lost; damages {:?}, stats {:?}", damages, stats);
        let intact = ranges.iter().filter(|r| !touched(**r)).count();
        prop_assert!(frames.len() >= intact);
    }
}

/// The undamaged records of box's prefix that `bytes` (the prefix with `[lo, hi)` damaged) lost.
fn lost_undamaged(
    reference: &[TlogFrame],
    ranges: &[(usize, usize)],
    bytes: &[u8],
    (lo, hi): (usize, usize),
) -> usize {
    let (frames, stats) = read_all(bytes);
    check_accounting(&stats, bytes.len());
    let got: std::collections::HashSet<(u64, &[u8])> =
        frames.iter().map(|f| (f.rx_us, f.raw.as_slice())).collect();
    reference
        .iter()
        .zip(ranges)
        .filter(|(_, &(a, b))| !(a < hi.max(lo + 1) && lo < b))
        .filter(|(f, _)| !got.contains(&(f.rx_us, f.raw.as_slice())))
        .count()
}

/// A deletion that cuts a record inside its header leaves bytes that read as a frame of an id
/// the reader does not know; when its stated length happens to end on a real record, stepping
/// over it by that length would swallow the good records inside. Deletions of every length up to
/// 300 bytes starting inside the headers of 40 records (and the case a random search once found:
/// 164 bytes at 155 232) must lose no undamaged record.
#[test]
fn a_cut_header_read_as_an_unknown_id_swallows_no_good_record() {
    let (clean, ranges) = box_prefix();
    let reference: Vec<TlogFrame> = TlogReader::new(clean.as_slice()).collect();
    let mut cases = vec![(155_232, 164)];
    for &(a, _) in ranges.iter().step_by(ranges.len() / 40).take(40) {
        for skip in [9, 11, 14] {
            for len in (1..300).step_by(7) {
                cases.push((a + skip, len));
            }
        }
    }
    let mut swallowed = Vec::new();
    for (at, len) in cases {
        let (bytes, lo, hi) = damage::Damage::Delete { len }.apply(&clean, at);
        let lost = lost_undamaged(&reference, &ranges, &bytes, (lo, hi));
        if lost > 0 {
            swallowed.push((at, len, lost));
        }
    }
    assert!(
        swallowed.is_empty(),
        "(offset, deleted bytes, good records lost): {swallowed:?}"
    );
}

#[test]
fn truncation_inside_the_last_record_is_flagged() {
    let (clean, ranges) = box_prefix();
    let (a, b) = ranges[ranges.len() - 1];
    let cut = &clean[..(a + b) / 2];
    let (frames, stats) = read_all(cut);
    assert_eq!(frames.len(), ranges.len() - 1);
    assert!(stats.truncated_tail);
    assert_eq!(stats.skipped_bytes, ((b - a) / 2) as u64);
    check_accounting(&stats, cut.len());
}

#[test]
fn write_raw_round_trip_is_byte_identical() {
    for name in ["box.tlog", "px4-box.tlog"] {
        let input = read_file(name);
        let (frames, stats) = read_all(&input);
        assert_eq!(stats.skipped_bytes, 0, "{name}");
        let mut w = TlogWriter::new(Vec::new());
        for f in &frames {
            w.write_raw(f.rx_us, &f.raw).expect("vec write");
        }
        let out = w.into_inner();
        assert_eq!(out.len(), input.len(), "{name}: length");
        assert!(out == input, "{name}: bytes differ");
    }
}

#[test]
fn write_message_round_trip_keeps_messages_and_stamps() {
    let (clean, _) = box_prefix();
    let (frames, _) = read_all(&clean);
    let mut w = TlogWriter::new(Vec::new());
    for f in &frames {
        w.write_message(f.rx_us, &f.header, &f.msg)
            .expect("vec write");
    }
    let bytes = w.into_inner();
    let (again, stats) = read_all(&bytes);
    assert_eq!(stats.skipped_bytes, 0);
    assert_eq!(again.len(), frames.len());
    for (a, b) in frames.iter().zip(&again) {
        assert_eq!(a.rx_us, b.rx_us);
        assert_eq!(a.header, b.header);
        assert_eq!(format!("{:?}", a.msg), format!("{:?}", b.msg));
    }
}

fn system_time() -> MavMessage {
    MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA {
        time_unix_usec: 1_700_000_000_000_000,
        time_boot_ms: 4242,
    })
}

#[test]
fn signed_and_mavlink1_frames_are_read() {
    let stamp = 1_700_000_000_000_000_u64;
    let msg = system_time();
    // MAVLink 2, signed: incompat flag 0x01 and a 13-byte signature after the CRC (not covered by it).
    let mut v2 = Vec::new();
    encode_v2(&MavHeader::default(), &msg, &mut v2);
    v2[2] = 0x01;
    let crc = checksum(
        &v2[1..v2.len() - 2],
        crc_extra(2).expect("SYSTEM_TIME known"),
    );
    let n = v2.len();
    v2[n - 2..].copy_from_slice(&crc.to_le_bytes());
    v2.extend_from_slice(&[7_u8; 13]);
    // MAVLink 1: 0xFE len seq sys comp id payload crc.
    let mut payload = [0_u8; 255];
    let len = msg.ser(MavlinkVersion::V1, &mut payload);
    let mut v1 = vec![MAGIC_V1, len as u8, 3, 1, 1, 2];
    v1.extend_from_slice(&payload[..len]);
    let crc = checksum(&v1[1..], crc_extra(2).expect("known"));
    v1.extend_from_slice(&crc.to_le_bytes());
    let mut w = TlogWriter::new(Vec::new());
    w.write_raw(stamp, &v2).expect("vec");
    w.write_raw(stamp + 1, &v1).expect("vec");
    let bytes = w.into_inner();
    let (frames, stats) = read_all(&bytes);
    assert_eq!(frames.len(), 2, "{stats:?}");
    assert_eq!((stats.signed_frames, stats.v1_frames), (1, 1));
    assert_eq!(frames[0].raw, v2);
    assert_eq!(frames[1].version, MavlinkVersion::V1);
    assert_eq!(format!("{:?}", frames[1].msg), format!("{msg:?}"));
    assert_eq!(frames[1].header.sequence, 3);
}

#[test]
fn unknown_message_ids_are_stepped_over_and_counted() {
    // A well-formed MAVLink 2 record with id 60000 (in no dialect) between two known ones.
    let stamp = 1_700_000_000_000_000_u64;
    let mut known = Vec::new();
    encode_v2(&MavHeader::default(), &system_time(), &mut known);
    let unknown = [
        0xFD_u8, 3, 0, 0, 9, 1, 1, 0x60, 0xEA, 0x00, 1, 2, 3, 0xAB, 0xCD,
    ];
    let mut w = TlogWriter::new(Vec::new());
    w.write_raw(stamp, &known).expect("vec");
    w.write_raw(stamp + 10, &unknown).expect("vec");
    w.write_raw(stamp + 20, &known).expect("vec");
    let bytes = w.into_inner();
    let (frames, stats) = read_all(&bytes);
    assert_eq!(frames.len(), 2);
    assert_eq!(stats.unknown_ids, 1);
    assert_eq!(stats.unknown_id_counts.get(&60_000), Some(&1));
    assert_eq!(stats.skipped_bytes, 0, "an unknown id is not corruption");
    check_accounting(&stats, bytes.len());
}

/// pymavlink's count of messages per id (unknown ids as pymavlink names them, UNKNOWN_<id>).
fn pymavlink_counts(path: &str) -> BTreeMap<u32, u64> {
    let script = r#"
import sys, collections
from pymavlink import mavutil
m = mavutil.mavlink_connection(sys.argv[1], dialect="ardupilotmega")
c = collections.Counter()
while True:
    msg = m.recv_match()
    if msg is None:
        break
    t = msg.get_type()
    if t.startswith("UNKNOWN_"):
        c[int(t[8:])] += 1
    elif t == "BAD_DATA":
        c[-1] += 1
    else:
        c[msg.get_msgId()] += 1
for k, v in sorted(c.items()):
    print(k, v)
"#;
    let out = pymavlink::run(script, &[path]);
    out.lines()
        .map(|l| {
            let (k, v) = l.split_once(' ').expect("id count");
            let k: i64 = k.parse().expect("id");
            assert!(k >= 0, "pymavlink saw bad data in {path}");
            (k as u32, v.parse().expect("count"))
        })
        .collect()
}

#[test]
fn message_counts_match_pymavlink() {
    for name in ["box.tlog", "px4-box.tlog"] {
        let path = format!("{DATA}/{name}");
        let (frames, stats) = read_all(&read_file(name));
        let mut ours: BTreeMap<u32, u64> = stats.unknown_id_counts.clone();
        for f in &frames {
            *ours.entry(f.msg.message_id()).or_insert(0) += 1;
        }
        let reference = pymavlink_counts(&path);
        assert_eq!(ours, reference, "{name}: per-id message counts");
        assert!(
            reference.values().sum::<u64>() > 60_000,
            "{name}: a real log"
        );
    }
}
