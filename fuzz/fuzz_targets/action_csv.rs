//! `crest-rl trace --actions FILE`: a `steering,throttle` CSV.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(actions) = crest_cli::cmd::drive::parse_actions(text) {
        assert!(actions.iter().flatten().all(|v| v.is_finite()));
    }
});
