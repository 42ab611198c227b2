//! The layering of docs/ARCHITECTURE.md, checked on the source: every `crate::`,
//! `super::` and child-module path outside test code is resolved to the file that defines
//! it; the test fails on an import cycle between files or an import from a lower layer
//! into a higher one.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Layers, lowest first; a file may import its own layer (without cycles) and those below.
/// A file belongs to the longest prefix of its module path listed here.
const LAYERS: &[(&str, &[&str])] = &[
    (
        "foundation",
        &[
            "error",
            "sys",
            "progress",
            "physics",
            "geometry",
            "linalg",
            "input_file",
            "wire",
            "named",
        ],
    ),
    (
        "models",
        &["device", "micromag", "response", "kernel", "reservoir"],
    ),
    (
        "experiments",
        &[
            "config",
            "tasks",
            "protocol",
            "validation",
            "device::factory",
        ],
    ),
    ("outputs", &["recording", "plot", "output"]),
    ("middleware", &["launch", "ros"]),
    ("application", &["cli", "sweep", "bench"]),
];

/// A source file: its module path (`["micromag", "solver"]`), whether it is a `mod.rs` /
/// `lib.rs` (its children sit below it), and its code without comments and test modules.
struct Source {
    module: Vec<String>,
    is_dir_module: bool,
    code: String,
}

fn src_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

fn collect(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            if p.file_name().is_some_and(|n| n != "bin") {
                collect(&p, out);
            }
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// Drops comments, string and char literals, and everything from the first
/// `#[cfg(test)]` or `#[cfg(all(test, ...))]` on (test modules close every file here).
fn strip(text: &str) -> String {
    let cut = ["#[cfg(test)]", "#[cfg(all(test"]
        .iter()
        .filter_map(|m| text.find(m))
        .min();
    let text = match cut {
        Some(i) => &text[..i],
        None => text,
    };
    let b = text.as_bytes();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'/' && b.get(i + 1) == Some(&b'/') {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if b[i] == b'/' && b.get(i + 1) == Some(&b'*') {
            i += 2;
            while i + 1 < b.len() && !(b[i] == b'*' && b[i + 1] == b'/') {
                i += 1;
            }
            i += 2;
        } else if b[i] == b'r' && matches!(b.get(i + 1), Some(b'"') | Some(b'#')) && {
            let prev = if i == 0 { b' ' } else { b[i - 1] };
            !(prev.is_ascii_alphanumeric() || prev == b'_')
        } {
            // A raw string r"..." or r#"..."#.
            let mut j = i + 1;
            let mut hashes = 0;
            while b.get(j) == Some(&b'#') {
                hashes += 1;
                j += 1;
            }
            if b.get(j) != Some(&b'"') {
                out.push(b[i] as char);
                i += 1;
                continue;
            }
            j += 1;
            loop {
                if j >= b.len() {
                    break;
                }
                if b[j] == b'"' && (0..hashes).all(|h| b.get(j + 1 + h) == Some(&b'#')) {
                    j += 1 + hashes;
                    break;
                }
                j += 1;
            }
            out.push_str("\"\"");
            i = j;
        } else if b[i] == b'"' {
            i += 1;
            while i < b.len() && b[i] != b'"' {
                if b[i] == b'\\' {
                    i += 1;
                }
                i += 1;
            }
            i += 1;
            out.push_str("\"\"");
        } else if b[i] == b'\'' && (b.get(i + 2) == Some(&b'\'') || (b.get(i + 1) == Some(&b'\\')))
        {
            // A char literal ('a', '\n', '\u{..}'), not a lifetime.
            i += 1;
            while i < b.len() && b[i] != b'\'' {
                if b[i] == b'\\' {
                    i += 1;
                }
                i += 1;
            }
            i += 1;
            out.push_str("' '");
        } else {
            out.push(b[i] as char);
            i += 1;
        }
    }
    out
}

fn load() -> BTreeMap<PathBuf, Source> {
    let root = src_dir();
    let mut files = Vec::new();
    collect(&root, &mut files);
    let mut out = BTreeMap::new();
    for f in files {
        let rel = f.strip_prefix(&root).unwrap();
        let mut module: Vec<String> = rel
            .iter()
            .map(|s| s.to_string_lossy().trim_end_matches(".rs").to_string())
            .collect();
        let last = module.last().cloned().unwrap();
        let is_dir_module = last == "mod" || (module.len() == 1 && last == "lib");
        if is_dir_module {
            module.pop();
        }
        if module == ["main"] {
            continue;
        }
        let code = without_reexports(&strip(&std::fs::read_to_string(&f).unwrap()));
        out.insert(
            rel.to_path_buf(),
            Source {
                module,
                is_dir_module,
                code,
            },
        );
    }
    out
}

/// Drops `pub use ...;` statements: a module re-exporting its children's items is their
/// facade, not a user of them, so it adds no edge.
fn without_reexports(code: &str) -> String {
    let mut out = String::with_capacity(code.len());
    let mut rest = code;
    while let Some(i) = rest.find("pub use ") {
        let at_line_start = rest[..i]
            .chars()
            .next_back()
            .is_none_or(|c| c == '\n' || c == ' ');
        out.push_str(&rest[..i]);
        let end = rest[i..].find(';').map_or(rest.len(), |j| i + j + 1);
        if !at_line_start {
            out.push_str(&rest[i..end]);
        }
        rest = &rest[end..];
    }
    out.push_str(rest);
    out
}

fn is_ident(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// Every path that starts at `start` in `code` (`start::a::b`, `start::{a, b::{c}}`), as
/// segment lists after `start`.
fn paths_after(code: &str, start: &str) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    let pat = format!("{start}::");
    let mut from = 0;
    while let Some(k) = code[from..].find(&pat) {
        let at = from + k;
        from = at + pat.len();
        if at > 0
            && code[..at]
                .chars()
                .next_back()
                .is_some_and(|c| is_ident(c) || c == ':')
        {
            continue;
        }
        parse_tree(&code[from..], &mut Vec::new(), &mut out);
    }
    out
}

/// Parses `a::b::{c, d::e}` at the start of `s` into full segment lists.
fn parse_tree(s: &str, prefix: &mut Vec<String>, out: &mut Vec<Vec<String>>) -> usize {
    let s_trim = s.trim_start();
    let mut used = s.len() - s_trim.len();
    if let Some(rest) = s_trim.strip_prefix('{') {
        used += 1;
        let mut rest = rest;
        loop {
            let n = parse_tree(rest, &mut prefix.clone(), out);
            rest = &rest[n..];
            used += n;
            let t = rest.trim_start();
            used += rest.len() - t.len();
            rest = t;
            if let Some(r) = rest.strip_prefix(',') {
                rest = r;
                used += 1;
                if rest.trim_start().starts_with('}') {
                    let t = rest.trim_start();
                    used += rest.len() - t.len() + 1;
                    return used;
                }
            } else if let Some(_r) = rest.strip_prefix('}') {
                return used + 1;
            } else {
                return used;
            }
        }
    }
    let ident: String = s_trim.chars().take_while(|&c| is_ident(c)).collect();
    used += ident.len();
    if ident.is_empty() {
        if !prefix.is_empty() {
            out.push(prefix.clone());
        }
        return used;
    }
    prefix.push(ident);
    let after = &s_trim[prefix.last().unwrap().len()..];
    if let Some(rest) = after.strip_prefix("::") {
        used + 2 + parse_tree(rest, prefix, out)
    } else {
        out.push(prefix.clone());
        used
    }
}

/// The file that defines the longest prefix of `path` (a module path from the crate root).
fn resolve(files: &BTreeMap<Vec<String>, PathBuf>, path: &[String]) -> Option<PathBuf> {
    (0..=path.len())
        .rev()
        .find_map(|n| files.get(&path[..n].to_vec()).cloned())
}

/// Child modules declared in a file (`mod x;`, `pub mod x;`, `pub(crate) mod x;`).
fn declared_children(code: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for line in code.lines() {
        let l = line.trim();
        let l = l
            .strip_prefix("pub ")
            .or_else(|| l.strip_prefix("pub(crate) "))
            .unwrap_or(l);
        if let Some(rest) = l.strip_prefix("mod ") {
            let name: String = rest.chars().take_while(|&c| is_ident(c)).collect();
            if rest[name.len()..].trim_start().starts_with(';') {
                out.insert(name);
            }
        }
    }
    out
}

fn edges(sources: &BTreeMap<PathBuf, Source>) -> BTreeMap<PathBuf, BTreeSet<PathBuf>> {
    let by_module: BTreeMap<Vec<String>, PathBuf> = sources
        .iter()
        .map(|(p, s)| (s.module.clone(), p.clone()))
        .collect();
    let mut out: BTreeMap<PathBuf, BTreeSet<PathBuf>> = BTreeMap::new();
    for (file, s) in sources {
        let own = if s.is_dir_module {
            s.module.clone()
        } else {
            s.module.clone()
        };
        let parent: Vec<String> = if s.is_dir_module {
            own[..own.len().saturating_sub(1)].to_vec()
        } else {
            own[..own.len() - 1].to_vec()
        };
        let mut targets = Vec::new();
        for p in paths_after(&s.code, "crate") {
            targets.push(p);
        }
        for p in paths_after(&s.code, "super") {
            let mut full = parent.clone();
            full.extend(p);
            targets.push(full);
        }
        // `use child::x` / `pub use child::x` into a module declared by this file.
        let children = declared_children(&s.code);
        for child in &children {
            for p in paths_after(&s.code, child) {
                let mut full = own.clone();
                full.push(child.clone());
                full.extend(p);
                targets.push(full);
            }
        }
        let set = out.entry(file.clone()).or_default();
        for t in targets {
            if let Some(target) = resolve(&by_module, &t) {
                if &target != file {
                    set.insert(target);
                }
            }
        }
    }
    out
}

fn layer_of(module: &[String]) -> Option<(usize, String)> {
    let joined = module.join("::");
    let mut best: Option<(usize, usize, String)> = None;
    for (rank, (_, prefixes)) in LAYERS.iter().enumerate() {
        for p in *prefixes {
            let matches = joined == *p || joined.starts_with(&format!("{p}::"));
            if matches && best.as_ref().is_none_or(|(len, _, _)| p.len() > *len) {
                best = Some((p.len(), rank, p.to_string()));
            }
        }
    }
    best.map(|(_, rank, p)| (rank, p))
}

/// Strongly connected components with more than one file (Tarjan).
fn cycles(graph: &BTreeMap<PathBuf, BTreeSet<PathBuf>>) -> Vec<Vec<PathBuf>> {
    struct T<'a> {
        g: &'a BTreeMap<PathBuf, BTreeSet<PathBuf>>,
        index: BTreeMap<&'a PathBuf, usize>,
        low: BTreeMap<&'a PathBuf, usize>,
        stack: Vec<&'a PathBuf>,
        on: BTreeSet<&'a PathBuf>,
        next: usize,
        out: Vec<Vec<PathBuf>>,
    }
    fn visit<'a>(t: &mut T<'a>, v: &'a PathBuf) {
        t.index.insert(v, t.next);
        t.low.insert(v, t.next);
        t.next += 1;
        t.stack.push(v);
        t.on.insert(v);
        if let Some(ws) = t.g.get(v) {
            for w in ws {
                if !t.index.contains_key(w) {
                    visit(t, w);
                    let lw = t.low[w];
                    let lv = t.low.get_mut(v).unwrap();
                    *lv = (*lv).min(lw);
                } else if t.on.contains(w) {
                    let iw = t.index[w];
                    let lv = t.low.get_mut(v).unwrap();
                    *lv = (*lv).min(iw);
                }
            }
        }
        if t.low[v] == t.index[v] {
            let mut comp = Vec::new();
            loop {
                let w = t.stack.pop().unwrap();
                t.on.remove(w);
                comp.push(w.clone());
                if w == v {
                    break;
                }
            }
            if comp.len() > 1 {
                comp.sort();
                t.out.push(comp);
            }
        }
    }
    let mut t = T {
        g: graph,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on: BTreeSet::new(),
        next: 0,
        out: Vec::new(),
    };
    for v in graph.keys() {
        if !t.index.contains_key(v) {
            visit(&mut t, v);
        }
    }
    t.out
}

#[test]
fn the_path_parser_reads_grouped_imports() {
    let code = "use crate::{a::b, c::{d, e::f}, g};\nlet x = crate::h::i(1);\nfoo::crate::no;";
    let got = paths_after(code, "crate");
    let want: Vec<Vec<String>> = [
        vec!["a", "b"],
        vec!["c", "d"],
        vec!["c", "e", "f"],
        vec!["g"],
        vec!["h", "i"],
    ]
    .iter()
    .map(|v| v.iter().map(|s| s.to_string()).collect())
    .collect();
    assert_eq!(got, want);
    assert_eq!(strip("a // crate::x\n\"crate::y\" b"), "a \n\"\" b");
    assert_eq!(
        without_reexports("pub use a::{b, c};\nuse d::e;"),
        "\nuse d::e;"
    );
}

#[test]
fn a_planted_cycle_and_a_back_arrow_are_found() {
    let g: BTreeMap<PathBuf, BTreeSet<PathBuf>> = [
        ("a.rs", vec!["b.rs"]),
        ("b.rs", vec!["c.rs"]),
        ("c.rs", vec!["a.rs"]),
        ("d.rs", vec!["a.rs"]),
    ]
    .into_iter()
    .map(|(k, v)| (PathBuf::from(k), v.into_iter().map(PathBuf::from).collect()))
    .collect();
    assert_eq!(cycles(&g).len(), 1);
    assert_eq!(cycles(&g)[0].len(), 3);
    let m = |s: &str| s.split("::").map(String::from).collect::<Vec<_>>();
    assert!(layer_of(&m("micromag::solver")).unwrap().0 < layer_of(&m("ros::node")).unwrap().0);
    assert_eq!(
        layer_of(&m("device::factory")).unwrap().1,
        "device::factory"
    );
    assert_eq!(layer_of(&m("device")).unwrap().1, "device");
}

#[test]
fn no_import_cycle_between_source_files() {
    let sources = load();
    let graph = edges(&sources);
    let found = cycles(&graph);
    let text: Vec<String> = found
        .iter()
        .map(|c| {
            c.iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(" <-> ")
        })
        .collect();
    assert!(found.is_empty(), "import cycles:\n{}", text.join("\n"));
}

#[test]
fn no_import_from_a_lower_layer_into_a_higher_one() {
    let sources = load();
    let graph = edges(&sources);
    let mut bad = Vec::new();
    let mut unplaced = Vec::new();
    for (file, targets) in &graph {
        let m = &sources[file].module;
        if m.is_empty() {
            continue; // lib.rs declares everything.
        }
        let Some((from, _)) = layer_of(m) else {
            unplaced.push(file.display().to_string());
            continue;
        };
        for t in targets {
            let tm = &sources[t].module;
            if tm.is_empty() {
                continue; // crate::Error, crate::Result.
            }
            if let Some((to, _)) = layer_of(tm) {
                if to > from {
                    bad.push(format!(
                        "{} ({}) imports {} ({})",
                        file.display(),
                        LAYERS[from].0,
                        t.display(),
                        LAYERS[to].0
                    ));
                }
            }
        }
    }
    assert!(unplaced.is_empty(), "files in no layer: {unplaced:?}");
    assert!(
        bad.is_empty(),
        "imports against the layers:\n{}",
        bad.join("\n")
    );
}
