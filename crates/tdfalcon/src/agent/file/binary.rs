//! The binary form: a 24-byte header (magic, version, length, CRC-32), then the postcard
//! encoding of the same serde structure as the JSON form.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use super::{
    BINARY_HEADER_LEN, BINARY_VERSIONS_READ, FORMAT_VERSION, FileProblem, LAST_FLAT_VERSION, MAGIC,
    Metadata,
};
use crate::agent::params::{FlatParams, ParamsV4, ParamsV5, ParamsV6, ParamsV7};
use crate::agent::td_falcon::{LearningStateV7, RawAgentData};
use crate::agent::{LearningState, TdFalcon, TdFalconParams};

#[derive(Serialize)]
struct BinaryOut<'a> {
    falcon: &'a str,
    metadata: &'a Metadata,
    agent: &'a TdFalcon,
}

/// The payload as read, nothing checked; `A` is the agent's layout of its format version.
#[derive(Serialize, Deserialize)]
pub(super) struct BinaryIn<A = RawAgentData> {
    pub(super) falcon: String,
    pub(super) metadata: Metadata,
    pub(super) agent: A,
}

/// The binary file of an agent and its metadata.
pub(super) fn encode(agent: &TdFalcon, metadata: &Metadata) -> Result<Vec<u8>, FileProblem> {
    let payload = postcard::to_stdvec(&BinaryOut {
        falcon: env!("CARGO_PKG_VERSION"),
        metadata,
        agent,
    })
    .map_err(|e| FileProblem::Encode(e.to_string()))?;
    let mut bytes = Vec::with_capacity(BINARY_HEADER_LEN + payload.len());
    bytes.extend_from_slice(&MAGIC);
    bytes.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&crc32(&payload).to_le_bytes());
    bytes.extend_from_slice(&payload);
    Ok(bytes)
}

fn le_u32(bytes: &[u8], at: usize) -> u32 {
    let mut b = [0u8; 4];
    b.copy_from_slice(&bytes[at..at + 4]);
    u32::from_le_bytes(b)
}

fn le_u64(bytes: &[u8], at: usize) -> u64 {
    let mut b = [0u8; 8];
    b.copy_from_slice(&bytes[at..at + 8]);
    u64::from_le_bytes(b)
}

/// The library version, metadata and agent data of a binary file (the magic checked).
pub(super) fn decode(bytes: &[u8]) -> Result<(String, Metadata, RawAgentData), FileProblem> {
    if bytes.len() < MAGIC.len() + 4 {
        return Err(FileProblem::Truncated(format!(
            "{} bytes, inside the binary header",
            bytes.len()
        )));
    }
    let version = le_u32(bytes, 8);
    if !BINARY_VERSIONS_READ.contains(&version) {
        return Err(FileProblem::UnsupportedVersion {
            found: version.into(),
        });
    }
    if bytes.len() < BINARY_HEADER_LEN {
        return Err(FileProblem::Truncated(format!(
            "{} bytes, inside the {BINARY_HEADER_LEN}-byte binary header",
            bytes.len()
        )));
    }
    let length = le_u64(bytes, 12);
    let expected = le_u32(bytes, 20);
    let payload = &bytes[BINARY_HEADER_LEN..];
    let have = payload.len() as u64;
    if have < length {
        return Err(FileProblem::Truncated(format!(
            "the header announces {length} payload bytes, the file holds {have}"
        )));
    }
    if have > length {
        return Err(FileProblem::Corrupt(format!(
            "{} bytes after the {length}-byte payload",
            have - length
        )));
    }
    let found = crc32(payload);
    if found != expected {
        return Err(FileProblem::Checksum { expected, found });
    }
    if u64::from(version) <= LAST_FLAT_VERSION {
        // Version 2: flat parameters, and no learning state.
        let data: BinaryIn<RawAgentData<FlatParams, ()>> = decode_payload(payload)?;
        let agent = data
            .agent
            .convert(TdFalconParams::from, |()| LearningState::default());
        return Ok((data.falcon, data.metadata, agent));
    }
    match version {
        // Version 4: trust without its TD-error evidence options.
        4 => decode_older::<ParamsV4>(payload),
        // Version 5: traces without `td.trace_cut`.
        5 => decode_older::<ParamsV5>(payload),
        // Version 6: knowledge settings without `knowledge.credit_advising_rules`.
        6 => decode_older::<ParamsV6>(payload),
        // Version 7: no state splitting.
        7 => decode_older::<ParamsV7>(payload),
        _ => {
            let data: BinaryIn = decode_payload(payload)?;
            Ok((data.falcon, data.metadata, data.agent))
        }
    }
}

/// A payload of format versions 4 to 7: parameters in layout `P`, a learning state without
/// split statistics.
fn decode_older<P>(payload: &[u8]) -> Result<(String, Metadata, RawAgentData), FileProblem>
where
    P: DeserializeOwned,
    TdFalconParams: From<P>,
{
    let data: BinaryIn<RawAgentData<P, LearningStateV7>> = decode_payload(payload)?;
    let agent = data
        .agent
        .convert(TdFalconParams::from, LearningState::from);
    Ok((data.falcon, data.metadata, agent))
}

/// The whole payload as `T` (postcard is not self-describing: `T` is the layout of the
/// file's version).
fn decode_payload<T: DeserializeOwned>(payload: &[u8]) -> Result<T, FileProblem> {
    let (data, rest): (T, &[u8]) =
        postcard::take_from_bytes(payload).map_err(|e| FileProblem::Corrupt(e.to_string()))?;
    if !rest.is_empty() {
        return Err(FileProblem::Corrupt(format!(
            "{} undecoded bytes at the end of the payload",
            rest.len()
        )));
    }
    Ok(data)
}

/// CRC-32 (IEEE 802.3 polynomial, reflected, as in zlib and PNG).
pub fn crc32(bytes: &[u8]) -> u32 {
    const TABLE: [u32; 256] = {
        let mut table = [0u32; 256];
        let mut i = 0;
        while i < 256 {
            let mut c = i as u32;
            let mut k = 0;
            while k < 8 {
                c = if c & 1 != 0 {
                    0xEDB8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
                k += 1;
            }
            table[i] = c;
            i += 1;
        }
        table
    };
    let mut crc = 0xFFFF_FFFFu32;
    for &b in bytes {
        crc = TABLE[((crc ^ u32::from(b)) & 0xFF) as usize] ^ (crc >> 8);
    }
    crc ^ 0xFFFF_FFFF
}
