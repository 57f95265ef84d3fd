//! Files the bindings read: only regular files. Opening a FIFO blocks until someone writes
//! to it, with the interpreter's lock held, where Ctrl-C cannot reach; a device may never
//! end. So the file's type is checked (following symbolic links) before it is opened.

use std::io::{Error, ErrorKind};
use std::path::Path;

/// `Ok` when `path` names a regular file (through symbolic links); else the error opening
/// or reading it would give (`NotFound`, ...), or `InvalidInput` / `IsADirectory` saying
/// what it is instead.
pub fn regular_file(path: &Path) -> std::io::Result<()> {
    let meta = std::fs::metadata(path)?;
    if meta.is_file() {
        return Ok(());
    }
    if meta.is_dir() {
        return Err(Error::new(ErrorKind::IsADirectory, "it is a folder"));
    }
    Err(Error::new(
        ErrorKind::InvalidInput,
        format!("it is a {}, not a regular file", kind_of(&meta)),
    ))
}

#[cfg(unix)]
fn kind_of(meta: &std::fs::Metadata) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    let t = meta.file_type();
    if t.is_fifo() {
        "FIFO (named pipe)"
    } else if t.is_socket() {
        "socket"
    } else if t.is_char_device() || t.is_block_device() {
        "device"
    } else {
        "special file"
    }
}

#[cfg(not(unix))]
fn kind_of(_meta: &std::fs::Metadata) -> &'static str {
    "special file"
}
