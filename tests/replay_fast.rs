//! The fast replay path gives the same bytes as the fully checked one: a file replay without an
//! output tlog steps over frames no sample needs (unchecked) and scores on the fly in constant
//! memory; a one-pass replay of the same bytes checks and decodes every frame and scores the
//! whole kept track. CSV and accuracy table must match on every shared log.
//! Also: every dialect message outside `link::wanted` is one the decoder ignores.

use mavins::config::Config;
use mavins::link::tlog::TlogReader;
use mavins::link::wanted::{decoder_wants, DECODER_IDS};
use mavins::link::Decoder;
use mavins::replay::{replay_file, replay_reader, ReplayOptions};
use mavins::report::score::score;
use mavlink::dialects::ardupilotmega::{
    MavAutopilot, MavMessage, MavModeFlag, MavState, MavType, HEARTBEAT_DATA,
};
use mavlink::{MavHeader, Message};
use std::path::{Path, PathBuf};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// Every log the golden digest table lists (tests/golden_replay.rs).
fn shared_logs() -> Vec<String> {
    let text = std::fs::read_to_string(data("golden/replay_digests.txt")).expect("golden table");
    let mut logs: Vec<String> = text
        .lines()
        .filter_map(|l| l.split(' ').next())
        .map(str::to_owned)
        .collect();
    logs.dedup();
    assert!(logs.len() >= 10, "{logs:?}");
    logs
}

#[test]
fn fast_streamed_replay_equals_the_checked_collected_one_on_every_log() {
    let dir = std::env::temp_dir().join(format!("mavins-fast-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let cfg = Config::default();
    for name in shared_logs() {
        let name = name.as_str();
        let fast_csv = dir.join(format!("{name}.fast.csv"));
        let full_csv = dir.join(format!("{name}.full.csv"));
        let opts = |csv: &Path| ReplayOptions {
            csv_rate_hz: 50.0,
            csv: Some(csv.to_path_buf()),
            out_tlog: None,
        };
        let fast = replay_file(&data(name), &cfg, &opts(&fast_csv)).expect("fast replay");
        let bytes = std::fs::read(data(name)).expect("log");
        let full = replay_reader(
            TlogReader::new(bytes.as_slice()),
            bytes.len() as u64,
            &cfg,
            &opts(&full_csv),
        )
        .expect("full replay");
        assert!(
            fast.track.estimates.is_empty() && fast.track.truth.is_empty(),
            "{name}: the file replay kept its track"
        );
        assert!(
            !full.track.estimates.is_empty(),
            "{name}: the one-pass replay kept nothing"
        );
        assert_eq!(
            std::fs::read(&fast_csv).expect("csv"),
            std::fs::read(&full_csv).expect("csv"),
            "{name}: CSV differs"
        );
        let table = |t| score(t).map(|s| s.table());
        assert_eq!(
            table(&fast.track),
            table(&full.track),
            "{name}: accuracy table differs"
        );
        assert_eq!(fast.counters.imu_steps, full.counters.imu_steps, "{name}");
        assert_eq!(fast.events_total, full.events_total, "{name}");
        // Frames no sample needs were stepped over, and only those.
        assert_eq!(
            fast.read.frames + fast.read.stepped_over,
            full.read.frames,
            "{name}: frame counts"
        );
        assert!(fast.read.stepped_over > 0, "{name}: nothing stepped over");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn every_message_outside_the_wanted_list_is_ignored_by_the_decoder() {
    let mut dec = Decoder::new(Config::default().decode);
    let ap = MavHeader {
        system_id: 1,
        component_id: 1,
        sequence: 0,
    };
    let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_QUADROTOR,
        autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    });
    dec.decode(1_700_000_000_000_000, &ap, &hb);
    assert!(dec.autopilot().is_some());
    let before = format!("{:?}", dec.stats());
    let mut others = 0;
    for id in 0..=u16::MAX as u32 {
        let Some(msg) = MavMessage::default_message_from_id(id) else {
            continue;
        };
        assert_eq!(msg.message_id(), id);
        if decoder_wants(id) {
            continue;
        }
        others += 1;
        for header in [ap, MavHeader { system_id: 7, ..ap }] {
            let out = dec.decode(1_700_000_000_000_000, &header, &msg);
            assert!(out.is_empty(), "{} yields samples", msg.message_name());
        }
    }
    assert!(others > 200, "only {others} other messages in the dialect");
    // Ignored means not even counted (foreign, before heartbeat, unusable…).
    assert_eq!(format!("{:?}", dec.stats()), before);
    // And a wanted one does count (the check above can fail).
    let wanted = DECODER_IDS
        .iter()
        .filter_map(|&id| MavMessage::default_message_from_id(id))
        .filter(|m| m.message_id() != 0);
    for msg in wanted {
        dec.decode(
            1_700_000_000_000_000,
            &MavHeader { system_id: 7, ..ap },
            &msg,
        );
    }
    assert_ne!(format!("{:?}", dec.stats()), before);
}
