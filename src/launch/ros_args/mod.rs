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
#[cfg(test)]
pub(crate) mod testing;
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
        let a = a.as_str();
        if !in_ros {
            if a == "--ros-args" {
                in_ros = true;
            } else {
                rest.push(a.to_string());
            }
        } else if a == "--" {
            in_ros = false;
        } else if a == "--ros-args" {
            // A repeated marker inside a section changes nothing.
        } else if VALUE_FLAGS.contains(&a) {
            let Some(v) = args.next() else {
                return Err(malformed(a, None, "a value after the flag"));
            };
            items.push((a, v.as_str()));
        } else if !BARE_FLAGS.contains(&a) {
            let flags: Vec<&str> = VALUE_FLAGS.iter().chain(BARE_FLAGS).copied().collect();
            let allowed = format!(
                "one of {} (or -- to end the ROS arguments)",
                flags.join(", ")
            );
            return Err(malformed("argument", Some(a), &allowed));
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::launch::ros_args::testing::{err_text, temp_file};

    /// The shell words of `line`.
    fn argv(line: &str) -> Vec<String> {
        shlex::split(line).unwrap()
    }

    #[test]
    fn splits_the_argv_that_ros2_launch_passes() {
        let a = argv(
            "--seed 42 --ros-args -r __node:=device -r __ns:=/spinwave -p n_contacts:=4 \
             -p leak_rate:=0.3 -p solver.dt:=1e-12 -p mode:=train -p 'x:=[1.0, 2.0]' \
             -r m_x:=/spinwave/readout/m_x",
        );
        let (rest, ros) = split_ros_args(&a).unwrap();
        assert_eq!(rest, argv("--seed 42"));
        assert_eq!(ros.node_name.as_deref(), Some("device"));
        assert_eq!(ros.namespace.as_deref(), Some("/spinwave"));
        assert_eq!(
            ros.remaps,
            vec![("m_x".to_string(), "/spinwave/readout/m_x".to_string())]
        );
        assert_eq!(ros.param("n_contacts"), Some(&ParamValue::Int(4)));
        assert_eq!(ros.param("leak_rate"), Some(&ParamValue::Double(0.3)));
        assert_eq!(ros.param("solver.dt"), Some(&ParamValue::Double(1e-12)));
        assert_eq!(ros.param("mode"), Some(&ParamValue::Str("train".into())));
        assert_eq!(
            ros.param("x"),
            Some(&ParamValue::DoubleArray(vec![1.0, 2.0]))
        );
        assert_eq!(ros.param("absent"), None);
        assert_eq!(
            ros.resolve_topic("/", "device_node", "m_x").unwrap(),
            "/spinwave/readout/m_x"
        );
        assert_eq!(
            ros.node_fqn("/", "device_node").unwrap(),
            "/spinwave/device"
        );
    }

    #[test]
    fn sections_end_at_double_dash_and_may_repeat() {
        let a = argv("a --ros-args -p x:=1 -- b --ros-args -p x:=2 --ros-args");
        let (rest, ros) = split_ros_args(&a).unwrap();
        assert_eq!(rest, argv("a b"));
        assert_eq!(ros.params.len(), 2);
        assert_eq!(ros.param("x"), Some(&ParamValue::Int(2)));

        let (rest, ros) = split_ros_args(&argv("--ros-args")).unwrap();
        assert!(rest.is_empty());
        assert_eq!(ros, RosArgs::default());

        let (rest, ros) = split_ros_args(&argv("--seed 1 -- x")).unwrap();
        assert_eq!(rest, argv("--seed 1 -- x"));
        assert_eq!(ros, RosArgs::default());
    }

    #[test]
    fn accepts_long_forms_aliases_and_logging_flags() {
        let a = argv(
            "--ros-args --remap __name:=dev --remap __ns:=/spinwave/ --param g:=2 \
             --log-level DEBUG --enclave /spinwave --disable-rosout-logs \
             --log-config-file cfg.txt",
        );
        let (rest, ros) = split_ros_args(&a).unwrap();
        assert!(rest.is_empty());
        assert_eq!(ros.node_name.as_deref(), Some("dev"));
        assert_eq!(ros.namespace.as_deref(), Some("/spinwave"));
        assert_eq!(ros.param("g"), Some(&ParamValue::Int(2)));
        assert_eq!(ros.log_level.as_deref(), Some("DEBUG"));
        assert_eq!(ros.enclave.as_deref(), Some("/spinwave"));

        let (_, ros) = split_ros_args(&argv("--ros-args --log-level device:=warn -e /")).unwrap();
        assert_eq!(ros.log_level.as_deref(), Some("device:=warn"));
        let (_, ros) = split_ros_args(&argv("--ros-args -r __ns:=/")).unwrap();
        assert_eq!(ros.namespace.as_deref(), Some("/"));
    }

    #[test]
    fn the_first_name_rule_wins_as_in_rcl() {
        let a = argv("--ros-args -r __node:=first -r __node:=second -r __ns:=/a -r __ns:=/b");
        let (_, ros) = split_ros_args(&a).unwrap();
        assert_eq!(ros.node_name.as_deref(), Some("first"));
        assert_eq!(ros.namespace.as_deref(), Some("/a"));
    }

    #[test]
    fn node_specific_rules_apply_to_their_node_only() {
        let a = argv(
            "--ros-args -r other:__node:=nope -r device:__ns:=/spinwave -p device:gain:=2 \
             -p other:gain:=3 -r device:current:=/drive/current -r other:current:=/wrong",
        );
        let (_, ros) = split_ros_args_for(&a, "/", "device").unwrap();
        assert_eq!(ros.node_name, None);
        assert_eq!(ros.namespace.as_deref(), Some("/spinwave"));
        assert_eq!(ros.params, vec![("gain".to_string(), ParamValue::Int(2))]);
        for (node, want) in [
            ("device", "/drive/current"),
            ("other", "/wrong"),
            ("third", "/spinwave/current"),
        ] {
            assert_eq!(ros.resolve_topic("/", node, "current").unwrap(), want);
        }
        // Without a code name, node-specific name and parameter rules cannot match.
        let (_, ros) = split_ros_args(&a).unwrap();
        assert_eq!(ros.namespace, None);
        assert!(ros.params.is_empty());
    }

    #[test]
    fn argv_errors_name_the_argument_and_the_allowed_forms() {
        let cases: &[(&str, &[&str])] = &[
            ("--bogus", &["--bogus", "-r", "--params-file"]),
            ("-r", &["-r", "a value"]),
            ("-p", &["-p", "a value"]),
            ("-r foo", &["'foo'", "from:=to"]),
            ("-r __ns:=spinwave", &["__ns", "'spinwave'", "absolute"]),
            ("-r __node:=1dev", &["__node", "'1dev'", "digit"]),
            ("-r 'a b:=c'", &["a b", "character ' '"]),
            ("-r x:=y__z", &["y__z", "'__'"]),
            ("-p x=1", &["'x=1'", "name:=value"]),
            ("-p 'x:=[1, a]'", &["x:=[1, a]", "one type"]),
            ("-p 'bad name:=1'", &["bad name", "allowed"]),
            ("--log-level loud", &["--log-level", "'loud'", "debug"]),
            ("-e enc", &["-e enc", "absolute"]),
        ];
        for (args, needles) in cases {
            let e = err_text(split_ros_args(&argv(&format!("--ros-args {args}"))));
            for n in *needles {
                assert!(e.contains(n), "{args}: '{e}' lacks '{n}'");
            }
        }
    }

    #[test]
    fn resolves_relative_absolute_and_private_names() {
        let none = RosArgs::default();
        for (ns, topic, want) in [
            ("/spinwave", "current", "/spinwave/current"),
            ("/", "current", "/current"),
            ("", "a/b", "/a/b"),
            ("spinwave", "a", "/spinwave/a"),
            ("/spinwave", "/x", "/x"),
            ("/spinwave", "~/state", "/spinwave/device/state"),
            ("/", "~", "/device"),
        ] {
            assert_eq!(none.resolve_topic(ns, "device", topic).unwrap(), want);
        }

        // __ns and __node replace the code's namespace and name.
        let (_, ros) = split_ros_args(&argv("--ros-args -r __ns:=/lab -r __node:=dev")).unwrap();
        assert_eq!(
            ros.resolve_topic("/spinwave", "device", "current").unwrap(),
            "/lab/current"
        );
        assert_eq!(
            ros.resolve_topic("/", "device", "~/state").unwrap(),
            "/lab/dev/state"
        );

        assert!(err_text(none.resolve_topic("/", "device", "1bad")).contains("'1bad'"));
        assert!(err_text(none.resolve_topic("/", "9node", "x")).contains("'9node'"));
        assert!(none.resolve_topic("rel//x", "device", "x").is_err());
    }

    #[test]
    fn remaps_compare_expanded_names_and_the_first_match_wins() {
        let (_, ros) = split_ros_args(&argv(
            "--ros-args -r __ns:=/spinwave -r current:=/drive/current -r current:=/never \
             -r /spinwave/input:=feed -r ~/state:=status -r /abs:=~/private",
        ))
        .unwrap();
        let r = |t: &str| ros.resolve_topic("/", "device", t).unwrap();
        assert_eq!(r("current"), "/drive/current");
        assert_eq!(r("/spinwave/current"), "/drive/current");
        assert_eq!(r("input"), "/spinwave/feed");
        assert_eq!(r("~/state"), "/spinwave/status");
        assert_eq!(r("/abs"), "/spinwave/device/private");
        assert_eq!(r("other"), "/spinwave/other");
    }

    #[test]
    fn params_files_on_the_command_line_follow_argv_order() {
        let path = temp_file(
            "argv",
            "/spinwave/device:\n  ros__parameters:\n    gain: 5\n    seed: 1\n",
        );
        let mut a = argv("--ros-args -p gain:=1 --params-file");
        a.push(path.display().to_string());
        a.extend(argv("-p seed:=7 -r __ns:=/spinwave"));
        let (_, ros) = split_ros_args_for(&a, "/", "device").unwrap();
        assert_eq!(ros.param("gain"), Some(&ParamValue::Int(5)));
        assert_eq!(ros.param("seed"), Some(&ParamValue::Int(7)));
        assert_eq!(ros.params_files, vec![path.clone()]);
        // Unknown node name: entries keyed by a name cannot match.
        let (_, ros) = split_ros_args(&a).unwrap();
        assert_eq!(ros.param("gain"), Some(&ParamValue::Int(1)));
        let bad = argv("--ros-args --params-file /nonexistent/swrc.yaml");
        assert!(err_text(split_ros_args(&bad)).contains("/nonexistent/swrc.yaml"));
        std::fs::remove_file(path).unwrap();
    }
}
