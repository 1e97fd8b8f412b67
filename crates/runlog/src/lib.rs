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
        let lock = Self::lock(root)?;
        let others = fs::read_dir(root).map_err(io)?.filter_map(|e| e.ok()).any(|e| e.file_name() != LOCK_FILE);
        if others {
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

/// Writes `bytes` to `path` through `<path>.tmp` and a rename; the temporary file is removed
/// when writing fails (a full disk leaves nothing behind).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    let r = fs::write(&tmp, bytes).and_then(|_| fs::rename(&tmp, path));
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
    /// Takes the lock on `path` (created if absent), or fails at once, naming the PID that holds it.
    pub fn acquire(path: &Path) -> io::Result<DirLock> {
        use std::io::{Read, Seek, Write};
        use std::os::fd::AsRawFd;
        let mut file = fs::OpenOptions::new().read(true).write(true).create(true).truncate(false).open(path)?;
        // SAFETY: `flock` on a file descriptor this function owns; no memory is shared.
        if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } != 0 {
            let mut pid = String::new();
            let _ = file.read_to_string(&mut pid);
            return Err(io::Error::new(
                io::ErrorKind::WouldBlock,
                format!("{} is in use by PID {}", path.display(), pid.trim().parse::<u32>().map_or("?".into(), |p| p.to_string())),
            ));
        }
        file.set_len(0)?;
        file.rewind()?;
        write!(file, "{}", std::process::id())?;
        file.flush()?;
        Ok(DirLock { _file: file })
    }
}

/// Writes a JSON value as pretty text with a trailing newline.
pub fn to_json<T: serde::Serialize>(value: &T) -> Vec<u8> {
    let mut v = serde_json::to_vec_pretty(value).expect("plain data serialises");
    v.push(b'\n');
    v
}
