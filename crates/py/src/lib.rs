//! `crest_rl._native`: the PyO3 layer of the `crest_rl` Python package. It converts types and
//! errors and nothing else: the envs are crest-env's, the vector env is crest-env's `VecEnv`
//! (stepped with the GIL released, its copies in parallel on rayon's pool), the picture is
//! crest-viz's, the coreset is crest-coreset's. The Python side (`python/crest_rl/`) holds the
//! Gymnasium and SB3 classes.
//!
//! Errors: an unknown env id is `KeyError`; a bad config key or value, a bad action or a bad
//! array is `ValueError` (the CLI's one-line messages); an env failure is `RuntimeError`. A
//! panic becomes PyO3's `PanicException`, never an abort.

use crest_coreset::facility::Optimizer;
use crest_coreset::similarity::Kernel;
use crest_coreset::weights::WeightMode;
use crest_coreset::{SelectConfig, Selector};
use crest_env::drive::DriveEnv;
use crest_env::{Env, EnvError, Info, Step, VecEnv};
use numpy::{
    PyArray1, PyArray3, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyReadwriteArray1, PyReadwriteArray2, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyKeyError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rand::SeedableRng;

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

/// MetaDrive's `info` of a step (its keys and Python types), or `{}` for other envs.
fn info_dict<'py>(py: Python<'py>, info: &Info) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let Some(di) = &info.drive else { return Ok(d) };
    let ev = info.events;
    use crest_env::Event;
    for e in [
        Event::ArriveDest,
        Event::OutOfRoad,
        Event::CrashVehicle,
        Event::CrashObject,
        Event::CrashBuilding,
        Event::CrashSidewalk,
        Event::MaxStep,
    ] {
        d.set_item(e.name(), ev.contains(e))?;
    }
    d.set_item("crash_human", false)?;
    d.set_item("crash", di.crash)?;
    d.set_item("route_completion", di.route_completion)?;
    d.set_item("velocity", di.velocity)?;
    d.set_item("steering", di.steering)?;
    d.set_item("acceleration", di.acceleration)?;
    d.set_item("step_reward", di.step_reward)?;
    // MetaDrive's costs are ints with its default (integer) cost settings.
    if di.cost.fract() == 0.0 && di.cost.abs() < 1e15 {
        d.set_item("cost", di.cost as i64)?;
    } else {
        d.set_item("cost", di.cost)?;
    }
    d.set_item("episode_reward", di.episode_reward)?;
    d.set_item("episode_length", di.episode_length)?;
    d.set_item("env_seed", di.env_seed)?;
    Ok(d)
}

/// Gymnasium's `(obs, reward, terminated, truncated, info)`.
type StepTuple<'py> = (Bound<'py, PyArray1<f32>>, f64, bool, bool, Bound<'py, PyDict>);

/// A single env: `reset`, `step`, `render` over numpy arrays.
#[pyclass(module = "crest_rl._native", unsendable)]
struct NativeEnv {
    inner: Inner,
    obs: Vec<f32>,
}

#[pymethods]
impl NativeEnv {
    #[new]
    fn new(id: &str, kwargs: Vec<(String, String)>) -> PyResult<Self> {
        let inner = Inner::open(id, &kwargs).map_err(py_err)?;
        let obs = vec![0.0; inner.env_ref().observation_space().dim()];
        Ok(Self { inner, obs })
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

/// `n` copies of an env as crest-env's `VecEnv`: one call steps all of them with the GIL
/// released (in parallel when `threaded`), writing into the caller's numpy arrays. A finished
/// copy is reset in the same step: `obs` holds its next episode's start and `final_obs` its
/// last observation.
#[pyclass(module = "crest_rl._native", unsendable)]
struct NativeVecEnv {
    venv: VecEnv,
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

#[pymethods]
impl NativeVecEnv {
    #[new]
    #[pyo3(signature = (id, kwargs, num_envs, threaded=true))]
    fn new(id: &str, kwargs: Vec<(String, String)>, num_envs: usize, threaded: bool) -> PyResult<Self> {
        if !(1..=MAX_ENVS).contains(&num_envs) {
            return Err(PyValueError::new_err(format!("num_envs must lie in 1..={MAX_ENVS}, got {num_envs}")));
        }
        let pairs: Vec<(&str, &str)> = kwargs.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
        let envs = (0..num_envs).map(|_| crest_env::make_with(id, pairs.iter().copied())).collect::<Result<Vec<_>, _>>().map_err(py_err)?;
        Ok(Self { venv: VecEnv::new(envs, threaded) })
    }

    fn num_envs(&self) -> usize {
        self.venv.len()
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

    /// Resets copy `i` with `seed + i` and writes the observations into `obs` `[n × obs_dim]`.
    fn reset(&mut self, py: Python<'_>, seed: u64, mut obs: PyReadwriteArray2<'_, f32>) -> PyResult<()> {
        let (n, d) = (self.venv.len(), self.venv.obs_dim());
        let out = rows(&mut obs, n, d, "obs")?;
        let venv = &mut self.venv;
        py.allow_threads(|| venv.reset(seed)).map_err(py_err)?;
        out.copy_from_slice(&self.venv.obs);
        Ok(())
    }

    /// Steps every copy with its row of `actions` and writes the results into the arrays;
    /// returns the indices of the copies whose episode ended (their `final_obs` rows are set).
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
        let (o, r, te, tr, f) = (
            rows(&mut obs, n, d, "obs")?,
            vector(&mut rewards, n, "rewards")?,
            vector(&mut terminated, n, "terminated")?,
            vector(&mut truncated, n, "truncated")?,
            rows(&mut final_obs, n, d, "final_obs")?,
        );
        let venv = &mut self.venv;
        py.allow_threads(|| -> Result<Vec<usize>, EnvError> {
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
        .map_err(py_err)
    }

    /// MetaDrive's `info` of copy `i`'s last step (`{}` for other envs).
    fn info<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyDict>> {
        let s = self.venv.steps.get(i).ok_or_else(|| PyValueError::new_err(format!("env index {i} of {}", self.venv.len())))?;
        info_dict(py, &s.info)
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
