//! `mavins demo simon|thermometers` run as a user would: printed figures checked against the
//! Riccati steady state and the simulation parameters, SVG files written and non-trivial.
use std::path::{Path, PathBuf};
use std::process::Command;

use mavins::kalman::dare;
use mavins::kalman::simon::SimonParams;

fn out_dir(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("mavins-demo-test-{}-{name}", std::process::id()))
}

fn demo(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_mavins"))
        .arg("demo")
        .args(args)
        .output()
        .expect("run mavins");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The numbers after each `key` on the line that starts with `line_start`.
fn number_after(text: &str, line_start: &str, key: &str) -> f64 {
    let line = text
        .lines()
        .find(|l| l.starts_with(line_start))
        .unwrap_or_else(|| panic!("no line '{line_start}' in:\n{text}"));
    let rest = &line[line
        .find(key)
        .unwrap_or_else(|| panic!("no '{key}' in '{line}'"))
        + key.len()..];
    rest.split_whitespace()
        .next()
        .and_then(|w| w.trim_end_matches(',').parse().ok())
        .unwrap_or_else(|| panic!("no number after '{key}' in '{line}'"))
}

fn assert_svgs(dir: &Path, names: &[&str]) {
    for n in names {
        let text = std::fs::read_to_string(dir.join(n)).unwrap_or_else(|e| panic!("{n}: {e}"));
        assert!(
            text.starts_with("<svg") && text.len() > 5000,
            "{n}: {} bytes",
            text.len()
        );
        assert!(
            text.matches("<polyline").count() + text.matches("<circle").count() >= 1,
            "{n} has no data"
        );
    }
}

#[test]
fn simon_demo_prints_errors_near_riccati_sigma_and_writes_four_figures() {
    let dir = out_dir("simon");
    let text = demo(&[
        "simon",
        "--duration",
        "300",
        "--seed",
        "3",
        "--out",
        dir.to_str().unwrap(),
    ]);
    println!("{text}");
    let ss = dare::solve(&SimonParams::default().system()).unwrap();
    let meas = number_after(&text, "RMS position measurement error", "error:");
    assert!(
        (meas / 10.0 - 1.0).abs() < 0.1,
        "measurement RMS {meas} vs 10 ft"
    );
    let pos = number_after(&text, "filter", "position error");
    let vel = number_after(&text, "filter", "velocity error");
    let sig_pos = number_after(&text, "filter", "a posteriori)");
    assert!(
        (sig_pos - ss.p_post[(0, 0)].sqrt()).abs() < 1e-3,
        "{sig_pos}"
    );
    // One 300 s run: the error RMS within 35 % of σ (a single run's errors are correlated).
    assert!(
        (pos / sig_pos - 1.0).abs() < 0.35,
        "position RMS {pos} vs σ {sig_pos}"
    );
    assert!(
        (vel / ss.p_post[(1, 1)].sqrt() - 1.0).abs() < 0.35,
        "velocity RMS {vel}"
    );
    // The filter beats the raw measurement several times over.
    assert!(pos < meas / 4.0);
    assert_svgs(
        &dir,
        &[
            "position.svg",
            "position-error.svg",
            "velocity.svg",
            "velocity-error.svg",
        ],
    );
    // Same seed, same numbers.
    let again = demo(&[
        "simon",
        "--duration",
        "300",
        "--seed",
        "3",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(text, again);
}

#[test]
fn thermometer_demo_tells_bias_from_noise_and_tracks_drift() {
    let dir = out_dir("thermo");
    let text = demo(&[
        "thermometers",
        "--seed",
        "4",
        "--out",
        dir.to_str().unwrap(),
    ]);
    println!("{text}");
    let a_bias = number_after(&text, "  A:", "bias");
    let a_sigma = number_after(&text, "  A:", "residual σ");
    let b_bias = number_after(&text, "  B:", "bias");
    let b_sigma = number_after(&text, "  B:", "residual σ");
    // Parameters used: A bias 0.8, σ 0.05; B bias 0, σ 0.8 (200 samples: 3 standard errors).
    assert!(
        (a_bias - 0.8).abs() < 3.0 * 0.05 / 200f64.sqrt(),
        "{a_bias}"
    );
    assert!(b_bias.abs() < 3.0 * 0.8 / 200f64.sqrt(), "{b_bias}");
    assert!((a_sigma / 0.05 - 1.0).abs() < 0.15 && (b_sigma / 0.8 - 1.0).abs() < 0.15);
    assert!(text.contains("observability rank is 1 of 2") && text.contains("it is 2"));
    let bias_rms = number_after(&text, "  after", "bias RMS error");
    let raw_a = number_after(&text, "  after", "raw A");
    let temp_rms = number_after(&text, "  after", "temperature RMS error");
    assert!(bias_rms < 0.3, "bias RMS {bias_rms}");
    assert!(
        temp_rms < raw_a / 2.0,
        "estimate {temp_rms} vs raw biased thermometer {raw_a}"
    );
    assert_svgs(
        &dir,
        &["static.svg", "dynamic-bias.svg", "dynamic-temperature.svg"],
    );
}

#[test]
fn bad_duration_is_an_error_not_a_panic() {
    let out = Command::new(env!("CARGO_BIN_EXE_mavins"))
        .args([
            "demo",
            "simon",
            "--duration=-1",
            "--out",
            out_dir("bad").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--duration"));
}
