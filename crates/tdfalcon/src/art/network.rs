//! The fusion ART network: choice, competition, match, resonance search with match tracking,
//! template learning (SPEC section 1).
//!
//! Asking and learning are kept apart: every `&self` method is a query that changes nothing
//! ([`FusionArt::choice_values`], [`FusionArt::best_match`], [`FusionArt::evaluate_one_hot`],
//! [`FusionArt::search`], ...); only [`FusionArt::learn`], [`FusionArt::commit`],
//! [`FusionArt::overwrite`] and [`FusionArt::present`] change the network.

use std::collections::BinaryHeap;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::params::{MAX_CHANNELS, ParamError, ValidFusionArtParams};
use super::store::{
    BlockView, LANES, LaneMask, SMALL_BLOCKS, SMALL_CHANNELS, SmallOverlaps, WeightStore,
    add_choice_term, add_choice_term_over, any_lane, best_lane, choice_denominators,
    coverage_floors, match_floor, meets, min, require_floors, require_match_and_coverage, scan,
};

/// Channels whose choice terms [`FusionArt::all_choices`] hands to the small-network kernel
/// (FALCON's three).
const SMALL_TERMS: usize = SMALL_CHANNELS;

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
    /// After a reset, the tracked channel's vigilance becomes `m + ε` (SPEC 1.6; FALCON).
    #[default]
    On,
    /// A reset node is only excluded; the vigilances stay as given, and there is no perfect
    /// mismatch. With one channel this is textbook fuzzy ART (Carpenter, Grossberg & Rosen
    /// 1991), which has no match tracking.
    Off,
}

/// A set of channel indices (at most [`MAX_CHANNELS`](super::params::MAX_CHANNELS)), e.g. every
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

/// The perfect-mismatch condition of SPEC 1.7: a node failed a channel's vigilance although it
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
    params: ValidFusionArtParams,
    store: WeightStore,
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
fn arg_max_avx2(values: &[f32]) -> Option<(usize, f32)> {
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

/// Complement coding (SPEC 1.1): `x` followed by `1 − x`, so every input of the result has the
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
fn choice_weight(
    c: &super::params::ChannelParams,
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
fn check_values(channel: usize, x: &[f32]) -> Result<(), ArtError> {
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

fn match_value(overlap: f32, input_norm: f32) -> f32 {
    if input_norm == 0.0 {
        1.0
    } else {
        overlap / input_norm
    }
}

/// What a search or query needs of its input and options, worked out once: per channel the
/// choice weight (γ or 0), the vigilance, the coverage and the input's norm `|x|`; and the
/// buffers of the query's work. Queries come from a per-thread pool ([`PooledQuery`]), so a
/// warm query allocates nothing. The per-channel values are arrays of the most channels a
/// network has, of which the first `channel_count` are used: nothing to size per query.
struct Query {
    gammas: [f32; MAX_CHANNELS],
    vigilance: [f32; MAX_CHANNELS],
    coverage: [f32; MAX_CHANNELS],
    input_norms: [f32; MAX_CHANNELS],
    /// Choice values of every node (a resonance search).
    choices: Vec<f32>,
    /// The candidates of a resonance search after its first reset.
    heap: Vec<Candidate>,
    /// Per channel, choice terms of one block (per-action evaluation).
    terms: Vec<[f32; LANES]>,
    /// Per action, the best node (per-action evaluation).
    winners: Vec<Option<Winner>>,
    /// The present channels whose vigilance or coverage can fail a node, in channel order,
    /// as of the query's vigilances (the scans read them before match tracking raises any);
    /// filled by [`FusionArt::scan_query`] only.
    lane_tests: Vec<LaneTest>,
    /// The present channels in the choice (weight not 0), in channel order; filled by
    /// [`FusionArt::scan_query`] only.
    choice_channels: Vec<ChoiceChannel>,
}

/// A present channel's vigilance and coverage, as a scan's visitor tests them lane by lane.
#[derive(Clone, Copy)]
struct LaneTest {
    channel: usize,
    /// The vigilance's [`match_floor`].
    floor: f32,
    coverage: f32,
}

/// A channel's term `γ·|x ∧ w| / (α + |w|)` of the choice function.
#[derive(Clone, Copy)]
struct ChoiceChannel {
    channel: usize,
    gamma: f32,
    alpha: f32,
}

impl Default for Query {
    fn default() -> Self {
        Self {
            gammas: [0.0; MAX_CHANNELS],
            vigilance: [0.0; MAX_CHANNELS],
            coverage: [0.0; MAX_CHANNELS],
            input_norms: [0.0; MAX_CHANNELS],
            choices: Vec::new(),
            heap: Vec::new(),
            terms: Vec::new(),
            winners: Vec::new(),
            lane_tests: Vec::new(),
            choice_channels: Vec::new(),
        }
    }
}

thread_local! {
    // Boxed: taking a query from the pool and giving it back then moves a pointer.
    #[allow(clippy::vec_box)]
    static QUERY_POOL: std::cell::RefCell<Vec<Box<Query>>> = const { std::cell::RefCell::new(Vec::new()) };
    /// The query most recently given back: most queries take it and give it back with no
    /// other query alive, so the pool's vector (a borrow flag, a length) is seldom touched.
    static QUERY_SLOT: std::cell::Cell<Option<Box<Query>>> = const { std::cell::Cell::new(None) };
}

/// A [`Query`] taken from this thread's pool and given back when dropped (boxed, so that
/// taking and giving back move a pointer, not the buffers' headers).
struct PooledQuery(Option<Box<Query>>);

impl PooledQuery {
    fn take() -> Self {
        let q = QUERY_SLOT
            .take()
            .or_else(|| QUERY_POOL.with_borrow_mut(Vec::pop))
            .unwrap_or_default();
        PooledQuery(Some(q))
    }
}

impl Drop for PooledQuery {
    fn drop(&mut self) {
        if let Some(q) = self.0.take() {
            // Into the slot; a query already there (two were alive) goes to the pool.
            if let Some(other) = QUERY_SLOT.replace(Some(q)) {
                QUERY_POOL.with_borrow_mut(|pool| pool.push(other));
            }
        }
    }
}

impl std::ops::Deref for PooledQuery {
    type Target = Query;
    fn deref(&self) -> &Query {
        self.0
            .as_deref()
            .expect("a pooled query is present until dropped")
    }
}

impl std::ops::DerefMut for PooledQuery {
    fn deref_mut(&mut self) -> &mut Query {
        self.0
            .as_deref_mut()
            .expect("a pooled query is present until dropped")
    }
}

/// One pass over the nodes for the first channels of a learning presentation (the agent's
/// `(S, a)` pass, whose arg-max is `Q(s, a)`): every node's choice value over those channels
/// and, in a small network, every node's overlaps on them, so that the search completing it
/// ([`FusionArt::search_after_pass_unchecked`]) neither scans those channels again nor sums a
/// candidate's overlaps again for its vigilance test. Kept by its owner, so a warm pass
/// allocates nothing.
#[derive(Debug, Clone, Default)]
pub(crate) struct PrefixPass {
    /// Per node, the choice value.
    choices: Vec<f32>,
    /// `[block][channel][lane]`: the overlaps, when `recorded` (sized at the first pass; a
    /// vector, so that an empty pass, which the agent swaps in while it learns, allocates
    /// nothing).
    overlaps: Vec<[[f32; LANES]; SMALL_CHANNELS]>,
    /// Whether `overlaps` holds the present channels' overlaps of every node.
    recorded: bool,
    /// The channels present in the pass's input.
    present: ChannelSet,
    /// The nodes when the pass was made.
    nodes: usize,
}

impl PrefixPass {
    /// Every node's choice value.
    pub(crate) fn choices(&self) -> &[f32] {
        &self.choices
    }

    /// The record of overlaps.
    fn record(overlaps: &mut Vec<[[f32; LANES]; SMALL_CHANNELS]>) -> &mut SmallOverlaps {
        overlaps.resize(SMALL_BLOCKS, [[0.0; LANES]; SMALL_CHANNELS]);
        (&mut overlaps[..])
            .try_into()
            .expect("the record holds SMALL_BLOCKS blocks")
    }

    /// Room for the choice values of `nodes` nodes in whole blocks, so that the next pass
    /// allocates nothing.
    pub(crate) fn reserve(&mut self, nodes: usize) {
        let room = nodes.div_ceil(LANES) * LANES;
        self.choices
            .reserve(room.saturating_sub(self.choices.len()));
    }
}

/// The channels present in an input.
fn present_channels(input: &Input<'_>) -> ChannelSet {
    let mut set = ChannelSet::default();
    for (k, x) in input.iter().enumerate() {
        if x.is_some() {
            set.insert(k);
        }
    }
    set
}

/// The live lanes of a block whose nodes meet the vigilance and the coverage of every channel
/// in `tests` (a channel whose tests pass every lane is left out of them).
#[inline(always)]
fn qualifying_lanes(view: &BlockView<'_>, tests: &[LaneTest]) -> LaneMask {
    let mut ok = view.live;
    for t in tests {
        let (o, norms) = (&view.overlaps[t.channel], &view.norms[t.channel]);
        require_match_and_coverage(&mut ok, o, t.floor, norms, t.coverage);
    }
    ok
}

/// Add the choice terms of `channels` to `t`, in their order.
#[inline(always)]
fn add_choice_terms(t: &mut [f32; LANES], view: &BlockView<'_>, channels: &[ChoiceChannel]) {
    for c in channels {
        add_choice_term(
            t,
            c.gamma,
            c.alpha,
            &view.overlaps[c.channel],
            &view.norms[c.channel],
        );
    }
}

/// The choice values `T_j` of one block's lanes.
#[inline(always)]
fn block_choices(
    channels: &[super::params::ChannelParams],
    gammas: &[f32],
    view: &super::store::BlockView<'_>,
) -> [f32; LANES] {
    let mut t = [0.0f32; LANES];
    for (k, c) in channels.iter().enumerate() {
        if gammas[k] == 0.0 {
            continue;
        }
        let norms = &view.norms[k];
        let o = &view.overlaps[k];
        for l in 0..LANES {
            t[l] += gammas[k] * o[l] / (c.alpha + norms[l]);
        }
    }
    t
}

/// Heap entry: larger choice first (by `f32::total_cmp`), then lower index, packed into one
/// integer so that building the heap of every node, once per search after a reset, costs
/// integer comparisons only (it dominated rule insertion at vigilance 1).
#[derive(PartialEq, Eq, PartialOrd, Ord)]
struct Candidate(u128);

impl Candidate {
    fn new(choice: f32, node: usize) -> Self {
        // The order of `f32::total_cmp`, as an unsigned integer.
        let bits = choice.to_bits() as i32;
        let ordered = (bits ^ ((((bits >> 31) as u32) >> 1) as i32)) as u32 ^ 0x8000_0000;
        Self((u128::from(ordered) << 64) | u128::from(u64::MAX - node as u64))
    }

    fn node(&self) -> usize {
        (u64::MAX - self.0 as u64) as usize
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

    fn check_node(&self, node: usize) -> Result<(), ArtError> {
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

    fn check_channel_index(&self, channel: usize) -> Result<(), ArtError> {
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
    /// count and the widths. The `_unchecked` queries, for inputs whose values the caller
    /// has checked, still check this, so a mismatched input is an error, never a panic.
    fn check_shape(&self, input: &Input<'_>) -> Result<(), ArtError> {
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
    fn check_per_channel(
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

    fn check_options(&self, options: &SearchOptions<'_>) -> Result<(), ArtError> {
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

    /// Per channel: the weight of its choice term (γ, or 0 when left out of the choice).
    fn choice_weights(&self, input: &Input<'_>, in_choice: Option<&[bool]>) -> Vec<f32> {
        let mut out = vec![0.0; self.channel_count()];
        self.fill_choice_weights(input, in_choice, &mut out);
        out
    }

    /// [`FusionArt::choice_weights`] into the first channel-count entries of `out`.
    fn fill_choice_weights(&self, input: &Input<'_>, in_choice: Option<&[bool]>, out: &mut [f32]) {
        for ((k, c), out) in self.params.channels().iter().enumerate().zip(out) {
            *out = choice_weight(c, k, input, in_choice);
        }
    }

    /// Choice values `T_j` of every node (every present channel in the choice).
    pub fn choice_values(&self, input: &Input<'_>) -> Result<Vec<f32>, ArtError> {
        self.check_input(input)?;
        let gammas = self.choice_weights(input, None);
        let mut out = Vec::new();
        self.all_choices(input, &gammas, &mut out);
        Ok(out)
    }

    /// Choice values of every node into `out` (its buffer reused).
    fn all_choices(&self, input: &Input<'_>, gammas: &[f32], out: &mut Vec<f32>) {
        self.all_choices_recording(input, gammas, out, None);
    }

    /// [`FusionArt::all_choices`], keeping the present channels' overlaps in `record` when
    /// the network is small enough for the small-network kernel: whether it did.
    fn all_choices_recording(
        &self,
        input: &Input<'_>,
        gammas: &[f32],
        out: &mut Vec<f32>,
        record: Option<&mut SmallOverlaps>,
    ) -> bool {
        let n = self.node_count();
        let channels = self.params.channels();
        if self.store.blocks() <= SMALL_BLOCKS && channels.len() <= SMALL_TERMS {
            // The paper's sizes: the small-network scan's overlaps, with the terms added
            // channel after channel over every block, as `block_choices` adds them.
            let mut terms = [(0.0f32, 0.0f32); SMALL_TERMS];
            for ((t, c), &gamma) in terms.iter_mut().zip(channels).zip(gammas) {
                *t = (gamma, c.alpha);
            }
            out.clear();
            out.resize(self.store.blocks() * LANES, 0.0);
            let blocks = out.as_chunks_mut::<LANES>().0;
            if self
                .store
                .small_choices(input, &terms[..channels.len()], blocks, record)
            {
                out.truncate(n);
                return true;
            }
        }
        out.clear();
        out.reserve(n.div_ceil(LANES) * LANES);
        scan(
            &self.store,
            input,
            #[inline(always)]
            |view| out.extend_from_slice(&block_choices(channels, gammas, view)),
        );
        out.truncate(n);
        false
    }

    /// Match values `m_node^k` per channel (`None` for channels left out of the input).
    pub fn match_values(
        &self,
        node: usize,
        input: &Input<'_>,
    ) -> Result<Vec<Option<f32>>, ArtError> {
        self.check_input(input)?;
        self.check_node(node)?;
        Ok(self.matches_of(node, input))
    }

    fn matches_of(&self, node: usize, input: &Input<'_>) -> Vec<Option<f32>> {
        input
            .iter()
            .enumerate()
            .map(|(k, x)| {
                x.map(|x| {
                    let norm: f32 = x.iter().sum();
                    match_value(self.store.overlap(k, node, x), norm)
                })
            })
            .collect()
    }

    /// `x ∧ w_node^channel`: the node's read-out onto a channel (paper equation 7).
    pub fn readout(&self, node: usize, channel: usize, x: &[f32]) -> Result<Vec<f32>, ArtError> {
        self.check_node(node)?;
        self.check_channel(channel, x)?;
        Ok(x.iter()
            .enumerate()
            .map(|(d, &xd)| min(xd, self.store.get(channel, node, d)))
            .collect())
    }

    /// The best node that meets fixed vigilances (no match tracking, no learning): the largest
    /// `T_j` among nodes with `m_j^k ≥ vigilance[k]` on every present channel. This is the
    /// query used by direct code access. `None` when no node qualifies.
    pub fn best_match(
        &self,
        input: &Input<'_>,
        options: &SearchOptions<'_>,
    ) -> Result<Option<Winner>, ArtError> {
        self.check_input(input)?;
        self.check_options(options)?;
        self.best_match_unchecked(input, options)
    }

    /// [`FusionArt::best_match`] of an input and options whose values the caller has checked
    /// (in [0, 1]; the shape is checked here): a caller that asks several queries of one
    /// checked state checks its values once.
    pub(crate) fn best_match_unchecked(
        &self,
        input: &Input<'_>,
        options: &SearchOptions<'_>,
    ) -> Result<Option<Winner>, ArtError> {
        self.check_shape(input)?;
        let q = self.scan_query(input, options);
        let Query {
            lane_tests,
            choice_channels,
            ..
        } = &*q;
        let mut best: Option<Winner> = None;
        scan(
            &self.store,
            input,
            #[inline(always)]
            |view| {
                // Vigilance and coverage first: a block where no node qualifies needs no
                // choice values (and their divisions) at all.
                let ok = qualifying_lanes(view, lane_tests);
                if !any_lane(&ok) {
                    return;
                }
                let mut t = [0.0f32; LANES];
                add_choice_terms(&mut t, view, choice_channels);
                if let Some((l, choice)) = best_lane(&t, &ok, best.map(|b| b.choice)) {
                    best = Some(Winner {
                        node: view.block * LANES + l,
                        choice,
                    });
                }
            },
        );
        Ok(best)
    }

    /// For a channel coded one-hot (e.g. FALCON's actions): present every unit vector `e_a` of
    /// `channel` together with the rest of `input`, in one pass over the nodes, and return the
    /// best qualifying node for each `a` (fixed vigilances, no learning). `input[channel]` is
    /// ignored. With a one-hot `e_a`, `|e_a ∧ w_j| = w_j[a]`, so each extra action costs one
    /// add per node, not another pass.
    pub fn evaluate_one_hot(
        &self,
        input: &Input<'_>,
        channel: usize,
        options: &SearchOptions<'_>,
    ) -> Result<Vec<Option<Winner>>, ArtError> {
        self.evaluate_one_hot_with(input, channel, options, <[Option<Winner>]>::to_vec)
    }

    /// [`FusionArt::evaluate_one_hot`], handing the winners to `read` instead of returning
    /// them, from buffers this thread reuses: no allocation once warm (when
    /// `input[channel]` is already `None`).
    pub fn evaluate_one_hot_with<R>(
        &self,
        input: &Input<'_>,
        channel: usize,
        options: &SearchOptions<'_>,
        read: impl FnOnce(&[Option<Winner>]) -> R,
    ) -> Result<R, ArtError> {
        self.check_channel_index(channel)?;
        let owned: Vec<Option<&[f32]>>;
        let rest: &Input<'_> = if input.get(channel).is_some_and(Option::is_some) {
            owned = input
                .iter()
                .enumerate()
                .map(|(k, x)| if k == channel { None } else { *x })
                .collect();
            &owned
        } else {
            input
        };
        self.check_input(rest)?;
        self.check_options(options)?;
        let width = self.params.channels()[channel].width;
        let use_one_hot = options.in_choice.is_none_or(|m| m[channel]);
        let mut q = self.scan_query(rest, options);
        let Query {
            vigilance,
            coverage,
            winners: best,
            terms,
            lane_tests,
            choice_channels,
            ..
        } = &mut *q;
        // `channel` is left out of `rest`, so the choice's channels split around it.
        let (before, after) =
            choice_channels.split_at(choice_channels.partition_point(|c| c.channel < channel));
        let c = &self.params.channels()[channel];
        // |e_a| = 1, so the match of the one-hot channel is w[a] itself.
        let floor = match_floor(1.0, vigilance[channel]);
        let coverage = coverage[channel];
        best.clear();
        best.resize(width, None);
        terms.clear();
        terms.resize(after.len(), [0.0f32; LANES]);
        scan(
            &self.store,
            rest,
            #[inline(always)]
            |view| {
                let ok = qualifying_lanes(view, lane_tests);
                if !any_lane(&ok) {
                    return;
                }
                // Sum in channel order, as the generic choice does: channels before `channel`,
                // then its term, then the channels after it.
                let mut t_before = [0.0f32; LANES];
                add_choice_terms(&mut t_before, view, before);
                // The terms after it are the same for every action: worked out once.
                for (term, c) in terms.iter_mut().zip(after) {
                    *term = [0.0; LANES];
                    add_choice_terms(term, view, std::slice::from_ref(c));
                }
                // The same norms for every action: their denominators and coverage floors once.
                let norms = &view.norms[channel];
                let denominators = choice_denominators(c.alpha, norms);
                let coverage_floors = coverage_floors(norms, coverage);
                let (gamma, floor) = (c.gamma, floor);
                let first = view.block * LANES;
                for (row, best_a) in view.rows(channel).iter().zip(best.iter_mut()) {
                    let mut t = t_before;
                    if use_one_hot {
                        add_choice_term_over(&mut t, gamma, row, &denominators);
                    }
                    for term in terms.iter() {
                        for l in 0..LANES {
                            t[l] += term[l];
                        }
                    }
                    let mut ok_a = ok;
                    require_floors(&mut ok_a, row, floor, &coverage_floors);
                    if let Some((l, choice)) = best_lane(&t, &ok_a, best_a.map(|b| b.choice)) {
                        *best_a = Some(Winner {
                            node: first + l,
                            choice,
                        });
                    }
                }
            },
        );
        Ok(read(best))
    }

    /// The [`Query`] of an input under options (both checked by the caller).
    fn query(&self, input: &Input<'_>, options: &SearchOptions<'_>) -> PooledQuery {
        let mut pooled = PooledQuery::take();
        let q = &mut *pooled;
        for (k, c) in self.params.channels().iter().enumerate() {
            q.gammas[k] = choice_weight(c, k, input, options.in_choice);
            q.vigilance[k] = options.vigilance.map_or(c.vigilance, |v| v[k]);
            q.coverage[k] = options.coverage.map_or(0.0, |v| v[k]);
            q.input_norms[k] = input[k].map_or(0.0, |x| x.iter().sum::<f32>());
        }
        pooled
    }

    /// [`FusionArt::query`] for a scan whose visitor tests lanes ([`qualifying_lanes`]) and
    /// sums the choice ([`add_choice_terms`]): with the lane tests and the choice channels
    /// worked out too (the learning search's queries need neither, so they skip this).
    fn scan_query(&self, input: &Input<'_>, options: &SearchOptions<'_>) -> PooledQuery {
        let mut pooled = self.query(input, options);
        let q = &mut *pooled;
        q.lane_tests.clear();
        q.choice_channels.clear();
        for (k, c) in self.params.channels().iter().enumerate() {
            if input[k].is_none() {
                continue;
            }
            let (norm, vigilance, coverage) = (q.input_norms[k], q.vigilance[k], q.coverage[k]);
            if (vigilance > 0.0 && norm != 0.0) || coverage > 0.0 {
                q.lane_tests.push(LaneTest {
                    channel: k,
                    floor: match_floor(norm, vigilance),
                    coverage,
                });
            }
            if q.gammas[k] != 0.0 {
                q.choice_channels.push(ChoiceChannel {
                    channel: k,
                    gamma: q.gammas[k],
                    alpha: c.alpha,
                });
            }
        }
        pooled
    }

    /// Every present channel on which `node` fails the vigilance or the coverage;
    /// `overlap(k, node, x)` gives `|x ∧ w_node^k|` (summed from the weights, or as a pass
    /// recorded it).
    fn failed_channels(
        &self,
        node: usize,
        input: &Input<'_>,
        q: &Query,
        overlap: &impl Fn(usize, usize, &[f32]) -> f32,
    ) -> ChannelSet {
        input
            .iter()
            .enumerate()
            .filter(|(k, x)| {
                x.is_some_and(|x| {
                    let o = overlap(*k, node, x);
                    !meets(o, q.input_norms[*k], q.vigilance[*k])
                        || !meets(o, self.store.norm(*k, node), q.coverage[*k])
                })
            })
            .map(|(k, _)| k)
            .collect()
    }

    /// The resonance search of a learning presentation, without learning: nodes are tried in
    /// decreasing order of `T_j` (ties to the lowest index); a node failing a vigilance (or a
    /// coverage) is reset and, with match tracking, the tracked channel's vigilance raised to
    /// `m + ε`. Ends at the first node that resonates, or with no resonance (a new node would
    /// be committed), reporting a perfect mismatch when one ended it. When the tracked channel
    /// is left out of the input there is nothing to track: a failing node is reset and the
    /// search goes on.
    pub fn search(
        &self,
        input: &Input<'_>,
        options: &SearchOptions<'_>,
    ) -> Result<SearchResult, ArtError> {
        let mut resets = Vec::new();
        let (resonance, perfect_mismatch) =
            self.search_with(input, options, |event| resets.push(event))?;
        Ok(SearchResult {
            resonance,
            perfect_mismatch,
            resets,
        })
    }

    /// [`FusionArt::search`], telling each reset to `on_reset` instead of recording it: with
    /// a warm thread it allocates nothing. Returns the resonance and the perfect mismatch.
    pub fn search_with(
        &self,
        input: &Input<'_>,
        options: &SearchOptions<'_>,
        mut on_reset: impl FnMut(ResetEvent),
    ) -> Result<(Option<Winner>, Option<PerfectMismatch>), ArtError> {
        self.check_input(input)?;
        self.check_options(options)?;
        let mut pooled = self.query(input, options);
        let q = &mut *pooled;
        let tracked = self.params.tracked_channel();
        let tracked_input = match options.match_tracking {
            MatchTracking::On => input[tracked],
            MatchTracking::Off => None,
        };
        let epsilon = self.params.match_tracking_epsilon();
        let mut choices = std::mem::take(&mut q.choices);
        self.all_choices(input, &q.gammas, &mut choices);
        let outcome = self.search_choices(
            input,
            q,
            &choices,
            tracked,
            tracked_input,
            epsilon,
            &|k, j, x| self.store.overlap(k, j, x),
            &mut on_reset,
        );
        q.choices = choices;
        Ok(outcome)
    }

    /// Choice values `T_j` of every node into `out` (its buffer reused), every present
    /// channel in the choice: [`FusionArt::choice_values`] without a new vector.
    pub fn choice_values_into(
        &self,
        input: &Input<'_>,
        out: &mut Vec<f32>,
    ) -> Result<(), ArtError> {
        self.check_input(input)?;
        let mut q = PooledQuery::take();
        self.fill_choice_weights(input, None, &mut q.gammas);
        self.all_choices(input, &q.gammas, out);
        Ok(())
    }

    /// The [`PrefixPass`] of an input whose values the caller has checked (its shape is
    /// checked here): every node's choice value, every present channel in the choice, as
    /// [`FusionArt::choice_values_into`] gives them, and, in a small network, every node's
    /// overlaps.
    pub(crate) fn prefix_pass_unchecked(
        &self,
        input: &Input<'_>,
        pass: &mut PrefixPass,
    ) -> Result<(), ArtError> {
        self.check_shape(input)?;
        let channels = self.params.channels();
        pass.present = present_channels(input);
        pass.nodes = self.node_count();
        pass.recorded = if channels.len() <= SMALL_TERMS {
            // FALCON's three channels: the choice weights on the stack, not in a pooled query.
            let mut gammas = [0.0f32; SMALL_TERMS];
            for (k, (gamma, c)) in gammas.iter_mut().zip(channels).enumerate() {
                *gamma = choice_weight(c, k, input, None);
            }
            let gammas = &gammas[..channels.len()];
            let record = PrefixPass::record(&mut pass.overlaps);
            self.all_choices_recording(input, gammas, &mut pass.choices, Some(record))
        } else {
            let mut q = PooledQuery::take();
            self.fill_choice_weights(input, None, &mut q.gammas);
            self.all_choices(input, &q.gammas, &mut pass.choices);
            false
        };
        Ok(())
    }

    /// [`FusionArt::search_with`] when the choice values of the first `prefix` channels are
    /// already known: `choices` holds, per node, [`FusionArt::choice_values_into`] of the
    /// same input with channels `prefix..` left out (and every channel below `prefix` that
    /// is present in the choice here). The terms of the later channels are added in channel
    /// order, so the choice values are the bits a full pass gives, at the cost of the later
    /// channels alone. `choices` is used up (it ends holding the search's choice values).
    pub fn search_after_prefix(
        &self,
        input: &Input<'_>,
        options: &SearchOptions<'_>,
        prefix: usize,
        choices: &mut [f32],
        mut on_reset: impl FnMut(ResetEvent),
    ) -> Result<(Option<Winner>, Option<PerfectMismatch>), ArtError> {
        self.check_input(input)?;
        self.check_options(options)?;
        self.check_prefix(input, prefix, choices.len())?;
        let mut pooled = self.query(input, options);
        let q = &mut *pooled;
        self.add_later_terms(input, prefix, q, choices);
        let overlap = |k: usize, j: usize, x: &[f32]| self.store.overlap(k, j, x);
        Ok(self.complete_search(input, options, q, choices, &overlap, &mut on_reset))
    }

    /// [`FusionArt::search_after_prefix`] completing a [`PrefixPass`] of the same input with
    /// channels `prefix..` left out, for an input and options whose values the caller has
    /// checked (the shape, and that the pass covers every node and this input's channels
    /// below `prefix`, are checked here). In a small network the later channels' terms come
    /// from the small-network kernel, and a candidate's vigilance test reads the overlaps
    /// the pass and that kernel recorded instead of summing them again: the same sums, so
    /// the bits of [`FusionArt::search`]. The pass's choice values are used up, as `choices`
    /// are.
    pub(crate) fn search_after_pass_unchecked(
        &self,
        input: &Input<'_>,
        options: &SearchOptions<'_>,
        prefix: usize,
        pass: &mut PrefixPass,
        mut on_reset: impl FnMut(ResetEvent),
    ) -> Result<(Option<Winner>, Option<PerfectMismatch>), ArtError> {
        self.check_prefix(input, prefix, pass.choices.len())?;
        if pass.nodes != self.node_count() || pass.present != present_channels(&input[..prefix]) {
            return Err(ArtError::Data(
                "the prefix pass was made for another input or network than the search's"
                    .to_string(),
            ));
        }
        let mut pooled = self.query(input, options);
        let q = &mut *pooled;
        let channels = self.params.channels();
        let PrefixPass {
            choices,
            overlaps,
            recorded,
            ..
        } = pass;
        if *recorded {
            // The later channels (present even when out of the choice, to record their
            // overlaps) through the small-network kernel, on whole blocks.
            let mut later: [Option<&[f32]>; SMALL_TERMS] = [None; SMALL_TERMS];
            let mut terms = [(0.0f32, 0.0f32); SMALL_TERMS];
            for k in prefix..channels.len() {
                later[k] = input[k];
                terms[k] = (q.gammas[k], channels[k].alpha);
            }
            let n = choices.len();
            choices.resize(self.store.blocks() * LANES, 0.0);
            let blocks = choices.as_chunks_mut::<LANES>().0;
            let m = channels.len();
            let record = PrefixPass::record(overlaps);
            *recorded = self
                .store
                .small_choices(&later[..m], &terms[..m], blocks, Some(record));
            choices.truncate(n);
        }
        if *recorded {
            let overlap = |k: usize, j: usize, _: &[f32]| overlaps[j / LANES][k][j % LANES];
            Ok(self.complete_search(input, options, q, choices, &overlap, &mut on_reset))
        } else {
            self.add_later_terms(input, prefix, q, choices);
            let overlap = |k: usize, j: usize, x: &[f32]| self.store.overlap(k, j, x);
            Ok(self.complete_search(input, options, q, choices, &overlap, &mut on_reset))
        }
    }

    /// The prefix and the number of prefix choice values suit this network and input.
    fn check_prefix(
        &self,
        input: &Input<'_>,
        prefix: usize,
        values: usize,
    ) -> Result<(), ArtError> {
        self.check_shape(input)?;
        if prefix > self.channel_count() {
            return Err(ArtError::Data(format!(
                "a prefix of {prefix} channels for {} channels",
                self.channel_count()
            )));
        }
        if values != self.node_count() {
            return Err(ArtError::Data(format!(
                "{values} prefix choice values for {} nodes",
                self.node_count()
            )));
        }
        Ok(())
    }

    /// Add the choice terms of channels `prefix..` to `choices`, in channel order.
    fn add_later_terms(&self, input: &Input<'_>, prefix: usize, q: &Query, choices: &mut [f32]) {
        let channels = self.params.channels();
        for (k, x) in input.iter().enumerate().skip(prefix) {
            let (Some(x), gamma) = (x, q.gammas[k]) else {
                continue;
            };
            if gamma == 0.0 {
                continue;
            }
            self.store
                .add_choice_terms(k, x, gamma, channels[k].alpha, choices);
        }
    }

    /// The search over complete choice values, with the options' match tracking.
    fn complete_search(
        &self,
        input: &Input<'_>,
        options: &SearchOptions<'_>,
        q: &mut Query,
        choices: &[f32],
        overlap: &impl Fn(usize, usize, &[f32]) -> f32,
        on_reset: &mut impl FnMut(ResetEvent),
    ) -> (Option<Winner>, Option<PerfectMismatch>) {
        let tracked = self.params.tracked_channel();
        let tracked_input = match options.match_tracking {
            MatchTracking::On => input[tracked],
            MatchTracking::Off => None,
        };
        let epsilon = self.params.match_tracking_epsilon();
        self.search_choices(
            input,
            q,
            choices,
            tracked,
            tracked_input,
            epsilon,
            overlap,
            on_reset,
        )
    }

    /// The search proper over precomputed choice values; `overlap` as
    /// [`FusionArt::failed_channels`] takes it.
    #[allow(clippy::too_many_arguments)]
    fn search_choices(
        &self,
        input: &Input<'_>,
        q: &mut Query,
        choices: &[f32],
        tracked: usize,
        tracked_input: Option<&[f32]>,
        epsilon: f32,
        overlap: &impl Fn(usize, usize, &[f32]) -> f32,
        on_reset: &mut impl FnMut(ResetEvent),
    ) -> (Option<Winner>, Option<PerfectMismatch>) {
        // The first candidate usually resonates, so build the heap only after a reset.
        let Some((first, first_t)) = arg_max_of(choices) else {
            return (None, None);
        };
        let mut heap: Option<BinaryHeap<Candidate>> = None;
        let mut next = Some((first_t, first));
        let mut outcome = (None, None);
        while let Some((choice, node)) = next {
            let failed = self.failed_channels(node, input, q, overlap);
            if failed.is_empty() {
                outcome.0 = Some(Winner { node, choice });
                break;
            }
            let mut perfect = false;
            if let Some(x) = tracked_input {
                let m = match_value(overlap(tracked, node, x), q.input_norms[tracked]);
                perfect = m >= 1.0;
                if !perfect {
                    q.vigilance[tracked] = q.vigilance[tracked].max(m + epsilon);
                }
            }
            on_reset(ResetEvent {
                node,
                failed,
                vigilance: q.vigilance[tracked],
            });
            if perfect {
                outcome.1 = Some(PerfectMismatch { node, failed });
                break;
            }
            if q.vigilance[tracked] > 1.0 {
                break;
            }
            let heap = heap.get_or_insert_with(|| {
                // Every candidate has its own index, so the order of the pops is the same
                // however the heap is built (here in the buffer of the last search).
                let mut buffer = std::mem::take(&mut q.heap);
                buffer.clear();
                buffer.extend(
                    choices
                        .iter()
                        .enumerate()
                        .filter(|&(j, _)| j != first)
                        .map(|(j, &t)| Candidate::new(t, j)),
                );
                BinaryHeap::from(buffer)
            });
            next = heap.pop().map(|c| {
                let node = c.node();
                (choices[node], node)
            });
        }
        if let Some(heap) = heap {
            q.heap = heap.into_vec();
        }
        outcome
    }

    /// [`FusionArt::search`] without the trace: the same resonance and perfect mismatch, with
    /// `resets` left empty.
    ///
    /// When the tracked channel is present, match tracking is on and its vigilance starts at 1
    /// (rule insertion), match tracking can only raise it above 1, which ends the search; so
    /// whether a node ends the search (it resonates, is a perfect mismatch, or lifts the
    /// vigilance above 1) depends on that node alone, and one vectorised scan finds the first
    /// such node in the search's order. Walking the nodes one by one instead made inserting n
    /// rules cost O(n² log n). Every other case goes through [`FusionArt::search`].
    pub fn search_untraced(
        &self,
        input: &Input<'_>,
        options: &SearchOptions<'_>,
    ) -> Result<SearchResult, ArtError> {
        self.check_input(input)?;
        self.check_options(options)?;
        let q = self.scan_query(input, options);
        let tracked = self.params.tracked_channel();
        if q.vigilance[tracked] < 1.0
            || input[tracked].is_none()
            || options.match_tracking == MatchTracking::Off
        {
            let mut result = self.search(input, options)?;
            result.resets.clear();
            return Ok(result);
        }
        let epsilon = self.params.match_tracking_epsilon();
        let n = self.node_count();
        let channels = self.params.channels();
        let mut choices = Vec::with_capacity(n.div_ceil(LANES) * LANES);
        let mut ends = Vec::with_capacity(n.div_ceil(LANES) * LANES);
        scan(
            &self.store,
            input,
            #[inline(always)]
            |view| {
                let t = block_choices(channels, &q.gammas, view);
                let ok = qualifying_lanes(view, &q.lane_tests);
                // Per lane, without branches (so the lanes vectorise): the tracked match,
                // then whether the node ends the search.
                let mut lane_ends = [false; LANES];
                for ((end, &lane_ok), &o) in
                    lane_ends.iter_mut().zip(&ok).zip(&view.overlaps[tracked])
                {
                    let m = match_value(o, q.input_norms[tracked]);
                    *end =
                        (lane_ok != 0) | (m >= 1.0) | (q.vigilance[tracked].max(m + epsilon) > 1.0);
                }
                ends.extend_from_slice(&lane_ends);
                choices.extend_from_slice(&t);
            },
        );
        choices.truncate(n);
        ends.truncate(n);
        let mut result = SearchResult {
            resonance: None,
            perfect_mismatch: None,
            resets: Vec::new(),
        };
        // The search's order: its first candidate, then the heap's order.
        let Some((first, _)) = arg_max(choices.iter().copied().enumerate()) else {
            return Ok(result);
        };
        let end = if ends[first] {
            Some(first)
        } else {
            (0..n)
                .filter(|&j| j != first && ends[j])
                .max_by_key(|&j| Candidate::new(choices[j], j))
        };
        let Some(node) = end else {
            return Ok(result);
        };
        let failed = self.failed_channels(node, input, &q, &|k, j, x| self.store.overlap(k, j, x));
        if failed.is_empty() {
            result.resonance = Some(Winner {
                node,
                choice: choices[node],
            });
        } else if let Some(x) = input[tracked]
            && match_value(self.store.overlap(tracked, node, x), q.input_norms[tracked]) >= 1.0
        {
            result.perfect_mismatch = Some(PerfectMismatch { node, failed });
        }
        Ok(result)
    }

    fn check_learning_input(&self, input: &Input<'_>) -> Result<(), ArtError> {
        self.check_input(input)?;
        if input.iter().all(Option::is_none) {
            return Err(ArtError::NoChannelPresent);
        }
        Ok(())
    }

    /// Template learning (equation 6 of SPEC 1): `w ← (1 − β) w + β (x ∧ w)` on every present
    /// channel. A weight that would become subnormal (below `f32::MIN_POSITIVE`, left by slow
    /// learning shrinking a weight towards 0 step after step) is set to 0, so the network never
    /// holds subnormal weights: they are slow on x86 and unreadable as rules.
    pub fn learn(&mut self, node: usize, input: &Input<'_>) -> Result<(), ArtError> {
        self.learn_at_rate(node, input, None)
    }

    /// [`FusionArt::learn`] with channel `rate.0` learning at β = `rate.1` instead of its own
    /// (the agent's separate learning rate for rule nodes' state templates).
    pub fn learn_at_rate(
        &mut self,
        node: usize,
        input: &Input<'_>,
        rate: Option<(usize, f32)>,
    ) -> Result<(), ArtError> {
        self.check_learning_input(input)?;
        self.learn_at_rate_unchecked(node, input, rate)
    }

    /// [`FusionArt::learn_at_rate`] of an input whose values the caller has checked (the
    /// shape, the node and the rate are checked here).
    pub(crate) fn learn_at_rate_unchecked(
        &mut self,
        node: usize,
        input: &Input<'_>,
        rate: Option<(usize, f32)>,
    ) -> Result<(), ArtError> {
        self.check_shape(input)?;
        self.check_node(node)?;
        if let Some((channel, beta)) = rate
            && (channel >= self.channel_count() || !(0.0..=1.0).contains(&beta))
        {
            return Err(ArtError::Data(format!(
                "learning rate {beta} for channel {channel}: needs a channel below {} and a rate in [0, 1]",
                self.channel_count()
            )));
        }
        for (k, x) in input.iter().enumerate() {
            if let Some(x) = x {
                let beta = match rate {
                    Some((channel, beta)) if channel == k => beta,
                    _ => self.params.channels()[k].beta,
                };
                self.store.learn_template(k, node, x, beta);
            }
        }
        Ok(())
    }

    /// Commit a new node with `w = x` (one fast-learning step from an all-ones uncommitted
    /// node); channels left out of the input stay all ones (at least one must be present).
    /// Returns its index.
    pub fn commit(&mut self, input: &Input<'_>) -> Result<usize, ArtError> {
        self.check_learning_input(input)?;
        let node = self.store.push_or_ones(input);
        // Make room for the new size in this thread's query buffers now, so that the queries
        // and searches that follow allocate nothing.
        let mut q = PooledQuery::take();
        let room = self.store.blocks() * LANES;
        let (choices, heap) = (q.choices.len(), q.heap.len());
        q.choices.reserve(room.saturating_sub(choices));
        q.heap.reserve(room.saturating_sub(heap));
        // Past the size of one group, scans take the path with per-thread buffers.
        self.store.reserve_scan_buffers();
        Ok(node)
    }

    /// Replace a node's template on one channel (used by the perfect-mismatch options and by
    /// direct reward learning).
    pub fn overwrite(
        &mut self,
        node: usize,
        channel: usize,
        weights: &[f32],
    ) -> Result<(), ArtError> {
        self.check_node(node)?;
        self.check_channel(channel, weights)?;
        self.store.set(channel, node, weights);
        Ok(())
    }

    /// [`FusionArt::present`] through [`FusionArt::search_untraced`]: the same learning, no
    /// reset trace (fast at vigilance 1, as rule insertion presents).
    pub fn present_untraced(
        &mut self,
        input: &Input<'_>,
        options: &SearchOptions<'_>,
    ) -> Result<Presentation, ArtError> {
        self.check_learning_input(input)?;
        let search = self.search_untraced(input, options)?;
        self.learn_or_commit(input, search)
    }

    fn learn_or_commit(
        &mut self,
        input: &Input<'_>,
        search: SearchResult,
    ) -> Result<Presentation, ArtError> {
        let (node, committed) = match search.resonance {
            Some(w) => {
                self.learn(w.node, input)?;
                (w.node, false)
            }
            None => (self.commit(input)?, true),
        };
        Ok(Presentation {
            node,
            committed,
            search,
        })
    }

    /// A whole learning presentation, read literally: search; learn in the resonating node, or
    /// commit a new one when nothing resonates (also after a perfect mismatch, which is
    /// reported so callers can react).
    pub fn present(
        &mut self,
        input: &Input<'_>,
        options: &SearchOptions<'_>,
    ) -> Result<Presentation, ArtError> {
        self.check_learning_input(input)?;
        let search = self.search(input, options)?;
        self.learn_or_commit(input, search)
    }
}

/// The widest channel a saved network may have: [`crate::limits::MAX_NETWORK_WIDTH`].
pub const MAX_SAVED_WIDTH: usize = crate::limits::MAX_NETWORK_WIDTH;

/// The serialized form: parameters and, per channel, the weights node after node.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct NetworkData {
    params: ValidFusionArtParams,
    nodes: usize,
    weights: Vec<Vec<f32>>,
}

impl Serialize for FusionArt {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let weights = (0..self.channel_count())
            .map(|k| {
                (0..self.node_count())
                    .flat_map(|j| self.store.weights(k, j))
                    .collect()
            })
            .collect();
        NetworkData {
            params: self.params.clone(),
            nodes: self.node_count(),
            weights,
        }
        .serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for FusionArt {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let data = NetworkData::deserialize(deserializer)?;
        FusionArt::from_data(data).map_err(serde::de::Error::custom)
    }
}

impl FusionArt {
    fn from_data(data: NetworkData) -> Result<Self, ArtError> {
        let mut net = FusionArt::new(data.params);
        let widths: Vec<usize> = net.params.channels().iter().map(|c| c.width).collect();
        if data.weights.len() != widths.len() {
            return Err(ArtError::Data(format!(
                "{} weight channels for {} channels",
                data.weights.len(),
                widths.len()
            )));
        }
        // A crafted width must not make later buffers (an all-ones vector of the channel, a
        // block of LANES nodes) impossible to allocate, and `nodes × width` must not wrap
        // around: the limits every constructor checks (crate::limits).
        crate::limits::check_widths(&widths).map_err(ArtError::Data)?;
        for (k, (w, &width)) in data.weights.iter().zip(&widths).enumerate() {
            if data.nodes.checked_mul(width) != Some(w.len()) {
                return Err(ArtError::Data(format!(
                    "channel {k}: {} weights for {} nodes of width {width}",
                    w.len(),
                    data.nodes
                )));
            }
            if let Some(v) = w.iter().find(|v| !(0.0..=1.0).contains(*v)) {
                return Err(ArtError::Data(format!(
                    "channel {k}: weight {v} is not in [0, 1]"
                )));
            }
        }
        for j in 0..data.nodes {
            let node: Vec<&[f32]> = data
                .weights
                .iter()
                .zip(&widths)
                .map(|(w, &width)| &w[j * width..(j + 1) * width])
                .collect();
            net.store.push(&node);
        }
        Ok(net)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::art::params::{ChannelParams, FusionArtParams};
    use crate::art::store::tests::vector;
    use rand::{RngExt, SeedableRng};
    use rand_pcg::Pcg64Mcg;

    /// The vector arg-max gives the scalar one's index and value bits: ties (among them −0
    /// and +0), values on a coarse grid so that ties are common, NaN anywhere, every length
    /// from empty to a few blocks and a partial one.
    #[test]
    fn arg_max_of_is_arg_max() {
        let mut rng = Pcg64Mcg::seed_from_u64(22);
        for len in 0..60 {
            for round in 0..40 {
                let mut v: Vec<f32> = (0..len)
                    .map(|_| match rng.random_range(0..6) {
                        0 => 0.0,
                        1 => -0.0,
                        2 => rng.random_range(0..4) as f32 / 4.0,
                        _ => rng.random(),
                    })
                    .collect();
                if round % 8 == 7 && len > 0 {
                    v[rng.random_range(0..len)] = f32::NAN;
                }
                let bits = |r: Option<(usize, f32)>| r.map(|(j, t)| (j, t.to_bits()));
                assert_eq!(
                    bits(arg_max_of(&v)),
                    bits(arg_max(v.iter().copied().enumerate())),
                    "{v:?}"
                );
            }
        }
    }

    /// The agent's learning search (an `(S, a)` pass, then the search completing it with the
    /// reward) against the plain search of `(S, a, R)`, bit for bit, from 1 node to past
    /// one group (where the pass records no overlaps), with vigilances high enough for
    /// resets and match tracking, and the reward in and out of the choice.
    #[test]
    fn a_search_after_a_pass_is_the_plain_search() {
        let mut rng = Pcg64Mcg::seed_from_u64(21);
        let widths = [18, 5, 2];
        for nodes in [1, 7, 9, 31, 64, 65, 130] {
            for (vigilance, reward_in_choice) in [(0.2, true), (0.7, true), (0.9, false)] {
                let mut p = FusionArtParams::new();
                for (k, &w) in widths.iter().enumerate() {
                    p = p.channel(
                        ChannelParams::new(w)
                            .alpha([0.1, 0.001, 0.01][k])
                            .gamma(1.0 / 3.0)
                            .vigilance(vigilance),
                    );
                }
                let mut net = FusionArt::new(p.check().unwrap());
                for _ in 0..nodes {
                    let w: Vec<Vec<f32>> = widths.iter().map(|&n| vector(n, &mut rng)).collect();
                    net.commit(&[Some(&w[0][..]), Some(&w[1][..]), Some(&w[2][..])])
                        .unwrap();
                }
                let mut pass = PrefixPass::default();
                for _ in 0..8 {
                    let s = vector(18, &mut rng);
                    let mut a = [0.0f32; 5];
                    a[rng.random_range(0..5)] = 1.0;
                    let q: f32 = rng.random();
                    let r = [q, 1.0 - q];
                    let input = [Some(&s[..]), Some(&a[..]), Some(&r[..])];
                    let in_choice = [true, true, reward_in_choice];
                    let options = SearchOptions {
                        in_choice: Some(&in_choice),
                        ..SearchOptions::default()
                    };
                    let plain = net.search_with(&input, &options, |_| {}).unwrap();
                    net.prefix_pass_unchecked(&[Some(&s[..]), Some(&a[..]), None], &mut pass)
                        .unwrap();
                    let completed = net
                        .search_after_pass_unchecked(&input, &options, 2, &mut pass, |_| {})
                        .unwrap();
                    let bits = |(w, pm): (Option<Winner>, Option<PerfectMismatch>)| {
                        (w.map(|w| (w.node, w.choice.to_bits())), pm)
                    };
                    assert_eq!(bits(completed), bits(plain), "{nodes} nodes, ρ {vigilance}");
                }
                // A pass of another input is refused, not misread.
                let s = vector(18, &mut rng);
                let r = [0.5, 0.5];
                net.prefix_pass_unchecked(&[Some(&s[..]), None, None], &mut pass)
                    .unwrap();
                let a = [1.0, 0.0, 0.0, 0.0, 0.0];
                let input = [Some(&s[..]), Some(&a[..]), Some(&r[..])];
                assert!(matches!(
                    net.search_after_pass_unchecked(
                        &input,
                        &SearchOptions::default(),
                        2,
                        &mut pass,
                        |_| {}
                    ),
                    Err(ArtError::Data(_))
                ));
            }
        }
    }
}
