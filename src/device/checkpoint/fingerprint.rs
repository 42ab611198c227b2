//! What differs between the fingerprint of a checkpoint and of this run, for the error.

/// What differs between two fingerprints, for the error: the JSON keys whose values
/// differ where the fingerprints (or their lines) are JSON, else the first differing line.
pub(super) fn fingerprint_difference(saved: &str, this: &str) -> String {
    let mut diffs = Vec::new();
    match (
        serde_json::from_str::<serde_json::Value>(saved),
        serde_json::from_str::<serde_json::Value>(this),
    ) {
        (Ok(a), Ok(b)) => json_diffs("", &a, &b, &mut diffs),
        _ => {
            let (a, b): (Vec<_>, Vec<_>) = (saved.lines().collect(), this.lines().collect());
            for i in 0..a.len().max(b.len()) {
                let (x, y) = (a.get(i).copied(), b.get(i).copied());
                if x == y {
                    continue;
                }
                match (labelled_json(x), labelled_json(y)) {
                    (Some((l, p)), Some((m, q))) if l == m => json_diffs("", &p, &q, &mut diffs),
                    _ => diffs.push(format!(
                        "line {}: {} there, {} here",
                        i + 1,
                        quote(x),
                        quote(y)
                    )),
                }
            }
        }
    }
    const SHOWN: usize = 6;
    let more = diffs.len().saturating_sub(SHOWN);
    diffs.truncate(SHOWN);
    let mut text = if diffs.is_empty() {
        "the settings, task or input differ".to_string()
    } else {
        diffs.join("; ")
    };
    if more > 0 {
        text.push_str(&format!("; and {more} more"));
    }
    text
}

/// A fingerprint line that is JSON after an optional label (`config {...}`): the label
/// and the value.
fn labelled_json(line: Option<&str>) -> Option<(&str, serde_json::Value)> {
    let line = line?;
    let at = line.find(['{', '['])?;
    let value = serde_json::from_str(&line[at..]).ok()?;
    Some((line[..at].trim(), value))
}

/// A line of a fingerprint for a message: quoted and cut to 80 characters.
fn quote(line: Option<&str>) -> String {
    match line {
        None => "nothing".to_string(),
        Some(l) if l.chars().count() > 80 => {
            format!("{:?}...", l.chars().take(80).collect::<String>())
        }
        Some(l) => format!("{l:?}"),
    }
}

/// Appends `path: a there, b here` for every leaf where `a` and `b` differ.
fn json_diffs(path: &str, a: &serde_json::Value, b: &serde_json::Value, out: &mut Vec<String>) {
    use serde_json::Value;
    if a == b {
        return;
    }
    if let (Value::Object(x), Value::Object(y)) = (a, b) {
        let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
        keys.sort();
        keys.dedup();
        for k in keys {
            let p = if path.is_empty() {
                k.clone()
            } else {
                format!("{path}.{k}")
            };
            match (x.get(k), y.get(k)) {
                (Some(u), Some(v)) => json_diffs(&p, u, v, out),
                (u, v) => out.push(format!("{p}: {} there, {} here", show(u), show(v))),
            }
        }
        return;
    }
    let p = if path.is_empty() { "value" } else { path };
    out.push(format!(
        "{p}: {} there, {} here",
        show(Some(a)),
        show(Some(b))
    ));
}

fn show(v: Option<&serde_json::Value>) -> String {
    match v {
        None => "absent".to_string(),
        Some(v) => {
            let s = v.to_string();
            if s.chars().count() > 60 {
                format!("{}...", s.chars().take(60).collect::<String>())
            } else {
                s
            }
        }
    }
}
