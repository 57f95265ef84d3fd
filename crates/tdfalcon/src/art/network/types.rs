//! The network and what it is asked with and answers: inputs, options, winners, search
//! results, errors; its constructor, accessors and the checks of inputs and options.

use thiserror::Error;

use crate::art::params::{ParamError, ValidFusionArtParams};
use crate::art::store::{LANES, SMALL_CHANNELS, WeightStore};

/// Channels whose choice terms [`FusionArt::all_choices`] hands to the small-network kernel
/// (FALCON's three).
pub(super) const SMALL_TERMS: usize = SMALL_CHANNELS;

/// One input per channel; `None` leaves the channel out of the presentation (it adds nothing
/// to the choice and is not matched).
pub type Input<'a> = [Option<&'a [f32]>];

/// Errors from presenting inputs or addressing nodes.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ArtError {
    /// The input has the wrong number of channels.
    #[error("input has {got} channels, the network has {expected}")]
    ChannelCount {
        /// Channels of the network.
        expected: usize,
        /// Channels given.
        got: usize,
    },
    /// A channel's input has the wrong width.
    #[error("channel {channel}: input has {got} elements, the channel has {expected}")]
    Width {
        /// Channel index.
        channel: usize,
        /// Channel width.
        expected: usize,
        /// Elements given.
        got: usize,
    },
    /// An input value is NaN or outside [0, 1].
    #[error("channel {channel}, element {index}: value {value} is not in [0, 1]")]
    Value {
        /// Channel index.
        channel: usize,
        /// Element index.
        index: usize,
        /// The value.
        value: f32,
    },
    /// A node index past the last node.
    #[error("node {node} does not exist (the network has {count} nodes)")]
    NoSuchNode {
        /// The index given.
        node: usize,
        /// Number of nodes.
        count: usize,
    },
    /// A per-channel option slice of the wrong length.
    #[error("{what} has {got} entries, the network has {expected} channels")]
    OptionLength {
        /// Which option.
        what: &'static str,
        /// Channels of the network.
        expected: usize,
        /// Entries given.
        got: usize,
    },
    /// A per-channel option (vigilance, coverage) outside [0, 1].
    #[error("channel {channel}: {what} {value} is not in [0, 1]")]
    OptionValue {
        /// Which option.
        what: &'static str,
        /// Channel index.
        channel: usize,
        /// The value.
        value: f32,
    },
    /// A learning call whose input leaves out every channel (it would learn nothing, or
    /// commit an all-ones node).
    #[error("the input leaves out every channel: there is nothing to learn")]
    NoChannelPresent,
    /// A malformed saved network.
    #[error("invalid network data: {0}")]
    Data(String),
    /// Invalid parameters in saved data.
    #[error(transparent)]
    Params(#[from] ParamError),
}

/// A node chosen by a query.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Winner {
    /// Node index.
    pub node: usize,
    /// Its choice value `T_J`.
    pub choice: f32,
}

/// Whether a resonance search raises the tracked channel's vigilance after a reset.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum MatchTracking {
    /// After a reset, the tracked channel's vigilance becomes `m + ε` (docs/concepts/fusion-art.md §1.6; FALCON).
    #[default]
    On,
    /// A reset node is only excluded; the vigilances stay as given, and there is no perfect
    /// mismatch. With one channel this is textbook fuzzy ART (Carpenter, Grossberg & Rosen
    /// 1991), which has no match tracking.
    Off,
}

/// A set of channel indices (at most [`MAX_CHANNELS`](crate::art::params::MAX_CHANNELS)), e.g. every
/// channel a node failed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ChannelSet(u64);

impl ChannelSet {
    /// Add channel `k`.
    pub fn insert(&mut self, k: usize) {
        self.0 |= 1 << k;
    }

    /// Whether channel `k` is in the set.
    pub fn contains(self, k: usize) -> bool {
        k < 64 && self.0 & (1 << k) != 0
    }

    /// The channels, in increasing order.
    pub fn iter(self) -> impl Iterator<Item = usize> {
        (0..64).filter(move |&k| self.contains(k))
    }

    /// The lowest channel, if any.
    pub fn first(self) -> Option<usize> {
        (self.0 != 0).then(|| self.0.trailing_zeros() as usize)
    }

    /// The channel when the set holds exactly one.
    pub fn only(self) -> Option<usize> {
        (self.0.count_ones() == 1).then(|| self.0.trailing_zeros() as usize)
    }

    /// Whether the set is empty.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }
}

impl FromIterator<usize> for ChannelSet {
    fn from_iter<I: IntoIterator<Item = usize>>(iter: I) -> Self {
        let mut set = ChannelSet::default();
        for k in iter {
            set.insert(k);
        }
        set
    }
}

/// How a search presents the input. The default is the network's baseline vigilances with
/// every present channel in the choice function, and match tracking on.
#[derive(Debug, Clone, Copy, Default)]
pub struct SearchOptions<'a> {
    /// Vigilance per channel, replacing the baselines (e.g. all 1 for rule insertion).
    pub vigilance: Option<&'a [f32]>,
    /// Which channels count in the choice function; a present channel left out here is still
    /// matched against its vigilance. `None`: every present channel.
    pub in_choice: Option<&'a [bool]>,
    /// Per channel, the least coverage `|x ∧ w| / |w|` a node needs, i.e. how much of the node's template
    /// (for a rule: of its conditions) the input must satisfy; 1 means the input lies inside
    /// the node's box. `None` or 0: no requirement (the paper). In a resonance search a node
    /// short of it is reset like one failing a vigilance.
    pub coverage: Option<&'a [f32]>,
    /// Match tracking in a resonance search ([`FusionArt::search`], [`FusionArt::present`]).
    pub match_tracking: MatchTracking,
}

/// A reset during a search: `node` failed the vigilance (or coverage) of the channels in
/// `failed`; match tracking then set the tracked channel's vigilance to `vigilance`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResetEvent {
    /// The node that failed.
    pub node: usize,
    /// Every channel whose vigilance it failed.
    pub failed: ChannelSet,
    /// The tracked channel's vigilance after the reset (unchanged without match tracking, or
    /// when the tracked channel is left out of the input).
    pub vigilance: f32,
}

/// The perfect-mismatch condition of docs/concepts/fusion-art.md §1.7: a node failed a channel's vigilance although it
/// matches the tracked channel perfectly (`m = 1`), so match tracking would need a vigilance
/// above 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PerfectMismatch {
    /// The node that failed.
    pub node: usize,
    /// Every channel whose vigilance it failed.
    pub failed: ChannelSet,
}

/// What a resonance search found.
#[derive(Debug, Clone, PartialEq)]
pub struct SearchResult {
    /// The node that resonated, if any; `None` means a new node would be committed.
    pub resonance: Option<Winner>,
    /// Set when the search ended in a perfect mismatch.
    pub perfect_mismatch: Option<PerfectMismatch>,
    /// Every reset, in order.
    pub resets: Vec<ResetEvent>,
}

/// What a learning presentation did.
#[derive(Debug, Clone, PartialEq)]
pub struct Presentation {
    /// The node that learned (possibly just committed).
    pub node: usize,
    /// Whether it was newly committed.
    pub committed: bool,
    /// The search that led there.
    pub search: SearchResult,
}

/// A fusion ART network with any number of channels.
#[derive(Debug, Clone)]
pub struct FusionArt {
    pub(super) params: ValidFusionArtParams,
    pub(super) store: WeightStore,
}

/// The first item with the largest key (a strictly larger key replaces, so ties go to the
/// earliest, i.e. the lowest index); `None` when there are no items. Every arg-max of the
/// crate (the search's first candidate, the greedy read-outs) is this one.
pub fn arg_max<T>(items: impl IntoIterator<Item = (T, f32)>) -> Option<(T, f32)> {
    let mut best: Option<(T, f32)> = None;
    for (item, key) in items {
        if best.as_ref().is_none_or(|(_, b)| key > *b) {
            best = Some((item, key));
        }
    }
    best
}

/// [`arg_max`] of a slice's values, with its index: the first position of the largest value.
/// Where the CPU has AVX2 the maximum is found eight values at a time and then its first
/// position, which gives [`arg_max`]'s answer (equal values, `−0` and `+0` among them, go to the
/// first) in fewer steps than a compare per value; a slice holding a NaN (which [`arg_max`]
/// passes over unless it comes first) takes [`arg_max`] itself.
pub fn arg_max_of(values: &[f32]) -> Option<(usize, f32)> {
    #[cfg(target_arch = "x86_64")]
    {
        if values.len() >= 2 * LANES && std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2, checked just above.
            if let Some(found) = unsafe { arg_max_avx2(values) } {
                return Some(found);
            }
        }
    }
    arg_max(values.iter().copied().enumerate())
}

/// [`arg_max_of`] in vectors: `None` when a value is NaN (or the slice is empty).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(super) fn arg_max_avx2(values: &[f32]) -> Option<(usize, f32)> {
    use std::arch::x86_64::*;
    let (blocks, rest) = values.as_chunks::<LANES>();
    let load = |b: &[f32; LANES]| {
        // SAFETY: `b` holds LANES floats.
        unsafe { _mm256_loadu_ps(b.as_ptr()) }
    };
    let (first, others) = blocks.split_first()?;
    let mut top = load(first);
    let mut nan = _mm256_cmp_ps::<_CMP_UNORD_Q>(top, top);
    for b in others {
        let v = load(b);
        top = _mm256_max_ps(top, v);
        nan = _mm256_or_ps(nan, _mm256_cmp_ps::<_CMP_UNORD_Q>(v, v));
    }
    if _mm256_movemask_ps(nan) != 0 || rest.iter().any(|v| v.is_nan()) {
        return None;
    }
    // The largest of the eight lanes and of the rest (no NaN, so any order gives it).
    let mut lanes = [0.0f32; LANES];
    // SAFETY: `lanes` holds LANES floats.
    unsafe { _mm256_storeu_ps(lanes.as_mut_ptr(), top) };
    let max = lanes
        .iter()
        .chain(rest)
        .fold(f32::NEG_INFINITY, |m, &v| if v > m { v } else { m });
    // Its first position.
    let wanted = _mm256_set1_ps(max);
    for (b, block) in blocks.iter().enumerate() {
        let equal = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_EQ_OQ>(load(block), wanted));
        if equal != 0 {
            let j = b * LANES + equal.trailing_zeros() as usize;
            return Some((j, values[j]));
        }
    }
    let j = blocks.len() * LANES + rest.iter().position(|&v| v == max)?;
    Some((j, values[j]))
}

/// Complement coding (docs/concepts/fusion-art.md §1.1): `x` followed by `1 − x`, so every input of the result has the
/// same norm (its length) and a template learns a box `[u, v]` rather than only a lower
/// bound. Fuzzy ART on raw inputs in [0, 1] needs it to keep categories from shrinking
/// toward 0; FALCON's state channel uses it for each numeric reading.
pub fn complement_code(x: &[f32]) -> Vec<f32> {
    x.iter()
        .copied()
        .chain(x.iter().map(|&v| 1.0 - v))
        .collect()
}

/// Channel `k`'s weight in the choice function: its γ when it is present in the input and in
/// the choice, else 0.
pub(super) fn choice_weight(
    c: &crate::art::params::ChannelParams,
    k: usize,
    input: &Input<'_>,
    in_choice: Option<&[bool]>,
) -> f32 {
    let used = input[k].is_some() && in_choice.is_none_or(|m| m[k]);
    if used { c.gamma } else { 0.0 }
}

/// Every value of channel `channel`'s input in [0, 1], in one branch-free pass (it runs on
/// every query); the element is looked up only when something is out of range. NaN fails
/// both comparisons.
pub(super) fn check_values(channel: usize, x: &[f32]) -> Result<(), ArtError> {
    let in_range = x.iter().fold(true, |ok, v| ok & (0.0..=1.0).contains(v));
    if !in_range
        && let Some((index, &value)) = x
            .iter()
            .enumerate()
            .find(|(_, v)| !(0.0..=1.0).contains(*v))
    {
        return Err(ArtError::Value {
            channel,
            index,
            value,
        });
    }
    Ok(())
}

pub(super) fn match_value(overlap: f32, input_norm: f32) -> f32 {
    if input_norm == 0.0 {
        1.0
    } else {
        overlap / input_norm
    }
}

impl FusionArt {
    /// An empty network (no committed nodes).
    pub fn new(params: ValidFusionArtParams) -> Self {
        let widths: Vec<usize> = params.channels().iter().map(|c| c.width).collect();
        Self {
            store: WeightStore::new(&widths),
            params,
        }
    }

    /// The parameters.
    pub fn params(&self) -> &ValidFusionArtParams {
        &self.params
    }

    /// Number of channels.
    pub fn channel_count(&self) -> usize {
        self.params.channels().len()
    }

    /// Number of committed nodes.
    pub fn node_count(&self) -> usize {
        self.store.nodes()
    }

    /// Bytes of heap memory held by the weights (capacity, including block padding and norms).
    pub fn weight_heap_bytes(&self) -> usize {
        self.store.heap_bytes()
    }

    pub(super) fn check_node(&self, node: usize) -> Result<(), ArtError> {
        if node < self.node_count() {
            Ok(())
        } else {
            Err(ArtError::NoSuchNode {
                node,
                count: self.node_count(),
            })
        }
    }

    /// A node's weights on one channel.
    pub fn weights(&self, node: usize, channel: usize) -> Result<Vec<f32>, ArtError> {
        self.check_node(node)?;
        self.check_channel_index(channel)?;
        Ok(self.store.weights(channel, node))
    }

    /// One weight of a node, without allocating.
    pub fn weight(&self, node: usize, channel: usize, dim: usize) -> Result<f32, ArtError> {
        self.check_node(node)?;
        self.check_channel_index(channel)?;
        let width = self.params.channels()[channel].width;
        if dim >= width {
            return Err(ArtError::Width {
                channel,
                expected: width,
                got: dim + 1,
            });
        }
        Ok(self.store.get(channel, node, dim))
    }

    /// A node's weights on one channel, element by element, without a vector (node and
    /// channel checked once).
    #[inline]
    pub fn weights_iter(
        &self,
        node: usize,
        channel: usize,
    ) -> Result<impl Iterator<Item = f32> + '_, ArtError> {
        self.check_node(node)?;
        self.check_channel_index(channel)?;
        Ok(self.store.node_weights(channel, node))
    }

    pub(super) fn check_channel_index(&self, channel: usize) -> Result<(), ArtError> {
        if channel < self.channel_count() {
            Ok(())
        } else {
            Err(ArtError::ChannelCount {
                expected: self.channel_count(),
                got: channel + 1,
            })
        }
    }

    /// Check one channel's vector: width and every value in [0, 1].
    pub fn check_channel(&self, channel: usize, x: &[f32]) -> Result<(), ArtError> {
        self.check_channel_index(channel)?;
        let expected = self.params.channels()[channel].width;
        if x.len() != expected {
            return Err(ArtError::Width {
                channel,
                expected,
                got: x.len(),
            });
        }
        check_values(channel, x)
    }

    /// Check a whole input.
    pub fn check_input(&self, input: &Input<'_>) -> Result<(), ArtError> {
        self.check_shape(input)?;
        for (k, x) in input.iter().enumerate() {
            if let Some(x) = x {
                check_values(k, x)?;
            }
        }
        Ok(())
    }

    /// The part of [`FusionArt::check_input`] that costs nothing per element: the channel
    /// count and the widths. The queries of checked values, for inputs whose values the caller
    /// has checked, still check this, so a mismatched input is an error, never a panic.
    pub(super) fn check_shape(&self, input: &Input<'_>) -> Result<(), ArtError> {
        if input.len() != self.channel_count() {
            return Err(ArtError::ChannelCount {
                expected: self.channel_count(),
                got: input.len(),
            });
        }
        for ((channel, x), c) in input.iter().enumerate().zip(self.params.channels()) {
            if let Some(x) = x
                && x.len() != c.width
            {
                return Err(ArtError::Width {
                    channel,
                    expected: c.width,
                    got: x.len(),
                });
            }
        }
        Ok(())
    }

    /// A per-channel option: one value per channel, each in [0, 1].
    pub(super) fn check_per_channel(
        &self,
        what: &'static str,
        values: Option<&[f32]>,
    ) -> Result<(), ArtError> {
        let Some(values) = values else { return Ok(()) };
        let n = self.channel_count();
        if values.len() != n {
            return Err(ArtError::OptionLength {
                what,
                expected: n,
                got: values.len(),
            });
        }
        match values
            .iter()
            .enumerate()
            .find(|(_, v)| !(0.0..=1.0).contains(*v))
        {
            Some((channel, &value)) => Err(ArtError::OptionValue {
                what,
                channel,
                value,
            }),
            None => Ok(()),
        }
    }

    pub(super) fn check_options(&self, options: &SearchOptions<'_>) -> Result<(), ArtError> {
        let n = self.channel_count();
        self.check_per_channel("vigilance", options.vigilance)?;
        self.check_per_channel("coverage", options.coverage)?;
        if let Some(c) = options.in_choice
            && c.len() != n
        {
            return Err(ArtError::OptionLength {
                what: "in_choice",
                expected: n,
                got: c.len(),
            });
        }
        Ok(())
    }
}
