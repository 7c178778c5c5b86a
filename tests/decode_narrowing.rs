//! A replay's decoding thread steps over the IMU messages of the non-primary streams once the
//! autopilot's firmware is known (`link::wanted::decoder_ids_for`): on every shared tlog, each
//! frame that list leaves out, fed to a decoder that has read everything before it, yields no
//! sample and leaves every counter as it was — so stepping over it changes nothing.

use mavins::link::tlog::TlogReader;
use mavins::link::wanted::{decoder_ids_for, decoder_wants};
use mavins::link::{DecodeConfig, Decoder, ImuStream};
use mavlink::Message;
use std::path::Path;

/// The tlogs in tests/data.
fn logs() -> Vec<std::path::PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .expect("tests/data")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "tlog"))
        .collect();
    v.sort();
    assert!(v.len() >= 8, "{v:?}");
    v
}

/// Decode all of `path` with `cfg`; the frames left out once the firmware is known (how many,
/// and of which ids) after checking each one changed nothing.
fn left_out_frames(path: &Path, cfg: &DecodeConfig) -> (u64, Vec<u32>) {
    let mut d = Decoder::new(cfg.clone());
    let mut out = Vec::new();
    let (mut n, mut ids) = (0, Vec::new());
    for f in TlogReader::open(path).expect("log") {
        let id = f.msg.message_id();
        let wanted = decoder_ids_for(d.primary_imu(), cfg.emit_secondary_imus);
        let known = d.autopilot().is_some_and(|a| a.kind.is_some());
        let before = d.stats().clone();
        out.clear();
        d.decode_into(f.rx_us, &f.header, &f.msg, &mut out);
        if known && decoder_wants(id) && !wanted(id) {
            assert!(
                out.is_empty(),
                "{}: id {id} yielded {out:?}",
                path.display()
            );
            assert_eq!(&before, d.stats(), "{}: id {id}", path.display());
            n += 1;
            if !ids.contains(&id) {
                ids.push(id);
            }
        }
    }
    ids.sort();
    (n, ids)
}

#[test]
fn left_out_imu_frames_change_nothing_on_every_log() {
    let mut total = 0;
    for path in logs() {
        let (n, ids) = left_out_frames(&path, &DecodeConfig::default());
        assert!(
            ids.iter().all(|id| matches!(id, 26 | 27 | 105 | 116 | 129)),
            "{}: only IMU ids are left out: {ids:?}",
            path.display()
        );
        total += n;
        // Another primary stream named: RAW_IMU is left out then, where the log has it.
        let scaled2 = DecodeConfig {
            primary_imu: ImuStream::ScaledImu2,
            ..DecodeConfig::default()
        };
        total += left_out_frames(&path, &scaled2).0;
    }
    assert!(
        total > 10_000,
        "the logs hold secondary IMU streams: {total}"
    );
}

#[test]
fn nothing_is_left_out_when_secondary_imus_are_emitted() {
    for primary in [
        ImuStream::RawImu,
        ImuStream::ScaledImu,
        ImuStream::ScaledImu2,
        ImuStream::ScaledImu3,
        ImuStream::HighresImu,
    ] {
        let all = decoder_ids_for(primary, true);
        let narrow = decoder_ids_for(primary, false);
        let imu = [26, 27, 105, 116, 129];
        for id in 0..20_000 {
            assert_eq!(all(id), decoder_wants(id), "{primary:?} {id}");
            let expect = decoder_wants(id) && (!imu.contains(&id) || narrow(id));
            assert_eq!(narrow(id), expect, "{primary:?} {id}");
        }
        assert_eq!(
            imu.iter().filter(|&&id| narrow(id)).count(),
            1,
            "{primary:?}"
        );
    }
}
