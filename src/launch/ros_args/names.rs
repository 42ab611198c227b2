// The ROS 2 name rules (rcl/rmw validation and expansion) have no Rust implementation.
//! ROS 2 names: topic, node, namespace and parameter name validation and expansion.

use crate::Result;
use crate::error::launch::LaunchError;

const NAME_RULE: &str = "a ROS 2 name: tokens of letters, digits and '_' separated by '/', no \
                         token starting with a digit, no '__', no trailing '/', '~' only as a \
                         leading '~/'";

/// A [`LaunchError::Name`]: `name`, a `kind` of name, breaks `rule`.
fn bad_name<T>(kind: &'static str, name: &str, rule: String) -> Result<T> {
    let name = name.to_string();
    Err(LaunchError::Name { kind, name, rule }.into())
}

/// Validates a ROS 2 topic name, relative (`current`), absolute (`/spinwave/current`) or
/// private (`~/state`). Substitutions such as `{node}` are not supported.
pub fn validate_topic_name(name: &str) -> Result<()> {
    let bad = |reason: &str| bad_name("topic name", name, format!("{NAME_RULE} ({reason})"));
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
        let rule = "1 to 255 letters, digits and '_', not starting with a digit";
        bad_name("node name", name, rule.to_string())
    }
}

/// Validates an absolute namespace and returns it normalised (`/spinwave/` -> `/spinwave`;
/// the root stays `/`).
pub fn validate_namespace(ns: &str) -> Result<String> {
    if !ns.starts_with('/') {
        let rule = "an absolute namespace starting with '/', e.g. /spinwave";
        return bad_name("namespace", ns, rule.to_string());
    }
    let trimmed = ns.trim_end_matches('/');
    if trimmed.is_empty() {
        return Ok("/".to_string());
    }
    if validate_topic_name(trimmed).is_err() {
        let rule = format!("an absolute namespace, {NAME_RULE}");
        return bad_name("namespace", ns, rule);
    }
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
pub(super) fn expand_topic(topic: &str, ns: &str, node: &str) -> String {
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
pub(super) fn node_prefix(rule: &str) -> (Option<&str>, &str) {
    rule.split_once(':')
        .map_or((None, rule), |(node, rest)| (Some(node), rest))
}

/// A namespace given by the node's code: "" means the root, a relative one is made absolute.
pub(super) fn default_namespace(default_ns: &str) -> Result<String> {
    let relative = default_ns.strip_prefix('/').unwrap_or(default_ns);
    validate_namespace(&format!("/{relative}"))
}
