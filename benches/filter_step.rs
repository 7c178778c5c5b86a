//! Throughput: IMU steps per second for the estimator alone (samples decoded in memory first)
//! and for tlog replay end to end (bytes → frames → samples → estimator → outputs).
//! `cargo bench --bench filter_step`; it prints the per-step time, nothing is asserted.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use mavins::config::Config;
use mavins::filter::Estimator;
use mavins::link::decode::Decoder;
use mavins::link::tlog::TlogReader;
use mavins::replay::{replay_reader, ReplayOptions};
use mavins::sample::{Sample, SampleData};
use std::hint::black_box;
use std::time::Instant;

fn load() -> (Vec<u8>, Vec<Sample>) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/box.tlog");
    let bytes = std::fs::read(path).expect("tests/data/box.tlog");
    let mut dec = Decoder::new(Config::default().decode);
    let mut samples = Vec::new();
    for f in TlogReader::new(std::io::Cursor::new(bytes.clone())) {
        dec.decode_into(f.rx_us, &f.header, &f.msg, &mut samples);
    }
    (bytes, samples)
}

fn bench(c: &mut Criterion) {
    let (bytes, samples) = load();
    let imu_steps = samples
        .iter()
        .filter(|s| matches!(s.data, SampleData::Imu(_)))
        .count() as u64;
    let cfg = Config::default();

    // One timed pass first so the figures are printed whatever criterion decides to report.
    let t0 = Instant::now();
    let mut est = Estimator::new(cfg.filter.clone());
    for s in &samples {
        black_box(est.push(s));
    }
    let filter_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let res = replay_reader(
        TlogReader::new(std::io::Cursor::new(bytes.clone())),
        0,
        &cfg,
        &ReplayOptions::default(),
    )
    .expect("replay");
    let replay_s = t1.elapsed().as_secs_f64();
    println!(
        "box.tlog: {} IMU steps; estimator alone {:.3} us/step ({:.0} steps/s); replay end to end {:.3} us/step ({:.0} steps/s); replay/filter = {:.2}",
        imu_steps,
        filter_s * 1e6 / imu_steps as f64,
        imu_steps as f64 / filter_s,
        replay_s * 1e6 / imu_steps as f64,
        imu_steps as f64 / replay_s,
        replay_s / filter_s
    );
    black_box(res.counters);

    let mut g = c.benchmark_group("imu_steps");
    g.throughput(Throughput::Elements(imu_steps));
    g.sample_size(10);
    g.bench_function("estimator_alone", |b| {
        b.iter(|| {
            let mut est = Estimator::new(cfg.filter.clone());
            for s in &samples {
                black_box(est.push(s));
            }
        })
    });
    g.bench_function("tlog_replay_end_to_end", |b| {
        b.iter(|| {
            replay_reader(
                TlogReader::new(std::io::Cursor::new(bytes.clone())),
                0,
                &cfg,
                &ReplayOptions::default(),
            )
            .expect("replay")
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
