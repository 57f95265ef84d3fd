//! The weight store and the hot loop.
//!
//! Layout: for each channel, nodes are grouped in blocks of [`LANES`] = 8; a block stores its
//! weights dimension-major, `[dim][lane]`, so the sum-of-minimums `|x ∧ w_j|` of eight nodes is
//! eight independent running sums that the compiler turns into one 256-bit vector per
//! dimension. Rows are aligned to their 32 bytes (no vector load straddles two cache lines).
//! `|w_j|` is kept per node and channel, a block's norms of every channel together, and
//! refreshed whenever the node learns. Lanes past the last node hold zeros; a scan's
//! visitor sees them cleared in its block's live lanes.
//!
//! [`scan`] visits every block once, computing the overlaps of all channels taking part; it is
//! compiled twice (baseline and AVX2) and picks the AVX2 copy at run time. Both copies run the
//! same Rust code with the same summation order (sequential over dimensions, channel by
//! channel), so results are bit-identical to a plain scalar loop, whichever copy runs.

/// Nodes per block.
pub const LANES: usize = 8;

/// One row of a block: an element's value in the block's [`LANES`] nodes, aligned to its
/// 32 bytes, so that no row straddles two cache lines (a straddling vector load costs two).
#[derive(Debug, Clone, Copy, Default, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C, align(32))]
struct Row([f32; LANES]);

/// Weights of every node, per channel, in blocks of [`LANES`].
#[derive(Debug, Clone, Default)]
pub struct WeightStore {
    widths: Vec<usize>,
    /// Per channel: `blocks × width` rows.
    data: Vec<Vec<Row>>,
    /// Norms `|w_j|`, block-major: block `b`'s lanes on channel `k` at `b × channels + k`, so
    /// a scan hands a block's norms of every channel to its visitor as one slice.
    norms: Vec<Row>,
    nodes: usize,
}

/// Grow a vector's capacity by about 1/16 at a time, so memory stays within ~6 % of what is used
/// while pushes stay amortised O(1).
fn grow_zeroed<T: Copy + Default>(v: &mut Vec<T>, extra: usize) {
    let len = v.len();
    if v.capacity() < len + extra {
        v.reserve_exact(extra.max(len / 16));
    }
    v.resize(len + extra, T::default());
}

impl WeightStore {
    /// An empty store for channels of the given widths.
    pub fn new(widths: &[usize]) -> Self {
        Self {
            widths: widths.to_vec(),
            data: vec![Vec::new(); widths.len()],
            norms: Vec::new(),
            nodes: 0,
        }
    }

    /// Number of committed nodes.
    pub fn nodes(&self) -> usize {
        self.nodes
    }

    /// Number of blocks in use.
    pub fn blocks(&self) -> usize {
        self.nodes.div_ceil(LANES)
    }

    /// Channel `k`'s rows, `[block × width + dim][lane]`.
    #[inline(always)]
    fn rows(&self, channel: usize) -> &[[f32; LANES]] {
        bytemuck::cast_slice(&self.data[channel])
    }

    /// [`Self::rows`], mutable.
    #[inline(always)]
    fn rows_mut(&mut self, channel: usize) -> &mut [[f32; LANES]] {
        bytemuck::cast_slice_mut(&mut self.data[channel])
    }

    /// Channel `k`'s weights as one slice of floats (`LANES` per row).
    #[inline(always)]
    fn floats(&self, channel: usize) -> &[f32] {
        bytemuck::cast_slice(&self.data[channel])
    }

    /// Every block's norms, `[block × channels + channel][lane]`.
    #[inline(always)]
    fn norm_rows(&self) -> &[[f32; LANES]] {
        bytemuck::cast_slice(&self.norms)
    }

    /// The rows (`[dim][lane]`) of a node's block on one channel, and the node's lane: its
    /// weights are `rows[d][lane]`, reached without index arithmetic per element.
    #[inline]
    fn block_rows(&self, channel: usize, node: usize) -> (&[[f32; LANES]], usize) {
        let w = self.widths[channel];
        let b = node / LANES;
        (&self.rows(channel)[b * w..(b + 1) * w], node % LANES)
    }

    /// [`Self::block_rows`], mutable.
    #[inline]
    fn block_rows_mut(&mut self, channel: usize, node: usize) -> (&mut [[f32; LANES]], usize) {
        let w = self.widths[channel];
        let b = node / LANES;
        (
            &mut self.rows_mut(channel)[b * w..(b + 1) * w],
            node % LANES,
        )
    }

    /// One weight.
    #[inline]
    pub fn get(&self, channel: usize, node: usize, dim: usize) -> f32 {
        let (rows, lane) = self.block_rows(channel, node);
        rows[dim][lane]
    }

    /// A node's weights on one channel, element by element, read in place.
    #[inline]
    pub fn node_weights(&self, channel: usize, node: usize) -> impl Iterator<Item = f32> + '_ {
        let (rows, lane) = self.block_rows(channel, node);
        rows.iter().map(move |row| row[lane])
    }

    /// `|w_node^channel|`.
    #[inline]
    pub fn norm(&self, channel: usize, node: usize) -> f32 {
        self.norms[self.norm_index(channel, node)].0[node % LANES]
    }

    #[inline]
    fn norm_index(&self, channel: usize, node: usize) -> usize {
        (node / LANES) * self.widths.len() + channel
    }

    /// Set `|w_node^channel|`.
    #[inline]
    fn set_norm(&mut self, channel: usize, node: usize, norm: f32) {
        let i = self.norm_index(channel, node);
        self.norms[i].0[node % LANES] = norm;
    }

    /// The norms of block `block`'s lanes on every channel (`[channel]`).
    #[inline(always)]
    fn block_norms(&self, block: usize) -> &[[f32; LANES]] {
        let c = self.widths.len();
        &self.norm_rows()[block * c..(block + 1) * c]
    }

    /// A node's weights on one channel, as a fresh vector.
    pub fn weights(&self, channel: usize, node: usize) -> Vec<f32> {
        (0..self.widths[channel])
            .map(|d| self.get(channel, node, d))
            .collect()
    }

    /// `|x ∧ w_node^channel|`, summed in the same order as [`scan`].
    #[inline]
    pub fn overlap(&self, channel: usize, node: usize, x: &[f32]) -> f32 {
        let (rows, lane) = self.block_rows(channel, node);
        let mut acc = 0.0f32;
        for (&xd, row) in x.iter().zip(rows) {
            acc += min(xd, row[lane]);
        }
        acc
    }

    /// Add `γ·|x ∧ w_j| / (α + |w_j|)` of one channel to `choices[j]` for every node, block by
    /// block: each node's overlap is summed over every element in order, as
    /// [`Self::overlap`] sums it, so the bits are those of the node-by-node loop at a fraction
    /// of its cost (no index arithmetic per element, eight lanes at a time).
    pub fn add_choice_terms(
        &self,
        channel: usize,
        x: &[f32],
        gamma: f32,
        alpha: f32,
        choices: &mut [f32],
    ) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2, checked just above.
                return unsafe { self.add_choice_terms_avx2(channel, x, gamma, alpha, choices) };
            }
        }
        self.add_choice_terms_body(channel, x, gamma, alpha, choices);
    }

    /// [`Self::add_choice_terms`] compiled for AVX2 (the same code, so the same bits).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn add_choice_terms_avx2(
        &self,
        channel: usize,
        x: &[f32],
        gamma: f32,
        alpha: f32,
        choices: &mut [f32],
    ) {
        self.add_choice_terms_body(channel, x, gamma, alpha, choices);
    }

    #[inline(always)]
    fn add_choice_terms_body(
        &self,
        channel: usize,
        x: &[f32],
        gamma: f32,
        alpha: f32,
        choices: &mut [f32],
    ) {
        let width = self.widths[channel];
        let rows = self.rows(channel);
        let norms = |b: usize| &self.block_norms(b)[channel];
        #[inline(always)]
        fn add_block(
            out: &mut [f32; LANES],
            rows: &[[f32; LANES]],
            x: &[f32],
            term: (f32, f32),
            norms: &[f32; LANES],
        ) {
            let acc = dense_overlaps(rows, x);
            add_choice_term(out, term.0, term.1, &acc, norms);
        }
        let term = (gamma, alpha);
        let block_rows = |b: usize| &rows[b * width..(b + 1) * width];
        // Whole blocks in place, so the lanes stay in vectors; the last, partial block
        // through a copy (lanes past the last node add nothing to it).
        let (whole, rest) = choices.as_chunks_mut::<LANES>();
        for (b, out) in whole.iter_mut().enumerate() {
            add_block(out, block_rows(b), x, term, norms(b));
        }
        if !rest.is_empty() {
            let b = whole.len();
            let mut out = [0.0f32; LANES];
            out[..rest.len()].copy_from_slice(rest);
            add_block(&mut out, block_rows(b), x, term, norms(b));
            rest.copy_from_slice(&out[..rest.len()]);
        }
    }

    /// Make room for one more node (a new block of zeros every `LANES` nodes); its index.
    fn add_node(&mut self) -> usize {
        let node = self.nodes;
        if node.is_multiple_of(LANES) {
            for (k, &w) in self.widths.iter().enumerate() {
                grow_zeroed(&mut self.data[k], w);
            }
            grow_zeroed(&mut self.norms, self.widths.len());
        }
        self.nodes += 1;
        node
    }

    /// Append a node; `weights[k]` is its template on channel k.
    pub fn push(&mut self, weights: &[&[f32]]) -> usize {
        let node = self.add_node();
        for (k, w) in weights.iter().enumerate() {
            self.set(k, node, w);
        }
        node
    }

    /// Append a node whose template is `weights[k]` on channel k, or all ones where that is
    /// `None` (an uncommitted node's value), without building the ones.
    pub fn push_or_ones(&mut self, weights: &[Option<&[f32]>]) -> usize {
        let node = self.add_node();
        for (k, w) in weights.iter().enumerate() {
            match w {
                Some(w) => self.set(k, node, w),
                None => self.fill_ones(k, node),
            }
        }
        node
    }

    /// Set a node's template on one channel to all ones (the norm summed as [`Self::set`]
    /// sums it).
    fn fill_ones(&mut self, channel: usize, node: usize) {
        let mut norm = 0.0f32;
        let (rows, lane) = self.block_rows_mut(channel, node);
        for row in rows {
            row[lane] = 1.0;
            norm += 1.0;
        }
        self.set_norm(channel, node, norm);
    }

    /// Template learning in place, `w ← (1 − β) w + β (x ∧ w)` with subnormal results set to 0
    /// ([`flush_subnormal`]), and the norm refreshed in the order [`Self::set`] sums it (so the
    /// result is the bits of computing `w` apart and setting it).
    pub fn learn_template(&mut self, channel: usize, node: usize, x: &[f32], beta: f32) {
        let mut norm = 0.0f32;
        let (rows, lane) = self.block_rows_mut(channel, node);
        for (&xd, row) in x.iter().zip(rows) {
            let old = row[lane];
            let new = flush_subnormal((1.0 - beta) * old + beta * min(xd, old));
            row[lane] = new;
            norm += new;
        }
        self.set_norm(channel, node, norm);
    }

    /// Replace a node's template on one channel and refresh its norm.
    pub fn set(&mut self, channel: usize, node: usize, weights: &[f32]) {
        let mut norm = 0.0f32;
        let (rows, lane) = self.block_rows_mut(channel, node);
        for (&w, row) in weights.iter().zip(rows) {
            row[lane] = w;
            norm += w;
        }
        self.set_norm(channel, node, norm);
    }

    /// Bytes held by the weight and norm buffers (their capacity).
    pub fn heap_bytes(&self) -> usize {
        let rows: usize = self.data.iter().map(Vec::capacity).sum();
        (rows + self.norms.capacity()) * std::mem::size_of::<Row>()
    }
}

/// `w` with a subnormal value (and −0) read as 0: learning never leaves subnormal weights.
#[inline]
pub fn flush_subnormal(w: f32) -> f32 {
    if w.abs() < f32::MIN_POSITIVE { 0.0 } else { w }
}

/// `min` written as a compare-and-select, which maps to one vector instruction (inputs are
/// validated, never NaN).
#[inline(always)]
pub fn min(a: f32, b: f32) -> f32 {
    if a < b { a } else { b }
}

/// Blocks whose overlaps are computed together: their running sums are independent, so
/// interleaving them hides the latency of the additions (each sum stays sequential over
/// dimensions, so the result is unchanged).
const GROUP: usize = 8;

/// Up to this many blocks (one group of `GROUP * LANES` = 64 nodes), a network is small:
/// [`scan`] takes its small-network kernel.
pub const SMALL_BLOCKS: usize = GROUP;

/// The non-zero elements of an input, `(dimension, value)`: a zero element adds
/// `min(0, w) = 0` to every sum, so skipping it changes no bit of the result (one-hot parts of
/// an input, like the minefield's bearing, then cost one element instead of eight).
/// [`scan`] builds the same list in its reused buffers.
#[cfg(test)]
fn nonzero(x: &[f32]) -> Vec<(usize, f32)> {
    x.iter()
        .copied()
        .enumerate()
        .filter(|&(_, v)| v != 0.0)
        .collect()
}

/// Overlaps `|x ∧ w|` of one block's lanes over every element of `x`, in order (`rows` is the
/// block's `[dim][lane]` weights). A zero element adds `min(0, w) = 0`, so this gives the
/// bits of the sparse kernels; it is the cheaper one for small networks, where building the
/// list of non-zero elements would cost more than it saves.
#[inline(always)]
fn dense_overlaps(rows: &[[f32; LANES]], x: &[f32]) -> [f32; LANES] {
    let mut acc = [0.0f32; LANES];
    for (row, &xd) in rows.iter().zip(x) {
        for l in 0..LANES {
            acc[l] += min(xd, row[l]);
        }
    }
    acc
}

/// Overlaps `|x ∧ w|` of up to `GROUP` consecutive blocks (`GROUP * LANES` = 64 nodes) of one
/// channel, starting at the block whose weights begin `data[0]`; `blocks` ≤ `GROUP` of them are
/// real; `x` holds the input's non-zero elements. Block `g`'s overlaps go to
/// `out[g * stride]`. Portable version: the reference for the AVX2 one below.
#[inline(always)]
fn group_overlaps(
    data: &[f32],
    width: usize,
    blocks: usize,
    x: &[(usize, f32)],
    out: &mut [[f32; LANES]],
    stride: usize,
) {
    let rows_stride = width * LANES;
    for g in 0..blocks {
        let (rows, _) = data[g * rows_stride..(g + 1) * rows_stride].as_chunks::<LANES>();
        let mut acc = [0.0f32; LANES];
        for &(d, xd) in x {
            let row = &rows[d];
            for l in 0..LANES {
                acc[l] += min(xd, row[l]);
            }
        }
        out[g * stride] = acc;
    }
}

/// The same sums with AVX2 intrinsics: `_mm256_min_ps(x, w)` is `if x < w { x } else { w }`
/// lane by lane, exactly [`min`], and each lane adds its dimensions in the same order, so the
/// results are bit-identical to [`group_overlaps`].
///
/// # Safety
///
/// The CPU has AVX2, and every dimension `d` of `x` is below `width` (as in the lists
/// [`ScanScratch::prepare`] builds).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn group_overlaps_avx2(
    data: &[f32],
    width: usize,
    blocks: usize,
    x: &[(usize, f32)],
    out: &mut [[f32; LANES]],
    stride: usize,
) {
    use std::arch::x86_64::*;
    let rows_stride = width * LANES;
    if blocks < GROUP || data.len() < GROUP * rows_stride || out.len() <= (GROUP - 1) * stride {
        return group_overlaps(data, width, blocks, x, out, stride);
    }
    let p = data.as_ptr();
    let mut acc = [_mm256_setzero_ps(); GROUP];
    for &(d, xd) in x {
        let xb = _mm256_set1_ps(xd);
        let o = d * LANES;
        for (g, acc) in acc.iter_mut().enumerate() {
            // SAFETY: data holds GROUP * rows_stride floats (checked above) and d < width
            // (the caller's promise), so o + g * rows_stride + LANES ≤ GROUP * rows_stride.
            let w = unsafe { _mm256_loadu_ps(p.add(o + g * rows_stride)) };
            *acc = _mm256_add_ps(*acc, _mm256_min_ps(xb, w));
        }
    }
    for (g, acc) in acc.into_iter().enumerate() {
        // SAFETY: out has more than (GROUP - 1) * stride rows (checked above), each of LANES
        // floats.
        unsafe { _mm256_storeu_ps(out[g * stride].as_mut_ptr(), acc) };
    }
}

/// One block as seen by a [`scan`] visitor.
pub struct BlockView<'a> {
    /// Block index (nodes `LANES * block ..`).
    pub block: usize,
    /// `overlaps[k]`: `|x^k ∧ w^k|` per lane, for channels present in the input (zeros otherwise).
    pub overlaps: &'a [[f32; LANES]],
    /// `norms[k]`: `|w^k|` per lane, for every channel (the store keeps a block's norms
    /// together, so this is a slice of it).
    pub norms: &'a [[f32; LANES]],
    /// The lanes that hold nodes: all of them but in the last block.
    pub live: LaneMask,
    /// The store, for weights.
    pub store: &'a WeightStore,
}

impl BlockView<'_> {
    /// The block's weights on channel `k`, `[dim][lane]`.
    #[inline(always)]
    pub fn rows(&self, channel: usize) -> &[[f32; LANES]] {
        self.store.block_rows(channel, self.block * LANES).0
    }
}

/// `LIVE[v]`: the first `v` lanes (a table, so that a block's mask is one load).
const LIVE: [LaneMask; LANES + 1] = {
    let mut t = [[0u32; LANES]; LANES + 1];
    let mut v = 0;
    while v <= LANES {
        let mut l = 0;
        while l < v {
            t[v][l] = u32::MAX;
            l += 1;
        }
        v += 1;
    }
    t
};

/// The lanes of block `block` that hold one of `nodes` nodes.
#[inline(always)]
fn live_lanes(nodes: usize, block: usize) -> LaneMask {
    LIVE[(nodes - block * LANES).min(LANES)]
}

/// Add one channel's choice term `γ·o / (α + |w|)` to the lanes of `t`.
#[inline(always)]
pub fn add_choice_term(
    t: &mut [f32; LANES],
    gamma: f32,
    alpha: f32,
    overlaps: &[f32; LANES],
    norms: &[f32; LANES],
) {
    add_choice_term_over(t, gamma, overlaps, &choice_denominators(alpha, norms));
}

/// The denominators `α + |w|` of a channel's choice terms, for a caller that adds several
/// terms over the same norms ([`add_choice_term_over`]).
#[inline(always)]
pub fn choice_denominators(alpha: f32, norms: &[f32; LANES]) -> [f32; LANES] {
    std::array::from_fn(|l| alpha + norms[l])
}

/// [`add_choice_term`] over denominators worked out by [`choice_denominators`].
#[inline(always)]
pub fn add_choice_term_over(
    t: &mut [f32; LANES],
    gamma: f32,
    overlaps: &[f32; LANES],
    denominators: &[f32; LANES],
) {
    for l in 0..LANES {
        t[l] += gamma * overlaps[l] / denominators[l];
    }
}

/// Which lanes of a block still qualify: all ones or zero per lane, 32 bits wide like the
/// floats they are computed from, so the compares stay in vector registers.
pub type LaneMask = [u32; LANES];

#[inline(always)]
fn lane_bit(b: bool) -> u32 {
    (b as u32).wrapping_neg()
}

/// The vigilance test `m = |x ∧ w| / |x| ≥ ρ`, computed without a division as
/// `|x ∧ w| ≥ ρ·|x|` (which also makes `|x| = 0`, where `m` is defined as 1, pass). Every
/// vigilance and coverage test of the network goes through here, so queries and learning
/// searches agree to the last bit.
#[inline(always)]
pub fn meets(overlap: f32, norm: f32, rho: f32) -> bool {
    overlap >= match_floor(norm, rho)
}

/// `ρ·|x|`: the least overlap that [`meets`] the vigilance `ρ` of an input of norm `|x|`, for a
/// scan that tests many nodes against one input.
#[inline(always)]
pub fn match_floor(norm: f32, rho: f32) -> f32 {
    rho * norm
}

/// Clear the lanes of `ok` whose overlap `o` is below `floor` (a vigilance's
/// [`match_floor`]: the match `o / |x|` is below `ρ`) or whose coverage `o / |w|` (the share of
/// the node's template that the input satisfies) is below `coverage`, tested by [`meets`],
/// without a branch. A floor or a coverage of 0 passes every lane (overlaps are never
/// negative), as a vigilance of 0 or an input of norm 0 must (the match is then 1); a node with
/// `|w| = 0` covers everything.
#[inline(always)]
pub fn require_match_and_coverage(
    ok: &mut LaneMask,
    overlaps: &[f32; LANES],
    floor: f32,
    norms: &[f32; LANES],
    coverage: f32,
) {
    require_floors(ok, overlaps, floor, &coverage_floors(norms, coverage));
}

/// The least overlaps `ρ·|w|` that meet a coverage `ρ` ([`meets`]), for a caller that tests
/// several overlaps against the same norms ([`require_floors`]).
#[inline(always)]
pub fn coverage_floors(norms: &[f32; LANES], coverage: f32) -> [f32; LANES] {
    std::array::from_fn(|l| match_floor(norms[l], coverage))
}

/// [`require_match_and_coverage`] against coverage floors worked out by [`coverage_floors`].
#[inline(always)]
pub fn require_floors(
    ok: &mut LaneMask,
    overlaps: &[f32; LANES],
    floor: f32,
    coverage_floors: &[f32; LANES],
) {
    for l in 0..LANES {
        ok[l] &= lane_bit((overlaps[l] >= floor) & (overlaps[l] >= coverage_floors[l]));
    }
}

/// Whether any lane is `ok`.
#[inline(always)]
pub fn any_lane(ok: &LaneMask) -> bool {
    let mut any = 0u32;
    for &q in ok {
        any |= q;
    }
    any != 0
}

/// The lowest lane with the largest `t` among lanes that are `ok`, if its value beats
/// `current` (strictly, so earlier blocks win ties).
#[inline(always)]
pub fn best_lane(t: &[f32; LANES], ok: &LaneMask, current: Option<f32>) -> Option<(usize, f32)> {
    let mut masked = [f32::NEG_INFINITY; LANES];
    for l in 0..LANES {
        if ok[l] != 0 {
            masked[l] = t[l];
        }
    }
    // Usually no lane beats the best so far: one vector compare decides that.
    let floor = current.unwrap_or(f32::NEG_INFINITY);
    let mut beats = false;
    for &v in &masked {
        beats |= v > floor;
    }
    if !beats {
        return None;
    }
    let top = masked
        .iter()
        .fold(f32::NEG_INFINITY, |m, &v| if v > m { v } else { m });
    masked.iter().position(|&v| v == top).map(|l| (l, top))
}

/// The per-call buffers of a [`scan`], kept per thread so that a warm scan allocates nothing.
#[derive(Default)]
struct ScanScratch {
    /// Per channel: whether its input is all ones.
    ones: Vec<bool>,
    /// Per channel: its input's non-zero elements.
    sparse: Vec<Vec<(usize, f32)>>,
    /// The overlaps of the current group of blocks, block-major: block `g`'s of the `C`
    /// channels at `g * C ..` (so a block's overlaps are one slice of it).
    views: Vec<[f32; LANES]>,
}

thread_local! {
    static SCAN_SCRATCH: std::cell::Cell<ScanScratch> = std::cell::Cell::new(ScanScratch::default());
}

impl WeightStore {
    /// Size this thread's scan buffers for this store's channels when its scans use them (more
    /// than one group of blocks), so that the first such scan allocates nothing.
    pub fn reserve_scan_buffers(&self) {
        if self.blocks() <= GROUP {
            return;
        }
        let mut scratch = SCAN_SCRATCH.take();
        scratch.fit(self.widths.len());
        scratch.ones.reserve(self.widths.len());
        for (sparse, &w) in scratch.sparse.iter_mut().zip(&self.widths) {
            sparse.reserve(w);
        }
        SCAN_SCRATCH.set(scratch);
    }
}

impl ScanScratch {
    /// One non-zero list per channel, and the views sized for `n` channels.
    fn fit(&mut self, n: usize) {
        if self.sparse.len() < n {
            self.sparse.resize_with(n, Vec::new);
        }
        self.views.resize(GROUP * n, [0.0; LANES]);
    }

    /// The buffers, sized and filled for `inputs` of channels of `widths`: each non-zero list
    /// holds dimensions below its channel's width only (what the AVX2 kernel relies on).
    fn prepare(&mut self, inputs: &[Option<&[f32]>], widths: &[usize]) {
        let n = inputs.len();
        self.fit(n);
        self.ones.clear();
        self.ones.extend(
            inputs
                .iter()
                .map(|x| x.is_some_and(|x| x.iter().all(|&v| v == 1.0))),
        );
        for (k, (sparse, x)) in self.sparse.iter_mut().zip(inputs).enumerate() {
            sparse.clear();
            match x {
                Some(x) => {
                    let x = x.iter().copied().take(widths[k]);
                    sparse.extend(x.enumerate().filter(|&(_, v)| v != 0.0));
                }
                // Present channels' overlaps are overwritten group by group; an absent one's
                // stay the zeros put here.
                None => {
                    for view in self.views.chunks_exact_mut(n) {
                        view[k] = [0.0; LANES];
                    }
                }
            }
        }
    }
}

/// Channels a [`scan_small`] handles (FALCON has three).
pub const SMALL_CHANNELS: usize = 3;

/// The overlaps of a small network, `[block][channel][lane]`, as
/// [`WeightStore::small_choices`] records them.
pub type SmallOverlaps = [[[f32; LANES]; SMALL_CHANNELS]; SMALL_BLOCKS];

/// [`scan`] of a network of at most one group of blocks (`GROUP * LANES` = 64 nodes), the
/// size of the paper's networks: every block's overlaps at once with the dense kernel, on the
/// stack, with none of the per-call set-up of the sparse path (which costs more than the
/// zeros it skips at this size). The same sums in the same order, so the same bits.
#[inline(always)]
fn scan_small<F: FnMut(&BlockView<'_>)>(
    store: &WeightStore,
    inputs: &[Option<&[f32]>],
    visit: &mut F,
) {
    // A copy per block count, so the views below are sized (and zeroed) for it.
    match store.blocks() {
        0 => {}
        1 => scan_small_of::<1, F>(store, inputs, visit),
        2 => scan_small_of::<2, F>(store, inputs, visit),
        3 => scan_small_of::<3, F>(store, inputs, visit),
        4 => scan_small_of::<4, F>(store, inputs, visit),
        5 => scan_small_of::<5, F>(store, inputs, visit),
        6 => scan_small_of::<6, F>(store, inputs, visit),
        7 => scan_small_of::<7, F>(store, inputs, visit),
        // `scan_body` sends at most `GROUP` blocks here.
        _ => scan_small_of::<GROUP, F>(store, inputs, visit),
    }
}

#[inline(always)]
fn scan_small_of<const N: usize, F: FnMut(&BlockView<'_>)>(
    store: &WeightStore,
    inputs: &[Option<&[f32]>],
    visit: &mut F,
) {
    let mut overlaps = [[[0.0f32; LANES]; SMALL_CHANNELS]; N];
    small_overlaps::<N>(store, inputs, &mut overlaps);
    for (block, overlaps) in overlaps.iter().enumerate() {
        visit(&BlockView {
            block,
            overlaps: &overlaps[..inputs.len()],
            norms: store.block_norms(block),
            live: live_lanes(store.nodes, block),
            store,
        });
    }
}

/// The overlaps of every present channel of the first `N` blocks into `overlaps`
/// (zeros), block-major so that a block's view is a slice of them (no copy per block); absent
/// channels keep their zeros. Written in place: returned by value, the array was copied.
#[inline(always)]
fn small_overlaps<const N: usize>(
    store: &WeightStore,
    inputs: &[Option<&[f32]>],
    overlaps: &mut [[[f32; LANES]; SMALL_CHANNELS]; N],
) {
    for (k, x) in inputs.iter().enumerate() {
        let Some(x) = x else { continue };
        if x.iter().all(|&v| v == 1.0) {
            // min(1, w) = w, summed in the same order as the norm: the overlap is |w|.
            for (block, view) in overlaps.iter_mut().enumerate() {
                view[k] = store.block_norms(block)[k];
            }
        } else {
            let rows = store.rows(k);
            dense_group_of::<N>(rows, store.widths[k], x, k, overlaps);
        }
    }
}

impl WeightStore {
    /// The choice values of every node of a small network (at most [`SMALL_BLOCKS`] blocks
    /// and `SMALL_CHANNELS` = 3 channels; `false`, with `choices` untouched, for a larger
    /// one), added to `choices` (one entry per block, lanes past the last node to be
    /// ignored): per channel `k` with `terms[k] = (γ, α)`, `γ ≠ 0` and an input, its term
    /// `γ·|x ∧ w_j| / (α + |w_j|)`, channel after channel. The overlaps are [`scan`]'s and the
    /// terms are added in the order a scan's visitor adds them, so the bits are the same,
    /// without a visit per block. With `record`, the overlaps of the channels present are
    /// kept there too (`record[block][k]`; the other channels' entries are left as they
    /// were), for a search that tests candidates against them.
    pub fn small_choices(
        &self,
        inputs: &[Option<&[f32]>],
        terms: &[(f32, f32)],
        choices: &mut [[f32; LANES]],
        record: Option<&mut SmallOverlaps>,
    ) -> bool {
        let blocks = self.blocks();
        if blocks > SMALL_BLOCKS
            || inputs.len() > SMALL_CHANNELS
            || choices.len() != blocks
            || terms.len() != inputs.len()
        {
            return false;
        }
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2, checked just above.
                unsafe { self.small_choices_avx2(inputs, terms, choices, record) };
                return true;
            }
        }
        self.small_choices_body(inputs, terms, choices, record);
        true
    }

    /// [`Self::small_choices`] compiled for AVX2 (the same code, so the same bits).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn small_choices_avx2(
        &self,
        inputs: &[Option<&[f32]>],
        terms: &[(f32, f32)],
        choices: &mut [[f32; LANES]],
        record: Option<&mut SmallOverlaps>,
    ) {
        self.small_choices_body(inputs, terms, choices, record);
    }

    #[inline(always)]
    fn small_choices_body(
        &self,
        inputs: &[Option<&[f32]>],
        terms: &[(f32, f32)],
        choices: &mut [[f32; LANES]],
        record: Option<&mut SmallOverlaps>,
    ) {
        macro_rules! of {
            ($n:literal) => {
                small_choices_of::<$n>(self, inputs, terms, choices, record)
            };
        }
        match choices.len() {
            0 => {}
            1 => of!(1),
            2 => of!(2),
            3 => of!(3),
            4 => of!(4),
            5 => of!(5),
            6 => of!(6),
            7 => of!(7),
            _ => of!(8),
        }
    }
}

/// [`WeightStore::small_choices`] of a network of `N` blocks.
#[inline(always)]
fn small_choices_of<const N: usize>(
    store: &WeightStore,
    inputs: &[Option<&[f32]>],
    terms: &[(f32, f32)],
    choices: &mut [[f32; LANES]],
    record: Option<&mut SmallOverlaps>,
) {
    let Ok(out) = <&mut [[f32; LANES]; N]>::try_from(choices) else {
        return;
    };
    match record {
        // The overlaps summed straight into the record (the absent channels' entries are
        // not read, so they keep what they held).
        Some(record) => {
            let overlaps: &mut [[[f32; LANES]; SMALL_CHANNELS]; N] = (&mut record[..N])
                .try_into()
                .expect("a record holds at least N blocks");
            small_overlaps::<N>(store, inputs, overlaps);
            add_small_terms::<N>(store, inputs, terms, overlaps, out);
        }
        None => {
            let mut overlaps = [[[0.0f32; LANES]; SMALL_CHANNELS]; N];
            small_overlaps::<N>(store, inputs, &mut overlaps);
            add_small_terms::<N>(store, inputs, terms, &overlaps, out);
        }
    }
}

/// The choice terms of [`WeightStore::small_choices`] over overlaps already summed.
#[inline(always)]
fn add_small_terms<const N: usize>(
    store: &WeightStore,
    inputs: &[Option<&[f32]>],
    terms: &[(f32, f32)],
    overlaps: &[[[f32; LANES]; SMALL_CHANNELS]; N],
    out: &mut [[f32; LANES]; N],
) {
    // Summed in a local copy: in place, the compiler cannot tell the choices from the
    // norms and adds lane by lane.
    let mut t = *out;
    for (k, (x, &(gamma, alpha))) in inputs.iter().zip(terms).enumerate() {
        if x.is_none() || gamma == 0.0 {
            continue;
        }
        for (block, (t, overlaps)) in t.iter_mut().zip(overlaps).enumerate() {
            add_choice_term(t, gamma, alpha, &overlaps[k], &store.block_norms(block)[k]);
        }
    }
    *out = t;
}

/// [`dense_overlaps`] of channel `k` for the first `N` (≤ `GROUP`) blocks, into
/// `out[block][k]`, interleaved so that their running sums hide each other's latency (the
/// accumulators stay in registers).
#[inline(always)]
fn dense_group_of<const N: usize>(
    rows: &[[f32; LANES]],
    width: usize,
    x: &[f32],
    k: usize,
    out: &mut [[[f32; LANES]; SMALL_CHANNELS]; N],
) {
    let block: [&[[f32; LANES]]; N] = std::array::from_fn(|g| &rows[g * width..(g + 1) * width]);
    let mut acc = [[0.0f32; LANES]; N];
    for (d, &xd) in x.iter().enumerate().take(width) {
        for g in 0..N {
            let row = &block[g][d];
            for l in 0..LANES {
                acc[g][l] += min(xd, row[l]);
            }
        }
    }
    for (out, acc) in out.iter_mut().zip(acc) {
        out[k] = acc;
    }
}

#[inline(always)]
fn scan_body<F: FnMut(&BlockView<'_>)>(
    store: &WeightStore,
    inputs: &[Option<&[f32]>],
    visit: &mut F,
    kernel: impl Fn(&[f32], usize, usize, &[(usize, f32)], &mut [[f32; LANES]], usize),
) {
    let blocks = store.blocks();
    if inputs.is_empty() {
        // No channel (the network's parameters rule it out): nothing to visit.
        return;
    }
    if blocks <= GROUP && inputs.len() <= SMALL_CHANNELS {
        return scan_small(store, inputs, visit);
    }
    // A visitor that scans again (none does) would find the buffers taken and use fresh ones.
    let mut scratch = SCAN_SCRATCH.take();
    scratch.prepare(inputs, &store.widths);
    let ScanScratch {
        ones,
        sparse,
        views,
    } = &mut scratch;
    let c = inputs.len();
    for first in (0..blocks).step_by(GROUP) {
        let count = GROUP.min(blocks - first);
        let norms = &store.norm_rows()[first * c..(first + count) * c];
        for (k, x) in inputs.iter().enumerate() {
            if ones[k] {
                // min(1, w) = w, summed in the same order as the norm: the overlap is |w|.
                for (view, norms) in views.chunks_exact_mut(c).zip(norms.chunks_exact(c)) {
                    view[k] = norms[k];
                }
            } else if x.is_some() {
                let w = store.widths[k];
                let data = &store.floats(k)[first * w * LANES..];
                kernel(data, w, count, &sparse[k], &mut views[k..], c);
            }
        }
        let blocks = views.chunks_exact(c).zip(norms.chunks_exact(c));
        for (g, (overlaps, norms)) in blocks.enumerate() {
            let block = first + g;
            visit(&BlockView {
                block,
                overlaps,
                norms,
                live: live_lanes(store.nodes, block),
                store,
            });
        }
    }
    SCAN_SCRATCH.set(scratch);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn scan_avx2<F: FnMut(&BlockView<'_>)>(
    store: &WeightStore,
    inputs: &[Option<&[f32]>],
    visit: &mut F,
) {
    // SAFETY: this function runs on AVX2 CPUs only, and `scan_body` hands the kernel the lists
    // of `ScanScratch::prepare`, whose dimensions are below their channel's width.
    scan_body(store, inputs, visit, |d, w, b, x, out, stride| unsafe {
        group_overlaps_avx2(d, w, b, x, out, stride)
    })
}

/// Visit every block once with the overlaps of every present channel. Inputs must have the
/// channel widths (checked by the network before calling).
pub fn scan<F: FnMut(&BlockView<'_>)>(
    store: &WeightStore,
    inputs: &[Option<&[f32]>],
    mut visit: F,
) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2, checked just above.
            return unsafe { scan_avx2(store, inputs, &mut visit) };
        }
    }
    scan_body(store, inputs, &mut visit, group_overlaps)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_pcg::Pcg64Mcg;

    /// A store of `nodes` random nodes of widths (18, 5, 2), values on a grid with zeros.
    fn store(nodes: usize, rng: &mut Pcg64Mcg) -> WeightStore {
        let widths = [18, 5, 2];
        let mut s = WeightStore::new(&widths);
        for _ in 0..nodes {
            let w: Vec<Vec<f32>> = widths.iter().map(|&n| vector(n, rng)).collect();
            let refs: Vec<&[f32]> = w.iter().map(Vec::as_slice).collect();
            s.push(&refs);
        }
        s
    }

    /// A random input of `width` values, a third of them 0 and a third on a grid of quarters
    /// (so that ties and zeros are common); the network's tests use it too.
    pub(crate) fn vector(width: usize, rng: &mut Pcg64Mcg) -> Vec<f32> {
        (0..width)
            .map(|_| match rng.random_range(0..3) {
                0 => 0.0,
                1 => rng.random_range(0..=4) as f32 / 4.0,
                _ => rng.random(),
            })
            .collect()
    }

    /// Every block's overlaps, as bits, from a scan with the given kernel.
    fn overlaps_with(
        store: &WeightStore,
        inputs: &[Option<&[f32]>],
        kernel: impl Fn(&[f32], usize, usize, &[(usize, f32)], &mut [[f32; LANES]], usize),
    ) -> Vec<Vec<[u32; LANES]>> {
        let mut out = Vec::new();
        scan_body(
            store,
            inputs,
            &mut |view: &BlockView<'_>| {
                out.push(view.overlaps.iter().map(|o| o.map(f32::to_bits)).collect());
            },
            kernel,
        );
        out
    }

    /// The kernel in use ([`scan`], AVX2 where the CPU has it) gives the bits of the portable
    /// kernel and of [`WeightStore::overlap`], from 1 node to a few hundred. Up to 64 nodes
    /// (one group) both scans take the small-network kernel, so there the check that counts is
    /// the one against the scalar overlap; from 65 nodes the two sparse kernels are compared too.
    #[test]
    fn the_dispatched_scan_matches_the_portable_kernel_and_the_scalar_overlap() {
        let mut rng = Pcg64Mcg::seed_from_u64(11);
        for nodes in [1, 7, 8, 9, 31, 57, 64, 65, 71, 128, 129, 200, 256, 333, 512] {
            let s = store(nodes, &mut rng);
            for _ in 0..4 {
                let x: Vec<Vec<f32>> = [18, 5, 2].iter().map(|&n| vector(n, &mut rng)).collect();
                let inputs = [Some(&x[0][..]), Some(&x[1][..]), None];
                let portable = overlaps_with(&s, &inputs, group_overlaps);
                let mut dispatched = Vec::new();
                scan(&s, &inputs, |view| {
                    // A view's norms and live lanes are its block's.
                    for l in 0..LANES {
                        let j = view.block * LANES + l;
                        assert_eq!(
                            view.live[l] != 0,
                            j < nodes,
                            "lane {l} of block {}",
                            view.block
                        );
                        for k in 0..3 {
                            let norm = if j < nodes { s.norm(k, j) } else { 0.0 };
                            assert_eq!(view.norms[k][l].to_bits(), norm.to_bits(), "node {j}");
                        }
                    }
                    dispatched.push(
                        view.overlaps
                            .iter()
                            .map(|o| o.map(f32::to_bits))
                            .collect::<Vec<_>>(),
                    );
                });
                assert_eq!(dispatched, portable, "{nodes} nodes");
                for j in 0..nodes {
                    for k in 0..2 {
                        let scalar = s.overlap(k, j, &x[k]).to_bits();
                        assert_eq!(
                            portable[j / LANES][k][j % LANES],
                            scalar,
                            "node {j} channel {k}"
                        );
                    }
                }
            }
        }
    }

    /// The small-network choice values against a scan adding the same terms block by block,
    /// bit for bit: channels present, left out, all ones, or weighted 0.
    #[test]
    fn small_choices_are_the_scans_choice_values() {
        let mut rng = Pcg64Mcg::seed_from_u64(13);
        for nodes in [1, 7, 8, 9, 31, 32, 57, 64] {
            let s = store(nodes, &mut rng);
            for round in 0..6 {
                let x: Vec<Vec<f32>> = [18, 5, 2].iter().map(|&n| vector(n, &mut rng)).collect();
                let ones = [1.0f32; 5];
                let inputs = match round % 3 {
                    0 => [Some(&x[0][..]), Some(&x[1][..]), None],
                    1 => [Some(&x[0][..]), Some(&ones[..]), Some(&x[2][..])],
                    _ => [None, Some(&x[1][..]), Some(&x[2][..])],
                };
                let gamma_2 = if round < 3 { 0.25 } else { 0.0 };
                let terms = [(0.5f32, 0.1f32), (0.25, 0.001), (gamma_2, 0.01)];
                let mut expected = Vec::new();
                scan(&s, &inputs, |view| {
                    let mut t = [0.0f32; LANES];
                    for (k, &(gamma, alpha)) in terms.iter().enumerate() {
                        if inputs[k].is_some() && gamma != 0.0 {
                            add_choice_term(
                                &mut t,
                                gamma,
                                alpha,
                                &view.overlaps[k],
                                &view.norms[k],
                            );
                        }
                    }
                    expected.extend(t.map(f32::to_bits));
                });
                let mut got = vec![[0.0f32; LANES]; s.blocks()];
                let mut record = [[[0.0f32; LANES]; SMALL_CHANNELS]; SMALL_BLOCKS];
                assert!(s.small_choices(&inputs, &terms, &mut got, Some(&mut record)));
                for j in 0..nodes {
                    for (k, x) in inputs.iter().enumerate() {
                        if let Some(x) = x {
                            let o = record[j / LANES][k][j % LANES];
                            assert_eq!(o.to_bits(), s.overlap(k, j, x).to_bits(), "node {j}");
                        }
                    }
                }
                let got: Vec<u32> = got.as_flattened().iter().map(|v| v.to_bits()).collect();
                assert_eq!(
                    got[..nodes],
                    expected[..nodes],
                    "{nodes} nodes, round {round}"
                );
            }
        }
        // Past one group it declines and leaves the buffer alone.
        let s = store(65, &mut rng);
        let x = vector(18, &mut rng);
        let mut untouched = vec![[7.0f32; LANES]; s.blocks()];
        let terms = [(0.5, 0.1), (0.0, 0.1), (0.0, 0.1)];
        assert!(!s.small_choices(&[Some(&x[..]), None, None], &terms, &mut untouched, None));
        assert!(untouched.as_flattened().iter().all(|&v| v == 7.0));
    }

    /// The AVX2 kernel against the portable one on every full group directly.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_avx2_kernel_matches_the_portable_kernel() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        let mut rng = Pcg64Mcg::seed_from_u64(12);
        let s = store(300, &mut rng);
        let width = 18;
        let x = nonzero(&vector(width, &mut rng));
        for first in (0..s.blocks()).step_by(GROUP) {
            let count = GROUP.min(s.blocks() - first);
            let data = &s.floats(0)[first * width * LANES..];
            // Strided as in a scan's views of three channels.
            let stride = 3;
            let mut portable = vec![[0.0f32; LANES]; GROUP * stride];
            group_overlaps(data, width, count, &x, &mut portable, stride);
            let mut fast = vec![[0.0f32; LANES]; GROUP * stride];
            // SAFETY: the CPU supports AVX2 (checked above), and `nonzero` lists dimensions of
            // a vector of the channel's width.
            unsafe { group_overlaps_avx2(data, width, count, &x, &mut fast, stride) };
            let bits = |a: Vec<[f32; LANES]>| {
                a.into_iter()
                    .map(|g| g.map(f32::to_bits))
                    .collect::<Vec<_>>()
            };
            assert_eq!(bits(fast), bits(portable), "group at block {first}");
        }
    }
}
