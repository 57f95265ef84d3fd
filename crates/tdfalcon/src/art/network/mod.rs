//! The fusion ART network: choice, competition, match, resonance search with match tracking,
//! template learning (docs/concepts/fusion-art.md §1).
//!
//! Asking and learning are kept apart: every `&self` method is a query that changes nothing
//! ([`FusionArt::choice_values`], [`FusionArt::best_match`], [`FusionArt::evaluate_one_hot`],
//! [`FusionArt::search`], ...); only [`FusionArt::learn`], [`FusionArt::commit`],
//! [`FusionArt::overwrite`] and [`FusionArt::present`] change the network.
//!
//! One file per responsibility: `types` (the network, its inputs, options, results and
//! errors), `query` (queries and direct code access), `evaluate` (per-action evaluation),
//! `search` (the resonance search), `learn` (learning and presentation), `saved` (the saved
//! form).
//!
//! When to search how: [`FusionArt::search`] for a search with its trace of resets;
//! [`FusionArt::search_with`] for the same without allocating (resets told to a callback);
//! [`FusionArt::search_untraced`] when no trace is wanted (rule insertion, whose vigilance 1
//! it answers in one scan); and, inside the crate, `search_after_pass` when the
//! choice values of the input's first channels were already worked out by
//! `prefix_pass` (the agent's learning step, which asks `Q(s, a)` first).

mod evaluate;
mod learn;
mod query;
mod saved;
mod search;
mod types;

pub use saved::MAX_SAVED_WIDTH;
pub(crate) use saved::NetworkData;
pub(crate) use search::PrefixPass;
pub use types::{
    ArtError, ChannelSet, FusionArt, Input, MatchTracking, PerfectMismatch, Presentation,
    ResetEvent, SearchOptions, SearchResult, Winner, arg_max, arg_max_of, complement_code,
};
