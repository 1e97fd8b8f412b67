//! Initialisation statistics and checkpoint round trips.

use crest_nn::{Activation, Adam, AdamConfig, Init, Mlp, TensorMap, checkpoint};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn pytorch_default_init_is_uniform_within_one_over_sqrt_fan_in() {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let net = Mlp::new(&[100, 50, 1], Activation::Relu, Activation::Identity, Init::PyTorch, &mut rng);
    let w = net.weight(0);
    let bound = 0.1;
    assert!(w.iter().all(|v| v.abs() <= bound));
    // Uniform(-a, a) has variance a²/3.
    let var = w.iter().map(|v| v * v).sum::<f32>() / w.len() as f32;
    assert!((var - bound * bound / 3.0).abs() < 0.1 * bound * bound / 3.0, "variance {var}");
}

#[test]
fn orthogonal_init_has_orthonormal_rows_times_gain() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let net = Mlp::new(&[8, 4, 16], Activation::Tanh, Activation::Identity, Init::Orthogonal { gain: 2.0, last_gain: 1.0 }, &mut rng);
    let w = net.weight(0); // 4 x 8: rows orthogonal
    for i in 0..4 {
        for j in 0..4 {
            let d: f32 = (0..8).map(|k| w[i * 8 + k] * w[j * 8 + k]).sum();
            let want = if i == j { 4.0 } else { 0.0 };
            assert!((d - want).abs() < 1e-4, "({i},{j}) = {d}");
        }
    }
    let s = net.layers()[1];
    let w = net.weight(1); // 16 x 4: columns orthonormal
    for i in 0..4 {
        for j in 0..4 {
            let d: f32 = (0..16).map(|k| w[k * 4 + i] * w[k * 4 + j]).sum();
            assert!((d - if i == j { 1.0 } else { 0.0 }).abs() < 1e-4);
        }
    }
    assert!(net.params[s.b..].iter().all(|&b| b == 0.0));
}

#[test]
fn normc_init_gives_each_unit_the_requested_norm() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let net = Mlp::new(&[10, 5, 2], Activation::Relu, Activation::Identity, Init::Normc { std: 1.0, last_std: 0.01 }, &mut rng);
    for (l, (s, want)) in net.layers().iter().zip([1.0f32, 0.01]).enumerate() {
        for row in net.weight(l).chunks(s.inp) {
            let n = row.iter().map(|v| v * v).sum::<f32>().sqrt();
            assert!((n - want).abs() < 1e-5 * want.max(1.0), "row norm {n}");
        }
    }
}

#[test]
fn checkpoint_round_trips_parameters_and_adam_state_under_pytorch_names() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let net = Mlp::new(&[3, 4, 2], Activation::Relu, Activation::Tanh, Init::PyTorch, &mut rng);
    let mut adam = Adam::new(AdamConfig::with_lr(1e-3), net.num_params());
    let mut p = net.params.clone();
    let g = vec![0.5; p.len()];
    adam.step(&mut p, &g);
    let mut map = TensorMap::new();
    net.export("actor", &mut map);
    adam.export(&net, "actor_opt", &mut map);
    let names: Vec<&str> = map.keys().map(|k| k.as_str()).collect();
    assert!(names.contains(&"actor.0.weight") && names.contains(&"actor.2.bias"), "{names:?}");
    assert_eq!(map["actor.0.weight"].shape, vec![4, 3]);
    // The file holds PyTorch's [out × in] layout, whatever `params` holds.
    assert_eq!(map["actor.0.weight"].f32s().unwrap(), &net.weight(0)[..]);

    let bytes = checkpoint::encode(&map);
    let back = checkpoint::decode(&bytes).unwrap();
    let mut net2 = Mlp::new(&[3, 4, 2], Activation::Relu, Activation::Tanh, Init::PyTorch, &mut rng);
    assert_ne!(net2.params, net.params);
    net2.import("actor", &back).unwrap();
    assert_eq!(net2.params, net.params);
    let mut adam2 = Adam::new(AdamConfig::with_lr(1e-3), net.num_params());
    adam2.import(&net, "actor_opt", &back).unwrap();
    assert_eq!(adam2, adam);
}

/// A layer computes `y = x Wᵀ + b` with `W` in PyTorch's `[out × in]` layout, as
/// `torch.nn.Linear`; `set_weight` and `weight` speak that layout.
#[test]
fn forward_is_x_times_the_pytorch_weight_transposed_plus_bias() {
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let mut net = Mlp::new(&[3, 2], Activation::Identity, Activation::Identity, Init::PyTorch, &mut rng);
    let w = [1.0, 2.0, 3.0, -1.0, 0.5, 4.0]; // [2 × 3]
    net.set_weight(0, &w);
    assert_eq!(net.weight(0), w);
    let b = net.layers()[0].b;
    net.params[b..b + 2].copy_from_slice(&[0.25, -0.5]);
    let x = [1.0, -2.0, 0.5, 2.0, 0.0, 1.0]; // two rows
    let mut cache = crest_nn::MlpCache::new(&net, 2);
    let y = net.forward(&x, 2, &mut cache);
    assert_eq!(y, [1.0 - 4.0 + 1.5 + 0.25, -1.0 - 1.0 + 2.0 - 0.5, 2.0 + 3.0 + 0.25, -2.0 + 4.0 - 0.5]);
}

#[test]
fn corrupt_or_mismatched_checkpoints_are_errors_not_panics() {
    assert!(matches!(checkpoint::decode(b"garbage"), Err(checkpoint::CheckpointError::Corrupt(_))));
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let net = Mlp::new(&[3, 4, 2], Activation::Relu, Activation::Tanh, Init::PyTorch, &mut rng);
    let mut map = TensorMap::new();
    net.export("actor", &mut map);
    let bytes = checkpoint::encode(&map);
    assert!(checkpoint::decode(&bytes[..bytes.len() - 3]).is_err());
    let mut bigger = Mlp::new(&[3, 5, 2], Activation::Relu, Activation::Tanh, Init::PyTorch, &mut rng);
    let err = bigger.import("actor", &checkpoint::decode(&bytes).unwrap()).unwrap_err();
    assert!(err.to_string().contains("actor.0.weight"), "{err}");
    assert!(bigger.import("critic", &map).is_err());
}

/// `bytes` with the JSON header rewritten by `edit` (the tensor data untouched).
fn with_header(bytes: &[u8], edit: impl FnOnce(&mut serde_json::Value)) -> Vec<u8> {
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let mut header: serde_json::Value = serde_json::from_slice(&bytes[8..8 + n]).unwrap();
    edit(&mut header);
    let mut text = serde_json::to_vec(&header).unwrap();
    text.resize(text.len().div_ceil(8) * 8, b' ');
    [&(text.len() as u64).to_le_bytes()[..], &text, &bytes[8 + n..]].concat()
}

#[test]
fn the_checksum_covers_the_metadata_and_a_removed_checksum_is_refused() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let net = Mlp::new(&[3, 4, 2], Activation::Relu, Activation::Tanh, Init::PyTorch, &mut rng);
    let mut map = TensorMap::new();
    net.export("actor", &mut map);
    let meta: std::collections::BTreeMap<String, String> =
        [("crest.algo", "td3"), ("crest.config", "[run]\nalgo = \"td3\"\n")].iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
    let bytes = checkpoint::encode_with(&map, &meta);
    let (back, m) = checkpoint::decode_with(&bytes).unwrap();
    assert_eq!(back, map);
    assert!(m[checkpoint::CHECKSUM_KEY].starts_with("fnv1a64+meta:"), "{m:?}");
    // The algorithm's name changed in the header: the checksum no longer matches.
    let edited = with_header(&bytes, |h| h["__metadata__"]["crest.algo"] = "ddpg".into());
    let err = checkpoint::decode(&edited).unwrap_err().to_string();
    assert!(err.contains("checksum mismatch") && err.contains("metadata"), "{err}");
    // The checksum removed from a file whose writer writes one.
    let stripped = with_header(&bytes, |h| {
        h["__metadata__"].as_object_mut().unwrap().remove(checkpoint::CHECKSUM_KEY);
    });
    let err = checkpoint::decode(&stripped).unwrap_err().to_string();
    assert!(err.contains("no crest.checksum") && err.contains("altered"), "{err}");
    // A safetensors file of another writer (no crest metadata) needs none.
    let foreign = with_header(&checkpoint::encode(&map), |h| {
        h.as_object_mut().unwrap().remove("__metadata__");
    });
    assert_eq!(checkpoint::decode(&foreign).unwrap(), map);
}

/// Checkpoints written before the checksum covered the metadata (`fnv1a64:` over the tensors
/// only, hashed here by hand as that version did) still load, and a flipped tensor byte in
/// one is still refused.
#[test]
fn checkpoints_with_the_tensor_only_checksum_still_load_and_are_still_checked() {
    let mut map = TensorMap::new();
    map.insert("w".into(), crest_nn::checkpoint::Tensor::f32(vec![2], vec![1.0, -2.0]));
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let le: Vec<u8> = [1.0f32, -2.0].iter().flat_map(|v| v.to_le_bytes()).collect();
    for b in [&b"w"[..], &2u64.to_le_bytes(), &le].concat() {
        h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
    }
    let meta = [("crest.config".to_string(), "x".to_string())].into_iter().collect();
    let old = with_header(&checkpoint::encode_with(&map, &meta), |hd| {
        hd["__metadata__"][checkpoint::CHECKSUM_KEY] = format!("fnv1a64:{h:016x}").into();
    });
    assert_eq!(checkpoint::decode(&old).unwrap(), map);
    let mut flipped = old.clone();
    *flipped.last_mut().unwrap() ^= 1;
    assert!(checkpoint::decode(&flipped).unwrap_err().to_string().contains("checksum mismatch"));
}
