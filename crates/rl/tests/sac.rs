//! SAC: the actor-loss gradient against finite differences, a checkpoint round trip, and a small
//! learning run on Pendulum-v1 with a seed known to work (see learning.rs for the threshold).

use crest_algo::algo::{Sac, SacConfig};
use crest_algo::bookkeeping::{EpisodeRecord, Hooks};
use crest_algo::buffer::Batch;
use crest_algo::off_policy::{self, LoopConfig, LoopParts};
use crest_algo::sampler::crest::{CrestSampler, SamplerConfig};
use crest_algo::sampler::{BatchSampler, SamplerKind, Uniform};
use crest_algo::{Agent, CoresetCritic, Policy, rng_stream};
use crest_env::{BoxSpace, VecEnv};
use crest_nn::TensorMap;
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// `(1/B) Σ w_b (α log π(a_b|s_b) − min(Q1, Q2)(s_b, a_b))` at fixed noise, differentiated through
/// the squashed sample, its log-prob (log-det included), the log-std bound and both critics.
#[test]
fn actor_loss_gradient_matches_finite_differences() {
    const H: f32 = 1e-3;
    let space = BoxSpace::new(vec![-2.0, 0.0], vec![2.0, 1.0]);
    let (obs_dim, n) = (3, 6);
    let cfg = SacConfig { hidden: vec![8], alpha: 0.3, ..SacConfig::default() };
    let mut sac = Sac::new(cfg, obs_dim, &space, &mut rng_stream(7, 0));
    let mut rng = rng_stream(7, 9);
    let obs: Vec<f32> = (0..n * obs_dim).map(|_| rng.random_range(-1.0..1.0)).collect();
    let weight: Vec<f32> = (0..n).map(|_| rng.random_range(0.5..2.0)).collect();
    let eps: Vec<f32> = (0..n * 2).map(|_| StandardNormal.sample(&mut rng)).collect();

    let base = sac.actor_loss(&obs, &weight, &eps) as f64;
    let grads = sac.actor_grads().to_vec();
    let (mut checked, mut kinks) = (0, 0);
    for (i, &g) in grads.iter().enumerate() {
        let p = sac.actor().net.params[i];
        let mut at = |v: f32| {
            sac.actor_mut().net.params[i] = v;
            sac.actor_loss(&obs, &weight, &eps) as f64
        };
        let (up, down) = (at(p + H), at(p - H));
        sac.actor_mut().net.params[i] = p;
        // A ReLU kink or a min(Q1, Q2) switch within ±H makes the one-sided slopes disagree.
        if ((up - base) - (base - down)).abs() > 1e-2 * H as f64 + 1e-6 {
            kinks += 1;
            continue;
        }
        let (a, num) = (g as f64, (up - down) / (2.0 * H as f64));
        assert!((a - num).abs() <= 2e-3 + 2e-2 * a.abs().max(num.abs()), "param {i}: analytic {a} vs numeric {num}");
        checked += 1;
    }
    assert!(kinks * 10 <= grads.len(), "{kinks} of {} coordinates sit on kinks", grads.len());
    assert!(grads.iter().any(|g| g.abs() > 1e-3), "the gradient is not trivially zero");
    assert!(checked > 0);
}

#[test]
fn update_is_finite_and_checkpoints_round_trip() {
    let space = BoxSpace::new(vec![-1.0], vec![1.0]);
    let cfg = SacConfig { hidden: vec![16, 16], ..SacConfig::default() };
    let mut sac = Sac::new(cfg.clone(), 2, &space, &mut rng_stream(1, 0));
    let mut rng = rng_stream(1, 3);
    let n = 32;
    let batch = Batch {
        size: n,
        obs: (0..2 * n).map(|_| rng.random_range(-1.0..1.0)).collect(),
        act: (0..n).map(|_| rng.random_range(-1.0..1.0)).collect(),
        rew: (0..n).map(|_| rng.random_range(-1.0..0.0)).collect(),
        next_obs: (0..2 * n).map(|_| rng.random_range(-1.0..1.0)).collect(),
        done: (0..n).map(|i| (i % 7 == 0) as u8 as f32).collect(),
        weight: vec![1.0; n],
        index: (0..n).collect(),
    };
    let alpha0 = sac.alpha();
    for _ in 0..5 {
        let s = sac.update(&batch, &mut rng);
        assert!(s.is_finite() && s.actor_loss.is_some(), "{s:?}");
    }
    assert_ne!(sac.alpha(), alpha0, "α is learned");
    let mut map = TensorMap::new();
    sac.export(&mut map);
    let mut other = Sac::new(cfg, 2, &space, &mut rng_stream(2, 0));
    other.import(&map).unwrap();
    let (mut a, mut b) = (vec![0.0f32; 4], vec![0.0f32; 4]);
    let probe = [0.1, 0.2, -0.3, 0.4, 0.5, -0.6, 0.7, 0.8];
    sac.act(&probe, 4, &mut a);
    other.act(&probe, 4, &mut b);
    assert_eq!(a, b);
    assert_eq!(sac.alpha(), other.alpha());
    assert!(a.iter().all(|v| v.abs() <= 1.0));
    map.remove("log_alpha");
    assert!(other.import(&map).is_err(), "a checkpoint without log α is refused");
}

#[derive(Default)]
struct Quiet {
    episodes: Vec<EpisodeRecord>,
}

impl Hooks for Quiet {
    fn on_episode(&mut self, ep: &EpisodeRecord) -> Result<(), crest_algo::bookkeeping::HookError> {
        self.episodes.push(ep.clone());
        Ok(())
    }
}

#[test]
fn sac_learns_pendulum_in_8000_steps() {
    let space = crest_env::make("Pendulum-v1").unwrap().action_space().clone();
    let cfg = SacConfig { gamma: 0.98, hidden: vec![64, 64], actor_lr: 1e-3, critic_lr: 1e-3, alpha_lr: 1e-3, ..SacConfig::default() };
    let mut agent = Sac::new(cfg, 3, &space, &mut rng_stream(0, 0));
    let mut envs = VecEnv::new(vec![crest_env::make("Pendulum-v1").unwrap()], false);
    let mut hooks = Quiet::default();
    let mut sampler = Uniform::default();
    let parts = LoopParts { envs: &mut envs, eval_env: None, sampler: &mut sampler, hooks: &mut hooks };
    let lc = LoopConfig { learning_starts: 1000, batch_size: 128, buffer_size: 200_000, ..LoopConfig::default() };
    let s = off_policy::train(&mut agent, parts, &lc, 8000, 0).unwrap();
    assert_eq!(hooks.episodes.len(), 40);
    let first10: f64 = hooks.episodes[..10].iter().map(|e| e.ret).sum::<f64>() / 10.0;
    assert!(first10 < -700.0, "the warm-up episodes are random: {first10}");
    assert!(s.last10_reward > -400.0, "SAC last-10 return {}", s.last10_reward);
}

/// Transition `i` of `b` as a batch of one.
fn one(b: &Batch, i: usize, obs: usize, act: usize) -> Batch {
    Batch {
        size: 1,
        obs: b.obs[i * obs..(i + 1) * obs].to_vec(),
        act: b.act[i * act..(i + 1) * act].to_vec(),
        rew: vec![b.rew[i]],
        next_obs: b.next_obs[i * obs..(i + 1) * obs].to_vec(),
        done: vec![b.done[i]],
        weight: vec![1.0],
        index: vec![i],
    }
}

/// `CoresetCritic::embed` for SAC: the critic block is ∂(Q1(s,a) − y)²/∂w_c1 with the soft target at zero
/// noise held fixed, the policy block ∂(α log π(ã|s) − min Q(s, ã))/∂W_μ at ε = 0; both checked
/// per sample against central differences of those losses (coordinates on a kink skipped).
#[test]
fn embeddings_match_finite_differences_of_the_per_sample_losses() {
    const H: f32 = 1e-3;
    let space = BoxSpace::new(vec![-2.0, 0.0], vec![2.0, 1.0]);
    let (obs, act, n, width_h) = (3, 2, 5, 6);
    let cfg = SacConfig { hidden: vec![8, width_h], alpha: 0.3, ..SacConfig::default() };
    let mut sac = Sac::new(cfg, obs, &space, &mut rng_stream(8, 0));
    let mut rng = rng_stream(8, 9);
    let mut r = |k: usize, lo: f32, hi: f32| (0..k).map(|_| rng.random_range(lo..hi)).collect::<Vec<f32>>();
    let b = Batch {
        size: n,
        obs: r(n * obs, -1.0, 1.0),
        act: r(n * act, 0.0, 1.0),
        rew: r(n, -1.0, 0.0),
        next_obs: r(n * obs, -1.0, 1.0),
        done: (0..n).map(|i| (i == 3) as u8 as f32).collect(),
        weight: vec![1.0; n],
        index: (0..n).collect(),
    };
    let mut out = Vec::new();
    let width = sac.embed(&b, false, &mut out);
    assert_eq!(width, width_h + act * width_h);
    let mut y = Vec::new();
    sac.td_targets(&b, &mut y);

    // Central difference of `loss` in parameter `p` of `params`; None on a kink.
    fn slope(sac: &mut Sac, actor: bool, p: usize, loss: &mut dyn FnMut(&mut Sac) -> f64) -> Option<f64> {
        fn param(sac: &mut Sac, actor: bool, p: usize) -> &mut f32 {
            if actor { &mut sac.actor_mut().net.params[p] } else { &mut sac.critic_params()[p] }
        }
        let orig = *param(sac, actor, p);
        let base = loss(sac);
        *param(sac, actor, p) = orig + H;
        let up = loss(sac);
        *param(sac, actor, p) = orig - H;
        let down = loss(sac);
        *param(sac, actor, p) = orig;
        (((up - base) - (base - down)).abs() <= 1e-2 * H as f64 + 1e-6).then_some((up - down) / (2.0 * H as f64))
    }
    let critic_w = sac.critic_params().len() - (width_h + 1);
    let actor_last = *sac.actor().net.layers().last().unwrap();
    // Embedding coordinate k of a block is PyTorch's [out × hidden] entry (k / h, k % h); `params`
    // holds each weight [hidden × out]. The critic's head has one output, where both agree.
    let param_of = |actor: bool, k: usize| if actor { actor_last.w + (k % width_h) * actor_last.out + k / width_h } else { critic_w + k };
    let (mut checked, mut kinks) = (0, 0);
    for i in 0..n {
        let bi = one(&b, i, obs, act);
        let yi = [y[i]];
        let mut critic_loss = |s: &mut Sac| s.critic_loss(&bi, &yi, None).unwrap() as f64;
        let mut actor_loss = |s: &mut Sac| s.actor_loss(&bi.obs, &[1.0], &[0.0; 2]) as f64;
        let blocks = [(false, 0, width_h), (true, width_h, act * width_h)];
        for (actor, col, len) in blocks {
            for k in 0..len {
                let loss: &mut dyn FnMut(&mut Sac) -> f64 = if actor { &mut actor_loss } else { &mut critic_loss };
                let Some(fd) = slope(&mut sac, actor, param_of(actor, k), loss) else {
                    kinks += 1;
                    continue;
                };
                let got = out[i * width + col + k] as f64;
                assert!((got - fd).abs() < 2e-3 + 2e-2 * fd.abs(), "sample {i}, actor {actor}, weight {k}: {got} vs {fd}");
                checked += 1;
            }
        }
    }
    assert!(kinks * 10 <= checked, "{kinks} kinks, {checked} checked");
    assert!(out.iter().any(|v| v.abs() > 1e-3));

    // The paper's variant changes the critic block only (and only where Q1 ≤ Q2 at (s, ã)).
    let mut paper = Vec::new();
    sac.embed(&b, true, &mut paper);
    for i in 0..n {
        assert_eq!(paper[i * width + width_h..(i + 1) * width], out[i * width + width_h..(i + 1) * width]);
    }
}

/// `--algo sac --sampler crest`: SAC on CREST coresets (the paper's recipe, refreshed every 1,000
/// updates, as DDPG-S in learning.rs) learns Pendulum in 12,000 steps.
#[test]
fn sac_on_crest_coresets_learns_pendulum_in_12000_steps() {
    let space = crest_env::make("Pendulum-v1").unwrap().action_space().clone();
    let cfg = SacConfig { gamma: 0.98, hidden: vec![64, 64], actor_lr: 1e-3, critic_lr: 1e-3, alpha_lr: 1e-3, ..SacConfig::default() };
    let mut agent = Sac::new(cfg, 3, &space, &mut rng_stream(0, 0));
    let mut envs = VecEnv::new(vec![crest_env::make("Pendulum-v1").unwrap()], false);
    let mut hooks = Quiet::default();
    let mut sampler = CrestSampler::new(SamplerConfig { kind: SamplerKind::Crest, refresh_every: 1000, ..SamplerConfig::default() });
    let parts = LoopParts { envs: &mut envs, eval_env: None, sampler: &mut sampler, hooks: &mut hooks };
    let lc = LoopConfig { learning_starts: 1000, batch_size: 128, buffer_size: 200_000, ..LoopConfig::default() };
    let s = off_policy::train(&mut agent, parts, &lc, 12_000, 0).unwrap();
    let st = sampler.stats().unwrap();
    assert_eq!(st.refreshes, 12, "train calls 1, 1001, …, 11001 of 11,001");
    assert!(s.last10_reward > -400.0, "SAC on coresets: last-10 return {}", s.last10_reward);
}
