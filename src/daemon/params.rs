//! The configuration as MAVLink parameters of our component (the parameter protocol,
//! <https://mavlink.io/en/services/parameter.html>): every number and boolean of the running
//! [`Config`] under a name of at most 16 characters, with PARAM_REQUEST_LIST /
//! PARAM_REQUEST_READ answered from it and PARAM_SET applied to the settings that can change
//! live (the daemon's own wall-clock settings; the estimator's are fixed for a session).
//!
//! Names: a prefix per table (`FLT_` `[filter]`, `DLY_` `[delays]`, `DRG_` `[drag]`, `DEC_`
//! `[decode]`, `OUT_` `[output]`, `DMN_` `[daemon]`) and the key upper-cased; a key too long for the 12 characters
//! left loses vowels (not a word's first letter), then letters from its longest word, until it
//! fits (`mavins config --params` prints the whole table, docs/daemon.md lists it). Strings,
//! lists and unset optional settings are not parameters. Booleans are INT32 0/1, integers INT32,
//! the rest REAL32; integer values travel in the float field as their value (ArduPilot's
//! C-cast convention, which pymavlink and MAVProxy assume), not bytewise.

use mavlink::dialects::ardupilotmega::{MavParamType, PARAM_VALUE_DATA};
use toml::Value;

use crate::config::Config;

/// Table prefixes, in the order the parameters are listed.
const TABLES: [(&str, &str); 6] = [
    ("filter", "FLT_"),
    ("delays", "DLY_"),
    ("drag", "DRG_"),
    ("decode", "DEC_"),
    ("output", "OUT_"),
    ("daemon", "DMN_"),
];

/// MAVLink's parameter id length (PARAM_VALUE.param_id, char[16], NUL-padded).
pub const NAME_LEN: usize = 16;

/// Settings a PARAM_SET may change while running (with `allow_param_set`): the session reads
/// each of them afresh every time it uses it.
pub const LIVE: [&str; 5] = [
    "daemon.heartbeat_hz",
    "daemon.status_interval_s",
    "daemon.reboot_restream_s",
    "daemon.route_gcs_max_hz",
    "daemon.send_to_autopilot",
];

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Real,
    Int,
    Bool,
}

/// One parameter: its MAVLink name, its config key and the value now.
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    pub name: String,
    /// `table.key` in the TOML config.
    pub key: String,
    pub kind: Kind,
    pub value: f64,
    /// Changeable live (`LIVE`).
    pub live: bool,
}

impl Param {
    pub fn mav_type(&self) -> MavParamType {
        match self.kind {
            Kind::Real => MavParamType::MAV_PARAM_TYPE_REAL32,
            Kind::Int | Kind::Bool => MavParamType::MAV_PARAM_TYPE_INT32,
        }
    }
}

/// Why a PARAM_SET was not applied.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SetError {
    #[error("parameter setting is off (mavins run --allow-param-set)")]
    Disabled,
    #[error("{0} cannot change while running")]
    NotLive(String),
    #[error("{name}: {why}")]
    Invalid { name: String, why: String },
}

/// The parameter table of a configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamTable {
    params: Vec<Param>,
}

/// `name` shortened to `room` characters: vowels after each word's first letter go first, then
/// letters from the end of the longest word (the first of equals), words kept apart by `_`.
pub fn shorten(key: &str, room: usize) -> String {
    let mut words: Vec<Vec<char>> = key
        .split('_')
        .filter(|w| !w.is_empty())
        .map(|w| w.to_ascii_uppercase().chars().collect())
        .collect();
    let len = |w: &[Vec<char>]| w.iter().map(Vec::len).sum::<usize>() + w.len().saturating_sub(1);
    if len(&words) > room {
        for w in &mut words {
            let first = w[0];
            let rest: Vec<char> = w[1..]
                .iter()
                .copied()
                .filter(|c| !"AEIOU".contains(*c))
                .collect();
            *w = std::iter::once(first).chain(rest).collect();
        }
    }
    while len(&words) > room {
        let longest = words.iter().map(Vec::len).max().unwrap_or(0);
        if longest <= 1 {
            words.pop();
            continue;
        }
        if let Some(w) = words.iter_mut().find(|w| w.len() == longest) {
            w.pop();
        }
    }
    words
        .iter()
        .map(|w| w.iter().collect::<String>())
        .collect::<Vec<_>>()
        .join("_")
}

impl ParamTable {
    /// Every number and boolean of `cfg`, table by table, keys in alphabetical order.
    pub fn new(cfg: &Config) -> Self {
        let mut params = Vec::new();
        let Ok(Value::Table(root)) = Value::try_from(cfg) else {
            return Self { params };
        };
        for (table, prefix) in TABLES {
            let Some(Value::Table(t)) = root.get(table) else {
                continue;
            };
            for (k, v) in t {
                let (kind, value) = match v {
                    Value::Float(x) => (Kind::Real, *x),
                    Value::Integer(i) => (Kind::Int, *i as f64),
                    Value::Boolean(b) => (Kind::Bool, f64::from(u8::from(*b))),
                    _ => continue,
                };
                let key = format!("{table}.{k}");
                let mut name = format!("{prefix}{}", shorten(k, NAME_LEN - prefix.len()));
                // A clash left by the shortening gets a digit in place of its last letter.
                let mut n = 1;
                while params.iter().any(|p: &Param| p.name == name) {
                    name.truncate(NAME_LEN - 1);
                    name.push(char::from(b'0' + n % 10));
                    n += 1;
                }
                params.push(Param {
                    name,
                    live: LIVE.contains(&key.as_str()),
                    key,
                    kind,
                    value,
                });
            }
        }
        Self { params }
    }

    pub fn len(&self) -> usize {
        self.params.len()
    }

    pub fn is_empty(&self) -> bool {
        self.params.is_empty()
    }

    pub fn get(&self, index: usize) -> Option<&Param> {
        self.params.get(index)
    }

    pub fn iter(&self) -> impl Iterator<Item = &Param> {
        self.params.iter()
    }

    /// Index of a parameter by its MAVLink name (NUL padding ignored).
    pub fn find(&self, name: &str) -> Option<usize> {
        let name = name.trim_end_matches('\0');
        self.params.iter().position(|p| p.name == name)
    }

    /// PARAM_VALUE of parameter `index` (with the table's count).
    pub fn message(&self, index: usize) -> Option<PARAM_VALUE_DATA> {
        let p = self.params.get(index)?;
        Some(PARAM_VALUE_DATA {
            param_value: p.value as f32,
            param_count: self.params.len().min(usize::from(u16::MAX)) as u16,
            param_index: index.min(usize::from(u16::MAX)) as u16,
            param_id: p.name.as_str().into(),
            param_type: p.mav_type(),
        })
    }

    /// Apply `value` to parameter `index` in `cfg` (live settings only, range-checked as a
    /// config file would be); the table then holds the new value.
    pub fn set(&mut self, cfg: &mut Config, index: usize, value: f32) -> Result<(), SetError> {
        let Some(p) = self.params.get(index) else {
            return Err(SetError::Invalid {
                name: format!("#{index}"),
                why: "no such parameter".into(),
            });
        };
        if !p.live {
            return Err(SetError::NotLive(p.name.clone()));
        }
        let invalid = |why: String| SetError::Invalid {
            name: p.name.clone(),
            why,
        };
        let v = f64::from(value);
        let new = match p.kind {
            Kind::Real if v.is_finite() => Value::Float(v),
            Kind::Int if v.is_finite() && v.fract() == 0.0 => Value::Integer(v as i64),
            Kind::Bool if v == 0.0 || v == 1.0 => Value::Boolean(v == 1.0),
            _ => return Err(invalid(format!("{value} is not a valid {:?}", p.kind))),
        };
        let mut root = Value::try_from(&*cfg).map_err(|e| invalid(e.to_string()))?;
        let (table, key) = p.key.split_once('.').unwrap_or(("", ""));
        if let Some(Value::Table(t)) = root.get_mut(table) {
            t.insert(key.to_string(), new);
        }
        let text = toml::to_string(&root).map_err(|e| invalid(e.to_string()))?;
        let parsed = crate::config::check::parse(&text).map_err(|e| invalid(e.to_string()))?;
        *cfg = parsed;
        *self = Self::new(cfg);
        Ok(())
    }

    /// The mapping as a Markdown table (`mavins config --params`, docs/daemon.md).
    pub fn markdown(&self) -> String {
        let mut s = String::from("| parameter | setting | type | live |\n|---|---|---|---|\n");
        for p in &self.params {
            s.push_str(&format!(
                "| `{}` | `{}` | {} | {} |\n",
                p.name,
                p.key,
                match p.kind {
                    Kind::Real => "REAL32",
                    Kind::Int => "INT32",
                    Kind::Bool => "INT32 (0/1)",
                },
                if p.live { "yes" } else { "no" }
            ));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_short_and_cover_every_number() {
        let cfg = Config::default();
        let t = ParamTable::new(&cfg);
        let mut names: Vec<&str> = t.iter().map(|p| p.name.as_str()).collect();
        assert!(names.iter().all(|n| n.len() <= NAME_LEN && n.is_ascii()));
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), t.len(), "duplicate names");
        // Count the numbers and booleans of the shipped default file independently.
        let file: Value = toml::from_str(crate::config::DEFAULT_TOML).expect("default parses");
        let expected: usize = file
            .as_table()
            .expect("tables")
            .values()
            .filter_map(Value::as_table)
            .flat_map(|t| t.values())
            .filter(|v| v.is_float() || v.is_integer() || v.is_bool())
            .count();
        assert_eq!(t.len(), expected);
        for w in LIVE {
            assert!(t.iter().any(|p| p.key == w && p.live), "{w} missing");
        }
    }

    #[test]
    fn shorten_keeps_short_keys_and_fits_long_ones() {
        assert_eq!(shorten("imu_hz", 12), "IMU_HZ");
        assert_eq!(shorten("heartbeat_hz", 12), "HEARTBEAT_HZ");
        // Vowels out (GYR_BS_INSTBLTY_RPS, 19), then the longest word down to fit.
        assert_eq!(shorten("gyro_bias_instability_rps", 12), "GY_BS_IN_RPS");
        assert_eq!(shorten("heartbeat_hz", 11), "HRTBT_HZ");
    }

    #[test]
    fn set_applies_live_settings_only_and_checks_range() {
        let mut cfg = Config::default();
        let mut t = ParamTable::new(&cfg);
        let hb = t
            .iter()
            .position(|p| p.key == "daemon.heartbeat_hz")
            .expect("hb");
        t.set(&mut cfg, hb, 2.0).expect("live");
        assert_eq!(cfg.daemon.heartbeat_hz, 2.0);
        assert_eq!(t.message(hb).map(|m| m.param_value), Some(2.0));
        let gyro = t
            .iter()
            .position(|p| p.key == "filter.gyro_noise_rps")
            .expect("gyro");
        assert!(matches!(
            t.set(&mut cfg, gyro, 1.0),
            Err(SetError::NotLive(_))
        ));
        assert_eq!(
            cfg.filter.gyro_noise_rps,
            Config::default().filter.gyro_noise_rps
        );
        assert!(t.set(&mut cfg, hb, f32::NAN).is_err());
        assert!(t.set(&mut cfg, hb, -1.0).is_err(), "negative rate accepted");
        assert_eq!(cfg.daemon.heartbeat_hz, 2.0);
    }
}
