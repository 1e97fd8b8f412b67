//! The run directory's logs: the training loop's hooks write progress.csv, episodes.csv,
//! eval.csv, the TensorBoard events and the checkpoints.

use crest_algo::bookkeeping::{EpisodeRecord, EvalRecord, HookError, Hooks, ProgressRow};
use crest_nn::{TensorMap, checkpoint};
use crest_runlog::csv::Cell;
use crest_runlog::{CsvWriter, ProgressBar, RunDir};

/// The paper's progress.csv columns, in its order, then ours: the sampler's, then an on-policy
/// run's per-iteration diagnostics (empty for off-policy runs; [`crest_algo::OnPolicyDiagnostics`]).
pub const PROGRESS_COLUMNS: [&str; 28] = [
    "log_dir",
    "frame_per_second",
    "episode_reward",
    "total_steps",
    "total_episodes",
    "total_time",
    "target_q",
    "actor_loss",
    "critic_loss",
    "success_rate",
    "current_q1",
    "reward",
    "current_q2",
    "updates",
    "selection_share",
    "mean_weight",
    "distinct_since_refresh",
    "iteration",
    "approx_kl",
    "clip_fraction",
    "entropy",
    "log_std",
    "explained_variance",
    "adv_mean",
    "adv_std",
    "grad_norm",
    "action_outside",
    "episode_cost",
];
/// The widths of progress.csv's header in earlier versions, each a prefix of [`PROGRESS_COLUMNS`]:
/// before the PPO diagnostics (issue 14) and before `episode_cost`. Such a run is resumed with
/// its own header, and its rows stay that wide.
pub const PROGRESS_WIDTHS_BEFORE: [usize; 2] = [17, 27];
/// eval.csv columns.
pub const EVAL_COLUMNS: [&str; 3] = ["total_steps", "mean_return", "success_rate"];
/// episodes.csv columns.
pub const EPISODE_COLUMNS: [&str; 7] = ["episode", "total_steps", "return", "length", "success", "termination", "cost"];
/// The width of episodes.csv's header before `cost`, a prefix of [`EPISODE_COLUMNS`] (resumed as
/// progress.csv's older widths are).
pub const EPISODE_WIDTHS_BEFORE: [usize; 1] = [6];

/// The loop's hooks, writing the run directory.
pub(super) struct RunLog {
    pub(super) dir: RunDir,
    pub(super) progress: CsvWriter,
    /// Cells per progress.csv row (the file's header width).
    pub(super) progress_width: usize,
    /// Cells per episodes.csv row (the file's header width).
    pub(super) episodes_width: usize,
    pub(super) episodes: CsvWriter,
    pub(super) eval: CsvWriter,
    /// TensorBoard events: the progress rows' numbers and the evaluations.
    pub(super) tb: crest_runlog::tfevents::EventWriter,
    pub(super) log_dir: String,
    pub(super) bar: ProgressBar,
    /// The latest progress row's success rate, for the progress line.
    pub(super) success: f64,
    /// The `__metadata__` of every checkpoint (see [`checkpoint_metadata`]).
    pub(super) meta: std::collections::BTreeMap<String, String>,
}

impl Hooks for RunLog {
    fn on_episode(&mut self, ep: &EpisodeRecord) -> Result<(), HookError> {
        self.episodes
            .row(
                &[
                    ep.episode.into(),
                    ep.total_steps.into(),
                    ep.ret.into(),
                    ep.length.into(),
                    ep.success.into(),
                    ep.termination.as_str().into(),
                    ep.cost.into(),
                ][..self.episodes_width],
            )
            .map_err(|e| HookError::from(format!("episodes.csv: {e}")))
    }

    fn on_progress(&mut self, r: &ProgressRow) -> Result<(), HookError> {
        let (u, d) = (r.update, r.on_policy);
        self.success = r.success_rate;
        let f = |v: Option<f32>| v.map_or(f64::NAN, f64::from);
        let sel = r.sampler.map(|s| s.selection_s / r.total_time.max(1e-9));
        self.tb
            .scalars(
                r.total_steps,
                &[
                    ("rollout/episode_reward", r.episode_reward),
                    ("rollout/success_rate", r.success_rate),
                    ("rollout/episode_cost", r.episode_cost),
                    ("time/frame_per_second", r.frame_per_second),
                    ("train/target_q", f(u.map(|u| u.target_q))),
                    ("train/actor_loss", f(u.and_then(|u| u.actor_loss))),
                    ("train/critic_loss", f(u.map(|u| u.critic_loss))),
                    ("train/current_q1", f(u.map(|u| u.current_q1))),
                    ("train/current_q2", f(u.and_then(|u| u.current_q2))),
                    ("train/reward", f(u.map(|u| u.reward))),
                    ("train/updates", r.updates as f64),
                    ("crest/selection_share", sel.unwrap_or(f64::NAN)),
                    ("crest/mean_weight", r.sampler.map_or(f64::NAN, |s| s.mean_weight)),
                    ("crest/distinct_since_refresh", r.sampler.map_or(f64::NAN, |s| s.distinct_since_refresh as f64)),
                ],
            )
            .map_err(|e| HookError::from(format!("{}: {e}", self.tb.path().display())))?;
        if let Some(d) = d {
            let v = |x: f32| x as f64;
            self.tb
                .scalars(
                    r.total_steps,
                    &[
                        ("on_policy/approx_kl", v(d.approx_kl)),
                        ("on_policy/clip_fraction", v(d.clip_fraction)),
                        ("on_policy/entropy", v(d.entropy)),
                        ("on_policy/log_std", v(d.log_std)),
                        ("on_policy/explained_variance", v(d.explained_variance)),
                        ("on_policy/adv_mean", v(d.adv_mean)),
                        ("on_policy/adv_std", v(d.adv_std)),
                        ("on_policy/grad_norm", v(d.grad_norm)),
                        ("on_policy/action_outside", v(d.action_outside)),
                    ],
                )
                .map_err(|e| HookError::from(format!("{}: {e}", self.tb.path().display())))?;
        }
        let cells = [
            self.log_dir.as_str().into(),
            Cell::Int(r.frame_per_second as i64),
            r.episode_reward.into(),
            r.total_steps.into(),
            r.total_episodes.into(),
            r.total_time.into(),
            u.map(|u| u.target_q).into(),
            u.and_then(|u| u.actor_loss).into(),
            u.map(|u| u.critic_loss).into(),
            r.success_rate.into(),
            u.map(|u| u.current_q1).into(),
            u.map(|u| u.reward).into(),
            u.and_then(|u| u.current_q2).into(),
            r.updates.into(),
            r.sampler.map(|s| s.selection_s / r.total_time.max(1e-9)).into(),
            r.sampler.map(|s| s.mean_weight).into(),
            r.sampler.map(|s| s.distinct_since_refresh).into(),
            d.map(|d| d.iteration).into(),
            d.map(|d| d.approx_kl).into(),
            d.map(|d| d.clip_fraction).into(),
            d.map(|d| d.entropy).into(),
            d.map(|d| d.log_std).into(),
            d.map(|d| d.explained_variance).into(),
            d.map(|d| d.adv_mean).into(),
            d.map(|d| d.adv_std).into(),
            d.map(|d| d.grad_norm).into(),
            d.map(|d| d.action_outside).into(),
            r.episode_cost.into(),
        ];
        // A run started before the newer columns keeps its narrower file when resumed.
        self.progress.row(&cells[..self.progress_width]).map_err(|e| HookError::from(format!("progress.csv: {e}")))
    }

    fn on_eval(&mut self, ev: &EvalRecord) -> Result<(), HookError> {
        self.tb
            .scalars(ev.total_steps, &[("eval/mean_return", ev.mean_return), ("eval/success_rate", ev.success_rate)])
            .map_err(|e| HookError::from(format!("{}: {e}", self.tb.path().display())))?;
        self.eval
            .row(&[ev.total_steps.into(), ev.mean_return.into(), ev.success_rate.into()])
            .map_err(|e| HookError::from(format!("eval.csv: {e}")))
    }

    fn on_checkpoint(&mut self, total_steps: u64, tensors: &TensorMap, last: bool) -> Result<(), HookError> {
        let name = if last { "checkpoints/final.safetensors".to_string() } else { format!("checkpoints/step_{total_steps}.safetensors") };
        self.dir.write_atomic(&name, &checkpoint::encode_with(tensors, &self.meta)).map_err(|e| e.to_string())?;
        if !last {
            // Keep only the newest resume checkpoint: with the replay buffer inside, they are large.
            if let Ok((_, older)) = super::latest_checkpoint_before(self.dir.path(), total_steps) {
                let _ = std::fs::remove_file(older);
            }
        }
        Ok(())
    }

    fn on_tick(&mut self, total_steps: u64, recent_return: f64) {
        self.bar.update(total_steps, recent_return, self.success);
    }

    fn stop_requested(&mut self) -> bool {
        crate::signals::received().is_some()
    }
}
