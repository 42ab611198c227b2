//! Setting run-config keys by name: [`RunConfig::set_key`] is the one parser behind the
//! command-line flags, ROS 2 parameters, TOML config files, recorded configs and sweeps,
//! so that a bad value reads the same wherever it was given.

use super::names::{Backend, IntegratorKind, ResponseKernel};
use super::{RunConfig, ValidConfig};
use crate::reservoir::features::FeatureKind;
use crate::{Error, Result};
use std::collections::BTreeSet;
use std::path::Path;

/// A key's value as a typed scalar (for ROS 2 parameter declarations and listings).
#[derive(Debug, Clone, PartialEq)]
pub enum KeyValue {
    /// A real number.
    Number(f64),
    /// A count.
    Count(u64),
    /// A flag.
    Bool(bool),
    /// A name or a path.
    Text(String),
}

/// The type of a config field: parsed from text, shown as a [`KeyValue`].
pub(crate) trait KeyType: Sized {
    /// Parses `text` given for `key`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the key, the value and what the type allows.
    fn parse_key(key: &str, text: &str) -> Result<Self>;
    /// The value (`None` for an unset optional key).
    fn value(&self) -> Option<KeyValue>;
}

/// Scalars read with their `FromStr` (blanks around the text ignored).
macro_rules! scalar_key_type {
    ($($t:ty => $allowed:literal, $value:expr;)*) => {$(
        impl KeyType for $t {
            fn parse_key(key: &str, text: &str) -> Result<Self> {
                text.trim()
                    .parse()
                    .map_err(|_| Error::invalid(key, text, $allowed))
            }
            fn value(&self) -> Option<KeyValue> {
                Some(($value)(*self))
            }
        }
    )*};
}
scalar_key_type! {
    f64 => "a number", KeyValue::Number;
    u64 => "a whole number >= 0", KeyValue::Count;
    usize => "a whole number >= 0", |n: usize| KeyValue::Count(n as u64);
    bool => "true or false", KeyValue::Bool;
}

/// An optional number; empty text unsets it.
impl KeyType for Option<f64> {
    fn parse_key(key: &str, text: &str) -> Result<Self> {
        match text.trim() {
            "" => Ok(None),
            t => f64::parse_key(key, t).map(Some),
        }
    }
    fn value(&self) -> Option<KeyValue> {
        self.map(KeyValue::Number)
    }
}

/// An optional path; empty text unsets it.
impl KeyType for Option<String> {
    fn parse_key(_: &str, text: &str) -> Result<Self> {
        Ok((!text.is_empty()).then(|| text.to_string()))
    }
    fn value(&self) -> Option<KeyValue> {
        self.clone().map(KeyValue::Text)
    }
}

macro_rules! name_key_type {
    ($($t:ty),*) => {$(
        impl KeyType for $t {
            fn parse_key(key: &str, text: &str) -> Result<Self> {
                <$t>::parse_as(key, text.trim())
            }
            fn value(&self) -> Option<KeyValue> {
                Some(KeyValue::Text(self.name().to_string()))
            }
        }
    )*};
}
name_key_type!(Backend, ResponseKernel, IntegratorKind, FeatureKind);

/// The key table: every field of [`RunConfig`], in declaration order.
macro_rules! run_config_keys {
    ($($key:ident),* $(,)?) => {
        /// Every key of a run config, in declaration order.
        pub const KEYS: &[&str] = &[$(stringify!($key)),*];

        impl RunConfig {
            /// Sets `key` from its text form (a flag, a parameter, a file value, a sweep
            /// point). Values are checked against their type here and against their range
            /// by [`RunConfig::validate`].
            ///
            /// # Errors
            /// An unknown key (with the nearest known one), or a value its type refuses;
            /// both name the key and the value.
            pub fn set_key(&mut self, key: &str, text: &str) -> Result<()> {
                match key {
                    $(stringify!($key) => self.$key = KeyType::parse_key(key, text)?,)*
                    _ => return Err(unknown_key(key)),
                }
                Ok(())
            }

            /// Every set key with its value (unset optional keys are left out).
            pub fn entries(&self) -> Vec<(&'static str, KeyValue)> {
                let mut all = Vec::with_capacity(KEYS.len());
                $(if let Some(v) = self.$key.value() { all.push((stringify!($key), v)); })*
                all
            }
        }
    };
}

run_config_keys!(
    backend,
    kernels,
    kernel,
    isolated,
    np,
    nv,
    theta,
    alpha,
    r0,
    contact_radius,
    speed,
    width,
    readout,
    seed,
    ms,
    aex,
    mu0_h0,
    gamma,
    thickness,
    kernel_cutoff,
    burn_in,
    train,
    test,
    rcond,
    mc_max_delay,
    ipc_delays,
    ipc_p,
    lorenz_trajectories,
    lorenz_ridge,
    lorenz_threshold,
    mesh,
    cell,
    absorbing_width,
    absorbing_alpha,
    llg_integrator,
    llg_dt,
    llg_max_err,
    llg_relax,
    llg_max_memory,
);

/// The error for a key no run config has, with the nearest key when one is close.
pub fn unknown_key(key: &str) -> Error {
    Error::invalid(
        "key",
        key,
        &format!(
            "a run config key{}: {}",
            did_you_mean(key, KEYS),
            KEYS.join(", ")
        ),
    )
}

/// ` (did you mean C?)` for the candidate C within a third of `word`'s length in edits (at
/// least 1, at most 3), or nothing when none is that close.
pub fn did_you_mean(word: &str, candidates: &[&str]) -> String {
    let limit = (word.chars().count() / 3).clamp(1, 3);
    candidates
        .iter()
        .map(|c| (edit_distance(word, c), *c))
        .filter(|&(d, _)| d <= limit)
        .min_by_key(|&(d, _)| d)
        .map_or_else(String::new, |(_, c)| format!(" (did you mean {c}?)"))
}

/// Levenshtein distance over chars.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diagonal = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let next = (diagonal + usize::from(ca != cb))
                .min(row[j] + 1)
                .min(row[j + 1] + 1);
            diagonal = row[j + 1];
            row[j + 1] = next;
        }
    }
    row[b.len()]
}

impl RunConfig {
    /// Sets `key` to the number `value` (a sweep point, a TOML float): as
    /// [`RunConfig::set_key`] with the number's plain decimal text, so that a whole number
    /// sets a count too; a refusal writes the value as messages write numbers
    /// ([`Si`](crate::error::Si): `np = 1e-10`).
    ///
    /// # Errors
    /// As [`RunConfig::set_key`].
    pub fn set_number(&mut self, key: &str, value: f64) -> Result<()> {
        let text = value.to_string();
        self.set_key(key, &text).map_err(|e| match e {
            Error::InvalidParameter {
                field,
                value: v,
                allowed,
            } if v == text => Error::InvalidParameter {
                field,
                value: crate::error::Si(value).to_string(),
                allowed,
            },
            other => other,
        })
    }

    /// Reads a TOML file and validates it.
    ///
    /// # Errors
    /// [`Error::Io`], [`Error::Config`] (the place of a syntax error, or the key and value
    /// [`RunConfig::set_key`] refused) or the first invalid field.
    pub fn from_toml_file(path: &Path) -> Result<ValidConfig> {
        Self::parse_toml_file(path)?.0.validated()
    }

    /// Reads a TOML file without validating it; returns the config and the keys the file
    /// sets (so that callers can tell explicit values from defaults).
    ///
    /// # Errors
    /// As [`RunConfig::from_toml_file`], less validation.
    pub fn parse_toml_file(path: &Path) -> Result<(Self, BTreeSet<String>)> {
        let text =
            crate::input_file::read_text(path, "config", crate::input_file::MAX_TEXT_FILE_BYTES)?;
        let in_file = |detail: String| Error::Config {
            path: path.to_path_buf(),
            detail,
        };
        // The parser's own message quotes the offending line: give its place instead.
        let table: toml::Table = toml::from_str(&text).map_err(|e| {
            let place = e.span().map_or_else(String::new, |s| {
                let (line, column) = crate::input_file::line_column(text.as_bytes(), s.start);
                format!("line {line}, column {column}: ")
            });
            in_file(format!("{place}{}", e.message().trim_end()))
        })?;
        let mut cfg = RunConfig::default();
        for (key, value) in &table {
            let text = match value {
                toml::Value::Float(x) => {
                    cfg.set_number(key, *x)
                        .map_err(|e| in_file(e.to_string()))?;
                    continue;
                }
                toml::Value::String(s) => s.clone(),
                toml::Value::Integer(i) => i.to_string(),
                toml::Value::Boolean(b) => b.to_string(),
                other => {
                    return Err(in_file(format!(
                        "{key}: a {} where a number, a string or a boolean was expected",
                        other.type_str()
                    )));
                }
            };
            cfg.set_key(key, &text)
                .map_err(|e| in_file(e.to_string()))?;
        }
        Ok((cfg, table.keys().cloned().collect()))
    }

    /// A config from the text of a JSON object of keys (a recording's metadata), not
    /// validated; `null` leaves an optional key unset.
    ///
    /// # Errors
    /// Not a JSON object, a value that is not a scalar, or a key or value
    /// [`RunConfig::set_key`] refuses.
    pub fn from_json(text: &str) -> Result<Self> {
        use serde_json::Value as J;
        let J::Object(object) = serde_json::from_str(text)? else {
            return Err(Error::invalid(
                "config",
                text,
                "a JSON object of run config keys",
            ));
        };
        let mut cfg = RunConfig::default();
        for (key, v) in &object {
            let text = match v {
                J::Null => String::new(),
                J::String(s) => s.clone(),
                J::Number(n) => n.to_string(),
                J::Bool(b) => b.to_string(),
                other => {
                    return Err(Error::invalid(
                        key,
                        other,
                        "a number, a string or a boolean",
                    ));
                }
            };
            cfg.set_key(key, &text)?;
        }
        Ok(cfg)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_key_reads_back_what_it_was_set_to() {
        let d = RunConfig::default();
        let mut c = RunConfig {
            speed: Some(1234.5),
            kernels: Some("k.npz".into()),
            ..RunConfig::default()
        };
        assert_eq!(c.entries().len(), KEYS.len());
        let mut other = RunConfig::default();
        for (key, v) in c.entries() {
            let text = match v {
                KeyValue::Number(x) => x.to_string(),
                KeyValue::Count(n) => n.to_string(),
                KeyValue::Bool(b) => b.to_string(),
                KeyValue::Text(s) => s,
            };
            other.set_key(key, &text).unwrap();
        }
        assert_eq!(other, c);
        // Tiny and huge numbers survive their text form exactly.
        c.set_key("theta", &1.2345678901234567e-10.to_string())
            .unwrap();
        assert_eq!(c.theta, 1.2345678901234567e-10);
        c.set_key("speed", "").unwrap();
        assert_eq!(c.speed, None);
        assert_ne!(c, d);
    }

    #[test]
    fn bad_values_and_unknown_keys_name_themselves() {
        let mut c = RunConfig::default();
        for (key, text, needles) in [
            ("np", "-3", &["np = -3", "whole number"][..]),
            ("backend", "spice", &["one of response, llg, kernel"]),
            ("theta", "fast", &["theta = fast", "a number"]),
            ("thetta", "1", &["thetta", "did you mean theta?"]),
        ] {
            let e = c.set_key(key, text).unwrap_err().to_string();
            assert!(needles.iter().all(|n| e.contains(n)), "{e}");
        }
        let e = c.set_key("zzzzzzzz", "1").unwrap_err().to_string();
        assert!(!e.contains("did you mean"), "{e}");
        assert_eq!(c, RunConfig::default());
        // Numbers (sweep points, TOML floats) set counts when whole, and a refusal shows
        // the number as messages write numbers.
        c.set_number("mesh", 64.0).unwrap();
        c.set_number("train", 1e6).unwrap();
        c.set_number("theta", 1e-10).unwrap();
        assert_eq!((c.mesh, c.train, c.theta), (64, 1_000_000, 1e-10));
        let e = c.set_number("np", 1e-10).unwrap_err().to_string();
        assert!(
            e.starts_with("invalid np = 1e-10: expected a whole number"),
            "{e}"
        );
        assert!(
            c.set_number("thetta", 1e-10)
                .unwrap_err()
                .to_string()
                .contains("thetta")
        );
    }

    #[test]
    fn json_objects_are_read_key_by_key() {
        let text = serde_json::to_string(&RunConfig::default()).unwrap();
        assert_eq!(RunConfig::from_json(&text).unwrap(), RunConfig::default());
        let e = RunConfig::from_json(r#"{"np": [1]}"#).unwrap_err();
        assert!(e.to_string().contains("np"), "{e}");
    }
}
