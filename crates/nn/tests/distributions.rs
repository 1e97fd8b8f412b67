//! The Gaussian and tanh-squashed Gaussian distributions: values against closed forms,
//! every gradient against central finite differences (computed in f64 from f32 outputs).

// Finite differences perturb inputs by index; index loops read best here.
#![allow(clippy::needless_range_loop)]

use crest_nn::distributions::{self as dist, LOG_SQRT_2PI, SQUASH_EPS};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const H: f32 = 2e-3;

fn assert_close(analytic: f32, numeric: f64, what: &str) {
    let (a, n) = (analytic as f64, numeric);
    let tol = 2e-3 + 1e-2 * a.abs().max(n.abs());
    assert!((a - n).abs() <= tol, "{what}: analytic {a} vs numeric {n}");
}

fn random(rng: &mut ChaCha8Rng, n: usize, lo: f32, hi: f32) -> Vec<f32> {
    (0..n).map(|_| rng.random_range(lo..hi)).collect()
}

fn dot(a: &[f32], b: &[f32]) -> f64 {
    a.iter().zip(b).map(|(x, y)| *x as f64 * *y as f64).sum()
}

/// Central difference of `f` in coordinate `i` of `v`.
fn central(v: &[f32], i: usize, f: &dyn Fn(&[f32]) -> f64) -> f64 {
    let mut p = v.to_vec();
    p[i] = v[i] + H;
    let up = f(&p);
    p[i] = v[i] - H;
    let down = f(&p);
    (up - down) / (2.0 * (H as f64))
}

#[test]
fn gaussian_log_prob_and_entropy_match_closed_forms() {
    // One row, d = 2: N(x; μ, σ) summed by hand.
    let (x, mu, ls) = ([0.3f32, -1.0], [0.1f32, 0.5], [0.2f32, -0.7]);
    let mut lp = [0.0f32];
    dist::gaussian_log_prob(&x, &mu, &ls, &mut lp);
    let want: f64 = (0..2)
        .map(|j| {
            let s = (ls[j] as f64).exp();
            let z = (x[j] - mu[j]) as f64 / s;
            -0.5 * z * z - s.ln() - 0.5 * (2.0 * std::f64::consts::PI).ln()
        })
        .sum();
    assert!((lp[0] as f64 - want).abs() < 1e-5, "{} vs {want}", lp[0]);
    let mut ent = [0.0f32];
    dist::gaussian_entropy(&ls, &mut ent);
    let want_ent: f64 = ls.iter().map(|&l| 0.5 * (2.0 * std::f64::consts::PI * std::f64::consts::E).ln() + l as f64).sum();
    assert!((ent[0] as f64 - want_ent).abs() < 1e-5);
    assert!((LOG_SQRT_2PI as f64 - 0.5 * (2.0 * std::f64::consts::PI).ln()).abs() < 1e-7);
}

#[test]
fn gaussian_log_prob_gradients_match_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let (n, d) = (4, 3);
    let x = random(&mut rng, n * d, -2.0, 2.0);
    let mu = random(&mut rng, n * d, -1.0, 1.0);
    let ls = random(&mut rng, n * d, -1.0, 0.5);
    let c = random(&mut rng, n, -1.0, 1.0);
    // L = Σ_b c_b logp_b.
    let loss = |x: &[f32], mu: &[f32], ls: &[f32]| -> f64 {
        let mut lp = vec![0.0; n];
        dist::gaussian_log_prob(x, mu, ls, &mut lp);
        dot(&lp, &c)
    };
    let (mut dmu, mut dls) = (vec![0.0; n * d], vec![0.0; n * d]);
    dist::gaussian_log_prob_backward(&x, &mu, &ls, &c, &mut dmu, &mut dls);
    for i in 0..n * d {
        assert_close(dmu[i], central(&mu, i, &|m| loss(&x, m, &ls)), &format!("d mean {i}"));
        assert_close(dls[i], central(&ls, i, &|l| loss(&x, &mu, l)), &format!("d log_std {i}"));
    }
}

#[test]
fn gaussian_entropy_gradient_matches_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let (n, d) = (3, 2);
    let ls = random(&mut rng, n * d, -2.0, 1.0);
    let c = random(&mut rng, n, -1.0, 1.0);
    let loss = |ls: &[f32]| -> f64 {
        let mut e = vec![0.0; n];
        dist::gaussian_entropy(ls, &mut e);
        dot(&e, &c)
    };
    let mut dls = vec![0.0; n * d];
    dist::gaussian_entropy_backward(&c, &mut dls);
    for i in 0..n * d {
        assert_close(dls[i], central(&ls, i, &loss), &format!("d log_std {i}"));
    }
}

#[test]
fn squashed_log_prob_is_the_gaussian_density_minus_the_tanh_log_det() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (n, d) = (5, 2);
    let mu = random(&mut rng, n * d, -1.5, 1.5);
    let ls = random(&mut rng, n * d, -1.0, 0.5);
    let eps = random(&mut rng, n * d, -2.0, 2.0);
    let (mut a, mut lp) = (vec![0.0; n * d], vec![0.0; n]);
    dist::squashed_sample(&mu, &ls, &eps, &mut a, &mut lp);
    let u: Vec<f32> = (0..n * d).map(|k| mu[k] + ls[k].exp() * eps[k]).collect();
    let mut gauss = vec![0.0; n];
    dist::gaussian_log_prob(&u, &mu, &ls, &mut gauss);
    for b in 0..n {
        let log_det: f32 = (0..d).map(|j| (1.0 - u[b * d + j].tanh().powi(2) + SQUASH_EPS).ln()).sum();
        assert!((lp[b] - (gauss[b] - log_det)).abs() < 1e-4, "row {b}: {} vs {}", lp[b], gauss[b] - log_det);
        for j in 0..d {
            assert!((a[b * d + j] - u[b * d + j].tanh()).abs() < 1e-6);
        }
    }
}

/// In one dimension the squashed density integrates to 1 over (−1, 1) (up to the 1e-6 in the log-det).
#[test]
fn squashed_density_integrates_to_one() {
    let (mu, ls) = (0.4f32, -0.3f32);
    let sigma = ls.exp();
    let steps = 20_000;
    let mut total = 0.0f64;
    for i in 0..steps {
        let a = -1.0 + (i as f64 + 0.5) * 2.0 / steps as f64;
        let eps = ((a.atanh() as f32) - mu) / sigma;
        let (mut act, mut lp) = ([0.0f32], [0.0f32]);
        dist::squashed_sample(&[mu], &[ls], &[eps], &mut act, &mut lp);
        total += (lp[0] as f64).exp() * 2.0 / steps as f64;
    }
    assert!((total - 1.0).abs() < 2e-3, "integral {total}");
}

/// `L = Σ c ⊙ action + Σ_b k_b logp_b` through the reparameterised sample, for three (c, k) mixes:
/// the action alone, the log-prob alone (which isolates the log-det term) and both.
#[test]
fn squashed_gradients_match_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let (n, d) = (4, 3);
    let mu = random(&mut rng, n * d, -1.2, 1.2);
    let ls = random(&mut rng, n * d, -1.5, 0.3);
    let eps = random(&mut rng, n * d, -1.5, 1.5);
    let c_full = random(&mut rng, n * d, -1.0, 1.0);
    let k_full = random(&mut rng, n, -1.0, 1.0);
    for (use_c, use_k) in [(true, false), (false, true), (true, true)] {
        let c: Vec<f32> = c_full.iter().map(|&v| if use_c { v } else { 0.0 }).collect();
        let k: Vec<f32> = k_full.iter().map(|&v| if use_k { v } else { 0.0 }).collect();
        let loss = |mu: &[f32], ls: &[f32]| -> f64 {
            let (mut a, mut lp) = (vec![0.0; n * d], vec![0.0; n]);
            dist::squashed_sample(mu, ls, &eps, &mut a, &mut lp);
            dot(&a, &c) + dot(&lp, &k)
        };
        let (mut a, mut lp) = (vec![0.0; n * d], vec![0.0; n]);
        dist::squashed_sample(&mu, &ls, &eps, &mut a, &mut lp);
        let (mut dmu, mut dls) = (vec![0.0; n * d], vec![0.0; n * d]);
        dist::squashed_backward(&ls, &eps, &a, &c, &k, &mut dmu, &mut dls);
        for i in 0..n * d {
            let what = format!("({use_c}, {use_k}) coordinate {i}");
            assert_close(dmu[i], central(&mu, i, &|m| loss(m, &ls)), &format!("d mean {what}"));
            assert_close(dls[i], central(&ls, i, &|l| loss(&mu, l)), &format!("d log_std {what}"));
        }
    }
}

/// The log-det term alone, `−Σ log(1 − tanh²(u) + 1e-6)`, where it bends hardest (|u| up to 3).
#[test]
fn tanh_log_det_gradient_matches_finite_differences() {
    let (n, d) = (1, 7);
    let mu: Vec<f32> = vec![-3.0, -2.0, -0.7, 0.0, 0.4, 1.6, 3.0];
    let ls = vec![-1.0f32; n * d];
    let eps = vec![0.0f32; n * d]; // u = μ, and the Gaussian part of logp does not move with μ.
    let loss = |mu: &[f32]| -> f64 {
        let (mut a, mut lp) = (vec![0.0; n * d], vec![0.0; n]);
        dist::squashed_sample(mu, &ls, &eps, &mut a, &mut lp);
        lp[0] as f64
    };
    let (mut a, mut lp) = (vec![0.0; n * d], vec![0.0; n]);
    dist::squashed_sample(&mu, &ls, &eps, &mut a, &mut lp);
    let (mut dmu, mut dls) = (vec![0.0; n * d], vec![0.0; n * d]);
    dist::squashed_backward(&ls, &eps, &a, &vec![0.0; n * d], &[1.0], &mut dmu, &mut dls);
    for i in 0..d {
        // d/du −log(1 − tanh²u) = 2 tanh u, up to the 1e-6.
        assert!((dmu[i] - 2.0 * mu[i].tanh()).abs() < 1e-3, "closed form at u = {}", mu[i]);
        assert_close(dmu[i], central(&mu, i, &loss), &format!("log-det at u = {}", mu[i]));
        assert_eq!(dls[i], -1.0, "with ε = 0 only the −log σ term moves with log σ");
    }
}

#[test]
fn bounded_log_std_gradient_matches_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let raw = random(&mut rng, 8, -2.5, 2.5);
    let c = random(&mut rng, 8, -1.0, 1.0);
    let (lo, hi) = (-5.0f32, 2.0f32);
    let loss = |raw: &[f32]| -> f64 {
        let mut l = vec![0.0; raw.len()];
        dist::bounded_log_std(raw, lo, hi, &mut l);
        dot(&l, &c)
    };
    let mut l = vec![0.0; 8];
    dist::bounded_log_std(&raw, lo, hi, &mut l);
    assert!(l.iter().all(|&v| (lo..=hi).contains(&v)));
    let mut g = c.clone();
    dist::bounded_log_std_backward(&l, lo, hi, &mut g);
    for i in 0..8 {
        assert_close(g[i], central(&raw, i, &loss), &format!("raw {i}"));
    }
}

#[test]
fn empty_batches_are_fine_and_mismatched_shapes_are_refused() {
    let mut none: [f32; 0] = [];
    dist::gaussian_log_prob(&[], &[], &[], &mut none);
    dist::squashed_sample(&[], &[], &[], &mut [], &mut none);
    let r = std::panic::catch_unwind(|| {
        let mut lp = [0.0f32; 2];
        dist::gaussian_log_prob(&[0.0; 3], &[0.0; 3], &[0.0; 3], &mut lp);
    });
    assert!(r.is_err(), "3 coordinates cannot form 2 rows");
}
