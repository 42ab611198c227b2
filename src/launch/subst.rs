// Launch substitutions are defined by Python's launch package; no Rust crate implements them.
//! Launch substitutions: `$(name arg…)` parsed into a template and evaluated against the scope
//! and file they appear in. `$(eval)` is in `launch::expr`.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

use crate::error::launch::{Input, LaunchError};
use crate::launch::expr::{MAX_SUBST_DEPTH, bool_text, eval_expr};

/// The process environment as substitutions read it (a stand-in in tests).
pub(crate) type EnvLookup<'a> = &'a dyn Fn(&str) -> Option<String>;

/// What a substitution reads: the scope it is evaluated in and the file it is in.
pub(crate) struct Context<'a> {
    /// Launch arguments and variables in scope (`$(var)`).
    pub vars: &'a BTreeMap<String, String>,
    /// `set_env`s in scope, in order; the last one for a name wins over `env` (`$(env)`).
    pub set_env: &'a [(String, String)],
    /// The process environment (`$(env)`, and `SWRC_SHARE` for `$(find-pkg-share)`).
    pub env: EnvLookup<'a>,
    /// The file's directory (`$(dirname)`).
    pub dir: &'a Path,
    /// The file (`$(filename)`, and errors).
    pub file: &'a Input,
    /// Where in the file the text is, for errors.
    pub loc: &'a str,
}

const SUBSTITUTIONS: &str = "var, env, dirname, filename, anon, not, and, or, any, all, equals, \
                             not-equals, eval, find-pkg-share";

/// A parsed template: literal text and `$(name arg…)`, where each argument is itself a
/// template (quotes group words; substitutions nest).
#[derive(Debug)]
enum Part {
    Text(String),
    Sub(String, Vec<Vec<Part>>),
}

/// A parse result; `Err` is the character where the template stops parsing, and why.
type Parsed<T> = std::result::Result<T, (usize, String)>;

fn parse_template(text: &str) -> Parsed<Vec<Part>> {
    let chars: Vec<char> = text.chars().collect();
    let (mut parts, mut buf, mut i) = (Vec::new(), String::new(), 0);
    while i < chars.len() {
        if opens_sub(&chars, i) {
            i = sub_into(&chars, i, 1, &mut buf, &mut parts)?;
        } else {
            buf.push(chars[i]);
            i += 1;
        }
    }
    flush(&mut buf, &mut parts);
    Ok(parts)
}

/// Whether a `$(` starts at `c[i]`.
fn opens_sub(c: &[char], i: usize) -> bool {
    c[i] == '$' && c.get(i + 1) == Some(&'(')
}

/// Moves the literal text gathered in `buf` to `parts`.
fn flush(buf: &mut String, parts: &mut Vec<Part>) {
    if !buf.is_empty() {
        parts.push(Part::Text(std::mem::take(buf)));
    }
}

/// Parses the substitution whose `$(` is at `c[i]` into `parts`, after the text in `buf`;
/// returns the index after its `)`.
fn sub_into(
    c: &[char],
    i: usize,
    depth: usize,
    buf: &mut String,
    parts: &mut Vec<Part>,
) -> Parsed<usize> {
    flush(buf, parts);
    let (p, next) = parse_sub(c, i + 2, depth)?;
    parts.push(p);
    Ok(next)
}

/// Parses a substitution whose `$(` ends just before `i`; returns it and the index after `)`.
fn parse_sub(c: &[char], mut i: usize, depth: usize) -> Parsed<(Part, usize)> {
    if depth > MAX_SUBST_DEPTH {
        let why = format!("substitutions nest deeper than {MAX_SUBST_DEPTH}");
        return Err((i, why));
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
        return Err((i, "expected a substitution name after '$('".to_string()));
    }
    let mut args = Vec::new();
    loop {
        let start = i;
        while i < c.len() && c[i].is_whitespace() {
            i += 1;
        }
        match c.get(i) {
            None => return Err((i, format!("unclosed '$({name}': missing ')'"))),
            Some(')') => return Ok((Part::Sub(name, args), i + 1)),
            Some(_) if i == start => {
                let why = format!("expected a space or ')' after '$({name}', got '{}'", c[i]);
                return Err((i, why));
            }
            Some(_) => {
                let (arg, next) = parse_arg(c, i, depth)?;
                args.push(arg);
                i = next;
            }
        }
    }
}

fn parse_arg(c: &[char], mut i: usize, depth: usize) -> Parsed<(Vec<Part>, usize)> {
    let (mut parts, mut buf) = (Vec::new(), String::new());
    while i < c.len() {
        let ch = c[i];
        if ch.is_whitespace() || ch == ')' {
            break;
        }
        if opens_sub(c, i) {
            i = sub_into(c, i, depth + 1, &mut buf, &mut parts)?;
            continue;
        }
        if ch == '\'' || ch == '"' {
            i += 1;
            loop {
                match c.get(i) {
                    None => {
                        return Err((i, format!("unclosed {ch} quote in a substitution argument")));
                    }
                    Some(&q) if q == ch => {
                        i += 1;
                        break;
                    }
                    Some('$') if opens_sub(c, i) => {
                        i = sub_into(c, i, depth + 1, &mut buf, &mut parts)?;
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

/// Numbers `$(anon)` names over the whole process, so two launches never share one.
static ANON_COUNTER: AtomicUsize = AtomicUsize::new(0);

/// Expands every `$(…)` in `text`. `anon` holds the `$(anon)` names given so far in this
/// launch.
pub(crate) fn expand(
    text: &str,
    cx: &Context<'_>,
    anon: &mut HashMap<String, String>,
) -> crate::Result<String> {
    if !text.contains("$(") {
        return Ok(text.to_string());
    }
    let parts = parse_template(text).map_err(|(at, detail)| {
        let (file, loc, text) = (cx.file.clone(), cx.loc.to_string(), text.to_string());
        LaunchError::Template {
            file,
            loc,
            text,
            at,
            detail,
        }
    })?;
    let text: std::result::Result<String, _> =
        parts.iter().map(|p| eval_part(cx, anon, p)).collect();
    Ok(text?)
}

fn eval_part(
    cx: &Context<'_>,
    anon: &mut HashMap<String, String>,
    p: &Part,
) -> std::result::Result<String, LaunchError> {
    let (name, args) = match p {
        Part::Text(t) => return Ok(t.clone()),
        Part::Sub(name, args) => (name, args),
    };
    // Each argument is a template of its own: its parts evaluated and joined.
    let vals = args
        .iter()
        .map(|a| a.iter().map(|q| eval_part(cx, anon, q)).collect())
        .collect::<std::result::Result<Vec<String>, _>>()?;
    let shown = format!(
        "$({name}{})",
        vals.iter().map(|v| format!(" {v}")).collect::<String>()
    );
    let err = |detail: String| {
        let (file, loc, sub) = (cx.file.clone(), cx.loc.to_string(), shown.clone());
        LaunchError::Substitution {
            file,
            loc,
            sub,
            detail,
        }
    };
    let count = |lo: usize, hi: usize| {
        if (lo..=hi).contains(&vals.len()) {
            return Ok(());
        }
        let want = match hi {
            _ if lo == hi => lo.to_string(),
            usize::MAX => format!("at least {lo}"),
            _ => format!("{lo} to {hi}"),
        };
        Err(err(format!("takes {want} argument(s), got {}", vals.len())))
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
            cx.vars.get(&vals[0]).cloned().ok_or_else(|| {
                let known: Vec<&str> = cx.vars.keys().map(String::as_str).collect();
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
            let scoped = cx
                .set_env
                .iter()
                .rev()
                .find(|(k, _)| *k == vals[0])
                .map(|(_, v)| v.clone());
            match scoped.or_else(|| (cx.env)(&vals[0])) {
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
            Ok(cx.dir.display().to_string())
        }
        "filename" => {
            count(0, 0)?;
            match cx.file {
                Input::LaunchFile(p) => Ok(p.display().to_string()),
                _ => Err(err(
                    "only available in a launch file, not launch text".to_string()
                )),
            }
        }
        "anon" => {
            count(1, 1)?;
            let base = vals[0].clone();
            Ok(anon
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
            let bools = vals
                .iter()
                .map(|v| boolean(v))
                .collect::<Result<Vec<_>, _>>()?;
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
            eval_expr(&expr).map_err(|at| {
                let (file, loc) = (cx.file.clone(), cx.loc.to_string());
                LaunchError::Expression {
                    file,
                    loc,
                    expr,
                    at,
                }
            })
        }
        "find-pkg-share" => {
            count(1, 1)?;
            match (cx.env)("SWRC_SHARE").filter(|v| !v.is_empty()) {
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

/// `true`/`1` and `false`/`0`, case-insensitive: conditions and boolean substitutions.
pub(crate) fn parse_bool(s: &str) -> Option<bool> {
    match s.trim().to_ascii_lowercase().as_str() {
        "true" | "1" => Some(true),
        "false" | "0" => Some(false),
        _ => None,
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
