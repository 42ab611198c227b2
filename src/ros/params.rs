//! Node parameters: every [`RunConfig`] key is a ROS 2 parameter of the nodes that build
//! a device or masks (`-p theta:=1e-10`), `config:=FILE.toml` loads a file first, and each
//! node adds a few keys of its own. Unknown names are errors that list what is allowed.

use crate::config::keys::did_you_mean;
use crate::config::{KEYS, KeyValue, RunConfig, TaskKind, ValidConfig};
use crate::launch::ros_args::ParamValue;
use crate::{Error, Result};
use std::collections::BTreeMap;

/// Parameters split into the run config and the node's own keys.
#[derive(Debug, Clone)]
pub struct NodeParams {
    /// The run config with the given parameters applied, validated.
    pub config: ValidConfig,
    /// The node's own keys with their effective values.
    pub own: BTreeMap<String, ParamValue>,
    /// Every parameter with its effective value, for declaring on the node.
    pub declared: Vec<(String, ParamValue)>,
}

impl NodeParams {
    /// Splits `given` into `own_defaults` keys (their defaults replaced by given values)
    /// and run-config keys (over `config:=FILE` if given, else the defaults).
    ///
    /// # Errors
    /// An unknown key, a value of the wrong type or out of range (names key and value).
    pub fn parse(
        given: &[(String, ParamValue)],
        own_defaults: &[(&str, ParamValue)],
    ) -> Result<Self> {
        let mut own: BTreeMap<String, ParamValue> = own_defaults
            .iter()
            .map(|(k, v)| (k.to_string(), v.clone()))
            .collect();
        let mut config = match given.iter().rev().find(|(k, _)| k == "config") {
            Some((_, v)) => {
                let path = v
                    .as_str()
                    .ok_or_else(|| Error::invalid("config", v, "a path to a TOML run config"))?;
                RunConfig::parse_toml_file(std::path::Path::new(path))?.0
            }
            None => RunConfig::default(),
        };
        for (k, v) in given {
            if k == "config" || k == "use_sim_time" {
                continue;
            }
            if let Some(slot) = own.get_mut(k) {
                *slot = coerce(k, v, slot)?;
                check_own_range(k, slot)?;
                continue;
            }
            if !KEYS.contains(&k.as_str()) {
                let mut names: Vec<&str> = own.keys().map(String::as_str).collect();
                names.extend(KEYS);
                let hint = did_you_mean(k, &names);
                return Err(Error::invalid(
                    "parameter",
                    k,
                    &format!("one of: config, {}{hint}", names.join(", ")),
                ));
            }
            match v {
                // Refusals then write the value as messages write numbers (`theta = 2e-10`).
                ParamValue::Double(d) => config.set_number(k, *d)?,
                _ => config.set_key(k, &param_text(k, v)?)?,
            }
        }
        let defaults = RunConfig::default();
        let set = |key: &str| given.iter().any(|(k, _)| k == key);
        config.apply_kernel_film_default(
            set("mesh") || config.mesh != defaults.mesh,
            set("cell") || config.cell != defaults.cell,
        );
        // A node with a `task` key checks that task's keys too (the source's lorenz series
        // is sized by lorenz_trajectories); other tasks (uniform) read none.
        let config = match own
            .get("task")
            .and_then(|t| t.as_str())
            .map(TaskKind::parse)
        {
            Some(Ok(task)) => config.validated_for(task)?,
            _ => config.validated()?,
        };
        let backend_keys: Vec<&str> = given
            .iter()
            .map(|(k, _)| k.as_str())
            .filter(|k| !own.contains_key(*k))
            .collect();
        let unused = config.unused_keys(backend_keys, None);
        if let Some(note) = config.unused_note(&unused, None) {
            eprintln!("{note}");
        }
        let mut declared: Vec<(String, ParamValue)> =
            own.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
        declared.extend(
            config
                .entries()
                .into_iter()
                .map(|(k, v)| (k.to_string(), param_value(v))),
        );
        Ok(NodeParams {
            config,
            own,
            declared,
        })
    }

    /// A node key as f64.
    pub fn f64(&self, key: &str) -> f64 {
        self.own
            .get(key)
            .and_then(ParamValue::as_f64)
            .unwrap_or(f64::NAN)
    }

    /// A node key as u64 (its range was checked by [`NodeParams::parse`]).
    pub fn u64(&self, key: &str) -> u64 {
        self.own
            .get(key)
            .and_then(ParamValue::as_i64)
            .unwrap_or(0)
            .max(0) as u64
    }

    /// A node key as bool.
    pub fn bool(&self, key: &str) -> bool {
        self.own
            .get(key)
            .and_then(ParamValue::as_bool)
            .unwrap_or(false)
    }

    /// A node key as a string.
    pub fn str(&self, key: &str) -> String {
        self.own
            .get(key)
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default()
    }
}

/// Ranges of the nodes' own integer keys, all counts; keys not listed take 0 ..= 2^40.
const OWN_INT_RANGES: &[(&str, i64, i64)] = &[("window", 0, 1 << 20), ("chunk_size", 1, 1 << 30)];
const OWN_INT_DEFAULT_RANGE: (i64, i64) = (0, 1 << 40);

/// Refuses an own integer key outside its range, naming the value as given (a negative
/// count is reported as itself, never clamped to 0).
fn check_own_range(key: &str, v: &ParamValue) -> Result<()> {
    let ParamValue::Int(i) = v else {
        return Ok(());
    };
    let (lo, hi) = OWN_INT_RANGES
        .iter()
        .find(|(k, _, _)| *k == key)
        .map_or(OWN_INT_DEFAULT_RANGE, |&(_, lo, hi)| (lo, hi));
    if !(lo..=hi).contains(i) {
        return Err(Error::invalid(
            key,
            i,
            &format!("an integer with {lo} <= {key} <= {hi}"),
        ));
    }
    Ok(())
}

/// `v` converted to the type of `default` (ints are accepted for doubles).
fn coerce(key: &str, v: &ParamValue, default: &ParamValue) -> Result<ParamValue> {
    let bad = |what: &str| Error::invalid(key, v, what);
    Ok(match default {
        ParamValue::Double(_) => ParamValue::Double(v.as_f64().ok_or_else(|| bad("a number"))?),
        ParamValue::Int(_) => ParamValue::Int(v.as_i64().ok_or_else(|| bad("an integer"))?),
        ParamValue::Bool(_) => ParamValue::Bool(v.as_bool().ok_or_else(|| bad("true or false"))?),
        ParamValue::Str(_) => match v {
            ParamValue::Str(s) => ParamValue::Str(s.clone()),
            other => ParamValue::Str(other.to_string()),
        },
        _ => v.clone(),
    })
}

/// The text [`RunConfig::set_key`] reads for a parameter value (numbers in their shortest
/// exact form).
fn param_text(key: &str, v: &ParamValue) -> Result<String> {
    Ok(match v {
        ParamValue::Bool(b) => b.to_string(),
        ParamValue::Int(i) => i.to_string(),
        ParamValue::Double(d) => d.to_string(),
        ParamValue::Str(s) => s.clone(),
        _ => return Err(Error::invalid(key, v, "a single value, not an array")),
    })
}

fn param_value(v: KeyValue) -> ParamValue {
    match v {
        KeyValue::Number(x) => ParamValue::Double(x),
        KeyValue::Count(n) => ParamValue::Int(i64::try_from(n).unwrap_or(i64::MAX)),
        KeyValue::Bool(b) => ParamValue::Bool(b),
        KeyValue::Text(s) => ParamValue::Str(s),
    }
}
