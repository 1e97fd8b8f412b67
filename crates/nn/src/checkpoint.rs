//! Named `f32` tensors and their safetensors encoding.
//!
//! This module turns parameters into bytes and back; writing the bytes to a file is the
//! caller's job (the run-log code), so the engine itself touches no files.
//! A checkpoint opens in PyTorch with `safetensors.torch.load_file`.

use crate::{Adam, Mlp};
use std::collections::BTreeMap;
use std::fmt;

/// A tensor's values, by safetensors dtype: `f32` for parameters and optimiser moments,
/// integers for counters, bytes for RNG states and env snapshots, `f64` for exact statistics.
#[derive(Debug, Clone, PartialEq)]
pub enum Data {
    /// `F32`.
    F32(Vec<f32>),
    /// `F64`.
    F64(Vec<f64>),
    /// `I64`.
    I64(Vec<i64>),
    /// `U8`.
    U8(Vec<u8>),
}

impl Data {
    fn len(&self) -> usize {
        match self {
            Data::F32(v) => v.len(),
            Data::F64(v) => v.len(),
            Data::I64(v) => v.len(),
            Data::U8(v) => v.len(),
        }
    }
    fn dtype(&self) -> safetensors::Dtype {
        match self {
            Data::F32(_) => safetensors::Dtype::F32,
            Data::F64(_) => safetensors::Dtype::F64,
            Data::I64(_) => safetensors::Dtype::I64,
            Data::U8(_) => safetensors::Dtype::U8,
        }
    }
    /// Little-endian bytes, as safetensors stores them.
    fn le_bytes(&self) -> Vec<u8> {
        match self {
            Data::F32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Data::F64(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Data::I64(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            Data::U8(v) => v.clone(),
        }
    }
}

/// A tensor: its shape and its values.
#[derive(Debug, Clone, PartialEq)]
pub struct Tensor {
    /// Dimensions, outermost first.
    pub shape: Vec<usize>,
    /// Row-major values.
    pub data: Data,
}

impl Tensor {
    /// An `f32` tensor of `shape`.
    pub fn f32(shape: Vec<usize>, values: Vec<f32>) -> Self {
        assert_eq!(shape.iter().product::<usize>(), values.len(), "shape and values agree");
        Self { shape, data: Data::F32(values) }
    }
    /// A 1-d tensor of any dtype.
    pub fn vector(data: Data) -> Self {
        Self { shape: vec![data.len()], data }
    }
    /// The values of an `f32` tensor.
    pub fn f32s(&self) -> Option<&[f32]> {
        match &self.data {
            Data::F32(v) => Some(v),
            _ => None,
        }
    }
    /// The safetensors dtype name (`F32`, `I64`, …).
    pub fn dtype_name(&self) -> String {
        format!("{:?}", self.data.dtype())
    }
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

/// The `__metadata__` key holding [`checksum`] of the tensors and the other metadata.
pub const CHECKSUM_KEY: &str = "crest.checksum";

/// A metadata key that only versions writing [`CHECKSUM_KEY`] write: a file that has it but no
/// checksum lost its checksum.
const WRITTEN_WITH_CHECKSUM: &str = "crest.config";

/// [`checksum`]'s prefix; files written before it covered the metadata say `fnv1a64:`, and
/// their checksum covers the tensors only.
const CHECKSUM_PREFIX: &str = "fnv1a64+meta:";

/// FNV-1a (64-bit) over every tensor's name, dtype (other than `F32`), shape and little-endian
/// bytes, in name order, then every metadata entry but the checksum itself (key and value,
/// in key order), as `fnv1a64+meta:<16 hex digits>`: any flipped bit of the tensor data or of
/// the metadata (the algorithm, the config) changes it.
pub fn checksum(tensors: &TensorMap, metadata: &BTreeMap<String, String>) -> String {
    let h = tensor_hash(tensors);
    let h = metadata.iter().filter(|(k, _)| *k != CHECKSUM_KEY).fold(h, |h, (k, v)| {
        let h = fnv1a(h, &(k.len() as u64).to_le_bytes());
        let h = fnv1a(h, k.as_bytes());
        let h = fnv1a(h, &(v.len() as u64).to_le_bytes());
        fnv1a(h, v.as_bytes())
    });
    format!("{CHECKSUM_PREFIX}{h:016x}")
}

fn fnv1a(mut h: u64, bytes: &[u8]) -> u64 {
    for &b in bytes {
        h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// The tensors' part of [`checksum`] (all of it in files written before it covered metadata).
fn tensor_hash(tensors: &TensorMap) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |bytes: &[u8]| {
        for &b in bytes {
            h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    };
    for (name, t) in tensors {
        eat(name.as_bytes());
        if !matches!(t.data, Data::F32(_)) {
            eat(t.dtype_name().as_bytes());
        }
        for d in &t.shape {
            eat(&(*d as u64).to_le_bytes());
        }
        eat(&t.data.le_bytes());
    }
    h
}

/// Encodes tensors as safetensors bytes (little-endian, each in its dtype), with their [`checksum`]
/// in `__metadata__`.
pub fn encode(tensors: &TensorMap) -> Vec<u8> {
    encode_with(tensors, &BTreeMap::new())
}

/// [`encode`] with more `__metadata__` entries (text), e.g. the run's config.
pub fn encode_with(tensors: &TensorMap, metadata: &BTreeMap<String, String>) -> Vec<u8> {
    let bytes: Vec<(String, safetensors::Dtype, Vec<usize>, Vec<u8>)> =
        tensors.iter().map(|(k, t)| (k.clone(), t.data.dtype(), t.shape.clone(), t.data.le_bytes())).collect();
    let views = bytes.iter().map(|(k, dtype, shape, b)| {
        let view = safetensors::tensor::TensorView::new(*dtype, shape.clone(), b).expect("shape and data length agree by construction");
        (k.as_str(), view)
    });
    let mut meta: std::collections::HashMap<String, String> = metadata.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
    meta.insert(CHECKSUM_KEY.into(), checksum(tensors, metadata));
    let bytes = safetensors::serialize(views, Some(meta)).expect("in-memory serialisation of valid views cannot fail");
    canonical_header(bytes)
}

/// `v` with every object's keys inserted in sorted order (so the output is sorted whether or not
/// serde_json keeps insertion order).
fn sorted(v: serde_json::Value) -> serde_json::Value {
    match v {
        serde_json::Value::Object(m) => {
            let b: BTreeMap<String, serde_json::Value> = m.into_iter().map(|(k, v)| (k, sorted(v))).collect();
            serde_json::Value::Object(b.into_iter().collect())
        }
        other => other,
    }
}

/// Rewrites a safetensors file's JSON header with its keys sorted (`safetensors` writes
/// `__metadata__` in hash order, which differs between processes), so the same tensors and
/// metadata always give the same bytes. The header is padded with spaces to 8 bytes, as
/// `safetensors` does; tensor offsets are relative to the data and do not move.
fn canonical_header(bytes: Vec<u8>) -> Vec<u8> {
    let n = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes")) as usize;
    let header: serde_json::Value = serde_json::from_slice(&bytes[8..8 + n]).expect("safetensors writes JSON headers");
    let mut text = serde_json::to_vec(&sorted(header)).expect("JSON values serialise");
    text.resize(text.len().div_ceil(8) * 8, b' ');
    let mut out = Vec::with_capacity(8 + text.len() + bytes.len() - 8 - n);
    out.extend_from_slice(&(text.len() as u64).to_le_bytes());
    out.extend_from_slice(&text);
    out.extend_from_slice(&bytes[8 + n..]);
    out
}

/// Decodes safetensors bytes; every tensor must be F32, F64, I64 or U8, and a stored [`checksum`] must match.
pub fn decode(bytes: &[u8]) -> Result<TensorMap, CheckpointError> {
    decode_with(bytes).map(|(t, _)| t)
}

/// [`decode`], also returning the `__metadata__` entries.
pub fn decode_with(bytes: &[u8]) -> Result<(TensorMap, BTreeMap<String, String>), CheckpointError> {
    let (_, header) = safetensors::SafeTensors::read_metadata(bytes).map_err(|e| CheckpointError::Corrupt(e.to_string()))?;
    let meta: BTreeMap<String, String> = header.metadata().clone().unwrap_or_default().into_iter().collect();
    let st = safetensors::SafeTensors::deserialize(bytes).map_err(|e| CheckpointError::Corrupt(e.to_string()))?;
    let mut out = TensorMap::new();
    for (name, view) in st.iter() {
        let b = view.data();
        let data = match view.dtype() {
            safetensors::Dtype::F32 => Data::F32(b.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes"))).collect()),
            safetensors::Dtype::F64 => Data::F64(b.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes"))).collect()),
            safetensors::Dtype::I64 => Data::I64(b.chunks_exact(8).map(|c| i64::from_le_bytes(c.try_into().expect("8 bytes"))).collect()),
            safetensors::Dtype::U8 => Data::U8(b.to_vec()),
            other => {
                return Err(CheckpointError::Mismatch {
                    name: name.to_string(),
                    expected: "F32, F64, I64 or U8".into(),
                    found: format!("{other:?}"),
                });
            }
        };
        out.insert(name.to_string(), Tensor { shape: view.shape().to_vec(), data });
    }
    match meta.get(CHECKSUM_KEY) {
        None if meta.contains_key(WRITTEN_WITH_CHECKSUM) => {
            return Err(CheckpointError::Corrupt(format!(
                "no {CHECKSUM_KEY}, although the crest-rl that wrote it ({WRITTEN_WITH_CHECKSUM} is there) writes one: the file was altered"
            )));
        }
        None => {}
        Some(stored) => {
            let found = match stored.strip_prefix("fnv1a64:") {
                Some(_) => format!("fnv1a64:{:016x}", tensor_hash(&out)),
                None => checksum(&out, &meta),
            };
            if *stored != found {
                return Err(CheckpointError::Corrupt(format!(
                    "checksum mismatch ({stored} stored, {found} found): the tensor bytes or the metadata changed"
                )));
            }
        }
    }
    Ok((out, meta))
}

/// Takes the tensor `name` with exactly `shape` out of `map`.
pub fn take(map: &TensorMap, name: &str, shape: &[usize]) -> Result<Vec<f32>, CheckpointError> {
    let t = map.get(name).ok_or_else(|| CheckpointError::Missing(name.to_string()))?;
    if t.shape != shape {
        return Err(CheckpointError::Mismatch { name: name.to_string(), expected: format!("{shape:?}"), found: format!("{:?}", t.shape) });
    }
    let found = || CheckpointError::Mismatch { name: name.to_string(), expected: "F32".into(), found: t.dtype_name() };
    Ok(t.f32s().ok_or_else(found)?.to_vec())
}

/// The integer scalar `name` of `map` (a counter, e.g. an optimiser's step).
pub fn take_i64(map: &TensorMap, name: &str) -> Result<i64, CheckpointError> {
    let t = map.get(name).ok_or_else(|| CheckpointError::Missing(name.to_string()))?;
    match &t.data {
        Data::I64(v) if v.len() == 1 => Ok(v[0]),
        // Checkpoints written before the typed tensors (CHANGELOG.md) hold counters as F32.
        Data::F32(v) if v.len() == 1 && v[0].is_finite() && v[0] >= 0.0 => Ok(v[0] as i64),
        _ => Err(CheckpointError::Mismatch {
            name: name.to_string(),
            expected: "one I64".into(),
            found: format!("{:?} {}", t.shape, t.dtype_name()),
        }),
    }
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
        map.insert(format!("{prefix}.step"), Tensor::vector(Data::I64(vec![self.t as i64])));
    }

    /// Loads state saved by [`Adam::export`].
    pub fn import(&mut self, net: &Mlp, prefix: &str, map: &TensorMap) -> Result<(), CheckpointError> {
        self.m = import_flat(net, prefix, ".exp_avg", map)?;
        self.v = import_flat(net, prefix, ".exp_avg_sq", map)?;
        self.t = take_i64(map, &format!("{prefix}.step"))? as u64;
        Ok(())
    }
}

/// Writes `flat` (laid out as `net.params`) with every weight in PyTorch's `[out × in]` layout.
fn export_flat(net: &Mlp, prefix: &str, suffix: &str, flat: &[f32], map: &mut TensorMap) {
    for (l, s) in net.layers().iter().enumerate() {
        let (w, b) = layer_names(prefix, l);
        map.insert(w + suffix, Tensor::f32(vec![s.out, s.inp], crate::mlp::transpose(&flat[s.w..s.b], s.inp, s.out)));
        map.insert(b + suffix, Tensor::f32(vec![s.out], flat[s.b..s.b + s.out].to_vec()));
    }
}

/// Reads what [`export_flat`] wrote, back into the layout of `net.params`.
fn import_flat(net: &Mlp, prefix: &str, suffix: &str, map: &TensorMap) -> Result<Vec<f32>, CheckpointError> {
    let mut flat = vec![0.0; net.num_params()];
    for (l, s) in net.layers().iter().enumerate() {
        let (w, b) = layer_names(prefix, l);
        let pytorch = take(map, &(w + suffix), &[s.out, s.inp])?;
        flat[s.w..s.b].copy_from_slice(&crate::mlp::transpose(&pytorch, s.out, s.inp));
        flat[s.b..s.b + s.out].copy_from_slice(&take(map, &(b + suffix), &[s.out])?);
    }
    Ok(flat)
}
