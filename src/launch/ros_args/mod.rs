// No Rust crate parses `--ros-args`: rcl's parser is C, and ros2-client reads none of it.
//! The standard ROS 2 command line (`--ros-args … --`), params files and the ROS environment
//! variables.
//!
//! ros2-client reads none of these (FINDINGS §0, risk 4), so without this module a node started
//! by `ros2 launch` or `ros2 run` would ignore its name, namespace, remaps and parameters. The
//! accepted argv is the one `ros2 launch` generates (FINDINGS §5.2); the rules follow rcl:
//! remap rules are tried in argv order and the first match wins, parameter assignments (`-p`
//! and `--params-file`) are applied in argv order and the last one wins.
//!
//! Files: `value` (parameter values typed as rcl types YAML), `names` (ROS 2 name rules),
//! `params_file` (`--params-file`), `env` (`ROS_DOMAIN_ID` and the discovery range); this file
//! splits argv and applies the remap rules.

mod env;
mod names;
mod params_file;
mod value;

use std::path::PathBuf;

pub use env::{DiscoveryRange, discovery_range_from, domain_id_from};
use names::{default_namespace, expand_topic, node_prefix};
pub(crate) use names::{join_name, validate_param_name};
pub use names::{validate_namespace, validate_node_name, validate_topic_name};
pub use params_file::read_params_file;
pub(crate) use value::{
    NESTED, homogeneous, param_from_yaml, parse_value_text, yaml_kind, yaml_text,
};
pub use value::{ParamValue, parse_param_value};

use crate::error::launch::LaunchError;
use crate::{Error, Result};

/// The ROS 2 arguments of one process, as parsed by [`split_ros_args`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RosArgs {
    /// `-r __node:=NAME` (or `__name:=`): the node's name, replacing the one in code.
    pub node_name: Option<String>,
    /// `-r __ns:=/NS`: the node's namespace, absolute, without a trailing '/'.
    pub namespace: Option<String>,
    /// `-r from:=to` topic remaps in argv order; a node-specific rule keeps its prefix
    /// (`device:from`) and applies only to that node (see [`RosArgs::resolve_topic`]).
    pub remaps: Vec<(String, String)>,
    /// `-p name:=value` and `--params-file` entries in argv order; the last assignment wins.
    pub params: Vec<(String, ParamValue)>,
    /// The `--params-file` paths in argv order (their entries are already in `params`).
    pub params_files: Vec<PathBuf>,
    /// `--log-level [logger:=]LEVEL` as given (last one).
    pub log_level: Option<String>,
    /// `-e`/`--enclave` as given (security enclaves are not implemented; kept for messages).
    pub enclave: Option<String>,
}

/// Flags that take a value (ignored ones: `--log-config-file`, `--log-file-name`).
const VALUE_FLAGS: &[&str] = &[
    "-r",
    "--remap",
    "-p",
    "--param",
    "--params-file",
    "--log-level",
    "-e",
    "--enclave",
    "--log-config-file",
    "--log-file-name",
];

/// rcl logging switches: accepted and ignored.
const BARE_FLAGS: &[&str] = &[
    "--enable-rosout-logs",
    "--disable-rosout-logs",
    "--enable-stdout-logs",
    "--disable-stdout-logs",
    "--enable-external-lib-logs",
    "--disable-external-lib-logs",
];

const LOG_LEVELS: &[&str] = &[
    "debug", "info", "warn", "warning", "error", "fatal", "unset",
];

/// A parsed `-r` rule.
enum Remap<'a> {
    Node(Option<&'a str>, &'a str),
    Namespace(Option<&'a str>, String),
    Topic(&'a str, &'a str),
}

/// A [`LaunchError::RosArgs`]: `flag`'s argument (`None`: argv ends) is not what it allows.
fn malformed(flag: &str, arg: Option<&str>, allowed: &str) -> Error {
    let (flag, arg, allowed) = (flag.to_string(), arg.map(str::to_string), allowed.into());
    LaunchError::RosArgs { flag, arg, allowed }.into()
}

/// A [`LaunchError::RosArgsRule`]: `flag rule` is not valid, for the reason `detail`.
fn bad_rule(flag: &str, rule: &str, detail: impl std::fmt::Display) -> Error {
    let (flag, rule, detail) = (flag.to_string(), rule.to_string(), detail.to_string());
    LaunchError::RosArgsRule { flag, rule, detail }.into()
}

fn parse_remap(rule: &str) -> Result<Remap<'_>> {
    let Some((lhs, rhs)) = rule.split_once(":=") else {
        return Err(malformed(
            "-r",
            Some(rule),
            "from:=to, __node:=NAME or __ns:=/NAMESPACE (optionally prefixed by NODE:)",
        ));
    };
    let (node, key) = node_prefix(lhs);
    if let Some(n) = node {
        validate_node_name(n).map_err(|e| bad_rule("-r", rule, format!("node prefix: {e}")))?;
    }
    let context = |e: Error| bad_rule("-r", rule, e);
    match key {
        "__node" | "__name" => {
            validate_node_name(rhs).map_err(context)?;
            Ok(Remap::Node(node, rhs))
        }
        "__ns" => Ok(Remap::Namespace(
            node,
            validate_namespace(rhs).map_err(context)?,
        )),
        _ => {
            validate_topic_name(key).map_err(context)?;
            validate_topic_name(rhs).map_err(context)?;
            Ok(Remap::Topic(lhs, rhs))
        }
    }
}

/// Splits argv (without the program name) into the arguments outside `--ros-args` sections
/// and the parsed [`RosArgs`].
///
/// `--ros-args …` runs to a `--` or the end; there may be several sections, and an empty one
/// is fine. Rules prefixed with a node name (`device:__ns:=/x`, `device:gain:=2`) need the
/// name the node gives in code, which this function does not know: node-specific `-p` rules
/// match only the `__node` name, and params file entries keyed by a node name match only
/// with `__node` given. Nodes should call [`split_ros_args_for`] with their default name.
pub fn split_ros_args(argv: &[String]) -> Result<(Vec<String>, RosArgs)> {
    split_ros_args_for(argv, "/", "")
}

/// [`split_ros_args`] for a node whose code uses `default_ns` and `default_name`: those decide
/// which node-specific rules apply and the fully qualified name that `--params-file` entries
/// are matched against (`__ns`/`__node` take precedence).
pub fn split_ros_args_for(
    argv: &[String],
    default_ns: &str,
    default_name: &str,
) -> Result<(Vec<String>, RosArgs)> {
    let mut rest = Vec::new();
    let mut items: Vec<(&str, &str)> = Vec::new();
    let mut in_ros = false;
    let mut args = argv.iter();
    while let Some(a) = args.next() {
        match a.as_str() {
            // Opens a section; inside one, a repeated marker changes nothing.
            "--ros-args" => in_ros = true,
            a if !in_ros => rest.push(a.to_string()),
            "--" => in_ros = false,
            a if VALUE_FLAGS.contains(&a) => {
                let Some(v) = args.next() else {
                    return Err(malformed(a, None, "a value after the flag"));
                };
                items.push((a, v.as_str()));
            }
            a if BARE_FLAGS.contains(&a) => {}
            a => {
                let flags: Vec<&str> = VALUE_FLAGS.iter().chain(BARE_FLAGS).copied().collect();
                let allowed = format!(
                    "one of {} (or -- to end the ROS arguments)",
                    flags.join(", ")
                );
                return Err(malformed("argument", Some(a), &allowed));
            }
        }
    }

    let mut ros = RosArgs::default();
    let applies =
        |node: Option<&str>| node.is_none_or(|n| !default_name.is_empty() && n == default_name);
    // Names first: parameter rules and params files are matched against the final name.
    for &(flag, value) in &items {
        if flag != "-r" && flag != "--remap" {
            continue;
        }
        match parse_remap(value)? {
            Remap::Node(node, name) => {
                if applies(node) && ros.node_name.is_none() {
                    ros.node_name = Some(name.to_string());
                }
            }
            Remap::Namespace(node, ns) => {
                if applies(node) && ros.namespace.is_none() {
                    ros.namespace = Some(ns);
                }
            }
            Remap::Topic(from, to) => ros.remaps.push((from.to_string(), to.to_string())),
        }
    }
    let ns = match &ros.namespace {
        Some(ns) => ns.clone(),
        None => {
            default_namespace(default_ns).map_err(|e| LaunchError::DefaultNamespace(e.into()))?
        }
    };
    let name = ros.node_name.as_deref().unwrap_or(default_name);
    let fqn = join_name(&ns, name);

    for &(flag, value) in &items {
        match flag {
            "-p" | "--param" => {
                let Some((lhs, text)) = value.split_once(":=") else {
                    let allowed = "name:=value (optionally prefixed by NODE:)";
                    return Err(malformed("-p", Some(value), allowed));
                };
                let (node, pname) = node_prefix(lhs);
                validate_param_name(pname).map_err(|d| bad_rule("-p", value, d))?;
                let v = parse_value_text(text).map_err(|d| bad_rule("-p", value, d))?;
                if applies(node) || node == ros.node_name.as_deref() {
                    ros.params.push((pname.to_string(), v));
                }
            }
            "--params-file" => {
                let path = PathBuf::from(value);
                ros.params.extend(read_params_file(&path, &fqn)?);
                ros.params_files.push(path);
            }
            "--log-level" => {
                let level = value.rsplit_once(":=").map_or(value, |(_, l)| l);
                if !LOG_LEVELS.contains(&level.to_ascii_lowercase().as_str()) {
                    return Err(malformed(
                        "--log-level",
                        Some(value),
                        "[LOGGER:=]LEVEL with LEVEL one of debug, info, warn, error, fatal, unset",
                    ));
                }
                ros.log_level = Some(value.to_string());
            }
            "-e" | "--enclave" => {
                validate_namespace(value).map_err(|e| bad_rule(flag, value, e))?;
                ros.enclave = Some(value.to_string());
            }
            _ => {}
        }
    }
    Ok((rest, ros))
}

impl RosArgs {
    /// The node's namespace: `__ns` if given, else the code's `default_ns` ("" is the root).
    pub fn effective_namespace(&self, default_ns: &str) -> Result<String> {
        match &self.namespace {
            Some(ns) => validate_namespace(ns),
            None => default_namespace(default_ns),
        }
    }

    /// The node's fully qualified name (`/spinwave/device`) after `__ns` and `__node`.
    pub fn node_fqn(&self, default_ns: &str, default_name: &str) -> Result<String> {
        let ns = self.effective_namespace(default_ns)?;
        let name = self.node_name.as_deref().unwrap_or(default_name);
        validate_node_name(name)?;
        Ok(join_name(&ns, name))
    }

    /// Applies the remap rules to a topic name as the node writes it (`current`, `/x`,
    /// `~/state`) and returns the fully qualified name (`/spinwave/current`).
    ///
    /// `default_ns` and `node_name` are the namespace and name in the node's code; `__ns` and
    /// `__node` replace them. A rule's `from` and `to` are expanded the same way as the topic;
    /// the first rule whose `from` equals the expanded topic wins. A node-specific rule
    /// (`device:from:=to`) applies when `device` is the code name or the `__node` name.
    pub fn resolve_topic(&self, default_ns: &str, node_name: &str, topic: &str) -> Result<String> {
        validate_topic_name(topic)?;
        let ns = self.effective_namespace(default_ns)?;
        let name = self.node_name.as_deref().unwrap_or(node_name);
        validate_node_name(name)?;
        let full = expand_topic(topic, &ns, name);
        for (from, to) in &self.remaps {
            let (node, from) = node_prefix(from);
            if node.is_some_and(|n| n != node_name && n != name) {
                continue;
            }
            validate_topic_name(from)?;
            if expand_topic(from, &ns, name) == full {
                validate_topic_name(to)?;
                return Ok(expand_topic(to, &ns, name));
            }
        }
        Ok(full)
    }

    /// The value of parameter `name`; the last assignment wins.
    pub fn param(&self, name: &str) -> Option<&ParamValue> {
        self.params
            .iter()
            .rev()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v)
    }
}
