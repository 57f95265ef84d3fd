//! The JSON form: the header fields checked first, then the agent; arrays of numbers packed
//! several to a line when written.

use serde::{Deserialize, Serialize};

use super::{
    FORMAT_NAME, FORMAT_VERSION, FileProblem, JSON_VERSIONS_READ, LAST_FLAT_VERSION, Metadata,
};
use crate::agent::params::FlatParams;
use crate::agent::td_falcon::RawAgentData;
use crate::agent::{TdFalcon, TdFalconParams};

/// The serde structure of both forms (JSON writes the header fields too).
#[derive(Serialize)]
struct Out<'a> {
    format: &'a str,
    version: u32,
    falcon: &'a str,
    metadata: &'a Metadata,
    agent: &'a TdFalcon,
}

/// A file as read; `P` is the parameters' layout of its format version.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct In<P> {
    #[allow(dead_code)]
    format: String,
    #[allow(dead_code)]
    version: u64,
    falcon: String,
    #[serde(default)]
    metadata: Metadata,
    agent: RawAgentData<P>,
}

/// The header fields alone (everything else skipped), to check them before the agent.
#[derive(Deserialize)]
struct Header {
    format: Option<serde_json::Value>,
    version: Option<serde_json::Value>,
}

/// The JSON file of an agent and its metadata.
pub(super) fn encode(agent: &TdFalcon, metadata: &Metadata) -> Result<Vec<u8>, FileProblem> {
    let text = serde_json::to_string_pretty(&Out {
        format: FORMAT_NAME,
        version: FORMAT_VERSION,
        falcon: env!("CARGO_PKG_VERSION"),
        metadata,
        agent,
    })
    .map_err(|e| FileProblem::Encode(e.to_string()))?;
    Ok(pack_number_arrays(&text, 100).into_bytes())
}

fn json_problem(e: serde_json::Error) -> FileProblem {
    match e.classify() {
        serde_json::error::Category::Eof => FileProblem::Truncated(e.to_string()),
        serde_json::error::Category::Io => FileProblem::Read(e.into()),
        _ => FileProblem::Corrupt(e.to_string()),
    }
}

/// The library version, metadata and agent data of a JSON file (its header checked first).
pub(super) fn decode(bytes: &[u8]) -> Result<(String, Metadata, RawAgentData), FileProblem> {
    let header: Header = serde_json::from_slice(bytes).map_err(json_problem)?;
    match &header.format {
        Some(serde_json::Value::String(s)) if s == FORMAT_NAME => {}
        Some(other) => {
            return Err(FileProblem::WrongFormat {
                found: other.to_string(),
            });
        }
        None => {
            return Err(FileProblem::WrongFormat {
                found: "missing (no `format` field)".into(),
            });
        }
    }
    let version = match &header.version {
        Some(v) => match v.as_u64() {
            Some(found) if JSON_VERSIONS_READ.contains(&found) => found,
            Some(found) => return Err(FileProblem::UnsupportedVersion { found }),
            None => {
                return Err(FileProblem::Corrupt(format!(
                    "`version` must be a whole number, got {v}"
                )));
            }
        },
        None => return Err(FileProblem::Corrupt("no `version` field".into())),
    };
    if version <= LAST_FLAT_VERSION {
        let data: In<FlatParams> = serde_json::from_slice(bytes).map_err(json_problem)?;
        let agent = data
            .agent
            .convert(TdFalconParams::from, std::convert::identity);
        return Ok((data.falcon, data.metadata, agent));
    }
    let data: In<TdFalconParams> = serde_json::from_slice(bytes).map_err(json_problem)?;
    Ok((data.falcon, data.metadata, data.agent))
}

fn is_number(item: &str) -> bool {
    !item.is_empty()
        && item
            .bytes()
            .all(|b| b.is_ascii_digit() || matches!(b, b'.' | b'-' | b'+' | b'e' | b'E'))
}

/// Pretty JSON with arrays of numbers packed several to a line (up to `width` columns)
/// instead of one per line. Works line by line: a JSON string never holds a raw line break.
pub(super) fn pack_number_arrays(text: &str, width: usize) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < lines.len() {
        let line = lines[i];
        if line.ends_with('[') {
            let mut j = i + 1;
            let mut items = Vec::new();
            while let Some(next) = lines.get(j) {
                let item = next.trim();
                let item = item.strip_suffix(',').unwrap_or(item);
                if !is_number(item) {
                    break;
                }
                items.push(item);
                j += 1;
            }
            if let Some(close) = lines.get(j)
                && !items.is_empty()
                && close.trim_start().starts_with(']')
            {
                let indent = &lines[i + 1][..lines[i + 1].len() - lines[i + 1].trim_start().len()];
                out.push_str(line);
                let mut current = String::new();
                for (k, item) in items.iter().enumerate() {
                    let piece = if k + 1 < items.len() {
                        format!("{item},")
                    } else {
                        (*item).to_string()
                    };
                    if !current.is_empty() && indent.len() + current.len() + 1 + piece.len() > width
                    {
                        out.push('\n');
                        out.push_str(indent);
                        out.push_str(&current);
                        current.clear();
                    }
                    if !current.is_empty() {
                        current.push(' ');
                    }
                    current.push_str(&piece);
                }
                out.push('\n');
                out.push_str(indent);
                out.push_str(&current);
                out.push('\n');
                out.push_str(close);
                out.push('\n');
                i = j + 1;
                continue;
            }
        }
        out.push_str(line);
        out.push('\n');
        i += 1;
    }
    out
}
