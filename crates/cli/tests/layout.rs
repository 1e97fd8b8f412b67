//! The workspace's module graph has no cycles between the top-level modules of a crate: no
//! two modules import each other (test modules aside), so each can be read before the other.

mod common;

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// The `crate::<module>` paths a source file's code names (comments and its `#[cfg(test)]`
/// part aside: a doc link is no import).
fn crate_refs(text: &str) -> BTreeSet<String> {
    let mut kept = Vec::new();
    let mut lines = text.lines();
    while let Some(l) = lines.next() {
        if l.trim() == "#[cfg(test)]" {
            // `mod tests;` is one line; an inline `mod tests {` runs to the end of the file.
            match lines.next() {
                Some(m) if m.trim_start().starts_with("mod ") && m.trim_end().ends_with('{') => break,
                _ => continue,
            }
        }
        kept.push(l.find("//").map_or(l, |i| &l[..i]));
    }
    let code = kept.join("\n");
    let code = code.as_str();
    let mut out = BTreeSet::new();
    for (i, _) in code.match_indices("crate::") {
        let before = code[..i].chars().last();
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue; // `my_crate::`, not `crate::`
        }
        let name: String = code[i + 7..].chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
        if !name.is_empty() {
            out.insert(name);
        }
    }
    // `use crate::{a::X, b}` groups.
    for (i, _) in code.match_indices("crate::{") {
        let group = &code[i + 8..code[i..].find('}').map_or(code.len(), |j| i + j)];
        for item in group.split(',') {
            let name: String = item.trim().chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
            if !name.is_empty() {
                out.insert(name);
            }
        }
    }
    out
}

fn rs_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            rs_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// Edges `module → modules it names` between the top-level modules of the crate at `src`.
fn graph(src: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let mut files = Vec::new();
    rs_files(src, &mut files);
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for f in files {
        let rel = f.strip_prefix(src).unwrap();
        let top = rel.components().next().unwrap().as_os_str().to_string_lossy().trim_end_matches(".rs").to_string();
        if top == "lib" || top == "main" || f.file_name().is_some_and(|n| n == "tests.rs") {
            continue;
        }
        for m in crate_refs(&common::read(&f)) {
            if m != top {
                g.entry(top.clone()).or_default().insert(m);
            }
        }
    }
    g
}

#[test]
fn no_two_modules_of_a_crate_import_each_other() {
    let mut cycles = Vec::new();
    for e in std::fs::read_dir(common::root().join("crates")).unwrap().flatten() {
        let src = e.path().join("src");
        if !src.is_dir() {
            continue;
        }
        let g = graph(&src);
        for (a, targets) in &g {
            for b in targets {
                if a < b && g.get(b).is_some_and(|t| t.contains(a)) {
                    cycles.push(format!("{}: {a} <-> {b}", e.file_name().to_string_lossy()));
                }
            }
        }
    }
    assert!(cycles.is_empty(), "modules that import each other:\n{}", cycles.join("\n"));
    let refs = crate_refs(
        "#[cfg(test)]\nmod tests;\nuse crate::{a::X, b};\nfn f() { crate::c::g(); my_crate::d(); } // [`crate::f`]\n#[cfg(test)]\nuse crate::e;\nuse crate::h;\n#[cfg(test)]\nmod tests {\n use crate::i;\n}",
    );
    assert_eq!(refs, ["a", "b", "c", "h"].map(String::from).into());
}
