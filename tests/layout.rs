//! The layout shows the architecture (docs/architecture.md): every `crate::…` path in the
//! library's code (tests and comments aside) runs down the layers, so there is no import circle
//! between top-level modules, and the layers below the front ends never name them.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The top-level modules of the library, lowest layer first: a module may name only modules
/// before it (and itself).
const LAYERS: &[&str] = &[
    "error",
    "base",
    "data",
    "policy",
    "resops",
    "gradient",
    "girl",
    "fit",
    "cluster",
    "cost",
    "search",
    "simulators",
    "como",
    "transport",
    "watch",
    "studies",
    "testkit",
    "report",
    "sinks",
    "dashboard",
];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let p = entry.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// The code of a file without its `#[cfg(test)] mod tests` and its comments.
fn code(text: &str) -> String {
    let text = match text.find("#[cfg(test)]\nmod tests") {
        Some(i) => &text[..i],
        None => text,
    };
    text.lines()
        .map(|l| match l.find("//") {
            Some(i) => &l[..i],
            None => l,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The top-level modules a file names through `crate::`.
fn named(code: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let mut rest = code;
    while let Some(i) = rest.find("crate::") {
        let before = rest[..i].chars().last();
        rest = &rest[i + "crate::".len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == '$') {
            continue; // `$crate::` in a macro, or a longer identifier
        }
        let ident = |t: &str| -> String {
            t.trim_start()
                .chars()
                .take_while(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || *c == '_')
                .collect()
        };
        if let Some(group) = rest.strip_prefix('{') {
            // `crate::{a::X, b}`: the first name of every member
            let end = group.find('}').unwrap_or(group.len());
            out.extend(group[..end].split(',').map(ident).filter(|n| !n.is_empty()));
        } else if !rest.starts_with(|c: char| c.is_ascii_uppercase()) {
            // (`crate::Error`, `crate::Result`, `crate::Choice`: the root's re-exports of the
            // lowest layers)
            out.insert(ident(rest));
        }
    }
    out
}

#[test]
fn every_import_of_the_library_runs_down_its_layers() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let rank: BTreeMap<&str, usize> = LAYERS.iter().enumerate().map(|(i, m)| (*m, i)).collect();
    let mut upward = Vec::new();
    let mut unknown = BTreeSet::new();
    for f in &files {
        let rel = f.strip_prefix(&src).unwrap();
        let top = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy()
            .trim_end_matches(".rs")
            .to_string();
        if ["lib", "main", "cli"].contains(&top.as_str()) {
            continue; // the crate root's former paths, and the binary
        }
        let Some(&here) = rank.get(top.as_str()) else {
            unknown.insert(top.clone());
            continue;
        };
        let text = std::fs::read_to_string(f).unwrap();
        for m in named(&code(&text)) {
            match rank.get(m.as_str()) {
                Some(&there) if there > here => {
                    upward.push(format!("{} names crate::{m}", rel.display()))
                }
                Some(_) => {}
                None => {
                    unknown.insert(m);
                }
            }
        }
    }
    assert!(
        unknown.is_empty(),
        "modules missing from LAYERS (place each in its layer): {unknown:?}"
    );
    assert!(
        upward.is_empty(),
        "imports that run up the layers:\n{}",
        upward.join("\n")
    );
    // and the check sees the code: the library has dozens of files and they name each other
    assert!(files.len() > 50, "{} files", files.len());
}
