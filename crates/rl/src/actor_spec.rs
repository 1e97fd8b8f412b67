//! What a checkpoint says about its actor, so that code outside crest-rl (numpy, PyTorch) can
//! compute the deterministic action from the tensors alone: stored as JSON under the
//! `crest.actor` key of the safetensors `__metadata__` (see docs/checkpoints.md).

use crest_nn::{Activation, Mlp};
use serde::Serialize;

/// The deterministic action of a trained agent, as a recipe over its tensors:
/// 1. with `obs_norm`, `x = clip((obs − mean) / sqrt(var + epsilon), −clip, clip)`, else `x = obs`;
/// 2. `y` = the MLP `net` on `x` (linear layers `<net>.<2l>.weight` `[out × in]` and
///    `.bias`, `hidden_activation` between them, `output_activation` after the last);
/// 3. `u` = the first `act_dim` entries of `y` (a head may carry log-stds after them);
/// 4. `squash`: `"none"`: `a = action_bias + action_scale · u`; `"tanh"`:
///    `a = action_bias + action_scale · tanh(u)`; `"clip"`: `a = clip(u, action_bias − action_scale,
///    action_bias + action_scale)`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ActorSpec {
    /// Tensor-name prefix of the MLP (PyTorch `nn.Sequential` names).
    pub net: String,
    /// Layer widths, the observation's first.
    pub sizes: Vec<usize>,
    /// `"relu"`, `"tanh"` or `"identity"`.
    pub hidden_activation: &'static str,
    /// `"relu"`, `"tanh"` or `"identity"`.
    pub output_activation: &'static str,
    /// Action size [count].
    pub act_dim: usize,
    /// `"none"`, `"tanh"` or `"clip"` (see the type's docs).
    pub squash: &'static str,
    /// Half-range of each action coordinate, `(high − low) / 2` [env units].
    pub action_scale: Vec<f32>,
    /// Centre of each action coordinate, `(high + low) / 2` [env units].
    pub action_bias: Vec<f32>,
    /// Observation normalisation, for agents that learn it (PPO with `normalize_obs`).
    pub obs_norm: Option<ObsNorm>,
}

/// Running observation statistics applied before the MLP.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObsNorm {
    /// Tensor-name prefix: `<tensors>.mean` and `<tensors>.var`, `[obs_dim]`.
    pub tensors: String,
    /// Added to the variance under the square root.
    pub epsilon: f64,
    /// Bound of the normalised values.
    pub clip: f32,
}

/// An activation's name in [`ActorSpec`].
pub fn activation_name(a: Activation) -> &'static str {
    match a {
        Activation::Identity => "identity",
        Activation::Relu => "relu",
        Activation::Tanh => "tanh",
    }
}

impl ActorSpec {
    /// The spec of `mlp` under `net`, with the given head and squashing.
    pub fn of(net: &str, mlp: &Mlp, act_dim: usize, squash: &'static str, scale: Vec<f32>, bias: Vec<f32>) -> Self {
        let (hidden, out) = mlp.activations();
        Self {
            net: net.to_string(),
            sizes: mlp.sizes(),
            hidden_activation: activation_name(hidden),
            output_activation: activation_name(out),
            act_dim,
            squash,
            action_scale: scale,
            action_bias: bias,
            obs_norm: None,
        }
    }
}
