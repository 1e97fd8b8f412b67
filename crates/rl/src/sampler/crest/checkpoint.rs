//! The CREST sampler in a resume checkpoint: everything that decides its future batches.

use super::super::SamplerError;
use super::CrestSampler;
use crate::buffer::Batch;
use crate::resume;

/// Resume checkpoints: everything that decides the sampler's future batches.
impl CrestSampler {
    fn batch_export(map: &mut crest_nn::TensorMap, name: &str, b: &Batch) {
        let put = |map: &mut crest_nn::TensorMap, k: &str, v: &[f32]| {
            map.insert(format!("{name}.{k}"), crest_nn::Tensor::f32(vec![v.len()], v.to_vec()));
        };
        put(map, "obs", &b.obs);
        put(map, "act", &b.act);
        put(map, "rew", &b.rew);
        put(map, "next_obs", &b.next_obs);
        put(map, "done", &b.done);
        put(map, "weight", &b.weight);
        resume::put_u64s(map, &format!("{name}.index"), &b.index.iter().map(|&i| i as u64).collect::<Vec<_>>());
    }

    fn batch_import(map: &crest_nn::TensorMap, name: &str) -> Result<Batch, SamplerError> {
        let get = |k: &str| {
            let missing = || SamplerError::Checkpoint(format!("no `{name}.{k}`"));
            map.get(&format!("{name}.{k}")).and_then(|t| t.f32s()).map(<[f32]>::to_vec).ok_or_else(missing)
        };
        let index: Vec<usize> = resume::get_u64_vec(map, &format!("{name}.index"))
            .map_err(|e| SamplerError::Checkpoint(e.to_string()))?
            .into_iter()
            .map(|i| i as usize)
            .collect();
        let b = Batch {
            size: index.len(),
            obs: get("obs")?,
            act: get("act")?,
            rew: get("rew")?,
            next_obs: get("next_obs")?,
            done: get("done")?,
            weight: get("weight")?,
            index,
        };
        if b.rew.len() != b.size || b.weight.len() != b.size || b.done.len() != b.size {
            return Err(SamplerError::Checkpoint(format!("batch `{name}` is inconsistent")));
        }
        Ok(b)
    }
}

/// The sampler's counters in a checkpoint (`sampler.state.<name>`), in the order earlier
/// versions wrote them by position into `sampler.counters`.
const COUNTERS: [&str; 8] =
    ["coresets", "prepared", "last_refresh", "next", "refresh_len", "refreshes", "adaptive_refreshes", "distinct_since_refresh"];
/// Its floating-point state, likewise (formerly `sampler.floats`).
const FLOATS: [&str; 4] = ["selection_s", "mean_weight", "last_model_error", "model_l0"];

impl CrestSampler {
    /// Adds the sampler's state to a resume checkpoint under `sampler.*`, one named key per
    /// counter (`sampler.state.<name>`).
    pub fn export_state(&self, map: &mut crest_nn::TensorMap) {
        let s = &self.stats;
        let mut used: Vec<u64> = self.used.iter().map(|&i| i as u64).collect();
        used.sort_unstable();
        let counters = [
            self.coresets.len() as u64,
            self.prepared,
            self.last_refresh,
            self.next as u64,
            self.refresh_len as u64,
            s.refreshes,
            s.adaptive_refreshes,
            s.distinct_since_refresh,
        ];
        for (name, v) in COUNTERS.iter().zip(counters) {
            resume::put_u64s(map, &format!("sampler.state.{name}"), &[v]);
        }
        for (name, v) in FLOATS.iter().zip([s.selection_s, s.mean_weight, s.last_model_error, self.model.l0]) {
            resume::put_f64s(map, &format!("sampler.state.{name}"), &[v]);
        }
        resume::put_u64s(map, "sampler.schedule", &[s.check_interval, s.next_num_sets]);
        resume::put_f64s(map, "sampler.kappa", &[s.kappa, self.kappa0.unwrap_or(f64::NAN)]);
        resume::put_u64s(map, "sampler.used", &used);
        resume::put_u64s(map, "sampler.union_order", &self.union_order.iter().flat_map(|&(a, b)| [a as u64, b as u64]).collect::<Vec<_>>());
        for (k, c) in self.coresets.iter().enumerate() {
            Self::batch_export(map, &format!("sampler.coreset.{k}"), c);
        }
        Self::batch_export(map, "sampler.model_batch", &self.model_batch);
        Self::batch_export(map, "sampler.check_batch", &self.check_batch);
        for (k, v) in [
            ("model_y", &self.model_y),
            ("check_y", &self.check_y),
            ("theta0", &self.model.theta0),
            ("g", &self.model.g),
            ("c", &self.model.c),
        ] {
            map.insert(format!("sampler.{k}"), crest_nn::Tensor::f32(vec![v.len()], v.clone()));
        }
    }

    /// Restores what [`CrestSampler::export_state`] wrote, or what earlier versions wrote (the
    /// counters by position in `sampler.counters` and `sampler.floats`).
    pub fn import_state(&mut self, map: &crest_nn::TensorMap) -> Result<(), SamplerError> {
        let e = |e: crest_nn::CheckpointError| SamplerError::Checkpoint(e.to_string());
        let (c, f) = if map.contains_key("sampler.counters") {
            let f = resume::get_f64s(map, "sampler.floats").map_err(e)?;
            (resume::get_u64s(map, "sampler.counters", COUNTERS.len()).map_err(e)?, f)
        } else {
            let mut c = Vec::with_capacity(COUNTERS.len());
            for name in COUNTERS {
                c.push(resume::get_u64s(map, &format!("sampler.state.{name}"), 1).map_err(e)?[0]);
            }
            let mut f = Vec::with_capacity(FLOATS.len());
            for name in FLOATS {
                f.extend(resume::get_f64s(map, &format!("sampler.state.{name}")).map_err(e)?);
            }
            (c, f)
        };
        if f.len() != FLOATS.len() {
            return Err(SamplerError::Checkpoint("inconsistent".into()));
        }
        self.coresets = (0..c[0]).map(|k| Self::batch_import(map, &format!("sampler.coreset.{k}"))).collect::<Result<_, _>>()?;
        (self.prepared, self.last_refresh, self.next, self.refresh_len) = (c[1], c[2], c[3] as usize, c[4] as usize);
        (self.stats.refreshes, self.stats.adaptive_refreshes, self.stats.distinct_since_refresh) = (c[5], c[6], c[7]);
        (self.stats.selection_s, self.stats.mean_weight, self.stats.last_model_error, self.model.l0) = (f[0], f[1], f[2], f[3]);
        let sched = resume::get_u64s(map, "sampler.schedule", 2).map_err(e)?;
        (self.stats.check_interval, self.stats.next_num_sets) = (sched[0], sched[1]);
        let kappa = resume::get_f64s(map, "sampler.kappa").map_err(e)?;
        if kappa.len() != 2 {
            return Err(SamplerError::Checkpoint("inconsistent".into()));
        }
        self.stats.kappa = kappa[0];
        self.kappa0 = (!kappa[1].is_nan()).then_some(kappa[1]);
        self.used = resume::get_u64_vec(map, "sampler.used").map_err(e)?.into_iter().map(|i| i as usize).collect();
        let pairs: Vec<usize> = resume::get_u64_vec(map, "sampler.union_order").map_err(e)?.into_iter().map(|i| i as usize).collect();
        self.union_order = pairs.chunks_exact(2).map(|p| (p[0], p[1])).collect();
        self.model_batch = Self::batch_import(map, "sampler.model_batch")?;
        self.check_batch = Self::batch_import(map, "sampler.check_batch")?;
        let vec = |k: &str| {
            map.get(&format!("sampler.{k}"))
                .and_then(|t| t.f32s())
                .map(<[f32]>::to_vec)
                .ok_or_else(|| SamplerError::Checkpoint(format!("no `sampler.{k}`")))
        };
        (self.model_y, self.check_y) = (vec("model_y")?, vec("check_y")?);
        (self.model.theta0, self.model.g, self.model.c) = (vec("theta0")?, vec("g")?, vec("c")?);
        Ok(())
    }
}
