//! The framed binary protocol between [`crate::BridgeEnv`] and `python/runtime/crest_worker.py`.
//!
//! Every message is `u32 length | payload` (little-endian); the payload's first byte names it.
//! Floats travel as little-endian `f32` arrays, `info` as JSON text. The worker's docstring is
//! the other half of this definition; both directions are encoded and decoded here so the
//! format can be tested without Python.

/// Error code of a worker reply: the env id does not exist.
pub const CODE_UNKNOWN_ID: u8 = 1;
/// Error code: the env's config (or `key=value` override) is invalid.
pub const CODE_BAD_CONFIG: u8 = 2;
/// Error code: the env failed while running.
pub const CODE_RUNTIME: u8 = 3;
/// Error code: a Python package the env needs is not installed.
pub const CODE_MISSING_PACKAGE: u8 = 4;

/// A request from the Rust side.
#[derive(Debug, Clone, PartialEq)]
pub enum Request<'a> {
    /// Builds the env; `spec` is `{"kind", "id", "overrides": [[k, v], ...]}` as JSON.
    Init {
        /// The JSON spec.
        spec: &'a str,
    },
    /// Starts an episode.
    Reset {
        /// Gymnasium's `reset(seed=...)`.
        seed: Option<u64>,
    },
    /// Applies an action.
    Step {
        /// The action.
        action: &'a [f32],
    },
    /// Asks for the env's whole state ([`Reply::State`], or [`Reply::NoState`] when it cannot
    /// be saved).
    Snapshot,
    /// Replaces the env's state by one [`Reply::State`] gave; the worker replies
    /// [`Reply::Reset`] with the current observation.
    Restore {
        /// The opaque state bytes.
        state: &'a [u8],
    },
    /// Closes the env; the worker replies [`Reply::Closed`] and exits.
    Close,
}

/// The env's spaces and limits, the worker's answer to [`Request::Init`].
#[derive(Debug, Clone, PartialEq)]
pub struct Hello {
    /// Observation lower bounds (flattened).
    pub obs_low: Vec<f32>,
    /// Observation upper bounds.
    pub obs_high: Vec<f32>,
    /// Action lower bounds (flattened).
    pub act_low: Vec<f32>,
    /// Action upper bounds.
    pub act_high: Vec<f32>,
    /// Gymnasium's `max_episode_steps` / MetaDrive's `horizon`; 0 = none.
    pub max_episode_steps: u64,
    /// Free-form JSON about the worker (e.g. the Python version).
    pub meta: String,
}

/// A reply from the worker. Observations stay as raw little-endian bytes so that decoding
/// a step allocates nothing; [`read_f32s`] copies them out.
#[derive(Debug, Clone, PartialEq)]
pub enum Reply<'a> {
    /// Answer to [`Request::Init`].
    Hello(Hello),
    /// Answer to [`Request::Reset`].
    Reset {
        /// `obs_dim` little-endian `f32`s.
        obs: &'a [u8],
        /// The info dict as JSON.
        info: &'a str,
    },
    /// Answer to [`Request::Step`].
    Step {
        /// Reward.
        reward: f64,
        /// Gymnasium's `terminated`.
        terminated: bool,
        /// Gymnasium's `truncated`.
        truncated: bool,
        /// How long the hosted env's own `step` took [ns].
        env_step_ns: u64,
        /// `obs_dim` little-endian `f32`s.
        obs: &'a [u8],
        /// The info dict as JSON.
        info: &'a str,
    },
    /// Answer to [`Request::Snapshot`]: the env's state (opaque bytes).
    State {
        /// The state.
        bytes: &'a [u8],
    },
    /// Answer to [`Request::Snapshot`] for an env that cannot be saved (e.g. MetaDrive).
    NoState {
        /// Why.
        reason: &'a str,
    },
    /// Answer to [`Request::Close`].
    Closed,
    /// Any failure.
    Error {
        /// One of the `CODE_*` constants.
        code: u8,
        /// What went wrong.
        message: &'a str,
    },
}

fn frame(buf: &mut Vec<u8>, body: impl FnOnce(&mut Vec<u8>)) {
    buf.clear();
    buf.extend_from_slice(&[0; 4]);
    body(buf);
    let n = (buf.len() - 4) as u32;
    buf[..4].copy_from_slice(&n.to_le_bytes());
}

fn put_f32s(buf: &mut Vec<u8>, xs: &[f32]) {
    buf.reserve(xs.len() * 4);
    xs.iter().for_each(|x| buf.extend_from_slice(&x.to_le_bytes()));
}

/// Copies little-endian `f32`s from `bytes` into `out` (`bytes.len() == 4 * out.len()`).
pub fn read_f32s(bytes: &[u8], out: &mut [f32]) {
    debug_assert_eq!(bytes.len(), out.len() * 4);
    out.iter_mut().zip(bytes.chunks_exact(4)).for_each(|(o, c)| *o = f32::from_le_bytes([c[0], c[1], c[2], c[3]]));
}

/// Writes `req` as one frame (length header included) into `buf`, replacing its content.
pub fn encode_request(req: &Request<'_>, buf: &mut Vec<u8>) {
    frame(buf, |b| match req {
        Request::Init { spec } => {
            b.push(b'I');
            b.extend_from_slice(spec.as_bytes());
        }
        Request::Reset { seed } => {
            b.push(b'R');
            b.push(seed.is_some() as u8);
            b.extend_from_slice(&seed.unwrap_or(0).to_le_bytes());
        }
        Request::Step { action } => {
            b.push(b'S');
            put_f32s(b, action);
        }
        Request::Snapshot => b.push(b'P'),
        Request::Restore { state } => {
            b.push(b'L');
            b.extend_from_slice(state);
        }
        Request::Close => b.push(b'C'),
    })
}

/// A step request whose action is `action` clipped to `[low, high]`, written straight into
/// `buf` (the hot path: no intermediate action buffer).
pub fn encode_step_clipped(action: &[f32], low: &[f32], high: &[f32], buf: &mut Vec<u8>) {
    frame(buf, |b| {
        b.push(b'S');
        b.reserve(action.len() * 4);
        for ((a, l), h) in action.iter().zip(low).zip(high) {
            b.extend_from_slice(&a.clamp(*l, *h).to_le_bytes());
        }
    })
}

struct Cursor<'a>(&'a [u8]);

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        if self.0.len() < n {
            return Err(format!("message too short: wanted {n} more bytes, {} left", self.0.len()));
        }
        let (h, t) = self.0.split_at(n);
        self.0 = t;
        Ok(h)
    }
    fn u8(&mut self) -> Result<u8, String> {
        Ok(self.take(1)?[0])
    }
    fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().expect("4 bytes")))
    }
    fn u64(&mut self) -> Result<u64, String> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().expect("8 bytes")))
    }
    fn f64(&mut self) -> Result<f64, String> {
        Ok(f64::from_le_bytes(self.take(8)?.try_into().expect("8 bytes")))
    }
    fn f32s(&mut self, n: usize) -> Result<Vec<f32>, String> {
        let bytes = self.take(n * 4)?;
        let mut v = vec![0.0; n];
        read_f32s(bytes, &mut v);
        Ok(v)
    }
    fn rest_str(&mut self) -> Result<&'a str, String> {
        let s = std::str::from_utf8(self.0).map_err(|e| format!("text is not UTF-8: {e}"))?;
        self.0 = &[];
        Ok(s)
    }
}

/// Decodes a reply payload (the frame without its length header). `obs_dim` is the
/// observation length (ignored for [`Reply::Hello`], which carries it).
pub fn decode_reply(payload: &[u8], obs_dim: usize) -> Result<Reply<'_>, String> {
    let mut c = Cursor(payload);
    let kind = c.u8()?;
    Ok(match kind {
        b'H' => {
            let n = c.u32()? as usize;
            let (obs_low, obs_high) = (c.f32s(n)?, c.f32s(n)?);
            let m = c.u32()? as usize;
            let (act_low, act_high) = (c.f32s(m)?, c.f32s(m)?);
            let max_episode_steps = c.u64()?;
            let meta = c.rest_str()?.to_string();
            Reply::Hello(Hello { obs_low, obs_high, act_low, act_high, max_episode_steps, meta })
        }
        b'O' => {
            let obs = c.take(obs_dim * 4)?;
            Reply::Reset { obs, info: c.rest_str()? }
        }
        b'T' => {
            let reward = c.f64()?;
            let (terminated, truncated) = (c.u8()? != 0, c.u8()? != 0);
            let env_step_ns = c.u64()?;
            let obs = c.take(obs_dim * 4)?;
            Reply::Step { reward, terminated, truncated, env_step_ns, obs, info: c.rest_str()? }
        }
        b'B' => Reply::State { bytes: c.take(payload.len() - 1)? },
        b'N' => Reply::NoState { reason: c.rest_str()? },
        b'K' => Reply::Closed,
        b'E' => {
            let code = c.u8()?;
            Reply::Error { code, message: c.rest_str()? }
        }
        k => return Err(format!("unknown reply kind {k:#04x}")),
    })
}

/// Writes a reply as one frame into `buf` (the worker's side; for tests and tools).
pub fn encode_reply(reply: &Reply<'_>, buf: &mut Vec<u8>) {
    frame(buf, |b| match reply {
        Reply::Hello(h) => {
            b.push(b'H');
            b.extend_from_slice(&(h.obs_low.len() as u32).to_le_bytes());
            put_f32s(b, &h.obs_low);
            put_f32s(b, &h.obs_high);
            b.extend_from_slice(&(h.act_low.len() as u32).to_le_bytes());
            put_f32s(b, &h.act_low);
            put_f32s(b, &h.act_high);
            b.extend_from_slice(&h.max_episode_steps.to_le_bytes());
            b.extend_from_slice(h.meta.as_bytes());
        }
        Reply::Reset { obs, info } => {
            b.push(b'O');
            b.extend_from_slice(obs);
            b.extend_from_slice(info.as_bytes());
        }
        Reply::Step { reward, terminated, truncated, env_step_ns, obs, info } => {
            b.push(b'T');
            b.extend_from_slice(&reward.to_le_bytes());
            b.push(*terminated as u8);
            b.push(*truncated as u8);
            b.extend_from_slice(&env_step_ns.to_le_bytes());
            b.extend_from_slice(obs);
            b.extend_from_slice(info.as_bytes());
        }
        Reply::State { bytes } => {
            b.push(b'B');
            b.extend_from_slice(bytes);
        }
        Reply::NoState { reason } => {
            b.push(b'N');
            b.extend_from_slice(reason.as_bytes());
        }
        Reply::Closed => b.push(b'K'),
        Reply::Error { code, message } => {
            b.push(b'E');
            b.push(*code);
            b.extend_from_slice(message.as_bytes());
        }
    })
}

/// Decodes a request payload (the worker's side; for tests and tools). A step's action is
/// returned in `action`.
pub fn decode_request<'a>(payload: &'a [u8], action: &'a mut Vec<f32>) -> Result<Request<'a>, String> {
    let mut c = Cursor(payload);
    Ok(match c.u8()? {
        b'I' => Request::Init { spec: c.rest_str()? },
        b'R' => {
            let has = c.u8()? != 0;
            let seed = c.u64()?;
            Request::Reset { seed: has.then_some(seed) }
        }
        b'S' => {
            let rest = c.take(payload.len() - 1)?;
            if rest.len() % 4 != 0 {
                return Err(format!("step action of {} bytes is not f32s", rest.len()));
            }
            action.resize(rest.len() / 4, 0.0);
            read_f32s(rest, action);
            Request::Step { action: action.as_slice() }
        }
        b'P' => Request::Snapshot,
        b'L' => Request::Restore { state: c.take(payload.len() - 1)? },
        b'C' => Request::Close,
        k => return Err(format!("unknown request kind {k:#04x}")),
    })
}
