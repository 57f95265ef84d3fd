//! Rust errors as Python exceptions. Every message is the Rust library's own.
//!
//! | Rust | Python |
//! |---|---|
//! | parameter, input, network, agent, environment errors | `ValueError` |
//! | rule file errors (parse, translation, contradictions) | `tdfalcon.RulesError`, a `ValueError` |
//! | an agent file that cannot be read or written | `OSError` (`FileNotFoundError`, `PermissionError`, ...) |
//! | an agent file whose content is wrong (corrupt, truncated, other version, inconsistent) | `tdfalcon.AgentFileError`, a `ValueError` |

use std::fmt::Display;

use pyo3::create_exception;
use pyo3::exceptions::{
    PyFileExistsError, PyFileNotFoundError, PyIsADirectoryError, PyOSError, PyPermissionError,
    PyValueError,
};
use pyo3::prelude::*;
use tdfalcon::agent::{AgentFileError as RustAgentFileError, FileProblem};

create_exception!(
    tdfalcon,
    RulesError,
    PyValueError,
    "Rule text that cannot be parsed, translated or inserted; the message lists every problem \
     with its file, line, column and a caret."
);

create_exception!(
    tdfalcon,
    AgentFileError,
    PyValueError,
    "An agent file whose content is wrong: not an agent file, truncated, corrupt, of another \
     format version, or holding an inconsistent agent."
);

/// Any Rust error as a `ValueError` with its message.
pub fn value_error(e: impl Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A rule error as a `RulesError` with its (multi-line) message.
pub fn rules_error(e: impl Display) -> PyErr {
    RulesError::new_err(e.to_string())
}

/// An I/O error with a message naming the file, as the matching `OSError` subclass.
pub fn io_error(e: &std::io::Error, message: String) -> PyErr {
    use std::io::ErrorKind;
    match e.kind() {
        ErrorKind::NotFound => PyFileNotFoundError::new_err(message),
        ErrorKind::PermissionDenied => PyPermissionError::new_err(message),
        ErrorKind::AlreadyExists => PyFileExistsError::new_err(message),
        ErrorKind::IsADirectory => PyIsADirectoryError::new_err(message),
        _ => PyOSError::new_err(message),
    }
}

/// An agent file error: I/O problems as `OSError`, content problems as `AgentFileError`.
pub fn agent_file_error(e: RustAgentFileError) -> PyErr {
    let message = e.to_string();
    match &e.problem {
        FileProblem::Read(io) | FileProblem::Write(io) => io_error(io, message),
        _ => AgentFileError::new_err(message),
    }
}
