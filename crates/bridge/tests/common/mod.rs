//! Shared test helpers.
#![allow(dead_code)]

use std::path::PathBuf;

/// The venv interpreter; fails the test (never skips it) when `scripts/setup-python` has not
/// been run.
pub fn venv_python() -> PathBuf {
    let root = crest_bridge::find_root().expect("repo root");
    let py = crest_bridge::find_python(&root);
    assert!(
        py.exists(),
        "no Python interpreter at {}: run scripts/setup-python first (the bridge tests need the pinned venv)",
        py.display()
    );
    py
}

/// A fresh temporary directory for one test.
pub fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("crest-bridge-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

/// An executable shell script at `dir/name` with `body`.
pub fn script(dir: &std::path::Path, name: &str, body: &str) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let p = dir.join(name);
    std::fs::write(&p, format!("#!/bin/sh\n{body}\n")).expect("write script");
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).expect("chmod");
    p
}

/// Whether process `pid` still exists (and is not a zombie).
pub fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|s| !s.contains(") Z "))
}
