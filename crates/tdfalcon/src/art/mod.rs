//! Fusion ART: a self-organizing network over several input channels (docs/concepts/fusion-art.md §1).
//!
//! - [`params`]: channel parameters and their validation.
//! - `store` (private): the blocked weight layout and the vectorized scan (the hot loop).
//! - [`network`]: choice, match, resonance search, learning, queries.

pub mod network;
pub mod params;
pub(crate) mod store;

pub use network::{
    ArtError, ChannelSet, FusionArt, Input, MatchTracking, PerfectMismatch, Presentation,
    ResetEvent, SearchOptions, SearchResult, Winner, arg_max, arg_max_of, complement_code,
};
pub use params::{ChannelParams, FusionArtParams, MAX_CHANNELS, ParamError, ValidFusionArtParams};
