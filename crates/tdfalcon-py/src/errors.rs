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

/// Rule text that does not parse, as a `RulesError` whose message lists every problem (as the
/// `tdfalcon` command prints them) and which carries them as data: `errors`, a list of
/// `{"file", "line", "column", "kind", "message"}` (line and column from 1; kind the Rust
/// `RuleErrorKind` name, e.g. `"UnknownValue"`), and `file`,
/// `line`, `column` of the first.
pub fn located_rules_error(py: Python<'_>, e: &tdfalcon::rules::RuleErrors) -> PyErr {
    let err = RulesError::new_err(e.to_string());
    let located = || -> PyResult<()> {
        let value = err.value(py);
        let list = pyo3::types::PyList::empty(py);
        for r in e.errors() {
            let d = pyo3::types::PyDict::new(py);
            d.set_item("file", r.file())?;
            d.set_item("line", r.line())?;
            d.set_item("column", r.column())?;
            d.set_item("kind", format!("{:?}", r.kind()))?;
            d.set_item("message", r.message())?;
            list.append(d)?;
        }
        value.setattr("errors", list)?;
        value.setattr("file", e.file())?;
        let first = e.errors().first();
        value.setattr("line", first.map(|r| r.line()))?;
        value.setattr("column", first.map(|r| r.column()))?;
        Ok(())
    };
    match located() {
        Ok(()) => err,
        Err(failed) => failed,
    }
}
