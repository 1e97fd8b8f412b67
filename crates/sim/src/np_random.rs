//! numpy's legacy `RandomState` (MT19937): the generator MetaDrive draws its maps, spawns and
//! traffic from (`metadrive.utils.random_utils.get_np_random`), for seed-exact scenarios.
//!
//! Each method follows numpy 1.26's algorithm draw for draw (`numpy/random/mtrand.pyx`,
//! `_bounded_integers.pyx`, `src/distributions/distributions.c`, `src/legacy/legacy-distributions.c`,
//! `src/mt19937/mt19937.c`); `tests/np_random.rs` compares 10^5 draws per method and seed with
//! numpy's own (fixtures from `python/fixtures/np_random_fixtures.py`). The code is ours.
//!
//! | method | numpy's algorithm |
//! |---|---|
//! | [`RandomState::new`] | `init_genrand(seed)` (a seed in `[0, 2^32)`) |
//! | [`RandomState::from_key`] | `init_by_array(key)` (`RandomState().seed([k0, k1, …])`) |
//! | [`RandomState::metadrive`] | MetaDrive's `get_np_random(seed)`: the key is the first 8 bytes of `sha512(str(seed mod 2^64))` as little-endian 32-bit words, trailing zero words dropped |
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
/// Slots of [`RandomState::metadrive`]'s per-thread cache [count] (2.5 KB each).
pub const SEEDED_CACHE_LEN: usize = 1 << SEEDED_CACHE_BITS;
const SEEDED_CACHE_BITS: u32 = 11;

thread_local! {
    static SEEDED: std::cell::RefCell<Vec<Option<(u64, RandomState)>>> = const { std::cell::RefCell::new(Vec::new()) };
}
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

    /// `RandomState().seed(key)` for a list of 32-bit words (`init_by_array`); `key` must not be empty.
    pub fn from_key(key: &[u32]) -> Self {
        let mut rs = Self::new(19_650_218);
        let mt = &mut rs.mt;
        let (mut i, mut j) = (1usize, 0usize);
        for _ in 0..N.max(key.len()) {
            let prev = mt[i - 1] ^ (mt[i - 1] >> 30);
            mt[i] = (mt[i] ^ prev.wrapping_mul(1_664_525)).wrapping_add(key[j]).wrapping_add(j as u32);
            i += 1;
            j += 1;
            if i >= N {
                mt[0] = mt[N - 1];
                i = 1;
            }
            if j >= key.len() {
                j = 0;
            }
        }
        for _ in 0..N - 1 {
            let prev = mt[i - 1] ^ (mt[i - 1] >> 30);
            mt[i] = (mt[i] ^ prev.wrapping_mul(1_566_083_941)).wrapping_sub(i as u32);
            i += 1;
            if i >= N {
                mt[0] = mt[N - 1];
                i = 1;
            }
        }
        mt[0] = 0x8000_0000;
        rs
    }

    /// MetaDrive's `get_np_random(seed)` (`metadrive/utils/random_utils.py`), which seeds every
    /// manager and the map generator of a scenario, and each traffic car's streams.
    ///
    /// A reset seeds dozens of these, and the same seeds come back whenever a scenario does, so
    /// seeded states are kept in a per-thread cache of [`SEEDED_CACHE_LEN`] slots (direct
    /// mapped: a seed replaces what its slot held; allocated once, at a thread's first call),
    /// already twisted: a copy draws exactly what a freshly seeded state draws
    /// (`tests/np_random.rs`), at the cost of a 2.5 KB copy instead of seeding and twisting.
    pub fn metadrive(seed: u64) -> Self {
        SEEDED.with_borrow_mut(|cache| {
            if cache.is_empty() {
                *cache = vec![None; SEEDED_CACHE_LEN];
            }
            let slot = &mut cache[(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) >> (64 - SEEDED_CACHE_BITS)) as usize];
            match slot {
                Some((s, state)) if *s == seed => state.clone(),
                _ => slot.insert((seed, Self::metadrive_uncached(seed).twisted())).1.clone(),
            }
        })
    }

    /// [`RandomState::metadrive`] without the cache: seeds a new state.
    pub fn metadrive_uncached(seed: u64) -> Self {
        Self::from_key(metadrive_key(seed).as_slice())
    }

    /// The same stream with its first block of outputs generated (what the first draw does).
    fn twisted(mut self) -> Self {
        if self.pos >= N {
            self.twist();
        }
        self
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
        assert!(!p.is_empty(), "choice_p of an empty p");
        let u = self.random_sample();
        // cumsum(p) / cumsum(p)[-1], summed in the same order twice instead of stored.
        let last: f64 = p.iter().fold(0.0, |acc, &x| acc + x);
        let mut acc = 0.0;
        // searchsorted(side='right'): the first index whose cdf exceeds u.
        p.iter()
            .position(|&x| {
                acc += x;
                acc / last > u
            })
            .unwrap_or(p.len() - 1)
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

/// The `init_by_array` key MetaDrive derives from a seed: `_int_list_from_bigint(hash_seed(seed))`,
/// one or two 32-bit words. Allocation-free (traffic seeds streams during a step).
pub fn metadrive_key(seed: u64) -> MetaDriveKey {
    // The decimal digits of the seed, as `str(seed)`.
    let (mut digits, mut n, mut x) = ([0u8; 20], 0usize, seed);
    loop {
        digits[19 - n] = b'0' + (x % 10) as u8;
        n += 1;
        x /= 10;
        if x == 0 {
            break;
        }
    }
    let h = sha512(&digits[20 - n..]);
    let lo = u32::from_le_bytes([h[0], h[1], h[2], h[3]]);
    let hi = u32::from_le_bytes([h[4], h[5], h[6], h[7]]);
    MetaDriveKey { words: [lo, hi], len: if hi == 0 { 1 } else { 2 } }
}

/// A key of [`metadrive_key`]: its words, trailing zero word dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MetaDriveKey {
    words: [u32; 2],
    len: usize,
}

impl MetaDriveKey {
    /// The key's words.
    pub fn as_slice(&self) -> &[u32] {
        &self.words[..self.len]
    }
}

/// SHA-512 (FIPS 180-4) of `data` (at most 111 bytes: one block): only for [`metadrive_key`],
/// which needs 8 bytes of it.
fn sha512(data: &[u8]) -> [u8; 64] {
    const K: [u64; 80] = [
        0x428a2f98d728ae22,
        0x7137449123ef65cd,
        0xb5c0fbcfec4d3b2f,
        0xe9b5dba58189dbbc,
        0x3956c25bf348b538,
        0x59f111f1b605d019,
        0x923f82a4af194f9b,
        0xab1c5ed5da6d8118,
        0xd807aa98a3030242,
        0x12835b0145706fbe,
        0x243185be4ee4b28c,
        0x550c7dc3d5ffb4e2,
        0x72be5d74f27b896f,
        0x80deb1fe3b1696b1,
        0x9bdc06a725c71235,
        0xc19bf174cf692694,
        0xe49b69c19ef14ad2,
        0xefbe4786384f25e3,
        0x0fc19dc68b8cd5b5,
        0x240ca1cc77ac9c65,
        0x2de92c6f592b0275,
        0x4a7484aa6ea6e483,
        0x5cb0a9dcbd41fbd4,
        0x76f988da831153b5,
        0x983e5152ee66dfab,
        0xa831c66d2db43210,
        0xb00327c898fb213f,
        0xbf597fc7beef0ee4,
        0xc6e00bf33da88fc2,
        0xd5a79147930aa725,
        0x06ca6351e003826f,
        0x142929670a0e6e70,
        0x27b70a8546d22ffc,
        0x2e1b21385c26c926,
        0x4d2c6dfc5ac42aed,
        0x53380d139d95b3df,
        0x650a73548baf63de,
        0x766a0abb3c77b2a8,
        0x81c2c92e47edaee6,
        0x92722c851482353b,
        0xa2bfe8a14cf10364,
        0xa81a664bbc423001,
        0xc24b8b70d0f89791,
        0xc76c51a30654be30,
        0xd192e819d6ef5218,
        0xd69906245565a910,
        0xf40e35855771202a,
        0x106aa07032bbd1b8,
        0x19a4c116b8d2d0c8,
        0x1e376c085141ab53,
        0x2748774cdf8eeb99,
        0x34b0bcb5e19b48a8,
        0x391c0cb3c5c95a63,
        0x4ed8aa4ae3418acb,
        0x5b9cca4f7763e373,
        0x682e6ff3d6b2b8a3,
        0x748f82ee5defb2fc,
        0x78a5636f43172f60,
        0x84c87814a1f0ab72,
        0x8cc702081a6439ec,
        0x90befffa23631e28,
        0xa4506cebde82bde9,
        0xbef9a3f7b2c67915,
        0xc67178f2e372532b,
        0xca273eceea26619c,
        0xd186b8c721c0c207,
        0xeada7dd6cde0eb1e,
        0xf57d4f7fee6ed178,
        0x06f067aa72176fba,
        0x0a637dc5a2c898a6,
        0x113f9804bef90dae,
        0x1b710b35131c471b,
        0x28db77f523047d84,
        0x32caab7b40c72493,
        0x3c9ebe0a15c9bebc,
        0x431d67c49c100d4c,
        0x4cc5d4becb3e42b6,
        0x597f299cfc657e2a,
        0x5fcb6fab3ad6faec,
        0x6c44198c4a475817,
    ];
    let mut h: [u64; 8] = [
        0x6a09e667f3bcc908,
        0xbb67ae8584caa73b,
        0x3c6ef372fe94f82b,
        0xa54ff53a5f1d36f1,
        0x510e527fade682d1,
        0x9b05688c2b3e6c1f,
        0x1f83d9abfb41bd6b,
        0x5be0cd19137e2179,
    ];
    // One padded block: `data`, 0x80, zeros, the bit length in the last 16 bytes.
    assert!(data.len() <= 111, "sha512 here takes at most 111 bytes");
    let mut msg = [0u8; 128];
    msg[..data.len()].copy_from_slice(data);
    msg[data.len()] = 0x80;
    msg[112..].copy_from_slice(&((data.len() as u128) * 8).to_be_bytes());
    for block in msg.chunks_exact(128) {
        let mut w = [0u64; 80];
        for (t, c) in block.chunks_exact(8).enumerate() {
            w[t] = u64::from_be_bytes(c.try_into().expect("8 bytes"));
        }
        for t in 16..80 {
            let s0 = w[t - 15].rotate_right(1) ^ w[t - 15].rotate_right(8) ^ (w[t - 15] >> 7);
            let s1 = w[t - 2].rotate_right(19) ^ w[t - 2].rotate_right(61) ^ (w[t - 2] >> 6);
            w[t] = w[t - 16].wrapping_add(s0).wrapping_add(w[t - 7]).wrapping_add(s1);
        }
        let [mut a, mut b, mut c, mut d, mut e, mut f, mut g, mut hh] = h;
        for t in 0..80 {
            let s1 = e.rotate_right(14) ^ e.rotate_right(18) ^ e.rotate_right(41);
            let ch = (e & f) ^ (!e & g);
            let t1 = hh.wrapping_add(s1).wrapping_add(ch).wrapping_add(K[t]).wrapping_add(w[t]);
            let s0 = a.rotate_right(28) ^ a.rotate_right(34) ^ a.rotate_right(39);
            let maj = (a & b) ^ (a & c) ^ (b & c);
            let t2 = s0.wrapping_add(maj);
            (hh, g, f, e, d, c, b, a) = (g, f, e, d.wrapping_add(t1), c, b, a, t1.wrapping_add(t2));
        }
        for (x, v) in h.iter_mut().zip([a, b, c, d, e, f, g, hh]) {
            *x = x.wrapping_add(v);
        }
    }
    let mut out = [0u8; 64];
    for (o, x) in out.chunks_exact_mut(8).zip(h) {
        o.copy_from_slice(&x.to_be_bytes());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::sha512;

    /// FIPS 180-4's example "abc", and the empty message.
    #[test]
    fn sha512_matches_the_standards_examples() {
        let hex = |b: &[u8]| b.iter().map(|x| format!("{x:02x}")).collect::<String>();
        assert_eq!(
            hex(&sha512(b"abc")),
            "ddaf35a193617abacc417349ae20413112e6fa4e89a97ea20a9eeee64b55d39a2192992a274fc1a836ba3c23a3feebbd454d4423643ce80e2a9ac94fa54ca49f"
        );
        assert_eq!(hex(&sha512(b""))[..32], *"cf83e1357eefb8bdf1542850d66d8007");
    }
}
