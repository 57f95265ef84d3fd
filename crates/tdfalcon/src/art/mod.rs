//! Fusion ART: a self-organizing network over several input channels (SPEC section 1).
//!
//! - [`params`]: channel parameters and their validation.
//! - [`store`]: the blocked weight layout and the vectorized scan (the hot loop).
//! - [`network`]: choice, match, resonance search, learning, queries.

pub mod network;
pub mod params;
pub mod store;

pub use network::{
    ArtError, FusionArt, Input, PerfectMismatch, Presentation, ResetEvent, SearchOptions,
    SearchResult, Winner,
};
pub use params::{ChannelParams, FusionArtParams, ParamError, ValidFusionArtParams};
