//! Multi-layer perceptrons: a stack of `Linear` layers with an activation between them.
//!
//! All parameters of one network live in one flat `Vec<f32>`, layer after layer,
//! each layer as its weight `[in × out]` followed by its bias `[out]`. The weight is the
//! transpose of PyTorch's `[out × in]`: the forward pass then reads it in place, where
//! PyTorch's layout made the matrix backend repack it at every call (docs/nn-engine.md).
//! Checkpoints and [`Mlp::weight`] give PyTorch's layout. Gradients use the same layout as
//! `params`, so Adam, Polyak averaging and gradient clipping are single loops over flat slices.
//!
//! # Shapes
//! - input: `[batch × in_dim]`, row-major;
//! - output: `[batch × out_dim]`, row-major.

use crate::{matmul, simd};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// Element-wise activation of a layer's output.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Activation {
    /// `y = x`.
    Identity,
    /// `y = max(x, 0)`.
    Relu,
    /// `y = tanh(x)`.
    Tanh,
}

impl Activation {
    /// Adds the bias `b` to every row of `y` and applies the activation, in place.
    fn bias_apply(self, y: &mut [f32], b: &[f32]) {
        match self {
            Activation::Identity => simd::bias_add(y, b),
            Activation::Relu => simd::bias_relu(y, b),
            Activation::Tanh => {
                simd::bias_add(y, b);
                y.iter_mut().for_each(|v| *v = v.tanh());
            }
        }
    }

    /// Multiplies `d` in place by the activation's derivative, written in terms of its output `y`.
    fn backprop(self, y: &[f32], d: &mut [f32]) {
        match self {
            Activation::Identity => {}
            Activation::Relu => simd::relu_backward(y, d),
            Activation::Tanh => simd::tanh_backward(y, d),
        }
    }
}

/// How a network's weights and biases are initialised.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Init {
    /// PyTorch's `nn.Linear` default: weights and biases uniform in ±1/√fan_in.
    PyTorch,
    /// Orthogonal weights (rows orthonormal, scaled by `gain`), zero bias;
    /// `last_gain` is used for the output layer (SB3/CleanRL PPO use √2 and 0.01 or 1).
    Orthogonal {
        /// Gain of the hidden layers.
        gain: f32,
        /// Gain of the output layer.
        last_gain: f32,
    },
    /// OpenAI "normc": Gaussian weights with each output unit's weight row scaled to norm `std`,
    /// zero bias; `last_std` for the output layer (the course's PPO: 1.0 and 0.01).
    Normc {
        /// Row norm of the hidden layers.
        std: f32,
        /// Row norm of the output layer.
        last_std: f32,
    },
}

/// Shape and place of one linear layer inside the flat parameter vector.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LayerShape {
    /// Input width.
    pub inp: usize,
    /// Output width.
    pub out: usize,
    /// Offset of the weight `[inp × out]` in the flat parameters (see the module docs).
    pub w: usize,
    /// Offset of the bias `[out]` in the flat parameters.
    pub b: usize,
}

/// A multi-layer perceptron: `Linear → act → … → Linear → out_act`.
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    /// All weights and biases, layer by layer (see the module docs).
    pub params: Vec<f32>,
    layers: Vec<LayerShape>,
    hidden_act: Activation,
    out_act: Activation,
}

impl Mlp {
    /// Builds a network with the given layer widths (`sizes[0]` = input, last = output).
    pub fn new(sizes: &[usize], hidden_act: Activation, out_act: Activation, init: Init, rng: &mut impl Rng) -> Self {
        assert!(sizes.len() >= 2, "an MLP needs at least an input and an output width");
        let mut layers = Vec::with_capacity(sizes.len() - 1);
        let mut off = 0;
        for pair in sizes.windows(2) {
            let (inp, out) = (pair[0], pair[1]);
            layers.push(LayerShape { inp, out, w: off, b: off + inp * out });
            off += inp * out + out;
        }
        let mut mlp = Mlp { params: vec![0.0; off], layers, hidden_act, out_act };
        mlp.init(init, rng);
        mlp
    }

    /// Layer widths, the input's first.
    pub fn sizes(&self) -> Vec<usize> {
        std::iter::once(self.layers[0].inp).chain(self.layers.iter().map(|l| l.out)).collect()
    }

    /// Re-initialises every parameter. The draws are made in PyTorch's `[out × in]` order, so
    /// a seed gives the same network whatever the storage layout.
    pub fn init(&mut self, init: Init, rng: &mut impl Rng) {
        let last = self.layers.len() - 1;
        for (l, s) in self.layers.clone().into_iter().enumerate() {
            let mut w = vec![0.0; s.inp * s.out];
            let mut b = vec![0.0; s.out];
            match init {
                Init::PyTorch => {
                    let bound = 1.0 / (s.inp as f32).sqrt();
                    w.iter_mut().for_each(|v| *v = rng.random_range(-bound..bound));
                    b.iter_mut().for_each(|v| *v = rng.random_range(-bound..bound));
                }
                Init::Orthogonal { gain, last_gain } => {
                    orthogonal(&mut w, s.out, s.inp, if l == last { last_gain } else { gain }, rng);
                }
                Init::Normc { std, last_std } => {
                    let std = if l == last { last_std } else { std };
                    for row in w.chunks_mut(s.inp) {
                        row.iter_mut().for_each(|v| *v = StandardNormal.sample(rng));
                        let norm = row.iter().map(|v| v * v).sum::<f32>().sqrt().max(1e-12);
                        row.iter_mut().for_each(|v| *v *= std / norm);
                    }
                }
            }
            self.set_weight(l, &w);
            self.params[s.b..s.b + s.out].copy_from_slice(&b);
        }
    }

    /// Layer `l`'s weight in PyTorch's `[out × in]` layout, row-major.
    pub fn weight(&self, l: usize) -> Vec<f32> {
        let s = self.layers[l];
        transpose(&self.params[s.w..s.b], s.inp, s.out)
    }

    /// Sets layer `l`'s weight from PyTorch's `[out × in]` layout, row-major.
    ///
    /// # Panics
    /// If `w` does not hold `out × in` values.
    pub fn set_weight(&mut self, l: usize, w: &[f32]) {
        let s = self.layers[l];
        assert_eq!(w.len(), s.out * s.inp, "weight has the wrong size");
        self.params[s.w..s.b].copy_from_slice(&transpose(w, s.out, s.inp));
    }

    /// Input width.
    pub fn in_dim(&self) -> usize {
        self.layers[0].inp
    }
    /// Output width.
    pub fn out_dim(&self) -> usize {
        self.layers[self.layers.len() - 1].out
    }
    /// The layers' shapes and offsets, input to output.
    pub fn layers(&self) -> &[LayerShape] {
        &self.layers
    }
    /// Number of parameters.
    pub fn num_params(&self) -> usize {
        self.params.len()
    }
    /// Activation after the hidden layers, and after the output layer.
    pub fn activations(&self) -> (Activation, Activation) {
        (self.hidden_act, self.out_act)
    }

    /// Forward pass of `batch` rows of `x`; the output is `cache.output()`.
    pub fn forward<'c>(&self, x: &[f32], batch: usize, cache: &'c mut MlpCache) -> &'c [f32] {
        assert_eq!(x.len(), batch * self.in_dim(), "input has the wrong size");
        cache.resize(self, batch);
        cache.input[..x.len()].copy_from_slice(x);
        let last = self.layers.len() - 1;
        for (l, s) in self.layers.iter().enumerate() {
            let (prev, rest) = cache.acts.split_at_mut(l);
            let inp: &[f32] = if l == 0 { &cache.input[..batch * s.inp] } else { &prev[l - 1][..batch * s.inp] };
            let y = &mut rest[0][..batch * s.out];
            matmul::x_w(batch, s.inp, s.out, inp, &self.params[s.w..s.b], y);
            let act = if l == last { self.out_act } else { self.hidden_act };
            act.bias_apply(y, &self.params[s.b..s.b + s.out]);
        }
        cache.output()
    }

    /// Backward pass through the last `forward` stored in `cache`.
    ///
    /// `d_out` is ∂L/∂output `[batch × out_dim]`. When given, `grads` (same layout as
    /// `params`) receives ∂L/∂params (overwritten) and `d_in` receives ∂L/∂input.
    pub fn backward(&self, cache: &mut MlpCache, d_out: &[f32], grads: Option<&mut [f32]>, d_in: Option<&mut [f32]>) {
        self.backward_from(cache, d_out, grads, d_in, 0)
    }

    /// As [`Mlp::backward`], but `d_in` receives only the input columns `first_col..in_dim`
    /// `[batch × (in_dim − first_col)]`: a critic needs ∂Q/∂action, not ∂Q/∂observation.
    pub fn backward_from(
        &self,
        cache: &mut MlpCache,
        d_out: &[f32],
        mut grads: Option<&mut [f32]>,
        d_in: Option<&mut [f32]>,
        first_col: usize,
    ) {
        let batch = cache.batch;
        assert_eq!(d_out.len(), batch * self.out_dim(), "d_out has the wrong size");
        if let Some(g) = grads.as_deref() {
            assert_eq!(g.len(), self.params.len(), "grads have the wrong size");
        }
        let last = self.layers.len() - 1;
        let MlpCache { input, acts, delta, delta2, .. } = cache;
        delta[..d_out.len()].copy_from_slice(d_out);
        for l in (0..self.layers.len()).rev() {
            let s = self.layers[l];
            let act = if l == last { self.out_act } else { self.hidden_act };
            let dz = &mut delta[..batch * s.out];
            act.backprop(&acts[l][..batch * s.out], dz);
            let inp: &[f32] = if l == 0 { &input[..batch * s.inp] } else { &acts[l - 1][..batch * s.inp] };
            if let Some(g) = grads.as_deref_mut() {
                matmul::xt_dy(batch, s.inp, s.out, inp, dz, &mut g[s.w..s.b], false);
                simd::column_sums(dz, &mut g[s.b..s.b + s.out]);
            }
            if l > 0 {
                matmul::dy_wt(batch, s.out, s.inp, dz, &self.params[s.w..s.b], &mut delta2[..batch * s.inp]);
                std::mem::swap(delta, delta2);
            } else if let Some(d_in) = d_in {
                let cols = s.inp - first_col;
                assert_eq!(d_in.len(), batch * cols, "d_in has the wrong size");
                matmul::dy_wt_rows(batch, s.out, s.inp, first_col, dz, &self.params[s.w..s.b], d_in);
                return;
            }
        }
    }
}

/// The transpose `[cols × rows]` of the row-major `rows × cols` matrix `m`.
pub(crate) fn transpose(m: &[f32], rows: usize, cols: usize) -> Vec<f32> {
    assert_eq!(m.len(), rows * cols, "matrix has the wrong size");
    let mut t = vec![0.0; m.len()];
    for i in 0..rows {
        for j in 0..cols {
            t[j * rows + i] = m[i * cols + j];
        }
    }
    t
}

/// Fills the `rows × cols` matrix `w` with a scaled (semi-)orthogonal matrix, as `torch.nn.init.orthogonal_`.
fn orthogonal(w: &mut [f32], rows: usize, cols: usize, gain: f32, rng: &mut impl Rng) {
    // Orthonormalise the shorter side by modified Gram-Schmidt in f64.
    let (r, c) = if rows <= cols { (rows, cols) } else { (cols, rows) };
    let mut m: Vec<f64> = (0..r * c).map(|_| StandardNormal.sample(rng)).collect();
    for i in 0..r {
        for j in 0..i {
            let dot: f64 = (0..c).map(|k| m[i * c + k] * m[j * c + k]).sum();
            for k in 0..c {
                m[i * c + k] -= dot * m[j * c + k];
            }
        }
        let norm = (0..c).map(|k| m[i * c + k].powi(2)).sum::<f64>().sqrt().max(1e-12);
        (0..c).for_each(|k| m[i * c + k] /= norm);
    }
    for i in 0..rows {
        for j in 0..cols {
            let v = if rows <= cols { m[i * c + j] } else { m[j * c + i] };
            w[i * cols + j] = gain * v as f32;
        }
    }
}

/// The activations of one forward pass, kept for the backward pass, plus scratch space.
///
/// Buffers grow to the largest batch seen and are then reused, so a training loop with
/// a fixed batch size does not allocate.
#[derive(Debug, Clone, Default)]
pub struct MlpCache {
    batch: usize,
    out_dim: usize,
    in_width: usize,
    hidden_width: usize,
    input: Vec<f32>,
    acts: Vec<Vec<f32>>,
    delta: Vec<f32>,
    delta2: Vec<f32>,
}

impl MlpCache {
    /// A cache sized for `batch` rows of `mlp`.
    pub fn new(mlp: &Mlp, batch: usize) -> Self {
        let mut c = Self::default();
        c.resize(mlp, batch);
        c
    }

    fn resize(&mut self, mlp: &Mlp, batch: usize) {
        self.batch = batch;
        self.out_dim = mlp.out_dim();
        self.in_width = mlp.in_dim();
        self.hidden_width = mlp.layers[mlp.layers.len() - 1].inp;
        let grow = |v: &mut Vec<f32>, n: usize| {
            if v.len() < n {
                v.resize(n, 0.0)
            }
        };
        let widest = mlp.layers.iter().map(|s| s.inp.max(s.out)).max().unwrap_or(0);
        grow(&mut self.input, batch * mlp.in_dim());
        self.acts.resize_with(mlp.layers.len(), Vec::new);
        for (a, s) in self.acts.iter_mut().zip(&mlp.layers) {
            grow(a, batch * s.out);
        }
        grow(&mut self.delta, batch * widest);
        grow(&mut self.delta2, batch * widest);
    }

    /// Rows in the last forward pass.
    pub fn batch(&self) -> usize {
        self.batch
    }

    /// The network's output of the last forward pass `[batch × out_dim]`.
    pub fn output(&self) -> &[f32] {
        &self.acts.last().expect("forward was never called")[..self.batch * self.out_dim]
    }

    /// The input of the output layer (the last hidden activation) `[batch × width]`.
    pub fn last_hidden(&self) -> &[f32] {
        let n = self.acts.len();
        if n < 2 { &self.input[..self.batch * self.in_width] } else { &self.acts[n - 2][..self.batch * self.hidden_width] }
    }
}
