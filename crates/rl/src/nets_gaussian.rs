//! The tanh-squashed Gaussian policy of SAC, over a `crest-nn` MLP.
//!
//! One MLP `obs → hidden… → 2·A` whose output row is `[mean (A), raw log-std (A)]`: the same
//! function as CleanRL's shared trunk with `fc_mean` and `fc_logstd` heads (two linear heads on
//! one input are one linear layer with their rows stacked). The raw log-std is bounded as
//! CleanRL does, `log σ = lo + ½(hi − lo)(tanh(raw) + 1)`, and the sample
//! `a = centre + scale·tanh(μ + σε)` covers the env's action box. Log-probabilities are those
//! of the squashed action in `[−1, 1]` (SB3's convention: the box rescale adds no term).

use crest_env::BoxSpace;
use crest_nn::distributions as dist;
use crest_nn::{Activation, Init, Mlp, MlpCache};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// A squashed Gaussian policy with state-dependent mean and log-std; buffers are reused across calls.
#[derive(Debug, Clone)]
pub struct SquashedGaussianActor {
    /// The network (ReLU hidden layers, linear output `[mean, raw log-std]`).
    pub net: Mlp,
    act_dim: usize,
    scale: Vec<f32>,
    centre: Vec<f32>,
    log_std_min: f32,
    log_std_max: f32,
    cache: MlpCache,
    mean: Vec<f32>,
    log_std: Vec<f32>,
    eps: Vec<f32>,
    squashed: Vec<f32>,
    action: Vec<f32>,
    logp: Vec<f32>,
    d_squashed: Vec<f32>,
    d_mean: Vec<f32>,
    d_log_std: Vec<f32>,
    d_out: Vec<f32>,
}

impl SquashedGaussianActor {
    /// A policy `obs_dim → hidden… → 2·action_space.dim()` with PyTorch's default init and
    /// log-std bounded to `[log_std_min, log_std_max]`.
    pub fn new(obs_dim: usize, hidden: &[usize], action_space: &BoxSpace, log_std_min: f32, log_std_max: f32, rng: &mut impl Rng) -> Self {
        let a = action_space.dim();
        let sizes: Vec<usize> = std::iter::once(obs_dim).chain(hidden.iter().copied()).chain([2 * a]).collect();
        let net = Mlp::new(&sizes, Activation::Relu, Activation::Identity, Init::PyTorch, rng);
        Self {
            cache: MlpCache::new(&net, 1),
            net,
            act_dim: a,
            scale: action_space.scale(),
            centre: action_space.centre(),
            log_std_min,
            log_std_max,
            mean: Vec::new(),
            log_std: Vec::new(),
            eps: Vec::new(),
            squashed: Vec::new(),
            action: Vec::new(),
            logp: Vec::new(),
            d_squashed: Vec::new(),
            d_mean: Vec::new(),
            d_log_std: Vec::new(),
            d_out: Vec::new(),
        }
    }

    /// Action length.
    /// The recipe of [`SquashedGaussianActor::deterministic`] over the tensors exported under `name`.
    pub fn spec(&self, name: &str) -> crate::actor_spec::ActorSpec {
        crate::actor_spec::ActorSpec::of(name, &self.net, self.act_dim, "tanh", self.scale.clone(), self.centre.clone())
    }

    /// Action size [count].
    pub fn act_dim(&self) -> usize {
        self.act_dim
    }

    /// Runs the network and splits its output into `mean` and the bounded `log_std`.
    fn heads(&mut self, obs: &[f32], n: usize) {
        let a = self.act_dim;
        let out = self.net.forward(obs, n, &mut self.cache);
        self.mean.resize(n * a, 0.0);
        self.log_std.resize(n * a, 0.0);
        for (b, row) in out.chunks_exact(2 * a).enumerate() {
            self.mean[b * a..(b + 1) * a].copy_from_slice(&row[..a]);
            dist::bounded_log_std(&row[a..], self.log_std_min, self.log_std_max, &mut self.log_std[b * a..(b + 1) * a]);
        }
    }

    /// Writes `centre + scale·squashed` into `self.action`.
    fn fill_env_action(&mut self) {
        self.action.resize(self.squashed.len(), 0.0);
        for (k, (o, &t)) in self.action.iter_mut().zip(&self.squashed).enumerate() {
            let j = k % self.act_dim;
            *o = self.centre[j] + self.scale[j] * t;
        }
    }

    /// The deterministic action `centre + scale·tanh(μ(s))` for `n` observations `[n × act_dim]`.
    pub fn deterministic(&mut self, obs: &[f32], n: usize) -> &[f32] {
        self.heads(obs, n);
        self.squashed.clear();
        self.squashed.extend(self.mean.iter().map(|m| m.tanh()));
        self.fill_env_action();
        &self.action
    }

    /// A reparameterised sample for `n` observations with standard-normal noise from `rng`:
    /// (actions in env units `[n × act_dim]`, log-probabilities `[n]`). Keeps what [`Self::backward`] needs.
    pub fn sample(&mut self, obs: &[f32], n: usize, rng: &mut impl Rng) -> (&[f32], &[f32]) {
        self.eps.clear();
        self.eps.extend((0..n * self.act_dim).map(|_| Distribution::<f32>::sample(&StandardNormal, rng)));
        self.sample_current_noise(obs, n)
    }

    /// As [`Self::sample`] with the given noise `eps` `[n × act_dim]` (for tests and replays).
    pub fn sample_with_noise(&mut self, obs: &[f32], n: usize, eps: &[f32]) -> (&[f32], &[f32]) {
        self.eps.clear();
        self.eps.extend_from_slice(eps);
        self.sample_current_noise(obs, n)
    }

    fn sample_current_noise(&mut self, obs: &[f32], n: usize) -> (&[f32], &[f32]) {
        self.heads(obs, n);
        self.squashed.resize(n * self.act_dim, 0.0);
        self.logp.resize(n, 0.0);
        dist::squashed_sample(&self.mean, &self.log_std, &self.eps, &mut self.squashed, &mut self.logp);
        self.fill_env_action();
        (&self.action, &self.logp)
    }

    /// Back-propagates `∂L/∂action` (env units, `[n × act_dim]`) and `∂L/∂logp` `[n]` of the last
    /// sample, noise held fixed, into parameter gradients `grads` (overwritten).
    pub fn backward(&mut self, d_action: &[f32], d_logp: &[f32], grads: &mut [f32]) {
        self.output_grad(d_action, d_logp);
        self.net.backward(&mut self.cache, &self.d_out, Some(grads), None);
    }

    /// As [`Self::backward`], but stops at the network's output: `∂L/∂output` `[n × 2·act_dim]`,
    /// rows `[∂L/∂mean, ∂L/∂raw log-std]` (the output layer is linear, so these are also the
    /// per-sample deltas of its weights).
    pub fn output_grad(&mut self, d_action: &[f32], d_logp: &[f32]) -> &[f32] {
        let a = self.act_dim;
        let len = self.squashed.len();
        self.d_squashed.resize(len, 0.0);
        for (k, (d, &g)) in self.d_squashed.iter_mut().zip(d_action).enumerate() {
            *d = g * self.scale[k % a];
        }
        self.d_mean.resize(len, 0.0);
        self.d_log_std.resize(len, 0.0);
        dist::squashed_backward(&self.log_std, &self.eps, &self.squashed, &self.d_squashed, d_logp, &mut self.d_mean, &mut self.d_log_std);
        dist::bounded_log_std_backward(&self.log_std, self.log_std_min, self.log_std_max, &mut self.d_log_std);
        self.d_out.resize(2 * len, 0.0);
        for (b, row) in self.d_out.chunks_exact_mut(2 * a).enumerate() {
            row[..a].copy_from_slice(&self.d_mean[b * a..(b + 1) * a]);
            row[a..].copy_from_slice(&self.d_log_std[b * a..(b + 1) * a]);
        }
        &self.d_out
    }

    /// The last hidden activations `h_a(s)` of the last forward pass `[n × width]`.
    pub fn last_hidden(&self) -> &[f32] {
        self.cache.last_hidden()
    }
}

impl crate::nets::HasMlp for SquashedGaussianActor {
    fn mlp(&self) -> &Mlp {
        &self.net
    }
    fn mlp_mut(&mut self) -> &mut Mlp {
        &mut self.net
    }
}
