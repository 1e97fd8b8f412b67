//! `crest-runlog`: everything a run writes to disk.
//!
//! A run directory holds `config.toml`, `progress.csv` (the paper's columns, then extras),
//! `episodes.csv`, `eval.csv`, `summary.json` and `checkpoints/*.safetensors`. CSV schemas are
//! fixed when a file opens, rows are flushed as they are written, and files are created only
//! inside a directory that was empty or absent, so nothing of an earlier run is overwritten.

pub mod csv;
pub mod plot;
pub mod progress_bar;
pub mod results;
pub mod stats;
pub mod tfevents;

use std::fs;
use std::io;
use std::path::{Path, PathBuf};

pub use csv::CsvWriter;
pub use progress_bar::ProgressBar;

/// Why a run directory cannot be used.
#[derive(Debug)]
pub enum RunDirError {
    /// The directory exists and holds files.
    NotEmpty(PathBuf),
    /// The path exists but is not a directory.
    NotADirectory(PathBuf),
    /// Another process holds the directory's lock.
    InUse(PathBuf, String),
    /// Creating or writing failed.
    Io(PathBuf, io::Error),
}

impl std::fmt::Display for RunDirError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunDirError::NotEmpty(p) => write!(f, "output directory {} is not empty (choose a new --out)", p.display()),
            RunDirError::NotADirectory(p) => write!(f, "output path {} exists and is not a directory", p.display()),
            RunDirError::InUse(p, who) => write!(f, "run directory {} is in use by {who}", p.display()),
            RunDirError::Io(p, e) => write!(f, "cannot write {}: {e}", p.display()),
        }
    }
}

impl std::error::Error for RunDirError {}

/// The lock file inside a run directory, held by the one process that writes or reads the run.
pub const LOCK_FILE: &str = ".lock";

/// A run's output directory, locked ([`DirLock`] on [`LOCK_FILE`]) while this value lives.
#[derive(Debug, Clone)]
pub struct RunDir {
    root: PathBuf,
    _lock: std::sync::Arc<DirLock>,
}

/// A shared (reader's) lock on a run directory: no writer can claim or resume it meanwhile.
#[derive(Debug)]
pub struct ReadLock {
    _lock: Option<DirLock>,
}

impl ReadLock {
    /// Takes the shared lock of the run directory `root`; fails if a run is writing it.
    pub fn acquire(root: &Path) -> Result<ReadLock, RunDirError> {
        match DirLock::acquire_shared(&root.join(LOCK_FILE)) {
            Ok(l) => Ok(ReadLock { _lock: l }),
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                Err(RunDirError::InUse(root.to_path_buf(), e.to_string().rsplit(" by ").next().unwrap_or("another process").to_string()))
            }
            Err(e) => Err(RunDirError::Io(root.join(LOCK_FILE), e)),
        }
    }
}

impl RunDir {
    /// Creates `root` (and its parents), which must be absent or an empty directory, and locks
    /// it: of two processes claiming one directory at the same instant, exactly one wins and
    /// the other gets [`RunDirError::InUse`] or [`RunDirError::NotEmpty`].
    pub fn create(root: &Path) -> Result<RunDir, RunDirError> {
        let io = |e| RunDirError::Io(root.to_path_buf(), e);
        if let Some(parent) = root.parent().filter(|p| !p.as_os_str().is_empty()) {
            fs::create_dir_all(parent).map_err(io)?;
        }
        match fs::create_dir(root) {
            Ok(()) => {}
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {
                if !root.is_dir() {
                    return Err(RunDirError::NotADirectory(root.to_path_buf()));
                }
            }
            Err(e) => return Err(io(e)),
        }
        let others = || -> Result<bool, RunDirError> {
            Ok(fs::read_dir(root).map_err(io)?.filter_map(|e| e.ok()).any(|e| e.file_name() != LOCK_FILE))
        };
        // Checked before the lock file is made (a user's directory gets no stray file) and
        // again under the lock (the winner of a race may have written since).
        if others()? {
            return Err(RunDirError::NotEmpty(root.to_path_buf()));
        }
        let lock = Self::lock(root)?;
        if others()? {
            return Err(RunDirError::NotEmpty(root.to_path_buf()));
        }
        fs::create_dir_all(root.join("checkpoints")).map_err(io)?;
        Ok(RunDir { root: root.to_path_buf(), _lock: lock })
    }

    fn lock(root: &Path) -> Result<std::sync::Arc<DirLock>, RunDirError> {
        match DirLock::acquire(&root.join(LOCK_FILE)) {
            Ok(l) => Ok(std::sync::Arc::new(l)),
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                Err(RunDirError::InUse(root.to_path_buf(), e.to_string().rsplit(" by ").next().unwrap_or("another process").to_string()))
            }
            Err(e) => Err(RunDirError::Io(root.join(LOCK_FILE), e)),
        }
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.root
    }

    /// A path inside the directory.
    pub fn file(&self, name: &str) -> PathBuf {
        self.root.join(name)
    }

    /// Writes `bytes` to `name` atomically (a temporary file, then a rename), so a reader or a
    /// crash never sees half a file.
    pub fn write_atomic(&self, name: &str, bytes: &[u8]) -> Result<(), RunDirError> {
        let path = self.file(name);
        write_atomic(&path, bytes).map_err(|e| RunDirError::Io(path, e))
    }

    /// Reuses (and locks) the directory of an earlier run, to resume or evaluate it.
    pub fn open_existing(root: &Path) -> Result<RunDir, RunDirError> {
        if !root.is_dir() {
            return Err(RunDirError::NotADirectory(root.to_path_buf()));
        }
        Ok(RunDir { root: root.to_path_buf(), _lock: Self::lock(root)? })
    }

    /// Opens a CSV file with a fixed header.
    pub fn csv(&self, name: &str, header: &[&str]) -> Result<CsvWriter, RunDirError> {
        let path = self.file(name);
        CsvWriter::create(&path, header).map_err(|e| RunDirError::Io(path, e))
    }
}

/// The largest text file (config, CSV, JSON, actions) any command reads [bytes].
pub const MAX_TEXT_BYTES: u64 = 1 << 30;

/// Reads the regular file `path` whole, if it holds at most `max_bytes` bytes. A device (such
/// as `/dev/zero`, which never ends), a FIFO, a directory, or a larger file is an error before
/// anything is read, so no input can make a command read forever or run out of memory.
pub fn read_bounded(path: &Path, max_bytes: u64) -> io::Result<Vec<u8>> {
    use std::io::Read;
    // `metadata` first: opening a FIFO to read would block until something writes to it.
    let kind = fs::metadata(path)?.file_type();
    if !kind.is_file() {
        let what = if kind.is_dir() { "a directory" } else { "not a regular file (a device, FIFO or socket)" };
        return Err(io::Error::new(io::ErrorKind::InvalidInput, format!("{} is {what}", path.display())));
    }
    let file = fs::File::open(path)?;
    let len = file.metadata()?.len();
    if len > max_bytes {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("{} holds {len} bytes, more than the {max_bytes} this reads", path.display()),
        ));
    }
    let mut bytes = Vec::with_capacity(len as usize);
    file.take(max_bytes).read_to_end(&mut bytes)?;
    Ok(bytes)
}

/// [`read_bounded`] to [`MAX_TEXT_BYTES`], as UTF-8 text.
pub fn read_text(path: &Path) -> io::Result<String> {
    String::from_utf8(read_bounded(path, MAX_TEXT_BYTES)?)
        .map_err(|_| io::Error::new(io::ErrorKind::InvalidData, format!("{} is not UTF-8 text", path.display())))
}

/// Memory the kernel says is available for a new allocation [bytes] (`MemAvailable` of
/// `/proc/meminfo`); `None` where that is not known.
pub fn available_memory() -> Option<u64> {
    let m = fs::read_to_string("/proc/meminfo").ok()?;
    m.lines().find_map(|l| l.strip_prefix("MemAvailable:")?.trim().trim_end_matches("kB").trim().parse::<u64>().ok()).map(|kb| kb * 1024)
}

/// The largest checkpoint a command reads [bytes]: the memory available now, whose whole
/// file must fit beside what is decoded from it.
pub fn max_checkpoint_bytes() -> u64 {
    available_memory().map_or(u64::MAX, |b| b / 2)
}

/// Writes `bytes` to `path` through `<path>.<pid>.tmp`, synced to disk, and a rename; the
/// temporary file is removed when writing fails (a full disk leaves nothing behind).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    use std::io::Write;
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(format!(".{}.tmp", std::process::id()));
    let tmp = PathBuf::from(tmp);
    let r = fs::File::create(&tmp).and_then(|mut f| f.write_all(bytes).and_then(|_| f.sync_all())).and_then(|_| fs::rename(&tmp, path));
    if r.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    r
}

/// An exclusive advisory lock (`flock`) on a lock file, held until dropped; the kernel drops
/// it when the process dies, so a killed holder never leaves a stale lock.
#[derive(Debug)]
pub struct DirLock {
    _file: fs::File,
}

impl DirLock {
    /// Takes the exclusive lock on `path` (created if absent) and writes this PID into it, or
    /// fails at once: [`io::ErrorKind::WouldBlock`] naming the PID that holds it.
    pub fn acquire(path: &Path) -> io::Result<DirLock> {
        use std::io::{Seek, Write};
        let mut file = fs::OpenOptions::new().read(true).write(true).create(true).truncate(false).open(path)?;
        Self::flock(&file, path, libc::LOCK_EX)?;
        file.set_len(0)?;
        file.rewind()?;
        write!(file, "{}", std::process::id())?;
        file.flush()?;
        Ok(DirLock { _file: file })
    }

    /// Takes a shared lock on an existing `path` (for readers, such as `eval`): many readers
    /// at once, none while a writer holds it. `Ok(None)` when there is no lock file to take.
    pub fn acquire_shared(path: &Path) -> io::Result<Option<DirLock>> {
        let file = match fs::File::open(path) {
            Ok(f) => f,
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(e),
        };
        Self::flock(&file, path, libc::LOCK_SH)?;
        Ok(Some(DirLock { _file: file }))
    }

    fn flock(file: &fs::File, path: &Path, mode: libc::c_int) -> io::Result<()> {
        use std::os::fd::AsRawFd;
        // SAFETY: `flock` on a file descriptor the caller owns; no memory is shared.
        if unsafe { libc::flock(file.as_raw_fd(), mode | libc::LOCK_NB) } == 0 {
            return Ok(());
        }
        let err = io::Error::last_os_error();
        if err.raw_os_error() != Some(libc::EWOULDBLOCK) {
            return Err(io::Error::new(err.kind(), format!("cannot lock {}: {err}", path.display())));
        }
        let pid = fs::read_to_string(path).ok().and_then(|p| p.trim().parse::<u32>().ok()).map_or("?".into(), |p| p.to_string());
        Err(io::Error::new(io::ErrorKind::WouldBlock, format!("{} is in use by PID {pid}", path.display())))
    }
}

/// Writes a JSON value as pretty text with a trailing newline.
pub fn to_json<T: serde::Serialize>(value: &T) -> Vec<u8> {
    let mut v = serde_json::to_vec_pretty(value).expect("plain data serialises");
    v.push(b'\n');
    v
}
