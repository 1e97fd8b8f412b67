//! `--reference DIR`: the paper's `progress.csv` logs (and ours).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(c) = crest_runlog::results::parse_curve(text, "fuzz.csv") {
        assert!(c.steps.len() == c.reward.len() && c.reward.len() == c.success.len());
        let _ = crest_runlog::results::interpolate(&c.steps, &c.reward, 1000.0);
    }
});
