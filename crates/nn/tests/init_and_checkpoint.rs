//! Initialisation statistics and checkpoint round trips.

use crest_nn::{Activation, Adam, AdamConfig, Init, Mlp, TensorMap, checkpoint};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn pytorch_default_init_is_uniform_within_one_over_sqrt_fan_in() {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let net = Mlp::new(&[100, 50, 1], Activation::Relu, Activation::Identity, Init::PyTorch, &mut rng);
    let s = net.layers()[0];
    let w = &net.params[s.w..s.b];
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
    let s = net.layers()[0]; // 4 x 8: rows orthogonal
    let w = &net.params[s.w..s.b];
    for i in 0..4 {
        for j in 0..4 {
            let d: f32 = (0..8).map(|k| w[i * 8 + k] * w[j * 8 + k]).sum();
            let want = if i == j { 4.0 } else { 0.0 };
            assert!((d - want).abs() < 1e-4, "({i},{j}) = {d}");
        }
    }
    let s = net.layers()[1]; // 16 x 4: columns orthonormal
    let w = &net.params[s.w..s.b];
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
    for (s, want) in net.layers().iter().zip([1.0f32, 0.01]) {
        for row in net.params[s.w..s.b].chunks(s.inp) {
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
