//! safetensors checkpoint bytes: decoded (checksum checked), then read as a resume checkpoint
//! and loaded into a small TD3 agent, as `train --resume` and `eval` do.
#![no_main]
use crest_cli::args::ConfigFlags;
use crest_cli::cmd::common::Learner;
use libfuzzer_sys::fuzz_target;
use std::sync::OnceLock;

fn plan() -> &'static crest_algo::presets::RunPlan {
    static PLAN: OnceLock<crest_algo::presets::RunPlan> = OnceLock::new();
    PLAN.get_or_init(|| {
        let flags = ConfigFlags { algo: Some("td3".into()), set: vec!["hidden=[4]".into()], ..ConfigFlags::default() };
        crest_cli::resolve::resolve_text(&flags, None).expect("td3 on Pendulum-v1 resolves")
    })
}

fuzz_target!(|data: &[u8]| {
    let Ok((map, _meta)) = crest_nn::checkpoint::decode_with(data) else { return };
    let _ = crest_algo::bookkeeping::logged_rows(&map);
    for name in ["loop.rng.explore", "loop.rng.sample", "loop.rng.update"] {
        let _ = crest_algo::resume::get_rng(&map, name);
    }
    let _ = crest_algo::resume::get_f64s(&map, "loop.obs");
    let space = crest_env::BoxSpace::new(vec![-2.0], vec![2.0]);
    if let Ok(mut learner) = Learner::build(plan(), 3, &space) {
        let _ = learner.import(&map);
    }
});
