//! `--config` TOML text and `--set` lines, resolved and validated as `crest-rl train` does.
//! Input: the TOML text, then optional `\n--set\n` separated `KEY=VALUE` lines.
#![no_main]
use crest_cli::args::ConfigFlags;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let mut parts = text.split("\n--set\n");
    let toml = parts.next().unwrap_or_default();
    let flags = ConfigFlags { set: parts.map(str::to_string).collect(), ..ConfigFlags::default() };
    if let Ok(plan) = crest_cli::resolve::resolve_text(&flags, Some(toml)) {
        // What resolves must write back and read again as the same plan.
        let written = crest_cli::resolve::config_toml(&plan.config());
        let again = crest_cli::resolve::resolve_text(&ConfigFlags::default(), Some(&written)).expect("a written config reads back");
        assert_eq!(crest_cli::resolve::config_toml(&again.config()), written);
    }
});
