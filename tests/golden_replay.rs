//! Golden digests of every shared log's replay: the estimate CSV, the output tlog and the
//! accuracy table must stay byte-identical unless a change means to alter the numbers.
//!
//! A refactor that moves a single bit of any estimate fails here. A change that is meant to
//! alter the numbers re-blesses the table with `MAVINS_BLESS_GOLDEN=1 cargo test --release
//! --test golden_replay` and says so (and why) in its commit message.

use mavins::config::Config;
use mavins::replay::{replay_file, ReplayOptions};
use mavins::report::score::score;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

const LOGS: [&str; 10] = [
    "box.tlog",
    "ap47-box.tlog",
    "ap47-fig8-noisy.tlog",
    "px4-box2.tlog",
    "fig8.tlog",
    "gpsglitch.tlog",
    "noisy-box.tlog",
    "static.tlog",
    "px4-box.tlog",
    "px4-static.tlog",
];

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn golden_path() -> PathBuf {
    data("golden/replay_digests.txt")
}

/// FNV-1a, 64 bit: a digest that needs no dependency; any changed byte changes it.
fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// `name kind digest length` for the CSV, the output tlog and the accuracy table of one log.
fn digests(name: &str) -> Vec<(String, String)> {
    let dir = std::env::temp_dir().join(format!("mavins-golden-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let csv = dir.join("out.csv");
    let out = dir.join("out.tlog");
    let res = replay_file(
        &data(name),
        &Config::default(),
        &ReplayOptions {
            csv_rate_hz: 50.0,
            csv: Some(csv.clone()),
            out_tlog: Some(out.clone()),
        },
    )
    .unwrap_or_else(|e| panic!("{name}: {e}"));
    let table = score(&res.track).map(|s| s.table()).unwrap_or_default();
    let mut rows = Vec::new();
    for (kind, bytes) in [
        ("csv", std::fs::read(&csv).expect("csv written")),
        ("tlog", std::fs::read(&out).expect("tlog written")),
        ("table", table.into_bytes()),
    ] {
        assert!(!bytes.is_empty() || kind == "table", "{name}: empty {kind}");
        rows.push((
            format!("{name} {kind}"),
            format!("{:016x} {}", fnv1a(&bytes), bytes.len()),
        ));
    }
    let _ = std::fs::remove_dir_all(&dir);
    rows
}

#[test]
fn every_shared_log_replays_byte_identical() {
    let mut now = BTreeMap::new();
    for name in LOGS {
        now.extend(digests(name));
    }
    if std::env::var_os("MAVINS_BLESS_GOLDEN").is_some() {
        let text: String = now.iter().map(|(k, v)| format!("{k} {v}\n")).collect();
        std::fs::write(golden_path(), text).expect("write golden digests");
        return;
    }
    let text =
        std::fs::read_to_string(golden_path()).expect("tests/data/golden/replay_digests.txt");
    let golden: BTreeMap<String, String> = text
        .lines()
        .filter_map(|l| {
            let mut it = l.splitn(3, ' ');
            let (a, b, rest) = (it.next()?, it.next()?, it.next()?);
            Some((format!("{a} {b}"), rest.to_string()))
        })
        .collect();
    let changed: Vec<String> = now
        .iter()
        .filter(|(k, v)| golden.get(*k) != Some(*v))
        .map(|(k, v)| format!("{k}: now {v}, golden {:?}", golden.get(k)))
        .collect();
    assert!(
        changed.is_empty(),
        "replay output changed (re-bless only if the change means to alter numbers):\n{}",
        changed.join("\n")
    );
    assert_eq!(golden.len(), now.len(), "golden table lists other logs");
}
