//! The deterministic actor and the Q-critic shared by DDPG and TD3, over `crest-nn` MLPs.

use crest_env::BoxSpace;
use crest_nn::{Activation, Adam, AdamConfig, CheckpointError, Init, Mlp, MlpCache, TensorMap, polyak};
use rand::Rng;

/// A deterministic policy `a = centre + scale · tanh(MLP(s))`, so any box of actions is covered.
#[derive(Debug, Clone)]
pub struct Actor {
    /// The network (ReLU hidden layers, tanh output).
    pub net: Mlp,
    scale: Vec<f32>,
    centre: Vec<f32>,
    cache: MlpCache,
    action: Vec<f32>,
    d_pre: Vec<f32>,
}

impl Actor {
    /// An actor `obs_dim → hidden… → action_space.dim()` with PyTorch's default init.
    pub fn new(obs_dim: usize, hidden: &[usize], action_space: &BoxSpace, rng: &mut impl Rng) -> Self {
        let sizes: Vec<usize> = std::iter::once(obs_dim).chain(hidden.iter().copied()).chain([action_space.dim()]).collect();
        let net = Mlp::new(&sizes, Activation::Relu, Activation::Tanh, Init::PyTorch, rng);
        Self {
            cache: MlpCache::new(&net, 1),
            net,
            scale: action_space.scale(),
            centre: action_space.centre(),
            action: Vec::new(),
            d_pre: Vec::new(),
        }
    }

    /// Actions for `n` observations `[n × act_dim]`, in env units.
    pub fn forward(&mut self, obs: &[f32], n: usize) -> &[f32] {
        let t = self.net.forward(obs, n, &mut self.cache);
        let a = self.scale.len();
        self.action.resize(n * a, 0.0);
        for (row, trow) in self.action.chunks_exact_mut(a).zip(t.chunks_exact(a)) {
            for j in 0..a {
                row[j] = self.centre[j] + self.scale[j] * trow[j];
            }
        }
        &self.action
    }

    /// The last hidden activations `h_a(s)` of the last `forward` `[n × width]`.
    pub fn last_hidden(&self) -> &[f32] {
        self.cache.last_hidden()
    }

    /// The tanh outputs `t = tanh(z)` of the last `forward` `[n × act_dim]` (before scaling).
    pub fn squashed(&self) -> &[f32] {
        self.cache.output()
    }

    /// The recipe of [`Actor::forward`] over the tensors exported under `name`.
    pub fn spec(&self, name: &str) -> crate::actor_spec::ActorSpec {
        crate::actor_spec::ActorSpec::of(name, &self.net, self.scale.len(), "none", self.scale.clone(), self.centre.clone())
    }

    /// Half-range of each action coordinate (`a = centre + scale · t`).
    pub fn scale(&self) -> &[f32] {
        &self.scale
    }

    /// Back-propagates ∂L/∂action of the last `forward` into parameter gradients `grads`.
    pub fn backward(&mut self, d_action: &[f32], grads: &mut [f32]) {
        let a = self.scale.len();
        self.d_pre.resize(d_action.len(), 0.0);
        for (d, g) in self.d_pre.chunks_exact_mut(a).zip(d_action.chunks_exact(a)) {
            for j in 0..a {
                d[j] = g[j] * self.scale[j];
            }
        }
        self.net.backward(&mut self.cache, &self.d_pre, Some(grads), None);
    }
}

/// A Q-network `Q(s, a)` on the concatenation `[s, a]` (ReLU hidden layers, linear output).
#[derive(Debug, Clone)]
pub struct Critic {
    /// The network.
    pub net: Mlp,
    obs_dim: usize,
    act_dim: usize,
    cache: MlpCache,
    x: Vec<f32>,
}

impl Critic {
    /// A critic `obs_dim + act_dim → hidden… → 1` with PyTorch's default init.
    pub fn new(obs_dim: usize, act_dim: usize, hidden: &[usize], rng: &mut impl Rng) -> Self {
        let sizes: Vec<usize> = std::iter::once(obs_dim + act_dim).chain(hidden.iter().copied()).chain([1]).collect();
        let net = Mlp::new(&sizes, Activation::Relu, Activation::Identity, Init::PyTorch, rng);
        Self { cache: MlpCache::new(&net, 1), net, obs_dim, act_dim, x: Vec::new() }
    }

    /// `Q(s_b, a_b)` for `n` pairs `[n]`.
    pub fn forward(&mut self, obs: &[f32], act: &[f32], n: usize) -> &[f32] {
        let (d, a) = (self.obs_dim, self.act_dim);
        self.x.resize(n * (d + a), 0.0);
        for (b, row) in self.x.chunks_exact_mut(d + a).enumerate() {
            row[..d].copy_from_slice(&obs[b * d..(b + 1) * d]);
            row[d..].copy_from_slice(&act[b * a..(b + 1) * a]);
        }
        self.net.forward(&self.x, n, &mut self.cache)
    }

    /// `Q` of the last `forward` `[n]`.
    pub fn output(&self) -> &[f32] {
        self.cache.output()
    }

    /// Back-propagates ∂L/∂Q of the last `forward` into parameter gradients `grads`.
    pub fn backward(&mut self, d_q: &[f32], grads: &mut [f32]) {
        self.net.backward(&mut self.cache, d_q, Some(grads), None);
    }

    /// Back-propagates ∂L/∂Q of the last `forward` to the actions: writes ∂L/∂a `[n × act_dim]`.
    pub fn backward_to_action(&mut self, d_q: &[f32], d_act: &mut [f32]) {
        self.net.backward_from(&mut self.cache, d_q, None, Some(d_act), self.obs_dim);
    }

    /// The last hidden activations of the last `forward` `[n × width]` (CREST embeddings use them).
    pub fn last_hidden(&self) -> &[f32] {
        self.cache.last_hidden()
    }
}

/// A network with its optimiser, gradient buffer and Polyak-averaged target copy.
#[derive(Debug, Clone)]
pub struct OnlineAndTarget<N> {
    /// The online network.
    pub online: N,
    /// The target network.
    pub target: N,
    /// Adam state of the online network.
    pub opt: Adam,
    /// Gradient buffer, same layout as the parameters.
    pub grads: Vec<f32>,
}

/// Networks that expose their MLP.
pub trait HasMlp {
    /// The underlying network.
    fn mlp(&self) -> &Mlp;
    /// The underlying network, mutably.
    fn mlp_mut(&mut self) -> &mut Mlp;
}

impl HasMlp for Actor {
    fn mlp(&self) -> &Mlp {
        &self.net
    }
    fn mlp_mut(&mut self) -> &mut Mlp {
        &mut self.net
    }
}

impl HasMlp for Critic {
    fn mlp(&self) -> &Mlp {
        &self.net
    }
    fn mlp_mut(&mut self) -> &mut Mlp {
        &mut self.net
    }
}

impl<N: HasMlp + Clone> OnlineAndTarget<N> {
    /// Wraps `online`; the target starts as an exact copy.
    pub fn new(online: N, lr: f32) -> Self {
        let n = online.mlp().num_params();
        Self { target: online.clone(), opt: Adam::new(AdamConfig::with_lr(lr), n), grads: vec![0.0; n], online }
    }

    /// One Adam step with the gradients in `grads`, after clipping their norm to `max_grad_norm` (if positive).
    pub fn step(&mut self, max_grad_norm: f32) {
        if max_grad_norm > 0.0 {
            crest_nn::clip_grad_norm(&mut self.grads, max_grad_norm);
        }
        self.opt.step(&mut self.online.mlp_mut().params, &self.grads);
    }

    /// `target ← (1 − tau)·target + tau·online`.
    pub fn soft_update(&mut self, tau: f32) {
        polyak(&mut self.target.mlp_mut().params, &self.online.mlp().params, tau);
    }

    /// Adds online, target and optimiser tensors under `name`.
    pub fn export(&self, name: &str, map: &mut TensorMap) {
        self.online.mlp().export(name, map);
        self.target.mlp().export(&format!("{name}_target"), map);
        self.opt.export(self.online.mlp(), &format!("{name}_adam"), map);
    }

    /// Loads what [`OnlineAndTarget::export`] wrote.
    pub fn import(&mut self, name: &str, map: &TensorMap) -> Result<(), CheckpointError> {
        self.online.mlp_mut().import(name, map)?;
        self.target.mlp_mut().import(&format!("{name}_target"), map)?;
        let net = self.online.mlp().clone();
        self.opt.import(&net, &format!("{name}_adam"), map)
    }
}

/// Scratch space of [`last_layer_embedding`] (and of the caller's TD targets, `y`).
#[derive(Debug, Clone, Default)]
pub struct EmbedScratch {
    /// The TD targets of the batch being embedded.
    pub y: Vec<f32>,
    q: Vec<f32>,
    h_sa: Vec<f32>,
    d_q: Vec<f32>,
    d_act: Vec<f32>,
}

/// The per-sample last-layer gradients of the DDPG-style losses, for every transition of `b`
/// (docs/coreset-selection.md#embeddings), written to `out` `[n × (H_c + act_dim·H_a)]`; returns
/// the width.
///
/// - critic block: `∂(Q − y)²/∂w_c = 2 (Q(s,a) − y) h_c(s,a)`, with `y` the TD targets the
///   critic is trained on (the caller's `CoresetCritic::td_targets`); `paper_variant` subtracts
///   `h_c(s, π(s))`, as the paper's code ends up storing;
/// - actor block: `∂(−Q(s, π(s)))/∂W_a = −[∂Q/∂a ⊙ m (1 − tanh² z)] h_a(s)ᵀ`, row-major.
///
/// Biases are left out, as in the paper's code. The networks' caches are overwritten.
pub fn last_layer_embedding(
    actor: &mut Actor,
    critic: &mut Critic,
    b: &crate::buffer::Batch,
    y: &[f32],
    paper_variant: bool,
    scratch: &mut EmbedScratch,
    out: &mut Vec<f32>,
) -> usize {
    let n = b.size;
    let a = critic.act_dim;
    scratch.q.clear();
    scratch.q.extend_from_slice(critic.forward(&b.obs, &b.act, n));
    scratch.h_sa.clear();
    scratch.h_sa.extend_from_slice(critic.last_hidden());
    let hc = scratch.h_sa.len() / n.max(1);

    let pi = actor.forward(&b.obs, n);
    critic.forward(&b.obs, pi, n);
    scratch.d_q.clear();
    scratch.d_q.resize(n, 1.0);
    scratch.d_act.resize(n * a, 0.0);
    let h_spi_width = critic.last_hidden().len() / n.max(1);
    debug_assert_eq!(h_spi_width, hc);
    // ∂Q/∂a at (s, π(s)); the backward pass leaves the cached activations h_c(s, π(s)) intact.
    critic.backward_to_action(&scratch.d_q, &mut scratch.d_act);
    let h_spi = critic.last_hidden();
    let (h_a, t, scale) = (actor.last_hidden(), actor.squashed(), actor.scale());
    let minus_one = |_: usize| -1.0f32;
    let paper = paper_variant.then_some((h_spi, &minus_one as &dyn Fn(usize) -> f32));
    let delta = |i: usize, j: usize| {
        let tj = t[i * a + j];
        -scratch.d_act[i * a + j] * scale[j] * (1.0 - tj * tj)
    };
    write_embedding_rows(EmbeddingRows { q: &scratch.q, y, h_sa: &scratch.h_sa, paper, h_a, act_dim: a }, delta, out)
}

/// The paper variant's extra critic term `c(i) · h_c(s_i, π(s_i))`: the activations
/// `[n × H_c]` and the coefficient per sample.
pub type PaperTerm<'a> = (&'a [f32], &'a dyn Fn(usize) -> f32);

/// What [`write_embedding_rows`] reads, per sample `i` of `n = q.len()`.
pub struct EmbeddingRows<'a> {
    /// The critic's `Q(s_i, a_i)`.
    pub q: &'a [f32],
    /// The TD targets.
    pub y: &'a [f32],
    /// The critic's last hidden layer at `(s_i, a_i)`, `[n × H_c]`.
    pub h_sa: &'a [f32],
    /// The paper variant's extra critic term; `None` without it.
    pub paper: Option<PaperTerm<'a>>,
    /// The actor's last hidden layer, `[n × H_a]`.
    pub h_a: &'a [f32],
    /// Action coordinates.
    pub act_dim: usize,
}

/// Writes the rows `[critic block | actor block]` of a gradient embedding into `out`
/// `[n × (H_c + act_dim·H_a)]` and returns the width: the critic block is
/// `2 (q_i − y_i) h_sa_i` (plus the paper term), the actor block `δ(i, j) h_a_i` per action
/// coordinate `j`, row-major.
pub fn write_embedding_rows(r: EmbeddingRows, delta: impl Fn(usize, usize) -> f32, out: &mut Vec<f32>) -> usize {
    let n = r.q.len();
    let (hc, ha, a) = (r.h_sa.len() / n.max(1), r.h_a.len() / n.max(1), r.act_dim);
    let width = hc + a * ha;
    out.clear();
    out.resize(n * width, 0.0);
    for i in 0..n {
        let row = &mut out[i * width..(i + 1) * width];
        let g = 2.0 * (r.q[i] - r.y[i]);
        let h_sa = &r.h_sa[i * hc..(i + 1) * hc];
        match r.paper {
            Some((h_spi, c)) => {
                let (c, h_spi) = (c(i), &h_spi[i * hc..(i + 1) * hc]);
                row[..hc].iter_mut().zip(h_sa.iter().zip(h_spi)).for_each(|(x, (&h, &p))| *x = g * h + c * p);
            }
            None => row[..hc].iter_mut().zip(h_sa).for_each(|(x, &h)| *x = g * h),
        }
        for j in 0..a {
            let d = delta(i, j);
            let dst = &mut row[hc + j * ha..hc + (j + 1) * ha];
            dst.iter_mut().zip(&r.h_a[i * ha..(i + 1) * ha]).for_each(|(x, &h)| *x = d * h);
        }
    }
    width
}

/// The weighted TD loss `(1/B) Σ_b w_b (Q(s_b, a_b) − y_b)²` of `critic` on `b`, targets `y` held
/// fixed; writes ∂L/∂params into `grad` (resized) when given. `None` if `y` or the weights do not
/// match the batch (or the batch is empty). The critic's cache is overwritten; `d_q` is scratch.
pub fn td_loss(critic: &mut Critic, b: &crate::buffer::Batch, y: &[f32], d_q: &mut Vec<f32>, grad: Option<&mut Vec<f32>>) -> Option<f32> {
    let n = b.size;
    let shapes_ok = b.obs.len() == n * critic.obs_dim && b.act.len() == n * critic.act_dim && b.weight.len() == n;
    if n == 0 || y.len() != n || !shapes_ok {
        return None;
    }
    d_q.resize(n, 0.0);
    let l = crest_nn::loss::weighted_mse(critic.forward(&b.obs, &b.act, n), y, &b.weight, d_q);
    if let Some(g) = grad {
        g.resize(critic.net.num_params(), 0.0);
        critic.backward(d_q, g);
    }
    Some(l)
}

/// One critic's weighted MSE step towards `y` (TD3's and SAC's twin critics); writes the
/// per-sample TD errors `Q(s, a) − y` before the step to `td`. Returns (loss, mean Q).
pub fn critic_step(
    c: &mut OnlineAndTarget<Critic>,
    b: &crate::buffer::Batch,
    y: &[f32],
    d_q: &mut [f32],
    td: &mut Vec<f32>,
    max_grad_norm: f32,
) -> (f32, f32) {
    let q = c.online.forward(&b.obs, &b.act, b.size);
    let mean_q = crate::mean(q);
    td_errors_into(q, y, td);
    let l = crest_nn::loss::weighted_mse(q, y, &b.weight, d_q);
    c.online.backward(d_q, &mut c.grads);
    c.step(max_grad_norm);
    (l, mean_q)
}

/// `td[i] = q[i] − y[i]`, the TD errors prioritized replay and LaBER score transitions by.
pub fn td_errors_into(q: &[f32], y: &[f32], td: &mut Vec<f32>) {
    td.clear();
    td.extend(q.iter().zip(y).map(|(q, y)| q - y));
}
