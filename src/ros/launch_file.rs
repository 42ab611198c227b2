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

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::fmt::Display;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use serde_yaml::{Mapping, Value};

use super::args::{
    ParamValue, homogeneous, join_name, param_from_yaml, parse_value_text, read_params_file,
    validate_namespace, validate_node_name, validate_param_name, validate_topic_name, yaml_kind,
    yaml_text,
};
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

/// Splits a command line launch argument `name:=value`.
pub fn parse_override(s: &str) -> Result<(String, String)> {
    match s.split_once(":=") {
        Some((name, value)) if !name.is_empty() && !name.contains(char::is_whitespace) => {
            Ok((name.to_string(), value.to_string()))
        }
        _ => Err(Error::invalid(
            "launch argument",
            format!("'{s}'"),
            "NAME:=VALUE with a non-empty NAME without spaces",
        )),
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

/// Parses and evaluates launch YAML held in memory; `base_dir` stands for the file's
/// directory (for `$(dirname)` and relative includes), and `$(filename)` is an error.
pub fn parse_launch_str(
    text: &str,
    base_dir: &Path,
    overrides: &[(String, String)],
) -> Result<LaunchPlan> {
    parse_impl(text, None, base_dir, overrides, &process_env)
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

type EnvLookup<'a> = &'a dyn Fn(&str) -> Option<String>;

fn parse_impl(
    text: &str,
    path: Option<&Path>,
    base_dir: &Path,
    overrides: &[(String, String)],
    env: EnvLookup<'_>,
) -> Result<LaunchPlan> {
    let file = FileCtx {
        path: path.map(Path::to_path_buf),
        dir: base_dir.to_path_buf(),
        label: match path {
            Some(p) => format!("launch file {}", p.display()),
            None => "launch text".to_string(),
        },
        depth: 0,
    };
    let root: Value = serde_yaml::from_str(text)
        .map_err(|e| Error::format(&file.label, format!("not valid YAML: {e}")))?;
    let list = root_list(&file, &root)?;
    let mut declared = BTreeSet::new();
    prescan_args(list, &mut declared);

    let mut scope = Scope::default();
    for (name, value) in overrides {
        if name.is_empty() {
            return Err(Error::invalid(
                "launch argument",
                format!("':={value}'"),
                "NAME:=VALUE with a non-empty NAME",
            ));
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
    loader.run_list(&file, &mut scope, list, "launch")?;
    declared.extend(loader.declared);
    for (name, value) in overrides {
        if !declared.contains(name) {
            let names: Vec<&str> = declared.iter().map(String::as_str).collect();
            return Err(Error::invalid(
                "launch argument",
                format!("'{name}:={value}'"),
                &if names.is_empty() {
                    "no arguments: the launch file declares no arg".to_string()
                } else {
                    format!("one of the declared arguments: {}", names.join(", "))
                },
            ));
        }
    }
    Ok(LaunchPlan {
        nodes: loader.nodes,
    })
}

/// The `launch:` list of a parsed file.
fn root_list<'v>(file: &FileCtx, root: &'v Value) -> Result<&'v Value> {
    let shape = "the root must be a map with exactly one key, launch:, holding a list of entities";
    let Value::Mapping(m) = root else {
        // The kind only: the text of a file that is not a launch file is not echoed.
        return Err(Error::format(
            &file.label,
            format!("line 1, column 1: {shape}; got {}", yaml_kind(root)),
        ));
    };
    const SHOWN: usize = 5;
    let mut keys: Vec<String> = m.keys().take(SHOWN).map(yaml_text).collect();
    if m.len() > SHOWN {
        keys.push(format!("... {} keys in all", m.len()));
    }
    match m.get("launch") {
        Some(list) if m.len() == 1 => Ok(list),
        _ => Err(Error::format(
            &file.label,
            format!("{shape}; got keys [{}]", keys.join(", ")),
        )),
    }
}

/// Names of the `arg`s a file declares, in groups too, without evaluating it: overrides may
/// name args whose `if:` is false.
fn prescan_args(list: &Value, out: &mut BTreeSet<String>) {
    let Value::Sequence(items) = list else { return };
    for item in items {
        let Value::Mapping(m) = item else { continue };
        for (k, body) in m {
            match k.as_str() {
                Some("arg") => {
                    if let Some(name) = body.get("name").and_then(Value::as_str) {
                        out.insert(name.to_string());
                    }
                }
                Some("group") => {
                    if let Some(children) = body.get("children") {
                        prescan_args(children, out);
                    }
                }
                _ => {}
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Evaluation state

/// The file being evaluated.
struct FileCtx {
    path: Option<PathBuf>,
    dir: PathBuf,
    label: String,
    depth: usize,
}

/// What a `group` scopes: launch configurations and the ROS state of launch_ros.
#[derive(Clone, Default)]
struct Scope {
    vars: BTreeMap<String, String>,
    ns: Option<String>,
    remaps: Vec<(String, String)>,
    params: Vec<(String, ParamValue)>,
    env: Vec<(String, String)>,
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
/// Largest launch file, and most launch text over a whole include tree, in bytes.
pub const MAX_LAUNCH_FILE_BYTES: u64 = crate::input_file::MAX_TEXT_FILE_BYTES;
pub const MAX_LAUNCH_TOTAL_BYTES: u64 = 16 << 20;
/// Most nodes one launch starts.
pub const MAX_NODES: usize = 64;

const ENTITIES: &[&str] = &[
    "arg",
    "let",
    "node",
    "group",
    "push_ros_namespace",
    "push-ros-namespace",
    "set_remap",
    "set_parameter",
    "set_env",
    "log",
    "include",
];
const ARG_KEYS: &[&str] = &["name", "default", "description", "choice"];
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
const GROUP_KEYS: &[&str] = &["children", "scoped", "forwarding", "keep"];
const PUSH_NS_KEYS: &[&str] = &["namespace"];
const FROM_TO_KEYS: &[&str] = &["from", "to"];
const NAME_VALUE_KEYS: &[&str] = &["name", "value"];
const LOG_KEYS: &[&str] = &["message"];
const INCLUDE_KEYS: &[&str] = &["file", "arg"];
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
const SUBSTITUTIONS: &str = "var, env, dirname, filename, anon, not, and, or, any, all, equals, \
                             not-equals, eval, find-pkg-share";

fn ferr(file: &FileCtx, loc: &str, detail: impl Display) -> Error {
    Error::format(&format!("{}: {loc}", file.label), detail)
}

fn check_keys(file: &FileCtx, loc: &str, what: &str, m: &Mapping, allowed: &[&str]) -> Result<()> {
    for k in m.keys() {
        let Some(k) = k.as_str() else {
            return Err(ferr(
                file,
                loc,
                format!("{what} keys must be strings, got {}", yaml_text(k)),
            ));
        };
        if !allowed.contains(&k) && k != "if" && k != "unless" {
            return Err(ferr(
                file,
                loc,
                format!(
                    "unknown key '{k}' in {what} (allowed: {}, if, unless)",
                    allowed.join(", ")
                ),
            ));
        }
    }
    Ok(())
}

/// Like [`check_keys`] for the maps of a list (`param`, `remap`, …), which take no condition.
fn check_item_keys(
    file: &FileCtx,
    loc: &str,
    what: &str,
    m: &Mapping,
    allowed: &[&str],
) -> Result<()> {
    for k in m.keys() {
        match k.as_str() {
            Some(k) if allowed.contains(&k) => {}
            _ => {
                return Err(ferr(
                    file,
                    loc,
                    format!(
                        "unknown key '{}' in {what} (allowed: {})",
                        yaml_text(k),
                        allowed.join(", ")
                    ),
                ));
            }
        }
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
            return Err(ferr(
                file,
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
            return Err(ferr(
                file,
                &iloc,
                format!(
                    "each '{key}' entry must be a map ({}), got {}",
                    allowed.join(", "),
                    yaml_text(item)
                ),
            ));
        };
        check_item_keys(file, &iloc, key, m, allowed)?;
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

/// `true`/`1` and `false`/`0`, case-insensitive.
fn parse_bool(s: &str) -> Option<bool> {
    match s.trim().to_ascii_lowercase().as_str() {
        "true" | "1" => Some(true),
        "false" | "0" => Some(false),
        _ => None,
    }
}

fn bool_text(b: bool) -> String {
    if b { "true" } else { "false" }.to_string()
}

// ---------------------------------------------------------------------------------------------
// Entities

impl Loader<'_> {
    fn run_list(&mut self, f: &FileCtx, s: &mut Scope, list: &Value, loc: &str) -> Result<()> {
        let items = match list {
            Value::Sequence(items) => items,
            Value::Null => return Ok(()),
            other => {
                return Err(ferr(
                    f,
                    loc,
                    format!("must be a list of entities, got {}", yaml_text(other)),
                ));
            }
        };
        for (i, item) in items.iter().enumerate() {
            let iloc = format!("{loc}[{i}]");
            let one = "each entity must be a map with exactly one key, the entity type";
            let Value::Mapping(m) = item else {
                return Err(ferr(f, &iloc, format!("{one}; got {}", yaml_text(item))));
            };
            let mut entries = m.iter();
            let (Some((k, body)), None) = (entries.next(), entries.next()) else {
                let keys: Vec<String> = m.keys().map(yaml_text).collect();
                return Err(ferr(
                    f,
                    &iloc,
                    format!("{one}; got {} keys [{}]", m.len(), keys.join(", ")),
                ));
            };
            let Some(kind) = k.as_str() else {
                return Err(ferr(f, &iloc, format!("{one}; got key {}", yaml_text(k))));
            };
            let loc = format!("{iloc}.{kind}");
            let empty = Mapping::new();
            let body = match body {
                Value::Mapping(b) => b,
                Value::Null => &empty,
                other => {
                    return Err(ferr(
                        f,
                        &loc,
                        format!(
                            "the body of '{kind}' must be a map, got {}",
                            yaml_text(other)
                        ),
                    ));
                }
            };
            let allowed = match kind {
                "arg" => ARG_KEYS,
                "let" | "set_parameter" | "set_env" => NAME_VALUE_KEYS,
                "node" => NODE_KEYS,
                "group" => GROUP_KEYS,
                "push_ros_namespace" | "push-ros-namespace" => PUSH_NS_KEYS,
                "set_remap" => FROM_TO_KEYS,
                "log" => LOG_KEYS,
                "include" => INCLUDE_KEYS,
                other => {
                    return Err(ferr(
                        f,
                        &iloc,
                        format!(
                            "unknown entity '{other}' (allowed: {})",
                            ENTITIES.join(", ")
                        ),
                    ));
                }
            };
            check_keys(f, &loc, kind, body, allowed)?;
            if !self.condition(f, s, &loc, body)? {
                continue;
            }
            match kind {
                "arg" => self.arg(f, s, &loc, body)?,
                "let" => {
                    let name = self.req_str(f, s, &loc, body, "name")?;
                    let value = self.req_str(f, s, &loc, body, "value")?;
                    s.vars.insert(name, value);
                }
                "node" => {
                    if self.nodes.len() >= MAX_NODES {
                        return Err(ferr(
                            f,
                            &loc,
                            format!("expected at most {MAX_NODES} nodes in one launch"),
                        ));
                    }
                    let node = self.node(f, s, &loc, body)?;
                    self.nodes.push(node);
                }
                "group" => self.group(f, s, &loc, body)?,
                "push_ros_namespace" | "push-ros-namespace" => {
                    let ns = self.req_str(f, s, &loc, body, "namespace")?;
                    s.ns = Some(compose_namespace(f, &loc, s.ns.as_deref(), &ns)?);
                }
                "set_remap" => {
                    let from = self.topic(f, s, &loc, body, "from")?;
                    let to = self.topic(f, s, &loc, body, "to")?;
                    s.remaps.push((from, to));
                }
                "set_parameter" => {
                    let name = self.param_name(f, s, &loc, body)?;
                    let Some(v) = body.get("value") else {
                        return Err(ferr(
                            f,
                            &loc,
                            "missing required key 'value' in set_parameter",
                        ));
                    };
                    let value = self.param_value(f, s, &loc, &name, v, None)?;
                    s.params.push((name, value));
                }
                "set_env" => {
                    let name = self.env_name(f, s, &loc, body)?;
                    let value = self.req_str(f, s, &loc, body, "value")?;
                    s.env.push((name, value));
                }
                "log" => {
                    let message = self.req_str(f, s, &loc, body, "message")?;
                    eprintln!("[INFO] [launch.user]: {message}");
                }
                _ => self.include(f, s, &loc, body)?,
            }
        }
        Ok(())
    }

    fn condition(&mut self, f: &FileCtx, s: &Scope, loc: &str, body: &Mapping) -> Result<bool> {
        match (body.get("if"), body.get("unless")) {
            (Some(a), Some(b)) => Err(ferr(
                f,
                loc,
                format!(
                    "both 'if' ({}) and 'unless' ({}) given (allowed: one of them)",
                    yaml_text(a),
                    yaml_text(b)
                ),
            )),
            (Some(v), None) => self.bool_value(f, s, loc, "if", v),
            (None, Some(v)) => Ok(!self.bool_value(f, s, loc, "unless", v)?),
            (None, None) => Ok(true),
        }
    }

    fn bool_value(
        &mut self,
        f: &FileCtx,
        s: &Scope,
        loc: &str,
        key: &str,
        v: &Value,
    ) -> Result<bool> {
        let text = self.str_of(f, s, loc, key, v)?;
        parse_bool(&text).ok_or_else(|| {
            Error::invalid(
                &format!("{}: {loc}.{key}", f.label),
                format!("'{text}'"),
                "true, false, 1 or 0 (after substitution)",
            )
        })
    }

    fn arg(&mut self, f: &FileCtx, s: &mut Scope, loc: &str, body: &Mapping) -> Result<()> {
        let name = self.req_str(f, s, loc, body, "name")?;
        self.declared.insert(name.clone());
        let value = match s.vars.get(&name) {
            Some(v) => v.clone(),
            None => match self.opt_str(f, s, loc, body, "default")? {
                Some(d) => d,
                None => {
                    return Err(ferr(
                        f,
                        loc,
                        format!(
                            "launch argument '{name}' has no default and was not given \
                             (give it as {name}:=VALUE)"
                        ),
                    ));
                }
            },
        };
        if let Some(c) = body.get("choice") {
            let mut choices = Vec::new();
            for (iloc, m) in list_of_maps(f, loc, "choice", c, &["value"])? {
                choices.push(self.req_str(f, s, &iloc, m, "value")?);
            }
            if !choices.contains(&value) {
                return Err(Error::invalid(
                    &format!("{}: {loc}: launch argument {name}", f.label),
                    format!("'{value}'"),
                    &format!("one of the choices {}", choices.join(", ")),
                ));
            }
        }
        if let Some(d) = body.get("description").filter(|d| scalar_text(d).is_none()) {
            // Shown by tools only, so not substituted; it must still be text.
            return Err(ferr(
                f,
                loc,
                format!("key 'description' = {} must be a string", yaml_text(d)),
            ));
        }
        s.vars.insert(name, value);
        Ok(())
    }

    fn group(&mut self, f: &FileCtx, s: &mut Scope, loc: &str, body: &Mapping) -> Result<()> {
        let scoped = match body.get("scoped") {
            Some(v) => self.bool_value(f, s, loc, "scoped", v)?,
            None => true,
        };
        let forwarding = match body.get("forwarding") {
            Some(v) => self.bool_value(f, s, loc, "forwarding", v)?,
            None => true,
        };
        let mut keep = Vec::new();
        if let Some(k) = body.get("keep") {
            for (iloc, m) in list_of_maps(f, loc, "keep", k, NAME_VALUE_KEYS)? {
                let name = self.req_str(f, s, &iloc, m, "name")?;
                let value = self.req_str(f, s, &iloc, m, "value")?;
                keep.push((name, value));
            }
        }
        let children = body.get("children").unwrap_or(&Value::Null);
        let cloc = format!("{loc}.children");
        if scoped {
            let mut child = s.clone();
            if !forwarding {
                child.vars.clear();
            }
            child.vars.extend(keep);
            self.run_list(f, &mut child, children, &cloc)
        } else if !forwarding {
            Err(ferr(
                f,
                loc,
                "forwarding: false needs scoped: true (allowed: scoped true with any forwarding, \
                 or scoped false with forwarding true)",
            ))
        } else {
            s.vars.extend(keep);
            self.run_list(f, s, children, &cloc)
        }
    }

    fn include(&mut self, f: &FileCtx, s: &Scope, loc: &str, body: &Mapping) -> Result<()> {
        let file = self.req_str(f, s, loc, body, "file")?;
        let path = f.dir.join(&file);
        if f.depth >= MAX_INCLUDE_DEPTH {
            return Err(ferr(
                f,
                loc,
                format!(
                    "include of '{}' nests deeper than {MAX_INCLUDE_DEPTH} files (recursive \
                     include?)",
                    path.display()
                ),
            ));
        }
        let mut child = s.clone();
        if let Some(a) = body.get("arg") {
            for (iloc, m) in list_of_maps(f, loc, "arg", a, NAME_VALUE_KEYS)? {
                let name = self.req_str(f, s, &iloc, m, "name")?;
                let value = self.req_str(f, s, &iloc, m, "value")?;
                child.vars.insert(name, value);
            }
        }
        if self.includes >= MAX_INCLUDES {
            return Err(ferr(
                f,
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
            .map_err(|e| ferr(f, loc, e))?;
        self.bytes += text.len() as u64;
        if self.bytes > MAX_LAUNCH_TOTAL_BYTES {
            return Err(ferr(
                f,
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
            label: format!("launch file {}", path.display()),
            path: Some(path),
            depth: f.depth + 1,
        };
        let root: Value = serde_yaml::from_str(&text)
            .map_err(|e| Error::format(&cf.label, format!("not valid YAML: {e}")))?;
        let list = root_list(&cf, &root)?;
        self.run_list(&cf, &mut child, list, "launch")
    }

    fn node(&mut self, f: &FileCtx, s: &Scope, loc: &str, body: &Mapping) -> Result<NodeLaunch> {
        let exec = self.req_str(f, s, loc, body, "exec")?;
        if exec.trim().is_empty() {
            return Err(ferr(
                f,
                loc,
                "key 'exec' = '': expected an executable name or path",
            ));
        }
        let pkg = self.opt_str(f, s, loc, body, "pkg")?;
        let name = self.opt_str(f, s, loc, body, "name")?;
        if let Some(n) = &name {
            validate_node_name(n).map_err(|e| ferr(f, loc, format!("key 'name': {e}")))?;
        }
        let own_ns = self
            .opt_str(f, s, loc, body, "namespace")?
            .filter(|n| !n.is_empty());
        let namespace = match (own_ns, &s.ns) {
            (Some(n), pushed) => Some(compose_namespace(f, loc, pushed.as_deref(), &n)?),
            (None, pushed) => pushed.clone(),
        };
        let args = self.shell_words(f, s, loc, body, "args")?;
        let ros_args = self.shell_words(f, s, loc, body, "ros_args")?;

        let mut params = s.params.clone();
        if let Some(list) = body.get("param") {
            let fqn = name
                .as_ref()
                .map(|n| join_name(namespace.as_deref().unwrap_or("/"), n));
            self.node_params(f, s, loc, list, "", fqn.as_deref(), &mut params)?;
        }
        let mut remaps = s.remaps.clone();
        if let Some(list) = body.get("remap") {
            for (iloc, m) in list_of_maps(f, loc, "remap", list, FROM_TO_KEYS)? {
                let from = self.topic(f, s, &iloc, m, "from")?;
                let to = self.topic(f, s, &iloc, m, "to")?;
                remaps.push((from, to));
            }
        }
        let mut env = s.env.clone();
        if let Some(list) = body.get("env") {
            for (iloc, m) in list_of_maps(f, loc, "env", list, NAME_VALUE_KEYS)? {
                let n = self.env_name(f, s, &iloc, m)?;
                let v = self.req_str(f, s, &iloc, m, "value")?;
                env.push((n, v));
            }
        }
        let output = self.opt_str(f, s, loc, body, "output")?;
        let cwd = self.opt_str(f, s, loc, body, "cwd")?;
        let on_exit_shutdown = match self.opt_str(f, s, loc, body, "on_exit")? {
            None => false,
            Some(v) if v == "shutdown" => true,
            Some(v) => {
                return Err(Error::invalid(
                    &format!("{}: {loc}.on_exit", f.label),
                    format!("'{v}'"),
                    "shutdown",
                ));
            }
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

    #[allow(clippy::too_many_arguments)]
    fn node_params(
        &mut self,
        f: &FileCtx,
        s: &Scope,
        loc: &str,
        list: &Value,
        prefix: &str,
        fqn: Option<&str>,
        out: &mut Vec<(String, ParamValue)>,
    ) -> Result<()> {
        for (iloc, m) in list_of_maps(f, loc, "param", list, PARAM_KEYS)? {
            let has = |k: &str| m.contains_key(k);
            if has("from") {
                if let Some(other) = ["name", "value", "type", "param"].iter().find(|k| has(k)) {
                    return Err(ferr(
                        f,
                        &iloc,
                        format!(
                            "key 'from' cannot be combined with '{other}' (allowed: from alone)"
                        ),
                    ));
                }
                let file = self.req_str(f, s, &iloc, m, "from")?;
                if !prefix.is_empty() {
                    return Err(ferr(
                        f,
                        &iloc,
                        format!("param from: '{file}' is not allowed inside a nested param list"),
                    ));
                }
                let Some(fqn) = fqn else {
                    return Err(ferr(
                        f,
                        &iloc,
                        format!(
                            "param from: '{file}' needs the node's 'name:' to pick the file's \
                             entries for this node"
                        ),
                    ));
                };
                let path = f.dir.join(&file);
                out.extend(read_params_file(&path, fqn)?);
                continue;
            }
            let local = self.param_name(f, s, &iloc, m)?;
            let full = format!("{prefix}{local}");
            match (m.get("value"), m.get("param")) {
                (Some(v), None) => {
                    let ty = self.opt_str(f, s, &iloc, m, "type")?;
                    let value = self.param_value(f, s, &iloc, &full, v, ty.as_deref())?;
                    out.push((full, value));
                }
                (None, Some(nested)) if !has("type") => {
                    self.node_params(f, s, &iloc, nested, &format!("{full}."), fqn, out)?;
                }
                _ => {
                    return Err(ferr(
                        f,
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
    fn param_value(
        &mut self,
        f: &FileCtx,
        s: &Scope,
        loc: &str,
        name: &str,
        v: &Value,
        ty: Option<&str>,
    ) -> Result<ParamValue> {
        let ty = ty.unwrap_or("yaml");
        let bad = |detail: String| {
            ferr(
                f,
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
                let elem = match ty {
                    "yaml" => "yaml",
                    "list_of_str" => "str",
                    "list_of_bool" => "bool",
                    "list_of_int" => "int",
                    "list_of_float" => "float",
                    other => {
                        return Err(bad(format!(
                            "type '{other}' does not fit a list (allowed: yaml, list_of_str, \
                             list_of_bool, list_of_int, list_of_float)"
                        )));
                    }
                };
                let mut values = Vec::new();
                for item in items {
                    if matches!(item, Value::Sequence(_) | Value::Mapping(_)) {
                        return Err(bad(
                            "nested lists or maps are not parameter values (lists must be flat)"
                                .to_string(),
                        ));
                    }
                    let value = self
                        .param_scalar(f, s, loc, item, elem)
                        .map_err(|e| match e {
                            ScalarError::Fatal(e) => e,
                            ScalarError::Bad(d) => bad(d),
                        })?;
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
            _ => self.param_scalar(f, s, loc, v, ty).map_err(|e| match e {
                ScalarError::Fatal(e) => e,
                ScalarError::Bad(d) => bad(d),
            }),
        }
    }

    fn param_scalar(
        &mut self,
        f: &FileCtx,
        s: &Scope,
        loc: &str,
        v: &Value,
        ty: &str,
    ) -> std::result::Result<ParamValue, ScalarError> {
        let base = match v {
            Value::String(t) => {
                let t = self.subst(f, s, loc, t).map_err(ScalarError::Fatal)?;
                if ty == "str" {
                    return Ok(ParamValue::Str(t));
                }
                parse_value_text(&t).map_err(ScalarError::Bad)?
            }
            Value::Bool(_) | Value::Number(_) if ty == "str" => {
                return Ok(ParamValue::Str(scalar_text(v).unwrap_or_default()));
            }
            other => param_from_yaml(other).map_err(ScalarError::Bad)?,
        };
        let want = |t: &str| ScalarError::Bad(format!("type '{ty}' does not fit a {t}"));
        match (ty, base) {
            ("yaml" | "str", b) => Ok(b),
            ("bool", b @ ParamValue::Bool(_)) | ("int", b @ ParamValue::Int(_)) => Ok(b),
            ("float", ParamValue::Int(i)) => Ok(ParamValue::Double(i as f64)),
            ("float", b @ ParamValue::Double(_)) => Ok(b),
            (_, b) => Err(want(b.type_name())),
        }
    }

    fn param_name(&mut self, f: &FileCtx, s: &Scope, loc: &str, m: &Mapping) -> Result<String> {
        let name = self.req_str(f, s, loc, m, "name")?;
        validate_param_name(&name).map_err(|d| ferr(f, loc, format!("key 'name': {d}")))?;
        Ok(name)
    }

    fn env_name(&mut self, f: &FileCtx, s: &Scope, loc: &str, m: &Mapping) -> Result<String> {
        let name = self.req_str(f, s, loc, m, "name")?;
        if name.is_empty() || name.contains(['=', '\0']) {
            return Err(Error::invalid(
                &format!("{}: {loc}.name", f.label),
                format!("'{name}'"),
                "a non-empty environment variable name without '='",
            ));
        }
        Ok(name)
    }

    fn topic(
        &mut self,
        f: &FileCtx,
        s: &Scope,
        loc: &str,
        m: &Mapping,
        key: &str,
    ) -> Result<String> {
        let t = self.req_str(f, s, loc, m, key)?;
        validate_topic_name(&t).map_err(|e| ferr(f, loc, format!("key '{key}': {e}")))?;
        Ok(t)
    }

    fn shell_words(
        &mut self,
        f: &FileCtx,
        s: &Scope,
        loc: &str,
        body: &Mapping,
        key: &str,
    ) -> Result<Vec<String>> {
        match body.get(key) {
            None | Some(Value::Null) => Ok(Vec::new()),
            Some(Value::Sequence(items)) => {
                let mut out = Vec::new();
                for item in items {
                    out.push(self.str_of(f, s, loc, key, item)?);
                }
                Ok(out)
            }
            Some(v) => {
                let text = self.str_of(f, s, loc, key, v)?;
                shell_split(&text).map_err(|d| {
                    ferr(
                        f,
                        loc,
                        format!("key '{key}' = '{text}': {d} (allowed: shell words)"),
                    )
                })
            }
        }
    }

    /// A key's scalar as a substituted string.
    fn str_of(
        &mut self,
        f: &FileCtx,
        s: &Scope,
        loc: &str,
        key: &str,
        v: &Value,
    ) -> Result<String> {
        let Some(text) = scalar_text(v) else {
            return Err(ferr(
                f,
                loc,
                format!(
                    "key '{key}' = {} must be a string, number or boolean",
                    yaml_text(v)
                ),
            ));
        };
        if matches!(v, Value::String(_)) {
            self.subst(f, s, &format!("{loc}.{key}"), &text)
        } else {
            Ok(text)
        }
    }

    fn opt_str(
        &mut self,
        f: &FileCtx,
        s: &Scope,
        loc: &str,
        m: &Mapping,
        key: &str,
    ) -> Result<Option<String>> {
        match m.get(key) {
            None => Ok(None),
            Some(v) => self.str_of(f, s, loc, key, v).map(Some),
        }
    }

    fn req_str(
        &mut self,
        f: &FileCtx,
        s: &Scope,
        loc: &str,
        m: &Mapping,
        key: &str,
    ) -> Result<String> {
        match m.get(key) {
            Some(v) => self.str_of(f, s, loc, key, v),
            None => Err(ferr(f, loc, format!("missing required key '{key}'"))),
        }
    }
}

/// Why a scalar parameter failed: a substitution error (already complete) or a value problem
/// to be wrapped with the parameter's name.
enum ScalarError {
    Fatal(Error),
    Bad(String),
}

/// A namespace pushed under `pushed`: absolute replaces, relative appends.
fn compose_namespace(f: &FileCtx, loc: &str, pushed: Option<&str>, ns: &str) -> Result<String> {
    let full = if ns.starts_with('/') {
        ns.to_string()
    } else {
        join_name(pushed.unwrap_or("/"), ns)
    };
    validate_namespace(&full).map_err(|e| ferr(f, loc, format!("namespace '{ns}': {e}")))
}

/// POSIX shell word splitting (what `shlex.split` does for launch): whitespace separates,
/// single quotes are literal, double quotes honour `\"`, `\\`, `\$` and `` \` ``.
fn shell_split(text: &str) -> std::result::Result<Vec<String>, String> {
    let mut words = Vec::new();
    let mut word = String::new();
    let mut in_word = false;
    let mut chars = text.chars();
    while let Some(c) = chars.next() {
        match c {
            c if c.is_whitespace() => {
                if in_word {
                    words.push(std::mem::take(&mut word));
                    in_word = false;
                }
            }
            '\'' => {
                in_word = true;
                loop {
                    match chars.next() {
                        Some('\'') => break,
                        Some(c) => word.push(c),
                        None => return Err("unclosed ' quote".to_string()),
                    }
                }
            }
            '"' => {
                in_word = true;
                loop {
                    match chars.next() {
                        Some('"') => break,
                        Some('\\') => match chars.next() {
                            Some(e @ ('"' | '\\' | '$' | '`')) => word.push(e),
                            Some('\n') => {}
                            Some(e) => {
                                word.push('\\');
                                word.push(e);
                            }
                            None => return Err("unclosed \" quote".to_string()),
                        },
                        Some(c) => word.push(c),
                        None => return Err("unclosed \" quote".to_string()),
                    }
                }
            }
            '\\' => {
                in_word = true;
                match chars.next() {
                    Some(e) => word.push(e),
                    None => return Err("trailing backslash".to_string()),
                }
            }
            c => {
                in_word = true;
                word.push(c);
            }
        }
    }
    if in_word {
        words.push(word);
    }
    Ok(words)
}

// ---------------------------------------------------------------------------------------------
// Substitutions

/// A parsed template: literal text and `$(name arg…)`, where each argument is itself a
/// template (quotes group words; substitutions nest).
#[derive(Debug)]
enum Part {
    Text(String),
    Sub(String, Vec<Vec<Part>>),
}

fn parse_template(text: &str) -> std::result::Result<Vec<Part>, String> {
    let chars: Vec<char> = text.chars().collect();
    let mut parts = Vec::new();
    let mut buf = String::new();
    let mut i = 0;
    while i < chars.len() {
        if chars[i] == '$' && chars.get(i + 1) == Some(&'(') {
            if !buf.is_empty() {
                parts.push(Part::Text(std::mem::take(&mut buf)));
            }
            let (p, next) = parse_sub(&chars, i + 2, 1)?;
            parts.push(p);
            i = next;
        } else {
            buf.push(chars[i]);
            i += 1;
        }
    }
    if !buf.is_empty() {
        parts.push(Part::Text(buf));
    }
    Ok(parts)
}

/// Parses a substitution whose `$(` ends just before `i`; returns it and the index after `)`.
fn parse_sub(c: &[char], mut i: usize, depth: usize) -> std::result::Result<(Part, usize), String> {
    if depth > MAX_SUBST_DEPTH {
        return Err(format!("substitutions nest deeper than {MAX_SUBST_DEPTH}"));
    }
    while i < c.len() && c[i].is_whitespace() {
        i += 1;
    }
    let mut name = String::new();
    while i < c.len() && (c[i].is_ascii_alphanumeric() || c[i] == '-' || c[i] == '_') {
        name.push(c[i]);
        i += 1;
    }
    if name.is_empty() {
        return Err("expected a substitution name after '$('".to_string());
    }
    let mut args = Vec::new();
    loop {
        let start = i;
        while i < c.len() && c[i].is_whitespace() {
            i += 1;
        }
        match c.get(i) {
            None => return Err(format!("unclosed '$({name}': missing ')'")),
            Some(')') => return Ok((Part::Sub(name, args), i + 1)),
            Some(_) if i == start => {
                return Err(format!(
                    "expected a space or ')' after '$({name}', got '{}'",
                    c[i]
                ));
            }
            Some(_) => {
                let (arg, next) = parse_arg(c, i, depth)?;
                args.push(arg);
                i = next;
            }
        }
    }
}

fn parse_arg(
    c: &[char],
    mut i: usize,
    depth: usize,
) -> std::result::Result<(Vec<Part>, usize), String> {
    let mut parts = Vec::new();
    let mut buf = String::new();
    let flush = |buf: &mut String, parts: &mut Vec<Part>| {
        if !buf.is_empty() {
            parts.push(Part::Text(std::mem::take(buf)));
        }
    };
    while i < c.len() {
        let ch = c[i];
        if ch.is_whitespace() || ch == ')' {
            break;
        }
        if ch == '$' && c.get(i + 1) == Some(&'(') {
            flush(&mut buf, &mut parts);
            let (p, next) = parse_sub(c, i + 2, depth + 1)?;
            parts.push(p);
            i = next;
            continue;
        }
        if ch == '\'' || ch == '"' {
            i += 1;
            loop {
                match c.get(i) {
                    None => return Err(format!("unclosed {ch} quote in a substitution argument")),
                    Some(&q) if q == ch => {
                        i += 1;
                        break;
                    }
                    Some('$') if c.get(i + 1) == Some(&'(') => {
                        flush(&mut buf, &mut parts);
                        let (p, next) = parse_sub(c, i + 2, depth + 1)?;
                        parts.push(p);
                        i = next;
                    }
                    Some(&o) => {
                        buf.push(o);
                        i += 1;
                    }
                }
            }
            continue;
        }
        buf.push(ch);
        i += 1;
    }
    flush(&mut buf, &mut parts);
    Ok((parts, i))
}

/// Bounds the recursion of the substitution and `$(eval)` parsers on hostile input.
const MAX_SUBST_DEPTH: usize = 64;

static ANON_COUNTER: AtomicUsize = AtomicUsize::new(0);

impl Loader<'_> {
    /// Expands every `$(…)` in `text`.
    fn subst(&mut self, f: &FileCtx, s: &Scope, loc: &str, text: &str) -> Result<String> {
        if !text.contains("$(") {
            return Ok(text.to_string());
        }
        let parts = parse_template(text)
            .map_err(|d| ferr(f, loc, format!("substitution in '{text}': {d}")))?;
        let mut out = String::new();
        for p in &parts {
            out.push_str(&self.eval_part(f, s, loc, p)?);
        }
        Ok(out)
    }

    fn eval_part(&mut self, f: &FileCtx, s: &Scope, loc: &str, p: &Part) -> Result<String> {
        let (name, args) = match p {
            Part::Text(t) => return Ok(t.clone()),
            Part::Sub(name, args) => (name, args),
        };
        let mut vals = Vec::new();
        for a in args {
            let mut v = String::new();
            for q in a {
                v.push_str(&self.eval_part(f, s, loc, q)?);
            }
            vals.push(v);
        }
        let shown = format!(
            "$({name}{})",
            vals.iter().map(|v| format!(" {v}")).collect::<String>()
        );
        let err = |d: String| ferr(f, loc, format!("{shown}: {d}"));
        let count = |lo: usize, hi: usize| {
            if vals.len() < lo || vals.len() > hi {
                let want = if lo == hi {
                    format!("{lo}")
                } else if hi == usize::MAX {
                    format!("at least {lo}")
                } else {
                    format!("{lo} to {hi}")
                };
                Err(err(format!("takes {want} argument(s), got {}", vals.len())))
            } else {
                Ok(())
            }
        };
        let boolean = |v: &str| {
            parse_bool(v).ok_or_else(|| {
                err(format!(
                    "'{v}' is not a boolean (allowed: true, false, 1, 0)"
                ))
            })
        };
        match name.as_str() {
            "var" => {
                count(1, 1)?;
                s.vars.get(&vals[0]).cloned().ok_or_else(|| {
                    let known: Vec<&str> = s.vars.keys().map(String::as_str).collect();
                    err(format!(
                        "undefined launch argument or variable '{}' (defined: {})",
                        vals[0],
                        if known.is_empty() {
                            "none".to_string()
                        } else {
                            known.join(", ")
                        }
                    ))
                })
            }
            "env" => {
                count(1, 2)?;
                let scoped = s
                    .env
                    .iter()
                    .rev()
                    .find(|(k, _)| *k == vals[0])
                    .map(|(_, v)| v.clone());
                match scoped.or_else(|| (self.env)(&vals[0])) {
                    Some(v) => Ok(v),
                    None => vals.get(1).cloned().ok_or_else(|| {
                        err(format!(
                            "environment variable '{}' is not set (give a default: $(env {} DEFAULT))",
                            vals[0], vals[0]
                        ))
                    }),
                }
            }
            "dirname" => {
                count(0, 0)?;
                Ok(f.dir.display().to_string())
            }
            "filename" => {
                count(0, 0)?;
                match &f.path {
                    Some(p) => Ok(p.display().to_string()),
                    None => Err(err(
                        "only available in a launch file, not launch text".to_string()
                    )),
                }
            }
            "anon" => {
                count(1, 1)?;
                let base = vals[0].clone();
                Ok(self
                    .anon
                    .entry(base.clone())
                    .or_insert_with(|| {
                        let n = ANON_COUNTER.fetch_add(1, Ordering::Relaxed);
                        format!("{base}_{}_{n}", std::process::id())
                    })
                    .clone())
            }
            "not" => {
                count(1, 1)?;
                Ok(bool_text(!boolean(&vals[0])?))
            }
            "and" | "or" | "all" | "any" => {
                if name == "and" || name == "or" {
                    count(2, 2)?;
                } else {
                    count(1, usize::MAX)?;
                }
                let mut bools = Vec::new();
                for v in &vals {
                    bools.push(boolean(v)?);
                }
                Ok(bool_text(if name == "and" || name == "all" {
                    bools.iter().all(|b| *b)
                } else {
                    bools.iter().any(|b| *b)
                }))
            }
            "equals" | "not-equals" => {
                count(2, 2)?;
                let eq = loose_equals(&vals[0], &vals[1]);
                Ok(bool_text(if name == "equals" { eq } else { !eq }))
            }
            "eval" => {
                count(1, usize::MAX)?;
                let expr = vals.join(" ");
                eval_expr(&expr).ok_or_else(|| {
                    ferr(
                        f,
                        loc,
                        format!(
                            "eval not supported: '{expr}' (allowed: literals, comparisons ==, !=, \
                             <, <=, >, >= and and/or/not)"
                        ),
                    )
                })
            }
            "find-pkg-share" => {
                count(1, 1)?;
                match (self.env)("SWRC_SHARE").filter(|v| !v.is_empty()) {
                    Some(v) => Ok(v),
                    None => std::env::current_dir()
                        .map(|d| d.display().to_string())
                        .map_err(|e| err(format!("no SWRC_SHARE and no current directory: {e}"))),
                }
            }
            other => Err(err(format!(
                "unknown substitution '{other}' (allowed: {SUBSTITUTIONS})"
            ))),
        }
    }
}

/// `$(equals)`: numbers compare as numbers, booleans as booleans, the rest as text.
fn loose_equals(a: &str, b: &str) -> bool {
    let (ta, tb) = (a.trim(), b.trim());
    if let (Ok(x), Ok(y)) = (ta.parse::<f64>(), tb.parse::<f64>()) {
        return x == y;
    }
    let word = |s: &str| match s.to_ascii_lowercase().as_str() {
        "true" => Some(true),
        "false" => Some(false),
        _ => None,
    };
    if let (Some(x), Some(y)) = (word(ta), word(tb)) {
        return x == y;
    }
    a == b
}

// ---------------------------------------------------------------------------------------------
// $(eval): literals, comparisons and boolean operators only

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Num(f64, String),
    Str(String),
    Bool(bool),
    And,
    Or,
    Not,
    Op(&'static str),
    LParen,
    RParen,
}

#[derive(Debug, Clone, PartialEq)]
enum Ev {
    Num(f64, String),
    Str(String),
    Bool(bool),
}

fn tokenize(e: &str) -> Option<Vec<Tok>> {
    let c: Vec<char> = e.chars().collect();
    let mut toks: Vec<Tok> = Vec::new();
    let mut i = 0;
    while i < c.len() {
        let ch = c[i];
        let operand_expected = matches!(
            toks.last(),
            None | Some(Tok::Op(_) | Tok::And | Tok::Or | Tok::Not | Tok::LParen)
        );
        if ch.is_whitespace() {
            i += 1;
        } else if ch == '(' {
            toks.push(Tok::LParen);
            i += 1;
        } else if ch == ')' {
            toks.push(Tok::RParen);
            i += 1;
        } else if ch == '\'' || ch == '"' {
            let end = c[i + 1..].iter().position(|&q| q == ch)? + i + 1;
            toks.push(Tok::Str(c[i + 1..end].iter().collect()));
            i = end + 1;
        } else if ch.is_ascii_digit()
            || (ch == '.' && c.get(i + 1).is_some_and(char::is_ascii_digit))
            || (ch == '-'
                && operand_expected
                && c.get(i + 1)
                    .is_some_and(|d| d.is_ascii_digit() || *d == '.'))
        {
            let start = i;
            i += 1;
            while i < c.len()
                && (c[i].is_ascii_alphanumeric()
                    || c[i] == '.'
                    || ((c[i] == '-' || c[i] == '+') && matches!(c[i - 1], 'e' | 'E')))
            {
                i += 1;
            }
            let raw: String = c[start..i].iter().collect();
            toks.push(Tok::Num(raw.parse().ok()?, raw));
        } else if ch.is_alphabetic() || ch == '_' {
            let start = i;
            while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_') {
                i += 1;
            }
            let word: String = c[start..i].iter().collect();
            toks.push(match word.as_str() {
                "True" | "true" => Tok::Bool(true),
                "False" | "false" => Tok::Bool(false),
                "and" => Tok::And,
                "or" => Tok::Or,
                "not" => Tok::Not,
                _ => return None,
            });
        } else {
            let two: String = c[i..(i + 2).min(c.len())].iter().collect();
            let op = match two.as_str() {
                "==" => "==",
                "!=" => "!=",
                "<=" => "<=",
                ">=" => ">=",
                _ => match ch {
                    '<' => "<",
                    '>' => ">",
                    _ => return None,
                },
            };
            i += op.len();
            toks.push(Tok::Op(op));
        }
    }
    Some(toks)
}

struct ExprParser {
    toks: Vec<Tok>,
    pos: usize,
}

impl ExprParser {
    fn peek(&self) -> Option<&Tok> {
        self.toks.get(self.pos)
    }

    fn or(&mut self) -> Option<Ev> {
        let mut left = self.and()?;
        while self.peek() == Some(&Tok::Or) {
            self.pos += 1;
            let right = self.and()?;
            left = match (left, right) {
                (Ev::Bool(a), Ev::Bool(b)) => Ev::Bool(a || b),
                _ => return None,
            };
        }
        Some(left)
    }

    fn and(&mut self) -> Option<Ev> {
        let mut left = self.not()?;
        while self.peek() == Some(&Tok::And) {
            self.pos += 1;
            let right = self.not()?;
            left = match (left, right) {
                (Ev::Bool(a), Ev::Bool(b)) => Ev::Bool(a && b),
                _ => return None,
            };
        }
        Some(left)
    }

    fn not(&mut self) -> Option<Ev> {
        if self.peek() == Some(&Tok::Not) {
            self.pos += 1;
            return match self.not()? {
                Ev::Bool(b) => Some(Ev::Bool(!b)),
                _ => None,
            };
        }
        self.comparison()
    }

    fn comparison(&mut self) -> Option<Ev> {
        let left = self.primary()?;
        let Some(Tok::Op(op)) = self.peek().cloned() else {
            return Some(left);
        };
        self.pos += 1;
        let right = self.primary()?;
        let ord = match (&left, &right) {
            (Ev::Num(a, _), Ev::Num(b, _)) => a.partial_cmp(b),
            (Ev::Str(a), Ev::Str(b)) => Some(a.cmp(b)),
            (Ev::Bool(a), Ev::Bool(b)) => Some(a.cmp(b)),
            _ => {
                return match op {
                    "==" => Some(Ev::Bool(false)),
                    "!=" => Some(Ev::Bool(true)),
                    _ => None,
                };
            }
        };
        use std::cmp::Ordering::*;
        Some(Ev::Bool(match op {
            "==" => ord == Some(Equal),
            "!=" => ord != Some(Equal),
            "<" => ord == Some(Less),
            "<=" => matches!(ord, Some(Less | Equal)),
            ">" => ord == Some(Greater),
            _ => matches!(ord, Some(Greater | Equal)),
        }))
    }

    fn primary(&mut self) -> Option<Ev> {
        let tok = self.peek()?.clone();
        self.pos += 1;
        match tok {
            Tok::Num(x, raw) => Some(Ev::Num(x, raw)),
            Tok::Str(s) => Some(Ev::Str(s)),
            Tok::Bool(b) => Some(Ev::Bool(b)),
            Tok::LParen => {
                let v = self.or()?;
                (self.peek() == Some(&Tok::RParen)).then(|| {
                    self.pos += 1;
                    v
                })
            }
            _ => None,
        }
    }
}

/// Evaluates a `$(eval)` expression; `None` if it is outside the supported subset.
fn eval_expr(expr: &str) -> Option<String> {
    let toks = tokenize(expr)?;
    if toks.is_empty() {
        return None;
    }
    let nesting = toks
        .iter()
        .filter(|t| matches!(t, Tok::LParen | Tok::Not))
        .count();
    if nesting > MAX_SUBST_DEPTH {
        return None;
    }
    let mut p = ExprParser { toks, pos: 0 };
    let v = p.or()?;
    if p.pos != p.toks.len() {
        return None;
    }
    Some(match v {
        Ev::Bool(b) => bool_text(b),
        Ev::Num(_, raw) => raw,
        Ev::Str(s) => s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros::args::split_ros_args;

    fn no_env(_: &str) -> Option<String> {
        None
    }

    fn parse(text: &str) -> Result<LaunchPlan> {
        parse_impl(text, None, Path::new("/base"), &[], &no_env)
    }

    fn parse_with(text: &str, overrides: &[(&str, &str)]) -> Result<LaunchPlan> {
        let o: Vec<(String, String)> = overrides
            .iter()
            .map(|(a, b)| (a.to_string(), b.to_string()))
            .collect();
        parse_impl(text, None, Path::new("/base"), &o, &no_env)
    }

    fn err_of(text: &str) -> String {
        parse(text).unwrap_err().to_string()
    }

    fn assert_err(text: &str, needles: &[&str]) {
        let e = err_of(text);
        for n in needles {
            assert!(e.contains(n), "'{e}' lacks '{n}'\n{text}");
        }
    }

    fn strings(items: &[&str]) -> Vec<String> {
        items.iter().map(|s| s.to_string()).collect()
    }

    /// A fresh directory under the system temp dir, removed on drop.
    struct TempDir(PathBuf);
    impl TempDir {
        fn new(tag: &str) -> Self {
            static N: AtomicUsize = AtomicUsize::new(0);
            let p = std::env::temp_dir().join(format!(
                "swrc-launch-test-{}-{}-{tag}",
                std::process::id(),
                N.fetch_add(1, Ordering::Relaxed)
            ));
            std::fs::create_dir_all(&p).unwrap();
            TempDir(p)
        }
        fn write(&self, name: &str, text: &str) -> PathBuf {
            let p = self.0.join(name);
            if let Some(d) = p.parent() {
                std::fs::create_dir_all(d).unwrap();
            }
            std::fs::write(&p, text).unwrap();
            p
        }
    }
    impl Drop for TempDir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    const EXAMPLE: &str = r#"
launch:
- arg: {name: device_ns, default: "/spinwave", description: "namespace", choice: [{value: "/spinwave"}, {value: "/lab"}]}
- let: {name: log_dir, value: "$(env HOME)/runs"}
- group:
    scoped: true
    children:
    - push_ros_namespace: {namespace: "$(var device_ns)"}
    - set_parameter: {name: use_sim_time, value: false}
    - set_remap: {from: "input", to: "/drive/current"}
    - node:
        pkg: spinwave_device
        exec: device_node
        name: device
        args: "--seed 42 --log '$(var log_dir)/device.txt'"
        output: screen
        respawn: false
        sigterm_timeout: 5
        param:
        - {name: n_contacts, value: 4}
        - {name: leak_rate, value: 0.3, type: float}
        - {name: solver, param: [{name: dt, value: 1.0e-12}, {name: method, value: rk45}]}
        - {name: seed_text, value: "5"}
        remap:
        - {from: "m_x", to: "/spinwave/readout/m_x"}
- node: {exec: readout_node, name: readout, namespace: "$(var device_ns)", on_exit: shutdown}
"#;

    fn example_env(name: &str) -> Option<String> {
        (name == "HOME").then(|| "/home/op".to_string())
    }

    #[test]
    fn findings_example_gives_the_exact_argv() {
        let plan = parse_impl(EXAMPLE, None, Path::new("/base"), &[], &example_env).unwrap();
        assert_eq!(plan.nodes.len(), 2);
        let device = &plan.nodes[0];
        assert_eq!(device.pkg.as_deref(), Some("spinwave_device"));
        assert_eq!(device.exec, "device_node");
        assert_eq!(device.output.as_deref(), Some("screen"));
        assert!(!device.on_exit_shutdown);
        assert_eq!(
            device.argv(),
            strings(&[
                "--seed",
                "42",
                "--log",
                "/home/op/runs/device.txt",
                "--ros-args",
                "-r",
                "__node:=device",
                "-r",
                "__ns:=/spinwave",
                "-p",
                "use_sim_time:=false",
                "-p",
                "n_contacts:=4",
                "-p",
                "leak_rate:=0.3",
                "-p",
                "solver.dt:=1e-12",
                "-p",
                "solver.method:=rk45",
                "-p",
                "seed_text:=5",
                "-r",
                "input:=/drive/current",
                "-r",
                "m_x:=/spinwave/readout/m_x",
            ])
        );
        let readout = &plan.nodes[1];
        assert_eq!(
            readout.argv(),
            strings(&[
                "--ros-args",
                "-r",
                "__node:=readout",
                "-r",
                "__ns:=/spinwave"
            ])
        );
        assert!(readout.on_exit_shutdown);
        assert!(readout.params.is_empty() && readout.remaps.is_empty());
    }

    #[test]
    fn argv_round_trips_through_the_ros_args_parser() {
        let plan = parse_impl(EXAMPLE, None, Path::new("/base"), &[], &example_env).unwrap();
        let device = &plan.nodes[0];
        let (rest, ros) = split_ros_args(&device.argv()).unwrap();
        assert_eq!(rest, device.args);
        assert_eq!(ros.node_name, device.name);
        assert_eq!(ros.namespace, device.namespace);
        assert_eq!(ros.params, device.params);
        assert_eq!(ros.remaps, device.remaps);
        assert_eq!(ros.param("seed_text"), Some(&ParamValue::Int(5)));
        assert_eq!(
            ros.resolve_topic("/", "device", "input").unwrap(),
            "/drive/current"
        );
    }

    #[test]
    fn arg_overrides_and_choices() {
        let o = vec![("device_ns".to_string(), "/lab".to_string())];
        let plan = parse_impl(EXAMPLE, None, Path::new("/b"), &o, &example_env).unwrap();
        assert_eq!(plan.nodes[0].namespace.as_deref(), Some("/lab"));
        assert_eq!(plan.nodes[1].namespace.as_deref(), Some("/lab"));

        let o = vec![("device_ns".to_string(), "/elsewhere".to_string())];
        let e = parse_impl(EXAMPLE, None, Path::new("/b"), &o, &example_env)
            .unwrap_err()
            .to_string();
        for n in ["device_ns", "/elsewhere", "/spinwave, /lab"] {
            assert!(e.contains(n), "{e}");
        }

        let o = vec![("devce_ns".to_string(), "/lab".to_string())];
        let e = parse_impl(EXAMPLE, None, Path::new("/b"), &o, &example_env)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("devce_ns:=/lab") && e.contains("declared arguments: device_ns"),
            "{e}"
        );

        let e = parse_with("launch:\n- log: {message: hi}\n", &[("x", "1")])
            .unwrap_err()
            .to_string();
        assert!(e.contains("x:=1") && e.contains("declares no arg"), "{e}");

        // A required argument.
        let text = "launch:\n- arg: {name: topic}\n- node: {exec: n, args: \"$(var topic)\"}\n";
        assert_err(text, &["'topic'", "no default", "topic:=VALUE"]);
        let plan = parse_with(text, &[("topic", "/t")]).unwrap();
        assert_eq!(plan.nodes[0].args, strings(&["/t"]));
        // An argument declared only under a false condition may still be overridden.
        let text = "launch:\n- arg: {name: a, default: x, if: 'false'}\n";
        assert!(parse_with(text, &[("a", "y")]).is_ok());
        // Descriptions are not substituted, but must be text.
        assert!(
            parse("launch:\n- arg: {name: a, default: x, description: \"$(var nope)\"}\n").is_ok()
        );
        assert_err(
            "launch:\n- arg: {name: a, default: x, description: [d]}\n",
            &["'description'", "[d]"],
        );
        // Native YAML defaults become text.
        let plan = parse("launch:\n- arg: {name: n, default: 3}\n- arg: {name: b, default: true}\n- node: {exec: e, args: \"$(var n) $(var b)\"}\n").unwrap();
        assert_eq!(plan.nodes[0].args, strings(&["3", "true"]));
    }

    #[test]
    fn parse_override_forms() {
        assert_eq!(
            parse_override("a:=b:=c").unwrap(),
            ("a".to_string(), "b:=c".to_string())
        );
        assert_eq!(
            parse_override("a:=").unwrap(),
            ("a".to_string(), String::new())
        );
        for bad in ["a=b", ":=b", "a b:=c", "plain"] {
            let e = parse_override(bad).unwrap_err().to_string();
            assert!(e.contains(bad) && e.contains("NAME:=VALUE"), "{e}");
        }
    }

    #[test]
    fn groups_scope_everything_they_set() {
        let text = r#"
launch:
- let: {name: who, value: outer}
- group:
    children:
    - let: {name: who, value: inner}
    - arg: {name: extra, default: x}
    - push_ros_namespace: {namespace: ns1}
    - set_remap: {from: a, to: b}
    - set_parameter: {name: p, value: 1}
    - set_env: {name: E, value: "1"}
    - node: {exec: in_group, args: "$(var who) $(var extra) $(env E)"}
- node: {exec: after, args: "$(var who)"}
- group:
    scoped: false
    children:
    - let: {name: who, value: leaked}
    - push-ros-namespace: {namespace: /open}
- node: {exec: last, args: "$(var who)"}
"#;
        let plan = parse(text).unwrap();
        let [inside, after, last] = &plan.nodes[..] else {
            panic!("{plan:?}")
        };
        assert_eq!(inside.args, strings(&["inner", "x", "1"]));
        assert_eq!(inside.namespace.as_deref(), Some("/ns1"));
        assert_eq!(inside.remaps, vec![("a".to_string(), "b".to_string())]);
        assert_eq!(inside.params, vec![("p".to_string(), ParamValue::Int(1))]);
        assert_eq!(inside.env, vec![("E".to_string(), "1".to_string())]);
        assert_eq!(after.args, strings(&["outer"]));
        assert_eq!(after.namespace, None);
        assert!(after.remaps.is_empty() && after.params.is_empty() && after.env.is_empty());
        assert_eq!(last.args, strings(&["leaked"]));
        assert_eq!(last.namespace.as_deref(), Some("/open"));
        assert_err(
            "launch:\n- group: {children: [{node: {exec: x, args: \"$(var extra)\"}}]}\n- node: {exec: y, args: \"$(var extra)\"}\n",
            &["'extra'", "undefined"],
        );
    }

    #[test]
    fn group_forwarding_and_keep() {
        let text = r#"
launch:
- let: {name: a, value: "1"}
- let: {name: b, value: "2"}
- group:
    forwarding: false
    keep: [{name: a, value: "$(var a)"}]
    children:
    - node: {exec: n, args: "$(var a)"}
"#;
        assert_eq!(parse(text).unwrap().nodes[0].args, strings(&["1"]));
        assert_err(
            &text.replace("$(var a)\"}\n", "$(var b)\"}\n"),
            &["'b'", "undefined"],
        );
        assert_err(
            "launch:\n- group: {scoped: false, forwarding: false, children: []}\n",
            &["forwarding: false", "scoped: true"],
        );
    }

    #[test]
    fn namespaces_compose() {
        let text = r#"
launch:
- push_ros_namespace: {namespace: a}
- push_ros_namespace: {namespace: b/}
- node: {exec: n1}
- node: {exec: n2, namespace: dev}
- node: {exec: n3, namespace: /abs/}
- node: {exec: n4, namespace: ""}
- push_ros_namespace: {namespace: /root}
- node: {exec: n5}
"#;
        let ns: Vec<Option<String>> = parse(text)
            .unwrap()
            .nodes
            .into_iter()
            .map(|n| n.namespace)
            .collect();
        let want = ["/a/b", "/a/b/dev", "/abs", "/a/b", "/root"];
        assert_eq!(
            ns,
            want.iter().map(|s| Some(s.to_string())).collect::<Vec<_>>()
        );
        assert_eq!(
            parse("launch:\n- node: {exec: n}\n").unwrap().nodes[0].namespace,
            None
        );
        assert_err(
            "launch:\n- push_ros_namespace: {namespace: 'a b'}\n",
            &["namespace 'a b'"],
        );
        assert_err("launch:\n- node: {exec: n, namespace: '1x'}\n", &["'1x'"]);
    }

    #[test]
    fn include_passes_args_and_appends_nodes() {
        let dir = TempDir::new("include");
        dir.write(
            "sub/logger.launch.yaml",
            r#"
launch:
- arg: {name: topic}
- arg: {name: level, default: info}
- let: {name: only_here, value: "x"}
- node:
    exec: logger
    name: "logger"
    args: "--topic $(var topic) --level $(var level) --dir $(dirname) --self $(filename)"
    param: [{from: "params.yaml"}]
- include: {file: "leaf.launch.yaml", if: "$(equals $(var level) debug)"}
"#,
        );
        dir.write(
            "sub/params.yaml",
            "/**:\n  ros__parameters:\n    depth: 10\n/other:\n  ros__parameters:\n    depth: 1\n",
        );
        dir.write("sub/leaf.launch.yaml", "launch:\n- node: {exec: leaf}\n");
        let main = dir.write(
            "main.launch.yaml",
            r#"
launch:
- node: {exec: first}
- include:
    file: "$(dirname)/sub/logger.launch.yaml"
    arg: [{name: topic, value: /spinwave/readout}]
- include:
    file: "sub/logger.launch.yaml"
    arg: [{name: topic, value: /t2}, {name: level, value: debug}]
- node: {exec: last, args: "$(var only_here)"}
"#,
        );
        let e = load_launch_file(&main, &[]).unwrap_err().to_string();
        assert!(e.contains("'only_here'") && e.contains("undefined"), "{e}");

        let main2 = dir.write(
            "main2.launch.yaml",
            &std::fs::read_to_string(&main)
                .unwrap()
                .replace("args: \"$(var only_here)\"", "args: \"$(filename)\""),
        );
        let plan = load_launch_file(&main2, &[]).unwrap();
        let execs: Vec<&str> = plan.nodes.iter().map(|n| n.exec.as_str()).collect();
        assert_eq!(execs, ["first", "logger", "logger", "leaf", "last"]);
        let sub = dir.0.join("sub");
        let sub_file = sub.join("logger.launch.yaml");
        assert_eq!(
            plan.nodes[1].args,
            strings(&[
                "--topic",
                "/spinwave/readout",
                "--level",
                "info",
                "--dir",
                &sub.display().to_string(),
                "--self",
                &sub_file.display().to_string(),
            ])
        );
        assert_eq!(plan.nodes[2].args[1], "/t2");
        assert_eq!(plan.nodes[2].args[3], "debug");
        assert_eq!(
            plan.nodes[1].params,
            vec![("depth".to_string(), ParamValue::Int(10))]
        );
        assert_eq!(plan.nodes[4].args, strings(&[&main2.display().to_string()]));

        // An override may name an arg declared only in an included file.
        let o = vec![("level".to_string(), "warn".to_string())];
        let plan = load_launch_file(&main2, &o).unwrap();
        assert_eq!(plan.nodes[1].args[3], "warn");

        let missing = dir.write(
            "missing.launch.yaml",
            "launch:\n- include: {file: nope.yaml}\n",
        );
        let e = load_launch_file(&missing, &[]).unwrap_err().to_string();
        assert!(e.contains("nope.yaml") && e.contains("include"), "{e}");

        let cycle = dir.write(
            "cycle.launch.yaml",
            "launch:\n- include: {file: cycle.launch.yaml}\n",
        );
        let e = load_launch_file(&cycle, &[]).unwrap_err().to_string();
        assert!(
            e.contains("cycle.launch.yaml") && e.contains("deeper than 32"),
            "{e}"
        );

        let bad = dir.write(
            "bad.launch.yaml",
            "launch:\n- include: {file: sub/params.yaml}\n",
        );
        let e = load_launch_file(&bad, &[]).unwrap_err().to_string();
        assert!(e.contains("params.yaml") && e.contains("launch:"), "{e}");

        let e = load_launch_file(&dir.0.join("absent.yaml"), &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("absent.yaml"), "{e}");
    }

    #[test]
    fn conditions() {
        let text = r#"
launch:
- arg: {name: on, default: "true"}
- node: {exec: a, if: "$(var on)"}
- node: {exec: b, unless: "$(var on)"}
- node: {exec: c, if: true}
- node: {exec: d, if: "0"}
- node: {exec: e, unless: "0"}
- node: {exec: f, if: "$(not $(var on))"}
- node: {exec: g, if: "$(and $(var on) 1)"}
- node: {exec: h, if: "$(or false $(var on))"}
- node: {exec: i, if: "$(equals $(var on) True)"}
- node: {exec: j, if: "$(not-equals 1 1.0)"}
- node: {exec: k, if: "$(eval '$(var on) == true')"}
- node: {exec: l, if: "$(eval \"'$(var on)' == 'true' and 2 > 1\")"}
- node: {exec: m, if: "$(eval '0.5 >= 1e-3')"}
- node: {exec: n, if: "$(all 1 true TRUE)"}
- node: {exec: o, if: "$(any 0 false)"}
- group: {if: "False", children: [{node: {exec: p}}]}
"#;
        let run = |ov: &[(&str, &str)]| -> Vec<String> {
            parse_with(text, ov)
                .unwrap()
                .nodes
                .into_iter()
                .map(|n| n.exec)
                .collect()
        };
        assert_eq!(
            run(&[]),
            strings(&["a", "c", "e", "g", "h", "i", "k", "l", "m", "n"])
        );
        assert_eq!(
            run(&[("on", "0")]),
            strings(&["b", "c", "e", "f", "m", "n"])
        );
        assert_err(
            "launch:\n- node: {exec: a, if: maybe}\n",
            &[".if", "'maybe'", "true, false, 1 or 0"],
        );
        assert_err(
            "launch:\n- node: {exec: a, unless: '2'}\n",
            &[".unless", "'2'"],
        );
        assert_err(
            "launch:\n- node: {exec: a, if: 'true', unless: 'false'}\n",
            &["'if'", "'unless'", "one of them"],
        );
        assert_err(
            "launch:\n- node: {exec: a, if: '$(not maybe)'}\n",
            &["$(not maybe)", "'maybe'", "boolean"],
        );
    }

    #[test]
    fn substitutions() {
        let env = |k: &str| match k {
            "HOME" => Some("/home/op".to_string()),
            "SWRC_SHARE" => Some("/opt/swrc".to_string()),
            "RUN" => Some("r7".to_string()),
            _ => None,
        };
        let text = r#"
launch:
- let: {name: y, value: RUN}
- let: {name: missing, value: NOPE}
- set_env: {name: SCOPED, value: "from-set-env"}
- node:
    exec: n
    name: "$(anon worker)"
    args: >-
      $(env HOME) $(env NOPE fallback) $(env $(var y)) $(env $(var missing) 'two words')
      $(env SCOPED) $(dirname) $(find-pkg-share spinwave_bringup)/launch
      $(eval 42) $(eval "'abc'") pre$(var y)post
- node: {exec: m, name: "$(anon worker)", args: "$(anon other)"}
"#;
        let plan = parse_impl(text, None, Path::new("/base"), &[], &env).unwrap();
        let n = &plan.nodes[0];
        assert_eq!(
            n.args,
            strings(&[
                "/home/op",
                "fallback",
                "r7",
                "two",
                "words",
                "from-set-env",
                "/base",
                "/opt/swrc/launch",
                "42",
                "abc",
                "preRUNpost",
            ])
        );
        let anon = n.name.clone().unwrap();
        assert!(anon.starts_with("worker_"), "{anon}");
        // The same anon name within one launch is the same name; another base differs.
        assert_eq!(plan.nodes[1].name.as_deref(), Some(anon.as_str()));
        assert!(plan.nodes[1].args[0].starts_with("other_"));
        assert_ne!(plan.nodes[1].args[0], anon);

        // find-pkg-share falls back to the current directory.
        let plan = parse("launch:\n- node: {exec: \"$(find-pkg-share x)/bin\"}\n").unwrap();
        let cwd = std::env::current_dir().unwrap();
        assert_eq!(plan.nodes[0].exec, format!("{}/bin", cwd.display()));

        for (text, needles) in [
            ("$(var nope)", vec!["$(var nope)", "'nope'", "undefined"]),
            ("$(env NOPE_UNSET_VAR)", vec!["NOPE_UNSET_VAR", "not set"]),
            ("$(filename)", vec!["$(filename)", "launch text"]),
            ("$(bogus a)", vec!["'bogus'", "var, env"]),
            ("$(var a b)", vec!["$(var a b)", "takes 1 argument"]),
            ("$(var x", vec!["$(var x", "unclosed"]),
            ("$( )", vec!["substitution name"]),
            ("$(var 'x)", vec!["unclosed ' quote"]),
            ("$(eval 1 + 2)", vec!["eval not supported: '1 + 2'"]),
            ("$(eval 'abc')", vec!["eval not supported: 'abc'"]),
            ("$(eval __import__('os'))", vec!["eval not supported"]),
            ("$(eval 'a' < 1)", vec!["eval not supported"]),
            ("$(eval not 5)", vec!["eval not supported"]),
            ("$(and true)", vec!["takes 2 argument"]),
            ("$(not ".repeat(100).as_str(), vec!["deeper than 64"]),
        ] {
            let yaml = format!("launch:\n- node: {{exec: n, args: \"{text}\"}}\n");
            let e = err_of(&yaml);
            for n in needles {
                assert!(e.contains(n), "{text}: '{e}' lacks '{n}'");
            }
            assert!(e.contains("launch[0].node.args"), "{e}");
        }
    }

    #[test]
    fn eval_subset() {
        let cases = [
            ("1 == 1", "true"),
            ("1 == 1.0", "true"),
            ("'a' != 'b'", "true"),
            ("2 < 1", "false"),
            ("-1 < 0", "true"),
            ("True and not False", "true"),
            ("(1 > 2) or (3 >= 3)", "true"),
            ("'x' == 1", "false"),
            ("3.5", "3.5"),
            ("'text'", "text"),
            ("false", "false"),
        ];
        for (e, want) in cases {
            assert_eq!(eval_expr(e).as_deref(), Some(want), "{e}");
        }
        for e in [
            "",
            "1 +",
            "x",
            "(1 == 1",
            "1 == 1 == 1",
            "'a' and True",
            "1 2",
        ] {
            assert_eq!(eval_expr(e), None, "{e}");
        }
    }

    #[test]
    fn parameter_values() {
        let dir = TempDir::new("params");
        dir.write(
            "dev.yaml",
            "/spinwave/device:\n  ros__parameters:\n    from_file: 1\n    solver: {tol: 1.0e-6}\n/**/other:\n  ros__parameters:\n    no: 1\n",
        );
        let text = format!(
            r#"
launch:
- arg: {{name: k, default: "7"}}
- node:
    exec: d
    name: device
    namespace: /spinwave
    param:
    - {{name: a, value: "$(var k)"}}
    - {{name: b, value: "$(var k)", type: str}}
    - {{name: c, value: 2, type: float}}
    - {{name: d, value: [1, 2]}}
    - {{name: e, value: [1, 2.5]}}
    - {{name: f, value: ["$(var k)", "8"]}}
    - {{name: g, value: ["$(var k)", x], type: list_of_str}}
    - {{name: h, value: "[true, false]"}}
    - {{name: i, value: 1e-10}}
    - {{name: j, value: "1e-10"}}
    - {{name: k, value: yes}}
    - {{name: l, value: 3, type: str}}
    - {{name: m, param: [{{name: n, param: [{{name: o, value: deep}}]}}]}}
    - {{from: "{}"}}
    - {{from: "dev.yaml"}}
"#,
            dir.0.join("dev.yaml").display()
        );
        let plan = parse_impl(&text, None, &dir.0, &[], &no_env).unwrap();
        let p = &plan.nodes[0].params;
        let get = |n: &str| {
            p.iter()
                .rev()
                .find(|(k, _)| k == n)
                .map(|(_, v)| v.clone())
                .unwrap()
        };
        assert_eq!(get("a"), ParamValue::Int(7));
        assert_eq!(get("b"), ParamValue::Str("7".into()));
        assert_eq!(get("c"), ParamValue::Double(2.0));
        assert_eq!(get("d"), ParamValue::IntArray(vec![1, 2]));
        assert_eq!(get("e"), ParamValue::DoubleArray(vec![1.0, 2.5]));
        assert_eq!(get("f"), ParamValue::IntArray(vec![7, 8]));
        assert_eq!(get("g"), ParamValue::StrArray(vec!["7".into(), "x".into()]));
        assert_eq!(get("h"), ParamValue::BoolArray(vec![true, false]));
        assert_eq!(get("i"), ParamValue::Double(1e-10));
        assert_eq!(get("j"), ParamValue::Double(1e-10));
        assert_eq!(get("k"), ParamValue::Bool(true));
        assert_eq!(get("l"), ParamValue::Str("3".into()));
        assert_eq!(get("m.n.o"), ParamValue::Str("deep".into()));
        assert_eq!(get("from_file"), ParamValue::Int(1));
        assert_eq!(get("solver.tol"), ParamValue::Double(1e-6));
        assert_eq!(p.iter().filter(|(k, _)| k == "from_file").count(), 2);
        assert!(p.iter().all(|(k, _)| k != "no"));
        // Every value survives the -p round trip.
        let (_, ros) = split_ros_args(&plan.nodes[0].argv()).unwrap();
        assert_eq!(&ros.params, p);

        for (param, needles) in [
            ("{name: x, value: [1, a]}", vec!["'x'", "one type"]),
            (
                "{name: x, value: \"[1, a]\"}",
                vec!["'x'", "[1, a]", "one type"],
            ),
            ("{name: x, value: {a: 1}}", vec!["'x'", "map"]),
            ("{name: x, value: [[1]]}", vec!["'x'", "nested"]),
            ("{name: x, value: []}", vec!["'x'", "empty list"]),
            ("{name: x, value: ~}", vec!["'x'", "null"]),
            (
                "{name: x, value: 1.5, type: int}",
                vec!["'x'", "1.5", "type 'int'"],
            ),
            (
                "{name: x, value: 1, type: complex}",
                vec!["'x'", "'complex'", "list_of_float"],
            ),
            (
                "{name: x, value: 1, type: list_of_int}",
                vec!["'x'", "needs a list"],
            ),
            (
                "{name: x, value: 1, colour: red}",
                vec!["'colour'", "name, value, type, param, from"],
            ),
            ("{name: x}", vec!["'x'", "exactly one of 'value'"]),
            (
                "{name: x, value: 1, param: []}",
                vec!["'x'", "exactly one of"],
            ),
            ("{value: 1}", vec!["missing required key 'name'"]),
            ("{name: 'a b', value: 1}", vec!["'a b'", "allowed"]),
            ("{from: f.yaml, name: x}", vec!["'from'", "'name'"]),
            (
                "{name: s, param: [{from: f.yaml}]}",
                vec!["f.yaml", "nested"],
            ),
        ] {
            let yaml = format!("launch:\n- node: {{exec: n, name: d, param: [{param}]}}\n");
            let e = err_of(&yaml);
            for n in needles {
                assert!(e.contains(n), "{param}: '{e}' lacks '{n}'");
            }
        }
        assert_err(
            "launch:\n- node: {exec: n, param: [{from: dev.yaml}]}\n",
            &["dev.yaml", "needs the node's 'name:'"],
        );
        assert_err(
            "launch:\n- node: {exec: n, name: d, param: [{from: /nonexistent/p.yaml}]}\n",
            &["/nonexistent/p.yaml"],
        );
        assert_err(
            "launch:\n- set_parameter: {name: x}\n",
            &["'value'", "set_parameter"],
        );
    }

    #[test]
    fn node_fields_and_ignored_attributes() {
        let text = r#"
launch:
- set_env: {name: A, value: "1"}
- node:
    exec: /usr/bin/tool
    args: ["one word", "$(env A)"]
    ros_args: "--log-level debug -p 'msg:=hello world'"
    env: [{name: B, value: "2"}, {name: A, value: "3"}]
    cwd: /tmp
    respawn: "true"
    respawn_delay: 2.0
    launch-prefix: "gdb -ex run --args"
    emulate_tty: true
    sigterm_timeout: "5"
    sigkill_timeout: 5
"#;
        let n = &parse(text).unwrap().nodes[0];
        assert_eq!(n.pkg, None);
        assert_eq!(n.exec, "/usr/bin/tool");
        assert_eq!(n.args, strings(&["one word", "1"]));
        assert_eq!(
            n.ros_args,
            strings(&["--log-level", "debug", "-p", "msg:=hello world"])
        );
        assert_eq!(
            n.env,
            vec![
                ("A".to_string(), "1".to_string()),
                ("B".to_string(), "2".to_string()),
                ("A".to_string(), "3".to_string())
            ]
        );
        assert_eq!(n.cwd.as_deref(), Some("/tmp"));
        assert_eq!(
            n.argv(),
            strings(&[
                "one word",
                "1",
                "--ros-args",
                "--log-level",
                "debug",
                "-p",
                "msg:=hello world"
            ])
        );
        let (rest, ros) = split_ros_args(&n.argv()).unwrap();
        assert_eq!(rest, strings(&["one word", "1"]));
        assert_eq!(
            ros.param("msg"),
            Some(&ParamValue::Str("hello world".into()))
        );
    }

    #[test]
    fn shell_splitting() {
        assert_eq!(
            shell_split(r#"a  'b c' "d \"e\" \$f" g\ h '' x"y"z"#).unwrap(),
            strings(&["a", "b c", "d \"e\" $f", "g h", "", "xyz"])
        );
        assert_eq!(shell_split("  ").unwrap(), Vec::<String>::new());
        assert_err(
            "launch:\n- node: {exec: n, args: \"a 'b\"}\n",
            &["'args'", "a 'b", "unclosed"],
        );
        assert_err(
            "launch:\n- node: {exec: n, ros_args: 'x \"y'}\n",
            &["'ros_args'", "unclosed"],
        );
    }

    #[test]
    fn schema_errors_name_what_is_wrong() {
        assert_err("nodes: []\n", &["launch:", "nodes"]);
        assert_err("launch: []\nextra: 1\n", &["launch:", "extra"]);
        assert_err("- node: {exec: a}\n", &["root must be a map"]);
        assert_err("launch: {node: {exec: a}}\n", &["list of entities"]);
        assert_err(
            "launch:\n- node: {exec: a}\n  log: {message: b}\n",
            &["exactly one key", "node, log"],
        );
        assert_err("launch:\n- just text\n", &["exactly one key", "just text"]);
        assert_err(
            "launch:\n- executable: {cmd: x}\n",
            &["'executable'", "arg, let, node, group"],
        );
        assert_err(
            "launch:\n- node: {exec: a, colour: red}\n",
            &["'colour'", "pkg, exec", "if, unless"],
        );
        assert_err("launch:\n- node: {pkg: p}\n", &["launch[0].node", "'exec'"]);
        assert_err("launch:\n- node: {exec: ''}\n", &["'exec'", "''"]);
        assert_err(
            "launch:\n- node: {exec: a, name: 'bad-name'}\n",
            &["'name'", "'bad-name'"],
        );
        assert_err(
            "launch:\n- node: {exec: a, on_exit: restart}\n",
            &["on_exit", "'restart'", "shutdown"],
        );
        assert_err(
            "launch:\n- node: {exec: a, remap: [{from: x}]}\n",
            &["remap[0]", "'to'"],
        );
        assert_err(
            "launch:\n- node: {exec: a, remap: [{from: x, to: '1y'}]}\n",
            &["'to'", "'1y'"],
        );
        assert_err(
            "launch:\n- node: {exec: a, remap: {from: x, to: y}}\n",
            &["'remap'", "list of maps"],
        );
        assert_err(
            "launch:\n- node: {exec: a, env: [{name: 'A=B', value: x}]}\n",
            &["'A=B'", "without '='"],
        );
        assert_err(
            "launch:\n- node: {exec: [a]}\n",
            &["'exec'", "[a]", "string"],
        );
        assert_err("launch:\n- node: 5\n", &["'node'", "must be a map", "5"]);
        assert_err(
            "launch:\n- group: {children: [{bogus: {}}]}\n",
            &["children[0]", "'bogus'"],
        );
        assert_err(
            "launch:\n- group: {scoped: perhaps}\n",
            &["scoped", "'perhaps'"],
        );
        assert_err(
            "launch:\n- arg: {name: a, default: x, choice: [{val: x}]}\n",
            &["'val'", "value"],
        );
        assert_err("launch:\n- set_remap: {from: a}\n", &["set_remap", "'to'"]);
        assert_err(
            "launch:\n- include: {file: x.yaml, arg: [{name: a}]}\n",
            &["arg[0]", "'value'"],
        );
        assert_err("launch:\n- log: {msg: hi}\n", &["'msg'", "message"]);
        assert_err("launch: [\n", &["not valid YAML"]);
        // An empty launch list and a log entity are fine.
        assert!(parse("launch:\n").unwrap().nodes.is_empty());
        assert!(
            parse("launch:\n- log: {message: \"loading $(dirname)\"}\n")
                .unwrap()
                .nodes
                .is_empty()
        );
    }
}
