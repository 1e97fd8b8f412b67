//! The product FLOPs of one update, counted by `crest_nn::matmul::flops`, against a count by
//! hand of the products the update needs: the floor `bench update` divides by the sgemm peak.

use crest_algo::algo::{Ddpg, DdpgConfig};
use crest_algo::buffer::Batch;
use crest_algo::{Agent, rng_stream};
use crest_env::BoxSpace;
use rand::Rng;

/// Lillicrap et al. (2016), Algorithm 1: the target actor and critic on s′, the critic's
/// forward and backward on (s, a), then the actor's loss −Q(s, μ(s)) back through the critic
/// to the action only (no critic weight gradients, no gradient for the observation columns of
/// its first layer) and through the actor (no gradient for its input).
#[test]
fn a_ddpg_update_performs_exactly_the_products_it_needs() {
    let (o, a, h, b) = (259usize, 2usize, 64usize, 32usize);
    let mut rng = rng_stream(0, 0);
    let cfg = DdpgConfig { hidden: vec![h, h], ..DdpgConfig::default() };
    let mut agent = Ddpg::new(cfg, o, &BoxSpace::uniform(a, -1.0, 1.0), &mut rng);
    let mut r = |k: usize| (0..k).map(|_| rng.random_range(-1.0f32..1.0)).collect::<Vec<f32>>();
    let batch = Batch {
        size: b,
        obs: r(b * o),
        act: r(b * a),
        rew: r(b),
        next_obs: r(b * o),
        done: vec![0.0; b],
        weight: vec![1.0; b],
        index: (0..b).collect(),
    };
    let mut urng = rng_stream(0, 3);
    let f0 = crest_nn::matmul::flops();
    agent.update(&batch, &mut urng);
    let counted = crest_nn::matmul::flops() - f0;
    // Multiply-adds per sample of one pass through each net.
    let c = o + a;
    let actor = o * h + h * h + h * a;
    let critic = c * h + h * h + h;
    let actor_passes = 4 * actor - o * h; // target forward, forward, weight grads, input grads of layers 2–3
    let critic_passes = 6 * critic - 2 * c * h + a * h; // target fwd, fwd, weight grads, input grads; actor step: fwd, input grads to the action
    let expected = 2 * b * (actor_passes + critic_passes);
    assert_eq!(counted, expected as u64, "counted {counted} product FLOPs, expected {expected}");
}
