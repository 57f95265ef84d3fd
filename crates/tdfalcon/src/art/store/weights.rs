//! The weight store: per channel, nodes in blocks of LANES, dimension-major, with every
//! node's norms; reading, writing and learning a node.

use super::lanes::*;
use super::overlaps::*;

/// One row of a block: an element's value in the block's [`LANES`] nodes, aligned to its
/// 32 bytes, so that no row straddles two cache lines (a straddling vector load costs two).
#[derive(Debug, Clone, Copy, Default, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C, align(32))]
pub(super) struct Row([f32; LANES]);

/// Weights of every node, per channel, in blocks of [`LANES`].
#[derive(Debug, Clone, Default)]
pub struct WeightStore {
    pub(super) widths: Vec<usize>,
    /// Per channel: `blocks × width` rows.
    pub(super) data: Vec<Vec<Row>>,
    /// Norms `|w_j|`, block-major: block `b`'s lanes on channel `k` at `b × channels + k`, so
    /// a scan hands a block's norms of every channel to its visitor as one slice.
    pub(super) norms: Vec<Row>,
    pub(super) nodes: usize,
}

/// Grow a vector's capacity by about 1/16 at a time, so memory stays within ~6 % of what is used
/// while pushes stay amortised O(1).
pub(super) fn grow_zeroed<T: Copy + Default>(v: &mut Vec<T>, extra: usize) {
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
    pub(super) fn rows(&self, channel: usize) -> &[[f32; LANES]] {
        bytemuck::cast_slice(&self.data[channel])
    }

    /// [`Self::rows`], mutable.
    #[inline(always)]
    pub(super) fn rows_mut(&mut self, channel: usize) -> &mut [[f32; LANES]] {
        bytemuck::cast_slice_mut(&mut self.data[channel])
    }

    /// Channel `k`'s weights as one slice of floats (`LANES` per row).
    #[inline(always)]
    pub(super) fn floats(&self, channel: usize) -> &[f32] {
        bytemuck::cast_slice(&self.data[channel])
    }

    /// Every block's norms, `[block × channels + channel][lane]`.
    #[inline(always)]
    pub(super) fn norm_rows(&self) -> &[[f32; LANES]] {
        bytemuck::cast_slice(&self.norms)
    }

    /// The rows (`[dim][lane]`) of a node's block on one channel, and the node's lane: its
    /// weights are `rows[d][lane]`, reached without index arithmetic per element.
    #[inline]
    pub(super) fn block_rows(&self, channel: usize, node: usize) -> (&[[f32; LANES]], usize) {
        let w = self.widths[channel];
        let b = node / LANES;
        (&self.rows(channel)[b * w..(b + 1) * w], node % LANES)
    }

    /// [`Self::block_rows`], mutable.
    #[inline]
    pub(super) fn block_rows_mut(
        &mut self,
        channel: usize,
        node: usize,
    ) -> (&mut [[f32; LANES]], usize) {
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
    pub(super) fn norm_index(&self, channel: usize, node: usize) -> usize {
        (node / LANES) * self.widths.len() + channel
    }

    /// Set `|w_node^channel|`.
    #[inline]
    pub(super) fn set_norm(&mut self, channel: usize, node: usize, norm: f32) {
        let i = self.norm_index(channel, node);
        self.norms[i].0[node % LANES] = norm;
    }

    /// The norms of block `block`'s lanes on every channel (`[channel]`).
    #[inline(always)]
    pub(super) fn block_norms(&self, block: usize) -> &[[f32; LANES]] {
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
    pub(super) fn add_choice_terms_avx2(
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
    pub(super) fn add_choice_terms_body(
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
    pub(super) fn add_node(&mut self) -> usize {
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
    pub(super) fn fill_ones(&mut self, channel: usize, node: usize) {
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
