//! A MetaDrive scenario export (`python/export_scenario.py`'s JSON), imported and built into a
//! world with traffic, as `crest-rl fidelity` does.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(v) = serde_json::from_slice::<serde_json::Value>(data) else { return };
    let Ok(scenario) = crest_cli::cmd::fidelity::import_json(&v) else { return };
    let cfg = crest_sim::traffic::TrafficConfig::default();
    let _ = scenario.world(&cfg, 0, true);
});
