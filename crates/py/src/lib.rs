//! `crest_rl._native`: the PyO3 layer of the `crest_rl` Python package. It converts types and
//! errors and nothing else: the envs are crest-env's, the vector env is crest-env's `VecEnv`
//! (stepped with the GIL released, its copies in parallel on rayon's pool), the picture is
//! crest-viz's, the coreset is crest-coreset's. The Python side (`python/crest_rl/`) holds the
//! Gymnasium and SB3 classes.
//!
//! The vector env wraps each copy in a [`Copy_`] so that one `VecEnv` call can also reset only
//! some copies (with a seed each, or none) and implement Gymnasium's three autoreset modes.
//!
//! Errors: an unknown env id is `KeyError`; a bad config key or value, a bad action or a bad
//! array is `ValueError` (the CLI's one-line messages); an env failure is `RuntimeError`. A
//! panic becomes PyO3's `PanicException`, never an abort. The Python wrappers check argument
//! types and ranges before calling in (`crest_rl/_args.py`).

use crest_coreset::facility::Optimizer;
use crest_coreset::similarity::Kernel;
use crest_coreset::weights::WeightMode;
use crest_coreset::{SelectConfig, Selector};
use crest_env::drive::DriveEnv;
use crest_env::{BoxSpace, Env, EnvError, Info, Step, VecEnv};
use numpy::{
    PyArray1, PyArray3, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyReadwriteArray1, PyReadwriteArray2, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyKeyError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rand::SeedableRng;
use std::sync::{Arc, Mutex};

/// The most copies one vector env holds (as `loop.num_envs` in the CLI).
const MAX_ENVS: usize = 1024;

fn py_err(e: EnvError) -> PyErr {
    match e {
        EnvError::UnknownId(_) => PyKeyError::new_err(e.to_string()),
        EnvError::Config(_) | EnvError::InvalidAction(_) => PyValueError::new_err(e.to_string()),
        EnvError::Runtime(_) => PyRuntimeError::new_err(e.to_string()),
    }
}

/// Every built-in env id (classic control and the MetaDrive clone's), in `crest-rl envs` order.
#[pyfunction]
fn env_ids() -> Vec<&'static str> {
    crest_env::registry().into_iter().map(|s| s.id).collect()
}

/// Whether `id` is a driving env (MetaDrive keys, `info` of MetaDrive's, top-down rendering).
#[pyfunction]
fn is_driving(id: &str) -> bool {
    crest_env::drive::DriveConfig::preset(id).is_some()
}

/// One env, driving or not (a driving env can also be drawn).
enum Inner {
    Drive(Box<DriveEnv>),
    Other(Box<dyn Env>),
}

impl Inner {
    fn open(id: &str, kwargs: &[(String, String)]) -> Result<Self, EnvError> {
        let pairs = kwargs.iter().map(|(k, v)| (k.as_str(), v.as_str()));
        if is_driving(id) {
            Ok(Inner::Drive(Box::new(DriveEnv::from_id(id, pairs)?)))
        } else {
            crest_env::make_with(id, pairs).map(Inner::Other)
        }
    }
    fn env(&mut self) -> &mut dyn Env {
        match self {
            Inner::Drive(e) => e.as_mut(),
            Inner::Other(e) => e.as_mut(),
        }
    }
    fn env_ref(&self) -> &dyn Env {
        match self {
            Inner::Drive(e) => e.as_ref(),
            Inner::Other(e) => e.as_ref(),
        }
    }
}

/// One value of MetaDrive's `info`, with its Python type.
#[derive(Clone, Copy)]
enum Val {
    Bool(bool),
    Int(i64),
    Float(f64),
}

/// MetaDrive's `info` of a step as `(key, value)` in MetaDrive's order (its keys and Python
/// types), or nothing for other envs.
fn info_pairs(info: &Info) -> Vec<(&'static str, Val)> {
    let Some(di) = &info.drive else { return Vec::new() };
    let ev = info.events;
    use crest_env::Event;
    let mut out = Vec::with_capacity(18);
    for e in [
        Event::ArriveDest,
        Event::OutOfRoad,
        Event::CrashVehicle,
        Event::CrashObject,
        Event::CrashBuilding,
        Event::CrashSidewalk,
        Event::MaxStep,
    ] {
        out.push((e.name(), Val::Bool(ev.contains(e))));
    }
    out.push(("crash_human", Val::Bool(false)));
    out.push(("crash", Val::Bool(di.crash)));
    out.push(("route_completion", Val::Float(di.route_completion)));
    out.push(("velocity", Val::Float(di.velocity)));
    out.push(("steering", Val::Float(di.steering)));
    out.push(("acceleration", Val::Float(di.acceleration)));
    out.push(("step_reward", Val::Float(di.step_reward)));
    // Integral costs are ints. (MetaDrive's is the int 0 without a cost and the config's float
    // 1.0 with one; ints keep the vector env's batched `cost` array one dtype whichever copy
    // comes first, docs/python.md.)
    let num = |x: f64| if x.fract() == 0.0 && x.abs() < 1e15 { Val::Int(x as i64) } else { Val::Float(x) };
    out.push(("cost", num(di.cost)));
    if let Some(total) = di.total_cost {
        out.push(("total_cost", num(total)));
    }
    out.push(("episode_reward", Val::Float(di.episode_reward)));
    out.push(("episode_length", Val::Int(di.episode_length as i64)));
    out.push(("env_seed", Val::Int(di.env_seed as i64)));
    out
}

/// MetaDrive's `info` of a step (its keys and Python types), or `{}` for other envs.
fn info_dict<'py>(py: Python<'py>, info: &Info) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, v) in info_pairs(info) {
        match v {
            Val::Bool(b) => d.set_item(k, b)?,
            Val::Int(i) => d.set_item(k, i)?,
            Val::Float(f) => d.set_item(k, f)?,
        }
    }
    Ok(d)
}

/// The infos of copies `items` (`(index, info)`, in index order) batched as Gymnasium's
/// `VectorEnv._add_info` batches them: `d[key]` an array of `n` (dtype from the first copy's
/// value's Python type: bool, int64 or float64; other rows zero) and `d["_" + key]` the mask of
/// the copies that have it.
fn batch_infos<'py>(py: Python<'py>, n: usize, items: &[(usize, Info)]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let pairs: Vec<(usize, Vec<(&'static str, Val)>)> = items.iter().map(|(i, inf)| (*i, info_pairs(inf))).collect();
    let Some((_, first)) = pairs.iter().find(|(_, p)| !p.is_empty()) else { return Ok(d) };
    let mut mask = vec![false; n];
    for (i, p) in &pairs {
        if !p.is_empty() {
            mask[*i] = true;
        }
    }
    for (k, (name, v0)) in first.iter().enumerate() {
        // As numpy's assignment into the array of the first value's type.
        match v0 {
            Val::Bool(_) => {
                let mut a = vec![false; n];
                for (i, p) in pairs.iter().filter(|(_, p)| !p.is_empty()) {
                    a[*i] = match p[k].1 {
                        Val::Bool(b) => b,
                        Val::Int(x) => x != 0,
                        Val::Float(x) => x != 0.0,
                    };
                }
                d.set_item(*name, PyArray1::from_vec(py, a))?;
            }
            Val::Int(_) => {
                let mut a = vec![0i64; n];
                for (i, p) in pairs.iter().filter(|(_, p)| !p.is_empty()) {
                    a[*i] = match p[k].1 {
                        Val::Bool(b) => b as i64,
                        Val::Int(x) => x,
                        Val::Float(x) => x as i64,
                    };
                }
                d.set_item(*name, PyArray1::from_vec(py, a))?;
            }
            Val::Float(_) => {
                let mut a = vec![0f64; n];
                for (i, p) in pairs.iter().filter(|(_, p)| !p.is_empty()) {
                    a[*i] = match p[k].1 {
                        Val::Bool(b) => b as i64 as f64,
                        Val::Int(x) => x as f64,
                        Val::Float(x) => x,
                    };
                }
                d.set_item(*name, PyArray1::from_vec(py, a))?;
            }
        }
        d.set_item(format!("_{name}"), PyArray1::from_slice(py, &mask))?;
    }
    Ok(d)
}

/// `[start_seed, start_seed + num_scenarios)` of a driving env, `None` for other envs.
fn scenario_range(id: &str, kwargs: &[(String, String)]) -> Result<Option<(u64, u64)>, EnvError> {
    let Some(cfg) = crest_env::drive::DriveConfig::preset(id) else { return Ok(None) };
    let cfg = cfg.with_overrides(kwargs.iter().map(|(k, v)| (k.as_str(), v.as_str())))?;
    Ok(Some((cfg.start_seed, cfg.start_seed.saturating_add(cfg.num_scenarios))))
}

/// Gymnasium's `(obs, reward, terminated, truncated, info)`.
type StepTuple<'py> = (Bound<'py, PyArray1<f32>>, f64, bool, bool, Bound<'py, PyDict>);

/// A single env: `reset`, `step`, `render` over numpy arrays.
#[pyclass(module = "crest_rl._native", unsendable)]
struct NativeEnv {
    inner: Inner,
    obs: Vec<f32>,
    scenarios: Option<(u64, u64)>,
}

#[pymethods]
impl NativeEnv {
    #[new]
    fn new(id: &str, kwargs: Vec<(String, String)>) -> PyResult<Self> {
        let inner = Inner::open(id, &kwargs).map_err(py_err)?;
        let obs = vec![0.0; inner.env_ref().observation_space().dim()];
        let scenarios = scenario_range(id, &kwargs).map_err(py_err)?;
        Ok(Self { inner, obs, scenarios })
    }

    /// A driving env's scenario seeds `(start_seed, start_seed + num_scenarios)`; `None` for others.
    fn scenario_range(&self) -> Option<(u64, u64)> {
        self.scenarios
    }

    /// `(low, high)` of the observation box.
    fn observation_bounds(&self) -> (Vec<f32>, Vec<f32>) {
        let s = self.inner.env_ref().observation_space();
        (s.low.clone(), s.high.clone())
    }

    /// `(low, high)` of the action box.
    fn action_bounds(&self) -> (Vec<f32>, Vec<f32>) {
        let s = self.inner.env_ref().action_space();
        (s.low.clone(), s.high.clone())
    }

    /// The env's own time limit [steps], `None` without one.
    fn max_episode_steps(&self) -> Option<usize> {
        Some(self.inner.env_ref().max_episode_steps()).filter(|&n| n != usize::MAX)
    }

    /// Starts an episode (`seed`: as Gymnasium's `reset(seed=…)`); returns `(obs, info)`.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(&mut self, py: Python<'py>, seed: Option<u64>) -> PyResult<(Bound<'py, PyArray1<f32>>, Bound<'py, PyDict>)> {
        let info = self.inner.env().reset(seed, &mut self.obs).map_err(py_err)?;
        Ok((PyArray1::from_slice(py, &self.obs), info_dict(py, &info)?))
    }

    /// One step; returns `(obs, reward, terminated, truncated, info)`.
    fn step<'py>(&mut self, py: Python<'py>, action: PyReadonlyArray1<'py, f32>) -> PyResult<StepTuple<'py>> {
        let a = action.as_slice().map_err(|e| PyValueError::new_err(format!("action: {e}")))?;
        let Step { reward, terminated, truncated, info } = self.inner.env().step(a, &mut self.obs).map_err(py_err)?;
        Ok((PyArray1::from_slice(py, &self.obs), reward, terminated, truncated, info_dict(py, &info)?))
    }

    /// The top-down picture of the current state, `[height × width × 3]` `uint8` (driving envs only).
    #[pyo3(signature = (long_side=600))]
    fn render<'py>(&self, py: Python<'py>, long_side: u32) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let Inner::Drive(env) = &self.inner else {
            return Err(PyValueError::new_err(format!("{} has no top-down picture (driving envs only)", self.inner.env_ref().id())));
        };
        let world = env.world().ok_or_else(|| PyRuntimeError::new_err("render() before reset()"))?;
        let opts = crest_viz::RenderOptions { long_side_px: long_side.max(1), ..crest_viz::RenderOptions::default() };
        let c = crest_viz::render_map(world, &opts);
        let (w, h) = (c.width() as usize, c.height() as usize);
        let flat = PyArray1::from_slice(py, c.data());
        flat.reshape([h, w, 3])
    }
}

/// Gymnasium's autoreset modes (`gymnasium.vector.AutoresetMode`).
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Mode {
    /// A finished copy is reset by its next step (reward 0, flags false, the action unused).
    NextStep,
    /// A finished copy is reset in the step that finished it.
    SameStep,
    /// A finished copy is reset only by `reset` with a mask.
    Disabled,
}

/// What `VecEnv::reset` does to a copy: set by [`NativeVecEnv::reset`] just before it.
#[derive(Clone, Copy)]
enum Cmd {
    /// Leave the copy as it is (a masked reset that does not name it).
    Keep,
    /// Reset with this seed.
    Seed(u64),
    /// Reset without a seed (continue the copy's own RNG stream).
    Draw,
}

/// Shared between [`NativeVecEnv`] and one copy inside its `VecEnv`.
struct Ctl {
    cmd: Cmd,
    /// The `info` of the copy's last reset.
    reset_info: Info,
}

/// One copy of a vector env. `VecEnv` resets a finished copy in its step with `reset(None)` and
/// resets all copies in `VecEnv::reset` with `reset(Some(_))`; this wrapper turns the first into
/// the autoreset mode's behaviour and the second into [`Ctl::cmd`].
struct Copy_ {
    inner: Box<dyn Env>,
    mode: Mode,
    /// `NextStep`: the copy's episode ended in the last step; its next step resets it.
    pending: bool,
    ctl: Arc<Mutex<Ctl>>,
}

impl Copy_ {
    fn ctl(&self) -> std::sync::MutexGuard<'_, Ctl> {
        // No code panics while holding the lock; a poisoned one still holds valid data.
        self.ctl.lock().unwrap_or_else(|e| e.into_inner())
    }
}

impl Env for Copy_ {
    fn id(&self) -> &str {
        self.inner.id()
    }
    fn observation_space(&self) -> &BoxSpace {
        self.inner.observation_space()
    }
    fn action_space(&self) -> &BoxSpace {
        self.inner.action_space()
    }
    fn max_episode_steps(&self) -> usize {
        self.inner.max_episode_steps()
    }

    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<Info, EnvError> {
        let info = match (seed, self.mode) {
            // VecEnv's autoreset, in the step that finished the episode.
            (None, Mode::SameStep) => self.inner.reset(None, obs)?,
            (None, Mode::NextStep) => {
                self.pending = true;
                return Ok(Info::default());
            }
            (None, Mode::Disabled) => return Ok(Info::default()),
            // VecEnv::reset: what NativeVecEnv::reset asked for.
            (Some(_), _) => {
                let cmd = self.ctl().cmd;
                let info = match cmd {
                    Cmd::Keep => return Ok(Info::default()),
                    Cmd::Seed(s) => self.inner.reset(Some(s), obs)?,
                    Cmd::Draw => self.inner.reset(None, obs)?,
                };
                self.pending = false;
                info
            }
        };
        self.ctl().reset_info = info;
        Ok(info)
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Result<Step, EnvError> {
        if self.pending {
            self.pending = false;
            let info = self.inner.reset(None, obs)?;
            return Ok(Step { reward: 0.0, terminated: false, truncated: false, info });
        }
        self.inner.step(action, obs)
    }
}

/// `n` copies of an env as crest-env's `VecEnv`: one call steps all of them with the GIL
/// released (in parallel when `threaded`), writing into the caller's numpy arrays. A finished
/// copy is handled as the autoreset mode says; `final_obs` holds its last observation.
#[pyclass(module = "crest_rl._native", unsendable)]
struct NativeVecEnv {
    venv: VecEnv,
    mode: Mode,
    ctls: Vec<Arc<Mutex<Ctl>>>,
    /// `Disabled`: copies whose episode ended and that were not reset since.
    ended: Vec<bool>,
    scenarios: Option<(u64, u64)>,
}

fn rows<'a, T: numpy::Element>(a: &'a mut PyReadwriteArray2<'_, T>, n: usize, d: usize, what: &str) -> PyResult<&'a mut [T]> {
    if a.shape() != [n, d] {
        return Err(PyValueError::new_err(format!("{what} must have shape ({n}, {d}), got {:?}", a.shape())));
    }
    a.as_slice_mut().map_err(|e| PyValueError::new_err(format!("{what}: {e}")))
}

fn vector<'a, T: numpy::Element>(a: &'a mut PyReadwriteArray1<'_, T>, n: usize, what: &str) -> PyResult<&'a mut [T]> {
    if a.shape() != [n] {
        return Err(PyValueError::new_err(format!("{what} must have shape ({n},), got {:?}", a.shape())));
    }
    a.as_slice_mut().map_err(|e| PyValueError::new_err(format!("{what}: {e}")))
}

fn lock(c: &Arc<Mutex<Ctl>>) -> std::sync::MutexGuard<'_, Ctl> {
    c.lock().unwrap_or_else(|e| e.into_inner())
}

#[pymethods]
impl NativeVecEnv {
    #[new]
    #[pyo3(signature = (id, kwargs, num_envs, threaded=true, autoreset_mode="NextStep"))]
    fn new(id: &str, kwargs: Vec<(String, String)>, num_envs: usize, threaded: bool, autoreset_mode: &str) -> PyResult<Self> {
        if !(1..=MAX_ENVS).contains(&num_envs) {
            return Err(PyValueError::new_err(format!("num_envs must lie in 1..={MAX_ENVS}, got {num_envs}")));
        }
        let mode = match autoreset_mode {
            "NextStep" => Mode::NextStep,
            "SameStep" => Mode::SameStep,
            "Disabled" => Mode::Disabled,
            m => return Err(PyValueError::new_err(format!("autoreset_mode must be NextStep, SameStep or Disabled, got {m:?}"))),
        };
        let pairs: Vec<(&str, &str)> = kwargs.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
        let mut envs: Vec<Box<dyn Env>> = Vec::with_capacity(num_envs);
        let mut ctls = Vec::with_capacity(num_envs);
        for _ in 0..num_envs {
            let inner = crest_env::make_with(id, pairs.iter().copied()).map_err(py_err)?;
            let ctl = Arc::new(Mutex::new(Ctl { cmd: Cmd::Keep, reset_info: Info::default() }));
            ctls.push(ctl.clone());
            envs.push(Box::new(Copy_ { inner, mode, pending: false, ctl }));
        }
        let scenarios = scenario_range(id, &kwargs).map_err(py_err)?;
        Ok(Self { venv: VecEnv::new(envs, threaded), mode, ctls, ended: vec![false; num_envs], scenarios })
    }

    fn num_envs(&self) -> usize {
        self.venv.len()
    }

    /// A driving env's scenario seeds `(start_seed, start_seed + num_scenarios)`; `None` for others.
    fn scenario_range(&self) -> Option<(u64, u64)> {
        self.scenarios
    }

    /// `(low, high)` of one copy's observation box.
    fn observation_bounds(&self) -> (Vec<f32>, Vec<f32>) {
        let s = self.venv.first().observation_space();
        (s.low.clone(), s.high.clone())
    }

    /// `(low, high)` of one copy's action box.
    fn action_bounds(&self) -> (Vec<f32>, Vec<f32>) {
        let s = self.venv.first().action_space();
        (s.low.clone(), s.high.clone())
    }

    /// Resets copy `i` with `seeds[i]` (`None`: continues its own RNG stream) where `mask` is
    /// `None` or `mask[i]`, and writes every copy's current observation into `obs` `[n × obs_dim]`.
    #[pyo3(signature = (seeds, obs, mask=None))]
    fn reset(
        &mut self,
        py: Python<'_>,
        seeds: Vec<Option<u64>>,
        mut obs: PyReadwriteArray2<'_, f32>,
        mask: Option<Vec<bool>>,
    ) -> PyResult<()> {
        let (n, d) = (self.venv.len(), self.venv.obs_dim());
        if seeds.len() != n || mask.as_ref().is_some_and(|m| m.len() != n) {
            return Err(PyValueError::new_err(format!("reset needs {n} seeds and a mask of {n}")));
        }
        let out = rows(&mut obs, n, d, "obs")?;
        for (i, c) in self.ctls.iter().enumerate() {
            lock(c).cmd = match (mask.as_ref().is_none_or(|m| m[i]), seeds[i]) {
                (false, _) => Cmd::Keep,
                (true, Some(s)) => Cmd::Seed(s),
                (true, None) => Cmd::Draw,
            };
        }
        let venv = &mut self.venv;
        py.allow_threads(|| venv.reset(0)).map_err(py_err)?;
        for (i, e) in self.ended.iter_mut().enumerate() {
            if mask.as_ref().is_none_or(|m| m[i]) {
                *e = false;
            }
        }
        out.copy_from_slice(&self.venv.obs);
        Ok(())
    }

    /// Steps every copy with its row of `actions` and writes the results into the arrays;
    /// returns the indices of the copies whose episode ended (their `final_obs` rows are set).
    /// Every action must be finite (checked before any copy moves).
    #[allow(clippy::too_many_arguments)]
    fn step(
        &mut self,
        py: Python<'_>,
        actions: PyReadonlyArray2<'_, f32>,
        mut obs: PyReadwriteArray2<'_, f32>,
        mut rewards: PyReadwriteArray1<'_, f64>,
        mut terminated: PyReadwriteArray1<'_, bool>,
        mut truncated: PyReadwriteArray1<'_, bool>,
        mut final_obs: PyReadwriteArray2<'_, f32>,
    ) -> PyResult<Vec<usize>> {
        let (n, d, k) = (self.venv.len(), self.venv.obs_dim(), self.venv.act_dim());
        if actions.shape() != [n, k] {
            return Err(PyValueError::new_err(format!("actions must have shape ({n}, {k}), got {:?}", actions.shape())));
        }
        let a = actions.as_slice().map_err(|e| PyValueError::new_err(format!("actions: {e}")))?;
        if let Some(j) = a.iter().position(|v| !v.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "invalid action: actions[{}, {}] is {} (actions must be finite)",
                j / k,
                j % k,
                a[j]
            )));
        }
        if let Some(i) = self.ended.iter().position(|&e| e) {
            return Err(PyValueError::new_err(format!(
                "copy {i}'s episode ended: with autoreset_mode Disabled, reset it with reset(options={{\"reset_mask\": mask}}) before the next step"
            )));
        }
        let (o, r, te, tr, f) = (
            rows(&mut obs, n, d, "obs")?,
            vector(&mut rewards, n, "rewards")?,
            vector(&mut terminated, n, "terminated")?,
            vector(&mut truncated, n, "truncated")?,
            rows(&mut final_obs, n, d, "final_obs")?,
        );
        let venv = &mut self.venv;
        let done = py
            .allow_threads(|| -> Result<Vec<usize>, EnvError> {
                venv.step(a)?;
                o.copy_from_slice(&venv.obs);
                let mut done = Vec::new();
                for (i, s) in venv.steps.iter().enumerate() {
                    (r[i], te[i], tr[i]) = (s.reward, s.terminated, s.truncated);
                    if s.done() {
                        f[i * d..(i + 1) * d].copy_from_slice(&venv.final_obs[i * d..(i + 1) * d]);
                        done.push(i);
                    }
                }
                Ok(done)
            })
            .map_err(py_err)?;
        if self.mode == Mode::Disabled {
            for &i in &done {
                self.ended[i] = true;
            }
        }
        Ok(done)
    }

    /// MetaDrive's `info` of copy `i`'s last step (`{}` for other envs).
    fn info<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyDict>> {
        let s = self.venv.steps.get(i).ok_or_else(|| PyValueError::new_err(format!("env index {i} of {}", self.venv.len())))?;
        info_dict(py, &s.info)
    }

    /// The last step's infos (`reset=False`) or last resets' infos (`reset=True`) of copies
    /// `indices` (ascending), batched as Gymnasium's vector envs batch them.
    #[pyo3(signature = (indices, reset=false))]
    fn infos<'py>(&self, py: Python<'py>, indices: Vec<usize>, reset: bool) -> PyResult<Bound<'py, PyDict>> {
        let n = self.venv.len();
        if let Some(i) = indices.iter().find(|&&i| i >= n) {
            return Err(PyValueError::new_err(format!("env index {i} of {n}")));
        }
        let items: Vec<(usize, Info)> =
            indices.iter().map(|&i| (i, if reset { lock(&self.ctls[i]).reset_info } else { self.venv.steps[i].info })).collect();
        batch_infos(py, n, &items)
    }
}

/// Facility-location coreset of the rows of `x` (`[n × d]` float32): see `crest_rl.coreset`.
#[pyfunction]
#[pyo3(signature = (x, k, kernel="submodlib", scale=None, sparse_k=None, optimizer="lazy", epsilon=0.01, weights="raw", seed=0))]
#[allow(clippy::too_many_arguments)]
fn facility_location(
    py: Python<'_>,
    x: PyReadonlyArray2<'_, f32>,
    k: usize,
    kernel: &str,
    scale: Option<f32>,
    sparse_k: Option<usize>,
    optimizer: &str,
    epsilon: f64,
    weights: &str,
    seed: u64,
) -> PyResult<(Vec<usize>, Vec<f32>, Vec<f64>)> {
    let [n, d] = [x.shape()[0], x.shape()[1]];
    let kernel = match (kernel, scale) {
        ("submodlib", None) => Kernel::SubmodlibExp,
        ("exp", Some(scale)) => Kernel::Exp { scale },
        ("craig", None) => Kernel::CraigMaxMinus,
        (k, s) => {
            return Err(PyValueError::new_err(format!("kernel `{k}` with scale {s:?}: expected submodlib, exp (with scale) or craig")));
        }
    };
    let optimizer = match optimizer {
        "lazy" => Optimizer::Lazy,
        "naive" => Optimizer::Naive,
        "stochastic" => Optimizer::Stochastic { epsilon },
        o => return Err(PyValueError::new_err(format!("optimizer `{o}`: expected lazy, naive or stochastic"))),
    };
    let weights = match weights {
        "raw" => WeightMode::Raw,
        "mean_one" => WeightMode::MeanOne,
        w => return Err(PyValueError::new_err(format!("weights `{w}`: expected raw or mean_one"))),
    };
    let cfg = SelectConfig { kernel, sparse_k, optimizer, weights, selector: Selector::FacilityLocation };
    let data = x.as_slice().map_err(|e| PyValueError::new_err(format!("x must be C-contiguous: {e}")))?;
    let sel = py.allow_threads(|| {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        crest_coreset::select(data, n, d, k, &cfg, &mut rng)
    });
    let sel = sel.map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok((sel.indices, sel.weights, sel.gains))
}

/// The native module.
#[pymodule]
#[pyo3(name = "_native")]
fn native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(env_ids, m)?)?;
    m.add_function(wrap_pyfunction!(is_driving, m)?)?;
    m.add_function(wrap_pyfunction!(facility_location, m)?)?;
    m.add_class::<NativeEnv>()?;
    m.add_class::<NativeVecEnv>()?;
    Ok(())
}
