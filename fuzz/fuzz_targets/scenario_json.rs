//! A MetaDrive scenario export (`python/runtime/export_scenario.py`'s JSON), parsed, imported and
//! built into a world with traffic, as `crest-rl fidelity` does.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(exported) = crest_fidelity::export::parse_scenario(text) else { return };
    let Ok(scenario) = exported.import() else { return };
    let cfg = crest_sim::traffic::TrafficConfig::default();
    let _ = scenario.world(&cfg, 0, true);
});
