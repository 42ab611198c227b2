//! The standard ROS 2 command line (`--ros-args … --`), params files and the ROS environment
//! variables.
//!
//! ros2-client reads none of these (FINDINGS §0, risk 4), so without this module a node started
//! by `ros2 launch` or `ros2 run` would ignore its name, namespace, remaps and parameters. The
//! accepted argv is the one `ros2 launch` generates (FINDINGS §5.2); the rules follow rcl:
//! remap rules are tried in argv order and the first match wins, parameter assignments (`-p`
//! and `--params-file`) are applied in argv order and the last one wins.

use std::path::{Path, PathBuf};

use serde_yaml::Value;

use crate::{Error, Result};

/// A ROS 2 parameter value, typed the way rcl types YAML: `5` is an integer, `5.0` and `1e-9`
/// are doubles, `[1, 2]` is an integer array, a quoted scalar is always a string.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    /// `true`/`false` (also `yes`/`no`/`on`/`off` in any of YAML 1.1's three spellings, as rcl
    /// and launch read them; the one-letter `y`/`n` stay strings).
    Bool(bool),
    /// A decimal integer.
    Int(i64),
    /// A number with a `.` or an exponent, or `.inf`/`-.inf`/`.nan`.
    Double(f64),
    /// Anything else, or any quoted scalar.
    Str(String),
    /// A list of booleans.
    BoolArray(Vec<bool>),
    /// A list of integers.
    IntArray(Vec<i64>),
    /// A list of doubles; integers mixed into a list of doubles are promoted, as launch_ros does.
    DoubleArray(Vec<f64>),
    /// A list of strings.
    StrArray(Vec<String>),
}

impl ParamValue {
    /// The value as a double; an integer converts, because YAML writes a whole number as `1`.
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            ParamValue::Double(x) => Some(*x),
            ParamValue::Int(i) => Some(*i as f64),
            _ => None,
        }
    }

    /// The value as an integer (doubles do not convert: that would silently truncate).
    pub fn as_i64(&self) -> Option<i64> {
        match self {
            ParamValue::Int(i) => Some(*i),
            _ => None,
        }
    }

    /// The value as a boolean.
    pub fn as_bool(&self) -> Option<bool> {
        match self {
            ParamValue::Bool(b) => Some(*b),
            _ => None,
        }
    }

    /// The value as a string slice (only for [`ParamValue::Str`]).
    pub fn as_str(&self) -> Option<&str> {
        match self {
            ParamValue::Str(s) => Some(s),
            _ => None,
        }
    }

    /// The type's name as ROS 2 spells it (`integer`, `double_array`, …), for messages.
    pub fn type_name(&self) -> &'static str {
        match self {
            ParamValue::Bool(_) => "bool",
            ParamValue::Int(_) => "integer",
            ParamValue::Double(_) => "double",
            ParamValue::Str(_) => "string",
            ParamValue::BoolArray(_) => "bool_array",
            ParamValue::IntArray(_) => "integer_array",
            ParamValue::DoubleArray(_) => "double_array",
            ParamValue::StrArray(_) => "string_array",
        }
    }

    /// YAML text that [`parse_param_value`] reads back as this same value, as used in
    /// `-p name:=value`: doubles always carry a `.` or an exponent, and strings are quoted
    /// where they would otherwise read as another type.
    pub fn to_yaml_string(&self) -> String {
        fn list<T>(items: &[T], f: impl Fn(&T) -> String) -> String {
            let parts: Vec<String> = items.iter().map(f).collect();
            format!("[{}]", parts.join(", "))
        }
        match self {
            ParamValue::Bool(b) => b.to_string(),
            ParamValue::Int(i) => i.to_string(),
            ParamValue::Double(x) => yaml_f64(*x),
            ParamValue::Str(s) => yaml_str(s),
            ParamValue::BoolArray(v) => list(v, |b| b.to_string()),
            ParamValue::IntArray(v) => list(v, |i| i.to_string()),
            ParamValue::DoubleArray(v) => list(v, |x| yaml_f64(*x)),
            ParamValue::StrArray(v) => list(v, |s| yaml_str(s)),
        }
    }
}

impl std::fmt::Display for ParamValue {
    /// The YAML form of [`ParamValue::to_yaml_string`].
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.to_yaml_string())
    }
}

fn yaml_f64(x: f64) -> String {
    if x.is_nan() {
        ".nan".to_string()
    } else if x.is_infinite() {
        if x > 0.0 { ".inf" } else { "-.inf" }.to_string()
    } else {
        // Debug always keeps a '.' or an exponent ("1.0", "1e-12"), so it reads back as a double.
        format!("{x:?}")
    }
}

fn yaml_str(s: &str) -> String {
    let plain = !s.is_empty()
        && s.trim() == s
        && matches!(plain_value(s), Ok(ParamValue::Str(_)))
        && !s.contains([',', '[', ']', '{', '}', '#', '\'', '"'])
        && !s.contains(": ")
        && !s.ends_with(':')
        && !s.starts_with(['!', '&', '*', '|', '>', '%', '@', '`', '?', '-', ':'])
        && !s.chars().any(char::is_control);
    if plain {
        s.to_string()
    } else if s.chars().any(char::is_control) {
        let mut out = String::from("\"");
        for c in s.chars() {
            match c {
                '\\' => out.push_str("\\\\"),
                '"' => out.push_str("\\\""),
                '\n' => out.push_str("\\n"),
                '\t' => out.push_str("\\t"),
                '\r' => out.push_str("\\r"),
                c if c.is_control() => out.push_str(&format!("\\u{:04x}", c as u32)),
                c => out.push(c),
            }
        }
        out.push('"');
        out
    } else {
        format!("'{}'", s.replace('\'', "''"))
    }
}

// ---------------------------------------------------------------------------------------------
// YAML value text (the `-p` value and re-parsed launch strings)

/// One YAML scalar as written: a quoted scalar is always a string.
enum Scalar {
    Quoted(String),
    Plain(String),
}

/// Types an unquoted scalar like rcl/launch do (YAML 1.1 booleans, decimal integers, floats
/// with `.` or exponent); `Err` is the reason it is not a parameter value.
fn plain_value(s: &str) -> std::result::Result<ParamValue, String> {
    match s {
        "" | "~" | "null" | "Null" | "NULL" => Err(
            "an empty or null value has no parameter type (write '' for an empty string)"
                .to_string(),
        ),
        "true" | "True" | "TRUE" | "yes" | "Yes" | "YES" | "on" | "On" | "ON" => {
            Ok(ParamValue::Bool(true))
        }
        "false" | "False" | "FALSE" | "no" | "No" | "NO" | "off" | "Off" | "OFF" => {
            Ok(ParamValue::Bool(false))
        }
        _ => {
            let digits = s.strip_prefix(['+', '-']).unwrap_or(s);
            if !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit()) {
                return s
                    .parse::<i64>()
                    .map(ParamValue::Int)
                    .map_err(|_| format!("integer {s} is outside the 64-bit signed range"));
            }
            if let Some(x) = parse_yaml_float(s) {
                return Ok(ParamValue::Double(x));
            }
            if s.starts_with('{') {
                return Err(
                    "a map is not a parameter value (use dotted names such as solver.dt)"
                        .to_string(),
                );
            }
            Ok(ParamValue::Str(s.to_string()))
        }
    }
}

/// `[-+]?(digits[.digits*]|.digits)([eE][-+]?digits)?` with a `.` or an exponent, or the YAML
/// spellings of infinity and NaN.
fn parse_yaml_float(s: &str) -> Option<f64> {
    if matches!(s, ".nan" | ".NaN" | ".NAN") {
        return Some(f64::NAN);
    }
    let (negative, body) = match s.as_bytes().first() {
        Some(b'-') => (true, &s[1..]),
        Some(b'+') => (false, &s[1..]),
        _ => (false, s),
    };
    if matches!(body, ".inf" | ".Inf" | ".INF") {
        return Some(if negative {
            f64::NEG_INFINITY
        } else {
            f64::INFINITY
        });
    }
    let b = body.as_bytes();
    let mut i = 0;
    let mut digits = 0;
    while i < b.len() && b[i].is_ascii_digit() {
        i += 1;
        digits += 1;
    }
    let mut dot = false;
    if i < b.len() && b[i] == b'.' {
        dot = true;
        i += 1;
        while i < b.len() && b[i].is_ascii_digit() {
            i += 1;
            digits += 1;
        }
    }
    if digits == 0 {
        return None;
    }
    let mut exponent = false;
    if i < b.len() && (b[i] == b'e' || b[i] == b'E') {
        i += 1;
        if i < b.len() && (b[i] == b'+' || b[i] == b'-') {
            i += 1;
        }
        let start = i;
        while i < b.len() && b[i].is_ascii_digit() {
            i += 1;
        }
        if i == start {
            return None;
        }
        exponent = true;
    }
    if i != b.len() || !(dot || exponent) {
        return None;
    }
    s.parse::<f64>().ok()
}

/// Reads a quoted scalar starting at `chars[start]` (a `'` or `"`); returns it and the index
/// after the closing quote.
fn read_quoted(chars: &[char], start: usize) -> std::result::Result<(String, usize), String> {
    let quote = chars[start];
    let mut out = String::new();
    let mut i = start + 1;
    loop {
        let Some(&c) = chars.get(i) else {
            return Err(format!("unclosed {quote} quote"));
        };
        if c == quote {
            if quote == '\'' && chars.get(i + 1) == Some(&'\'') {
                out.push('\'');
                i += 2;
                continue;
            }
            return Ok((out, i + 1));
        }
        if quote == '"' && c == '\\' {
            let Some(&e) = chars.get(i + 1) else {
                return Err("unclosed \" quote".to_string());
            };
            i += 2;
            match e {
                '\\' => out.push('\\'),
                '"' => out.push('"'),
                '/' => out.push('/'),
                '\'' => out.push('\''),
                ' ' => out.push(' '),
                'n' => out.push('\n'),
                't' => out.push('\t'),
                'r' => out.push('\r'),
                '0' => out.push('\0'),
                'u' | 'x' | 'U' => {
                    let n = match e {
                        'x' => 2,
                        'u' => 4,
                        _ => 8,
                    };
                    let hex: String = chars.iter().skip(i).take(n).collect();
                    let ch = u32::from_str_radix(&hex, 16)
                        .ok()
                        .filter(|_| hex.len() == n)
                        .and_then(char::from_u32)
                        .ok_or_else(|| format!("bad escape \\{e}{hex}"))?;
                    out.push(ch);
                    i += n;
                }
                other => return Err(format!("unknown escape \\{other} in a \" string")),
            }
            continue;
        }
        out.push(c);
        i += 1;
    }
}

/// Splits the inside of a YAML flow sequence (`[a, 'b', 3]`) into scalars.
fn flow_items(inner: &str) -> std::result::Result<Vec<Scalar>, String> {
    let chars: Vec<char> = inner.chars().collect();
    let mut items = Vec::new();
    let mut i = 0;
    loop {
        while i < chars.len() && chars[i].is_whitespace() {
            i += 1;
        }
        if i >= chars.len() {
            // "[]" or a trailing comma, both valid YAML.
            return Ok(items);
        }
        if chars[i] == '\'' || chars[i] == '"' {
            let (s, next) = read_quoted(&chars, i)?;
            items.push(Scalar::Quoted(s));
            i = next;
            while i < chars.len() && chars[i].is_whitespace() {
                i += 1;
            }
            match chars.get(i) {
                None => return Ok(items),
                Some(',') => i += 1,
                Some(c) => return Err(format!("unexpected '{c}' after a quoted list element")),
            }
        } else {
            let mut s = String::new();
            while i < chars.len() && chars[i] != ',' {
                if matches!(chars[i], '[' | ']' | '{' | '}') {
                    return Err(
                        "nested lists or maps are not parameter values (lists must be flat)"
                            .to_string(),
                    );
                }
                s.push(chars[i]);
                i += 1;
            }
            items.push(Scalar::Plain(s.trim().to_string()));
            if i < chars.len() {
                i += 1;
            }
        }
    }
}

/// Turns scalar values into one homogeneous array (integers promote into a double list).
pub(crate) fn homogeneous(items: Vec<ParamValue>) -> std::result::Result<ParamValue, String> {
    if items.is_empty() {
        return Err("an empty list has no element type (give at least one element)".to_string());
    }
    if items.iter().all(|v| matches!(v, ParamValue::Bool(_))) {
        return Ok(ParamValue::BoolArray(
            items.iter().filter_map(ParamValue::as_bool).collect(),
        ));
    }
    if items.iter().all(|v| matches!(v, ParamValue::Int(_))) {
        return Ok(ParamValue::IntArray(
            items.iter().filter_map(ParamValue::as_i64).collect(),
        ));
    }
    if items
        .iter()
        .all(|v| matches!(v, ParamValue::Int(_) | ParamValue::Double(_)))
    {
        return Ok(ParamValue::DoubleArray(
            items.iter().filter_map(ParamValue::as_f64).collect(),
        ));
    }
    if items.iter().all(|v| matches!(v, ParamValue::Str(_))) {
        return Ok(ParamValue::StrArray(
            items
                .into_iter()
                .filter_map(|v| match v {
                    ParamValue::Str(s) => Some(s),
                    _ => None,
                })
                .collect(),
        ));
    }
    if items.iter().any(|v| v.type_name().ends_with("_array")) {
        return Err("lists of lists are not parameter values (lists must be flat)".to_string());
    }
    let mut kinds: Vec<&str> = Vec::new();
    for kind in items.iter().map(ParamValue::type_name) {
        if !kinds.contains(&kind) {
            kinds.push(kind);
        }
    }
    Err(format!(
        "a list must hold one type (bool, integer, double or string; integers may mix with \
         doubles), got {}",
        kinds.join(", ")
    ))
}

/// Parses YAML value text into a parameter value; `Err` is the reason.
pub(crate) fn parse_value_text(text: &str) -> std::result::Result<ParamValue, String> {
    let t = text.trim();
    if let Some(rest) = t.strip_prefix('[') {
        let Some(inner) = rest.strip_suffix(']') else {
            return Err("a list must end with ']'".to_string());
        };
        let mut values = Vec::new();
        for item in flow_items(inner)? {
            values.push(match item {
                Scalar::Quoted(s) => ParamValue::Str(s),
                Scalar::Plain(s) => plain_value(&s)?,
            });
        }
        return homogeneous(values);
    }
    if t.starts_with('\'') || t.starts_with('"') {
        let chars: Vec<char> = t.chars().collect();
        let (s, next) = read_quoted(&chars, 0)?;
        if next != chars.len() {
            return Err("text after the closing quote".to_string());
        }
        return Ok(ParamValue::Str(s));
    }
    plain_value(t)
}

/// Parses a parameter value written as YAML (the `value` of `-p name:=value`): a scalar or a
/// flat, single-typed list. `name` is only used to name the parameter in the error.
pub fn parse_param_value(name: &str, text: &str) -> Result<ParamValue> {
    parse_value_text(text).map_err(|d| Error::format(&format!("parameter {name} = {text}"), d))
}

/// Converts a value that YAML has already typed (params files, launch files).
pub(crate) fn param_from_yaml(v: &Value) -> std::result::Result<ParamValue, String> {
    match v {
        Value::Bool(b) => Ok(ParamValue::Bool(*b)),
        Value::Number(n) => {
            if let Some(i) = n.as_i64() {
                Ok(ParamValue::Int(i))
            } else if n.is_f64() {
                n.as_f64()
                    .map(ParamValue::Double)
                    .ok_or_else(|| format!("number {n} is not representable"))
            } else {
                Err(format!("integer {n} is outside the 64-bit signed range"))
            }
        }
        Value::String(s) => Ok(ParamValue::Str(s.clone())),
        Value::Sequence(items) => {
            let mut values = Vec::new();
            for item in items {
                match item {
                    Value::Sequence(_) | Value::Mapping(_) => {
                        return Err(
                            "nested lists or maps are not parameter values (lists must be flat)"
                                .to_string(),
                        );
                    }
                    other => values.push(param_from_yaml(other)?),
                }
            }
            homogeneous(values)
        }
        Value::Null => Err(
            "an empty or null value has no parameter type (write '' for an empty string)"
                .to_string(),
        ),
        Value::Mapping(_) => Err("a map is not a parameter value here".to_string()),
        Value::Tagged(t) => Err(format!("YAML tag {} is not supported", t.tag)),
    }
}

/// Short one-line YAML (flow style) of a value, for messages.
/// A YAML value as written, for an error message: cut to [`ECHO_CHARS`] characters of
/// its first line (with its full size), so that an error never echoes a file.
pub(crate) fn yaml_text(v: &Value) -> String {
    let full = yaml_text_full(v);
    let first = full.lines().next().unwrap_or("");
    if first.len() == full.len() && full.chars().count() <= ECHO_CHARS {
        return full;
    }
    let cut: String = first.chars().take(ECHO_CHARS).collect();
    format!("{cut}... ({} bytes)", full.len())
}

/// Characters of a value that an error message quotes.
const ECHO_CHARS: usize = 60;

/// What a YAML value is, without its content ("a string of 1234 bytes", "a list of 3
/// items"): for errors about the shape of a whole file.
pub(crate) fn yaml_kind(v: &Value) -> String {
    match v {
        Value::Null => "an empty document".to_string(),
        Value::Bool(_) => "a boolean".to_string(),
        Value::Number(_) => "a number".to_string(),
        Value::String(s) => format!("a string of {} bytes", s.len()),
        Value::Sequence(items) => format!("a list of {} items", items.len()),
        Value::Mapping(m) => format!("a map of {} keys", m.len()),
        Value::Tagged(_) => "a tagged value".to_string(),
    }
}

fn yaml_text_full(v: &Value) -> String {
    match v {
        Value::Null => "null".to_string(),
        Value::Bool(b) => b.to_string(),
        Value::Number(n) => n.to_string(),
        Value::String(s) => s.clone(),
        Value::Sequence(items) => {
            let parts: Vec<String> = items.iter().map(yaml_text_full).collect();
            format!("[{}]", parts.join(", "))
        }
        Value::Mapping(m) => {
            let parts: Vec<String> = m
                .iter()
                .map(|(k, v)| format!("{}: {}", yaml_text_full(k), yaml_text_full(v)))
                .collect();
            format!("{{{}}}", parts.join(", "))
        }
        Value::Tagged(t) => format!("{} {}", t.tag, yaml_text_full(&t.value)),
    }
}

// ---------------------------------------------------------------------------------------------
// Names

const NAME_RULE: &str = "a ROS 2 name: tokens of letters, digits and '_' separated by '/', no \
                         token starting with a digit, no '__', no trailing '/', '~' only as a \
                         leading '~/'";

/// Validates a ROS 2 topic name, relative (`current`), absolute (`/spinwave/current`) or
/// private (`~/state`). Substitutions such as `{node}` are not supported.
pub fn validate_topic_name(name: &str) -> Result<()> {
    let bad = |reason: &str| {
        Err(Error::invalid(
            "topic name",
            format!("'{name}'"),
            &format!("{NAME_RULE} ({reason})"),
        ))
    };
    if name.is_empty() {
        return bad("it is empty");
    }
    let body = if name == "~" {
        return Ok(());
    } else if let Some(rest) = name.strip_prefix("~/") {
        rest
    } else if name.starts_with('~') {
        return bad("'~' must be followed by '/'");
    } else {
        name.strip_prefix('/').unwrap_or(name)
    };
    if let Some((_, c)) = name.chars().enumerate().find(|&(i, c)| {
        !(c.is_ascii_alphanumeric() || c == '_' || c == '/' || (c == '~' && i == 0))
    }) {
        return bad(&format!("character '{c}' is not allowed"));
    }
    if name.contains("__") {
        return bad("it contains '__'");
    }
    if body.is_empty() || name.ends_with('/') {
        return bad("it ends with '/'");
    }
    for token in body.split('/') {
        if token.is_empty() {
            return bad("it contains '//'");
        }
        if token.starts_with(|c: char| c.is_ascii_digit()) {
            return bad(&format!("token '{token}' starts with a digit"));
        }
    }
    Ok(())
}

/// Validates a node name: letters, digits and '_', not starting with a digit (rmw rules).
pub fn validate_node_name(name: &str) -> Result<()> {
    let ok = !name.is_empty()
        && name.len() <= 255
        && !name.starts_with(|c: char| c.is_ascii_digit())
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    if ok {
        Ok(())
    } else {
        Err(Error::invalid(
            "node name",
            format!("'{name}'"),
            "1 to 255 letters, digits and '_', not starting with a digit",
        ))
    }
}

/// Validates an absolute namespace and returns it normalised (`/spinwave/` -> `/spinwave`;
/// the root stays `/`).
pub fn validate_namespace(ns: &str) -> Result<String> {
    if !ns.starts_with('/') {
        return Err(Error::invalid(
            "namespace",
            format!("'{ns}'"),
            "an absolute namespace starting with '/', e.g. /spinwave",
        ));
    }
    let trimmed = ns.trim_end_matches('/');
    if trimmed.is_empty() {
        return Ok("/".to_string());
    }
    validate_topic_name(trimmed).map_err(|_| {
        Error::invalid(
            "namespace",
            format!("'{ns}'"),
            &format!("an absolute namespace, {NAME_RULE}"),
        )
    })?;
    Ok(trimmed.to_string())
}

/// Validates a parameter name (letters, digits, '_', '.' and '/').
pub(crate) fn validate_param_name(name: &str) -> std::result::Result<(), String> {
    if name.is_empty() {
        return Err("a parameter name must not be empty".to_string());
    }
    if let Some(c) = name
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || matches!(c, '_' | '.' | '/')))
    {
        return Err(format!(
            "parameter name '{name}' contains '{c}' (allowed: letters, digits, '_', '.', '/')"
        ));
    }
    Ok(())
}

/// `ns` joined with a relative `name`.
pub(crate) fn join_name(ns: &str, name: &str) -> String {
    if ns.ends_with('/') {
        format!("{ns}{name}")
    } else {
        format!("{ns}/{name}")
    }
}

/// Expands a topic name to a fully qualified one (rcl_expand_topic_name without `{}`).
fn expand_topic(topic: &str, ns: &str, node: &str) -> String {
    if topic == "~" {
        join_name(ns, node)
    } else if let Some(rest) = topic.strip_prefix("~/") {
        join_name(&join_name(ns, node), rest)
    } else if topic.starts_with('/') {
        topic.to_string()
    } else {
        join_name(ns, topic)
    }
}

/// Splits a `node:rule` prefix off a rule.
fn node_prefix(rule: &str) -> (Option<&str>, &str) {
    match rule.split_once(':') {
        Some((node, rest)) => (Some(node), rest),
        None => (None, rule),
    }
}

/// A namespace given by the node's code: "" means the root, a relative one is made absolute.
fn default_namespace(default_ns: &str) -> Result<String> {
    if default_ns.is_empty() {
        Ok("/".to_string())
    } else if default_ns.starts_with('/') {
        validate_namespace(default_ns)
    } else {
        validate_namespace(&format!("/{default_ns}"))
    }
}

// ---------------------------------------------------------------------------------------------
// --ros-args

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

fn parse_remap(rule: &str) -> Result<Remap<'_>> {
    let Some((lhs, rhs)) = rule.split_once(":=") else {
        return Err(Error::invalid(
            "--ros-args -r",
            format!("'{rule}'"),
            "from:=to, __node:=NAME or __ns:=/NAMESPACE (optionally prefixed by NODE:)",
        ));
    };
    let (node, key) = node_prefix(lhs);
    if let Some(n) = node {
        validate_node_name(n).map_err(|e| {
            Error::format(
                &format!("--ros-args -r {rule}"),
                format!("node prefix: {e}"),
            )
        })?;
    }
    let context = |e: Error| Error::format(&format!("--ros-args -r {rule}"), e);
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
    let mut i = 0;
    while i < argv.len() {
        let a = argv[i].as_str();
        if !in_ros {
            if a == "--ros-args" {
                in_ros = true;
            } else {
                rest.push(argv[i].clone());
            }
        } else if a == "--" {
            in_ros = false;
        } else if a == "--ros-args" {
            // A repeated marker inside a section changes nothing.
        } else if VALUE_FLAGS.contains(&a) {
            let Some(v) = argv.get(i + 1) else {
                return Err(Error::invalid(
                    &format!("--ros-args {a}"),
                    "(nothing: argv ends)",
                    "a value after the flag",
                ));
            };
            items.push((a, v.as_str()));
            i += 1;
        } else if !BARE_FLAGS.contains(&a) {
            let allowed: Vec<&str> = VALUE_FLAGS.iter().chain(BARE_FLAGS).copied().collect();
            return Err(Error::invalid(
                "--ros-args argument",
                format!("'{a}'"),
                &format!(
                    "one of {} (or -- to end the ROS arguments)",
                    allowed.join(", ")
                ),
            ));
        }
        i += 1;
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
        None => default_namespace(default_ns)
            .map_err(|e| Error::format("default namespace of the node", e))?,
    };
    let name = ros.node_name.as_deref().unwrap_or(default_name);
    let fqn = join_name(&ns, name);

    for &(flag, value) in &items {
        match flag {
            "-p" | "--param" => {
                let Some((lhs, text)) = value.split_once(":=") else {
                    return Err(Error::invalid(
                        "--ros-args -p",
                        format!("'{value}'"),
                        "name:=value (optionally prefixed by NODE:)",
                    ));
                };
                let (node, pname) = node_prefix(lhs);
                validate_param_name(pname)
                    .map_err(|d| Error::format(&format!("--ros-args -p {value}"), d))?;
                let v = parse_value_text(text)
                    .map_err(|d| Error::format(&format!("--ros-args -p {value}"), d))?;
                let matches = node.is_none_or(|n| {
                    (!default_name.is_empty() && n == default_name)
                        || ros.node_name.as_deref() == Some(n)
                });
                if matches {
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
                    return Err(Error::invalid(
                        "--ros-args --log-level",
                        format!("'{value}'"),
                        "[LOGGER:=]LEVEL with LEVEL one of debug, info, warn, error, fatal, unset",
                    ));
                }
                ros.log_level = Some(value.to_string());
            }
            "-e" | "--enclave" => {
                validate_namespace(value)
                    .map_err(|e| Error::format(&format!("--ros-args {flag} {value}"), e))?;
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

// ---------------------------------------------------------------------------------------------
// Params files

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
    let what = format!("params file {}", path.display());
    let text =
        crate::input_file::read_text(path, "params file", crate::input_file::MAX_TEXT_FILE_BYTES)?;
    let root: Value = serde_yaml::from_str(&text)
        .map_err(|e| Error::format(&what, format!("not valid YAML: {e}")))?;
    let mut out = Vec::new();
    match &root {
        Value::Null => {}
        Value::Mapping(m) => {
            for (k, v) in m {
                let key = key_str(k).map_err(|d| Error::format(&what, d))?;
                node_entry(&what, key, v, node_fqn, &mut out)?;
            }
        }
        other => {
            return Err(Error::format(
                &what,
                format!(
                    "the root must be a map {{NODE: {{ros__parameters: {{...}}}}}}, got {}",
                    yaml_kind(other)
                ),
            ));
        }
    }
    Ok(out)
}

fn key_str(k: &Value) -> std::result::Result<&str, String> {
    k.as_str()
        .ok_or_else(|| format!("keys must be strings, got {}", yaml_text(k)))
}

fn node_entry(
    what: &str,
    node: &str,
    v: &Value,
    fqn: &str,
    out: &mut Vec<(String, ParamValue)>,
) -> Result<()> {
    let Value::Mapping(m) = v else {
        return Err(Error::format(
            what,
            format!(
                "node entry '{node}' = {}: expected a map holding ros__parameters",
                yaml_text(v)
            ),
        ));
    };
    if let Some(params) = m.get("ros__parameters") {
        if let Some(other) = m.keys().find(|k| k.as_str() != Some("ros__parameters")) {
            return Err(Error::format(
                what,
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
            Value::Mapping(pm) => flatten(what, node, "", pm, out),
            other => Err(Error::format(
                what,
                format!(
                    "'{node}.ros__parameters' = {}: expected a map of parameters",
                    yaml_text(other)
                ),
            )),
        };
    }
    for (k, sub) in m {
        let key = key_str(k).map_err(|d| Error::format(what, d))?;
        node_entry(what, &join_name(node, key), sub, fqn, out)?;
    }
    Ok(())
}

fn flatten(
    what: &str,
    node: &str,
    prefix: &str,
    m: &serde_yaml::Mapping,
    out: &mut Vec<(String, ParamValue)>,
) -> Result<()> {
    for (k, v) in m {
        let key = key_str(k).map_err(|d| Error::format(what, d))?;
        let name = format!("{prefix}{key}");
        validate_param_name(&name)
            .map_err(|d| Error::format(what, format!("node '{node}': {d}")))?;
        match v {
            Value::Mapping(sub) => flatten(what, node, &format!("{name}."), sub, out)?,
            other => {
                let value = param_from_yaml(other).map_err(|d| {
                    Error::format(
                        what,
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

// ---------------------------------------------------------------------------------------------
// Environment

/// The DDS domain from the value of `ROS_DOMAIN_ID`: unset or empty is 0, otherwise an integer
/// 0..=232 (the range in which every RMW maps the domain to valid UDP ports).
pub fn domain_id_from(value: Option<&str>) -> Result<u16> {
    let Some(v) = value.map(str::trim).filter(|v| !v.is_empty()) else {
        return Ok(0);
    };
    match v.parse::<u16>() {
        Ok(d) if d <= 232 => Ok(d),
        _ => Err(Error::invalid(
            "ROS_DOMAIN_ID",
            format!("'{v}'"),
            "an integer 0..=232 (unset or empty means 0)",
        )),
    }
}

/// [`domain_id_from`] applied to this process's `ROS_DOMAIN_ID`.
pub fn domain_id_from_env() -> Result<u16> {
    domain_id_from(env_var("ROS_DOMAIN_ID").as_deref())
}

/// How far DDS discovery reaches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DiscoveryRange {
    /// Loopback only: the product's default, so nothing leaves the machine unless asked.
    #[default]
    Localhost,
    /// The local subnet (normal DDS multicast discovery).
    Subnet,
    /// No discovery with other processes.
    Off,
}

/// The discovery range from the values of `ROS_AUTOMATIC_DISCOVERY_RANGE` and
/// `ROS_LOCALHOST_ONLY`.
///
/// Unset, empty, `LOCALHOST` and `SYSTEM_DEFAULT` give [`DiscoveryRange::Localhost`] (unlike
/// ROS 2, whose system default is the subnet: this product binds to loopback unless the user
/// opts in), `SUBNET` gives `Subnet`, `OFF` gives `Off` (case-insensitive).
/// `ROS_LOCALHOST_ONLY=1` forces `Localhost`; it may otherwise be unset, empty or `0`.
pub fn discovery_range_from(
    automatic_discovery_range: Option<&str>,
    localhost_only: Option<&str>,
) -> Result<DiscoveryRange> {
    let range = match automatic_discovery_range
        .map(str::trim)
        .filter(|v| !v.is_empty())
    {
        None => DiscoveryRange::Localhost,
        Some(v) => match v.to_ascii_uppercase().as_str() {
            "LOCALHOST" | "SYSTEM_DEFAULT" => DiscoveryRange::Localhost,
            "SUBNET" => DiscoveryRange::Subnet,
            "OFF" => DiscoveryRange::Off,
            _ => {
                return Err(Error::invalid(
                    "ROS_AUTOMATIC_DISCOVERY_RANGE",
                    format!("'{v}'"),
                    "SUBNET, LOCALHOST, OFF or SYSTEM_DEFAULT (unset means LOCALHOST)",
                ));
            }
        },
    };
    match localhost_only.map(str::trim).filter(|v| !v.is_empty()) {
        None | Some("0") => Ok(range),
        Some("1") => Ok(DiscoveryRange::Localhost),
        Some(v) => Err(Error::invalid(
            "ROS_LOCALHOST_ONLY",
            format!("'{v}'"),
            "1 (force localhost), 0 or unset",
        )),
    }
}

/// [`discovery_range_from`] applied to this process's environment.
pub fn discovery_range_from_env() -> Result<DiscoveryRange> {
    discovery_range_from(
        env_var("ROS_AUTOMATIC_DISCOVERY_RANGE").as_deref(),
        env_var("ROS_LOCALHOST_ONLY").as_deref(),
    )
}

/// An environment variable; a value that is not UTF-8 is passed on lossily so that the
/// parser rejects it with the variable's name.
fn env_var(name: &str) -> Option<String> {
    std::env::var_os(name).map(|v| v.to_string_lossy().into_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn argv(items: &[&str]) -> Vec<String> {
        items.iter().map(|s| s.to_string()).collect()
    }

    /// A unique temporary file holding `text`.
    fn temp_file(tag: &str, text: &str) -> PathBuf {
        use std::sync::atomic::{AtomicUsize, Ordering};
        static N: AtomicUsize = AtomicUsize::new(0);
        let path = std::env::temp_dir().join(format!(
            "swrc-args-test-{}-{}-{tag}.yaml",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        std::fs::write(&path, text).unwrap();
        path
    }

    fn err_text<T: std::fmt::Debug>(r: Result<T>) -> String {
        r.unwrap_err().to_string()
    }

    #[test]
    fn yaml_scalars_are_typed_like_rcl() {
        let p = |t: &str| parse_param_value("x", t).unwrap();
        assert_eq!(p("5"), ParamValue::Int(5));
        assert_eq!(p("-3"), ParamValue::Int(-3));
        assert_eq!(p("+2"), ParamValue::Int(2));
        assert_eq!(p("5.0"), ParamValue::Double(5.0));
        assert_eq!(p("1e-9"), ParamValue::Double(1e-9));
        assert_eq!(p("1e-10"), ParamValue::Double(1e-10));
        assert_eq!(p("1.0e-12"), ParamValue::Double(1e-12));
        assert_eq!(p(".5"), ParamValue::Double(0.5));
        assert_eq!(p("-.inf"), ParamValue::Double(f64::NEG_INFINITY));
        assert_eq!(p(".inf"), ParamValue::Double(f64::INFINITY));
        assert!(p(".nan").as_f64().unwrap().is_nan());
        assert_eq!(p("true"), ParamValue::Bool(true));
        assert_eq!(p("False"), ParamValue::Bool(false));
        assert_eq!(p("yes"), ParamValue::Bool(true));
        assert_eq!(p("off"), ParamValue::Bool(false));
        assert_eq!(p("y"), ParamValue::Str("y".into()));
        assert_eq!(p("train"), ParamValue::Str("train".into()));
        assert_eq!(p("'5'"), ParamValue::Str("5".into()));
        assert_eq!(p("\"a\\tb\""), ParamValue::Str("a\tb".into()));
        assert_eq!(p("'it''s'"), ParamValue::Str("it's".into()));
        assert_eq!(p("''"), ParamValue::Str(String::new()));
        assert_eq!(p("1e"), ParamValue::Str("1e".into()));
        assert_eq!(p("0x10"), ParamValue::Str("0x10".into()));
        assert_eq!(
            p("http://host:80"),
            ParamValue::Str("http://host:80".into())
        );
    }

    #[test]
    fn yaml_lists_are_homogeneous() {
        let p = |t: &str| parse_param_value("x", t).unwrap();
        assert_eq!(p("[1, 2]"), ParamValue::IntArray(vec![1, 2]));
        assert_eq!(p("[1.0, 2.0]"), ParamValue::DoubleArray(vec![1.0, 2.0]));
        assert_eq!(p("[1, 2.5]"), ParamValue::DoubleArray(vec![1.0, 2.5]));
        assert_eq!(p("[true, no]"), ParamValue::BoolArray(vec![true, false]));
        assert_eq!(
            p("[a, 'b, c', \"5\"]"),
            ParamValue::StrArray(vec!["a".into(), "b, c".into(), "5".into()])
        );
        assert_eq!(p("[1, 2, ]"), ParamValue::IntArray(vec![1, 2]));
        for (text, needle) in [
            ("[1, a]", "one type"),
            ("[1, true]", "one type"),
            ("[1, true, 2]", "got integer, bool"),
            ("[]", "empty list"),
            ("[[1], [2]]", "nested"),
            ("[1, 2", "']'"),
            ("'abc", "unclosed"),
            ("", "null"),
            ("~", "null"),
            ("{a: 1}", "map"),
            ("99999999999999999999", "64-bit"),
            ("'a' b", "after the closing quote"),
            ("[1,,2]", "null"),
        ] {
            let e = err_text(parse_param_value("gain", text));
            assert!(e.contains("gain"), "{e}");
            assert!(e.contains(text), "{e}");
            assert!(e.contains(needle), "{text}: {e}");
        }
    }

    #[test]
    fn yaml_string_round_trips() {
        let values = vec![
            ParamValue::Bool(true),
            ParamValue::Int(-7),
            ParamValue::Double(1.0),
            ParamValue::Double(1e-12),
            ParamValue::Double(0.3),
            ParamValue::Double(1e21),
            ParamValue::Double(f64::NEG_INFINITY),
            ParamValue::Str("train".into()),
            ParamValue::Str("5".into()),
            ParamValue::Str("true".into()),
            ParamValue::Str("".into()),
            ParamValue::Str("it's".into()),
            ParamValue::Str("a, b".into()),
            ParamValue::Str(" padded ".into()),
            ParamValue::Str("x: y".into()),
            ParamValue::Str("-x".into()),
            ParamValue::Str("line\nbreak \"q\" \\".into()),
            ParamValue::Str("/spinwave/readout".into()),
            ParamValue::BoolArray(vec![true, false]),
            ParamValue::IntArray(vec![1, -2]),
            ParamValue::DoubleArray(vec![1.0, 2.5]),
            ParamValue::StrArray(vec!["a".into(), "b, c".into(), "7".into()]),
        ];
        for v in values {
            let text = v.to_yaml_string();
            assert_eq!(parse_param_value("x", &text).unwrap(), v, "{text}");
            assert_eq!(v.to_string(), text);
        }
        assert_eq!(ParamValue::Double(1.0).to_yaml_string(), "1.0");
        assert_eq!(ParamValue::Str("train".into()).to_yaml_string(), "train");
        assert_eq!(ParamValue::Str("5".into()).to_yaml_string(), "'5'");
        assert!(parse_param_value("x", ".nan").unwrap().to_yaml_string() == ".nan");
    }

    #[test]
    fn accessors_convert_only_where_lossless() {
        assert_eq!(ParamValue::Int(3).as_f64(), Some(3.0));
        assert_eq!(ParamValue::Double(3.5).as_f64(), Some(3.5));
        assert_eq!(ParamValue::Double(3.0).as_i64(), None);
        assert_eq!(ParamValue::Int(3).as_i64(), Some(3));
        assert_eq!(ParamValue::Bool(true).as_bool(), Some(true));
        assert_eq!(ParamValue::Int(1).as_bool(), None);
        assert_eq!(ParamValue::Str("a".into()).as_str(), Some("a"));
        assert_eq!(ParamValue::Int(1).as_str(), None);
        assert_eq!(ParamValue::Str("a".into()).as_f64(), None);
        assert_eq!(ParamValue::DoubleArray(vec![]).type_name(), "double_array");
    }

    #[test]
    fn splits_the_argv_that_ros2_launch_passes() {
        let a = argv(&[
            "--seed",
            "42",
            "--ros-args",
            "-r",
            "__node:=device",
            "-r",
            "__ns:=/spinwave",
            "-p",
            "n_contacts:=4",
            "-p",
            "leak_rate:=0.3",
            "-p",
            "solver.dt:=1e-12",
            "-p",
            "mode:=train",
            "-p",
            "x:=[1.0, 2.0]",
            "-r",
            "m_x:=/spinwave/readout/m_x",
        ]);
        let (rest, ros) = split_ros_args(&a).unwrap();
        assert_eq!(rest, argv(&["--seed", "42"]));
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
        let a = argv(&[
            "a",
            "--ros-args",
            "-p",
            "x:=1",
            "--",
            "b",
            "--ros-args",
            "-p",
            "x:=2",
            "--ros-args",
        ]);
        let (rest, ros) = split_ros_args(&a).unwrap();
        assert_eq!(rest, argv(&["a", "b"]));
        assert_eq!(ros.params.len(), 2);
        assert_eq!(ros.param("x"), Some(&ParamValue::Int(2)));

        let (rest, ros) = split_ros_args(&argv(&["--ros-args"])).unwrap();
        assert!(rest.is_empty());
        assert_eq!(ros, RosArgs::default());

        let (rest, ros) = split_ros_args(&argv(&["--seed", "1", "--", "x"])).unwrap();
        assert_eq!(rest, argv(&["--seed", "1", "--", "x"]));
        assert_eq!(ros, RosArgs::default());
    }

    #[test]
    fn accepts_long_forms_aliases_and_logging_flags() {
        let a = argv(&[
            "--ros-args",
            "--remap",
            "__name:=dev",
            "--remap",
            "__ns:=/spinwave/",
            "--param",
            "g:=2",
            "--log-level",
            "DEBUG",
            "--enclave",
            "/spinwave",
            "--disable-rosout-logs",
            "--log-config-file",
            "cfg.txt",
        ]);
        let (rest, ros) = split_ros_args(&a).unwrap();
        assert!(rest.is_empty());
        assert_eq!(ros.node_name.as_deref(), Some("dev"));
        assert_eq!(ros.namespace.as_deref(), Some("/spinwave"));
        assert_eq!(ros.param("g"), Some(&ParamValue::Int(2)));
        assert_eq!(ros.log_level.as_deref(), Some("DEBUG"));
        assert_eq!(ros.enclave.as_deref(), Some("/spinwave"));

        let (_, ros) = split_ros_args(&argv(&[
            "--ros-args",
            "--log-level",
            "device:=warn",
            "-e",
            "/",
        ]))
        .unwrap();
        assert_eq!(ros.log_level.as_deref(), Some("device:=warn"));
        let (_, ros) = split_ros_args(&argv(&["--ros-args", "-r", "__ns:=/"])).unwrap();
        assert_eq!(ros.namespace.as_deref(), Some("/"));
    }

    #[test]
    fn the_first_name_rule_wins_as_in_rcl() {
        let a = argv(&[
            "--ros-args",
            "-r",
            "__node:=first",
            "-r",
            "__node:=second",
            "-r",
            "__ns:=/a",
            "-r",
            "__ns:=/b",
        ]);
        let (_, ros) = split_ros_args(&a).unwrap();
        assert_eq!(ros.node_name.as_deref(), Some("first"));
        assert_eq!(ros.namespace.as_deref(), Some("/a"));
    }

    #[test]
    fn node_specific_rules_apply_to_their_node_only() {
        let a = argv(&[
            "--ros-args",
            "-r",
            "other:__node:=nope",
            "-r",
            "device:__ns:=/spinwave",
            "-p",
            "device:gain:=2",
            "-p",
            "other:gain:=3",
            "-r",
            "device:current:=/drive/current",
            "-r",
            "other:current:=/wrong",
        ]);
        let (_, ros) = split_ros_args_for(&a, "/", "device").unwrap();
        assert_eq!(ros.node_name, None);
        assert_eq!(ros.namespace.as_deref(), Some("/spinwave"));
        assert_eq!(ros.params, vec![("gain".to_string(), ParamValue::Int(2))]);
        assert_eq!(
            ros.resolve_topic("/", "device", "current").unwrap(),
            "/drive/current"
        );
        assert_eq!(
            ros.resolve_topic("/", "other", "current").unwrap(),
            "/wrong"
        );
        assert_eq!(
            ros.resolve_topic("/", "third", "current").unwrap(),
            "/spinwave/current"
        );
        // Without a code name, node-specific name and parameter rules cannot match.
        let (_, ros) = split_ros_args(&a).unwrap();
        assert_eq!(ros.namespace, None);
        assert!(ros.params.is_empty());
    }

    #[test]
    fn argv_errors_name_the_argument_and_the_allowed_forms() {
        let cases: &[(&[&str], &[&str])] = &[
            (
                &["--ros-args", "--bogus"],
                &["--bogus", "-r", "--params-file"],
            ),
            (&["--ros-args", "-r"], &["-r", "a value"]),
            (&["--ros-args", "-p"], &["-p", "a value"]),
            (&["--ros-args", "-r", "foo"], &["'foo'", "from:=to"]),
            (
                &["--ros-args", "-r", "__ns:=spinwave"],
                &["__ns", "'spinwave'", "absolute"],
            ),
            (
                &["--ros-args", "-r", "__node:=1dev"],
                &["__node", "'1dev'", "digit"],
            ),
            (&["--ros-args", "-r", "a b:=c"], &["a b", "character ' '"]),
            (&["--ros-args", "-r", "x:=y__z"], &["y__z", "'__'"]),
            (&["--ros-args", "-p", "x=1"], &["'x=1'", "name:=value"]),
            (
                &["--ros-args", "-p", "x:=[1, a]"],
                &["x:=[1, a]", "one type"],
            ),
            (
                &["--ros-args", "-p", "bad name:=1"],
                &["bad name", "allowed"],
            ),
            (
                &["--ros-args", "--log-level", "loud"],
                &["--log-level", "'loud'", "debug"],
            ),
            (&["--ros-args", "-e", "enc"], &["-e enc", "absolute"]),
        ];
        for (a, needles) in cases {
            let e = err_text(split_ros_args(&argv(a)));
            for n in *needles {
                assert!(e.contains(n), "{a:?}: '{e}' lacks '{n}'");
            }
        }
    }

    #[test]
    fn resolves_relative_absolute_and_private_names() {
        let none = RosArgs::default();
        assert_eq!(
            none.resolve_topic("/spinwave", "device", "current")
                .unwrap(),
            "/spinwave/current"
        );
        assert_eq!(
            none.resolve_topic("/", "device", "current").unwrap(),
            "/current"
        );
        assert_eq!(none.resolve_topic("", "device", "a/b").unwrap(), "/a/b");
        assert_eq!(
            none.resolve_topic("spinwave", "device", "a").unwrap(),
            "/spinwave/a"
        );
        assert_eq!(
            none.resolve_topic("/spinwave", "device", "/x").unwrap(),
            "/x"
        );
        assert_eq!(
            none.resolve_topic("/spinwave", "device", "~/state")
                .unwrap(),
            "/spinwave/device/state"
        );
        assert_eq!(none.resolve_topic("/", "device", "~").unwrap(), "/device");

        // __ns and __node replace the code's namespace and name.
        let (_, ros) = split_ros_args(&argv(&[
            "--ros-args",
            "-r",
            "__ns:=/lab",
            "-r",
            "__node:=dev",
        ]))
        .unwrap();
        assert_eq!(
            ros.resolve_topic("/spinwave", "device", "current").unwrap(),
            "/lab/current"
        );
        assert_eq!(
            ros.resolve_topic("/", "device", "~/state").unwrap(),
            "/lab/dev/state"
        );

        assert!(
            none.resolve_topic("/", "device", "1bad")
                .unwrap_err()
                .to_string()
                .contains("'1bad'")
        );
        assert!(
            none.resolve_topic("/", "9node", "x")
                .unwrap_err()
                .to_string()
                .contains("'9node'")
        );
        assert!(none.resolve_topic("rel//x", "device", "x").is_err());
    }

    #[test]
    fn remaps_compare_expanded_names_and_the_first_match_wins() {
        let (_, ros) = split_ros_args(&argv(&[
            "--ros-args",
            "-r",
            "__ns:=/spinwave",
            "-r",
            "current:=/drive/current",
            "-r",
            "current:=/never",
            "-r",
            "/spinwave/input:=feed",
            "-r",
            "~/state:=status",
            "-r",
            "/abs:=~/private",
        ]))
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
    fn validates_topic_names() {
        for ok in [
            "a",
            "/a/b",
            "~/a",
            "~",
            "_hidden",
            "a1/b_2",
            "/spinwave/readout/m_x",
        ] {
            validate_topic_name(ok).unwrap();
        }
        for (bad, why) in [
            ("", "empty"),
            ("1abc", "digit"),
            ("a/2b", "digit"),
            ("a__b", "'__'"),
            ("a//b", "'//'"),
            ("a/", "ends with"),
            ("/", "ends with"),
            ("a~", "'~'"),
            ("~x", "'~'"),
            ("a b", "' '"),
            ("a-b", "'-'"),
            ("{node}/x", "'{'"),
        ] {
            let e = err_text(validate_topic_name(bad));
            assert!(e.contains(&format!("'{bad}'")), "{e}");
            assert!(e.contains(why), "{bad}: {e}");
        }
        validate_node_name("device_1").unwrap();
        assert!(err_text(validate_node_name("a/b")).contains("'a/b'"));
        assert_eq!(validate_namespace("/a/b/").unwrap(), "/a/b");
        assert!(err_text(validate_namespace("/a//b")).contains("'/a//b'"));
    }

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
        assert_eq!(
            names,
            [
                "use_sim_time",
                "gain",
                "n_contacts",
                "solver.dt",
                "solver.method",
                "solver.tol",
                "names",
                "flags",
                "ids",
                "gain",
                "bare",
                "nested_ns",
                "star"
            ]
        );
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
        // serde_yaml reads YAML 1.2, where an unquoted `yes` in a file is a string.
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
        let cases = [
            ("- a\n- b\n", vec!["root must be a map"]),
            (
                "/n:\n  ros__parameters:\n    x: [1, a]\n",
                vec!["'x'", "[1, a]", "one type"],
            ),
            ("/n:\n  ros__parameters:\n    x:\n", vec!["'x'", "null"]),
            (
                "/n:\n  ros__parameters:\n    x: [[1]]\n",
                vec!["'x'", "nested"],
            ),
            ("/n: 5\n", vec!["'/n'", "5", "ros__parameters"]),
            (
                "/n:\n  ros__parameters: {x: 1}\n  extra: 2\n",
                vec!["extra", "ros__parameters"],
            ),
            ("/n:\n  ros__parameters: 7\n", vec!["ros__parameters", "7"]),
            ("/n: {ros__parameters: {a: 1}\n", vec!["not valid YAML"]),
        ];
        for (text, needles) in cases {
            let path = temp_file("err", text);
            let e = err_text(read_params_file(&path, "/n"));
            assert!(e.contains(&path.display().to_string()), "{e}");
            for n in needles {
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

    #[test]
    fn params_files_on_the_command_line_follow_argv_order() {
        let path = temp_file(
            "argv",
            "/spinwave/device:\n  ros__parameters:\n    gain: 5\n    seed: 1\n",
        );
        let p = path.display().to_string();
        let a = argv(&[
            "--ros-args",
            "-p",
            "gain:=1",
            "--params-file",
            &p,
            "-p",
            "seed:=7",
            "-r",
            "__ns:=/spinwave",
        ]);
        let (_, ros) = split_ros_args_for(&a, "/", "device").unwrap();
        assert_eq!(ros.param("gain"), Some(&ParamValue::Int(5)));
        assert_eq!(ros.param("seed"), Some(&ParamValue::Int(7)));
        assert_eq!(ros.params_files, vec![path.clone()]);
        // Unknown node name: entries keyed by a name cannot match.
        let (_, ros) = split_ros_args(&a).unwrap();
        assert_eq!(ros.param("gain"), Some(&ParamValue::Int(1)));
        let bad = argv(&["--ros-args", "--params-file", "/nonexistent/swrc.yaml"]);
        assert!(err_text(split_ros_args(&bad)).contains("/nonexistent/swrc.yaml"));
        std::fs::remove_file(path).unwrap();
    }

    #[test]
    fn domain_id_parsing() {
        assert_eq!(domain_id_from(None).unwrap(), 0);
        assert_eq!(domain_id_from(Some("")).unwrap(), 0);
        assert_eq!(domain_id_from(Some(" 7 ")).unwrap(), 7);
        assert_eq!(domain_id_from(Some("232")).unwrap(), 232);
        for bad in ["233", "-1", "abc", "1.5", "70000"] {
            let e = err_text(domain_id_from(Some(bad)));
            assert!(
                e.contains("ROS_DOMAIN_ID") && e.contains(bad) && e.contains("0..=232"),
                "{e}"
            );
        }
    }

    #[test]
    fn discovery_range_parsing() {
        use DiscoveryRange::*;
        assert_eq!(discovery_range_from(None, None).unwrap(), Localhost);
        assert_eq!(discovery_range_from(Some(""), Some("")).unwrap(), Localhost);
        assert_eq!(discovery_range_from(Some("SUBNET"), None).unwrap(), Subnet);
        assert_eq!(
            discovery_range_from(Some("subnet"), Some("0")).unwrap(),
            Subnet
        );
        assert_eq!(
            discovery_range_from(Some("LOCALHOST"), None).unwrap(),
            Localhost
        );
        assert_eq!(discovery_range_from(Some("OFF"), None).unwrap(), Off);
        assert_eq!(
            discovery_range_from(Some("SYSTEM_DEFAULT"), None).unwrap(),
            Localhost
        );
        assert_eq!(
            discovery_range_from(Some("SUBNET"), Some("1")).unwrap(),
            Localhost
        );
        assert_eq!(
            discovery_range_from(Some("OFF"), Some("1")).unwrap(),
            Localhost
        );
        assert_eq!(DiscoveryRange::default(), Localhost);
        let e = err_text(discovery_range_from(Some("WAN"), None));
        assert!(
            e.contains("ROS_AUTOMATIC_DISCOVERY_RANGE")
                && e.contains("WAN")
                && e.contains("SUBNET")
        );
        let e = err_text(discovery_range_from(None, Some("true")));
        assert!(
            e.contains("ROS_LOCALHOST_ONLY") && e.contains("true"),
            "{e}"
        );
    }
}
