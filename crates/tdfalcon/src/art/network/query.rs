//! Queries that change nothing: choice and match values, read-out, and the best node meeting
//! fixed vigilances (direct code access); the per-thread pool of their work buffers.

use crate::art::params::MAX_CHANNELS;
use crate::art::store::{
    BlockView, LANES, LaneMask, SMALL_BLOCKS, SmallOverlaps, add_choice_term, any_lane, best_lane,
    match_floor, min, require_match_and_coverage, scan,
};

use super::types::*;

/// What a search or query needs of its input and options, worked out once: per channel the
/// choice weight (γ or 0), the vigilance, the coverage and the input's norm `|x|`; and the
/// buffers of the query's work. Queries come from a per-thread pool ([`PooledQuery`]), so a
/// warm query allocates nothing. The per-channel values are arrays of the most channels a
/// network has, of which the first `channel_count` are used: nothing to size per query.
pub(super) struct Query {
    pub(super) gammas: [f32; MAX_CHANNELS],
    pub(super) vigilance: [f32; MAX_CHANNELS],
    pub(super) coverage: [f32; MAX_CHANNELS],
    pub(super) input_norms: [f32; MAX_CHANNELS],
    /// Choice values of every node (a resonance search).
    pub(super) choices: Vec<f32>,
    /// The candidates of a resonance search after its first reset.
    pub(super) heap: Vec<Candidate>,
    /// Per channel, choice terms of one block (per-action evaluation).
    pub(super) terms: Vec<[f32; LANES]>,
    /// Per action, the best node (per-action evaluation).
    pub(super) winners: Vec<Option<Winner>>,
    /// The present channels whose vigilance or coverage can fail a node, in channel order,
    /// as of the query's vigilances (the scans read them before match tracking raises any);
    /// filled by [`FusionArt::scan_query`] only.
    pub(super) lane_tests: Vec<LaneTest>,
    /// The present channels in the choice (weight not 0), in channel order; filled by
    /// [`FusionArt::scan_query`] only.
    pub(super) choice_channels: Vec<ChoiceChannel>,
}

/// A present channel's vigilance and coverage, as a scan's visitor tests them lane by lane.
#[derive(Clone, Copy)]
pub(super) struct LaneTest {
    pub(super) channel: usize,
    /// The vigilance's [`match_floor`].
    pub(super) floor: f32,
    pub(super) coverage: f32,
}

/// A channel's term `γ·|x ∧ w| / (α + |w|)` of the choice function.
#[derive(Clone, Copy)]
pub(super) struct ChoiceChannel {
    pub(super) channel: usize,
    pub(super) gamma: f32,
    pub(super) alpha: f32,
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
pub(super) struct PooledQuery(Option<Box<Query>>);

impl PooledQuery {
    pub(super) fn take() -> Self {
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

/// The channels present in an input.
pub(super) fn present_channels(input: &Input<'_>) -> ChannelSet {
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
pub(super) fn qualifying_lanes(view: &BlockView<'_>, tests: &[LaneTest]) -> LaneMask {
    let mut ok = view.live;
    for t in tests {
        let (o, norms) = (&view.overlaps[t.channel], &view.norms[t.channel]);
        require_match_and_coverage(&mut ok, o, t.floor, norms, t.coverage);
    }
    ok
}

/// Add the choice terms of `channels` to `t`, in their order.
#[inline(always)]
pub(super) fn add_choice_terms(
    t: &mut [f32; LANES],
    view: &BlockView<'_>,
    channels: &[ChoiceChannel],
) {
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
pub(super) fn block_choices(
    channels: &[crate::art::params::ChannelParams],
    gammas: &[f32],
    view: &crate::art::store::BlockView<'_>,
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

impl FusionArt {
    /// Per channel: the weight of its choice term (γ, or 0 when left out of the choice).
    pub(super) fn choice_weights(&self, input: &Input<'_>, in_choice: Option<&[bool]>) -> Vec<f32> {
        let mut out = vec![0.0; self.channel_count()];
        self.fill_choice_weights(input, in_choice, &mut out);
        out
    }

    /// [`FusionArt::choice_weights`] into the first channel-count entries of `out`.
    pub(super) fn fill_choice_weights(
        &self,
        input: &Input<'_>,
        in_choice: Option<&[bool]>,
        out: &mut [f32],
    ) {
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
    pub(super) fn all_choices(&self, input: &Input<'_>, gammas: &[f32], out: &mut Vec<f32>) {
        self.all_choices_recording(input, gammas, out, None);
    }

    /// [`FusionArt::all_choices`], keeping the present channels' overlaps in `record` when
    /// the network is small enough for the small-network kernel: whether it did.
    pub(super) fn all_choices_recording(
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

    pub(super) fn matches_of(&self, node: usize, input: &Input<'_>) -> Vec<Option<f32>> {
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

    /// The choice value `T_j` of node `node` alone, over the present channels that
    /// `in_choice` admits (`None`: every present one): the bits a pass over every node gives
    /// it ([`FusionArt::choice_values`]; overlaps summed in the same order, the stored norms),
    /// without the pass. The input's values are the caller's to check.
    pub fn node_choice(
        &self,
        node: usize,
        input: &Input<'_>,
        in_choice: Option<&[bool]>,
    ) -> Result<f32, ArtError> {
        self.check_shape(input)?;
        self.check_node(node)?;
        let mut t = 0.0f32;
        for (k, c) in self.params.channels().iter().enumerate() {
            let gamma = choice_weight(c, k, input, in_choice);
            if let (Some(x), true) = (input[k], gamma != 0.0) {
                t += gamma * self.store.overlap(k, node, x) / (c.alpha + self.store.norm(k, node));
            }
        }
        Ok(t)
    }

    /// `|x ∧ w|` and `|w|` of node `node`'s template on `channel`, read in place (the values
    /// of `x` are the caller's to check).
    pub fn overlap_and_norm(
        &self,
        node: usize,
        channel: usize,
        x: &[f32],
    ) -> Result<(f32, f32), ArtError> {
        self.check_node(node)?;
        self.check_channel_index(channel)?;
        Ok((
            self.store.overlap(channel, node, x),
            self.store.norm(channel, node),
        ))
    }

    /// The match value `m_node^channel = |x ∧ w| / |x|` of one channel, as
    /// [`FusionArt::match_values`] gives it, without a vector (the values of `x` are the
    /// caller's to check).
    pub fn channel_match(&self, node: usize, channel: usize, x: &[f32]) -> Result<f32, ArtError> {
        self.check_node(node)?;
        self.check_channel_index(channel)?;
        let norm: f32 = x.iter().sum();
        Ok(match_value(self.store.overlap(channel, node, x), norm))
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
        self.best_match_of_checked_values(input, options)
    }

    /// [`FusionArt::best_match`] of an input and options whose values the caller has checked
    /// (in [0, 1]; the shape is checked here): a caller that asks several queries of one
    /// checked state checks its values once.
    pub(crate) fn best_match_of_checked_values(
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

    /// The [`Query`] of an input under options (both checked by the caller).
    pub(super) fn query(&self, input: &Input<'_>, options: &SearchOptions<'_>) -> PooledQuery {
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
    pub(super) fn scan_query(&self, input: &Input<'_>, options: &SearchOptions<'_>) -> PooledQuery {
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
}

/// Heap entry: larger choice first (by `f32::total_cmp`), then lower index, packed into one
/// integer so that building the heap of every node, once per search after a reset, costs
/// integer comparisons only (it dominated rule insertion at vigilance 1).
#[derive(PartialEq, Eq, PartialOrd, Ord)]
pub(super) struct Candidate(u128);

impl Candidate {
    pub(super) fn new(choice: f32, node: usize) -> Self {
        // The order of `f32::total_cmp`, as an unsigned integer.
        let bits = choice.to_bits() as i32;
        let ordered = (bits ^ ((((bits >> 31) as u32) >> 1) as i32)) as u32 ^ 0x8000_0000;
        Self((u128::from(ordered) << 64) | u128::from(u64::MAX - node as u64))
    }

    pub(super) fn node(&self) -> usize {
        (u64::MAX - self.0 as u64) as usize
    }
}
