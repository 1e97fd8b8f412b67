//! numpy's legacy `RandomState` (MT19937): the generator MetaDrive draws its maps, spawns and
//! traffic from (`metadrive.utils.random_utils.get_np_random`), for seed-exact scenarios.
//!
//! Each method follows numpy 1.26's algorithm draw for draw (`numpy/random/mtrand.pyx`,
//! `_bounded_integers.pyx`, `src/distributions/distributions.c`, `src/legacy/legacy-distributions.c`,
//! `src/mt19937/mt19937.c`); `tests/np_random.rs` compares 10^5 draws per method and seed with
//! numpy's own (fixtures from `python/np_random_fixtures.py`). The code is ours.
//!
//! | method | numpy's algorithm |
//! |---|---|
//! | [`RandomState::new`] | `init_genrand(seed)` (a seed in `[0, 2^32)`) |
//! | [`RandomState::random_sample`] | `(a >> 5, b >> 6)` of two 32-bit outputs → 53-bit double |
//! | [`RandomState::uniform`] | `low + (high − low)·u` |
//! | [`RandomState::randint`] | masked rejection on the closed range `high − 1 − low`: 32-bit outputs when it fits in 32 bits, else 64-bit (`hi << 32 \| lo`) |
//! | [`RandomState::choice_p`] | `searchsorted(cumsum(p)/sum, u, right)` |
//! | [`RandomState::shuffle`] | Fisher–Yates from the end, `random_interval(i)` (masked rejection) |
//! | [`RandomState::normal`] | polar Box–Muller, the second value cached |

/// numpy's `np.random.RandomState`, legacy methods only.
#[derive(Debug, Clone)]
pub struct RandomState {
    mt: [u32; N],
    pos: usize,
    /// The polar method's second value, returned by the next `normal`.
    gauss: Option<f64>,
}

const N: usize = 624;
const M: usize = 397;

impl RandomState {
    /// `np.random.RandomState(seed)` for an integer seed (numpy takes `[0, 2^32)`; larger seeds
    /// are refused there, so only the low 32 bits are meaningful here).
    pub fn new(seed: u32) -> Self {
        let mut mt = [0u32; N];
        mt[0] = seed;
        for i in 1..N {
            mt[i] = 1_812_433_253u32.wrapping_mul(mt[i - 1] ^ (mt[i - 1] >> 30)).wrapping_add(i as u32);
        }
        RandomState { mt, pos: N, gauss: None }
    }

    fn twist(&mut self) {
        const UPPER: u32 = 0x8000_0000;
        const LOWER: u32 = 0x7fff_ffff;
        const MATRIX_A: u32 = 0x9908_b0df;
        for i in 0..N {
            let y = (self.mt[i] & UPPER) | (self.mt[(i + 1) % N] & LOWER);
            let mag = if y & 1 == 1 { MATRIX_A } else { 0 };
            self.mt[i] = self.mt[(i + M) % N] ^ (y >> 1) ^ mag;
        }
        self.pos = 0;
    }

    /// The next 32-bit output (`genrand_int32`, tempered).
    pub fn next_u32(&mut self) -> u32 {
        if self.pos >= N {
            self.twist();
        }
        let mut y = self.mt[self.pos];
        self.pos += 1;
        y ^= y >> 11;
        y ^= (y << 7) & 0x9d2c_5680;
        y ^= (y << 15) & 0xefc6_0000;
        y ^ (y >> 18)
    }

    /// Two 32-bit outputs as one 64-bit value, the first high (numpy's `mt19937_next64`).
    pub fn next_u64(&mut self) -> u64 {
        let hi = self.next_u32() as u64;
        (hi << 32) | self.next_u32() as u64
    }

    /// `random_sample()` / `rand()` / `random()`: a double in `[0, 1)` with 53 random bits.
    pub fn random_sample(&mut self) -> f64 {
        let a = (self.next_u32() >> 5) as f64;
        let b = (self.next_u32() >> 6) as f64;
        (a * 67_108_864.0 + b) / 9_007_199_254_740_992.0
    }

    /// `uniform(low, high)`.
    pub fn uniform(&mut self, low: f64, high: f64) -> f64 {
        low + (high - low) * self.random_sample()
    }

    /// `randint(low, high)`: an integer in `[low, high)` (numpy's default `int64`); `low` when
    /// `high <= low + 1` (numpy raises for `high <= low`; callers check).
    pub fn randint(&mut self, low: i64, high: i64) -> i64 {
        let rng = (high.wrapping_sub(low) as u64).wrapping_sub(1);
        if high <= low || rng == 0 {
            return low;
        }
        low.wrapping_add(self.bounded(rng) as i64)
    }

    /// A value in `[0, rng]` by numpy's masked rejection (`random_bounded_uint64_fill`).
    fn bounded(&mut self, rng: u64) -> u64 {
        if rng <= 0xffff_ffff {
            if rng == 0xffff_ffff {
                return self.next_u32() as u64;
            }
            let mask = mask_of(rng) as u32;
            loop {
                let v = self.next_u32() & mask;
                if v as u64 <= rng {
                    return v as u64;
                }
            }
        }
        if rng == u64::MAX {
            return self.next_u64();
        }
        let mask = mask_of(rng);
        loop {
            let v = self.next_u64() & mask;
            if v <= rng {
                return v;
            }
        }
    }

    /// numpy's `random_interval(max)`: a value in `[0, max]` by masked rejection (what
    /// `shuffle` and `permutation` draw).
    pub fn interval(&mut self, max: u64) -> u64 {
        if max == 0 {
            return 0;
        }
        let mask = mask_of(max);
        if max <= 0xffff_ffff {
            loop {
                let v = (self.next_u32() as u64) & mask;
                if v <= max {
                    return v;
                }
            }
        }
        loop {
            let v = self.next_u64() & mask;
            if v <= max {
                return v;
            }
        }
    }

    /// `choice(n)`: an index in `[0, n)`, uniform (`randint(0, n)`).
    pub fn choice(&mut self, n: usize) -> usize {
        self.randint(0, n as i64) as usize
    }

    /// `choice(len(p), p=p)`: an index drawn with probabilities `p` (normalised by their sum,
    /// as numpy's `cdf /= cdf[-1]`); `p` must be non-empty.
    pub fn choice_p(&mut self, p: &[f64]) -> usize {
        let u = self.random_sample();
        let mut cdf = Vec::with_capacity(p.len());
        let mut acc = 0.0;
        for &x in p {
            acc += x;
            cdf.push(acc);
        }
        let last = *cdf.last().expect("choice_p of an empty p");
        // searchsorted(side='right'): the first index whose cdf exceeds u.
        cdf.iter().position(|&c| c / last > u).unwrap_or(p.len() - 1)
    }

    /// `choice(n, k, replace=False)`: the first `k` of `permutation(n)`.
    pub fn choice_without_replacement(&mut self, n: usize, k: usize) -> Vec<usize> {
        let mut p = self.permutation(n);
        p.truncate(k);
        p
    }

    /// `shuffle(x)` of a list or 1-d array: from the end, swap `x[i]` with `x[interval(i)]`.
    pub fn shuffle<T>(&mut self, x: &mut [T]) {
        for i in (1..x.len()).rev() {
            let j = self.interval(i as u64) as usize;
            x.swap(i, j);
        }
    }

    /// `permutation(n)`: `arange(n)` shuffled.
    pub fn permutation(&mut self, n: usize) -> Vec<usize> {
        let mut v: Vec<usize> = (0..n).collect();
        self.shuffle(&mut v);
        v
    }

    /// `normal(loc, scale)` (`legacy_gauss`: the polar method, its second value cached).
    pub fn normal(&mut self, loc: f64, scale: f64) -> f64 {
        loc + scale * self.gauss()
    }

    fn gauss(&mut self) -> f64 {
        if let Some(g) = self.gauss.take() {
            return g;
        }
        loop {
            let x1 = 2.0 * self.random_sample() - 1.0;
            let x2 = 2.0 * self.random_sample() - 1.0;
            let r2 = x1 * x1 + x2 * x2;
            if r2 < 1.0 && r2 != 0.0 {
                let f = (-2.0 * r2.ln() / r2).sqrt();
                self.gauss = Some(f * x1);
                return f * x2;
            }
        }
    }
}

/// The smallest `2^k − 1 >= v`.
fn mask_of(v: u64) -> u64 {
    let mut m = v;
    m |= m >> 1;
    m |= m >> 2;
    m |= m >> 4;
    m |= m >> 8;
    m |= m >> 16;
    m |= m >> 32;
    m
}
