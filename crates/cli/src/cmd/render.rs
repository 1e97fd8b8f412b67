//! `crest-rl render`: top-down pictures of a driving scenario, and animations of an episode
//! driven by the scripted expert, a scripted policy, or a run's trained policy.

use crate::CliError;
use crate::args::{PolicyKind, RenderArgs, ViewKind};
use crate::cmd::common::Learner;
use crate::cmd::common::drive_env;
use crest_algo::rng_stream;
use crest_env::Env;
use crest_env::drive::DriveEnv;
use crest_sim::expert::{Expert, ExpertConfig};
use crest_viz::{Anchor, Canvas, GifBuilder, RenderOptions, View, draw_actors, encode_png, map_view, render_map, render_static};
use rand::Rng;

/// The follow camera: picture size [px] and scale [px/m].
const FOLLOW: (u32, u32, f64) = (960, 540, 6.0);
/// Below this scale [px/m] a whole-map frame is unreadable, and `auto` follows the ego.
const MIN_FULL_PX_PER_M: f64 = 4.0;

/// Who drives the ego.
enum Driver {
    Trained(Box<Learner>, String),
    Expert(Box<Expert>),
    Random(Box<rand_chacha::ChaCha8Rng>),
    Idle,
}

impl Driver {
    fn name(&self) -> String {
        match self {
            Driver::Trained(_, what) => what.clone(),
            Driver::Expert(_) => "scripted expert".into(),
            Driver::Random(_) => "uniform random actions".into(),
            Driver::Idle => "idle (no steering, no throttle)".into(),
        }
    }

    fn act(&mut self, env: &DriveEnv, obs: &[f32], last: [f32; 2]) -> [f32; 2] {
        match self {
            Driver::Trained(l, _) => {
                let mut a = [0.0f32; 2];
                l.act(obs, 1, &mut a);
                a
            }
            Driver::Expert(e) => {
                let act = e.act(env.world().expect("world"), env.navigation().expect("navigation"));
                [act[0] as f32, act[1] as f32]
            }
            Driver::Random(rng) => [rng.random_range(-1.0..=1.0), rng.random_range(-1.0..=1.0)],
            Driver::Idle => last,
        }
    }
}

/// `crest-rl render`.
pub fn run(a: RenderArgs) -> Result<(), CliError> {
    let ext = |x: &str| a.out.extension().is_some_and(|e| e.eq_ignore_ascii_case(x));
    if a.episode != ext("gif") || (!a.episode && !ext("png")) {
        return Err(CliError::input("--episode writes an animated .gif; a single picture needs a .png --out"));
    }
    crate::cmd::check_new_file("--out", &a.out)?;
    if a.long_side == 0 || a.frame_every == 0 {
        return Err(CliError::input("--long-side and --frame-every must be positive"));
    }
    if a.long_side > crest_viz::canvas::MAX_SIDE {
        return Err(CliError::input(format!("--long-side must be at most {} [px], got {}", crest_viz::canvas::MAX_SIDE, a.long_side)));
    }
    if a.run.is_some() && !a.episode {
        return Err(CliError::input("--run drives an --episode (a .gif); a picture of the first frame needs no policy"));
    }
    // A run being trained holds its directory's lock: render it once it is done.
    let _lock = match &a.run {
        Some(dir) => Some(crest_runlog::ReadLock::acquire(dir).map_err(|e| CliError::input(e.to_string()))?),
        None => None,
    };
    let loaded = match &a.run {
        Some(dir) => Some(crate::cmd::eval::load_checkpoint(dir, a.checkpoint.as_deref())?),
        None => None,
    };
    // With --run: the run's env keys, then --set; the run's env unless --env names another.
    let env_id = match (&a.env, &loaded) {
        (Some(e), _) => e.clone(),
        (None, Some((plan, _, _))) => plan.run.env.clone(),
        (None, None) => return Err(CliError::input("--env is required without --run")),
    };
    let mut set: Vec<String> = loaded.iter().flat_map(|(plan, _, _)| plan.env.iter().map(|(k, v)| format!("{k}={v}"))).collect();
    set.extend(a.set.iter().cloned());
    let mut env = drive_env(&env_id, &set)?;
    crate::cmd::common::check_scenarios(&env, &env_id, &format!("--seed {}", a.seed), a.seed, a.seed)?;
    let mut obs = vec![0.0f32; env.observation_space().dim()];
    env.reset(Some(a.seed), &mut obs).map_err(|e| CliError::runtime(e.to_string()))?;
    let opts = RenderOptions { long_side_px: a.long_side, ..RenderOptions::default() };
    let bytes = if !a.episode {
        encode_png(&render_map(env.world().expect("reset builds a world"), &opts))
    } else {
        let mut driver = match loaded {
            Some((plan, map, ckpt)) => {
                let mut l = Learner::build(&plan, env.observation_space().dim(), env.action_space())?;
                l.import(&map).map_err(|e| CliError::input(format!("{}: {e}", ckpt.display())))?;
                Driver::Trained(Box::new(l), format!("{} policy ({})", plan.run.algo.name(), ckpt.display()))
            }
            None => match a.policy {
                PolicyKind::Expert => Driver::Expert(Box::new(Expert::new(&ExpertConfig::default()))),
                PolicyKind::Random => Driver::Random(Box::new(rng_stream(a.seed, 1))),
                PolicyKind::Idle => Driver::Idle,
            },
        };
        animate(&mut env, &mut obs, &mut driver, &a, &opts)?
    };
    crate::cmd::common::write_new_file("--out", &a.out, |tmp| {
        std::fs::write(tmp, bytes).map_err(|e| CliError::runtime(format!("cannot write {}: {e}", a.out.display())))
    })
}

/// One episode as a GIF, a frame every `a.frame_every` steps, each with the overlay.
fn animate(env: &mut DriveEnv, obs: &mut [f32], driver: &mut Driver, a: &RenderArgs, opts: &RenderOptions) -> Result<Vec<u8>, CliError> {
    let map = env.world().expect("reset builds a world").map().clone();
    let full = map_view(&map, opts);
    let follow = match a.view {
        ViewKind::Full => false,
        ViewKind::Follow => true,
        ViewKind::Auto => full.px_per_m < MIN_FULL_PX_PER_M,
    };
    let frame_opts = RenderOptions { ego_halo: !follow, ..*opts };
    let background = (!follow).then(|| render_static(&map, &full, &frame_opts));
    let who = driver.name();
    let mut gif = GifBuilder::new();
    let (mut action, mut step, mut ret, mut reward) = ([0.0f32; 2], 0u64, 0.0, 0.0);
    let mut events = String::new();
    let mut push = |env: &DriveEnv, step: u64, reward: f64, ret: f64, events: &str| -> Result<(), CliError> {
        let world = env.world().expect("world");
        let (view, mut frame) = match &background {
            Some(bg) => (full, bg.clone()),
            None => {
                let v = View::centered(world.ego().position(), FOLLOW.2, FOLLOW.0, FOLLOW.1);
                (v, render_static(&map, &v, &frame_opts))
            }
        };
        draw_actors(&mut frame, &view, world, &frame_opts);
        let lines = [
            format!("step {step} ({:.1} s)", step as f64 * 0.1),
            format!("speed {:.1} km/h", world.ego().speed() * 3.6),
            format!("reward {reward:+.2}, return {ret:.1}"),
            if events.is_empty() { "events: none".to_string() } else { format!("events: {events}") },
        ];
        overlay(&mut frame, &lines, &who, &frame_opts);
        gif.push(&frame, 100 * a.frame_every as u32).map_err(|e| CliError::runtime(e.to_string()))
    };
    let reason = loop {
        if step % a.frame_every == 0 {
            push(env, step, reward, ret, &events)?;
        }
        action = driver.act(env, obs, action);
        let s = env.step(&action, obs).map_err(|e| CliError::runtime(e.to_string()))?;
        (reward, ret, step) = (s.reward, ret + s.reward, step + 1);
        events = s.info.events.iter().map(|e| e.name()).collect::<Vec<_>>().join(", ");
        if s.done() {
            push(env, step, reward, ret, &events)?;
            break crest_algo::bookkeeping::termination_reason(s.info.events, s.terminated);
        }
    };
    eprintln!("episode of scenario {}: {step} steps, return {ret:.1}, ended by {reason} ({who})", env.scenario().unwrap_or(a.seed));
    gif.finish().map_err(|e| CliError::runtime(e.to_string()))
}

/// The numbers of the step at the top left, and the legend (who drives, the colours) at the bottom.
fn overlay(frame: &mut Canvas, lines: &[String], who: &str, opts: &RenderOptions) {
    let t = &opts.theme;
    let size = 15.0;
    let box_w = lines.iter().map(|l| crest_viz::label_width(l, size)).fold(0.0, f64::max) + 16.0;
    let box_h = lines.len() as f64 * (size + 4.0) + 10.0;
    frame.blend_polygons(&[vec![[4.0, 4.0], [4.0 + box_w, 4.0], [4.0 + box_w, 4.0 + box_h], [4.0, 4.0 + box_h]]], t.marker, 0.85);
    for (k, l) in lines.iter().enumerate() {
        frame.label(12.0, 4.0 + (k as f64 + 1.0) * (size + 4.0), l, size, t.outline, Anchor::Left);
    }
    let y = f64::from(frame.height()) - 10.0;
    let legend = [(format!("ego: {who}"), t.ego), ("traffic".to_string(), t.traffic)];
    let mut x = 12.0;
    for (text, color) in legend {
        let w = crest_viz::label_width(&text, size);
        frame.blend_polygons(
            &[vec![[x - 6.0, y - size - 2.0], [x + w + 20.0, y - size - 2.0], [x + w + 20.0, y + 5.0], [x - 6.0, y + 5.0]]],
            t.marker,
            0.85,
        );
        frame.fill_circle([x + 4.0, y - size / 3.0], 5.0, color);
        frame.label(x + 14.0, y, &text, size, t.outline, Anchor::Left);
        x += w + 34.0;
    }
}
