// ROS 2 launch (launch, launch_ros) is Python only: no Rust crate evaluates its launch files.
//! The ROS 2 YAML launch schema (FINDINGS §5.1), evaluated without ROS 2 into a list of
//! processes with the argv that `ros2 launch` would give them (FINDINGS §5.2).
//!
//! Supported entities: `arg`, `let`, `node`, `group`, `push_ros_namespace`
//! (`push-ros-namespace`), `set_remap`, `set_parameter`, `set_env`, `log` and `include`; every
//! one accepts `if:` or `unless:`. Supported substitutions: `var`, `env`, `dirname`, `filename`,
//! `anon`, `not`, `and`, `or`, `any`, `all`, `equals`, `not-equals`, `eval` (literals,
//! comparisons and `and`/`or`/`not` only) and `find-pkg-share`.
//!
//! Where this differs from `ros2 launch`, on purpose:
//! * `$(find-pkg-share PKG)` is `$SWRC_SHARE` if set, else the current directory, for any PKG:
//!   there is no ament index to look the package up in.
//! * An `include` is evaluated in a copy of the including scope, so its `let`s and `arg`s do
//!   not leak back into the including file.
//! * `$(eval …)`, `$(not …)` and the other boolean substitutions give `true`/`false`, not
//!   Python's `True`/`False` (conditions accept both).
//! * Relative paths in `param: [{from: …}]` are relative to the launch file's directory.
//! * `group` with `forwarding: false` hides launch arguments and variables only; pushed
//!   namespaces, remaps, parameters and environment still apply inside.
//!
//! This file walks the YAML schema (entities, scopes, includes); `node` evaluates the `node`
//! entity and the parameter values entities carry; substitutions are in `launch::subst`.

mod node;
#[cfg(test)]
mod tests;

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::fmt::Display;
use std::path::{Path, PathBuf};

use serde_norway::{Mapping, Value};

use crate::error::launch::{Input, LaunchError};
use crate::launch::ros_args::{ParamValue, join_name, validate_namespace, yaml_kind, yaml_text};
use crate::launch::subst::{self, EnvLookup, parse_bool};
use crate::{Error, Result};

/// The processes a launch file starts, in file order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LaunchPlan {
    /// One entry per `node` entity whose condition held.
    pub nodes: Vec<NodeLaunch>,
}

/// One `node` entity after substitution and scoping.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct NodeLaunch {
    /// `pkg:` (optional when `exec` is a path).
    pub pkg: Option<String>,
    /// `exec:`, the executable.
    pub exec: String,
    /// `name:`, passed as `-r __node:=NAME`.
    pub name: Option<String>,
    /// The fully qualified namespace after pushed namespaces, passed as `-r __ns:=NS`.
    pub namespace: Option<String>,
    /// `args:`, split like a shell (whitespace, single and double quotes, backslash).
    pub args: Vec<String>,
    /// `ros_args:`, split the same way; placed right after `--ros-args`.
    pub ros_args: Vec<String>,
    /// Enclosing `set_parameter`s, then the node's `param:` list (params files expanded).
    pub params: Vec<(String, ParamValue)>,
    /// Enclosing `set_remap`s, then the node's `remap:` list.
    pub remaps: Vec<(String, String)>,
    /// Enclosing `set_env`s, then the node's `env:` list; a later entry wins.
    pub env: Vec<(String, String)>,
    /// `output:` (`screen`, `log`, `both`), as given.
    pub output: Option<String>,
    /// `cwd:`, the working directory, as given.
    pub cwd: Option<String>,
    /// `on_exit: shutdown`: when this process exits, the whole launch shuts down.
    pub on_exit_shutdown: bool,
}

impl NodeLaunch {
    /// The argv `ros2 launch` would pass after the executable (FINDINGS §5.2): `args…`,
    /// `--ros-args`, `ros_args…`, `-r __node:=NAME`, `-r __ns:=NS`, `-p name:=value` for each
    /// parameter and `-r from:=to` for each remap. Parameters go as `-p` rather than a
    /// generated params file, so nothing has to be written to disk.
    pub fn argv(&self) -> Vec<String> {
        let mut v = self.args.clone();
        v.push("--ros-args".to_string());
        v.extend(self.ros_args.iter().cloned());
        if let Some(name) = &self.name {
            v.push("-r".to_string());
            v.push(format!("__node:={name}"));
        }
        if let Some(ns) = &self.namespace {
            v.push("-r".to_string());
            v.push(format!("__ns:={ns}"));
        }
        for (name, value) in &self.params {
            v.push("-p".to_string());
            v.push(format!("{name}:={}", value.to_yaml_string()));
        }
        for (from, to) in &self.remaps {
            v.push("-r".to_string());
            v.push(format!("{from}:={to}"));
        }
        v
    }
}

/// Parses and evaluates the launch file at `path`. `overrides` are `name:=value` pairs from
/// the command line; each must name an `arg` declared in the file or in a file it includes.
/// See the module documentation for where evaluation differs from `ros2 launch`, notably
/// `$(find-pkg-share PKG)`, which is `$SWRC_SHARE` or the current directory.
pub fn load_launch_file(path: &Path, overrides: &[(String, String)]) -> Result<LaunchPlan> {
    let text = crate::input_file::read_text(path, "launch file", MAX_LAUNCH_FILE_BYTES)?;
    let dir = parent_dir(path);
    parse_impl(&text, Some(path), &dir, overrides, &process_env)
}

fn process_env(name: &str) -> Option<String> {
    std::env::var_os(name).map(|v| v.to_string_lossy().into_owned())
}

fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

fn parse_impl(
    text: &str,
    path: Option<&Path>,
    base_dir: &Path,
    overrides: &[(String, String)],
    env: EnvLookup<'_>,
) -> Result<LaunchPlan> {
    let file = FileCtx {
        input: path.map_or(Input::LaunchText, |p| Input::LaunchFile(p.to_path_buf())),
        dir: base_dir.to_path_buf(),
        depth: 0,
    };
    let list = root_list(&file, text)?;
    let mut declared = BTreeSet::new();
    prescan_args(&list, &mut declared);

    let mut scope = Scope {
        file: &file,
        vars: BTreeMap::new(),
        ns: None,
        remaps: Vec::new(),
        params: Vec::new(),
        env: Vec::new(),
    };
    for (name, value) in overrides {
        if name.is_empty() {
            let arg = format!(":={value}");
            let allowed = "NAME:=VALUE with a non-empty NAME".to_string();
            return Err(LaunchError::Argument { arg, allowed }.into());
        }
        scope.vars.insert(name.clone(), value.clone());
    }
    let mut loader = Loader {
        env,
        anon: HashMap::new(),
        nodes: Vec::new(),
        declared: BTreeSet::new(),
        includes: 0,
        bytes: text.len() as u64,
    };
    loader.run_list(&mut scope, &list, "launch")?;
    declared.extend(loader.declared);
    for (name, value) in overrides {
        if !declared.contains(name) {
            let names: Vec<&str> = declared.iter().map(String::as_str).collect();
            let allowed = if names.is_empty() {
                "no arguments: the launch file declares no arg".to_string()
            } else {
                format!("one of the declared arguments: {}", names.join(", "))
            };
            let arg = format!("{name}:={value}");
            return Err(LaunchError::Argument { arg, allowed }.into());
        }
    }
    Ok(LaunchPlan {
        nodes: loader.nodes,
    })
}

/// The `launch:` list of the launch YAML `text` of `file`.
fn root_list(file: &FileCtx, text: &str) -> Result<Value> {
    let root: Value =
        serde_norway::from_str(text).map_err(|e| LaunchError::yaml(file.input.clone(), &e))?;
    let shape = "the root must be a map with exactly one key, launch:, holding a list of entities";
    let mut m = match root {
        Value::Mapping(m) => m,
        // The kind only: the text of a file that is not a launch file is not echoed.
        other => {
            let got = yaml_kind(&other);
            return Err(file.err("", format!("line 1, column 1: {shape}; got {got}")));
        }
    };
    const SHOWN: usize = 5;
    let mut keys: Vec<String> = m.keys().take(SHOWN).map(yaml_text).collect();
    if m.len() > SHOWN {
        keys.push(format!("... {} keys in all", m.len()));
    }
    match m.remove("launch") {
        Some(list) if m.is_empty() => Ok(list),
        _ => Err(file.err("", format!("{shape}; got keys [{}]", keys.join(", ")))),
    }
}

/// Names of the `arg`s a file declares, in groups too, without evaluating it: overrides may
/// name args whose `if:` is false.
fn prescan_args(list: &Value, out: &mut BTreeSet<String>) {
    let Value::Sequence(items) = list else { return };
    for (k, body) in items.iter().filter_map(Value::as_mapping).flatten() {
        match k.as_str() {
            Some("arg") => out.extend(body.get("name").and_then(Value::as_str).map(str::to_string)),
            Some("group") => prescan_args(body.get("children").unwrap_or(&Value::Null), out),
            _ => {}
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Evaluation state

/// The file being evaluated.
struct FileCtx {
    input: Input,
    dir: PathBuf,
    depth: usize,
}

impl FileCtx {
    /// A [`LaunchError::Schema`] at `loc` of this file.
    fn err(&self, loc: &str, detail: impl Display) -> Error {
        let (file, loc, detail) = (self.input.clone(), loc.to_string(), detail.to_string());
        LaunchError::Schema { file, loc, detail }.into()
    }

    /// A [`LaunchError::Value`]: `key` of the entity at `loc` is `value`.
    fn invalid(&self, loc: &str, key: &'static str, value: String, allowed: &'static str) -> Error {
        let (file, loc) = (self.input.clone(), loc.to_string());
        LaunchError::Value {
            file,
            loc,
            key,
            value,
            allowed,
        }
        .into()
    }
}

/// Where an entity is evaluated: its file, and what a `group` scopes (launch configurations
/// and the ROS state of launch_ros).
#[derive(Clone)]
struct Scope<'f> {
    file: &'f FileCtx,
    vars: BTreeMap<String, String>,
    ns: Option<String>,
    remaps: Vec<(String, String)>,
    params: Vec<(String, ParamValue)>,
    env: Vec<(String, String)>,
}

impl Scope<'_> {
    /// [`FileCtx::err`] in the file of this scope.
    fn err(&self, loc: &str, detail: impl Display) -> Error {
        self.file.err(loc, detail)
    }
}

struct Loader<'e> {
    env: EnvLookup<'e>,
    anon: HashMap<String, String>,
    nodes: Vec<NodeLaunch>,
    declared: BTreeSet<String>,
    /// Includes evaluated so far and bytes of launch text read (the root file's too):
    /// a tree of includes is bounded in total, not only in depth (docs/LIMITS.md).
    includes: usize,
    bytes: u64,
}

/// Deepest chain of includes.
pub const MAX_INCLUDE_DEPTH: usize = 32;
/// Most includes one launch evaluates, over the whole tree (a file included twice counts
/// twice): 2 includes per level over 30 levels would be 2^31 evaluations.
pub const MAX_INCLUDES: usize = 256;
/// Largest launch file, in bytes.
pub const MAX_LAUNCH_FILE_BYTES: u64 = crate::input_file::MAX_TEXT_FILE_BYTES;
/// Most launch text read over a whole include tree, in bytes.
pub const MAX_LAUNCH_TOTAL_BYTES: u64 = 16 << 20;
/// Most nodes one launch starts.
pub const MAX_NODES: usize = 64;

/// Each entity and the keys it takes besides `if` and `unless`.
const ENTITIES: &[(&str, &[&str])] = &[
    ("arg", &["name", "default", "description", "choice"]),
    ("let", NAME_VALUE_KEYS),
    ("node", NODE_KEYS),
    ("group", &["children", "scoped", "forwarding", "keep"]),
    ("push_ros_namespace", &["namespace"]),
    ("push-ros-namespace", &["namespace"]),
    ("set_remap", FROM_TO_KEYS),
    ("set_parameter", NAME_VALUE_KEYS),
    ("set_env", NAME_VALUE_KEYS),
    ("log", &["message"]),
    ("include", &["file", "arg"]),
];
const NODE_KEYS: &[&str] = &[
    "pkg",
    "exec",
    "name",
    "namespace",
    "args",
    "ros_args",
    "param",
    "remap",
    "env",
    "output",
    "on_exit",
    "respawn",
    "respawn_delay",
    "launch-prefix",
    "cwd",
    "emulate_tty",
    "sigterm_timeout",
    "sigkill_timeout",
];
const FROM_TO_KEYS: &[&str] = &["from", "to"];
const NAME_VALUE_KEYS: &[&str] = &["name", "value"];
const PARAM_KEYS: &[&str] = &["name", "value", "type", "param", "from"];
const PARAM_TYPES: &[&str] = &[
    "yaml",
    "str",
    "bool",
    "int",
    "float",
    "list_of_str",
    "list_of_bool",
    "list_of_int",
    "list_of_float",
];

/// Checks that `m` has only `allowed` keys; an entity (`conditional`) also takes `if` and
/// `unless`, the maps of a list (`param`, `remap`, …) do not.
fn check_keys(
    file: &FileCtx,
    loc: &str,
    what: &str,
    m: &Mapping,
    allowed: &[&str],
    conditional: bool,
) -> Result<()> {
    let conditions: &[&str] = if conditional { &["if", "unless"] } else { &[] };
    for k in m.keys() {
        let shown = match k.as_str() {
            Some(k) if allowed.contains(&k) || conditions.contains(&k) => continue,
            Some(k) if conditional => k.to_string(),
            None if conditional => {
                let detail = format!("{what} keys must be strings, got {}", yaml_text(k));
                return Err(file.err(loc, detail));
            }
            _ => yaml_text(k),
        };
        let all = [allowed, conditions].concat().join(", ");
        return Err(file.err(
            loc,
            format!("unknown key '{shown}' in {what} (allowed: {all})"),
        ));
    }
    Ok(())
}

/// The maps of a key holding a list of maps, each checked against `allowed`.
fn list_of_maps<'v>(
    file: &FileCtx,
    loc: &str,
    key: &str,
    v: &'v Value,
    allowed: &[&str],
) -> Result<Vec<(String, &'v Mapping)>> {
    let items = match v {
        Value::Sequence(items) => items,
        Value::Null => return Ok(Vec::new()),
        other => {
            return Err(file.err(
                loc,
                format!(
                    "key '{key}' = {} must be a list of maps ({})",
                    yaml_text(other),
                    allowed.join(", ")
                ),
            ));
        }
    };
    let mut out = Vec::new();
    for (i, item) in items.iter().enumerate() {
        let iloc = format!("{loc}.{key}[{i}]");
        let Value::Mapping(m) = item else {
            return Err(file.err(
                &iloc,
                format!(
                    "each '{key}' entry must be a map ({}), got {}",
                    allowed.join(", "),
                    yaml_text(item)
                ),
            ));
        };
        check_keys(file, &iloc, key, m, allowed, false)?;
        out.push((iloc, m));
    }
    Ok(out)
}

/// The text of a scalar (strings, numbers, booleans).
fn scalar_text(v: &Value) -> Option<String> {
    match v {
        Value::String(s) => Some(s.clone()),
        Value::Bool(b) => Some(b.to_string()),
        Value::Number(n) => Some(match (n.as_i64(), n.as_u64(), n.as_f64()) {
            (Some(i), _, _) => i.to_string(),
            (None, Some(u), _) => u.to_string(),
            (None, None, Some(x)) => ParamValue::Double(x).to_yaml_string(),
            _ => n.to_string(),
        }),
        _ => None,
    }
}

// ---------------------------------------------------------------------------------------------
// Entities

impl Loader<'_> {
    fn run_list(&mut self, s: &mut Scope, list: &Value, loc: &str) -> Result<()> {
        let items = match list {
            Value::Sequence(items) => items,
            Value::Null => return Ok(()),
            other => {
                return Err(s.err(
                    loc,
                    format!("must be a list of entities, got {}", yaml_text(other)),
                ));
            }
        };
        for (i, item) in items.iter().enumerate() {
            let iloc = format!("{loc}[{i}]");
            let one = "each entity must be a map with exactly one key, the entity type";
            let Value::Mapping(m) = item else {
                return Err(s.err(&iloc, format!("{one}; got {}", yaml_text(item))));
            };
            let mut entries = m.iter();
            let (Some((k, body)), None) = (entries.next(), entries.next()) else {
                let keys: Vec<String> = m.keys().map(yaml_text).collect();
                return Err(s.err(
                    &iloc,
                    format!("{one}; got {} keys [{}]", m.len(), keys.join(", ")),
                ));
            };
            let Some(kind) = k.as_str() else {
                return Err(s.err(&iloc, format!("{one}; got key {}", yaml_text(k))));
            };
            let loc = format!("{iloc}.{kind}");
            let empty = Mapping::new();
            let body = match body {
                Value::Mapping(b) => b,
                Value::Null => &empty,
                other => {
                    return Err(s.err(
                        &loc,
                        format!(
                            "the body of '{kind}' must be a map, got {}",
                            yaml_text(other)
                        ),
                    ));
                }
            };
            let Some(&(_, allowed)) = ENTITIES.iter().find(|(e, _)| *e == kind) else {
                let all: Vec<&str> = ENTITIES.iter().map(|(e, _)| *e).collect();
                let detail = format!("unknown entity '{kind}' (allowed: {})", all.join(", "));
                return Err(s.err(&iloc, detail));
            };
            check_keys(s.file, &loc, kind, body, allowed, true)?;
            if !self.condition(s, &loc, body)? {
                continue;
            }
            match kind {
                "arg" => self.arg(s, &loc, body)?,
                "let" => {
                    let (name, value) = self.name_value(s, &loc, body)?;
                    s.vars.insert(name, value);
                }
                "node" => {
                    if self.nodes.len() >= MAX_NODES {
                        return Err(s.err(
                            &loc,
                            format!("expected at most {MAX_NODES} nodes in one launch"),
                        ));
                    }
                    let node = self.node(s, &loc, body)?;
                    self.nodes.push(node);
                }
                "group" => self.group(s, &loc, body)?,
                "push_ros_namespace" | "push-ros-namespace" => {
                    let ns = self.req_str(s, &loc, body, "namespace")?;
                    s.ns = Some(compose_namespace(s, &loc, &ns)?);
                }
                "set_remap" => s.remaps.push(self.remap(s, &loc, body)?),
                "set_parameter" => {
                    let name = self.param_name(s, &loc, body)?;
                    let Some(v) = body.get("value") else {
                        return Err(s.err(&loc, "missing required key 'value' in set_parameter"));
                    };
                    let value = self.param_value(s, &loc, &name, v, None)?;
                    s.params.push((name, value));
                }
                "set_env" => s.env.push(self.env_var(s, &loc, body)?),
                "log" => {
                    let message = self.req_str(s, &loc, body, "message")?;
                    eprintln!("[INFO] [launch.user]: {message}");
                }
                _ => self.include(s, &loc, body)?,
            }
        }
        Ok(())
    }

    fn condition(&mut self, s: &Scope, loc: &str, body: &Mapping) -> Result<bool> {
        match (body.get("if"), body.get("unless")) {
            (Some(a), Some(b)) => Err(s.err(
                loc,
                format!(
                    "both 'if' ({}) and 'unless' ({}) given (allowed: one of them)",
                    yaml_text(a),
                    yaml_text(b)
                ),
            )),
            (Some(v), None) => self.bool_value(s, loc, "if", v),
            (None, Some(v)) => Ok(!self.bool_value(s, loc, "unless", v)?),
            (None, None) => Ok(true),
        }
    }

    fn bool_value(&mut self, s: &Scope, loc: &str, key: &'static str, v: &Value) -> Result<bool> {
        let text = self.str_of(s, loc, key, v)?;
        parse_bool(&text).ok_or_else(|| {
            s.file
                .invalid(loc, key, text, "true, false, 1 or 0 (after substitution)")
        })
    }

    fn arg(&mut self, s: &mut Scope, loc: &str, body: &Mapping) -> Result<()> {
        let name = self.req_str(s, loc, body, "name")?;
        self.declared.insert(name.clone());
        let value = match s.vars.get(&name).cloned() {
            Some(v) => v,
            None => self.opt_str(s, loc, body, "default")?.ok_or_else(|| {
                let why = "has no default and was not given";
                s.err(
                    loc,
                    format!("launch argument '{name}' {why} (give it as {name}:=VALUE)"),
                )
            })?,
        };
        if let Some(c) = body.get("choice") {
            let mut choices = Vec::new();
            for (iloc, m) in list_of_maps(s.file, loc, "choice", c, &["value"])? {
                choices.push(self.req_str(s, &iloc, m, "value")?);
            }
            if !choices.contains(&value) {
                return Err(Error::invalid(
                    &format!("{}: {loc}: launch argument {name}", s.file.input),
                    format!("'{value}'"),
                    &format!("one of the choices {}", choices.join(", ")),
                ));
            }
        }
        if let Some(d) = body.get("description").filter(|d| scalar_text(d).is_none()) {
            // Shown by tools only, so not substituted; it must still be text.
            return Err(s.err(
                loc,
                format!("key 'description' = {} must be a string", yaml_text(d)),
            ));
        }
        s.vars.insert(name, value);
        Ok(())
    }

    fn group(&mut self, s: &mut Scope, loc: &str, body: &Mapping) -> Result<()> {
        let mut flag = |key| match body.get(key) {
            Some(v) => self.bool_value(s, loc, key, v),
            None => Ok(true),
        };
        let (scoped, forwarding) = (flag("scoped")?, flag("forwarding")?);
        let keep = self.map_list(s, loc, body, "keep", NAME_VALUE_KEYS, Self::name_value)?;
        let children = body.get("children").unwrap_or(&Value::Null);
        let cloc = format!("{loc}.children");
        if scoped {
            let mut child = s.clone();
            if !forwarding {
                child.vars.clear();
            }
            child.vars.extend(keep);
            self.run_list(&mut child, children, &cloc)
        } else if !forwarding {
            Err(s.err(
                loc,
                "forwarding: false needs scoped: true (allowed: scoped true with any forwarding, \
                 or scoped false with forwarding true)",
            ))
        } else {
            s.vars.extend(keep);
            self.run_list(s, children, &cloc)
        }
    }

    fn include(&mut self, s: &Scope, loc: &str, body: &Mapping) -> Result<()> {
        let file = self.req_str(s, loc, body, "file")?;
        let path = s.file.dir.join(&file);
        if s.file.depth >= MAX_INCLUDE_DEPTH {
            return Err(s.err(
                loc,
                format!(
                    "include of '{}' nests deeper than {MAX_INCLUDE_DEPTH} files (recursive \
                     include?)",
                    path.display()
                ),
            ));
        }
        let args = self.map_list(s, loc, body, "arg", NAME_VALUE_KEYS, Self::name_value)?;
        if self.includes >= MAX_INCLUDES {
            return Err(s.err(
                loc,
                format!(
                    "include of '{}' would be include number {}: expected at most \
                     {MAX_INCLUDES} includes in one launch (all files together)",
                    path.display(),
                    self.includes + 1
                ),
            ));
        }
        self.includes += 1;
        let text = crate::input_file::read_text(&path, "launch file", MAX_LAUNCH_FILE_BYTES)
            .map_err(|e| s.err(loc, e))?;
        self.bytes += text.len() as u64;
        if self.bytes > MAX_LAUNCH_TOTAL_BYTES {
            return Err(s.err(
                loc,
                format!(
                    "include of '{}' brings the launch text read to {} bytes: expected at \
                     most {MAX_LAUNCH_TOTAL_BYTES} bytes over all included files",
                    path.display(),
                    self.bytes
                ),
            ));
        }
        let cf = FileCtx {
            dir: parent_dir(&path),
            input: Input::LaunchFile(path),
            depth: s.file.depth + 1,
        };
        let list = root_list(&cf, &text)?;
        let mut child = Scope {
            file: &cf,
            ..s.clone()
        };
        child.vars.extend(args);
        self.run_list(&mut child, &list, "launch")
    }

    /// A key's scalar as a substituted string.
    fn str_of(&mut self, s: &Scope, loc: &str, key: &str, v: &Value) -> Result<String> {
        let Some(text) = scalar_text(v) else {
            return Err(s.err(
                loc,
                format!(
                    "key '{key}' = {} must be a string, number or boolean",
                    yaml_text(v)
                ),
            ));
        };
        if matches!(v, Value::String(_)) {
            self.subst(s, &format!("{loc}.{key}"), &text)
        } else {
            Ok(text)
        }
    }

    fn opt_str(&mut self, s: &Scope, loc: &str, m: &Mapping, key: &str) -> Result<Option<String>> {
        match m.get(key) {
            None => Ok(None),
            Some(v) => self.str_of(s, loc, key, v).map(Some),
        }
    }

    fn req_str(&mut self, s: &Scope, loc: &str, m: &Mapping, key: &str) -> Result<String> {
        self.opt_str(s, loc, m, key)?
            .ok_or_else(|| s.err(loc, format!("missing required key '{key}'")))
    }

    /// The `name` and `value` of `m`, both required.
    fn name_value(&mut self, s: &Scope, loc: &str, m: &Mapping) -> Result<(String, String)> {
        Ok((
            self.req_str(s, loc, m, "name")?,
            self.req_str(s, loc, m, "value")?,
        ))
    }

    /// `each` of the maps in the list at `key` of `body` (none if absent), each checked
    /// against `allowed`.
    fn map_list<T>(
        &mut self,
        s: &Scope,
        loc: &str,
        body: &Mapping,
        key: &str,
        allowed: &[&str],
        mut each: impl FnMut(&mut Self, &Scope, &str, &Mapping) -> Result<T>,
    ) -> Result<Vec<T>> {
        let list = body.get(key).unwrap_or(&Value::Null);
        list_of_maps(s.file, loc, key, list, allowed)?
            .into_iter()
            .map(|(iloc, m)| each(self, s, &iloc, m))
            .collect()
    }

    /// Expands every `$(…)` in `text`, evaluated in scope `s`.
    fn subst(&mut self, s: &Scope, loc: &str, text: &str) -> Result<String> {
        let cx = subst::Context {
            vars: &s.vars,
            set_env: &s.env,
            env: self.env,
            dir: &s.file.dir,
            file: &s.file.input,
            loc,
        };
        subst::expand(text, &cx, &mut self.anon)
    }
}

/// A namespace pushed under the one of `s`: absolute replaces, relative appends.
fn compose_namespace(s: &Scope, loc: &str, ns: &str) -> Result<String> {
    let full = if ns.starts_with('/') {
        ns.to_string()
    } else {
        join_name(s.ns.as_deref().unwrap_or("/"), ns)
    };
    validate_namespace(&full).map_err(|e| s.err(loc, format!("namespace '{ns}': {e}")))
}
