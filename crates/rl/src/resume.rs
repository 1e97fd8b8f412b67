//! Exact-resume state inside a checkpoint: counters, RNG states and raw bytes stored as
//! safetensors tensors (bit patterns carried in `f32` slots, so nothing is rounded).

use crest_nn::{CheckpointError, Tensor, TensorMap};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Stores `bytes` under `name` (length first, then the bytes packed four to a slot).
pub fn put_bytes(map: &mut TensorMap, name: &str, bytes: &[u8]) {
    let mut data = vec![f32::from_bits(bytes.len() as u32)];
    data.extend(bytes.chunks(4).map(|c| {
        let mut w = [0u8; 4];
        w[..c.len()].copy_from_slice(c);
        f32::from_bits(u32::from_le_bytes(w))
    }));
    map.insert(name.to_string(), Tensor { shape: vec![data.len()], data });
}

/// Reads what [`put_bytes`] stored.
pub fn get_bytes(map: &TensorMap, name: &str) -> Result<Vec<u8>, CheckpointError> {
    let t = map.get(name).ok_or_else(|| CheckpointError::Missing(name.to_string()))?;
    let corrupt = || CheckpointError::Corrupt(format!("tensor `{name}` is not a byte record"));
    let len = t.data.first().ok_or_else(corrupt)?.to_bits() as usize;
    let bytes: Vec<u8> = t.data[1..].iter().flat_map(|v| v.to_bits().to_le_bytes()).collect();
    if bytes.len() < len || bytes.len() >= len + 4 {
        return Err(corrupt());
    }
    Ok(bytes[..len].to_vec())
}

/// Stores `u64`s exactly.
pub fn put_u64s(map: &mut TensorMap, name: &str, v: &[u64]) {
    put_bytes(map, name, &v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<_>>());
}

/// Reads what [`put_u64s`] stored; `n` values expected.
pub fn get_u64s(map: &TensorMap, name: &str, n: usize) -> Result<Vec<u64>, CheckpointError> {
    let b = get_bytes(map, name)?;
    if b.len() != 8 * n {
        return Err(CheckpointError::Corrupt(format!("tensor `{name}` holds {} bytes, expected {}", b.len(), 8 * n)));
    }
    Ok(b.chunks_exact(8).map(|c| u64::from_le_bytes(c.try_into().expect("8 bytes"))).collect())
}

/// Stores `f64`s exactly.
pub fn put_f64s(map: &mut TensorMap, name: &str, v: &[f64]) {
    put_u64s(map, name, &v.iter().map(|x| x.to_bits()).collect::<Vec<_>>());
}

/// Reads what [`put_f64s`] stored, however many there are.
pub fn get_f64s(map: &TensorMap, name: &str) -> Result<Vec<f64>, CheckpointError> {
    let b = get_bytes(map, name)?;
    Ok(b.chunks_exact(8).map(|c| f64::from_bits(u64::from_le_bytes(c.try_into().expect("8 bytes")))).collect())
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
    }
}
