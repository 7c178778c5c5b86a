//! Reading and checking a TOML configuration: unknown keys in any table are errors, and every
//! numeric setting must lie in its allowed range (finite always; positive for a noise, a standard
//! deviation or a rate; a probability strictly inside (0, 1)). Errors name the key, its value and
//! the allowed range, e.g. `filter.gyro_noise_rps = inf: must be a finite number > 0`.
//!
//! The range of a key follows from its name (the project's naming convention: `_prob`, `_sd`,
//! `_noise`, `_hz`, `_s`, `_ms`, …), with the few exceptions where 0 means "off" listed in
//! [`EXCEPTIONS`]; a new setting is thereby checked as soon as it follows the convention.

use super::Config;
use toml::Value;

/// What a numeric setting may be.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Allowed {
    /// Any finite number.
    Finite,
    /// Finite and ≥ 0.
    NonNegative,
    /// Finite and > 0.
    Positive,
    /// Strictly inside (0, 1).
    Probability,
    /// Finite, inside [lo, hi].
    Range(f64, f64),
}

impl Allowed {
    fn admits(self, x: f64) -> bool {
        x.is_finite()
            && match self {
                Allowed::Finite => true,
                Allowed::NonNegative => x >= 0.0,
                Allowed::Positive => x > 0.0,
                Allowed::Probability => x > 0.0 && x < 1.0,
                Allowed::Range(lo, hi) => x >= lo && x <= hi,
            }
    }
}

impl std::fmt::Display for Allowed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Allowed::Finite => write!(f, "a finite number"),
            Allowed::NonNegative => write!(f, "a finite number >= 0"),
            Allowed::Positive => write!(f, "a finite number > 0"),
            Allowed::Probability => write!(f, "a probability strictly between 0 and 1"),
            Allowed::Range(lo, hi) => write!(f, "a number in [{lo}, {hi}]"),
        }
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CheckError {
    #[error("{0}")]
    Syntax(String),
    #[error("unknown key `{0}` (see `mavins config --print-default` for every key)")]
    UnknownKey(String),
    #[error("`{key} = {value}`: must be {allowed}")]
    OutOfRange {
        key: String,
        value: String,
        allowed: Allowed,
    },
}

/// Keys whose range does not follow from the naming rule (0 = "do not ask" / "never" / "off"),
/// or that need a tighter bound.
const EXCEPTIONS: &[(&str, Allowed)] = &[
    // Stream requests: 0 = do not ask for that stream.
    ("daemon.imu_hz", Allowed::NonNegative),
    ("daemon.gps_hz", Allowed::NonNegative),
    ("daemon.baro_hz", Allowed::NonNegative),
    ("daemon.attitude_hz", Allowed::NonNegative),
    ("daemon.system_time_hz", Allowed::NonNegative),
    // 0 = no status line.
    ("daemon.status_interval_s", Allowed::NonNegative),
    // A fraction of the requested rate.
    ("daemon.rate_short_fraction", Allowed::Probability),
    // 0 = no per-source decode limit.
    ("daemon.max_decode_hz", Allowed::NonNegative),
    // Counts (integers), at least one.
    ("daemon.request_attempts", Allowed::Range(1.0, 1000.0)),
    ("daemon.lock_heartbeats", Allowed::Range(1.0, 100.0)),
    ("daemon.tcp_max_clients", Allowed::Range(1.0, 1024.0)),
    // The World Magnetic Model's epochs.
    ("filter.wmm_year", Allowed::Range(1900.0, 2100.0)),
    // 0 = off.
    ("filter.mag_residual_deg", Allowed::NonNegative),
    ("filter.gps_reset_after_s", Allowed::NonNegative),
    // A time constant; 0 would be a division by zero.
    ("filter.gps_bias_tau_s", Allowed::Positive),
    // The covariance prediction's rotation and growth limits (filter/core.rs): 0 or less would
    // predict at every IMU step, which is a setting of `cov_max_interval_s`, not of these.
    ("filter.cov_max_angle_rad", Allowed::Positive),
    ("filter.cov_max_growth", Allowed::Positive),
];

/// The rule for a key by its name.
fn allowed_for(key: &str) -> Allowed {
    if let Some((_, a)) = EXCEPTIONS.iter().find(|(k, _)| *k == key) {
        return *a;
    }
    let name = key.rsplit('.').next().unwrap_or(key);
    let has = |s: &str| name.contains(s);
    if name.ends_with("_prob") {
        Allowed::Probability
    } else if has("_sd")
        || has("sigma")
        || has("noise")
        || has("_rw_")
        || name.ends_with("_scale")
        || name.ends_with("_hz")
    {
        Allowed::Positive
    } else if name.ends_with("_s") {
        // Durations, windows, timeouts: 0 would make a window empty or a timeout fire at once.
        Allowed::Positive
    } else if name.ends_with("_ms")
        || has("instability")
        || name.ends_with("_m")
        || name.ends_with("_deg")
        || name.ends_with("_mps")
        || name.ends_with("_mps2")
    {
        Allowed::NonNegative
    } else {
        Allowed::Finite
    }
}

/// Parse a configuration: unknown keys and out-of-range numbers are errors.
pub fn parse(text: &str) -> Result<Config, CheckError> {
    let mut unknown = Vec::new();
    let de = toml::Deserializer::new(text);
    let cfg: Config = serde_ignored::deserialize(de, |path| unknown.push(path.to_string()))
        .map_err(|e| CheckError::Syntax(e.to_string()))?;
    if let Some(k) = unknown.into_iter().next() {
        return Err(CheckError::UnknownKey(k));
    }
    check(&cfg)?;
    Ok(cfg)
}

/// Range-check every numeric setting of `cfg`.
pub fn check(cfg: &Config) -> Result<(), CheckError> {
    let value = Value::try_from(cfg).map_err(|e| CheckError::Syntax(e.to_string()))?;
    walk("", &value)
}

fn walk(prefix: &str, v: &Value) -> Result<(), CheckError> {
    match v {
        Value::Table(t) => {
            for (k, v) in t {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                walk(&key, v)?;
            }
            Ok(())
        }
        Value::Float(x) => number(prefix, *x, format!("{x}")),
        Value::Integer(i) => number(prefix, *i as f64, format!("{i}")),
        Value::Array(a) => a.iter().try_for_each(|v| walk(prefix, v)),
        _ => Ok(()),
    }
}

fn number(key: &str, x: f64, shown: String) -> Result<(), CheckError> {
    // Integer settings that are ids or enumerations (component ids, fix types, quality) have
    // their range in their type (u8).
    let allowed = allowed_for(key);
    if allowed.admits(x) {
        Ok(())
    } else {
        Err(CheckError::OutOfRange {
            key: key.to_string(),
            value: shown,
            allowed,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> String {
        match parse(text) {
            Ok(_) => panic!("accepted: {text}"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn defaults_pass() {
        assert_eq!(check(&Config::default()), Ok(()));
        assert!(parse(crate::config::DEFAULT_TOML).is_ok());
    }

    #[test]
    fn nonsense_is_refused_with_the_key_named() {
        for (text, key) in [
            (
                "[filter]\ngyro_noise_rps = inf\n",
                "filter.gyro_noise_rps = inf",
            ),
            (
                "[filter]\ngyro_noise_rps = nan\n",
                "filter.gyro_noise_rps = NaN",
            ),
            (
                "[filter]\naccel_noise_mps2 = -0.1\n",
                "filter.accel_noise_mps2 = -0.1",
            ),
            ("[filter]\nbaro_sd_m = 0.0\n", "filter.baro_sd_m = 0"),
            (
                "[filter]\ncov_max_angle_rad = -0.05\n",
                "filter.cov_max_angle_rad = -0.05",
            ),
            (
                "[filter]\ncov_max_growth = 0.0\n",
                "filter.cov_max_growth = 0",
            ),
            (
                "[filter]\ncov_max_interval_s = 0.0\n",
                "filter.cov_max_interval_s = 0",
            ),
            (
                "[filter]\ngps_gate_prob = 1.0\n",
                "filter.gps_gate_prob = 1",
            ),
            ("[output]\nestimate_hz = 0.0\n", "output.estimate_hz = 0"),
            ("[output]\nestimate_hz = -5.0\n", "output.estimate_hz = -5"),
            ("[output]\nestimate_hz = nan\n", "output.estimate_hz = NaN"),
            ("[daemon]\nheartbeat_hz = 0.0\n", "daemon.heartbeat_hz = 0"),
            (
                "[daemon]\nstatus_interval_s = -1.0\n",
                "daemon.status_interval_s = -1",
            ),
        ] {
            let e = err(text);
            assert!(e.contains(key), "{text:?} -> {e}");
            assert!(e.contains("must be"), "{e}");
        }
        assert!(err("[decode]\nbaro_delay_ardupilot_m = 60\n")
            .contains("decode.baro_delay_ardupilot_m"));
    }

    #[test]
    fn zero_means_off_where_documented() {
        assert!(parse("[daemon]\nimu_hz = 0.0\nstatus_interval_s = 0.0\n").is_ok());
        assert!(parse("[filter]\nmag_residual_deg = 0.0\n").is_ok());
    }
}
