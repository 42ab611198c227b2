//! The launcher's errors (launch files, substitutions, `--ros-args`, params files), with the
//! input, the entity path inside it, the key and the offending value as typed fields.

use std::fmt;
use std::path::PathBuf;

/// The text a launch error is in, named as messages name it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Input {
    /// A launch file: `launch file PATH`.
    LaunchFile(PathBuf),
    /// Launch YAML held in memory: `launch text`.
    LaunchText,
    /// A ROS 2 params file: `params file PATH`.
    ParamsFile(PathBuf),
}

impl fmt::Display for Input {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Input::LaunchFile(p) => write!(f, "launch file {}", p.display()),
            Input::LaunchText => f.write_str("launch text"),
            Input::ParamsFile(p) => write!(f, "params file {}", p.display()),
        }
    }
}

/// A launch file, its arguments or a node's `--ros-args` that cannot be used as given.
#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    /// Text that does not parse as YAML.
    #[error("{file}: not valid YAML: {detail}")]
    Yaml {
        /// The file.
        file: Input,
        /// Line and column of the error (1-based), where the parser gives them.
        at: Option<(usize, usize)>,
        /// The parser's message (with the position).
        detail: String,
    },
    /// YAML that does not fit the launch schema or the params file layout, or an entity
    /// that cannot be evaluated (a missing key, a wrong kind of value, an include over a limit).
    #[error("{file}: {loc}{}{detail}", if loc.is_empty() { "" } else { ": " })]
    Schema {
        /// The file.
        file: Input,
        /// The entity path (`launch[2].node`); empty for the file as a whole or a params file.
        loc: String,
        /// What is wrong, with the key and value concerned.
        detail: String,
    },
    /// A key whose value, after substitution, is not one it accepts.
    #[error("invalid {file}: {loc}.{key} = '{value}': expected {allowed}")]
    Value {
        /// The file.
        file: Input,
        /// The entity path.
        loc: String,
        /// The key.
        key: &'static str,
        /// Its value.
        value: String,
        /// What the key accepts.
        allowed: &'static str,
    },
    /// Text whose substitutions do not parse.
    #[error("{file}: {loc}: substitution in '{text}': {detail}")]
    Template {
        /// The file.
        file: Input,
        /// The entity path, with the key.
        loc: String,
        /// The text.
        text: String,
        /// Character where it stops parsing.
        at: usize,
        /// Why.
        detail: String,
    },
    /// A substitution that cannot be evaluated.
    #[error("{file}: {loc}: {sub}: {detail}")]
    Substitution {
        /// The file.
        file: Input,
        /// The entity path, with the key.
        loc: String,
        /// The substitution with its arguments evaluated (`$(var x)`).
        sub: String,
        /// Why.
        detail: String,
    },
    /// An `$(eval)` expression outside the supported subset.
    #[error(
        "{file}: {loc}: eval not supported: '{expr}' (allowed: literals, comparisons ==, !=, \
         <, <=, >, >= and and/or/not)"
    )]
    Expression {
        /// The file.
        file: Input,
        /// The entity path, with the key.
        loc: String,
        /// The expression, after substitution.
        expr: String,
        /// Character where evaluation stopped (the expression's length at its end).
        at: usize,
    },
    /// A command line launch argument that is malformed or names no declared `arg`.
    #[error("invalid launch argument = '{arg}': expected {allowed}")]
    Argument {
        /// The argument as given (`name:=value`).
        arg: String,
        /// What is accepted.
        allowed: String,
    },
    /// A `--ros-args` flag without its argument or with a malformed one, or an argument that
    /// is no ROS 2 flag.
    #[error(
        "invalid --ros-args {flag} = {}: expected {allowed}",
        arg.as_ref().map_or("(nothing: argv ends)".to_string(), |a| format!("'{a}'"))
    )]
    RosArgs {
        /// The flag, or `argument` for an argument that is no flag.
        flag: String,
        /// The flag's argument, or the argument that is no flag; `None` when argv ends.
        arg: Option<String>,
        /// What is accepted.
        allowed: String,
    },
    /// A `--ros-args` rule whose name or value is not valid.
    #[error("--ros-args {flag} {rule}: {detail}")]
    RosArgsRule {
        /// The flag.
        flag: String,
        /// Its argument (`from:=to`, `name:=value`, an enclave).
        rule: String,
        /// What is wrong.
        detail: String,
    },
    /// A parameter value given as text that ROS 2 cannot type.
    #[error("parameter {name} = {text}: {detail}")]
    ParamText {
        /// The parameter.
        name: String,
        /// The text.
        text: String,
        /// Why it is not a parameter value.
        detail: String,
    },
    /// A topic, node or namespace name that breaks the ROS 2 name rules.
    #[error("invalid {kind} = '{name}': expected {rule}")]
    Name {
        /// `topic name`, `node name` or `namespace`.
        kind: &'static str,
        /// The name.
        name: String,
        /// The rule it breaks.
        rule: String,
    },
    /// A node whose code gives an invalid default namespace.
    #[error("default namespace of the node: {0}")]
    DefaultNamespace(#[source] Box<crate::Error>),
    /// A launch plan without a node.
    #[error("launch file: it starts no node")]
    NoNodes,
}

impl LaunchError {
    /// [`LaunchError::Yaml`] for `file`, from the parser's error.
    pub(crate) fn yaml(file: Input, e: &serde_norway::Error) -> Self {
        let (at, detail) = (e.location().map(|l| (l.line(), l.column())), e.to_string());
        LaunchError::Yaml { file, at, detail }
    }
}
