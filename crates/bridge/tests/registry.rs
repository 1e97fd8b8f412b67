//! The `metadrive:` ids the worker registers are the course's (docs/metadrive-task.md#env-ids),
//! and the Rust list of ids matches the worker's table. Reads the table without starting MetaDrive.

mod common;

use serde_json::{Value, json};

fn worker_table() -> serde_json::Map<String, Value> {
    let py = common::venv_python();
    let root = crest_bridge::find_root().unwrap();
    let code = "import json, sys; sys.path.insert(0, sys.argv[1]); import crest_worker as w; print(json.dumps(w.METADRIVE_IDS))";
    let out = std::process::Command::new(py).args(["-c", code]).arg(root.join("python").join("runtime")).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice::<Value>(&out.stdout).unwrap().as_object().unwrap().clone()
}

#[test]
fn metadrive_ids_are_the_course_configs() {
    let t = worker_table();
    let ids: Vec<&str> = t.keys().map(String::as_str).collect();
    let mut want = crest_bridge::METADRIVE_IDS.to_vec();
    let mut got = ids.clone();
    want.sort_unstable();
    got.sort_unstable();
    assert_eq!(got, want);
    let tut = |start: u64, n: u64, horizon: u64| json!({"start_seed": start, "num_scenarios": n, "horizon": horizon, "truncate_as_terminate": true});
    let mut easy = tut(1000, 1, 200);
    easy["map"] = json!("S");
    assert_eq!(t["MetaDrive-Tut-Easy-v0"], easy);
    assert_eq!(t["MetaDrive-Tut-Hard-v0"], tut(1000, 20, 1000));
    assert_eq!(t["MetaDrive-Tut-Test-v0"], tut(1000, 50, 1000));
    assert_eq!(t["MetaDrive-Tut-HeldOut-v0"], tut(1020, 30, 1000));
    for n in [1, 5, 10, 20, 50, 100] {
        assert_eq!(t[&format!("MetaDrive-Tut-{n}Env-v0")], tut(0, n, 1000), "{n}Env");
    }
    assert_eq!(t["MetaDrive-v0"], json!({"horizon": 1000}));
}
