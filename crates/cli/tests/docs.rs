//! Every relative link in the README, ARCHITECTURE.md, CHANGELOG.md and the pages under
//! `docs/` resolves to a file or folder of the repository (anchors are not checked).

mod common;

use std::path::{Path, PathBuf};

fn pages(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            pages(&p, out);
        } else if p.extension().is_some_and(|x| x == "md") {
            out.push(p);
        }
    }
}

/// The targets of `[text](target)` links in `text` outside fenced code blocks, without any `#anchor`.
fn links(text: &str) -> Vec<String> {
    let mut prose = String::new();
    let mut fenced = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
        } else if !fenced {
            prose.push_str(line);
            prose.push('\n');
        }
    }
    let mut v = Vec::new();
    let mut rest = prose.as_str();
    while let Some(i) = rest.find("](") {
        rest = &rest[i + 2..];
        let Some(j) = rest.find(')') else { break };
        let target = rest[..j].split('#').next().unwrap_or_default().trim();
        if !target.is_empty() && !target.contains("://") && !target.starts_with("mailto:") {
            v.push(target.to_string());
        }
        rest = &rest[j..];
    }
    v
}

#[test]
fn every_relative_link_in_the_docs_resolves() {
    let root = common::root();
    let mut files: Vec<PathBuf> = ["README.md", "ARCHITECTURE.md", "CHANGELOG.md"].iter().map(|f| root.join(f)).collect();
    pages(&root.join("docs"), &mut files);
    let mut broken = Vec::new();
    for f in &files {
        let text = common::read(f);
        for target in links(&text) {
            if !f.parent().unwrap().join(&target).exists() {
                broken.push(format!("{}: {target}", f.strip_prefix(&root).unwrap_or(f).display()));
            }
        }
    }
    assert!(broken.is_empty(), "broken links:\n{}", broken.join("\n"));
    assert!(links("see [a](docs/a.md#x) and [b](https://x.org) [c](../c)\n```\nf(x)](y)\n```") == ["docs/a.md", "../c"]);
}
