//! Files the bindings read: rule text from a file or a string ([`rule_source`]), and the
//! check that a file to read is a regular one ([`regular_file`]). Opening a FIFO blocks
//! until someone writes to it, with the interpreter's lock held, where Ctrl-C cannot reach;
//! a device may never end. So the file's type is checked (following symbolic links) before
//! it is opened.

use std::io::{Error, ErrorKind};
use std::path::{Path, PathBuf};

use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyString;

use crate::errors::io_error;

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

/// Where rule text comes from: a file (path-like, or a string naming an existing file), or
/// the string itself.
pub(crate) fn rule_source(
    rules: &Bound<'_, PyAny>,
    name: Option<String>,
) -> PyResult<(String, String)> {
    let read = |path: &Path| -> PyResult<(String, String)> {
        let limit = tdfalcon_experiment::config::MAX_TEXT_FILE_BYTES;
        let cannot = |e: std::io::Error| {
            io_error(&e, format!("cannot read rule file {}: {e}", path.display()))
        };
        // Only a regular file (a FIFO nobody writes would block for ever), and no further
        // than the limit (a file of comments would exhaust memory), as the command line does.
        regular_file(path).map_err(cannot)?;
        let bytes = tdfalcon::persist::read_bounded(path, limit)
            .map_err(cannot)?
            .ok_or_else(|| {
                PyValueError::new_err(format!(
                    "rule file {} is larger than the limit of {limit} bytes",
                    path.display()
                ))
            })?;
        let text = String::from_utf8(bytes)
            .map_err(|e| cannot(std::io::Error::new(std::io::ErrorKind::InvalidData, e)))?;
        Ok((
            name.clone().unwrap_or_else(|| path.display().to_string()),
            text,
        ))
    };
    if let Ok(s) = rules.cast::<PyString>() {
        let s: String = s.extract()?;
        let s = s.as_str();
        let path = Path::new(s);
        let one_line = !s.contains('\n');
        if one_line && !s.is_empty() && path.is_file() {
            return read(path);
        }
        let looks_like_a_path = !s.trim().is_empty() && !s.trim().contains(char::is_whitespace);
        if one_line && (s.trim_end().ends_with(".rules") || looks_like_a_path) {
            // Looks like a file name (a rule always has spaces), but there is no such file:
            // say so rather than reporting a syntax error in "p1.rules".
            return read(path);
        }
        return Ok((name.unwrap_or_else(|| "<rules>".to_string()), s.to_string()));
    }
    if rules.hasattr("__fspath__")? {
        let path: PathBuf = rules.extract()?;
        return read(&path);
    }
    Err(PyTypeError::new_err(format!(
        "rules must be rule text, a path string or an os.PathLike, got {}",
        rules.get_type().name()?
    )))
}
