//! The replay buffer: a preallocated struct-of-arrays ring, and the batches drawn from it.

/// A batch of transitions, reused across updates. Every sample carries a loss weight
/// (1.0 for uniform sampling; coreset weights for CREST).
#[derive(Debug, Clone, Default)]
pub struct Batch {
    /// Number of transitions.
    pub size: usize,
    /// Observations `[size × obs_dim]`.
    pub obs: Vec<f32>,
    /// Actions `[size × act_dim]`, in env units.
    pub act: Vec<f32>,
    /// Rewards `[size]`.
    pub rew: Vec<f32>,
    /// Next observations `[size × obs_dim]`.
    pub next_obs: Vec<f32>,
    /// 1.0 where the transition is terminal (no bootstrapping), else 0.0 `[size]`.
    pub done: Vec<f32>,
    /// Per-sample loss weights `[size]`.
    pub weight: Vec<f32>,
    /// Buffer indices the batch was drawn from `[size]`.
    pub index: Vec<usize>,
}

/// A ring buffer of transitions, one array per field.
#[derive(Debug, Clone)]
pub struct ReplayBuffer {
    capacity: usize,
    obs_dim: usize,
    act_dim: usize,
    len: usize,
    head: usize,
    /// Transitions pushed since the buffer was made, overwritten ones included.
    pushed: u64,
    obs: Vec<f32>,
    act: Vec<f32>,
    rew: Vec<f32>,
    next_obs: Vec<f32>,
    done: Vec<f32>,
}

impl ReplayBuffer {
    /// A buffer holding at most `capacity` transitions, allocated once, up front.
    pub fn new(capacity: usize, obs_dim: usize, act_dim: usize) -> Self {
        assert!(capacity > 0, "replay capacity must be positive");
        Self {
            capacity,
            obs_dim,
            act_dim,
            len: 0,
            head: 0,
            pushed: 0,
            obs: vec![0.0; capacity * obs_dim],
            act: vec![0.0; capacity * act_dim],
            rew: vec![0.0; capacity],
            next_obs: vec![0.0; capacity * obs_dim],
            done: vec![0.0; capacity],
        }
    }

    /// Transitions stored.
    pub fn len(&self) -> usize {
        self.len
    }
    /// Whether nothing is stored yet.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    /// Maximum number of transitions.
    pub fn capacity(&self) -> usize {
        self.capacity
    }
    /// The slot the next transition is written to.
    pub fn head(&self) -> usize {
        self.head
    }
    /// Transitions pushed so far, overwritten ones included.
    pub fn pushed(&self) -> u64 {
        self.pushed
    }
    /// Observation length.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }
    /// Action length.
    pub fn act_dim(&self) -> usize {
        self.act_dim
    }

    /// Stores a transition, overwriting the oldest when full.
    pub fn push(&mut self, obs: &[f32], act: &[f32], rew: f32, next_obs: &[f32], terminal: bool) {
        let (d, a, i) = (self.obs_dim, self.act_dim, self.head);
        self.obs[i * d..(i + 1) * d].copy_from_slice(obs);
        self.act[i * a..(i + 1) * a].copy_from_slice(act);
        self.next_obs[i * d..(i + 1) * d].copy_from_slice(next_obs);
        self.rew[i] = rew;
        self.done[i] = if terminal { 1.0 } else { 0.0 };
        self.head = (self.head + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
        self.pushed += 1;
    }

    /// Fills `batch` with the transitions at `index` (each `< len()`), weights set to 1.
    pub fn gather(&self, index: &[usize], batch: &mut Batch) {
        let (d, a, n) = (self.obs_dim, self.act_dim, index.len());
        batch.size = n;
        batch.obs.resize(n * d, 0.0);
        batch.next_obs.resize(n * d, 0.0);
        batch.act.resize(n * a, 0.0);
        batch.rew.resize(n, 0.0);
        batch.done.resize(n, 0.0);
        batch.weight.clear();
        batch.weight.resize(n, 1.0);
        batch.index.clear();
        batch.index.extend_from_slice(index);
        for (k, &i) in index.iter().enumerate() {
            assert!(i < self.len, "index {i} beyond the {} stored transitions", self.len);
            batch.obs[k * d..(k + 1) * d].copy_from_slice(&self.obs[i * d..(i + 1) * d]);
            batch.next_obs[k * d..(k + 1) * d].copy_from_slice(&self.next_obs[i * d..(i + 1) * d]);
            batch.act[k * a..(k + 1) * a].copy_from_slice(&self.act[i * a..(i + 1) * a]);
            batch.rew[k] = self.rew[i];
            batch.done[k] = self.done[i];
        }
    }
}

impl ReplayBuffer {
    /// Adds the stored transitions, the write head and the length to `map` under `replay.*`.
    pub fn export(&self, map: &mut crest_nn::TensorMap) {
        let (n, d, a) = (self.len, self.obs_dim, self.act_dim);
        let mut put = |name: &str, width: usize, v: &[f32]| {
            map.insert(format!("replay.{name}"), crest_nn::Tensor::f32(vec![n, width], v[..n * width].to_vec()));
        };
        put("obs", d, &self.obs);
        put("act", a, &self.act);
        put("rew", 1, &self.rew);
        put("next_obs", d, &self.next_obs);
        put("done", 1, &self.done);
        crate::resume::put_u64s(map, "replay.counters", &[self.len as u64, self.head as u64]);
        crate::resume::put_u64s(map, "replay.pushed", &[self.pushed]);
    }

    /// Restores what [`ReplayBuffer::export`] wrote into a buffer of the same capacity and widths.
    pub fn import(&mut self, map: &crest_nn::TensorMap) -> Result<(), crest_nn::CheckpointError> {
        let c = crate::resume::get_u64s(map, "replay.counters", 2)?;
        let (n, head) = (c[0] as usize, c[1] as usize);
        if n > self.capacity || head >= self.capacity.max(1) {
            return Err(crest_nn::CheckpointError::Corrupt(format!(
                "replay buffer of {n} transitions does not fit capacity {}",
                self.capacity
            )));
        }
        let (d, a) = (self.obs_dim, self.act_dim);
        let take = |name: &str, width: usize| crest_nn::checkpoint::take(map, &format!("replay.{name}"), &[n, width]);
        self.obs[..n * d].copy_from_slice(&take("obs", d)?);
        self.act[..n * a].copy_from_slice(&take("act", a)?);
        self.rew[..n].copy_from_slice(&take("rew", 1)?);
        self.next_obs[..n * d].copy_from_slice(&take("next_obs", d)?);
        self.done[..n].copy_from_slice(&take("done", 1)?);
        (self.len, self.head) = (n, head);
        // Checkpoints written before the count existed: every stored transition was pushed once.
        self.pushed = match map.contains_key("replay.pushed") {
            true => crate::resume::get_u64s(map, "replay.pushed", 1)?[0],
            false => n as u64,
        };
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn push_increments_len_and_overwrites_the_oldest_when_full() {
        let mut b = ReplayBuffer::new(3, 1, 1);
        for i in 0..5 {
            b.push(&[i as f32], &[0.0], i as f32, &[i as f32 + 1.0], i == 4);
        }
        assert_eq!(b.len(), 3);
        let mut batch = Batch::default();
        b.gather(&[0, 1, 2], &mut batch);
        // Slots 0 and 1 were overwritten by transitions 3 and 4.
        assert_eq!(batch.rew, vec![3.0, 4.0, 2.0]);
        assert_eq!(batch.done, vec![0.0, 1.0, 0.0]);
        assert_eq!(batch.next_obs, vec![4.0, 5.0, 3.0]);
        assert_eq!(batch.weight, vec![1.0; 3]);
    }
}
