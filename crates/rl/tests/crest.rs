//! The CREST sampler and the gradient embeddings it selects on (crest.md §1.3–1.5).

// Finite differences perturb parameters by index; index loops read best here.
#![allow(clippy::needless_range_loop)]

use crest_algo::algo::{Ddpg, DdpgConfig};
use crest_algo::buffer::{Batch, ReplayBuffer};
use crest_algo::crest::{ChoiceKind, CrestSampler, SamplerConfig, SelectorKind};
use crest_algo::nets::{Actor, Critic, EmbedScratch, last_layer_embedding};
use crest_algo::sampler::{BatchSampler, SamplerKind};
use crest_algo::{Agent, rng_stream};
use crest_env::BoxSpace;
use rand::Rng;

const EPS: f32 = 1e-3;

fn random_batch(n: usize, obs: usize, act: usize, seed: u64) -> Batch {
    let mut rng = rng_stream(seed, 9);
    let mut r = |k: usize| (0..k).map(|_| rng.random_range(-1.0f32..1.0)).collect::<Vec<_>>();
    Batch {
        size: n,
        obs: r(n * obs),
        act: r(n * act),
        rew: r(n),
        next_obs: r(n * obs),
        done: vec![0.0; n],
        weight: vec![1.0; n],
        index: (0..n).collect(),
    }
}

/// crest.md §1.3: the critic block is ∂(Q(s,a) − y)²/∂w_c with y held fixed, the actor block is
/// ∂(−Q(s, π(s)))/∂W_a; both checked per sample against central differences of those losses.
#[test]
fn embeddings_match_finite_differences_of_the_per_sample_losses() {
    let (obs, act, n, gamma) = (3, 2, 4, 0.9);
    let space = BoxSpace::new(vec![-2.0, -1.0], vec![2.0, 1.0]);
    let mut rng = rng_stream(1, 0);
    let mut actor = Actor::new(obs, &[8, 6], &space, &mut rng);
    let mut actor_t = Actor::new(obs, &[8, 6], &space, &mut rng);
    let mut critic = Critic::new(obs, act, &[8, 6], &mut rng);
    let mut critic_t = Critic::new(obs, act, &[8, 6], &mut rng);
    let b = random_batch(n, obs, act, 2);
    let mut out = Vec::new();
    let width = last_layer_embedding(
        &mut actor,
        &mut actor_t,
        &mut critic,
        &mut critic_t,
        &b,
        gamma,
        false,
        &mut EmbedScratch::default(),
        &mut out,
    );
    assert_eq!(width, 6 + act * 6);

    // The TD targets, computed once and then held fixed, as in the per-sample critic loss.
    let next = actor_t.forward(&b.next_obs, n).to_vec();
    let qn = critic_t.forward(&b.next_obs, &next, n).to_vec();
    let y: Vec<f32> = (0..n).map(|i| b.rew[i] + gamma * qn[i]).collect();
    let critic_last = *critic.net.layers().last().unwrap();
    let actor_last = *actor.net.layers().last().unwrap();
    for i in 0..n {
        let (s, a) = (&b.obs[i * obs..(i + 1) * obs], &b.act[i * act..(i + 1) * act]);
        let critic_loss = |c: &mut Critic| {
            let q = c.forward(s, a, 1)[0];
            (q - y[i]) * (q - y[i])
        };
        for k in 0..6 {
            let p = critic_last.w + k;
            let orig = critic.net.params[p];
            critic.net.params[p] = orig + EPS;
            let up = critic_loss(&mut critic);
            critic.net.params[p] = orig - EPS;
            let down = critic_loss(&mut critic);
            critic.net.params[p] = orig;
            let fd = (up - down) / (2.0 * EPS);
            let got = out[i * width + k];
            assert!((got - fd).abs() < 2e-3 + 2e-2 * fd.abs(), "sample {i} critic {k}: {got} vs {fd}");
        }
        let actor_loss = |ac: &mut Actor, c: &mut Critic| {
            let pi = ac.forward(s, 1).to_vec();
            -c.forward(s, &pi, 1)[0]
        };
        for k in 0..act * 6 {
            let p = actor_last.w + k;
            let orig = actor.net.params[p];
            actor.net.params[p] = orig + EPS;
            let up = actor_loss(&mut actor, &mut critic);
            actor.net.params[p] = orig - EPS;
            let down = actor_loss(&mut actor, &mut critic);
            actor.net.params[p] = orig;
            let fd = (up - down) / (2.0 * EPS);
            let got = out[i * width + 6 + k];
            assert!((got - fd).abs() < 2e-3 + 2e-2 * fd.abs(), "sample {i} actor {k}: {got} vs {fd}");
        }
    }

    // The paper's variant subtracts h_c(s, π(s)) from the critic block, and nothing else changes.
    let mut paper = Vec::new();
    last_layer_embedding(&mut actor, &mut actor_t, &mut critic, &mut critic_t, &b, gamma, true, &mut EmbedScratch::default(), &mut paper);
    let pi = actor.forward(&b.obs, n).to_vec();
    critic.forward(&b.obs, &pi, n);
    let h = critic.last_hidden().to_vec();
    for i in 0..n {
        for k in 0..6 {
            assert!((paper[i * width + k] - (out[i * width + k] - h[i * 6 + k])).abs() < 1e-5);
        }
        assert_eq!(paper[i * width + 6..(i + 1) * width], out[i * width + 6..(i + 1) * width]);
    }
}

fn filled_buffer(n: usize) -> ReplayBuffer {
    let mut buf = ReplayBuffer::new(n + 100, 3, 1);
    push_random(&mut buf, n, 4);
    buf
}

fn push_random(buf: &mut ReplayBuffer, n: usize, seed: u64) {
    let mut rng = rng_stream(seed, 9);
    for _ in 0..n {
        let o: Vec<f32> = (0..3).map(|_| rng.random_range(-1.0..1.0)).collect();
        let o2: Vec<f32> = (0..3).map(|_| rng.random_range(-1.0..1.0)).collect();
        buf.push(&o, &[rng.random_range(-2.0..2.0)], rng.random_range(-5.0..0.0), &o2, false);
    }
}

fn small_agent() -> Ddpg {
    let space = BoxSpace::uniform(1, -2.0, 2.0);
    Ddpg::new(DdpgConfig { hidden: vec![16, 16], ..DdpgConfig::default() }, 3, &space, &mut rng_stream(0, 0))
}

/// crest.md §1.4–1.5: refresh on train calls 1, 1 + R, …; coresets of `coreset_size` with raw
/// cluster-count weights summing to at most the set size; one coreset per update.
#[test]
fn the_sampler_refreshes_on_schedule_and_trains_on_weighted_coresets() {
    let buf = filled_buffer(3000);
    let mut agent = small_agent();
    let cfg = SamplerConfig {
        kind: SamplerKind::Crest,
        refresh_every: 10,
        num_sets: 3,
        set_size: 400,
        coreset_size: 16,
        ..SamplerConfig::default()
    };
    let mut s = CrestSampler::new(cfg);
    let mut rng = rng_stream(5, 2);
    let mut batch = Batch::default();
    let mut coresets = std::collections::BTreeSet::new();
    for u in 0..25 {
        s.prepare(&buf, &mut agent, &mut rng).unwrap();
        s.sample(&buf, 256, &mut rng, &mut batch);
        assert_eq!(batch.size, 16, "batch_size is ignored; the coreset is the batch");
        let sum: f32 = batch.weight.iter().sum();
        assert!(batch.weight.iter().all(|&w| w >= 1.0) && sum <= 400.0 + 1e-3, "weights {:?}", batch.weight);
        assert!(sum > 16.0, "raw cluster counts, not mean-one");
        let mut idx = batch.index.clone();
        idx.sort();
        if u < 10 {
            coresets.insert(idx);
        }
        assert_eq!(s.stats().unwrap().refreshes, 1 + u / 10);
    }
    assert!(coresets.len() <= 3, "every batch is one of the 3 coresets");
    let st = s.stats().unwrap();
    assert!(st.distinct_since_refresh > 0 && st.distinct_since_refresh <= 48);
    assert!(st.selection_s > 0.0);
}

#[test]
fn the_random_control_and_the_cycle_choice_behave_as_documented() {
    let buf = filled_buffer(1000);
    let mut agent = small_agent();
    let cfg = SamplerConfig {
        kind: SamplerKind::Crest,
        selector: SelectorKind::Random,
        choice: ChoiceKind::Cycle,
        num_sets: 2,
        set_size: 100,
        coreset_size: 10,
        ..SamplerConfig::default()
    };
    let mut s = CrestSampler::new(cfg);
    let mut rng = rng_stream(6, 2);
    let (mut a, mut b, mut c) = (Batch::default(), Batch::default(), Batch::default());
    for batch in [&mut a, &mut b, &mut c] {
        s.prepare(&buf, &mut agent, &mut rng).unwrap();
        s.sample(&buf, 64, &mut rng, batch);
    }
    assert_eq!(a.weight, vec![10.0; 10], "set_size / coreset_size under raw weights");
    assert_ne!(a.index, b.index);
    assert_eq!(a.index, c.index, "cycle returns to the first coreset");
}

#[test]
fn new_transitions_enter_batches_only_when_asked() {
    let mut buf = filled_buffer(500);
    let mut agent = small_agent();
    let cfg = SamplerConfig {
        kind: SamplerKind::Crest,
        num_sets: 2,
        set_size: 100,
        coreset_size: 8,
        new_per_batch: 4,
        ..SamplerConfig::default()
    };
    let mut s = CrestSampler::new(cfg);
    let mut rng = rng_stream(7, 2);
    let mut batch = Batch::default();
    s.prepare(&buf, &mut agent, &mut rng).unwrap();
    s.sample(&buf, 64, &mut rng, &mut batch);
    assert_eq!(batch.size, 8, "nothing new yet");
    push_random(&mut buf, 20, 8);
    s.prepare(&buf, &mut agent, &mut rng).unwrap();
    s.sample(&buf, 64, &mut rng, &mut batch);
    assert_eq!(batch.size, 12);
    assert!(batch.index[8..].iter().all(|&i| i >= 500) && batch.weight[8..] == [1.0; 4]);
}

#[test]
fn agents_expose_embeddings_of_the_documented_width() {
    let mut agent = small_agent();
    let b = random_batch(5, 3, 1, 3);
    let mut out = Vec::new();
    assert_eq!(agent.embed(&b, true, &mut out), Some(16 + 16));
    assert_eq!(out.len(), 5 * 32);
}
