// rcl's typing of YAML parameter values (YAML 1.1 booleans, flat one-typed lists) is in no crate.
//! ROS 2 parameter values and the YAML text they are written in (the `-p` value, re-read launch
//! strings), typed the way rcl types them; messages quote YAML values briefly.

use serde_norway::Value;

use crate::Result;
use crate::error::launch::LaunchError;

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

/// Why a list or map inside a list is no parameter value.
pub(crate) const NESTED: &str =
    "nested lists or maps are not parameter values (lists must be flat)";
/// Why an empty or null value is no parameter value.
const NULL: &str = "an empty or null value has no parameter type (write '' for an empty string)";

/// One YAML scalar as written: a quoted scalar is always a string.
enum Scalar {
    Quoted(String),
    Plain(String),
}

/// Types an unquoted scalar like rcl/launch do (YAML 1.1 booleans, decimal integers, floats
/// with `.` or exponent); `Err` is the reason it is not a parameter value.
fn plain_value(s: &str) -> std::result::Result<ParamValue, String> {
    match s {
        "" | "~" | "null" | "Null" | "NULL" => Err(NULL.to_string()),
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
    let body = s.strip_prefix(['+', '-']).unwrap_or(s);
    if matches!(body, ".inf" | ".Inf" | ".INF") {
        let sign = if s.starts_with('-') { -1.0 } else { 1.0 };
        return Some(sign * f64::INFINITY);
    }
    let (mantissa, exponent) = match body.find(['e', 'E']) {
        Some(k) => (&body[..k], Some(&body[k + 1..])),
        None => (body, None),
    };
    let (int, frac) = mantissa
        .split_once('.')
        .map_or((mantissa, None), |(i, f)| (i, Some(f)));
    let digits = |t: &str| t.bytes().all(|c| c.is_ascii_digit());
    let fits = digits(int)
        && frac.is_none_or(digits)
        && int.len() + frac.map_or(0, str::len) > 0
        && exponent.is_none_or(|e| {
            let e = e.strip_prefix(['+', '-']).unwrap_or(e);
            !e.is_empty() && digits(e)
        })
        && (frac.is_some() || exponent.is_some());
    if !fits {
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
                '\\' | '"' | '/' | '\'' | ' ' => out.push(e),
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
    let skip_blanks = |i: usize| i + chars[i..].iter().take_while(|c| c.is_whitespace()).count();
    let mut items = Vec::new();
    let mut i = 0;
    loop {
        i = skip_blanks(i);
        if i >= chars.len() {
            // "[]" or a trailing comma, both valid YAML.
            return Ok(items);
        }
        if chars[i] == '\'' || chars[i] == '"' {
            let (s, next) = read_quoted(&chars, i)?;
            items.push(Scalar::Quoted(s));
            i = skip_blanks(next);
            match chars.get(i) {
                None => return Ok(items),
                Some(',') => i += 1,
                Some(c) => return Err(format!("unexpected '{c}' after a quoted list element")),
            }
        } else {
            let end = chars[i..]
                .iter()
                .position(|&c| c == ',')
                .map_or(chars.len(), |k| i + k);
            let s: String = chars[i..end].iter().collect();
            if s.contains(['[', ']', '{', '}']) {
                return Err(NESTED.to_string());
            }
            items.push(Scalar::Plain(s.trim().to_string()));
            i = (end + 1).min(chars.len());
        }
    }
}

/// Turns scalar values into one homogeneous array (integers promote into a double list).
pub(crate) fn homogeneous(items: Vec<ParamValue>) -> std::result::Result<ParamValue, String> {
    if items.is_empty() {
        return Err("an empty list has no element type (give at least one element)".to_string());
    }
    // An array type fits when every element converts; `as_f64` converts integers too.
    if let Some(b) = items.iter().map(ParamValue::as_bool).collect() {
        return Ok(ParamValue::BoolArray(b));
    }
    if let Some(i) = items.iter().map(ParamValue::as_i64).collect() {
        return Ok(ParamValue::IntArray(i));
    }
    if let Some(x) = items.iter().map(ParamValue::as_f64).collect() {
        return Ok(ParamValue::DoubleArray(x));
    }
    if let Some(s) = items
        .iter()
        .map(|v| v.as_str().map(str::to_string))
        .collect()
    {
        return Ok(ParamValue::StrArray(s));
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
        let values = flow_items(inner)?.into_iter().map(|item| match item {
            Scalar::Quoted(s) => Ok(ParamValue::Str(s)),
            Scalar::Plain(s) => plain_value(&s),
        });
        return homogeneous(values.collect::<std::result::Result<_, _>>()?);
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
    parse_value_text(text).map_err(|detail| {
        let (name, text) = (name.to_string(), text.to_string());
        LaunchError::ParamText { name, text, detail }.into()
    })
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
        Value::Sequence(items) => homogeneous(
            items
                .iter()
                .map(|item| match item {
                    Value::Sequence(_) | Value::Mapping(_) => Err(NESTED.to_string()),
                    other => param_from_yaml(other),
                })
                .collect::<std::result::Result<_, _>>()?,
        ),
        Value::Null => Err(NULL.to_string()),
        Value::Mapping(_) => Err("a map is not a parameter value here".to_string()),
        Value::Tagged(t) => Err(format!("YAML tag {} is not supported", t.tag)),
    }
}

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
