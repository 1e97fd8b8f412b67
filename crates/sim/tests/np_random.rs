//! issue 16 §1: `crest_sim::np_random::RandomState` against numpy 1.26.4's legacy
//! `RandomState`, 10^5 draws per method and seed (`python/fixtures/np_random_fixtures.py` writes the
//! fixture: an FNV-1a hash of the draws' little-endian bytes and the first 8 values).

use crest_sim::np_random::RandomState;
use serde_json::Value;

const FIXTURE: &str = include_str!("fixtures/np_random.json");

/// A series of draws as numpy stores them: float64 or int64.
enum Draws {
    F(Vec<f64>),
    I(Vec<i64>),
}

fn fnv(bytes: impl Iterator<Item = u8>) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

fn draws(name: &str, rs: &mut RandomState, n: usize, p: &[f64]) -> Draws {
    let f = |rs: &mut RandomState, g: &mut dyn FnMut(&mut RandomState) -> f64| Draws::F((0..n).map(|_| g(rs)).collect());
    let i = |rs: &mut RandomState, g: &mut dyn FnMut(&mut RandomState) -> i64| Draws::I((0..n).map(|_| g(rs)).collect());
    let chunks = |rs: &mut RandomState, g: &mut dyn FnMut(&mut RandomState) -> Vec<usize>| {
        let mut v = Vec::with_capacity(n + 32);
        while v.len() < n {
            v.extend(g(rs).into_iter().map(|x| x as i64));
        }
        v.truncate(n);
        Draws::I(v)
    };
    match name {
        "random_sample" | "rand_scalar" => f(rs, &mut |r| r.random_sample()),
        "uniform_-3_5" => f(rs, &mut |r| r.uniform(-3.0, 5.0)),
        "uniform_scalar_2_7" => f(rs, &mut |r| r.uniform(2.0, 7.0)),
        "randint_0_20" => i(rs, &mut |r| r.randint(0, 20)),
        "randint_scalar_1000_1020" => i(rs, &mut |r| r.randint(1000, 1020)),
        "randint_-7_100000" => i(rs, &mut |r| r.randint(-7, 100_000)),
        "randint_0_2^32" => i(rs, &mut |r| r.randint(0, 1 << 32)),
        "randint_0_2^40" => i(rs, &mut |r| r.randint(0, 1 << 40)),
        "choice_7" => i(rs, &mut |r| r.choice(7) as i64),
        "choice_7_p" | "choice_7_p_array" => i(rs, &mut |r| r.choice_p(p) as i64),
        "choice_30_3_noreplace" => chunks(rs, &mut |r| r.choice_without_replacement(30, 3)),
        "permutation_10" => chunks(rs, &mut |r| r.permutation(10)),
        "shuffle_list_13" => chunks(rs, &mut |r| {
            let mut x: Vec<usize> = (0..13).collect();
            r.shuffle(&mut x);
            x
        }),
        "normal_0_1" => f(rs, &mut |r| r.normal(0.0, 1.0)),
        "normal_scalar_2_0.5" => f(rs, &mut |r| r.normal(2.0, 0.5)),
        "mixed" => {
            let mut v = Vec::with_capacity(n + 5);
            while v.len() < n {
                v.push(rs.randint(0, 5) as f64);
                v.push(rs.normal(0.0, 1.0));
                v.push(rs.uniform(1.0, 2.0));
                v.push(rs.choice_p(p) as f64);
                v.push(rs.random_sample());
            }
            v.truncate(n);
            Draws::F(v)
        }
        other => panic!("the fixture has a series this test does not know: {other}"),
    }
}

#[test]
fn every_method_matches_numpy_for_100k_draws_per_seed() {
    let fx: Value = serde_json::from_str(FIXTURE).unwrap();
    let n = fx["n"].as_u64().unwrap() as usize;
    assert_eq!(n, 100_000);
    let p: Vec<f64> = fx["p"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    let series = fx["series"].as_object().unwrap();
    assert!(series.len() >= 17, "every method is covered");
    for (name, seeds) in series {
        for (seed, want) in seeds.as_object().unwrap() {
            let mut rs = RandomState::new(seed.parse().unwrap());
            let got = draws(name, &mut rs, n, &p);
            let head: Vec<f64> = want["head"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
            let (hash, first) = match &got {
                Draws::F(v) => (fnv(v.iter().flat_map(|x| x.to_le_bytes())), v[..8].to_vec()),
                Draws::I(v) => (fnv(v.iter().flat_map(|x| x.to_le_bytes())), v[..8].iter().map(|&x| x as f64).collect()),
            };
            // serde_json parses decimals to within an ulp (no `float_roundtrip`); the hash is exact.
            let close = first.iter().zip(&head).all(|(a, b)| (a - b).abs() <= 2.0 * f64::EPSILON * b.abs().max(1.0));
            assert!(close, "{name}, seed {seed}: first draws {first:?}, numpy {head:?}");
            assert_eq!(hash, want["fnv"].as_str().unwrap(), "{name}, seed {seed}: the hash of all {n} draws");
        }
    }
}

/// Known values of numpy's documentation and of MT19937's reference output.
#[test]
fn the_generator_is_mt19937_seeded_by_init_genrand() {
    // mt19937ar.c's reference: init_genrand(5489) gives 3499211612 first.
    assert_eq!(RandomState::new(5489).next_u32(), 3_499_211_612);
    // np.random.RandomState(0).random_sample() == 0.5488135039273248
    assert_eq!(RandomState::new(0).random_sample(), 0.548_813_503_927_324_8);
}

/// MetaDrive's `get_np_random(seed)`: the SHA-512-derived key and 10^4 `randint(0, 10000)`
/// draws of the `init_by_array`-seeded generator, against metadrive-simulator 0.4.3.
#[test]
fn metadrive_seeding_matches_get_np_random() {
    let fx: Value = serde_json::from_str(FIXTURE).unwrap();
    let seeds = fx["metadrive"].as_object().unwrap();
    assert!(seeds.len() >= 8);
    for (seed, want) in seeds {
        let seed: u64 = seed.parse().unwrap();
        let key: Vec<u32> = want["key"].as_array().unwrap().iter().map(|x| x.as_u64().unwrap() as u32).collect();
        assert_eq!(crest_sim::np_random::metadrive_key(seed).as_slice(), key.as_slice(), "seed {seed}: key");
        // Twice: the first call seeds the per-thread cache, the second copies from it.
        for mut rs in [RandomState::metadrive(seed), RandomState::metadrive(seed)] {
            let v: Vec<i64> = (0..10_000).map(|_| rs.randint(0, 10_000)).collect();
            let head: Vec<i64> = want["head"].as_array().unwrap().iter().map(|x| x.as_i64().unwrap()).collect();
            assert_eq!(v[..8], head[..], "seed {seed}: first draws");
            assert_eq!(fnv(v.iter().flat_map(|x| x.to_le_bytes())), want["fnv"].as_str().unwrap(), "seed {seed}: all draws");
        }
    }
}

/// `RandomState::metadrive` (a copy from the per-thread cache of seeded states) draws exactly
/// what a newly seeded state draws, also after other seeds took their slots, and a
/// copy drawn from does not change what the next copy draws.
#[test]
fn cached_metadrive_states_draw_as_newly_seeded_ones() {
    let draws = |mut rs: RandomState| -> Vec<u64> { (0..1_500).map(|_| rs.next_u64()).collect() };
    let seeds: Vec<u64> = (0..(crest_sim::np_random::SEEDED_CACHE_LEN as u64 + 300)).map(|k| k * 7_919 + 3).collect();
    for round in 0..2 {
        for (i, &seed) in seeds.iter().enumerate() {
            if i % 97 == 0 || i + 1 == seeds.len() {
                let want = draws(RandomState::metadrive_uncached(seed));
                assert_eq!(draws(RandomState::metadrive(seed)), want, "seed {seed}, round {round}");
                assert_eq!(draws(RandomState::metadrive(seed)), want, "seed {seed}, round {round}, again");
            } else {
                RandomState::metadrive(seed);
            }
        }
    }
}
