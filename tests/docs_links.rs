//! The documentation holds together: every relative link in README.md and docs/*.md points at a
//! file that exists (and, with `#anchor`, at a heading of it, slugged as GitHub does); the
//! configuration reference lists every setting with the default the code prints; the README stays
//! a short first read that opens with the two commands; the pages carry no development history.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// README.md and every docs/*.md.
fn pages() -> Vec<PathBuf> {
    let mut v = vec![root().join("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root().join("docs"))
        .expect("docs/ exists")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .collect();
    docs.sort();
    v.extend(docs);
    v
}

/// Lines outside fenced code blocks, with inline code spans blanked.
fn prose(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut fenced = false;
    for (i, line) in text.lines().enumerate() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if fenced {
            continue;
        }
        let mut s = String::with_capacity(line.len());
        let mut in_code = false;
        for c in line.chars() {
            if c == '`' {
                in_code = !in_code;
                s.push(c);
            } else {
                s.push(if in_code { ' ' } else { c });
            }
        }
        out.push((i + 1, s));
    }
    out
}

/// GitHub's heading anchor: lower case, punctuation dropped (letters, digits, `-` and `_` kept),
/// spaces to hyphens; a repeated heading gets `-1`, `-2`, ….
fn slug(heading: &str) -> String {
    heading
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}

fn anchors(text: &str) -> HashSet<String> {
    let mut seen = HashSet::new();
    let mut fenced = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if fenced || !line.starts_with('#') {
            continue;
        }
        let base = slug(line.trim_start_matches('#').trim());
        let mut s = base.clone();
        let mut k = 1;
        while seen.contains(&s) {
            s = format!("{base}-{k}");
            k += 1;
        }
        seen.insert(s);
    }
    seen
}

/// `(line, target)` of every markdown link `[text](target)` in the prose.
fn links(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for (n, line) in prose(text) {
        let mut rest = line.as_str();
        while let Some(i) = rest.find("](") {
            let after = &rest[i + 2..];
            let Some(end) = after.find(')') else { break };
            out.push((n, after[..end].trim().to_string()));
            rest = &after[end..];
        }
    }
    out
}

#[test]
fn every_relative_link_resolves_to_a_file_and_heading() {
    let mut bad = Vec::new();
    let mut checked = 0;
    for page in pages() {
        let text = std::fs::read_to_string(&page).expect("readable");
        for (line, target) in links(&text) {
            if target.starts_with("http://")
                || target.starts_with("https://")
                || target.starts_with("mailto:")
            {
                continue;
            }
            checked += 1;
            let (path, anchor) = match target.split_once('#') {
                Some((p, a)) => (p, Some(a)),
                None => (target.as_str(), None),
            };
            let file = if path.is_empty() {
                page.clone()
            } else {
                page.parent().unwrap_or(Path::new(".")).join(path)
            };
            let here = format!("{}:{line}: {target}", page.display());
            if !file.exists() {
                bad.push(format!("{here}: no such file"));
                continue;
            }
            if let Some(a) = anchor {
                let t = std::fs::read_to_string(&file).unwrap_or_default();
                if !anchors(&t).contains(a) {
                    bad.push(format!("{here}: no heading #{a} in {}", file.display()));
                }
            }
        }
    }
    assert!(bad.is_empty(), "broken links:\n{}", bad.join("\n"));
    assert!(
        checked > 20,
        "only {checked} links checked: is the parser blind?"
    );
}

#[test]
fn the_link_checker_sees_a_broken_link_and_a_missing_anchor() {
    let text = "# A title\n## Some `code` heading (x)\nsee [a](missing.md) and [b](#some-code-heading-x), \
                `[not](a-link.md)`\n```\n[nor](this.md)\n```\n";
    let l = links(text);
    assert_eq!(
        l.iter().map(|(_, t)| t.as_str()).collect::<Vec<_>>(),
        ["missing.md", "#some-code-heading-x"]
    );
    assert!(anchors(text).contains("some-code-heading-x"));
    assert!(!anchors(text).contains("a-title-1"));
}

#[test]
fn the_configuration_reference_lists_every_setting_with_its_default() {
    let reference = std::fs::read_to_string(root().join("docs/configuration.md")).expect("page");
    let defaults = include_str!("../src/config_default.toml");
    let mut table = String::new();
    let mut n = 0;
    for line in defaults.lines() {
        if line.starts_with('[') {
            table = line.to_string();
            assert!(
                reference.contains(&format!("## `{table}`")),
                "no section for {table}"
            );
            continue;
        }
        let Some((key, value)) = line.split_once(" = ") else {
            continue;
        };
        if line.starts_with('#') {
            continue;
        }
        n += 1;
        let row = format!("| `{key}` | `{value}` |");
        assert!(
            reference.contains(&row),
            "{table} {key} = {value} is not in docs/configuration.md (expected a row starting {row})"
        );
    }
    assert!(n > 60, "only {n} settings found");
}

#[test]
fn the_readme_is_a_short_first_read_opening_with_the_two_commands() {
    let readme = std::fs::read_to_string(root().join("README.md")).expect("README");
    let lines = readme.lines().count();
    assert!(lines <= 300, "README.md has {lines} lines");
    let first_heading = readme.lines().find(|l| l.starts_with("## ")).unwrap_or("");
    assert_eq!(first_heading, "## The two commands");
    let cmds = readme
        .find("cargo run --release -- sim")
        .expect("the sim command");
    let tests = readme
        .find("cargo test --release --workspace")
        .expect("the test command");
    assert!(cmds < readme.find("## A five-minute tour").unwrap_or(0) && tests < readme.len());
    // The test command is the one CI runs.
    let ci = std::fs::read_to_string(root().join(".ci/run")).expect(".ci/run");
    assert!(ci.contains("cargo test --release --workspace"));
}

#[test]
fn the_pages_carry_no_development_history() {
    let mut bad = Vec::new();
    for page in pages() {
        let text = std::fs::read_to_string(&page).expect("readable");
        for (n, line) in prose(&text) {
            let lower = line.to_lowercase();
            // Numbers such as 7.292115e-5 stay whole: split at neither '.' nor '-'.
            let words = lower.split(|c: char| !(c.is_alphanumeric() || c == '.' || c == '-'));
            for word in words.map(|w| w.trim_matches('.')) {
                // A commit hash: 7–40 hex digits with at least one letter and one digit.
                let hexish = word.len() >= 7
                    && word.len() <= 40
                    && word.chars().all(|c| c.is_ascii_hexdigit())
                    && word.chars().any(|c| c.is_ascii_digit())
                    && word.chars().any(|c| c.is_ascii_alphabetic());
                if hexish {
                    bad.push(format!("{}:{n}: commit-like '{word}'", page.display()));
                }
            }
            for phrase in [
                "this session",
                "in session",
                "the brief",
                "the issue",
                "issue #",
                "in a worktree",
                "before the speed work",
            ] {
                if lower.contains(phrase) {
                    bad.push(format!("{}:{n}: '{phrase}'", page.display()));
                }
            }
        }
    }
    assert!(bad.is_empty(), "history in the docs:\n{}", bad.join("\n"));
}
