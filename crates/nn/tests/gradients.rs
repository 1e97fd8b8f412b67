//! Every analytic gradient of the engine against central finite differences.

// Finite differences perturb parameters by index; index loops read best here.
#![allow(clippy::needless_range_loop)]

use crest_nn::{Activation, Init, Mlp, MlpCache, loss, per_sample};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const EPS: f32 = 2e-3;

fn assert_close(analytic: f32, numeric: f32, what: &str) {
    let tol = 2e-3 + 2e-2 * analytic.abs().max(numeric.abs());
    assert!((analytic - numeric).abs() <= tol, "{what}: analytic {analytic} vs numeric {numeric}");
}

fn random(rng: &mut ChaCha8Rng, n: usize) -> Vec<f32> {
    (0..n).map(|_| rng.random_range(-1.0..1.0)).collect()
}

/// `L = Σ c ⊙ f(x)`: a generic scalar loss whose ∂L/∂out is `c`.
fn dot_loss(net: &Mlp, x: &[f32], batch: usize, c: &[f32]) -> f32 {
    let mut cache = MlpCache::new(net, batch);
    net.forward(x, batch, &mut cache).iter().zip(c).map(|(a, b)| a * b).sum()
}

fn check_mlp(hidden: Activation, out: Activation, seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (batch, sizes) = (5, [4, 7, 6, 3]);
    let mut net = Mlp::new(&sizes, hidden, out, Init::PyTorch, &mut rng);
    let x = random(&mut rng, batch * 4);
    let c = random(&mut rng, batch * 3);

    let mut cache = MlpCache::new(&net, batch);
    net.forward(&x, batch, &mut cache);
    let mut grads = vec![0.0; net.num_params()];
    let mut dx = vec![0.0; x.len()];
    net.backward(&mut cache, &c, Some(&mut grads), Some(&mut dx));

    let base = dot_loss(&net, &x, batch, &c);
    let mut kinks = 0;
    for i in 0..net.num_params() {
        let p = net.params[i];
        net.params[i] = p + EPS;
        let up = dot_loss(&net, &x, batch, &c);
        net.params[i] = p - EPS;
        let down = dot_loss(&net, &x, batch, &c);
        net.params[i] = p;
        // A ReLU kink within ±EPS makes the one-sided slopes disagree; central differences
        // are meaningless there, so such coordinates are counted and skipped.
        if ((up - base) - (base - down)).abs() > 1e-2 * EPS {
            kinks += 1;
            continue;
        }
        assert_close(grads[i], (up - down) / (2.0 * EPS), &format!("param {i} ({hidden:?}/{out:?})"));
    }
    assert!(kinks * 20 <= net.num_params(), "{kinks} of {} coordinates sit on kinks", net.num_params());
    for i in 0..x.len() {
        let mut xp = x.clone();
        xp[i] += EPS;
        let up = dot_loss(&net, &xp, batch, &c);
        xp[i] -= 2.0 * EPS;
        let down = dot_loss(&net, &xp, batch, &c);
        assert_close(dx[i], (up - down) / (2.0 * EPS), &format!("input {i}"));
    }
}

#[test]
fn mlp_backward_matches_finite_differences() {
    check_mlp(Activation::Tanh, Activation::Identity, 3);
    for seed in [10, 11, 12, 13] {
        check_mlp(Activation::Relu, Activation::Identity, seed);
    }
    check_mlp(Activation::Relu, Activation::Tanh, 2);
    check_mlp(Activation::Tanh, Activation::Identity, 3);
    check_mlp(Activation::Tanh, Activation::Relu, 4);
}

#[test]
fn weighted_mse_gradient_matches_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let pred = random(&mut rng, 6);
    let target = random(&mut rng, 6);
    let weight: Vec<f32> = (0..6).map(|_| rng.random_range(0.0..3.0)).collect();
    let mut d = vec![0.0; 6];
    let l = loss::weighted_mse(&pred, &target, &weight, &mut d);
    let direct: f32 = pred.iter().zip(&target).zip(&weight).map(|((p, t), w)| w * (p - t) * (p - t)).sum::<f32>() / 6.0;
    assert!((l - direct).abs() < 1e-6);
    let mut scratch = vec![0.0; 6];
    for i in 0..6 {
        let mut p = pred.clone();
        p[i] += EPS;
        let up = loss::weighted_mse(&p, &target, &weight, &mut scratch);
        p[i] -= 2.0 * EPS;
        let down = loss::weighted_mse(&p, &target, &weight, &mut scratch);
        assert_close(d[i], (up - down) / (2.0 * EPS), "mse");
    }
}

/// The DDPG actor loss `−mean_b w_b Q(s_b, m·tanh(π(s_b)))`, differentiated through the critic
/// into the actor's parameters, as the algorithms do it.
#[test]
fn deterministic_policy_gradient_through_the_critic_matches_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let (batch, obs, act, scale) = (4, 3, 2, 2.0f32);
    let mut actor = Mlp::new(&[obs, 8, act], Activation::Relu, Activation::Tanh, Init::PyTorch, &mut rng);
    let critic = Mlp::new(&[obs + act, 8, 1], Activation::Relu, Activation::Identity, Init::PyTorch, &mut rng);
    let s = random(&mut rng, batch * obs);
    let w: Vec<f32> = (0..batch).map(|_| rng.random_range(0.5..2.0)).collect();

    let actor_loss = |actor: &Mlp, grads: Option<&mut Vec<f32>>| -> f32 {
        let mut ac = MlpCache::new(actor, batch);
        let a = actor.forward(&s, batch, &mut ac).to_vec();
        let mut x = Vec::new();
        for b in 0..batch {
            x.extend_from_slice(&s[b * obs..(b + 1) * obs]);
            x.extend(a[b * act..(b + 1) * act].iter().map(|v| scale * v));
        }
        let mut cc = MlpCache::new(&critic, batch);
        let q = critic.forward(&x, batch, &mut cc).to_vec();
        let mut dq = vec![0.0; batch];
        let l = loss::weighted_neg_mean(&q, &w, &mut dq);
        if let Some(g) = grads {
            let mut dx = vec![0.0; batch * (obs + act)];
            critic.backward(&mut cc, &dq, None, Some(&mut dx));
            let da: Vec<f32> = (0..batch)
                .flat_map(|b| dx[b * (obs + act) + obs..(b + 1) * (obs + act)].iter().map(|v| v * scale).collect::<Vec<_>>())
                .collect();
            actor.backward(&mut ac, &da, Some(g), None);
        }
        l
    };
    let mut g = vec![0.0; actor.num_params()];
    actor_loss(&actor, Some(&mut g));
    for i in 0..actor.num_params() {
        let p = actor.params[i];
        actor.params[i] = p + EPS;
        let up = actor_loss(&actor, None);
        actor.params[i] = p - EPS;
        let down = actor_loss(&actor, None);
        actor.params[i] = p;
        assert_close(g[i], (up - down) / (2.0 * EPS), &format!("actor param {i}"));
    }
}

/// Per-sample last-layer gradients against finite differences of each sample's own loss.
#[test]
fn per_sample_last_layer_gradients_match_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let batch = 3;
    let mut net = Mlp::new(&[4, 6, 2], Activation::Relu, Activation::Identity, Init::PyTorch, &mut rng);
    let x = random(&mut rng, batch * 4);
    let y = random(&mut rng, batch * 2);
    // Per-sample loss ℓ_b = Σ_j (f(x_b)_j − y_bj)², δ_b = 2 (f(x_b) − y_b).
    let mut cache = MlpCache::new(&net, batch);
    let out = net.forward(&x, batch, &mut cache).to_vec();
    let delta: Vec<f32> = out.iter().zip(&y).map(|(o, t)| 2.0 * (o - t)).collect();
    let width = 2 * (6 + 1);
    let mut emb = vec![0.0; batch * width];
    per_sample::last_layer_grads(cache.last_hidden(), &delta, batch, &mut emb);

    let last = net.layers()[1];
    let sample_loss = |net: &Mlp, b: usize| -> f32 {
        let mut c = MlpCache::new(net, 1);
        let o = net.forward(&x[b * 4..(b + 1) * 4], 1, &mut c);
        o.iter().zip(&y[b * 2..(b + 1) * 2]).map(|(o, t)| (o - t) * (o - t)).sum()
    };
    for b in 0..batch {
        // Weights (PyTorch's [out × hidden] order; `params` holds them [hidden × out]) then
        // biases of the last layer, in the embedding's order.
        let weights = (0..last.out).flat_map(|j| (0..last.inp).map(move |h| last.w + h * last.out + j));
        let idx: Vec<usize> = weights.chain(last.b..last.b + last.out).collect();
        for (k, &i) in idx.iter().enumerate() {
            let p = net.params[i];
            net.params[i] = p + EPS;
            let up = sample_loss(&net, b);
            net.params[i] = p - EPS;
            let down = sample_loss(&net, b);
            net.params[i] = p;
            assert_close(emb[b * width + k], (up - down) / (2.0 * EPS), &format!("sample {b} coord {k}"));
        }
    }
}
