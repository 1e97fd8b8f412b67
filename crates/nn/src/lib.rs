//! `crest-nn`: the small dense-network engine of crest-rl.
//!
//! The networks in RL for control are small MLPs, whose training step is bound by a handful
//! of small matrix products; framework overhead decides the speed. This crate is the whole
//! engine: [`Mlp`] with a hand-written backward pass, [`Adam`], [`polyak`], [`clip_grad_norm`],
//! losses with per-sample weights, Gaussian and tanh-squashed Gaussian policies
//! ([`distributions`]), per-sample last-layer gradients ([`per_sample`]), and
//! safetensors checkpoints ([`checkpoint`]). It is the only crate that names the
//! matrix-multiply backend (`gemm`, in [`matmul`]).
//!
//! ```
//! use crest_nn::{Activation, Init, Mlp, MlpCache};
//! use rand::SeedableRng;
//! let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
//! let net = Mlp::new(&[3, 16, 1], Activation::Relu, Activation::Identity, Init::PyTorch, &mut rng);
//! let mut cache = MlpCache::new(&net, 2);
//! let y = net.forward(&[0.1, 0.2, 0.3, -0.1, 0.0, 0.5], 2, &mut cache);
//! assert_eq!(y.len(), 2);
//! ```

pub mod checkpoint;
pub mod distributions;
pub mod loss;
pub mod matmul;
pub mod mlp;
pub mod optim;
pub mod per_sample;
mod simd;

pub use checkpoint::{CheckpointError, Tensor, TensorMap};
pub use mlp::{Activation, Init, Mlp, MlpCache};
pub use optim::{Adam, AdamConfig, clip_grad_norm, polyak};
