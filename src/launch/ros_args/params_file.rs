// No crate reads ROS 2 params files (node keys with wildcards, `ros__parameters`).
//! ROS 2 params files (`--params-file`, launch `param: [{from: …}]`).

use std::path::Path;

use serde_norway::Value;

use super::names::{join_name, validate_param_name};
use super::value::{ParamValue, param_from_yaml, yaml_kind, yaml_text};
use crate::error::launch::{Input, LaunchError};
use crate::{Error, Result};

/// Whether a params file node key matches the node's fully qualified name: the exact FQN, the
/// bare node name, or a pattern where `*` is one name token and `**` any number of them.
fn node_key_matches(key: &str, fqn: &str) -> bool {
    fn glob(p: &[&str], t: &[&str]) -> bool {
        match p.split_first() {
            None => t.is_empty(),
            Some((&"**", rest)) => (0..=t.len()).any(|k| glob(rest, &t[k..])),
            Some((&"*", rest)) => !t.is_empty() && glob(rest, &t[1..]),
            Some((tok, rest)) => t.first() == Some(tok) && glob(rest, &t[1..]),
        }
    }
    let bare = fqn.rsplit('/').next().unwrap_or("");
    if !key.starts_with('/') && !key.contains('/') {
        return (!bare.is_empty() && key == bare) || key == "**";
    }
    let key_tokens: Vec<&str> = key.trim_start_matches('/').split('/').collect();
    let fqn_tokens: Vec<&str> = fqn.trim_start_matches('/').split('/').collect();
    glob(&key_tokens, &fqn_tokens)
}

/// Reads a ROS 2 params file and returns, in file order, the parameters of the entries that
/// apply to the node `node_fqn` (e.g. `/spinwave/device`).
///
/// The file is `{NODE: {ros__parameters: {...}}}` where NODE is the node's FQN, its bare name,
/// `/**`, `/**/name` or another `*`/`**` pattern; nested keys (`/spinwave: {device: {...}}`)
/// compose a name. Nested parameter maps flatten to dotted names (`solver.dt`).
pub fn read_params_file(path: &Path, node_fqn: &str) -> Result<Vec<(String, ParamValue)>> {
    let text =
        crate::input_file::read_text(path, "params file", crate::input_file::MAX_TEXT_FILE_BYTES)?;
    let root: Value = serde_norway::from_str(&text)
        .map_err(|e| LaunchError::yaml(Input::ParamsFile(path.to_path_buf()), &e))?;
    let mut out = Vec::new();
    match &root {
        Value::Null => {}
        Value::Mapping(m) => {
            for (k, v) in m {
                node_entry(path, key_str(path, k)?, v, node_fqn, &mut out)?;
            }
        }
        other => {
            return Err(bad(
                path,
                format!(
                    "the root must be a map {{NODE: {{ros__parameters: {{...}}}}}}, got {}",
                    yaml_kind(other)
                ),
            ));
        }
    }
    Ok(out)
}

/// A [`LaunchError::Schema`] for the params file `path`.
fn bad(path: &Path, detail: impl std::fmt::Display) -> Error {
    let file = Input::ParamsFile(path.into());
    let (loc, detail) = (String::new(), detail.to_string());
    LaunchError::Schema { file, loc, detail }.into()
}

fn key_str<'v>(path: &Path, k: &'v Value) -> Result<&'v str> {
    k.as_str()
        .ok_or_else(|| bad(path, format!("keys must be strings, got {}", yaml_text(k))))
}

fn node_entry(
    path: &Path,
    node: &str,
    v: &Value,
    fqn: &str,
    out: &mut Vec<(String, ParamValue)>,
) -> Result<()> {
    let Value::Mapping(m) = v else {
        return Err(bad(
            path,
            format!(
                "node entry '{node}' = {}: expected a map holding ros__parameters",
                yaml_text(v)
            ),
        ));
    };
    if let Some(params) = m.get("ros__parameters") {
        if let Some(other) = m.keys().find(|k| k.as_str() != Some("ros__parameters")) {
            return Err(bad(
                path,
                format!(
                    "node entry '{node}' has key '{}' next to ros__parameters (allowed: \
                     ros__parameters only)",
                    yaml_text(other)
                ),
            ));
        }
        if !node_key_matches(node, fqn) {
            return Ok(());
        }
        return match params {
            Value::Null => Ok(()),
            Value::Mapping(pm) => flatten(path, node, "", pm, out),
            other => Err(bad(
                path,
                format!(
                    "'{node}.ros__parameters' = {}: expected a map of parameters",
                    yaml_text(other)
                ),
            )),
        };
    }
    for (k, sub) in m {
        node_entry(path, &join_name(node, key_str(path, k)?), sub, fqn, out)?;
    }
    Ok(())
}

fn flatten(
    path: &Path,
    node: &str,
    prefix: &str,
    m: &serde_norway::Mapping,
    out: &mut Vec<(String, ParamValue)>,
) -> Result<()> {
    for (k, v) in m {
        let name = format!("{prefix}{}", key_str(path, k)?);
        validate_param_name(&name).map_err(|d| bad(path, format!("node '{node}': {d}")))?;
        match v {
            Value::Mapping(sub) => flatten(path, node, &format!("{name}."), sub, out)?,
            other => {
                let value = param_from_yaml(other).map_err(|d| {
                    bad(
                        path,
                        format!(
                            "node '{node}' parameter '{name}' = {}: {d}",
                            yaml_text(other)
                        ),
                    )
                })?;
                out.push((name, value));
            }
        }
    }
    Ok(())
}
