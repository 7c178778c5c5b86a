//! The filter's modules import each other without circles, and none reaches up into the
//! configuration file loader, the link or the daemon (`src/filter/mod.rs` describes the
//! layers). Reads the crate's own sources: every `use`, every inline `crate::filter::…` /
//! `super::…` path, and every `mod` declaration (a parent depends on its children) is an edge (unit tests aside)
//! between modules; the graph must have no cycle.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Module path (segments below `filter`) of a source file.
fn module_of(rel: &Path) -> Vec<String> {
    let mut segs: Vec<String> = rel
        .iter()
        .map(|s| s.to_string_lossy().trim_end_matches(".rs").to_string())
        .collect();
    if segs.last().is_some_and(|s| s == "mod") {
        segs.pop();
    }
    segs
}

fn collect(dir: &Path, base: &Path, out: &mut BTreeMap<Vec<String>, String>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .expect("src/filter is readable")
        .flatten()
        .map(|e| e.path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            collect(&p, base, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            let rel = p.strip_prefix(base).expect("under base");
            let text = std::fs::read_to_string(&p).expect("source is readable");
            // Unit tests (`#[cfg(test)] mod tests`, with its `use super::*`) are not layering.
            let code = text.split("#[cfg(test)]").next().unwrap_or("").to_string();
            out.insert(module_of(rel), code);
        }
    }
}

/// Expand one level of `{a, b::c}` groups in a `use` path.
fn expand(path: &str) -> Vec<String> {
    match (path.find('{'), path.rfind('}')) {
        (Some(a), Some(b)) if a < b => path[a + 1..b]
            .split(',')
            .map(|item| format!("{}{}", &path[..a], item.trim()))
            .collect(),
        _ => vec![path.to_string()],
    }
}

/// The longest known module named by `segs`.
fn resolve(segs: &[String], known: &BTreeSet<Vec<String>>) -> Option<Vec<String>> {
    (0..=segs.len())
        .rev()
        .map(|n| segs[..n].to_vec())
        .find(|m| known.contains(m))
}

#[test]
fn filter_modules_form_no_import_cycle_and_stay_below_config_link_daemon() {
    let base = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/filter");
    let mut files = BTreeMap::new();
    collect(&base, &base, &mut files);
    assert!(files.len() > 20, "found only {} filter files", files.len());
    let known: BTreeSet<Vec<String>> = files.keys().cloned().collect();
    let mut edges: BTreeMap<Vec<String>, BTreeSet<Vec<String>>> = BTreeMap::new();
    let ident = |c: char| c.is_alphanumeric() || c == '_' || c == ':' || c == '{' || c == '}';
    for (m, text) in &files {
        for (no, line) in text.lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            for bad in [
                "crate::config",
                "crate::link",
                "crate::daemon",
                "mavlink::",
                "tokio",
            ] {
                assert!(
                    !code.contains(bad),
                    "filter/{}: line {} reaches `{bad}`",
                    m.join("/"),
                    no + 1
                );
            }
            let decl = code
                .trim()
                .trim_start_matches("pub ")
                .trim_start_matches("pub(crate) ");
            if let Some(child) = decl.strip_prefix("mod ").and_then(|r| r.strip_suffix(';')) {
                let mut c = m.clone();
                c.push(child.trim().to_string());
                edges.entry(m.clone()).or_default().insert(c);
                continue;
            }
            // Paths: `use` statements (possibly relative to this module) and inline ones.
            let mut paths = Vec::new();
            let trimmed = decl.trim_start_matches("use ");
            if decl.starts_with("use ") {
                paths.extend(expand(trimmed.trim_end_matches(';')));
            }
            for start in ["crate::filter::", "super::"] {
                let mut rest = code;
                while let Some(i) = rest.find(start) {
                    let tail: String = rest[i..].chars().take_while(|c| ident(*c)).collect();
                    paths.extend(expand(&tail));
                    rest = &rest[i + start.len()..];
                }
            }
            for p in paths {
                let segs: Vec<&str> = p.split("::").map(str::trim).collect();
                let abs: Vec<String> = if segs[0] == "crate" && segs.get(1) == Some(&"filter") {
                    segs[2..].iter().map(|s| s.to_string()).collect()
                } else if segs[0] == "super" {
                    let ups = segs.iter().take_while(|s| **s == "super").count();
                    let mut a: Vec<String> = m[..m.len().saturating_sub(ups)].to_vec();
                    a.extend(segs[ups..].iter().map(|s| s.to_string()));
                    a
                } else if segs[0] == "self"
                    || known.contains(&[m.clone(), vec![segs[0].to_string()]].concat())
                {
                    let skip = usize::from(segs[0] == "self");
                    let mut a = m.clone();
                    a.extend(segs[skip..].iter().map(|s| s.to_string()));
                    a
                } else {
                    continue;
                };
                if let Some(target) = resolve(&abs, &known) {
                    if &target != m {
                        edges.entry(m.clone()).or_default().insert(target);
                    }
                }
            }
        }
    }
    // Depth-first search for a back edge.
    fn visit(
        m: &Vec<String>,
        edges: &BTreeMap<Vec<String>, BTreeSet<Vec<String>>>,
        state: &mut BTreeMap<Vec<String>, u8>,
        stack: &mut Vec<Vec<String>>,
    ) {
        state.insert(m.clone(), 1);
        stack.push(m.clone());
        for t in edges.get(m).into_iter().flatten() {
            match state.get(t) {
                Some(1) => {
                    let cycle: Vec<String> = stack
                        .iter()
                        .skip_while(|s| *s != t)
                        .chain([t])
                        .map(|s| format!("filter::{}", s.join("::")))
                        .collect();
                    panic!("import cycle: {}", cycle.join(" → "));
                }
                Some(_) => {}
                None => visit(t, edges, state, stack),
            }
        }
        stack.pop();
        state.insert(m.clone(), 2);
    }
    let mut state = BTreeMap::new();
    for m in &known {
        if !state.contains_key(m) {
            visit(m, &edges, &mut state, &mut Vec::new());
        }
    }
    // The test sees the edges it must: the estimator uses the core, GPS fusion uses the core.
    let e = |a: &str, b: &str| {
        let v = |s: &str| s.split('/').map(String::from).collect::<Vec<_>>();
        edges.get(&v(a)).is_some_and(|t| t.contains(&v(b)))
    };
    assert!(
        e("estimator", "core")
            && e("aiding/gps/fusion", "core")
            && e("aiding/gps/origin", "aiding/gps/fusion")
    );
}
