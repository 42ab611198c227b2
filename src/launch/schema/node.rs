// launch_ros's node entity and parameter typing exist only in Python; no Rust crate has them.
//! The `node` entity and the values entities carry: parameters (typed as launch_ros types
//! them), topic and environment names, and shell words.

use serde_norway::{Mapping, Value};

use super::{
    FROM_TO_KEYS, Loader, NAME_VALUE_KEYS, NodeLaunch, PARAM_KEYS, PARAM_TYPES, Scope,
    compose_namespace, list_of_maps, scalar_text,
};
use crate::launch::ros_args::{
    NESTED, ParamValue, homogeneous, join_name, param_from_yaml, parse_value_text,
    read_params_file, validate_node_name, validate_param_name, validate_topic_name, yaml_text,
};
use crate::{Error, Result};

impl Loader<'_> {
    pub(super) fn node(&mut self, s: &Scope, loc: &str, body: &Mapping) -> Result<NodeLaunch> {
        let exec = self.req_str(s, loc, body, "exec")?;
        if exec.trim().is_empty() {
            return Err(s.err(loc, "key 'exec' = '': expected an executable name or path"));
        }
        let pkg = self.opt_str(s, loc, body, "pkg")?;
        let name = self.opt_str(s, loc, body, "name")?;
        if let Some(n) = &name {
            validate_node_name(n).map_err(|e| s.err(loc, format!("key 'name': {e}")))?;
        }
        let own_ns = self
            .opt_str(s, loc, body, "namespace")?
            .filter(|n| !n.is_empty());
        let namespace = match own_ns {
            Some(n) => Some(compose_namespace(s, loc, &n)?),
            None => s.ns.clone(),
        };
        let args = self.shell_words(s, loc, body, "args")?;
        let ros_args = self.shell_words(s, loc, body, "ros_args")?;

        let mut params = s.params.clone();
        if let Some(list) = body.get("param") {
            let fqn = name
                .as_ref()
                .map(|n| join_name(namespace.as_deref().unwrap_or("/"), n));
            self.node_params(s, loc, list, "", fqn.as_deref(), &mut params)?;
        }
        let mut remaps = s.remaps.clone();
        remaps.extend(self.map_list(s, loc, body, "remap", FROM_TO_KEYS, Self::remap)?);
        let mut env = s.env.clone();
        env.extend(self.map_list(s, loc, body, "env", NAME_VALUE_KEYS, Self::env_var)?);
        let output = self.opt_str(s, loc, body, "output")?;
        let cwd = self.opt_str(s, loc, body, "cwd")?;
        let on_exit_shutdown = match self.opt_str(s, loc, body, "on_exit")? {
            None => false,
            Some(v) if v == "shutdown" => true,
            Some(v) => return Err(s.file.invalid(loc, "on_exit", v, "shutdown")),
        };
        Ok(NodeLaunch {
            pkg,
            exec,
            name,
            namespace,
            args,
            ros_args,
            params,
            remaps,
            env,
            output,
            cwd,
            on_exit_shutdown,
        })
    }

    fn node_params(
        &mut self,
        s: &Scope,
        loc: &str,
        list: &Value,
        prefix: &str,
        fqn: Option<&str>,
        out: &mut Vec<(String, ParamValue)>,
    ) -> Result<()> {
        for (iloc, m) in list_of_maps(s.file, loc, "param", list, PARAM_KEYS)? {
            let has = |k: &str| m.contains_key(k);
            if has("from") {
                if let Some(other) = ["name", "value", "type", "param"].iter().find(|k| has(k)) {
                    return Err(s.err(
                        &iloc,
                        format!(
                            "key 'from' cannot be combined with '{other}' (allowed: from alone)"
                        ),
                    ));
                }
                let file = self.req_str(s, &iloc, m, "from")?;
                if !prefix.is_empty() {
                    return Err(s.err(
                        &iloc,
                        format!("param from: '{file}' is not allowed inside a nested param list"),
                    ));
                }
                let Some(fqn) = fqn else {
                    return Err(s.err(
                        &iloc,
                        format!(
                            "param from: '{file}' needs the node's 'name:' to pick the file's \
                             entries for this node"
                        ),
                    ));
                };
                let path = s.file.dir.join(&file);
                out.extend(read_params_file(&path, fqn)?);
                continue;
            }
            let local = self.param_name(s, &iloc, m)?;
            let full = format!("{prefix}{local}");
            match (m.get("value"), m.get("param")) {
                (Some(v), None) => {
                    let ty = self.opt_str(s, &iloc, m, "type")?;
                    let value = self.param_value(s, &iloc, &full, v, ty.as_deref())?;
                    out.push((full, value));
                }
                (None, Some(nested)) if !has("type") => {
                    self.node_params(s, &iloc, nested, &format!("{full}."), fqn, out)?;
                }
                _ => {
                    return Err(s.err(
                        &iloc,
                        format!(
                            "param '{full}' needs exactly one of 'value' (with optional 'type') \
                             or 'param' (a nested list)"
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// A parameter value from launch YAML: native YAML scalars keep their type, strings are
    /// substituted and then re-read as YAML (so "5" is an integer), as launch_ros does.
    pub(super) fn param_value(
        &mut self,
        s: &Scope,
        loc: &str,
        name: &str,
        v: &Value,
        ty: Option<&str>,
    ) -> Result<ParamValue> {
        let ty = ty.unwrap_or("yaml");
        let bad = |detail: String| {
            s.err(
                loc,
                format!("parameter '{name}' = {}: {detail}", yaml_text(v)),
            )
        };
        if !PARAM_TYPES.contains(&ty) {
            return Err(bad(format!(
                "unknown type '{ty}' (allowed: {})",
                PARAM_TYPES.join(", ")
            )));
        }
        match v {
            Value::Sequence(items) => {
                // `ty` is one of PARAM_TYPES: `list_of_X` leaves the element type X.
                let Some(elem) = ty.strip_prefix("list_of_").or((ty == "yaml").then_some(ty))
                else {
                    return Err(bad(format!(
                        "type '{ty}' does not fit a list (allowed: yaml, list_of_str, \
                         list_of_bool, list_of_int, list_of_float)"
                    )));
                };
                let mut values = Vec::new();
                for item in items {
                    if matches!(item, Value::Sequence(_) | Value::Mapping(_)) {
                        return Err(bad(NESTED.to_string()));
                    }
                    let value = self.param_scalar(s, loc, item, elem, &bad)?;
                    if value.type_name().ends_with("_array") {
                        return Err(bad(
                            "nested lists are not parameter values (lists must be flat)"
                                .to_string(),
                        ));
                    }
                    values.push(value);
                }
                homogeneous(values).map_err(bad)
            }
            Value::Mapping(_) => Err(bad(
                "a map is not a parameter value (use {name: N, param: [...]} for nested names)"
                    .to_string(),
            )),
            _ if ty.starts_with("list_of_") => Err(bad(format!("type '{ty}' needs a list value"))),
            _ => self.param_scalar(s, loc, v, ty, &bad),
        }
    }

    /// A scalar parameter value of type `ty`; `bad` makes the error for a value that does not
    /// fit (substitution errors pass as they are).
    fn param_scalar(
        &mut self,
        s: &Scope,
        loc: &str,
        v: &Value,
        ty: &str,
        bad: &dyn Fn(String) -> Error,
    ) -> Result<ParamValue> {
        let base = match v {
            Value::String(t) => {
                let t = self.subst(s, loc, t)?;
                if ty == "str" {
                    return Ok(ParamValue::Str(t));
                }
                parse_value_text(&t).map_err(bad)?
            }
            Value::Bool(_) | Value::Number(_) if ty == "str" => {
                return Ok(ParamValue::Str(scalar_text(v).unwrap_or_default()));
            }
            other => param_from_yaml(other).map_err(bad)?,
        };
        match (ty, base) {
            ("yaml" | "str", b) => Ok(b),
            ("bool", b @ ParamValue::Bool(_)) | ("int", b @ ParamValue::Int(_)) => Ok(b),
            ("float", ParamValue::Int(i)) => Ok(ParamValue::Double(i as f64)),
            ("float", b @ ParamValue::Double(_)) => Ok(b),
            (_, b) => Err(bad(format!("type '{ty}' does not fit a {}", b.type_name()))),
        }
    }

    pub(super) fn param_name(&mut self, s: &Scope, loc: &str, m: &Mapping) -> Result<String> {
        let name = self.req_str(s, loc, m, "name")?;
        validate_param_name(&name).map_err(|d| s.err(loc, format!("key 'name': {d}")))?;
        Ok(name)
    }

    /// The environment variable `name` = `value` of `m`.
    pub(super) fn env_var(
        &mut self,
        s: &Scope,
        loc: &str,
        m: &Mapping,
    ) -> Result<(String, String)> {
        let name = self.req_str(s, loc, m, "name")?;
        if name.is_empty() || name.contains(['=', '\0']) {
            let allowed = "a non-empty environment variable name without '='";
            return Err(s.file.invalid(loc, "name", name, allowed));
        }
        Ok((name, self.req_str(s, loc, m, "value")?))
    }

    /// The topic remap `from` → `to` of `m`.
    pub(super) fn remap(&mut self, s: &Scope, loc: &str, m: &Mapping) -> Result<(String, String)> {
        let mut topic = |key| -> Result<String> {
            let t = self.req_str(s, loc, m, key)?;
            validate_topic_name(&t).map_err(|e| s.err(loc, format!("key '{key}': {e}")))?;
            Ok(t)
        };
        Ok((topic("from")?, topic("to")?))
    }

    fn shell_words(
        &mut self,
        s: &Scope,
        loc: &str,
        body: &Mapping,
        key: &str,
    ) -> Result<Vec<String>> {
        match body.get(key) {
            None | Some(Value::Null) => Ok(Vec::new()),
            Some(Value::Sequence(items)) => items
                .iter()
                .map(|item| self.str_of(s, loc, key, item))
                .collect(),
            Some(v) => {
                let text = self.str_of(s, loc, key, v)?;
                shell_split(&text).map_err(|d| {
                    s.err(
                        loc,
                        format!("key '{key}' = '{text}': {d} (allowed: shell words)"),
                    )
                })
            }
        }
    }
}

/// Shell words as ros2 launch splits them (Python's `shlex.split`: POSIX rules, no comments):
/// spaces, tabs and newlines separate, single quotes are literal, double quotes honour `\"`,
/// `\\`, `\$` and `` \` ``, a backslash outside quotes escapes the next character (a
/// backslash-newline is removed, as in a shell).
///
/// The shlex crate reads a word-initial `#` as the start of a comment, which `shlex.split`
/// does not; so `#` travels as the byte 0xFF, which UTF-8 text never holds, and comes back
/// in each word.
pub(super) fn shell_split(text: &str) -> std::result::Result<Vec<String>, String> {
    const HASH: u8 = 0xFF;
    let swap = |from: u8, to: u8| move |b: u8| if b == from { to } else { b };
    let bytes: Vec<u8> = text.bytes().map(swap(b'#', HASH)).collect();
    let Some(words) = shlex::bytes::split(&bytes) else {
        return Err(unbalanced(&bytes));
    };
    // shlex removes only ASCII bytes, so each word is still UTF-8: the conversion is lossless.
    Ok(words
        .into_iter()
        .map(|w| {
            let w: Vec<u8> = w.into_iter().map(swap(HASH, b'#')).collect();
            String::from_utf8_lossy(&w).into_owned()
        })
        .collect())
}

/// Why shlex rejected `bytes`, which it does not say: the text ends after a backslash or inside
/// a quote, and which one is told by what completes it.
fn unbalanced(bytes: &[u8]) -> String {
    let completed_by = |tail: &[u8]| shlex::bytes::split(&[bytes, tail].concat()).is_some();
    if completed_by(b"x") {
        "trailing backslash"
    } else if completed_by(b"'") {
        "unclosed ' quote"
    } else {
        "unclosed \" quote"
    }
    .to_string()
}
