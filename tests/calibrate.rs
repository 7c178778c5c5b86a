//! Calibration: noise parameters recovered from simulated IMU data with known white noise,
//! Gauss–Markov bias (bias instability) and random walk; the `calibrate` command end to end on
//! tests/data/static.tlog and on a short CSV.
use std::process::Command;

use mavins::calib::allan::{identify, overlapping_adev, BIAS_INSTABILITY_FACTOR};
use mavins::calib::imu_calibration::ImuCalibration;
use mavins::calib::series::ImuSeries;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;

/// One simulated sensor axis: white noise density `n` (unit/√Hz), first-order Gauss–Markov
/// bias of standard deviation `gm_sigma` and correlation time `gm_tc_s`, and a random walk of
/// density `k` (unit/s/√Hz), sampled every `dt` s.
#[derive(Clone, Copy)]
struct AxisNoise {
    n: f64,
    gm_sigma: f64,
    gm_tc_s: f64,
    k: f64,
    offset: f64,
}

impl AxisNoise {
    fn simulate(&self, dt: f64, len: usize, rng: &mut StdRng) -> Vec<f64> {
        let phi = (-dt / self.gm_tc_s).exp();
        let gm_drive = self.gm_sigma * (1.0 - phi * phi).sqrt();
        let mut g = || rng.sample::<f64, _>(StandardNormal);
        let mut gm = self.gm_sigma * g();
        let mut rw = 0.0;
        (0..len)
            .map(|_| {
                let v = self.offset + self.n / dt.sqrt() * g() + gm + rw;
                gm = phi * gm + gm_drive * g();
                rw += self.k * dt.sqrt() * g();
                v
            })
            .collect()
    }

    /// The analytic bias instability of the Gauss–Markov part: its Allan deviation's peak / 0.664.
    /// σ²(τ) = 2 σ² T_c / τ · [1 − T_c/(2τ) (3 − 4 e^{−τ/T_c} + e^{−2τ/T_c})] (IEEE Std 952-1997,
    /// Annex C, exponentially correlated noise, with q_c² = 2 σ² / T_c).
    fn gm_bias_instability(&self) -> f64 {
        let tc = self.gm_tc_s;
        let peak = (1..4000)
            .map(|i| {
                let tau = tc * 0.01 * i as f64;
                let x = tau / tc;
                let bracket = 1.0 - (3.0 - 4.0 * (-x).exp() + (-2.0 * x).exp()) / (2.0 * x);
                (2.0 * self.gm_sigma.powi(2) * tc / tau * bracket).sqrt()
            })
            .fold(0.0, f64::max);
        peak / BIAS_INSTABILITY_FACTOR
    }
}

const DT: f64 = 0.01;
/// Four hours at 100 Hz: enough independent clusters up to τ ≈ 1600 s for the random walk.
const LEN: usize = 4 * 3600 * 100;

/// A gyro-like axis (rad/s) and an accelerometer-like axis (m/s²).
const GYRO: AxisNoise = AxisNoise {
    n: 4.2e-5,
    gm_sigma: 1.0e-4,
    gm_tc_s: 2.0,
    k: 2.1e-5,
    offset: 2e-3,
};
const ACCEL: AxisNoise = AxisNoise {
    n: 1.5e-3,
    gm_sigma: 3.0e-3,
    gm_tc_s: 4.0,
    k: 4.5e-4,
    offset: -9.80665,
};

fn rel(got: f64, want: f64) -> f64 {
    got / want - 1.0
}

#[test]
fn allan_recovers_known_noise_terms() {
    let mut rng = StdRng::seed_from_u64(2024);
    let mut series = ImuSeries {
        t_s: (0..LEN).map(|k| k as f64 * DT).collect(),
        ..ImuSeries::default()
    };
    for i in 0..3 {
        series.gyro_rps[i] = GYRO.simulate(DT, LEN, &mut rng);
        series.accel_mps2[i] = ACCEL.simulate(DT, LEN, &mut rng);
    }
    let cal = ImuCalibration::compute(&series).unwrap();
    let f = cal.filter_noise();
    let checks = [
        ("gyro N", f.gyro_noise_rps, GYRO.n, 0.10),
        ("gyro K", f.gyro_bias_rw_rps2, GYRO.k, 0.10),
        (
            "gyro B",
            f.gyro_bias_instability_rps,
            GYRO.gm_bias_instability(),
            0.25,
        ),
        ("accel N", f.accel_noise_mps2, ACCEL.n, 0.10),
        ("accel K", f.accel_bias_rw_mps3, ACCEL.k, 0.10),
        (
            "accel B",
            f.accel_bias_instability_mps2,
            ACCEL.gm_bias_instability(),
            0.25,
        ),
    ];
    for (what, got, want, tol) in checks {
        let got = got.unwrap_or_else(|| panic!("{what} not identified"));
        println!(
            "{what}: recovered {got:.4e}, true {want:.4e} ({:+.1} %)",
            100.0 * rel(got, want)
        );
        assert!(rel(got, want).abs() < tol, "{what}: {got:e} vs {want:e}");
    }
    // The snippet is valid TOML with the six keys under [filter].
    let toml: toml::Value = toml::from_str(&f.to_toml("simulation")).unwrap();
    let table = toml.get("filter").and_then(|t| t.as_table()).unwrap();
    assert_eq!(table.len(), 6);
    let n = table["gyro_noise_rps"].as_float().unwrap();
    assert!((n / f.gyro_noise_rps.unwrap() - 1.0).abs() < 1e-3);
}

#[test]
fn white_noise_alone_has_no_random_walk() {
    let mut rng = StdRng::seed_from_u64(9);
    let axis = AxisNoise {
        n: 1e-3,
        gm_sigma: 0.0,
        gm_tc_s: 1.0,
        k: 0.0,
        offset: 0.0,
    };
    let x = axis.simulate(DT, 360_000, &mut rng);
    let terms = identify(&overlapping_adev(&x, DT).unwrap());
    let n = terms.white.unwrap().value;
    assert!(rel(n, 1e-3).abs() < 0.05, "{n}");
    assert!(terms.random_walk.is_none(), "{:?}", terms.random_walk);
    // The bottom is the last usable point: B is only an upper bound.
    assert!(terms.bias_instability.unwrap().upper_bound);
}

fn run_calibrate(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_mavins"))
        .arg("calibrate")
        .args(args)
        .output()
        .expect("run mavins");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The number that follows the first `sep` in `line`.
fn number_after(line: &str, sep: &str) -> f64 {
    line.split(sep)
        .nth(1)
        .and_then(|rest| rest.split_whitespace().next())
        .and_then(|w| w.parse().ok())
        .unwrap_or_else(|| panic!("no number after '{sep}' in '{line}'"))
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("mavins-calib-test-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

#[test]
fn static_tlog_end_to_end() {
    let toml_path = tmp("static.toml");
    let plots = tmp("static-plots");
    let (ok, stdout, stderr) = run_calibrate(&[
        concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/static.tlog"),
        "--stream",
        "highres-imu",
        "--config-out",
        toml_path.to_str().unwrap(),
        "--out",
        plots.to_str().unwrap(),
    ]);
    assert!(ok, "calibrate failed: {stderr}");
    println!("{stdout}");
    // The whole 180 s log is still: the automatic stretch covers nearly all of it.
    assert!(stdout.contains("9008 IMU samples"), "{stdout}");
    let cfg: toml::Value = toml::from_str(&std::fs::read_to_string(&toml_path).unwrap()).unwrap();
    let f = &cfg["filter"];
    // The snippet is a valid mavins config: the filter takes the keys as they are.
    let loaded = mavins::config::Config::load(&toml_path).unwrap();
    assert_eq!(
        Some(loaded.filter.gyro_noise_rps),
        f["gyro_noise_rps"].as_float()
    );
    // HIGHRES_IMU gyro noise σ per 50 Hz sample is 4.2e-5 rad/s (pymavlink, whole log):
    // N ≈ σ √τ₀ = 6.0e-6 rad/s/√Hz.
    let n = f["gyro_noise_rps"].as_float().unwrap();
    assert!(n > 4.5e-6 && n < 7.5e-6, "gyro N {n}");
    let na = f["accel_noise_mps2"].as_float().unwrap();
    assert!(na > 6.0e-5 && na < 1.1e-4, "accel N {na}");
    // Gyro mean 1.322e-3 rad/s on x (pymavlink over the whole log), drift ≈ 1.45e-5 rad/s².
    let gx = stdout
        .lines()
        .find(|l| l.trim_start().starts_with("x "))
        .unwrap();
    let mean: f64 = gx.split_whitespace().nth(1).unwrap().parse().unwrap();
    assert!((mean - 1.322e-3).abs() < 2e-5, "gyro x mean {mean}");
    let drift: f64 = gx.split_whitespace().nth(3).unwrap().parse().unwrap();
    assert!(drift > 1.2e-5 && drift < 1.7e-5, "gyro x drift {drift}");
    for svg in ["allan-gyro.svg", "allan-accel.svg"] {
        let len = std::fs::metadata(plots.join(svg)).unwrap().len();
        assert!(len > 5000, "{svg}: {len} bytes");
    }
}

#[test]
fn short_csv_end_to_end_and_bad_csv_error() {
    let mut rng = StdRng::seed_from_u64(4);
    let mut text = String::from("t_s,gx,gy,gz,ax,ay,az,temp_c\n");
    for k in 0..3000 {
        let mut g = || rng.sample::<f64, _>(StandardNormal);
        text.push_str(&format!(
            "{:.3},{},{},{},{},{},{},{}\n",
            k as f64 * 0.01,
            0.01 + 1e-3 * g(),
            -0.02 + 1e-3 * g(),
            1e-3 * g(),
            0.05 + 0.01 * g(),
            0.01 * g(),
            -9.8 + 0.01 * g(),
            20.0 + k as f64 * 1e-3
        ));
    }
    let csv = tmp("short.csv");
    std::fs::write(&csv, text).unwrap();
    let (ok, stdout, stderr) = run_calibrate(&[
        csv.to_str().unwrap(),
        "--out",
        tmp("csv-plots").to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    assert!(
        stdout.contains("3000 IMU samples") && stdout.contains("temperature 20.00 … 23.00"),
        "{stdout}"
    );
    let snippet = &stdout[stdout.find("[filter]").unwrap()..];
    let n_line = snippet
        .lines()
        .find(|l| l.starts_with("gyro_noise_rps"))
        .unwrap();
    let n = number_after(n_line, "=");
    // 1e-3 rad/s per 100 Hz sample → N = 1e-4 rad/s/√Hz.
    assert!(rel(n, 1e-4).abs() < 0.1, "{n}");
    // A broken line is reported with its number, no panic.
    let bad = tmp("bad.csv");
    std::fs::write(&bad, "0,1,2,3,4,5,6\n0.01,1,2,oops,4,5,6\n").unwrap();
    let (ok, _, stderr) = run_calibrate(&[bad.to_str().unwrap()]);
    assert!(!ok && stderr.contains("line 2"), "{stderr}");
}

#[test]
fn px4_static_noisy_gyro_is_found_still() {
    // PX4 SIH's HIGHRES_IMU at rest is noisy (gyro x σ 0.100 rad/s by pymavlink over the whole
    // log): above the absolute stillness threshold, found by the relative one.
    let toml_path = tmp("px4.toml");
    let (ok, stdout, stderr) = run_calibrate(&[
        concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/px4-static.tlog"),
        "--config-out",
        toml_path.to_str().unwrap(),
        "--out",
        tmp("px4-plots").to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    println!("{stdout}");
    let line = stdout
        .lines()
        .find(|l| l.contains("after the first"))
        .unwrap();
    let used = number_after(line, " … ");
    assert!(used > 110.0, "still stretch ends at {used} s: {line}");
    let cfg: toml::Value = toml::from_str(&std::fs::read_to_string(&toml_path).unwrap()).unwrap();
    // White noise: N = σ √τ₀ per axis, RMS over axes, with pymavlink's σ = (0.10005, 0.04927,
    // 0.02133) rad/s at τ₀ = 5 ms → 4.635e-3 rad/s/√Hz.
    let n = cfg["filter"]["gyro_noise_rps"].as_float().unwrap();
    assert!(rel(n, 4.635e-3).abs() < 0.05, "gyro N {n}");
}
