//! Files that never end up half-written, and saves that never clobber what they should not.
//!
//! [`write_atomically`] writes to a temporary file in the same folder, flushes it to disk,
//! renames it over the destination (an atomic step on POSIX systems) and flushes the folder,
//! so an interrupted save leaves either the old file or the new one. It also:
//!
//! - refuses a destination that exists and is not a regular file (a symlink, a device, a
//!   folder, a pipe): a save replaces files, nothing else;
//! - keeps an existing file's permissions (a mode 600 file stays 600);
//! - names each temporary file uniquely (process id, a per-process counter), created with
//!   `create_new`, so two saves to one path, in threads or processes, never share one;
//! - removes the temporaries of earlier saves to the same path that were killed before they
//!   could clean up (files named like its own, whose process is gone, or older than a day
//!   where process ids cannot be checked).
//!
//! [`check_writable`] asks the same questions before a long computation whose result will be
//! saved, so that a bad destination fails at once and not after hours of training.

use std::fs::{File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, SystemTime};

/// Temporary files of one process get increasing numbers.
static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// Age after which a temporary of ours is stale when process ids cannot be checked.
const STALE_AGE: Duration = Duration::from_secs(24 * 60 * 60);

fn folder_of(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

fn file_name_of(path: &Path) -> io::Result<String> {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .ok_or_else(|| {
            io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("{} names no file", path.display()),
            )
        })
}

/// The prefix of our temporaries for `name`: `.NAME.tmp`, then `PID.N`.
fn temp_prefix(name: &str) -> String {
    format!(".{name}.tmp")
}

/// Refuse a destination that exists and is not a regular file (symlinks are not followed).
fn check_target(path: &Path) -> io::Result<Option<std::fs::Metadata>> {
    match std::fs::symlink_metadata(path) {
        Ok(meta) if meta.file_type().is_file() => Ok(Some(meta)),
        Ok(meta) => {
            let what = if meta.file_type().is_symlink() {
                "a symbolic link"
            } else if meta.is_dir() {
                "a folder"
            } else {
                "not a regular file (a device, a pipe or a socket)"
            };
            Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!(
                    "{} is {what}; a save only replaces regular files",
                    path.display()
                ),
            ))
        }
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(e),
    }
}

/// Create a fresh temporary file next to `path`.
fn create_temp(dir: &Path, name: &str) -> io::Result<(PathBuf, File)> {
    let prefix = temp_prefix(name);
    loop {
        let n = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
        let tmp = dir.join(format!("{prefix}{}.{n}", std::process::id()));
        match OpenOptions::new().write(true).create_new(true).open(&tmp) {
            Ok(file) => return Ok((tmp, file)),
            // Left by a process that had our id before: take the next number.
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e),
        }
    }
}

/// Check, before long work, that a later [`write_atomically`] to `path` can succeed as far
/// as can be known now: the destination is absent or a regular file, and its folder exists
/// and takes a new file (a temporary is created and removed).
pub fn check_writable(path: &Path) -> io::Result<()> {
    check_target(path)?;
    let name = file_name_of(path)?;
    let (tmp, file) = create_temp(folder_of(path), &name)?;
    drop(file);
    std::fs::remove_file(&tmp)
}

/// Write `bytes` to `path` atomically (see the [module docs](self)).
pub fn write_atomically(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let existing = check_target(path)?;
    let dir = folder_of(path);
    let name = file_name_of(path)?;
    let (tmp, mut file) = create_temp(dir, &name)?;
    let result = (|| {
        file.write_all(bytes)?;
        if let Some(meta) = &existing {
            file.set_permissions(meta.permissions())?;
        }
        file.sync_all()?;
        drop(file);
        // Checked again just before the rename: something may have appeared meanwhile.
        check_target(path)?;
        std::fs::rename(&tmp, path)?;
        sync_folder(dir)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    } else {
        remove_stale_temporaries(dir, &name);
    }
    result
}

/// Flush a folder's entries (the rename) to disk.
fn sync_folder(dir: &Path) -> io::Result<()> {
    #[cfg(unix)]
    {
        File::open(dir)?.sync_all()
    }
    #[cfg(not(unix))]
    {
        let _ = dir;
        Ok(())
    }
}

/// The process id in one of our temporary names for `name`, if it is one:
/// `.NAME.tmpPID` (older saves) or `.NAME.tmpPID.N`.
fn temp_pid(file_name: &str, name: &str) -> Option<u32> {
    let rest = file_name.strip_prefix(&temp_prefix(name))?;
    let (pid, n) = match rest.split_once('.') {
        Some((pid, n)) => (pid, Some(n)),
        None => (rest, None),
    };
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    if !digits(pid) || n.is_some_and(|n| !digits(n)) {
        return None;
    }
    pid.parse().ok()
}

/// Whether a process is still running, when that can be told (Linux's `/proc`).
fn process_alive(pid: u32) -> Option<bool> {
    let proc = Path::new("/proc");
    if !proc.join("self").exists() {
        return None;
    }
    Some(pid == std::process::id() || proc.join(pid.to_string()).exists())
}

/// Remove our stale temporaries for `name` in `dir` (best effort: errors are ignored).
fn remove_stale_temporaries(dir: &Path, name: &str) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let file_name = entry.file_name();
        let Some(pid) = file_name.to_str().and_then(|f| temp_pid(f, name)) else {
            continue;
        };
        let Ok(meta) = entry.path().symlink_metadata() else {
            continue;
        };
        if !meta.file_type().is_file() {
            continue;
        }
        let stale = match process_alive(pid) {
            Some(alive) => !alive,
            None => meta
                .modified()
                .ok()
                .and_then(|m| SystemTime::now().duration_since(m).ok())
                .is_some_and(|age| age > STALE_AGE),
        };
        if stale {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

/// Read a whole file, but no more than `limit` bytes of it: `Ok(None)` when it holds more (a
/// regular file is judged by its size before reading; a device such as `/dev/zero` or a pipe is
/// read no further than the limit). Agent, rule and configuration files are read through here.
pub fn read_bounded(path: &Path, limit: u64) -> std::io::Result<Option<Vec<u8>>> {
    use std::io::Read;
    let file = std::fs::File::open(path)?;
    let known = file.metadata()?;
    if known.is_file() && known.len() > limit {
        return Ok(None);
    }
    let mut bytes = Vec::new();
    file.take(limit.saturating_add(1)).read_to_end(&mut bytes)?;
    Ok((bytes.len() as u64 <= limit).then_some(bytes))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temporary_names_are_recognised() {
        assert_eq!(temp_pid(".a.json.tmp123.4", "a.json"), Some(123));
        assert_eq!(temp_pid(".a.json.tmp123", "a.json"), Some(123));
        assert_eq!(temp_pid(".a.json.tmp", "a.json"), None);
        assert_eq!(temp_pid(".a.json.tmp12x", "a.json"), None);
        assert_eq!(temp_pid(".a.json.tmp1.2.3", "a.json"), None);
        assert_eq!(temp_pid(".b.json.tmp1", "a.json"), None);
        assert_eq!(temp_pid("a.json", "a.json"), None);
    }
}
