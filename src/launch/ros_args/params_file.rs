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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::launch::ros_args::testing::{err_text, temp_file};

    #[test]
    fn params_file_entries_match_by_fqn_name_and_wildcards() {
        let path = temp_file(
            "match",
            r#"
/**:
  ros__parameters:
    use_sim_time: false
    gain: 1
/spinwave/device:
  ros__parameters:
    n_contacts: 4
    solver:
      dt: 1.0e-12
      method: rk45
      tol: [1.0e-6, 1]
    names: [a, b]
    flags: [true, false]
    ids: [1, 2, 3]
/**/device:
  ros__parameters:
    gain: 2
device:
  ros__parameters:
    bare: yes
/other/node:
  ros__parameters:
    gain: 99
/spinwave:
  device:
    ros__parameters:
      nested_ns: 1
/spinwave/*:
  ros__parameters:
    star: 1
/*:
  ros__parameters:
    root_star: 1
"#,
        );
        let got = read_params_file(&path, "/spinwave/device").unwrap();
        let names: Vec<&str> = got.iter().map(|(n, _)| n.as_str()).collect();
        let want = "use_sim_time gain n_contacts solver.dt solver.method solver.tol names flags \
                    ids gain bare nested_ns star";
        assert_eq!(names, want.split_whitespace().collect::<Vec<_>>());
        let find = |n: &str| {
            got.iter()
                .rev()
                .find(|(k, _)| k == n)
                .map(|(_, v)| v.clone())
        };
        assert_eq!(find("gain"), Some(ParamValue::Int(2)));
        assert_eq!(find("solver.dt"), Some(ParamValue::Double(1e-12)));
        assert_eq!(find("solver.method"), Some(ParamValue::Str("rk45".into())));
        assert_eq!(
            find("solver.tol"),
            Some(ParamValue::DoubleArray(vec![1e-6, 1.0]))
        );
        assert_eq!(
            find("names"),
            Some(ParamValue::StrArray(vec!["a".into(), "b".into()]))
        );
        assert_eq!(
            find("flags"),
            Some(ParamValue::BoolArray(vec![true, false]))
        );
        assert_eq!(find("ids"), Some(ParamValue::IntArray(vec![1, 2, 3])));
        // serde_norway reads YAML 1.2, where an unquoted `yes` in a file is a string.
        assert_eq!(find("bare"), Some(ParamValue::Str("yes".into())));

        let root = read_params_file(&path, "/device").unwrap();
        let names: Vec<&str> = root.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["use_sim_time", "gain", "gain", "bare", "root_star"]);
        let other = read_params_file(&path, "/other/node").unwrap();
        assert_eq!(
            other.last(),
            Some(&("gain".to_string(), ParamValue::Int(99)))
        );
        std::fs::remove_file(path).unwrap();
    }

    #[test]
    fn params_file_errors_name_the_file_key_and_value() {
        let cases: &[(&str, &[&str])] = &[
            ("- a\n- b\n", &["root must be a map"]),
            (
                "/n:\n  ros__parameters:\n    x: [1, a]\n",
                &["'x'", "[1, a]", "one type"],
            ),
            ("/n:\n  ros__parameters:\n    x:\n", &["'x'", "null"]),
            (
                "/n:\n  ros__parameters:\n    x: [[1]]\n",
                &["'x'", "nested"],
            ),
            ("/n: 5\n", &["'/n'", "5", "ros__parameters"]),
            (
                "/n:\n  ros__parameters: {x: 1}\n  extra: 2\n",
                &["extra", "ros__parameters"],
            ),
            ("/n:\n  ros__parameters: 7\n", &["ros__parameters", "7"]),
            ("/n: {ros__parameters: {a: 1}\n", &["not valid YAML"]),
        ];
        for (text, needles) in cases {
            let path = temp_file("err", text);
            let e = err_text(read_params_file(&path, "/n"));
            assert!(e.contains(&path.display().to_string()), "{e}");
            for n in *needles {
                assert!(e.contains(n), "{text:?}: '{e}' lacks '{n}'");
            }
            std::fs::remove_file(path).unwrap();
        }
        let missing = std::env::temp_dir().join("swrc-args-test-does-not-exist.yaml");
        let e = err_text(read_params_file(&missing, "/n"));
        assert!(e.contains("swrc-args-test-does-not-exist.yaml"), "{e}");
        // An empty file is an empty set of parameters.
        let path = temp_file("empty", "");
        assert!(read_params_file(&path, "/n").unwrap().is_empty());
        std::fs::remove_file(path).unwrap();
    }
}
