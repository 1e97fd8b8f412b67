//! A tiny byte format for env snapshots (resuming a run exactly): little-endian numbers and
//! ChaCha RNG states, read back in the order they were written.

use crate::api::EnvError;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Appends values to a snapshot.
#[derive(Debug, Default)]
pub struct Writer(pub Vec<u8>);

impl Writer {
    /// Appends a `u64`.
    pub fn u64(&mut self, v: u64) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    /// Appends an `f32`, bit for bit.
    pub fn f32(&mut self, v: f32) -> &mut Self {
        self.0.extend_from_slice(&v.to_bits().to_le_bytes());
        self
    }
    /// Appends an `f64`, bit for bit.
    pub fn f64(&mut self, v: f64) -> &mut Self {
        self.u64(v.to_bits())
    }
    /// Appends an RNG's full state (seed, stream, position in the stream).
    pub fn rng(&mut self, r: &ChaCha8Rng) -> &mut Self {
        self.0.extend_from_slice(&r.get_seed());
        self.u64(r.get_stream());
        self.0.extend_from_slice(&r.get_word_pos().to_le_bytes());
        self
    }
}

/// Reads values back from a snapshot.
#[derive(Debug)]
pub struct Reader<'a>(pub &'a [u8]);

impl Reader<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8], EnvError> {
        if self.0.len() < n {
            return Err(EnvError::Runtime("env snapshot is truncated".into()));
        }
        let (a, b) = self.0.split_at(n);
        self.0 = b;
        Ok(a)
    }
    /// Reads a `u64`.
    pub fn u64(&mut self) -> Result<u64, EnvError> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().expect("8 bytes")))
    }
    /// Reads an `f32`.
    pub fn f32(&mut self) -> Result<f32, EnvError> {
        Ok(f32::from_bits(u32::from_le_bytes(self.take(4)?.try_into().expect("4 bytes"))))
    }
    /// Reads an `f64`.
    pub fn f64(&mut self) -> Result<f64, EnvError> {
        Ok(f64::from_bits(self.u64()?))
    }
    /// Reads an RNG state written by [`Writer::rng`].
    pub fn rng(&mut self) -> Result<ChaCha8Rng, EnvError> {
        let seed: [u8; 32] = self.take(32)?.try_into().expect("32 bytes");
        let stream = self.u64()?;
        let pos = u128::from_le_bytes(self.take(16)?.try_into().expect("16 bytes"));
        let mut r = ChaCha8Rng::from_seed(seed);
        r.set_stream(stream);
        r.set_word_pos(pos);
        Ok(r)
    }
    /// Fails unless every byte was read.
    pub fn finish(self) -> Result<(), EnvError> {
        if self.0.is_empty() { Ok(()) } else { Err(EnvError::Runtime("env snapshot has trailing bytes".into())) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn rng_states_round_trip_mid_stream() {
        let mut r = ChaCha8Rng::seed_from_u64(9);
        r.set_stream(3);
        let _: [u64; 5] = r.random();
        let mut w = Writer::default();
        w.rng(&r).f64(-0.5).u64(7);
        let mut rd = Reader(&w.0);
        let mut back = rd.rng().unwrap();
        assert_eq!((rd.f64().unwrap(), rd.u64().unwrap()), (-0.5, 7));
        rd.finish().unwrap();
        assert_eq!(back.random::<u64>(), r.random::<u64>());
        assert!(Reader(&w.0[..10]).rng().is_err());
    }
}
