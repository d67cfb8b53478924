//! One run per output folder: an advisory lock (`flock`, via `File::try_lock`) on
//! `<out>/.dovetail.lock`, held for the run's lifetime and released by the kernel even when the
//! process is killed. The file records the holder's pid and start time (RFC 3339, UTC) for the
//! message.
//! Must not: wait (a nightly run that finds the folder busy reports it and exits).

use std::io::Write;
use std::path::{Path, PathBuf};

use super::PipelineError;

/// A held lock; released on drop (or when the process dies).
#[derive(Debug)]
pub struct OutputLock {
    _file: std::fs::File,
    pub path: PathBuf,
}

/// Takes the lock named `name` in `dir` (created if needed).
pub fn acquire(dir: &Path, name: &str) -> Result<OutputLock, PipelineError> {
    std::fs::create_dir_all(dir).map_err(PipelineError::io(dir))?;
    let path = dir.join(name);
    let mut file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .map_err(PipelineError::io(&path))?;
    match file.try_lock() {
        Ok(()) => {}
        Err(std::fs::TryLockError::WouldBlock) => {
            let holder = std::fs::read_to_string(&path).unwrap_or_default().trim().to_string();
            return Err(PipelineError::Locked {
                dir: dir.into(),
                lock: path,
                holder: if holder.is_empty() { "unknown".into() } else { holder },
            });
        }
        Err(std::fs::TryLockError::Error(e)) => return Err(PipelineError::Io { path, source: e }),
    }
    file.set_len(0).map_err(PipelineError::io(&path))?;
    let _ = writeln!(file, "pid {} since {}", std::process::id(), crate::time::UtcNs::now().to_rfc3339());
    Ok(OutputLock { _file: file, path })
}
