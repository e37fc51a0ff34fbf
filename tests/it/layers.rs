//! The architecture rule, checked on the code (README, "Architecture"): every file under
//! `src/` imports only from its own layer or the layers below it, and no file imports
//! itself through others. An "import" is every `crate::` and `super::` path in the code
//! (a `use` item, a `pub use` re-export, or a path written inline), with comments, string
//! literals and the `#[cfg(test)]` module at the end of a file left out: unit tests, like
//! integration tests, may use any layer. `mod x;` declarations are not imports.
//!
//! Run it alone with `cargo test --test tests layers`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// The layers, lowest first, and the top-level modules in each. `lib.rs` (the crate root,
/// whose items are the command layer's re-exports) sits above all of them.
const LAYERS: [(&str, &[&str]); 5] = [
    ("physics and control", &["lanes", "transcendental", "dynamics", "integrate", "control", "metrics"]),
    ("flight", &["sampling", "hardware", "safety", "scenario", "sim"]),
    ("engine", &["summary", "confidence", "gates", "sensitivity", "campaign", "tune"]),
    ("edges", &["config", "output", "plots", "report"]),
    ("commands", &["cmd"]),
];

/// Crates and paths a layer's files may not name at all: the physics and flight layers
/// touch no serialisation, Parquet, thread pool or file system; the engine no file
/// system, figures or progress bars.
const FORBIDDEN: [(&str, &[&str]); 3] = [
    ("physics and control", &["serde", "polars", "rayon", "std::fs", "fs::", "File::"]),
    ("flight", &["serde", "polars", "rayon", "std::fs", "fs::", "File::"]),
    ("engine", &["std::fs", "fs::", "File::", "plotters", "indicatif"]),
];

/// The module path of a file under `src/` (`None` for the binary's files and the build
/// script, which are not modules of the library).
fn module_of(rel: &str) -> Option<Vec<String>> {
    let rel = rel.strip_suffix(".rs")?;
    if rel == "main" || rel == "cpu_guard" || rel == "build" {
        return None;
    }
    if rel == "lib" {
        return Some(Vec::new());
    }
    let mut parts: Vec<String> = rel.split('/').map(String::from).collect();
    if parts.last().is_some_and(|p| p == "mod") {
        parts.pop();
    }
    Some(parts)
}

/// The code of a file without comments, string and char literals, and without its
/// `#[cfg(test)]` modules.
fn code_of(text: &str) -> String {
    without_test_modules(&stripped(text))
}

/// `code` (already stripped) without each `#[cfg(test)] mod name { ... }`.
fn without_test_modules(code: &str) -> String {
    let mut out = String::with_capacity(code.len());
    let mut rest = code;
    while let Some(at) = rest.find("#[cfg(test)]") {
        let after = rest[at + "#[cfg(test)]".len()..].trim_start();
        let Some(m) = after.strip_prefix("mod ") else {
            out.push_str(&rest[..at + 1]);
            rest = &rest[at + 1..];
            continue;
        };
        let Some(k) = m.find(['{', ';']) else { break };
        if m.as_bytes()[k] == b';' {
            // `#[cfg(test)] mod tests;`: a declaration, its file is its own
            out.push_str(&rest[..at]);
            rest = &m[k + 1..];
            continue;
        }
        let body = m;
        let mut depth = 0;
        let mut end = body.len();
        for (i, ch) in body[k..].char_indices() {
            match ch {
                '{' => depth += 1,
                '}' => {
                    depth -= 1;
                    if depth == 0 {
                        end = k + i + 1;
                        break;
                    }
                }
                _ => {}
            }
        }
        out.push_str(&rest[..at]);
        rest = &body[end..];
    }
    out.push_str(rest);
    out
}

/// `text` without comments, and with every string and char literal emptied.
fn stripped(text: &str) -> String {
    let b = text.as_bytes();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'/' if b.get(i + 1) == Some(&b'/') => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
            }
            b'/' if b.get(i + 1) == Some(&b'*') => {
                let mut depth = 0;
                while i < b.len() {
                    if b[i] == b'/' && b.get(i + 1) == Some(&b'*') {
                        depth += 1;
                        i += 2;
                    } else if b[i] == b'*' && b.get(i + 1) == Some(&b'/') {
                        depth -= 1;
                        i += 2;
                        if depth == 0 {
                            break;
                        }
                    } else {
                        i += 1;
                    }
                }
                out.push(' ');
            }
            b'r' if (b.get(i + 1) == Some(&b'"') || b.get(i + 1) == Some(&b'#'))
                && (i == 0
                    || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_')
                    || (b[i - 1] == b'b' && (i == 1 || !(b[i - 2].is_ascii_alphanumeric() || b[i - 2] == b'_')))) =>
            {
                // a raw string r"..." or r#"..."#
                let mut j = i + 1;
                let mut hashes = 0;
                while b.get(j) == Some(&b'#') {
                    hashes += 1;
                    j += 1;
                }
                if b.get(j) != Some(&b'"') {
                    out.push('r');
                    i += 1;
                    continue;
                }
                j += 1;
                let close: Vec<u8> = std::iter::once(b'"').chain(std::iter::repeat_n(b'#', hashes)).collect();
                while j < b.len() && !b[j..].starts_with(&close) {
                    j += 1;
                }
                i = j + close.len();
                out.push_str("\"\"");
            }
            b'"' => {
                i += 1;
                while i < b.len() && b[i] != b'"' {
                    i += if b[i] == b'\\' { 2 } else { 1 };
                }
                i += 1;
                out.push_str("\"\"");
            }
            b'\'' => {
                // a char literal ('x', '\n', '\u{..}', '"') or a lifetime ('a)
                if b.get(i + 1) == Some(&b'\\') {
                    // skip the escaped character itself (it may be a quote)
                    let mut j = i + 3;
                    while j < b.len() && b[j] != b'\'' {
                        j += 1;
                    }
                    i = j + 1;
                    out.push_str("' '");
                } else if let Some(len) = text[i + 1..].chars().next().map(char::len_utf8)
                    && b.get(i + 1 + len) == Some(&b'\'')
                {
                    i += len + 2;
                    out.push_str("' '");
                } else {
                    out.push('\'');
                    i += 1;
                }
            }
            _ => {
                let ch = text[i..].chars().next().expect("in bounds");
                out.push(ch);
                i += ch.len_utf8();
            }
        }
    }
    out
}

/// Every path of `code` that may name a module of this crate, each as its segments from
/// the crate root (`base` is the module of the file): the trees of `use` items (absolute,
/// `super::`, `self::`, or relative to `base` as edition 2018 reads them), with groups
/// expanded, and every `crate::` or `super::` path written inline. A path into another
/// crate comes out under `base` and resolves to the file itself.
fn paths_of(code: &str, base: &[String]) -> Vec<Vec<String>> {
    let b = code.as_bytes();
    let word = |i: usize| i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_' || b[i - 1] == b':');
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let (is_use, skip) = if word(i) && code[i..].starts_with("use ") {
            (true, 4)
        } else if word(i) && (code[i..].starts_with("crate::") || code[i..].starts_with("super::")) {
            (false, 0)
        } else {
            i += 1;
            continue;
        };
        let (tree, used) = use_tree(&code[i + skip..]);
        for p in tree {
            let mut p: Vec<String> =
                p.into_iter().enumerate().filter(|(k, s)| *k == 0 || s != "self").map(|(_, s)| s).collect();
            let mut prefix = base.to_vec();
            match p.first().map(String::as_str) {
                Some("crate") => {
                    p.remove(0);
                    prefix.clear();
                }
                Some("self") => {
                    p.remove(0);
                }
                Some("super") => {
                    while p.first().is_some_and(|s| s == "super") {
                        p.remove(0);
                        prefix.pop();
                    }
                }
                _ if !is_use => continue,
                _ => {}
            }
            prefix.extend(p);
            out.push(prefix);
        }
        i += skip + used.max(1);
    }
    out
}

/// The paths of a use tree at the start of `s`: `a::b`, `a::{b, c::{d}}`, `a::*`; with the
/// bytes consumed.
fn use_tree(s: &str) -> (Vec<Vec<String>>, usize) {
    let b = s.as_bytes();
    let mut segs = Vec::new();
    let mut i = 0;
    loop {
        while i < b.len() && b[i].is_ascii_whitespace() {
            i += 1;
        }
        if i < b.len() && b[i] == b'{' {
            let mut out = Vec::new();
            i += 1;
            loop {
                while i < b.len() && (b[i].is_ascii_whitespace() || b[i] == b',') {
                    i += 1;
                }
                if i >= b.len() || b[i] == b'}' {
                    i += 1;
                    break;
                }
                let (sub, used) = use_tree(&s[i..]);
                for p in sub {
                    let mut full = segs.clone();
                    full.extend(p);
                    out.push(full);
                }
                i += used.max(1);
            }
            return (out, i);
        }
        let start = i;
        while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_' || b[i] == b'*') {
            i += 1;
        }
        if i > start && &s[start..i] != "*" {
            segs.push(s[start..i].to_string());
        }
        // `name as alias`: the path is the name's
        let after = s[i..].trim_start();
        if let Some(alias) = after.strip_prefix("as ") {
            let alias = alias.trim_start();
            let len = alias.bytes().take_while(|c| c.is_ascii_alphanumeric() || *c == b'_').count();
            i = s.len() - alias.len() + len;
            return (vec![segs], i);
        }
        if s[i..].starts_with("::") {
            i += 2;
        } else {
            return (vec![segs], i);
        }
    }
}

/// The file (key of `modules`) a path resolves to: its longest prefix that is a module.
fn resolve<'a>(path: &[String], modules: &'a BTreeMap<Vec<String>, String>) -> Option<&'a String> {
    (0..=path.len()).rev().find_map(|n| modules.get(&path[..n]))
}

/// The layer index of a module path (`LAYERS.len()` for the crate root).
fn layer_of(module: &[String]) -> Option<usize> {
    let Some(top) = module.first() else { return Some(LAYERS.len()) };
    LAYERS.iter().position(|(_, mods)| mods.contains(&top.as_str()))
}

/// Every violation of the rule in the files `sources` (path relative to `src/`, text).
fn violations(sources: &BTreeMap<String, String>) -> Vec<String> {
    check(sources).0
}

/// The violations, and the number of imports between files that were checked.
fn check(sources: &BTreeMap<String, String>) -> (Vec<String>, usize) {
    let modules: BTreeMap<Vec<String>, String> =
        sources.keys().filter_map(|f| Some((module_of(f)?, f.clone()))).collect();
    let mut bad = Vec::new();
    let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (module, file) in &modules {
        let code = code_of(&sources[file]);
        let Some(layer) = layer_of(module) else {
            bad.push(format!("{file}: module {} is in no layer of tests/it/layers.rs", module.join("::")));
            continue;
        };
        for (name, words) in FORBIDDEN {
            if LAYERS.get(layer).is_some_and(|l| l.0 == name)
                && let Some(w) = words.iter().find(|w| code.contains(*w))
            {
                bad.push(format!("{file} ({name}) names {w}"));
            }
        }
        for path in paths_of(&code, module) {
            let Some(target) = resolve(&path, &modules) else { continue };
            if target == file {
                continue;
            }
            // a target in no layer is reported as its own file
            let Some(target_layer) = layer_of(&module_of(target).expect("a module")) else { continue };
            if target_layer > layer {
                bad.push(format!(
                    "{file} ({}) imports crate::{} from {target} ({})",
                    LAYERS[layer].0,
                    path.join("::"),
                    LAYERS.get(target_layer).map_or("the crate root", |l| l.0)
                ));
            }
            edges.entry(file.clone()).or_default().insert(target.clone());
        }
    }
    // Import circles: a depth-first search for a back edge.
    fn visit(
        f: &str,
        edges: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
        bad: &mut Vec<String>,
    ) {
        state.insert(f.to_string(), 1);
        stack.push(f.to_string());
        for g in edges.get(f).into_iter().flatten() {
            match state.get(g.as_str()).copied().unwrap_or(0) {
                0 => visit(g, edges, state, stack, bad),
                1 => {
                    let at = stack.iter().position(|s| s == g).expect("on the stack");
                    bad.push(format!("import circle: {} -> {g}", stack[at..].join(" -> ")));
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(f.to_string(), 2);
    }
    let mut state = BTreeMap::new();
    for f in edges.keys() {
        if !state.contains_key(f.as_str()) {
            visit(f, &edges, &mut state, &mut Vec::new(), &mut bad);
        }
    }
    (bad, edges.values().map(BTreeSet::len).sum())
}

fn read_tree(dir: &Path, root: &Path, out: &mut BTreeMap<String, String>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            read_tree(&path, root, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            let rel = path.strip_prefix(root).unwrap().to_string_lossy().replace('\\', "/");
            out.insert(rel, std::fs::read_to_string(&path).unwrap());
        }
    }
}

#[test]
fn no_file_under_src_imports_up_a_layer_or_in_a_circle() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut sources = BTreeMap::new();
    read_tree(&src, &src, &mut sources);
    assert!(sources.len() > 40, "read {} files", sources.len());
    let (bad, imports) = check(&sources);
    assert!(bad.is_empty(), "{} violations:\n{}", bad.len(), bad.join("\n"));
    assert!(imports > 150, "only {imports} imports between files were found: the parser is blind");
}

/// The checker on a tree built to break the rule: it must find each break.
#[test]
fn the_checker_finds_upward_imports_circles_and_forbidden_names() {
    let tree = |files: &[(&str, &str)]| -> BTreeMap<String, String> {
        files.iter().map(|(f, t)| (f.to_string(), t.to_string())).collect()
    };
    let ok = tree(&[
        ("lib.rs", "pub mod sim; pub mod campaign;"),
        ("sim.rs", "// crate::campaign in a comment\nconst S: &str = \"crate::campaign\";"),
        ("campaign/mod.rs", "mod fly;\npub use fly::fly;"),
        ("campaign/fly.rs", "use crate::sim::{self, Run};\nuse super::super::sim::x;"),
    ]);
    assert_eq!(violations(&ok), Vec::<String>::new());
    let upward = tree(&[("sim.rs", "fn f() { crate::campaign::fly::fly(); }"), ("campaign/fly.rs", "")]);
    let v = violations(&upward);
    assert!(v.len() == 1 && v[0].contains("sim.rs (flight) imports crate::campaign::fly::fly"), "{v:?}");
    let grouped = tree(&[("sim.rs", "use crate::{lanes::Real, output::{dir::X, parts}};"), ("output/dir.rs", "")]);
    assert!(violations(&grouped).iter().any(|v| v.contains("imports crate::output::dir::X")));
    let root = tree(&[("gates.rs", "fn f() -> crate::Error { todo!() }"), ("lib.rs", "")]);
    assert!(violations(&root).iter().any(|v| v.contains("from lib.rs (the crate root)")));
    let circle = tree(&[
        ("plots/mod.rs", "pub use draw::Drawn;\npub use sim::f;"),
        ("plots/sim.rs", "use super::{Drawn, colour};"),
        ("plots/draw.rs", ""),
    ]);
    assert!(violations(&circle).iter().any(|v| v.contains("import circle")), "{:?}", violations(&circle));
    let forbidden = tree(&[("dynamics/body.rs", "use serde::Serialize;"), ("campaign/x.rs", "std::fs::read(p);")]);
    assert_eq!(violations(&forbidden).len(), 2, "{:?}", violations(&forbidden));
    let tests_exempt = tree(&[
        (
            "sim.rs",
            "fn f() {}\n#[cfg(test)]\nmod memo { use super::*; }\nfn g() {}\n#[cfg(test)]\nmod tests {\n    use crate::campaign::x;\n    fn h() { if x { y } }\n}\n",
        ),
        ("campaign/x.rs", ""),
    ]);
    assert!(violations(&tests_exempt).is_empty(), "{:?}", violations(&tests_exempt));
    assert_eq!(code_of("a\n#[cfg(test)]\nmod t { fn f() { {} } }\nb"), "a\n\nb");
    let unknown = tree(&[("newthing.rs", "")]);
    assert!(violations(&unknown)[0].contains("in no layer"));
}

#[test]
fn use_trees_expand_to_every_path() {
    let aliased = paths_of("use crate::{a as b, c::{d as e, f}};", &[]);
    assert_eq!(aliased, [vec!["a".to_string()], vec!["c".into(), "d".into()], vec!["c".into(), "f".into()]]);
    assert_eq!(stripped("x br\"\\\" y '\\'' z"), "x b\"\" y ' ' z");
    assert_eq!(code_of("a\n#[cfg(test)]\nmod tests;\nuse crate::b;"), "a\n\nuse crate::b;");
    let base = ["m".to_string(), "n".to_string()];
    let p = paths_of("use crate::{a::{b, c::D}, e};\nlet x = super::f::g(1);\npub use k::{self, L};", &base);
    let s: Vec<String> = p.iter().map(|p| p.join("::")).collect();
    assert_eq!(s, ["a::b", "a::c::D", "e", "m::f::g", "m::n::k", "m::n::k::L"]);
    assert_eq!(code_of("a '\"' b 'x' c\n// d\n/* e */ f"), "a ' ' b ' ' c\n\n  f");
    assert_eq!(code_of("fn f<'a>(x: &'a str) -> &'a str { r#\"s\"# }"), "fn f<'a>(x: &'a str) -> &'a str { \"\" }");
}
