//! The estimator core cannot reach I/O, the clock or truth, and the top-level modules import each
//! other without circles — checked on the source, so a violation fails `cargo test`.
//!
//! The core is `src/sample.rs`, `src/estimate.rs`, `src/ins/`, `src/kalman/`, `src/filter/`
//! (`src/lib.rs` explains the layout). Its code may name only the core's own modules
//! (`crate::{sample, estimate, ins, kalman, filter}`), the standard library minus I/O, threads,
//! processes, environment and clocks, and pure crates (nalgebra, serde, thiserror, rand seeded,
//! tracing for log events). It may not name `SystemTime`/`Instant`, print, or read a truth sample
//! (only `SampleData::Truth(_)` — an arm that ignores it — is allowed).
//!
//! The check reads every `.rs` file of the core with a small lexer (comments, strings and char
//! literals removed), expands `use` trees (`use std::{fs, io::Read as R}`, globs, `self`,
//! aliases), resolves `super::`/`self::` against the file's and inline modules' path, and also
//! checks every path written inline (`std::fs::read(..)`, `::tokio::spawn`, attributes). The
//! `checker_*` tests below feed it injected violations, so the check itself can fail.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};

/// The estimator core: files and folders under `src/`.
const CORE: &[&str] = &["sample.rs", "estimate.rs", "ins", "kalman", "filter"];
/// The core's top-level modules: the only `crate::` modules the core may name.
const CORE_MODULES: &[&str] = &["sample", "estimate", "ins", "kalman", "filter"];
/// Paths the core may not name (segment prefixes): I/O, threads, processes, environment, clocks,
/// and the crates of the edge (MAVLink, async runtime, serial, files and plots, the simulator).
const FORBIDDEN_PATHS: &[&str] = &[
    "std::io",
    "std::fs",
    "std::net",
    "std::time",
    "std::thread",
    "std::env",
    "std::process",
    "std::os",
    "std::path",
    "tokio",
    "mavlink",
    "mavins_sitl",
    "serialport",
    "tracing_subscriber",
    "toml",
    "plotters",
    "anyhow",
];
/// Identifiers the core may not use: clocks and entropy (not deterministic).
const FORBIDDEN_IDENTS: &[&str] = &[
    "SystemTime",
    "Instant",
    "UNIX_EPOCH",
    "thread_rng",
    "from_entropy",
    "OsRng",
];
/// Macros the core may not invoke: printing (I/O) and `include!` (code from elsewhere).
const FORBIDDEN_MACROS: &[&str] = &["print", "println", "eprint", "eprintln", "dbg", "include"];
/// Truth messages (simulator plumbing) by name.
const TRUTH_NAMES: &[&str] = &["SIM_STATE", "SIMSTATE", "HIL_STATE_QUATERNION"];

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

fn rust_files(path: &Path, out: &mut Vec<PathBuf>) {
    if path.is_dir() {
        let mut entries: Vec<_> = fs::read_dir(path)
            .expect("readable source folder")
            .map(|e| e.expect("directory entry").path())
            .collect();
        entries.sort();
        for e in entries {
            rust_files(&e, out);
        }
    } else if path.extension().is_some_and(|e| e == "rs") {
        out.push(path.to_path_buf());
    }
}

/// Module path of a source file below `src/`: `filter/aiding/gps.rs` → [filter, aiding, gps].
fn module_path(rel: &Path) -> Vec<String> {
    let mut parts: Vec<String> = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    let last = parts.pop().unwrap_or_default();
    let stem = last.trim_end_matches(".rs");
    if stem != "mod" && stem != "lib" {
        parts.push(stem.to_string());
    }
    parts
}

// ---------------------------------------------------------------------------------------------
// Lexer: identifiers, `::`, single punctuation; comments, strings, chars and numbers dropped.

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Ident(String),
    PathSep,
    Punct(char),
}

fn lex(text: &str) -> Vec<Tok> {
    let c: Vec<char> = text.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < c.len() {
        let ch = c[i];
        let next = c.get(i + 1).copied();
        if ch == '/' && next == Some('/') {
            while i < c.len() && c[i] != '\n' {
                i += 1;
            }
        } else if ch == '/' && next == Some('*') {
            let mut depth = 0;
            while i < c.len() {
                if c[i] == '/' && c.get(i + 1) == Some(&'*') {
                    depth += 1;
                    i += 2;
                } else if c[i] == '*' && c.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
        } else if ch == '"' {
            i = skip_string(&c, i + 1);
        } else if (ch == 'r' || ch == 'b') && starts_raw_or_byte_string(&c, i) {
            i = skip_prefixed_string(&c, i);
        } else if ch == '\'' {
            i = skip_char_or_lifetime(&c, i);
        } else if ch.is_ascii_digit() {
            while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_') {
                i += 1;
            }
            // A fraction or exponent sign is dropped with the next token pass (not an identifier).
        } else if ch.is_alphabetic() || ch == '_' {
            let s = i;
            while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_') {
                i += 1;
            }
            let word: String = c[s..i].iter().collect();
            out.push(Tok::Ident(word.trim_start_matches("r#").to_string()));
        } else if ch == ':' && next == Some(':') {
            out.push(Tok::PathSep);
            i += 2;
        } else {
            if !ch.is_whitespace() {
                out.push(Tok::Punct(ch));
            }
            i += 1;
        }
    }
    out
}

/// Index after the closing quote of a "…" string whose body starts at `i`.
fn skip_string(c: &[char], mut i: usize) -> usize {
    while i < c.len() {
        match c[i] {
            '\\' => i += 2,
            '"' => return i + 1,
            _ => i += 1,
        }
    }
    i
}

fn starts_raw_or_byte_string(c: &[char], i: usize) -> bool {
    let mut j = i;
    if c[j] == 'b' {
        j += 1;
        if c.get(j) == Some(&'\'') || c.get(j) == Some(&'"') {
            return true;
        }
    }
    if c.get(j) == Some(&'r') {
        j += 1;
        while c.get(j) == Some(&'#') {
            j += 1;
        }
        return c.get(j) == Some(&'"');
    }
    false
}

/// Skip b"…", b'…', r"…", r#"…"#, br#"…"#; `i` at the prefix.
fn skip_prefixed_string(c: &[char], mut i: usize) -> usize {
    if c[i] == 'b' {
        i += 1;
        match c.get(i) {
            Some('"') => return skip_string(c, i + 1),
            Some('\'') => return skip_char_or_lifetime(c, i),
            _ => {}
        }
    }
    // raw: r, hashes, quote … quote, hashes
    i += 1;
    let mut hashes = 0;
    while c.get(i) == Some(&'#') {
        hashes += 1;
        i += 1;
    }
    i += 1;
    while i < c.len() {
        if c[i] == '"' && (1..=hashes).all(|k| c.get(i + k) == Some(&'#')) {
            return i + 1 + hashes;
        }
        i += 1;
    }
    i
}

/// A char literal ('a', '\n', '\u{..}', '\'') or a lifetime ('a, 'static); `i` at the quote.
fn skip_char_or_lifetime(c: &[char], i: usize) -> usize {
    if c.get(i + 1) == Some(&'\\') {
        let mut j = i + 2;
        while j < c.len() && c[j] != '\'' {
            j += 1;
        }
        return j + 1;
    }
    if c.get(i + 2) == Some(&'\'') {
        return i + 3; // 'x'
    }
    i + 1 // a lifetime: the name is lexed as an identifier, harmless
}

// ---------------------------------------------------------------------------------------------
// Paths: `use` trees expanded, inline paths collected, each resolved against its module.

/// One path named in the source, absolute when it starts with `crate`, else as written.
#[derive(Debug, Clone, PartialEq)]
struct Named {
    segments: Vec<String>,
    /// From a `use` (then a proper prefix of a forbidden path is also forbidden: an alias or glob).
    imported: bool,
}

/// Everything of interest in one file.
#[derive(Debug, Default)]
struct Scan {
    paths: Vec<Named>,
    idents: Vec<String>,
    macros: Vec<String>,
    /// `Truth` used other than as `SampleData::Truth(_)`/`SampleData::Truth(..)`.
    truth_reads: usize,
    path_attributes: usize,
}

fn ident(t: Option<&Tok>) -> Option<&str> {
    match t {
        Some(Tok::Ident(s)) => Some(s),
        _ => None,
    }
}

/// Resolve `self`/`super`/`crate` at the front of `segs` for code in module `module`.
fn resolve(module: &[String], segs: &[String]) -> Vec<String> {
    let mut base: Vec<String> = module.to_vec();
    let mut rest = segs;
    match segs.first().map(String::as_str) {
        Some("self") => rest = &segs[1..],
        Some("super") => {}
        _ => return segs.to_vec(), // `crate::…`, or a crate / local name as written
    }
    while rest.first().map(String::as_str) == Some("super") {
        base.pop();
        rest = &rest[1..];
    }
    let mut out = vec!["crate".to_string()];
    out.extend(base);
    out.extend(rest.iter().cloned());
    out
}

/// Expand one `use` tree starting at `toks[i]` with `prefix`; returns the index after it.
fn use_tree(toks: &[Tok], mut i: usize, prefix: &[String], out: &mut Vec<Vec<String>>) -> usize {
    let mut path = prefix.to_vec();
    if toks.get(i) == Some(&Tok::PathSep) {
        i += 1; // leading `::`
    }
    loop {
        match toks.get(i) {
            Some(Tok::Ident(s)) if s == "self" && !path.is_empty() => {
                i += 1; // `a::{self}` is `a`
            }
            Some(Tok::Ident(s)) => {
                path.push(s.clone());
                i += 1;
            }
            Some(Tok::Punct('*')) => {
                path.push("*".to_string());
                out.push(path);
                return i + 1;
            }
            Some(Tok::Punct('{')) => {
                i += 1;
                while toks.get(i).is_some() && toks.get(i) != Some(&Tok::Punct('}')) {
                    i = use_tree(toks, i, &path, out);
                    if toks.get(i) == Some(&Tok::Punct(',')) {
                        i += 1;
                    }
                }
                return i + 1;
            }
            _ => {
                out.push(path);
                return i;
            }
        }
        match toks.get(i) {
            Some(Tok::PathSep) => i += 1,
            Some(Tok::Ident(s)) if s == "as" => {
                out.push(path);
                return i + 2; // `as name`
            }
            _ => {
                out.push(path);
                return i;
            }
        }
    }
}

fn scan(file_module: &[String], text: &str) -> Scan {
    let toks = lex(text);
    let mut s = Scan::default();
    // Inline `mod name { … }` blocks: (name, brace depth inside it).
    let mut inline: Vec<(String, usize)> = Vec::new();
    let mut depth = 0usize;
    let module = |inline: &[(String, usize)]| -> Vec<String> {
        let mut m = file_module.to_vec();
        m.extend(inline.iter().map(|(n, _)| n.clone()));
        m
    };
    let mut i = 0;
    while i < toks.len() {
        match &toks[i] {
            Tok::Punct('{') => depth += 1,
            Tok::Punct('}') => {
                if inline.last().is_some_and(|(_, d)| *d == depth) {
                    inline.pop();
                }
                depth = depth.saturating_sub(1);
            }
            Tok::Punct('#') => {
                // #[path = "…"] moves a module file out of sight.
                let attr = |k: usize| toks.get(i + k);
                let is_path = attr(1) == Some(&Tok::Punct('['))
                    && ident(attr(2)) == Some("path")
                    && attr(3) == Some(&Tok::Punct('='));
                if is_path {
                    s.path_attributes += 1;
                }
            }
            Tok::Ident(w) if w == "mod" => {
                if let (Some(name), Some(Tok::Punct('{'))) =
                    (ident(toks.get(i + 1)), toks.get(i + 2))
                {
                    inline.push((name.to_string(), depth + 1));
                }
            }
            Tok::Ident(w) if w == "use" => {
                let mut trees = Vec::new();
                let end = use_tree(&toks, i + 1, &[], &mut trees);
                let m = module(&inline);
                for t in trees {
                    if t.iter().any(|seg| seg == "Truth") {
                        s.truth_reads += 1;
                    }
                    s.paths.push(Named {
                        segments: resolve(&m, &t),
                        imported: true,
                    });
                }
                i = end;
                continue;
            }
            Tok::Ident(w) if w == "extern" && ident(toks.get(i + 1)) == Some("crate") => {
                if let Some(name) = ident(toks.get(i + 2)) {
                    s.paths.push(Named {
                        segments: vec![name.to_string()],
                        imported: true,
                    });
                }
            }
            Tok::Ident(w) => {
                s.idents.push(w.clone());
                if toks.get(i + 1) == Some(&Tok::Punct('!')) {
                    s.macros.push(w.clone());
                }
                if w == "Truth" && !is_ignoring_truth_arm(&toks, i) {
                    s.truth_reads += 1;
                }
                // An inline path: this identifier followed by `::`, and not itself a later
                // segment (`a::this`, `<T as X>::this`, `f::<T>::this`); `::this` is a root.
                let segment = i >= 2
                    && toks[i - 1] == Tok::PathSep
                    && matches!(toks[i - 2], Tok::Ident(_) | Tok::Punct('>'));
                if !segment && toks.get(i + 1) == Some(&Tok::PathSep) {
                    let mut segs = vec![w.clone()];
                    let mut j = i + 1;
                    while toks.get(j) == Some(&Tok::PathSep) {
                        match ident(toks.get(j + 1)) {
                            Some(n) => segs.push(n.to_string()),
                            None => break,
                        }
                        j += 2;
                    }
                    s.paths.push(Named {
                        segments: resolve(&module(&inline), &segs),
                        imported: false,
                    });
                }
            }
            _ => {}
        }
        i += 1;
    }
    s
}

/// `SampleData::Truth(_)` or `SampleData::Truth(..)`: a match arm that ignores truth.
fn is_ignoring_truth_arm(toks: &[Tok], i: usize) -> bool {
    let before =
        i >= 2 && toks[i - 1] == Tok::PathSep && ident(toks.get(i - 2)) == Some("SampleData");
    let open = toks.get(i + 1) == Some(&Tok::Punct('('));
    let wildcard = ident(toks.get(i + 2)) == Some("_") && toks.get(i + 3) == Some(&Tok::Punct(')'));
    let rest = toks.get(i + 2) == Some(&Tok::Punct('.'))
        && toks.get(i + 3) == Some(&Tok::Punct('.'))
        && toks.get(i + 4) == Some(&Tok::Punct(')'));
    before && open && (wildcard || rest)
}

fn starts_with(path: &[String], prefix: &str) -> bool {
    let p: Vec<&str> = prefix.split("::").collect();
    path.len() >= p.len() && path.iter().zip(&p).all(|(a, b)| a == b)
}

/// The violations of the core's rules in one file's text (`file_module`: its module path).
fn core_violations(file_module: &[String], text: &str, may_define_truth: bool) -> Vec<String> {
    let s = scan(file_module, text);
    let mut v = Vec::new();
    for p in &s.paths {
        let segs = &p.segments;
        let shown = segs.join("::");
        if segs.first().map(String::as_str) == Some("crate") {
            match segs.get(1) {
                Some(m) if CORE_MODULES.contains(&m.as_str()) => {}
                _ => v.push(format!("names `{shown}` (outside the core)")),
            }
            continue;
        }
        for f in FORBIDDEN_PATHS {
            let forbidden_prefix = {
                // An import of `std` itself, `std::*` or `std::{self as s}` reaches `std::fs`.
                let base: Vec<String> = segs.iter().filter(|s| *s != "*").cloned().collect();
                let f_segs: Vec<&str> = f.split("::").collect();
                p.imported
                    && base.len() < f_segs.len()
                    && base.iter().zip(&f_segs).all(|(a, b)| a == b)
            };
            if starts_with(segs, f) || forbidden_prefix {
                v.push(format!("names `{shown}` ({f} is I/O, clock or edge)"));
            }
        }
    }
    let idents: BTreeSet<&str> = s.idents.iter().map(String::as_str).collect();
    for f in FORBIDDEN_IDENTS {
        if idents.contains(f) {
            v.push(format!("uses `{f}` (wall clock or entropy)"));
        }
    }
    for m in &s.macros {
        if FORBIDDEN_MACROS.contains(&m.as_str()) {
            v.push(format!("invokes `{m}!`"));
        }
    }
    for t in TRUTH_NAMES {
        if idents.contains(t) {
            v.push(format!("names the truth message `{t}`"));
        }
    }
    if !may_define_truth && s.truth_reads > 0 {
        v.push(format!(
            "reads truth: `Truth` other than as the ignoring arm `SampleData::Truth(_)` ({}×)",
            s.truth_reads
        ));
    }
    if s.path_attributes > 0 {
        v.push("has a #[path] attribute (module file outside the checked folders)".to_string());
    }
    v
}

fn core_files() -> Vec<PathBuf> {
    let mut files = Vec::new();
    for c in CORE {
        let p = src().join(c);
        assert!(p.exists(), "core part {c} not found: update CORE");
        let before = files.len();
        rust_files(&p, &mut files);
        assert!(files.len() > before, "core part {c} has no .rs file");
    }
    files
}

#[test]
fn the_estimator_core_names_no_io_clock_edge_or_truth() {
    let src = src();
    let mut report = Vec::new();
    let files = core_files();
    for f in &files {
        let rel = f.strip_prefix(&src).expect("below src");
        let text = fs::read_to_string(f).expect("readable source");
        // sample.rs is the vocabulary: it defines the Truth sample (the decoder emits it).
        let defines = rel == Path::new("sample.rs");
        for v in core_violations(&module_path(rel), &text, defines) {
            report.push(format!("src/{}: {v}", rel.display()));
        }
    }
    assert!(files.len() >= 20, "only {} core files found", files.len());
    assert!(
        report.is_empty(),
        "the estimator core must not reach I/O, the clock, the edge or truth:\n{}",
        report.join("\n")
    );
}

/// Top-level modules of the library and the other top-level modules each one names.
fn module_graph() -> BTreeMap<String, BTreeSet<String>> {
    let src = src();
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let binary_only = |rel: &Path| {
        rel == Path::new("main.rs")
            || rel == Path::new("lib.rs")
            || rel.starts_with("cli")
            || rel.starts_with("bin")
    };
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut per_file = Vec::new();
    for f in &files {
        let rel = f.strip_prefix(&src).expect("below src").to_path_buf();
        if binary_only(&rel) {
            continue;
        }
        let module = module_path(&rel);
        graph.entry(module[0].clone()).or_default();
        per_file.push((module, fs::read_to_string(f).expect("readable source")));
    }
    for (module, text) in per_file {
        let top = module[0].clone();
        for p in scan(&module, &text).paths {
            if p.segments.first().map(String::as_str) != Some("crate") {
                continue;
            }
            if let Some(other) = p.segments.get(1) {
                if *other != top && graph.contains_key(other) {
                    graph.entry(top.clone()).or_default().insert(other.clone());
                }
            }
        }
    }
    graph
}

/// One circle in `graph` as `a → b → … → a`, if any (depth-first search).
fn find_circle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        stack: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(at) = stack.iter().position(|s| s == n) {
            let mut c = stack[at..].to_vec();
            c.push(n.to_string());
            return Some(c);
        }
        if done.contains(n) {
            return None;
        }
        stack.push(n.to_string());
        for m in graph.get(n).into_iter().flatten() {
            if let Some(c) = visit(m, graph, stack, done) {
                return Some(c);
            }
        }
        stack.pop();
        done.insert(n.to_string());
        None
    }
    let mut done = BTreeSet::new();
    for n in graph.keys() {
        if let Some(c) = visit(n, graph, &mut Vec::new(), &mut done) {
            return Some(c);
        }
    }
    None
}

#[test]
fn top_level_modules_import_each_other_without_circles() {
    let graph = module_graph();
    for m in ["link", "filter", "daemon", "config", "pipeline"] {
        assert!(graph.contains_key(m), "module {m} not found in {graph:?}");
    }
    // The graph is real: the edge depends on the core, the daemon on the pipeline.
    assert!(graph["pipeline"].contains("filter") && graph["daemon"].contains("pipeline"));
    if let Some(c) = find_circle(&graph) {
        panic!("import circle between top-level modules: {}", c.join(" → "));
    }
}

// ---------------------------------------------------------------------------------------------
// The checker against injected violations: each must be found, the clean text must pass.

fn violations_in(module: &str, text: &str) -> Vec<String> {
    let m: Vec<String> = module.split("::").map(str::to_string).collect();
    core_violations(&m, text, false)
}

#[test]
fn checker_finds_io_clock_and_edge_in_every_spelling() {
    let bad = [
        "use std::fs;",
        "use std::{collections::VecDeque, io::Read};",
        "use std::{self as s};",
        "use std as s;",
        "use std::*;",
        "use ::tokio::sync::mpsc;",
        "fn f() { let _ = std::fs::read(\"x\"); }",
        "fn f() { let _ = ::std::time::Duration::from_secs(1); }",
        "#[tokio::main] async fn main() {}",
        "use mavlink::dialects::ardupilotmega::MavMessage;",
        "extern crate serialport;",
        "fn f() -> Instant { todo!() }",
        "fn f() { let _ = SystemTime::now(); }",
        "fn f() { let mut r = rand::thread_rng(); }",
        "fn f() { println!(\"x\"); }",
        "fn f() { std::thread::sleep(d); }",
        "fn f() { let _ = std::env::var(\"X\"); }",
        "use crate::link::decode::Decoder;",
        "use crate::{filter, daemon::Daemon};",
        "fn f(c: &crate::config::Config) {}",
        "use super::super::link::Decoder;",
        "fn f() { super::super::daemon::run(); }",
        "use self::super::super::output::OutputStream;",
        "fn f(s: &Sample) { if let SampleData::Truth(t) = &s.data { use_it(t) } }",
        "use crate::sample::Truth;",
        "fn f() { let _ = HIL_STATE_QUATERNION; }",
        "#[path = \"../link/decode.rs\"] mod decode;",
    ];
    for b in bad {
        // As a file of the filter (src/filter/x.rs: two `super`s reach the crate root).
        assert!(!violations_in("filter::x", b).is_empty(), "not caught: {b}");
    }
}

#[test]
fn checker_passes_pure_code_and_the_ignoring_truth_arm() {
    let clean = r##"
        //! Uses std::fs and Instant only in a comment; "std::net" in a string; r#"tokio::x"#.
        use std::collections::{HashMap, VecDeque};
        use std::f64::consts::PI;
        use nalgebra::{Matrix3, Vector3};
        use super::nominal::Nominal; // within filter
        use crate::{ins::rotation, sample::{Sample, SampleData}};
        /* a block /* nested */ comment naming std::io */
        fn f<'a>(s: &'a Sample) -> char {
            match &s.data {
                SampleData::Truth(_) | SampleData::AutopilotPosition(..) => {}
                _ => {}
            }
            tracing::warn!("rate-limited {}", PI);
            let q = '"';
            let _d = core::time::Duration::from_millis(1); // core::time::Duration is a number
            q
        }
        #[cfg(test)]
        mod tests {
            use super::*;
            #[test]
            fn t() { assert!(true); }
        }
    "##;
    let v = violations_in("filter::x", clean);
    assert!(v.is_empty(), "pure code flagged: {v:?}");
}

#[test]
fn checker_resolves_super_inside_inline_modules() {
    // In src/sample.rs, `mod tests { use super::*; }` is `crate::sample::*`: allowed...
    assert!(violations_in("sample", "mod tests { use super::*; }").is_empty());
    // ...but at the file level `super::*` is the crate root, which holds the edge.
    assert!(!violations_in("sample", "use super::*;").is_empty());
}

#[test]
fn circle_finder_finds_a_circle_and_only_then() {
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let edge = |g: &mut BTreeMap<String, BTreeSet<String>>, a: &str, b: &str| {
        g.entry(a.into()).or_default().insert(b.into());
        g.entry(b.into()).or_default();
    };
    edge(&mut g, "daemon", "pipeline");
    edge(&mut g, "pipeline", "config");
    edge(&mut g, "config", "filter");
    assert_eq!(find_circle(&g), None);
    edge(&mut g, "config", "daemon");
    let c = find_circle(&g).expect("circle");
    assert_eq!(c.first(), c.last());
    assert!(c.contains(&"config".to_string()) && c.contains(&"daemon".to_string()));
}
