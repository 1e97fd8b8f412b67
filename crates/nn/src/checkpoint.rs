//! Named `f32` tensors and their safetensors encoding.
//!
//! This module turns parameters into bytes and back; writing the bytes to a file is the
//! caller's job (the run-log code), so the engine itself touches no files.
//! A checkpoint opens in PyTorch with `safetensors.torch.load_file`.

use crate::{Adam, Mlp};
use std::collections::BTreeMap;
use std::fmt;

/// A flat `f32` tensor with its shape.
#[derive(Debug, Clone, PartialEq)]
pub struct Tensor {
    /// Dimensions, outermost first.
    pub shape: Vec<usize>,
    /// Row-major values.
    pub data: Vec<f32>,
}

/// Tensors by name, in name order (safetensors sorts them anyway).
pub type TensorMap = BTreeMap<String, Tensor>;

/// Why a checkpoint could not be read.
#[derive(Debug, Clone, PartialEq)]
pub enum CheckpointError {
    /// The bytes are not a valid safetensors file.
    Corrupt(String),
    /// A tensor the model needs is absent.
    Missing(String),
    /// A tensor has the wrong shape or type.
    Mismatch {
        /// Tensor name.
        name: String,
        /// What was expected.
        expected: String,
        /// What was found.
        found: String,
    },
}

impl fmt::Display for CheckpointError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CheckpointError::Corrupt(e) => write!(f, "not a valid safetensors checkpoint: {e}"),
            CheckpointError::Missing(n) => write!(f, "checkpoint lacks tensor `{n}`"),
            CheckpointError::Mismatch { name, expected, found } => {
                write!(f, "checkpoint tensor `{name}` is {found}, expected {expected}")
            }
        }
    }
}

impl std::error::Error for CheckpointError {}

/// Encodes tensors as safetensors bytes (dtype F32, little-endian).
pub fn encode(tensors: &TensorMap) -> Vec<u8> {
    let bytes: Vec<(String, Vec<usize>, Vec<u8>)> =
        tensors.iter().map(|(k, t)| (k.clone(), t.shape.clone(), t.data.iter().flat_map(|v| v.to_le_bytes()).collect())).collect();
    let views = bytes.iter().map(|(k, shape, b)| {
        let view = safetensors::tensor::TensorView::new(safetensors::Dtype::F32, shape.clone(), b)
            .expect("shape and data length agree by construction");
        (k.as_str(), view)
    });
    safetensors::serialize(views, None).expect("in-memory serialisation of valid views cannot fail")
}

/// Decodes safetensors bytes; every tensor must be F32.
pub fn decode(bytes: &[u8]) -> Result<TensorMap, CheckpointError> {
    let st = safetensors::SafeTensors::deserialize(bytes).map_err(|e| CheckpointError::Corrupt(e.to_string()))?;
    let mut out = TensorMap::new();
    for (name, view) in st.iter() {
        if view.dtype() != safetensors::Dtype::F32 {
            return Err(CheckpointError::Mismatch { name: name.to_string(), expected: "F32".into(), found: format!("{:?}", view.dtype()) });
        }
        let data = view.data().chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
        out.insert(name.to_string(), Tensor { shape: view.shape().to_vec(), data });
    }
    Ok(out)
}

/// Takes the tensor `name` with exactly `shape` out of `map`.
pub fn take(map: &TensorMap, name: &str, shape: &[usize]) -> Result<Vec<f32>, CheckpointError> {
    let t = map.get(name).ok_or_else(|| CheckpointError::Missing(name.to_string()))?;
    if t.shape != shape {
        return Err(CheckpointError::Mismatch { name: name.to_string(), expected: format!("{shape:?}"), found: format!("{:?}", t.shape) });
    }
    Ok(t.data.clone())
}

/// PyTorch `nn.Sequential` names: linear layer `l` sits at index `2l` (activations between).
fn layer_names(prefix: &str, l: usize) -> (String, String) {
    (format!("{prefix}.{}.weight", 2 * l), format!("{prefix}.{}.bias", 2 * l))
}

impl Mlp {
    /// Adds this network's weights and biases to `map` under PyTorch `nn.Sequential` names.
    pub fn export(&self, prefix: &str, map: &mut TensorMap) {
        export_flat(self, prefix, "", &self.params, map);
    }

    /// Loads weights and biases saved by [`Mlp::export`] with the same prefix and shapes.
    pub fn import(&mut self, prefix: &str, map: &TensorMap) -> Result<(), CheckpointError> {
        self.params = import_flat(self, prefix, "", map)?;
        Ok(())
    }
}

impl Adam {
    /// Adds the optimiser state of `net`'s parameters to `map` (`<param>.exp_avg`, `.exp_avg_sq`, `<prefix>.step`).
    pub fn export(&self, net: &Mlp, prefix: &str, map: &mut TensorMap) {
        export_flat(net, prefix, ".exp_avg", &self.m, map);
        export_flat(net, prefix, ".exp_avg_sq", &self.v, map);
        map.insert(format!("{prefix}.step"), Tensor { shape: vec![1], data: vec![self.t as f32] });
    }

    /// Loads state saved by [`Adam::export`].
    pub fn import(&mut self, net: &Mlp, prefix: &str, map: &TensorMap) -> Result<(), CheckpointError> {
        self.m = import_flat(net, prefix, ".exp_avg", map)?;
        self.v = import_flat(net, prefix, ".exp_avg_sq", map)?;
        self.t = take(map, &format!("{prefix}.step"), &[1])?[0] as u64;
        Ok(())
    }
}

fn export_flat(net: &Mlp, prefix: &str, suffix: &str, flat: &[f32], map: &mut TensorMap) {
    for (l, s) in net.layers().iter().enumerate() {
        let (w, b) = layer_names(prefix, l);
        map.insert(w + suffix, Tensor { shape: vec![s.out, s.inp], data: flat[s.w..s.b].to_vec() });
        map.insert(b + suffix, Tensor { shape: vec![s.out], data: flat[s.b..s.b + s.out].to_vec() });
    }
}

fn import_flat(net: &Mlp, prefix: &str, suffix: &str, map: &TensorMap) -> Result<Vec<f32>, CheckpointError> {
    let mut flat = vec![0.0; net.num_params()];
    for (l, s) in net.layers().iter().enumerate() {
        let (w, b) = layer_names(prefix, l);
        flat[s.w..s.b].copy_from_slice(&take(map, &(w + suffix), &[s.out, s.inp])?);
        flat[s.b..s.b + s.out].copy_from_slice(&take(map, &(b + suffix), &[s.out])?);
    }
    Ok(flat)
}
