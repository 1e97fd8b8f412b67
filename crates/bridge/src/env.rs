//! [`BridgeEnv`]: a Python env behind [`Env`].

use crate::protocol::{self, Reply, Request};
use crate::worker::Worker;
use crate::{BridgeOptions, Kind, parse_id};
use crest_env::api::validate_action;
use crest_env::drive::DriveConfig;
use crest_env::{BoxSpace, DriveInfo, Env, EnvError, Event, EventSet, Info, Step};
use serde_json::{Map, Value};

/// One Gymnasium or MetaDrive env hosted by a Python worker process
/// (`python/runtime/crest_worker.py`), which it starts and owns: dropping it closes the env and ends
/// the process.
pub struct BridgeEnv {
    id: String,
    kind: Kind,
    worker: Worker,
    obs_space: BoxSpace,
    act_space: BoxSpace,
    max_episode_steps: usize,
    last_env_step_ns: u64,
    last_info: String,
    python_version: String,
}

/// A worker that was sent its init request and has not answered yet (so N workers start in
/// parallel).
pub(crate) struct Pending {
    id: String,
    kind: Kind,
    worker: Worker,
}

/// Checks the values of the keys that the built-in clone also has (MetaDrive accepts, e.g.,
/// `traffic_density=-3` and then misbehaves); keys only MetaDrive knows go to it unchecked.
fn check_against_clone(id: &str, overrides: &[[&str; 2]]) -> Result<(), EnvError> {
    let mut cfg = DriveConfig::preset(id).unwrap_or_default();
    for [k, v] in overrides {
        if DriveConfig::knows(k) {
            cfg.set(k, v)?;
        }
    }
    cfg.check_values()
}

impl Pending {
    pub(crate) fn start<'a>(
        id: &str,
        overrides: impl IntoIterator<Item = (&'a str, &'a str)>,
        opts: &BridgeOptions,
    ) -> Result<Self, EnvError> {
        let (kind, inner) = parse_id(id)?;
        let overrides: Vec<[&str; 2]> = overrides.into_iter().map(|(k, v)| [k, v]).collect();
        if kind == Kind::MetaDrive {
            check_against_clone(inner, &overrides).map_err(|e| match e {
                EnvError::Config(m) => EnvError::Config(format!("{id}: {m}")),
                e => e,
            })?;
        }
        let root = match &opts.root {
            Some(r) => r.clone(),
            None => crate::find_root()?,
        };
        let script = root.join(crate::WORKER_SCRIPT);
        if !script.is_file() {
            return Err(EnvError::Runtime(format!("the bridge's Python worker `{}` does not exist", script.display())));
        }
        let python = opts.python.clone().unwrap_or_else(|| crate::find_python(&root));
        if python.components().count() > 1 && !python.exists() {
            return Err(EnvError::Runtime(format!(
                "no Python interpreter at `{}` for `{id}`: run scripts/setup-python to create the venv \
                 (or set CREST_PYTHON)",
                python.display()
            )));
        }
        let timeout = match opts.timeout {
            Some(t) => t,
            None => crate::default_timeout()?,
        };
        let mut worker = Worker::spawn(&python, &script, id, timeout)?;
        let kind_name = match kind {
            Kind::Gym => "gym",
            Kind::MetaDrive => "metadrive",
        };
        let spec = serde_json::json!({ "kind": kind_name, "id": inner, "overrides": overrides }).to_string();
        protocol::encode_request(&Request::Init { spec: &spec }, &mut worker.wbuf);
        worker.send()?;
        Ok(Self { id: id.to_string(), kind, worker })
    }

    pub(crate) fn finish(mut self) -> Result<BridgeEnv, EnvError> {
        let id = self.id;
        self.worker.recv()?;
        let hello = match protocol::decode_reply(self.worker.payload(), 0) {
            Ok(Reply::Hello(h)) => h,
            Ok(Reply::Error { code, message }) => return Err(worker_error(&id, code, message, &self.worker)),
            Ok(other) => return Err(self.worker.broken(format!("expected its spaces, got {other:?}"))),
            Err(e) => return Err(self.worker.broken(e)),
        };
        let python_version = serde_json::from_str::<Value>(&hello.meta)
            .ok()
            .and_then(|m| m.get("python").and_then(Value::as_str).map(str::to_string))
            .unwrap_or_default();
        let steps = hello.max_episode_steps;
        Ok(BridgeEnv {
            id,
            kind: self.kind,
            worker: self.worker,
            obs_space: BoxSpace::new(hello.obs_low, hello.obs_high),
            act_space: BoxSpace::new(hello.act_low, hello.act_high),
            max_episode_steps: if steps == 0 { usize::MAX } else { usize::try_from(steps).unwrap_or(usize::MAX) },
            last_env_step_ns: 0,
            last_info: String::new(),
            python_version,
        })
    }
}

fn worker_error(id: &str, code: u8, message: &str, worker: &Worker) -> EnvError {
    match code {
        protocol::CODE_UNKNOWN_ID => EnvError::UnknownId(id.to_string()),
        protocol::CODE_BAD_CONFIG => EnvError::Config(format!("{id}: {message}")),
        protocol::CODE_MISSING_PACKAGE => {
            EnvError::Runtime(format!("{id}: {message}; run scripts/setup-python to install the pinned Python packages"))
        }
        // A Python exception arrives with its traceback (lines after the first), indented here.
        _ if message.contains('\n') => {
            let (first, rest) = message.split_once('\n').unwrap_or((message, ""));
            let tb: Vec<String> = rest.lines().map(|l| format!("  {l}")).collect();
            EnvError::Runtime(format!("{id}: {first}\n{}", tb.join("\n")))
        }
        _ => EnvError::Runtime(format!("{id}: {message}\n{}", worker.stderr_tail())),
    }
}

impl BridgeEnv {
    /// Starts a worker hosting `id` (`gym:<Gymnasium id>` or `metadrive:<id>`) with
    /// `key=value` overrides; see [`crate::make`].
    pub fn new<'a>(id: &str, overrides: impl IntoIterator<Item = (&'a str, &'a str)>, opts: &BridgeOptions) -> Result<Self, EnvError> {
        Pending::start(id, overrides, opts)?.finish()
    }

    /// The worker's process id.
    pub fn worker_pid(&self) -> u32 {
        self.worker.pid()
    }

    /// How long the hosted env's own `step` took in the last [`Env::step`] [ns], as the worker
    /// measured it; the rest of the step's wall time is the bridge's overhead.
    pub fn last_env_step_ns(&self) -> u64 {
        self.last_env_step_ns
    }

    /// The last reset's or step's info dict as JSON (its JSON-representable scalar entries).
    pub fn last_info_json(&self) -> &str {
        &self.last_info
    }

    /// The worker's Python version (e.g. `3.11.7`).
    pub fn python_version(&self) -> &str {
        &self.python_version
    }

    /// Sends the request in the worker's buffer and reads the observation reply (to a reset or
    /// a restore; `what` names it in errors) into `obs`, keeping its info in `last_info`.
    fn call_for_obs(&mut self, obs: &mut [f32], what: &str) -> Result<(), EnvError> {
        self.worker.call()?;
        match protocol::decode_reply(self.worker.payload(), obs.len()) {
            Ok(Reply::Reset { obs: o, info }) => {
                protocol::read_f32s(o, obs);
                self.last_info.clear();
                self.last_info.push_str(info);
                Ok(())
            }
            Ok(Reply::Error { code, message }) => Err(worker_error(&self.id, code, message, &self.worker)),
            Ok(other) => {
                let m = format!("expected a {what} reply, got {other:?}");
                Err(self.worker.broken(m))
            }
            Err(e) => Err(self.worker.broken(e)),
        }
    }

    fn check_obs_len(&self, obs: &[f32]) -> Result<(), EnvError> {
        if obs.len() != self.obs_space.dim() {
            return Err(EnvError::Runtime(format!("observation buffer has {} values, expected {}", obs.len(), self.obs_space.dim())));
        }
        Ok(())
    }

    /// Events and drive info of an info dict: MetaDrive's keys for `metadrive:` ids; for
    /// `gym:` ids no events but `max_step` on truncation (Gymnasium's `TimeLimit`).
    fn info_of(kind: Kind, info: &str, truncated: bool) -> Info {
        let mut out = Info::default();
        match kind {
            Kind::Gym => {
                if truncated {
                    out.events.insert(Event::MaxStep);
                }
            }
            Kind::MetaDrive => {
                let map: Map<String, Value> = serde_json::from_str(info).unwrap_or_default();
                out.events = metadrive_events(&map);
                out.drive = Some(drive_info(&map));
            }
        }
        out
    }
}

/// MetaDrive's event flags (`arrive_dest`, `out_of_road`, `crash_*`, `max_step`).
pub fn metadrive_events(info: &Map<String, Value>) -> EventSet {
    let on = |k: &str| info.get(k).is_some_and(|v| v.as_bool().unwrap_or_else(|| v.as_f64().is_some_and(|x| x != 0.0)));
    [
        Event::ArriveDest,
        Event::OutOfRoad,
        Event::CrashVehicle,
        Event::CrashObject,
        Event::CrashSidewalk,
        Event::CrashBuilding,
        Event::MaxStep,
    ]
    .into_iter()
    .filter(|e| on(e.name()))
    .collect()
}

/// MetaDrive's numeric info keys; a missing key reads 0.
pub fn drive_info(info: &Map<String, Value>) -> DriveInfo {
    let f = |k: &str| info.get(k).and_then(Value::as_f64).unwrap_or(0.0);
    let u = |k: &str| info.get(k).and_then(|v| v.as_u64().or_else(|| v.as_f64().map(|x| x.max(0.0) as u64))).unwrap_or(0);
    DriveInfo {
        env_seed: u("env_seed"),
        route_completion: f("route_completion"),
        velocity: f("velocity"),
        steering: f("steering"),
        acceleration: f("acceleration"),
        cost: f("cost"),
        step_reward: f("step_reward"),
        episode_reward: f("episode_reward"),
        episode_length: u("episode_length"),
        crash: info.get("crash").and_then(Value::as_bool).unwrap_or(false),
        total_cost: info.get("total_cost").and_then(Value::as_f64),
    }
}

impl Env for BridgeEnv {
    fn id(&self) -> &str {
        &self.id
    }
    fn observation_space(&self) -> &BoxSpace {
        &self.obs_space
    }
    fn action_space(&self) -> &BoxSpace {
        &self.act_space
    }
    fn max_episode_steps(&self) -> usize {
        self.max_episode_steps
    }

    fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<Info, EnvError> {
        self.check_obs_len(obs)?;
        protocol::encode_request(&Request::Reset { seed }, &mut self.worker.wbuf);
        self.call_for_obs(obs, "reset")?;
        Ok(Self::info_of(self.kind, &self.last_info, false))
    }

    /// The hosted env pickled by the worker (Gymnasium envs whose state pickles, e.g. classic
    /// control); `None` for MetaDrive, for an env that does not pickle, or a dead worker.
    fn snapshot(&mut self) -> Option<Vec<u8>> {
        protocol::encode_request(&Request::Snapshot, &mut self.worker.wbuf);
        self.worker.call().ok()?;
        match protocol::decode_reply(self.worker.payload(), self.obs_space.dim()) {
            Ok(Reply::State { bytes }) => Some(bytes.to_vec()),
            _ => None,
        }
    }

    fn restore(&mut self, state: &[u8], obs: &mut [f32]) -> Result<(), EnvError> {
        self.check_obs_len(obs)?;
        protocol::encode_request(&Request::Restore { state }, &mut self.worker.wbuf);
        self.call_for_obs(obs, "restore")
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Result<Step, EnvError> {
        validate_action(action, self.act_space.dim())?;
        self.check_obs_len(obs)?;
        protocol::encode_step_clipped(action, &self.act_space.low, &self.act_space.high, &mut self.worker.wbuf);
        self.worker.call()?;
        match protocol::decode_reply(self.worker.payload(), obs.len()) {
            Ok(Reply::Step { reward, terminated, truncated, env_step_ns, obs: o, info }) => {
                protocol::read_f32s(o, obs);
                self.last_env_step_ns = env_step_ns;
                self.last_info.clear();
                self.last_info.push_str(info);
                Ok(Step { reward, terminated, truncated, info: Self::info_of(self.kind, info, truncated) })
            }
            Ok(Reply::Error { code, message }) => {
                let e = worker_error(&self.id, code, message, &self.worker);
                Err(e)
            }
            Ok(other) => {
                let m = format!("expected a step reply, got {other:?}");
                Err(self.worker.broken(m))
            }
            Err(e) => Err(self.worker.broken(e)),
        }
    }
}
