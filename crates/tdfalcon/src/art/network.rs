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

use super::params::{ParamError, ValidFusionArtParams};
use super::store::{
    ALL_LANES, LANES, WeightStore, add_choice_term, any_lane, best_lane, meets, require_coverage,
    require_match, scan,
};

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

/// How a search presents the input. The default is the network's baseline vigilances with
/// every present channel in the choice function.
#[derive(Debug, Clone, Copy, Default)]
pub struct SearchOptions<'a> {
    /// Vigilance per channel, replacing the baselines (e.g. all 1 for rule insertion).
    pub vigilance: Option<&'a [f32]>,
    /// Which channels count in the choice function; a present channel left out here is still
    /// matched against its vigilance. `None`: every present channel.
    pub in_choice: Option<&'a [bool]>,
    /// Queries only ([`FusionArt::best_match`], [`FusionArt::evaluate_one_hot`]): per channel,
    /// the least coverage `|x ∧ w| / |w|` a node needs, i.e. how much of the node's template
    /// (for a rule: of its conditions) the input must satisfy; 1 means the input lies inside
    /// the node's box. `None` or 0: no requirement (the paper).
    pub coverage: Option<&'a [f32]>,
}

/// A reset during a search: `node` failed the vigilance of `channel`; match tracking then set
/// the tracked channel's vigilance to `vigilance`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResetEvent {
    /// The node that failed.
    pub node: usize,
    /// The first channel (in channel order) whose vigilance it failed.
    pub channel: usize,
    /// The tracked channel's vigilance after the reset.
    pub vigilance: f32,
}

/// The perfect-mismatch condition of SPEC 1.7: a node failed a channel's vigilance although it
/// matches the tracked channel perfectly (`m = 1`), so match tracking would need a vigilance
/// above 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PerfectMismatch {
    /// The node that failed.
    pub node: usize,
    /// The channel whose vigilance it failed.
    pub channel: usize,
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

#[inline]
fn match_value(overlap: f32, input_norm: f32) -> f32 {
    if input_norm == 0.0 {
        1.0
    } else {
        overlap / input_norm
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
        let norms = view.norms(k);
        let o = &view.overlaps[k];
        for l in 0..LANES {
            t[l] += gammas[k] * o[l] / (c.alpha + norms[l]);
        }
    }
    t
}

/// The search's first candidate: the largest choice, ties to the lowest index (as the fold in
/// [`FusionArt::search`] picks it when no choice is NaN).
fn first_candidate(choices: &[f32]) -> Option<(usize, f32)> {
    choices
        .iter()
        .enumerate()
        .fold(None::<(usize, f32)>, |best, (j, &t)| match best {
            Some((_, bt)) if bt >= t => best,
            _ => Some((j, t)),
        })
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
        if let Some((index, &value)) = x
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

    /// Check a whole input.
    pub fn check_input(&self, input: &Input<'_>) -> Result<(), ArtError> {
        if input.len() != self.channel_count() {
            return Err(ArtError::ChannelCount {
                expected: self.channel_count(),
                got: input.len(),
            });
        }
        for (k, x) in input.iter().enumerate() {
            if let Some(x) = x {
                self.check_channel(k, x)?;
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
        self.params
            .channels()
            .iter()
            .enumerate()
            .map(|(k, c)| {
                let used = input[k].is_some() && in_choice.is_none_or(|m| m[k]);
                if used { c.gamma } else { 0.0 }
            })
            .collect()
    }

    /// Choice values `T_j` of every node (every present channel in the choice).
    pub fn choice_values(&self, input: &Input<'_>) -> Result<Vec<f32>, ArtError> {
        self.check_input(input)?;
        let gammas = self.choice_weights(input, None);
        Ok(self.all_choices(input, &gammas))
    }

    fn all_choices(&self, input: &Input<'_>, gammas: &[f32]) -> Vec<f32> {
        let n = self.node_count();
        let mut out = Vec::with_capacity(n.div_ceil(LANES) * LANES);
        let channels = self.params.channels();
        scan(
            &self.store,
            input,
            #[inline(always)]
            |view| out.extend_from_slice(&block_choices(channels, gammas, view)),
        );
        out.truncate(n);
        out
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
            .map(|(d, &xd)| super::store::min(xd, self.store.get(channel, node, d)))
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
        let gammas = self.choice_weights(input, options.in_choice);
        let vigilance = self.vigilances(options);
        let coverage = self.coverages(options);
        let input_norms: Vec<f32> = input
            .iter()
            .map(|x| x.map_or(0.0, |x| x.iter().sum()))
            .collect();
        let channels = self.params.channels();
        let n = self.node_count();
        let mut best: Option<Winner> = None;
        scan(
            &self.store,
            input,
            #[inline(always)]
            |view| {
                // Vigilance and coverage first: a block where no node qualifies needs no
                // choice values (and their divisions) at all.
                let mut ok = ALL_LANES;
                for k in (0..channels.len()).filter(|&k| input[k].is_some()) {
                    let o = &view.overlaps[k];
                    require_match(&mut ok, o, input_norms[k], vigilance[k]);
                    require_coverage(&mut ok, o, view.norms(k), coverage[k]);
                }
                let first = view.block * LANES;
                if !any_lane(&ok, n - first) {
                    return;
                }
                let mut t = [0.0f32; LANES];
                for (k, c) in channels.iter().enumerate() {
                    if input[k].is_some() && gammas[k] != 0.0 {
                        add_choice_term(
                            &mut t,
                            gammas[k],
                            c.alpha,
                            &view.overlaps[k],
                            view.norms(k),
                        );
                    }
                }
                if let Some((l, choice)) = best_lane(&t, &ok, n - first, best.map(|b| b.choice)) {
                    best = Some(Winner {
                        node: first + l,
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
        self.check_channel_index(channel)?;
        let mut rest: Vec<Option<&[f32]>> = input.to_vec();
        if let Some(slot) = rest.get_mut(channel) {
            *slot = None;
        }
        self.check_input(&rest)?;
        self.check_options(options)?;
        let width = self.params.channels()[channel].width;
        let use_one_hot = options.in_choice.is_none_or(|m| m[channel]);
        let gammas = self.choice_weights(&rest, options.in_choice);
        let vigilance = self.vigilances(options);
        let coverage = self.coverages(options);
        let input_norms: Vec<f32> = rest
            .iter()
            .map(|x| x.map_or(0.0, |x| x.iter().sum()))
            .collect();
        let channels = self.params.channels();
        let n = self.node_count();
        let mut best: Vec<Option<Winner>> = vec![None; width];
        let mut terms = vec![[0.0f32; LANES]; channels.len()];
        scan(
            &self.store,
            &rest,
            #[inline(always)]
            |view| {
                let mut ok = ALL_LANES;
                for k in (0..channels.len()).filter(|&k| rest[k].is_some()) {
                    let o = &view.overlaps[k];
                    require_match(&mut ok, o, input_norms[k], vigilance[k]);
                    require_coverage(&mut ok, o, view.norms(k), coverage[k]);
                }
                if !any_lane(&ok, n - view.block * LANES) {
                    return;
                }
                for (k, c) in channels.iter().enumerate() {
                    if rest[k].is_some() {
                        terms[k] = [0.0; LANES];
                        let o = &view.overlaps[k];
                        add_choice_term(&mut terms[k], gammas[k], c.alpha, o, view.norms(k));
                    }
                }
                // Sum in channel order, as the generic choice does: channels before `channel`,
                // then its term, then the channels after it.
                let mut before = [0.0f32; LANES];
                for k in (0..channel).filter(|&k| gammas[k] != 0.0) {
                    for l in 0..LANES {
                        before[l] += terms[k][l];
                    }
                }
                let c = &channels[channel];
                let norms = view.norms(channel);
                let first = view.block * LANES;
                for (a, best_a) in best.iter_mut().enumerate() {
                    let row = view.row(channel, a);
                    let mut t = before;
                    if use_one_hot {
                        add_choice_term(&mut t, c.gamma, c.alpha, row, norms);
                    }
                    for k in (channel + 1..channels.len()).filter(|&k| gammas[k] != 0.0) {
                        for l in 0..LANES {
                            t[l] += terms[k][l];
                        }
                    }
                    // |e_a| = 1, so the match of the one-hot channel is w[a] itself.
                    let mut ok_a = ok;
                    require_match(&mut ok_a, row, 1.0, vigilance[channel]);
                    require_coverage(&mut ok_a, row, norms, coverage[channel]);
                    if let Some((l, choice)) =
                        best_lane(&t, &ok_a, n - first, best_a.map(|b| b.choice))
                    {
                        *best_a = Some(Winner {
                            node: first + l,
                            choice,
                        });
                    }
                }
            },
        );
        Ok(best)
    }

    fn coverages(&self, options: &SearchOptions<'_>) -> Vec<f32> {
        match options.coverage {
            Some(c) => c.to_vec(),
            None => vec![0.0; self.channel_count()],
        }
    }

    fn vigilances(&self, options: &SearchOptions<'_>) -> Vec<f32> {
        match options.vigilance {
            Some(v) => v.to_vec(),
            None => self.params.channels().iter().map(|c| c.vigilance).collect(),
        }
    }

    /// The resonance search of a learning presentation, without learning: nodes are tried in
    /// decreasing order of `T_j` (ties to the lowest index); a node failing a vigilance is reset
    /// and the tracked channel's vigilance raised to `m + ε`. Ends at the first node that
    /// resonates, or with no resonance (a new node would be committed), reporting a perfect
    /// mismatch when one ended it.
    pub fn search(
        &self,
        input: &Input<'_>,
        options: &SearchOptions<'_>,
    ) -> Result<SearchResult, ArtError> {
        self.check_input(input)?;
        self.check_options(options)?;
        let gammas = self.choice_weights(input, options.in_choice);
        let mut vigilance = self.vigilances(options);
        let tracked = self.params.tracked_channel();
        let epsilon = self.params.match_tracking_epsilon();
        let choices = self.all_choices(input, &gammas);
        let input_norms: Vec<f32> = input
            .iter()
            .map(|x| x.map_or(0.0, |x| x.iter().sum()))
            .collect();
        let mut result = SearchResult {
            resonance: None,
            perfect_mismatch: None,
            resets: Vec::new(),
        };
        // The first candidate usually resonates, so build the heap only after a reset.
        let first = first_candidate(&choices);
        let Some((first, first_t)) = first else {
            return Ok(result);
        };
        let mut heap: Option<BinaryHeap<Candidate>> = None;
        let mut next = Some((first_t, first));
        while let Some((choice, node)) = next {
            let matches = self.matches_of(node, input);
            let failed = self.failed_channel(node, input, &input_norms, &vigilance);
            let Some(channel) = failed else {
                result.resonance = Some(Winner { node, choice });
                return Ok(result);
            };
            let m_tracked = matches[tracked].unwrap_or(1.0);
            if m_tracked >= 1.0 {
                result.perfect_mismatch = Some(PerfectMismatch { node, channel });
                result.resets.push(ResetEvent {
                    node,
                    channel,
                    vigilance: vigilance[tracked],
                });
                return Ok(result);
            }
            vigilance[tracked] = vigilance[tracked].max(m_tracked + epsilon);
            result.resets.push(ResetEvent {
                node,
                channel,
                vigilance: vigilance[tracked],
            });
            if vigilance[tracked] > 1.0 {
                return Ok(result);
            }
            let heap = heap.get_or_insert_with(|| {
                choices
                    .iter()
                    .enumerate()
                    .filter(|&(j, _)| j != first)
                    .map(|(j, &t)| Candidate::new(t, j))
                    .collect()
            });
            next = heap.pop().map(|c| {
                let node = c.node();
                (choices[node], node)
            });
        }
        Ok(result)
    }

    /// The first channel (in channel order) whose vigilance `node` fails, if any.
    fn failed_channel(
        &self,
        node: usize,
        input: &Input<'_>,
        input_norms: &[f32],
        vigilance: &[f32],
    ) -> Option<usize> {
        input
            .iter()
            .enumerate()
            .find(|(k, x)| {
                x.is_some_and(|x| {
                    !meets(
                        self.store.overlap(*k, node, x),
                        input_norms[*k],
                        vigilance[*k],
                    )
                })
            })
            .map(|(k, _)| k)
    }

    /// [`FusionArt::search`] without the trace: the same resonance and perfect mismatch, with
    /// `resets` left empty.
    ///
    /// When the tracked channel's vigilance starts at 1 (rule insertion), match tracking can
    /// only raise it above 1, which ends the search; so whether a node ends the search (it
    /// resonates, is a perfect mismatch, or lifts the vigilance above 1) depends on that node
    /// alone, and one vectorised scan finds the first such node in the search's order. Walking
    /// the nodes one by one instead made inserting n rules cost O(n² log n). Other vigilances
    /// go through [`FusionArt::search`].
    pub fn search_untraced(
        &self,
        input: &Input<'_>,
        options: &SearchOptions<'_>,
    ) -> Result<SearchResult, ArtError> {
        self.check_input(input)?;
        self.check_options(options)?;
        let vigilance = self.vigilances(options);
        let tracked = self.params.tracked_channel();
        if vigilance[tracked] < 1.0 {
            let mut result = self.search(input, options)?;
            result.resets.clear();
            return Ok(result);
        }
        let epsilon = self.params.match_tracking_epsilon();
        let gammas = self.choice_weights(input, options.in_choice);
        let input_norms: Vec<f32> = input
            .iter()
            .map(|x| x.map_or(0.0, |x| x.iter().sum()))
            .collect();
        let n = self.node_count();
        let channels = self.params.channels();
        let mut choices = Vec::with_capacity(n.div_ceil(LANES) * LANES);
        let mut ends = Vec::with_capacity(n.div_ceil(LANES) * LANES);
        let mut top = [f32::NEG_INFINITY; LANES];
        let mut nan = false;
        scan(
            &self.store,
            input,
            #[inline(always)]
            |view| {
                let t = block_choices(channels, &gammas, view);
                let mut ok = ALL_LANES;
                for (k, x) in input.iter().enumerate() {
                    if x.is_some() {
                        require_match(&mut ok, &view.overlaps[k], input_norms[k], vigilance[k]);
                    }
                }
                // Per lane, without branches (so the lanes vectorise): the tracked match,
                // then whether the node ends the search.
                let mut m_tracked = [1.0f32; LANES];
                if input[tracked].is_some() {
                    for (m, &o) in m_tracked.iter_mut().zip(&view.overlaps[tracked]) {
                        *m = match_value(o, input_norms[tracked]);
                    }
                }
                let mut lane_ends = [false; LANES];
                for ((end, &lane_ok), &m) in lane_ends.iter_mut().zip(&ok).zip(&m_tracked) {
                    *end =
                        (lane_ok != 0) | (m >= 1.0) | (vigilance[tracked].max(m + epsilon) > 1.0);
                }
                ends.extend_from_slice(&lane_ends);
                // Lanes past the last node hold choice 0, below or equal to every real one.
                for (top, &t) in top.iter_mut().zip(&t) {
                    nan |= t.is_nan();
                    *top = if t > *top { t } else { *top };
                }
                choices.extend_from_slice(&t);
            },
        );
        choices.truncate(n);
        ends.truncate(n);
        let result = SearchResult {
            resonance: None,
            perfect_mismatch: None,
            resets: Vec::new(),
        };
        // The search's order: its first candidate, then the heap's order.
        let top = top.iter().fold(f32::NEG_INFINITY, |m, &v| m.max(v));
        let first = if nan {
            None
        } else {
            choices.iter().position(|&t| t == top)
        }
        .or_else(|| first_candidate(&choices).map(|(j, _)| j));
        let Some(first) = first else {
            return Ok(result);
        };
        let mut result = result;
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
        match self.failed_channel(node, input, &input_norms, &vigilance) {
            None => {
                result.resonance = Some(Winner {
                    node,
                    choice: choices[node],
                })
            }
            Some(channel) => {
                if self.matches_of(node, input)[tracked].unwrap_or(1.0) >= 1.0 {
                    result.perfect_mismatch = Some(PerfectMismatch { node, channel });
                }
            }
        }
        Ok(result)
    }

    /// Template learning (equation 6 of SPEC 1): `w ← (1 − β) w + β (x ∧ w)` on every present
    /// channel.
    pub fn learn(&mut self, node: usize, input: &Input<'_>) -> Result<(), ArtError> {
        self.check_input(input)?;
        self.check_node(node)?;
        for (k, x) in input.iter().enumerate() {
            if let Some(x) = x {
                let beta = self.params.channels()[k].beta;
                let w: Vec<f32> = x
                    .iter()
                    .enumerate()
                    .map(|(d, &xd)| {
                        let old = self.store.get(k, node, d);
                        (1.0 - beta) * old + beta * super::store::min(xd, old)
                    })
                    .collect();
                self.store.set(k, node, &w);
            }
        }
        Ok(())
    }

    /// Commit a new node with `w = x` (one fast-learning step from an all-ones uncommitted
    /// node); channels left out of the input stay all ones. Returns its index.
    pub fn commit(&mut self, input: &Input<'_>) -> Result<usize, ArtError> {
        self.check_input(input)?;
        let ones: Vec<Vec<f32>> = self
            .params
            .channels()
            .iter()
            .map(|c| vec![1.0; c.width])
            .collect();
        let weights: Vec<&[f32]> = input
            .iter()
            .zip(&ones)
            .map(|(x, ones)| x.unwrap_or(ones))
            .collect();
        Ok(self.store.push(&weights))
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
        let search = self.search(input, options)?;
        self.learn_or_commit(input, search)
    }
}

/// The widest channel a saved network may have (2^24 elements).
pub const MAX_SAVED_WIDTH: usize = 1 << 24;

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
        for (k, (w, &width)) in data.weights.iter().zip(&widths).enumerate() {
            // A crafted width must not make later buffers (an all-ones vector of the
            // channel, a block of LANES nodes) impossible to allocate, and `nodes × width`
            // must not wrap around.
            if width > MAX_SAVED_WIDTH {
                return Err(ArtError::Data(format!(
                    "channel {k}: width {width} is over the limit of {MAX_SAVED_WIDTH} elements"
                )));
            }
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
