//! The CREST sampler and the gradient embeddings it selects on (docs/coreset-selection.md,
//! #embeddings and #schedule).

// Finite differences perturb parameters by index; index loops read best here.
#![allow(clippy::needless_range_loop)]

use crest_algo::algo::{Ddpg, DdpgConfig};
use crest_algo::buffer::{Batch, ReplayBuffer};
use crest_algo::nets::{Actor, Critic, EmbedScratch, last_layer_embedding};
use crest_algo::sampler::crest::{ChoiceKind, CrestSampler, SamplerConfig, SelectorKind};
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

/// docs/coreset-selection.md#embeddings: the critic block is ∂(Q(s,a) − y)²/∂w_c with y held
/// fixed, the actor block is ∂(−Q(s, π(s)))/∂W_a; both checked per sample against central
/// differences of those losses.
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
    // The TD targets, computed once and then held fixed, as in the per-sample critic loss.
    let next = actor_t.forward(&b.next_obs, n).to_vec();
    let qn = critic_t.forward(&b.next_obs, &next, n).to_vec();
    let y: Vec<f32> = (0..n).map(|i| b.rew[i] + gamma * qn[i]).collect();
    let mut out = Vec::new();
    let width = last_layer_embedding(&mut actor, &mut critic, &b, &y, false, &mut EmbedScratch::default(), &mut out);
    assert_eq!(width, 6 + act * 6);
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
            // The embedding is PyTorch's [act × hidden] order; `params` holds [hidden × act].
            let p = actor_last.w + (k % 6) * act + k / 6;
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
    last_layer_embedding(&mut actor, &mut critic, &b, &y, true, &mut EmbedScratch::default(), &mut paper);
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

/// docs/coreset-selection.md#schedule: refresh on train calls 1, 1 + R, …; coresets of
/// `coreset_size` with raw cluster-count weights summing to at most the set size; one coreset
/// per update.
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

/// Issue 15's decision: TD3-S embeds the loss its first critic is trained on. TD3's critics
/// regress on the clipped double-Q target `r + γ(1 − d) min(Q1', Q2')(s', μ'(s'))`
/// (docs/coreset-selection.md#embeddings defines the embedding as the gradient of the critic's
/// own TD loss); before, the embedding recomputed DDPG's target from Q1' alone. The smoothing
/// noise is left out, so that the embedding is a function of the transition (as SAC's at ε = 0).
#[test]
fn td3_s_embeds_the_clipped_double_q_target_its_critic_trains_on() {
    use crest_algo::algo::{Td3, Td3Config};
    let space = BoxSpace::uniform(1, -2.0, 2.0);
    let mut agent = Td3::new(Td3Config { hidden: vec![6, 5], gamma: 0.9, ..Td3Config::default() }, 3, &space, &mut rng_stream(4, 0));
    let (n, h) = (12, 5);
    // Fresh critics' heads are near zero, so Q1' ≈ Q2'; lowering Q2's target head bias by 0.5
    // makes the two targets tell apart.
    let mut map = TensorMap::new();
    Agent::export(&agent, &mut map);
    let (_, bias) = map.iter_mut().filter(|(k, t)| k.starts_with("qf2_target") && t.shape == [1]).last().unwrap();
    bias.data = crest_nn::checkpoint::Data::F32(vec![-0.5]);
    agent.import(&map).unwrap();
    let b = random_batch(n, 3, 1, 21);
    let mut out = Vec::new();
    let width = agent.embed(&b, false, &mut out);
    assert_eq!(width, h + h);
    // The targets by hand, from the exported target networks.
    let mut y = Vec::new();
    agent.td_targets(&b, &mut y);
    let mut map = TensorMap::new();
    Agent::export(&agent, &mut map);
    let critic_of = |name: &str| {
        let mut c = Critic::new(3, 1, &[6, 5], &mut rng_stream(0, 0));
        c.net.import(name, &map).unwrap();
        c
    };
    let mut actor_t = Actor::new(3, &[6, 5], &space, &mut rng_stream(0, 0));
    actor_t.net.import("actor_target", &map).unwrap();
    let (mut q1, mut q1t, mut q2t) = (critic_of("qf1"), critic_of("qf1_target"), critic_of("qf2_target"));
    let next = actor_t.forward(&b.next_obs, n).to_vec();
    let a1 = q1t.forward(&b.next_obs, &next, n).to_vec();
    let a2 = q2t.forward(&b.next_obs, &next, n).to_vec();
    let q = q1.forward(&b.obs, &b.act, n).to_vec();
    let hid = q1.last_hidden().to_vec();
    let mut differs = 0;
    for i in 0..n {
        let want = b.rew[i] + 0.9 * (1.0 - b.done[i]) * a1[i].min(a2[i]);
        assert!((y[i] - want).abs() < 1e-5, "target {i}: {} vs {want}", y[i]);
        let ddpg = b.rew[i] + 0.9 * (1.0 - b.done[i]) * a1[i];
        differs += usize::from((want - ddpg).abs() > 1e-4);
        for k in 0..h {
            let g = 2.0 * (q[i] - want) * hid[i * h + k];
            assert!((out[i * width + k] - g).abs() < 1e-4 + 1e-4 * g.abs(), "sample {i} critic {k}: {} vs {g}", out[i * width + k]);
        }
    }
    assert!(differs > 0, "Q2' must undercut Q1' somewhere for the test to tell the targets apart");
}

#[test]
fn agents_expose_embeddings_of_the_documented_width() {
    let mut agent = small_agent();
    let b = random_batch(5, 3, 1, 3);
    let mut out = Vec::new();
    assert_eq!(agent.embed(&b, true, &mut out), 16 + 16);
    assert_eq!(out.len(), 5 * 32);
}

// ---- CREST's adaptive re-selection (docs/coreset-selection.md#adaptive-re-selection) ----

use crest_algo::sampler::crest_model::{QuadraticModel, hutchinson_diagonal};
use crest_algo::{CoresetCritic, Policy, UpdateStats};
use crest_nn::{CheckpointError, TensorMap};

/// On a separable quartic the Hessian is diagonal, so one Rademacher probe gives the diagonal up
/// to the central difference's `O(ε²)` term: `((θ+ε)³ − (θ−ε)³)/2ε = 3θ² + ε²`.
#[test]
fn hutchinson_is_exact_on_a_diagonal_hessian() {
    let p = 20;
    let mut rng = rng_stream(11, 9);
    let a: Vec<f32> = (0..p).map(|_| rng.random_range(0.5..2.0)).collect();
    let b: Vec<f32> = (0..p).map(|_| rng.random_range(-1.0..1.0)).collect();
    let theta: Vec<f32> = (0..p).map(|_| rng.random_range(-1.0..1.0)).collect();
    // L = Σ a θ⁴/4 + b θ²/2, ∇L = a θ³ + b θ, diag ∇²L = 3 a θ² + b.
    let grad = |x: &[f32], g: &mut Vec<f32>| {
        g.clear();
        g.extend((0..p).map(|k| a[k] * x[k].powi(3) + b[k] * x[k]));
        Some(())
    };
    let (step, mut c) = (1e-2f32, Vec::new());
    hutchinson_diagonal(&theta, 1, step, false, &mut rng_stream(12, 9), grad, &mut c).unwrap();
    for k in 0..p {
        let exact = 3.0 * a[k] * theta[k] * theta[k] + b[k];
        assert!((c[k] - exact).abs() < 1e-3 + a[k] * step * step * 2.0, "coordinate {k}: {} vs {exact}", c[k]);
    }
    hutchinson_diagonal(&theta, 0, step, false, &mut rng_stream(12, 9), grad, &mut c).unwrap();
    assert!(c.iter().all(|&v| v == 0.0), "no probes: a first-order model");
}

/// On a small DDPG critic the estimate (many probes) approaches the exact diagonal, taken as
/// central differences of the analytic gradient one coordinate at a time (FD of the gradient);
/// the model's `L₀` and `g` are the critic loss and its gradient (checked against FD of the loss).
#[test]
fn hutchinson_approaches_the_exact_diagonal_of_a_critic_loss() {
    let space = BoxSpace::uniform(1, -2.0, 2.0);
    let mut agent = Ddpg::new(DdpgConfig { hidden: vec![4, 4], ..DdpgConfig::default() }, 3, &space, &mut rng_stream(3, 0));
    let mut b = random_batch(16, 3, 1, 13);
    b.weight = (0..16).map(|i| 0.5 + (i % 3) as f32).collect();
    let mut y = Vec::new();
    agent.td_targets(&b, &mut y);
    // A small step keeps ReLU kinks out of the differences at this point.
    let step = 1e-4f32;
    let model = QuadraticModel::build(&mut agent, &b, &y, 20_000, step, false, &mut rng_stream(14, 9)).unwrap();
    let theta = agent.critic_params().to_vec();
    assert_eq!(theta, model.theta0, "the parameters are restored");
    assert_eq!(model.l0 as f32, agent.critic_loss(&b, &y, None).unwrap());

    let p = theta.len();
    let (mut g_up, mut g_down) = (Vec::new(), Vec::new());
    let mut exact = vec![0.0f32; p];
    for k in 0..p {
        let at = |agent: &mut Ddpg, v: f32, g: &mut Vec<f32>| {
            agent.critic_params()[k] = v;
            agent.critic_loss(&b, &y, Some(g)).unwrap()
        };
        let up = at(&mut agent, theta[k] + step, &mut g_up);
        let down = at(&mut agent, theta[k] - step, &mut g_down);
        agent.critic_params()[k] = theta[k];
        exact[k] = (g_up[k] - g_down[k]) / (2.0 * step);
        let fd = (up - down) / (2.0 * step);
        assert!((model.g[k] - fd).abs() < 1e-3 + 1e-2 * fd.abs(), "gradient {k}: {} vs {fd}", model.g[k]);
    }
    let err: f32 = model.c.iter().zip(&exact).map(|(c, e)| (c - e).powi(2)).sum::<f32>().sqrt();
    let norm: f32 = exact.iter().map(|e| e * e).sum::<f32>().sqrt();
    assert!(norm > 1e-3, "the diagonal is not trivially zero");
    assert!(err < 0.1 * norm, "‖ĉ − diag‖ = {err} vs ‖diag‖ = {norm}");
}

/// A stand-in agent whose critic loss is the same function of its parameters for every sample
/// (so the weighted coreset loss and the unweighted random-set loss agree), and whose update
/// moves every parameter by `drift`.
struct Toy {
    theta: Vec<f32>,
    quartic: bool,
    drift: f32,
}

impl Toy {
    /// `f(θ) = 1 + Σ_k (1 + k)(θ_k − 1)²/2`, or `1 + Σ_k (θ_k − 1)⁴` when quartic; returns (f, ∇f).
    fn f(&self) -> (f32, Vec<f32>) {
        let mut l = 1.0;
        let mut g = Vec::new();
        for (k, &t) in self.theta.iter().enumerate() {
            let d = t - 1.0;
            if self.quartic {
                l += d.powi(4);
                g.push(4.0 * d.powi(3));
            } else {
                l += (1.0 + k as f32) * d * d / 2.0;
                g.push((1.0 + k as f32) * d);
            }
        }
        (l, g)
    }
}

impl Policy for Toy {
    fn act(&mut self, _obs: &[f32], _n: usize, out: &mut [f32]) {
        out.fill(0.0);
    }
}

impl Agent for Toy {
    fn update(&mut self, _batch: &Batch, _rng: &mut rand_chacha::ChaCha8Rng) -> UpdateStats {
        self.theta.iter_mut().for_each(|t| *t += self.drift);
        UpdateStats { critic_loss: 0.0, actor_loss: None, target_q: 0.0, current_q1: 0.0, current_q2: None, reward: 0.0 }
    }
    fn export(&self, _map: &mut TensorMap) {}
    fn import(&mut self, _map: &TensorMap) -> Result<(), CheckpointError> {
        Ok(())
    }
    fn coreset(&mut self) -> Option<&mut dyn CoresetCritic> {
        Some(self)
    }
}

/// The toy loss as CREST's critic; it is only used with the random selector, which embeds nothing.
impl CoresetCritic for Toy {
    fn embed(&mut self, _batch: &Batch, _paper_variant: bool, out: &mut Vec<f32>) -> usize {
        out.clear();
        0
    }
    fn critic_params(&mut self) -> &mut [f32] {
        &mut self.theta
    }
    fn td_targets(&mut self, batch: &Batch, y: &mut Vec<f32>) {
        y.clear();
        y.resize(batch.size, 0.0);
    }
    fn td_errors(&mut self, batch: &Batch, out: &mut Vec<f32>) {
        out.clear();
        out.resize(batch.size, 0.0);
    }
    fn critic_loss(&mut self, batch: &Batch, y: &[f32], grad: Option<&mut Vec<f32>>) -> Option<f32> {
        if y.len() != batch.size {
            return None;
        }
        let mean_w = batch.weight.iter().sum::<f32>() / batch.size as f32;
        let (l, g) = self.f();
        if let Some(out) = grad {
            out.clear();
            out.extend(g.iter().map(|v| v * mean_w));
        }
        Some(l * mean_w)
    }
}

fn run_toy(quartic: bool, adaptive: bool, refresh_every: u64, updates: usize) -> crest_algo::sampler::SamplerStats {
    let buf = filled_buffer(500);
    let mut agent = Toy { theta: vec![0.0; 6], quartic, drift: 0.1 };
    let cfg = SamplerConfig {
        kind: SamplerKind::Crest,
        selector: SelectorKind::Random,
        refresh_every,
        num_sets: 3,
        set_size: 50,
        sparse_k: 50,
        coreset_size: 8,
        adaptive,
        check_every: 5,
        ..SamplerConfig::default()
    };
    cfg.validate().unwrap();
    let mut s = CrestSampler::new(cfg);
    let (mut rng, mut batch) = (rng_stream(15, 2), Batch::default());
    for _ in 0..updates {
        s.prepare(&buf, &mut agent, &mut rng).unwrap();
        s.sample(&buf, 64, &mut rng, &mut batch);
        agent.update(&batch, &mut rng);
    }
    s.stats().unwrap()
}

/// The check re-selects when the quadratic model mispredicts the loss (a quartic far from its
/// minimum) and never when the model is exact (a quadratic), where only the schedule refreshes.
#[test]
fn adaptive_reselection_triggers_only_when_the_loss_model_is_off() {
    let exact = run_toy(false, true, 25, 60);
    assert_eq!((exact.refreshes, exact.adaptive_refreshes), (3, 0), "updates 1, 26, 51: {exact:?}");
    assert!(exact.last_model_error < 1e-4, "{exact:?}");

    let off = run_toy(true, true, 1000, 60);
    assert!(off.adaptive_refreshes >= 3, "{off:?}");
    assert_eq!(off.refreshes, 1 + off.adaptive_refreshes);

    let fixed = run_toy(true, false, 1000, 60);
    assert_eq!((fixed.refreshes, fixed.adaptive_refreshes), (1, 0), "adaptive = false keeps the paper's schedule");
}

/// docs/coreset-selection.md#adaptive-re-selection: κ = ‖c‖₂, T = ⌈κ₀/κ · interval_mul⌉,
/// P = min(T · batch_num_mul, max_num_sets).
/// On the quadratic toy the Hessian diagonal is (1 + k) everywhere, so κ = κ₀ and T = interval_mul;
/// on the quartic c = 12(θ − 1)² shrinks as θ drifts towards 1, so T and P grow.
#[test]
fn adapt_schedule_sets_the_check_interval_and_set_count_from_the_curvature() {
    let run = |quartic: bool, interval_mul: f64, updates: usize| {
        let buf = filled_buffer(500);
        let mut agent = Toy { theta: vec![0.0; 6], quartic, drift: 0.02 };
        let cfg = SamplerConfig {
            kind: SamplerKind::Crest,
            selector: SelectorKind::Random,
            refresh_every: 10,
            num_sets: 3,
            set_size: 50,
            sparse_k: 50,
            coreset_size: 8,
            adaptive: true,
            adaptive_threshold: 1e9,
            check_every: 5,
            adapt_schedule: true,
            interval_mul,
            batch_num_mul: 2,
            max_num_sets: 9,
            ..SamplerConfig::default()
        };
        cfg.validate().unwrap();
        let mut s = CrestSampler::new(cfg);
        let (mut rng, mut batch) = (rng_stream(3, 2), Batch::default());
        let mut trace = Vec::new();
        for _ in 0..updates {
            s.prepare(&buf, &mut agent, &mut rng).unwrap();
            s.sample(&buf, 64, &mut rng, &mut batch);
            agent.update(&batch, &mut rng);
            let st = s.stats().unwrap();
            trace.push((st.refreshes, st.check_interval, st.next_num_sets, st.kappa));
        }
        trace
    };
    // Quadratic: the first selection only records κ₀ (T, P stay check_every, num_sets); after the
    // second, T = ⌈(κ₀/κ ≈ 1) · 2.5⌉ = 3 and P = min(3 · 2, 9) = 6. (κ is estimated by finite
    // differences, so κ₀/κ is 1 only to ~1e-6: an integer interval_mul could round either way.)
    let q = run(false, 2.5, 25);
    assert_eq!((q[0].0, q[0].1, q[0].2), (1, 5, 3), "{:?}", q[0]);
    let last = q.last().unwrap();
    assert_eq!((last.1, last.2), (3, 6), "{last:?}");
    let want_kappa = (1..=6).map(|k| (k * k) as f64).sum::<f64>().sqrt();
    assert!((last.3 - want_kappa).abs() < 1e-2 * want_kappa, "κ = {} vs ‖(1..6)‖ = {want_kappa}", last.3);
    // Quartic: the curvature falls as θ approaches 1, so T grows past interval_mul and P hits its cap.
    let quart = run(true, 1.0, 60);
    let (t_end, p_end) = (quart.last().unwrap().1, quart.last().unwrap().2);
    assert!(t_end >= 2, "T should grow as κ shrinks: {:?}", quart.last());
    assert_eq!(p_end, (t_end * 2).min(9));
    // The knob needs the adaptive rule.
    let bad = SamplerConfig { kind: SamplerKind::Crest, adapt_schedule: true, ..SamplerConfig::default() };
    assert!(bad.validate().unwrap_err().to_string().contains("adaptive"));
    for (interval_mul, batch_num_mul, key) in [(0.0, 5, "interval_mul"), (f64::NAN, 5, "interval_mul"), (1.0, 0, "batch_num_mul")] {
        let bad = SamplerConfig {
            kind: SamplerKind::Crest,
            adaptive: true,
            adapt_schedule: true,
            interval_mul,
            batch_num_mul,
            ..SamplerConfig::default()
        };
        assert!(bad.validate().unwrap_err().to_string().contains(key), "{key}");
    }
}

#[test]
fn the_adaptive_sampler_needs_a_critic_loss_and_valid_knobs() {
    struct NoLoss(Ddpg);
    impl Policy for NoLoss {
        fn act(&mut self, obs: &[f32], n: usize, out: &mut [f32]) {
            self.0.act(obs, n, out)
        }
    }
    impl Agent for NoLoss {
        fn update(&mut self, batch: &Batch, rng: &mut rand_chacha::ChaCha8Rng) -> UpdateStats {
            self.0.update(batch, rng)
        }
        fn export(&self, map: &mut TensorMap) {
            self.0.export(map)
        }
        fn import(&mut self, map: &TensorMap) -> Result<(), CheckpointError> {
            self.0.import(map)
        }
    }
    let buf = filled_buffer(300);
    let cfg = SamplerConfig {
        kind: SamplerKind::Crest,
        selector: SelectorKind::Random,
        num_sets: 2,
        set_size: 50,
        sparse_k: 50,
        coreset_size: 8,
        adaptive: true,
        ..SamplerConfig::default()
    };
    let mut s = CrestSampler::new(cfg.clone());
    let err = s.prepare(&buf, &mut NoLoss(small_agent()), &mut rng_stream(1, 2)).unwrap_err();
    assert_eq!(err, crest_algo::sampler::SamplerError::NoCritic);
    assert!(SamplerConfig { check_every: 0, ..cfg.clone() }.validate().is_err());
    assert!(SamplerConfig { adaptive_threshold: -1.0, ..cfg.clone() }.validate().is_err());
    assert!(SamplerConfig { hessian_step: 0.0, ..cfg }.validate().is_err());
    let mut agent = small_agent();
    assert_eq!(agent.critic_loss(&random_batch(4, 3, 1, 1), &[0.0; 3], None), None, "targets of the wrong length");
}

/// The sampler's checkpoint names each counter (`sampler.state.<name>`); one written by earlier
/// versions, with the counters by position in `sampler.counters` and `sampler.floats`, restores
/// the same state.
#[test]
fn sampler_checkpoints_name_their_counters_and_positional_ones_still_load() {
    let buf = filled_buffer(500);
    let mut agent = Toy { theta: vec![0.0; 6], quartic: true, drift: 0.1 };
    let cfg = SamplerConfig {
        kind: SamplerKind::Crest,
        selector: SelectorKind::Random,
        refresh_every: 7,
        num_sets: 3,
        set_size: 50,
        sparse_k: 50,
        coreset_size: 8,
        adaptive: true,
        check_every: 5,
        ..SamplerConfig::default()
    };
    let mut s = CrestSampler::new(cfg.clone());
    let (mut rng, mut batch) = (rng_stream(15, 2), Batch::default());
    for _ in 0..30 {
        s.prepare(&buf, &mut agent, &mut rng).unwrap();
        s.sample(&buf, 64, &mut rng, &mut batch);
        agent.update(&batch, &mut rng);
    }
    let mut named = TensorMap::new();
    s.export_state(&mut named);
    assert!(named.contains_key("sampler.state.prepared") && named.contains_key("sampler.state.model_l0"));
    assert!(!named.contains_key("sampler.counters"));
    // The earlier layout of the same state.
    let mut positional = named.clone();
    let counters =
        ["coresets", "prepared", "last_refresh", "next", "refresh_len", "refreshes", "adaptive_refreshes", "distinct_since_refresh"];
    let floats = ["selection_s", "mean_weight", "last_model_error", "model_l0"];
    let key = |k: &str| format!("sampler.state.{k}");
    let c: Vec<u64> = counters.iter().map(|k| crest_algo::resume::get_u64s(&named, &key(k), 1).unwrap()[0]).collect();
    let f: Vec<f64> = floats.iter().map(|k| crest_algo::resume::get_f64s(&named, &key(k)).unwrap()[0]).collect();
    for k in counters.iter().chain(&floats) {
        positional.remove(&key(k));
    }
    crest_algo::resume::put_u64s(&mut positional, "sampler.counters", &c);
    crest_algo::resume::put_f64s(&mut positional, "sampler.floats", &f);
    for map in [&named, &positional] {
        let mut restored = CrestSampler::new(cfg.clone());
        restored.import_state(map).unwrap();
        let mut again = TensorMap::new();
        restored.export_state(&mut again);
        // Debug text, since a NaN (no κ₀ yet) is not equal to itself.
        assert!(format!("{again:?}") == format!("{named:?}"), "a restored sampler saves what it was given");
        assert_eq!(restored.stats(), s.stats());
    }
}
