//! Saved agents: one versioned file holds a whole [`TdFalcon`] — its parameters, its network,
//! the state of its random generator, ε, the trial count, the per-node selection counts and
//! the record of inserted rules — so a loaded agent goes on exactly where the saved one
//! stopped (same actions, same learning, same random draws).
//!
//! ```
//! use tdfalcon::agent::{AgentFile, TdFalcon, TdFalconParams};
//!
//! let dir = std::env::temp_dir().join(format!("tdfalcon-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir)?;
//! let agent = TdFalcon::new(TdFalconParams::paper(), 18, 5, 7)?;
//!
//! // Readable JSON for a `.json` path, the compact binary form otherwise.
//! agent.save(dir.join("agent.json"))?;
//! let loaded = TdFalcon::load(dir.join("agent.json"))?;
//! assert_eq!(loaded.node_count(), agent.node_count());
//!
//! // With free-form metadata (the `tdfalcon` command records the task and how it trained).
//! AgentFile::new(agent).with_metadata("environment", "minefield").save(dir.join("agent.falcon"))?;
//! let file = AgentFile::load(dir.join("agent.falcon"))?;
//! assert_eq!(file.metadata["environment"], "minefield");
//! # std::fs::remove_dir_all(&dir)?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # Format (version 7)
//!
//! **JSON** (chosen by a `.json` extension, [`Format::Json`]): one object,
//!
//! ```text
//! {
//!   "format": "falcon-agent",
//!   "version": 7,
//!   "falcon": "0.1.0",              // the library version that wrote it (information only)
//!   "metadata": { "key": "value", ... },
//!   "agent": {
//!     "params": { ... },          // TdFalconParams in sections, as in a TOML config's [agent] section
//!     "network": { "params": ..., "nodes": N, "weights": [[...], [...], [...]] },
//!     "rng": { "state": ... },    // PCG-64 MCG state (a 128-bit integer)
//!     "epsilon": 0.45, "trials": 100, "selections": [...],
//!     "rule_base": { "entries": [...] },
//!     "node_since": [...], "trust": { ... },
//!     "learning_state": { "rate_counts": [...], "td_signs": [...], "traces": [...] }
//!   }
//! }
//! ```
//!
//! The network's weights are stored per channel, node after node (`nodes × width` values).
//! Numbers are written so that they read back to the very same `f32`; arrays of numbers are
//! packed several to a line.
//!
//! **Binary** (any other extension, [`Format::Binary`]): a 24-byte header, then the payload.
//!
//! | bytes | content |
//! |---|---|
//! | 0–7 | magic [`MAGIC`], `89 46 41 4C 43 4F 4E 0A` (`\x89FALCON\n`) |
//! | 8–11 | format version, `u32` little endian ([`FORMAT_VERSION`]) |
//! | 12–19 | payload length in bytes, `u64` little endian |
//! | 20–23 | CRC-32 (IEEE 802.3, as in zlib and PNG) of the payload, `u32` little endian |
//! | 24– | payload: the library version, the metadata and the agent, in the [postcard] encoding of the same serde structure as the JSON form |
//!
//! [postcard]: https://postcard.jamesmunns.com/wire-format
//!
//! **Loading** recognises the form by content (the magic, or a JSON object), whatever the
//! extension. A file that is not an agent file, a truncated or corrupt file (bad checksum,
//! undecodable data, extra bytes), a file of another format version, or a file whose agent is
//! inconsistent (parameters out of range, a network that does not fit the parameters, a rule
//! record pointing past the last node, ε outside [0, 1]) is refused with an
//! [`AgentFileError`] naming the file and the problem. Loading never panics.
//!
//! **Saving** goes through [`write_atomically`](crate::persist::write_atomically): an
//! interrupted save leaves the old file or the new one, never half of one.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::td_falcon::TdFalcon;

mod binary;
mod check;
mod json;

pub use binary::crc32;

/// The format name written in JSON files.
pub const FORMAT_NAME: &str = "falcon-agent";

/// The format version this library writes. Version 3 groups the parameters in sections
/// ([`TdFalconParams`](crate::agent::TdFalconParams)); version 2 had them flat, and its files
/// are still read, their parameters moved into the sections (see
/// [`FLAT_KEYS`](crate::agent::params::FLAT_KEYS)). Version 2 had added the knowledge options
/// and node provenance to the agent, in both forms; a version-1 JSON file is still read (the
/// fields added in version 2 take their defaults), a version-1 binary file is not. Version 4
/// adds options (`selection.untried_actions`, `td.learning_rate_schedule`,
/// `td.trace_decay`) and the learning state they keep; a version-3 JSON file is read (they take their defaults), a version-3
/// binary file is not: postcard is not self-describing, and version 3's binary layout did not
/// stay fixed. Version 5 adds rule trust's TD-error evidence (`trust.evidence`,
/// `trust.refutation_margin`, `trust.refutation_rate`), version 6 where eligibility traces
/// are cut (`td.trace_cut`), version 7 the credit of advising rules
/// (`knowledge.credit_advising_rules`), version 8 state splitting (`split`) and the TD errors
/// it counts; version-4 to version-7 files are read in both forms (the options take their
/// defaults).
pub const FORMAT_VERSION: u32 = 8;

/// The JSON format versions this library reads (see [`FORMAT_VERSION`]).
pub const JSON_VERSIONS_READ: [u64; 8] = [1, 2, 3, 4, 5, 6, 7, 8];

/// The binary format versions this library reads (see [`FORMAT_VERSION`]).
pub const BINARY_VERSIONS_READ: [u32; 6] = [2, 4, 5, 6, 7, 8];

/// The last format version with the flat parameter layout.
const LAST_FLAT_VERSION: u64 = 2;

/// The first eight bytes of a binary agent file.
pub const MAGIC: [u8; 8] = *b"\x89FALCON\n";

/// Bytes before the payload of a binary file: magic, version, length, checksum.
pub const BINARY_HEADER_LEN: usize = 24;

/// Free-form metadata saved with an agent (sorted by key).
pub type Metadata = BTreeMap<String, String>;

/// The two forms of an agent file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Format {
    /// Readable JSON.
    Json,
    /// Compact binary: header, then the postcard encoding.
    Binary,
}

impl Format {
    /// JSON for a path ending in `.json` (any case), binary otherwise.
    pub fn from_path(path: &Path) -> Format {
        match path.extension().and_then(|e| e.to_str()) {
            Some(e) if e.eq_ignore_ascii_case("json") => Format::Json,
            _ => Format::Binary,
        }
    }
}

impl fmt::Display for Format {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Format::Json => "JSON",
            Format::Binary => "binary",
        })
    }
}

/// What is wrong with agent file contents (see [`AgentFileError`] for the file's name).
#[derive(Debug, Error)]
pub enum FileProblem {
    /// The file could not be read.
    #[error("cannot read it: {0}")]
    Read(std::io::Error),
    /// The file could not be written.
    #[error("cannot write it: {0}")]
    Write(std::io::Error),
    /// Neither the binary magic nor a JSON object.
    #[error(
        "not a tdfalcon agent file (it starts neither with the binary magic nor with a JSON object)"
    )]
    NotAnAgentFile,
    /// A JSON object whose `format` is not `falcon-agent`.
    #[error("the file's format is {found}, not `{FORMAT_NAME}`")]
    WrongFormat {
        /// What the file says (`missing` when it says nothing).
        found: String,
    },
    /// Another format version.
    #[error(
        "format version {found} is not supported: this build of tdfalcon reads versions 2, 4, 5, 6, 7 and {FORMAT_VERSION}, and versions 1 and 3 in JSON form (a version-1 or version-3 binary file can be saved as JSON by the build that wrote it)"
    )]
    UnsupportedVersion {
        /// The file's version.
        found: u64,
    },
    /// The file ends before its data does.
    #[error("the file is truncated: {0}")]
    Truncated(String),
    /// The binary payload's checksum does not match.
    #[error(
        "the file is corrupt: payload checksum {found:08x} does not match the header's {expected:08x}"
    )]
    Checksum {
        /// The checksum in the header.
        expected: u32,
        /// The checksum of the payload read.
        found: u32,
    },
    /// The data cannot be decoded.
    #[error("the file is corrupt: {0}")]
    Corrupt(String),
    /// The data decodes, but the agent does not hold together.
    #[error("the saved agent is inconsistent: {0}")]
    Inconsistent(String),
    /// The agent could not be encoded.
    #[error("cannot encode the agent: {0}")]
    Encode(String),
    /// The file is larger than the reader accepts.
    #[error("the file is larger than the limit of {limit} bytes")]
    TooLarge {
        /// The limit, in bytes.
        limit: u64,
    },
}

/// The largest agent file [`AgentFile::load`] reads: [`crate::limits::MAX_AGENT_FILE_BYTES`]
/// (256 MiB). [`AgentFile::load_limited`] takes another limit.
pub const DEFAULT_MAX_FILE_BYTES: u64 = crate::limits::MAX_AGENT_FILE_BYTES;

/// Loading or saving an agent file failed: the file and the problem.
#[derive(Debug, Error)]
#[error("agent file {}: {problem}", path.display())]
pub struct AgentFileError {
    /// The file.
    pub path: PathBuf,
    /// What went wrong.
    pub problem: FileProblem,
}

impl AgentFileError {
    fn new(path: &Path, problem: FileProblem) -> Self {
        Self {
            path: path.to_path_buf(),
            problem,
        }
    }
}

/// An agent with its metadata, as saved in a file.
#[derive(Debug, Clone)]
pub struct AgentFile {
    /// Free-form metadata, e.g. the environment the agent was trained on.
    pub metadata: Metadata,
    /// The library version that wrote the file (this one's for a new file).
    pub written_by: String,
    /// The agent.
    pub agent: TdFalcon,
}

impl AgentFile {
    /// An agent with no metadata.
    pub fn new(agent: TdFalcon) -> Self {
        Self {
            metadata: Metadata::new(),
            written_by: env!("CARGO_PKG_VERSION").to_string(),
            agent,
        }
    }

    /// Add (or replace) a metadata entry.
    pub fn with_metadata(mut self, key: impl Into<String>, value: impl Into<String>) -> Self {
        self.metadata.insert(key.into(), value.into());
        self
    }

    /// The file's bytes in the given form.
    pub fn to_bytes(&self, format: Format) -> Result<Vec<u8>, FileProblem> {
        encode(&self.agent, &self.metadata, format)
    }

    /// Read file contents in either form (recognised by content) and check the agent.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, FileProblem> {
        let (written_by, metadata, agent) = if bytes.starts_with(&MAGIC) {
            binary::decode(bytes)?
        } else if bytes.len() < MAGIC.len() && !bytes.is_empty() && MAGIC.starts_with(bytes) {
            return Err(FileProblem::Truncated(format!(
                "{} bytes, inside the binary header",
                bytes.len()
            )));
        } else if bytes.trim_ascii_start().first() == Some(&b'{') {
            json::decode(bytes)?
        } else if bytes.is_empty() {
            return Err(FileProblem::Truncated("it is empty".into()));
        } else {
            return Err(FileProblem::NotAnAgentFile);
        };
        let agent = TdFalcon::try_from(agent).map_err(FileProblem::Inconsistent)?;
        Ok(Self {
            metadata,
            written_by,
            agent,
        })
    }

    /// Save atomically, JSON for a `.json` path and binary otherwise ([`Format::from_path`]).
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), AgentFileError> {
        let path = path.as_ref();
        self.save_as(path, Format::from_path(path))
    }

    /// Save atomically in the given form.
    pub fn save_as(&self, path: impl AsRef<Path>, format: Format) -> Result<(), AgentFileError> {
        save(path.as_ref(), &self.agent, &self.metadata, format)
    }

    /// Load a file in either form and check it (see the [module docs](self)); a file over
    /// [`DEFAULT_MAX_FILE_BYTES`] is refused.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, AgentFileError> {
        Self::load_limited(path, DEFAULT_MAX_FILE_BYTES)
    }

    /// [`AgentFile::load`], refusing a file of more than `max_bytes` bytes (read no further).
    pub fn load_limited(path: impl AsRef<Path>, max_bytes: u64) -> Result<Self, AgentFileError> {
        let path = path.as_ref();
        let bytes = crate::persist::read_bounded(path, max_bytes)
            .map_err(FileProblem::Read)
            .and_then(|b| b.ok_or(FileProblem::TooLarge { limit: max_bytes }))
            .map_err(|p| AgentFileError::new(path, p))?;
        Self::from_bytes(&bytes).map_err(|p| AgentFileError::new(path, p))
    }
}

impl TdFalcon {
    /// Save the agent (without metadata) atomically: JSON for a `.json` path, the binary form
    /// otherwise (see [`file`](crate::agent::file) for the format).
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), AgentFileError> {
        let path = path.as_ref();
        save(path, self, &Metadata::new(), Format::from_path(path))
    }

    /// Load an agent saved by [`TdFalcon::save`] or [`AgentFile::save`] (either form,
    /// recognised by content); the metadata is dropped.
    pub fn load(path: impl AsRef<Path>) -> Result<TdFalcon, AgentFileError> {
        AgentFile::load(path).map(|f| f.agent)
    }
}

fn save(
    path: &Path,
    agent: &TdFalcon,
    metadata: &Metadata,
    format: Format,
) -> Result<(), AgentFileError> {
    let bytes = encode(agent, metadata, format).map_err(|p| AgentFileError::new(path, p))?;
    crate::persist::write_atomically(path, &bytes)
        .map_err(|e| AgentFileError::new(path, FileProblem::Write(e)))
}

fn encode(agent: &TdFalcon, metadata: &Metadata, format: Format) -> Result<Vec<u8>, FileProblem> {
    match format {
        Format::Json => json::encode(agent, metadata),
        Format::Binary => binary::encode(agent, metadata),
    }
}

#[cfg(test)]
mod tests {
    use super::binary::BinaryIn;
    use super::json::pack_number_arrays;
    use super::*;
    use crate::agent::TdFalconParams;
    use crate::agent::td_falcon::STATE;

    fn agent() -> TdFalcon {
        let mut a = TdFalcon::new(TdFalconParams::paper(), 4, 2, 3).unwrap();
        a.network_mut()
            .commit(&[
                Some(&[0.2, 0.8, 1.0, 0.0]),
                Some(&[1.0, 0.0]),
                Some(&[0.7, 0.3]),
            ])
            .unwrap();
        a
    }

    #[test]
    fn number_arrays_are_packed() {
        let text =
            "{\n  \"a\": [\n    1,\n    2.5,\n    -3e-7\n  ],\n  \"b\": [\n    \"x\"\n  ]\n}";
        assert_eq!(
            pack_number_arrays(text, 100),
            "{\n  \"a\": [\n    1, 2.5, -3e-7\n  ],\n  \"b\": [\n    \"x\"\n  ]\n}\n"
        );
        let long = format!("[\n{}\n]", vec!["  0.125"; 30].join(",\n"));
        let packed = pack_number_arrays(&long, 20);
        assert!(packed.lines().all(|l| l.len() <= 20), "{packed}");
        let back: Vec<f32> = serde_json::from_str(&packed).unwrap();
        assert_eq!(back, vec![0.125; 30]);
    }

    /// A binary file with a valid checksum around `payload`.
    fn binary_file(payload: &[u8]) -> Vec<u8> {
        let mut bytes = MAGIC.to_vec();
        bytes.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        bytes.extend_from_slice(&crc32(payload).to_le_bytes());
        bytes.extend_from_slice(payload);
        bytes
    }

    /// The binary payload of `agent()` as read (nothing checked yet), for tests to edit.
    fn unchecked() -> BinaryIn {
        let bytes = AgentFile::new(agent()).to_bytes(Format::Binary).unwrap();
        let (raw, rest) = postcard::take_from_bytes(&bytes[BINARY_HEADER_LEN..]).unwrap();
        assert!(rest.is_empty(), "the raw layout reads the whole payload");
        raw
    }

    #[test]
    fn a_binary_value_that_fails_its_check_is_named() {
        let mut raw = unchecked();
        raw.agent.network.params.channels[0].width = crate::limits::MAX_NETWORK_WIDTH + 1;
        raw.agent.network.nodes = 0;
        raw.agent.network.weights = vec![Vec::new(); 3];
        let file = binary_file(&postcard::to_stdvec(&raw).unwrap());
        let e = AgentFile::from_bytes(&file).unwrap_err().to_string();
        assert_eq!(
            e,
            "the saved agent is inconsistent: invalid network data: channel 0: width 16777217 is \
             over the limit of 16777216 elements"
        );
        let mut raw = unchecked();
        raw.agent.rng.state = 4;
        let file = binary_file(&postcard::to_stdvec(&raw).unwrap());
        let e = AgentFile::from_bytes(&file).unwrap_err().to_string();
        assert!(e.contains("random generator state 4 is even"), "{e}");
    }

    #[test]
    fn per_node_records_longer_than_the_nodes_are_refused() {
        let mut raw = unchecked();
        raw.agent.selections = vec![0, 0];
        let file = binary_file(&postcard::to_stdvec(&raw).unwrap());
        let e = AgentFile::from_bytes(&file).unwrap_err().to_string();
        assert!(e.contains("2 selection counts for 1 nodes"), "{e}");
        let mut raw = unchecked();
        raw.agent.node_since = vec![Some(0), None];
        let file = binary_file(&postcard::to_stdvec(&raw).unwrap());
        let e = AgentFile::from_bytes(&file).unwrap_err().to_string();
        assert!(e.contains("2 node creation trials"), "{e}");
        let mut raw = unchecked();
        raw.agent.node_since = Vec::new();
        raw.agent.selections = Vec::new();
        let file = binary_file(&postcard::to_stdvec(&raw).unwrap());
        assert!(
            AgentFile::from_bytes(&file).is_ok(),
            "no records at all is an older file"
        );
    }

    #[test]
    fn crc32_of_known_strings() {
        // The standard check value of CRC-32/ISO-HDLC.
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
    }

    #[test]
    fn both_forms_round_trip() {
        let file = AgentFile::new(agent()).with_metadata("k", "v");
        for format in [Format::Json, Format::Binary] {
            let bytes = file.to_bytes(format).unwrap();
            let back = AgentFile::from_bytes(&bytes).unwrap();
            assert_eq!(back.metadata, file.metadata);
            assert_eq!(
                back.agent.network().weights(0, STATE).unwrap(),
                [0.2, 0.8, 1.0, 0.0]
            );
            assert_eq!(back.to_bytes(format).unwrap(), bytes, "{format}");
        }
    }

    #[test]
    fn every_truncation_is_an_error() {
        let file = AgentFile::new(agent());
        for format in [Format::Json, Format::Binary] {
            let bytes = file.to_bytes(format).unwrap();
            for len in 0..bytes.len() - 1 {
                assert!(
                    AgentFile::from_bytes(&bytes[..len]).is_err(),
                    "{format} cut at {len}"
                );
            }
        }
    }

    #[test]
    fn other_versions_are_refused() {
        let mut bytes = AgentFile::new(agent()).to_bytes(Format::Binary).unwrap();
        // Version 3's binary layout is not read (it changed within the version).
        for version in [1, 3, 9] {
            bytes[8] = version;
            assert!(matches!(
                AgentFile::from_bytes(&bytes),
                Err(FileProblem::UnsupportedVersion { found }) if found == u64::from(version)
            ));
        }
        let json = String::from_utf8(AgentFile::new(agent()).to_bytes(Format::Json).unwrap())
            .unwrap()
            .replace("\"version\": 8", "\"version\": 9");
        assert!(matches!(
            AgentFile::from_bytes(json.as_bytes()),
            Err(FileProblem::UnsupportedVersion { found: 9 })
        ));
    }

    #[test]
    fn a_flipped_bit_is_caught_by_the_checksum() {
        let mut bytes = AgentFile::new(agent()).to_bytes(Format::Binary).unwrap();
        let last = bytes.len() - 1;
        bytes[last] ^= 0x10;
        assert!(matches!(
            AgentFile::from_bytes(&bytes),
            Err(FileProblem::Checksum { .. })
        ));
    }
}
