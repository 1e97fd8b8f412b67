//! Exact-resume state inside a checkpoint, as typed tensors: counters as `I64`, exact
//! statistics as `F64`, RNG states and env snapshots as `U8` bytes (nothing is rounded).

use crest_nn::checkpoint::Data;
use crest_nn::{CheckpointError, Tensor, TensorMap};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn vector<'a>(map: &'a TensorMap, name: &str) -> Result<&'a Tensor, CheckpointError> {
    let t = map.get(name).ok_or_else(|| CheckpointError::Missing(name.to_string()))?;
    if t.shape.len() != 1 {
        return Err(CheckpointError::Mismatch {
            name: name.to_string(),
            expected: "a vector".into(),
            found: format!("shape {:?}", t.shape),
        });
    }
    Ok(t)
}

fn mismatch(name: &str, expected: &str, t: &Tensor) -> CheckpointError {
    CheckpointError::Mismatch { name: name.to_string(), expected: expected.into(), found: t.dtype_name() }
}

/// The bytes of a record written before the typed tensors (CHANGELOG.md): an `F32` vector whose
/// first slot holds the length and the rest the bytes, four to a slot.
fn legacy_bytes(name: &str, v: &[f32]) -> Result<Vec<u8>, CheckpointError> {
    let corrupt = || CheckpointError::Corrupt(format!("tensor `{name}` is not a byte record"));
    let len = v.first().ok_or_else(corrupt)?.to_bits() as usize;
    let bytes: Vec<u8> = v[1..].iter().flat_map(|x| x.to_bits().to_le_bytes()).collect();
    if bytes.len() < len || bytes.len() >= len + 4 {
        return Err(corrupt());
    }
    Ok(bytes[..len].to_vec())
}

/// Stores `bytes` under `name` (a `U8` vector).
pub fn put_bytes(map: &mut TensorMap, name: &str, bytes: &[u8]) {
    map.insert(name.to_string(), Tensor::vector(Data::U8(bytes.to_vec())));
}

/// Reads what [`put_bytes`] stored.
pub fn get_bytes(map: &TensorMap, name: &str) -> Result<Vec<u8>, CheckpointError> {
    let t = vector(map, name)?;
    match &t.data {
        Data::U8(v) => Ok(v.clone()),
        Data::F32(v) => legacy_bytes(name, v),
        _ => Err(mismatch(name, "U8", t)),
    }
}

/// Stores `u64`s exactly (an `I64` vector holding the same bits; counters below 2⁶³ read as themselves).
pub fn put_u64s(map: &mut TensorMap, name: &str, v: &[u64]) {
    map.insert(name.to_string(), Tensor::vector(Data::I64(v.iter().map(|&x| x as i64).collect())));
}

/// Reads what [`put_u64s`] stored; `n` values expected.
pub fn get_u64s(map: &TensorMap, name: &str, n: usize) -> Result<Vec<u64>, CheckpointError> {
    let v = get_u64_vec(map, name)?;
    if v.len() != n {
        return Err(CheckpointError::Corrupt(format!("tensor `{name}` holds {} values, expected {n}", v.len())));
    }
    Ok(v)
}

/// Reads what [`put_u64s`] stored, however many there are.
pub fn get_u64_vec(map: &TensorMap, name: &str) -> Result<Vec<u64>, CheckpointError> {
    let t = vector(map, name)?;
    let v: Vec<u64> = match &t.data {
        Data::I64(v) => v.iter().map(|&x| x as u64).collect(),
        Data::F32(v) => {
            let b = legacy_bytes(name, v)?;
            if b.len() % 8 != 0 {
                return Err(CheckpointError::Corrupt(format!("tensor `{name}` is not a record of u64s")));
            }
            b.chunks_exact(8).map(|c| u64::from_le_bytes(c.try_into().expect("8 bytes"))).collect()
        }
        _ => return Err(mismatch(name, "I64", t)),
    };
    Ok(v)
}

/// Stores `f64`s exactly (an `F64` vector).
pub fn put_f64s(map: &mut TensorMap, name: &str, v: &[f64]) {
    map.insert(name.to_string(), Tensor::vector(Data::F64(v.to_vec())));
}

/// Reads what [`put_f64s`] stored, however many there are.
pub fn get_f64s(map: &TensorMap, name: &str) -> Result<Vec<f64>, CheckpointError> {
    let t = vector(map, name)?;
    match &t.data {
        Data::F64(v) => Ok(v.clone()),
        Data::F32(v) => Ok(legacy_bytes(name, v)?.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes"))).collect()),
        _ => Err(mismatch(name, "F64", t)),
    }
}

/// Stores an RNG's full state.
pub fn put_rng(map: &mut TensorMap, name: &str, r: &ChaCha8Rng) {
    let mut b = r.get_seed().to_vec();
    b.extend_from_slice(&r.get_stream().to_le_bytes());
    b.extend_from_slice(&r.get_word_pos().to_le_bytes());
    put_bytes(map, name, &b);
}

/// Restores an RNG stored by [`put_rng`].
pub fn get_rng(map: &TensorMap, name: &str) -> Result<ChaCha8Rng, CheckpointError> {
    let b = get_bytes(map, name)?;
    if b.len() != 56 {
        return Err(CheckpointError::Corrupt(format!("tensor `{name}` is not an RNG state")));
    }
    let mut r = ChaCha8Rng::from_seed(b[..32].try_into().expect("32 bytes"));
    r.set_stream(u64::from_le_bytes(b[32..40].try_into().expect("8 bytes")));
    r.set_word_pos(u128::from_le_bytes(b[40..56].try_into().expect("16 bytes")));
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn records_round_trip_exactly() {
        let mut map = TensorMap::new();
        put_bytes(&mut map, "b", &[1, 2, 3, 4, 5]);
        put_u64s(&mut map, "u", &[u64::MAX, 0, 12345678901234]);
        put_f64s(&mut map, "f", &[f64::NAN, -0.0, 1e300]);
        let mut r = ChaCha8Rng::seed_from_u64(3);
        r.set_stream(2);
        let _: u64 = r.random();
        put_rng(&mut map, "r", &r);
        let back = crest_nn::checkpoint::decode(&crest_nn::checkpoint::encode(&map)).unwrap();
        assert_eq!(get_bytes(&back, "b").unwrap(), vec![1, 2, 3, 4, 5]);
        assert_eq!(get_u64s(&back, "u", 3).unwrap(), vec![u64::MAX, 0, 12345678901234]);
        let f = get_f64s(&back, "f").unwrap();
        assert!(f[0].is_nan() && f[1].to_bits() == (-0.0f64).to_bits() && f[2] == 1e300);
        assert_eq!(get_rng(&back, "r").unwrap().random::<u64>(), r.random::<u64>());
        assert!(get_u64s(&back, "u", 2).is_err());
        assert!(get_bytes(&back, "missing").is_err());
        // Typed on disk: counters I64, exact statistics F64, bytes U8.
        assert!(matches!(back["u"].data, Data::I64(_)) && matches!(back["f"].data, Data::F64(_)) && matches!(back["b"].data, Data::U8(_)));
    }

    #[test]
    fn records_written_before_the_typed_tensors_still_read() {
        // The F32-packed records of checkpoints written before the typed tensors (length in the first
        // slot, then the bytes four to a slot), so older runs still evaluate and resume.
        let legacy = |bytes: &[u8]| {
            let mut v = vec![f32::from_bits(bytes.len() as u32)];
            v.extend(bytes.chunks(4).map(|c| {
                let mut w = [0u8; 4];
                w[..c.len()].copy_from_slice(c);
                f32::from_bits(u32::from_le_bytes(w))
            }));
            Tensor::f32(vec![v.len()], v)
        };
        let mut map = TensorMap::new();
        map.insert("u".into(), legacy(&[7u64, u64::MAX].iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<_>>()));
        map.insert("f".into(), legacy(&(-2.5f64).to_le_bytes()));
        map.insert("b".into(), legacy(&[1, 2, 3, 4, 5]));
        map.insert("bad".into(), legacy(&[1, 2, 3]));
        assert_eq!(get_u64s(&map, "u", 2).unwrap(), vec![7, u64::MAX]);
        assert_eq!(get_f64s(&map, "f").unwrap(), vec![-2.5]);
        assert_eq!(get_bytes(&map, "b").unwrap(), vec![1, 2, 3, 4, 5]);
        assert!(get_u64s(&map, "bad", 1).is_err());
        map.insert("step".into(), Tensor::f32(vec![1], vec![42.0]));
        assert_eq!(crest_nn::checkpoint::take_i64(&map, "step").unwrap(), 42);
    }
}
