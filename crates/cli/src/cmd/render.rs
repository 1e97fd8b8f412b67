//! `crest-rl render`: top-down pictures of a driving scenario, and animations of an episode.

use crate::CliError;
use crate::args::{PolicyKind, RenderArgs};
use crate::cmd::drive::drive_env;
use crest_algo::rng_stream;
use crest_env::Env;
use crest_sim::expert::{Expert, ExpertConfig};
use crest_viz::{GifBuilder, RenderOptions, draw_actors, encode_png, map_view, render_map, render_static};
use rand::Rng;

pub fn run(a: RenderArgs) -> Result<(), CliError> {
    let gif = a.out.extension().is_some_and(|e| e.eq_ignore_ascii_case("gif"));
    if a.episode != gif {
        return Err(CliError::input("--episode writes an animated .gif; a single picture needs a .png --out"));
    }
    if a.out.exists() {
        return Err(CliError::input(format!("--out {} exists; choose a new file", a.out.display())));
    }
    if a.long_side == 0 || a.frame_every == 0 {
        return Err(CliError::input("--long-side and --frame-every must be positive"));
    }
    let mut env = drive_env(&a.env, &a.set)?;
    let mut obs = vec![0.0f32; env.observation_space().dim()];
    env.reset(Some(a.seed), &mut obs).map_err(|e| CliError::runtime(e.to_string()))?;
    let opts = RenderOptions { long_side_px: a.long_side, ..RenderOptions::default() };
    let bytes = if !a.episode {
        encode_png(&render_map(env.world().expect("reset builds a world"), &opts))
    } else {
        let world = env.world().expect("reset builds a world");
        let view = map_view(world.map(), &opts);
        let background = render_static(world.map(), &view, &opts);
        let mut gif = GifBuilder::new();
        let mut expert = Expert::new(&ExpertConfig::default());
        let mut rng = rng_stream(a.seed, 1);
        let mut action = [0.0f32; 2];
        let (mut step, mut ret) = (0u64, 0.0);
        let reason = loop {
            if step % a.frame_every == 0 {
                let mut frame = background.clone();
                draw_actors(&mut frame, &view, env.world().expect("world"), &opts);
                gif.push(&frame, 100 * a.frame_every as u32).map_err(|e| CliError::runtime(e.to_string()))?;
            }
            action = match a.policy {
                PolicyKind::Expert => {
                    let act = expert.act(env.world().expect("world"), env.navigation().expect("navigation"));
                    [act[0] as f32, act[1] as f32]
                }
                PolicyKind::Random => [rng.random_range(-1.0..=1.0), rng.random_range(-1.0..=1.0)],
                PolicyKind::Idle => action,
            };
            let s = env.step(&action, &mut obs).map_err(|e| CliError::runtime(e.to_string()))?;
            ret += s.reward;
            step += 1;
            if s.done() {
                break crest_algo::off_policy::termination_reason(s.info.events, s.terminated);
            }
        };
        eprintln!("episode of scenario {}: {step} steps, return {ret:.1}, ended by {reason}", env.scenario().unwrap_or(a.seed));
        gif.finish().map_err(|e| CliError::runtime(e.to_string()))?
    };
    std::fs::write(&a.out, bytes).map_err(|e| CliError::runtime(format!("cannot write {}: {e}", a.out.display())))
}
