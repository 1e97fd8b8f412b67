//! The worker subprocess: spawning, framed I/O, its stderr tail, and a clear error when it
//! dies.

use crate::protocol;
use crest_env::EnvError;
use std::collections::VecDeque;
use std::fmt::Display;
use std::io::{BufRead, BufReader, Read, Write};
use std::path::Path;
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Lines of the worker's stderr kept for error messages.
const TAIL_LINES: usize = 60;
/// Largest reply accepted [bytes]; anything bigger is a broken stream.
const MAX_FRAME: usize = 1 << 30;

pub(crate) struct Worker {
    /// The full env id (`gym:...`), for messages.
    pub(crate) id: String,
    child: Child,
    stdin: Option<ChildStdin>,
    stdout: BufReader<ChildStdout>,
    tail: Arc<Mutex<VecDeque<String>>>,
    stderr_thread: Option<JoinHandle<()>>,
    /// The request being sent.
    pub(crate) wbuf: Vec<u8>,
    rbuf: Vec<u8>,
    /// Why the worker is gone, once it is.
    dead: Option<String>,
    /// How long one reply may take.
    timeout: Duration,
}

impl Worker {
    /// Starts `python script`; stdin/stdout carry the protocol, stderr is drained into a tail
    /// (and echoed to this process's stderr when `CREST_BRIDGE_STDERR=1`).
    pub(crate) fn spawn(python: &Path, script: &Path, id: &str, timeout: Duration) -> Result<Self, EnvError> {
        let start = || {
            Command::new(python)
                .arg(script)
                .env("PYTHONDONTWRITEBYTECODE", "1")
                .env("PYTHONUNBUFFERED", "1")
                .stdin(Stdio::piped())
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
        };
        // "Text file busy" is transient on Linux: an interpreter (or wrapper script) written just
        // now can still be open for writing in a process another thread is forking. Retry briefly.
        let mut child = (0..20)
            .map(|k| {
                if k > 0 {
                    std::thread::sleep(std::time::Duration::from_millis(10 * k));
                }
                start()
            })
            .find(|r| !matches!(r, Err(e) if e.kind() == std::io::ErrorKind::ExecutableFileBusy))
            .unwrap_or_else(start)
            .map_err(|e| {
                EnvError::Runtime(format!(
                    "cannot start the Python interpreter `{}` for `{id}`: {e}; run scripts/setup-python \
                     (or point CREST_PYTHON at a Python with gymnasium and metadrive-simulator)",
                    python.display()
                ))
            })?;
        let (stdin, stdout, stderr) = (child.stdin.take(), child.stdout.take(), child.stderr.take());
        let (stdin, stdout, stderr) = (stdin.expect("piped"), stdout.expect("piped"), stderr.expect("piped"));
        let tail = Arc::new(Mutex::new(VecDeque::with_capacity(TAIL_LINES)));
        let echo = std::env::var_os("CREST_BRIDGE_STDERR").is_some_and(|v| v == "1");
        let t = Arc::clone(&tail);
        let stderr_thread = std::thread::Builder::new()
            .name("crest-bridge-stderr".into())
            .spawn(move || {
                let mut r = BufReader::new(stderr);
                let mut line = Vec::new();
                while r.read_until(b'\n', &mut line).is_ok_and(|n| n > 0) {
                    let s = String::from_utf8_lossy(&line).trim_end().to_string();
                    if echo {
                        eprintln!("[worker] {s}");
                    }
                    let mut q = t.lock().unwrap_or_else(|p| p.into_inner());
                    if q.len() == TAIL_LINES {
                        q.pop_front();
                    }
                    q.push_back(s);
                    line.clear();
                }
            })
            .map_err(|e| EnvError::Runtime(format!("cannot start the stderr reader for `{id}`: {e}")))?;
        Ok(Self {
            id: id.to_string(),
            child,
            stdin: Some(stdin),
            stdout: BufReader::with_capacity(1 << 16, stdout),
            tail,
            stderr_thread: Some(stderr_thread),
            wbuf: Vec::with_capacity(256),
            rbuf: Vec::with_capacity(4096),
            dead: None,
            timeout,
        })
    }

    /// The worker's process id.
    pub(crate) fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Sends the frame in `wbuf`.
    pub(crate) fn send(&mut self) -> Result<(), EnvError> {
        if let Some(m) = &self.dead {
            return Err(EnvError::Runtime(m.clone()));
        }
        let stdin = self.stdin.as_mut().expect("stdin is open while the worker lives");
        if let Err(e) = stdin.write_all(&self.wbuf).and_then(|_| stdin.flush()) {
            return Err(self.died("stopped reading requests", e));
        }
        Ok(())
    }

    /// The payload of the last reply read.
    pub(crate) fn payload(&self) -> &[u8] {
        &self.rbuf
    }

    /// Reads one reply frame (see [`Worker::payload`]).
    pub(crate) fn recv(&mut self) -> Result<(), EnvError> {
        if let Some(m) = &self.dead {
            return Err(EnvError::Runtime(m.clone()));
        }
        if self.stdout.buffer().is_empty() && !self.readable_within(self.timeout) {
            let _ = self.child.kill();
            let s = self.timeout.as_secs_f64();
            return Err(self
                .died(&format!("sent no reply for {s} s and was killed as hung (set CREST_BRIDGE_TIMEOUT_S to wait longer)"), "timeout"));
        }
        let mut hdr = [0u8; 4];
        if let Err(e) = self.stdout.read_exact(&mut hdr) {
            return Err(self.died("closed its output", e));
        }
        let n = u32::from_le_bytes(hdr) as usize;
        if n == 0 || n > MAX_FRAME {
            return Err(self.died("sent a broken frame", format!("length {n}")));
        }
        self.rbuf.resize(n, 0);
        if let Err(e) = self.stdout.read_exact(&mut self.rbuf) {
            return Err(self.died("closed its output mid-message", e));
        }
        Ok(())
    }

    /// Whether the worker's stdout has data (or was closed) within `timeout`.
    fn readable_within(&self, timeout: Duration) -> bool {
        use std::os::fd::AsRawFd;
        let fd = self.stdout.get_ref().as_raw_fd();
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let mut p = libc::pollfd { fd, events: libc::POLLIN, revents: 0 };
            let ms = left.as_millis().min(i32::MAX as u128) as i32;
            // SAFETY: `p` is one valid pollfd for the duration of the call.
            let r = unsafe { libc::poll(&mut p, 1, ms) };
            if r > 0 {
                return true;
            }
            let interrupted = r < 0 && std::io::Error::last_os_error().kind() == std::io::ErrorKind::Interrupted;
            if r < 0 && !interrupted {
                // poll itself failed: let the read report what is wrong.
                return true;
            }
            if left.is_zero() {
                return false;
            }
        }
    }

    /// Sends `wbuf` and reads the reply.
    pub(crate) fn call(&mut self) -> Result<(), EnvError> {
        self.send()?;
        self.recv()
    }

    /// Marks the worker dead after a protocol violation (kills it) and returns the error.
    pub(crate) fn broken(&mut self, what: impl Display) -> EnvError {
        let _ = self.child.kill();
        self.died("broke the protocol", what)
    }

    /// The last stderr lines, indented, or a note that there were none.
    pub(crate) fn stderr_tail(&self) -> String {
        let q = self.tail.lock().unwrap_or_else(|p| p.into_inner());
        if q.is_empty() {
            return "  (no stderr output)".to_string();
        }
        q.iter().map(|l| format!("  {l}")).collect::<Vec<_>>().join("\n")
    }

    /// Records the worker's death (waiting briefly for its exit status and last stderr
    /// lines) and returns the error every later call repeats.
    fn died(&mut self, what: &str, err: impl Display) -> EnvError {
        let deadline = Instant::now() + Duration::from_secs(2);
        let status = loop {
            match self.child.try_wait() {
                Ok(Some(s)) => break format!("it exited with {s}"),
                Ok(None) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(10)),
                Ok(None) => {
                    let _ = self.child.kill();
                    let _ = self.child.wait();
                    break "it did not exit and was killed".to_string();
                }
                Err(e) => break format!("its status is unknown ({e})"),
            }
        };
        let drained = Instant::now() + Duration::from_millis(500);
        while self.stderr_thread.as_ref().is_some_and(|t| !t.is_finished()) && Instant::now() < drained {
            std::thread::sleep(Duration::from_millis(5));
        }
        let msg = format!(
            "the Python worker of `{}` (pid {}) {what} ({err}); {status}. Its last stderr lines:\n{}",
            self.id,
            self.child.id(),
            self.stderr_tail()
        );
        self.dead = Some(msg.clone());
        self.stdin = None;
        EnvError::Runtime(msg)
    }

    /// Asks the worker to close its env and exit; kills it if it has not within `grace`.
    pub(crate) fn shutdown(&mut self, grace: Duration) {
        if self.dead.is_none() {
            protocol::encode_request(&protocol::Request::Close, &mut self.wbuf);
            if let Some(stdin) = self.stdin.as_mut() {
                let _ = stdin.write_all(&self.wbuf).and_then(|_| stdin.flush());
            }
        }
        self.stdin = None; // EOF: the worker exits even if it missed the close request
        let deadline = Instant::now() + grace;
        loop {
            match self.child.try_wait() {
                Ok(Some(_)) | Err(_) => break,
                Ok(None) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(5)),
                Ok(None) => {
                    let _ = self.child.kill();
                    let _ = self.child.wait();
                    break;
                }
            }
        }
        self.dead.get_or_insert_with(|| format!("the Python worker of `{}` was closed", self.id));
        if let Some(t) = self.stderr_thread.take()
            && t.is_finished()
        {
            let _ = t.join();
        }
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        self.shutdown(Duration::from_secs(3));
    }
}
