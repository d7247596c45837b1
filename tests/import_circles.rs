//! The crate's files import each other without circles: every `crate::`, `super::` and
//! `self::` path in `src/` is resolved to the file that defines it, and the graph of those
//! file-to-file edges must have no cycle. A module's `mod.rs` only declares and re-exports,
//! so a path through it is followed to the file its `pub use` names.
//!
//! Text-level on purpose (no parser dependency): it reads paths as written, which is what a
//! reader of the code sees too. A path it cannot place draws no edge.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Module path (`["train", "run"]`) of every file under `src/`.
fn modules(src: &Path) -> BTreeMap<Vec<String>, PathBuf> {
    let mut out = BTreeMap::new();
    let mut stack = vec![src.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
                continue;
            }
            if p.extension().is_none_or(|x| x != "rs") {
                continue;
            }
            let rel = p.strip_prefix(src).unwrap();
            let mut segs: Vec<String> = rel
                .iter()
                .map(|s| s.to_string_lossy().trim_end_matches(".rs").to_string())
                .collect();
            if matches!(
                segs.last().map(String::as_str),
                Some("mod" | "lib" | "main")
            ) {
                segs.pop();
            }
            if rel == Path::new("main.rs") {
                continue; // the binary: a crate of its own
            }
            out.insert(segs, p);
        }
    }
    out
}

/// The text with comments and string literals blanked, so paths in docs do not count.
fn code_only(text: &str) -> String {
    let b = text.as_bytes();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < b.len() {
        if b[i..].starts_with(b"//") {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if b[i..].starts_with(b"/*") {
            while i < b.len() && !b[i..].starts_with(b"*/") {
                i += 1;
            }
            i += 2;
        } else if b[i] == b'"' {
            i += 1;
            while i < b.len() && b[i] != b'"' {
                i += if b[i] == b'\\' { 2 } else { 1 };
            }
            i += 1;
            out.push_str("\"\"");
        } else {
            let c = text[i..].chars().next().unwrap();
            out.push(c);
            i += c.len_utf8();
        }
    }
    out
}

/// Every path the code names from `crate::`, `super::` or `self::`, with `use` groups
/// (`a::{b, c::d}`) expanded, as absolute module paths.
fn paths(code: &str, here: &[String], files: &BTreeMap<Vec<String>, PathBuf>) -> Vec<Vec<String>> {
    let mut out = vec![];
    let words: Vec<(usize, &str)> = code
        .match_indices(|c: char| c.is_alphanumeric() || c == '_')
        .map(|(i, _)| i)
        .filter(|&i| i == 0 || !is_ident(code.as_bytes()[i - 1]))
        .map(|i| (i, &code[i..]))
        .collect();
    for (_, rest) in words {
        let head = ["crate::", "super::", "self::"]
            .iter()
            .find(|h| rest.starts_with(**h));
        let Some(head) = head else {
            // A path from one of this file's own child modules (`mod rooms;`, `rooms::f()`).
            let n = rest.bytes().take_while(|&c| is_ident(c)).count();
            let mut child = here.to_vec();
            child.push(rest[..n].to_string());
            if rest[n..].starts_with("::") && files.contains_key(&child) {
                expand(rest, here, &mut out);
            }
            continue;
        };
        // A file's own module: a `mod.rs` is its folder's module, any other file is a child.
        let mut base: Vec<String> = here.to_vec();
        let mut tail = &rest[head.len()..];
        match *head {
            "crate::" => base.clear(),
            "super::" => {
                base.pop();
                while let Some(t) = tail.strip_prefix("super::") {
                    base.pop();
                    tail = t;
                }
            }
            _ => {}
        }
        expand(tail, &base, &mut out);
    }
    out
}

fn is_ident(c: u8) -> bool {
    c.is_ascii_alphanumeric() || c == b'_'
}

/// Expands `a::b::{c, d::e}` under `base` into full paths.
fn expand(text: &str, base: &[String], out: &mut Vec<Vec<String>>) {
    let mut path = base.to_vec();
    let mut s = text;
    loop {
        let n = s.bytes().take_while(|&c| is_ident(c)).count();
        if n > 0 {
            path.push(s[..n].to_string());
            s = &s[n..];
        }
        let t = s.trim_start();
        if let Some(r) = t.strip_prefix("::") {
            let r = r.trim_start();
            if let Some(group) = r.strip_prefix('{') {
                for part in split_group(group) {
                    expand(part.trim(), &path, out);
                }
                return;
            }
            s = r;
            continue;
        }
        out.push(path);
        return;
    }
}

/// The top-level comma-separated items of a brace group (up to its closing brace).
fn split_group(s: &str) -> Vec<&str> {
    let (mut depth, mut start, mut parts) = (0, 0, vec![]);
    for (i, c) in s.char_indices() {
        match c {
            '{' => depth += 1,
            '}' if depth == 0 => {
                parts.push(&s[start..i]);
                return parts;
            }
            '}' => depth -= 1,
            ',' if depth == 0 => {
                parts.push(&s[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    parts
}

/// The file a path lands in: the longest module prefix, followed through a `mod.rs`'s
/// re-exports (`pub use x::Name`) when the path goes through a folder's module.
fn target(
    path: &[String],
    files: &BTreeMap<Vec<String>, PathBuf>,
    reexports: &BTreeMap<(Vec<String>, String), Vec<String>>,
    depth: usize,
) -> Option<Vec<String>> {
    let k = (0..=path.len())
        .rev()
        .find(|&k| files.contains_key(&path[..k]))?;
    let module = path[..k].to_vec();
    let is_folder = files[&module].ends_with("mod.rs") || module.is_empty();
    if is_folder && k < path.len() && depth < 8 {
        if let Some(to) = reexports.get(&(module.clone(), path[k].clone())) {
            let mut p = to.clone();
            p.extend_from_slice(&path[k + 1..]);
            return target(&p, files, reexports, depth + 1);
        }
        return None; // an item of the folder module itself, or not placed
    }
    Some(module)
}

#[test]
fn the_crate_has_no_import_circles() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let files = modules(&src);
    let mut reexports = BTreeMap::new();
    let mut named = BTreeMap::new();
    for (m, p) in &files {
        let text = std::fs::read_to_string(p).unwrap();
        let code = code_only(text.split("#[cfg(test)]").next().unwrap());
        let is_mod = p.ends_with("mod.rs") || m.is_empty();
        let all = paths(&code, m, &files);
        if is_mod {
            for line in code
                .lines()
                .filter(|l| l.trim_start().starts_with("pub use"))
            {
                let body = line.trim_start().trim_start_matches("pub use").trim();
                let body = body.trim_end_matches(';');
                let mut found = vec![];
                let base = if body.starts_with("crate::") || body.starts_with("super::") {
                    found = paths(body, m, &files);
                    None
                } else {
                    Some(m.clone())
                };
                if let Some(b) = base {
                    expand(body, &b, &mut found);
                }
                for f in found {
                    if let Some(name) = f.last() {
                        reexports.insert((m.clone(), name.clone()), f.clone());
                    }
                }
            }
        }
        named.insert(m.clone(), all);
    }
    let mut edges: BTreeMap<Vec<String>, BTreeSet<Vec<String>>> = BTreeMap::new();
    for (m, ps) in &named {
        let e = edges.entry(m.clone()).or_default();
        for p in ps {
            if let Some(t) = target(p, &files, &reexports, 0) {
                let folder = files[&t].ends_with("mod.rs") || t.is_empty();
                if &t != m && !folder {
                    e.insert(t);
                }
            }
        }
    }
    let circles = cycles(&edges);
    let show = |c: &Vec<Vec<String>>| {
        c.iter()
            .map(|m| files[m].strip_prefix(&src).unwrap().display().to_string())
            .collect::<Vec<_>>()
            .join(" -> ")
    };
    assert!(
        circles.is_empty(),
        "import circles between files of src/:\n{}",
        circles.iter().map(show).collect::<Vec<_>>().join("\n")
    );
}

/// The strongly connected components with more than one file (Tarjan), each as a list.
fn cycles(edges: &BTreeMap<Vec<String>, BTreeSet<Vec<String>>>) -> Vec<Vec<Vec<String>>> {
    struct T<'a> {
        edges: &'a BTreeMap<Vec<String>, BTreeSet<Vec<String>>>,
        index: BTreeMap<&'a Vec<String>, usize>,
        low: BTreeMap<&'a Vec<String>, usize>,
        stack: Vec<&'a Vec<String>>,
        on: BTreeSet<&'a Vec<String>>,
        out: Vec<Vec<Vec<String>>>,
    }
    fn visit<'a>(t: &mut T<'a>, v: &'a Vec<String>) {
        let n = t.index.len();
        t.index.insert(v, n);
        t.low.insert(v, n);
        t.stack.push(v);
        t.on.insert(v);
        if let Some(ws) = t.edges.get(v) {
            for w in ws {
                let w = t.edges.get_key_value(w).map_or(w, |(k, _)| k);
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
            let mut comp = vec![];
            while let Some(w) = t.stack.pop() {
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
        edges,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: vec![],
        on: BTreeSet::new(),
        out: vec![],
    };
    for v in edges.keys() {
        if !t.index.contains_key(v) {
            visit(&mut t, v);
        }
    }
    t.out
}
