//! The weight store and the hot loop.
//!
//! Layout: for each channel, nodes are grouped in blocks of [`LANES`] = 8; a block stores its
//! weights dimension-major, `[dim][lane]`, so the sum-of-minimums `|x ∧ w_j|` of eight nodes is
//! eight independent running sums that the compiler turns into one 256-bit vector per
//! dimension. `|w_j|` is kept per node and channel and refreshed whenever the node learns.
//! Lanes past the last node hold zeros and are masked by the callers.
//!
//! [`scan`] visits every block once, computing the overlaps of all channels taking part; it is
//! compiled twice (baseline and AVX2) and picks the AVX2 copy at run time. Both copies run the
//! same Rust code with the same summation order (sequential over dimensions, channel by
//! channel), so results are bit-identical to a plain scalar loop, whichever copy runs.

/// Nodes per block.
pub const LANES: usize = 8;

/// Weights of every node, per channel, in blocks of [`LANES`].
#[derive(Debug, Clone, Default)]
pub struct WeightStore {
    widths: Vec<usize>,
    /// Per channel: `blocks × width × LANES` weights.
    data: Vec<Vec<f32>>,
    /// Per channel: `blocks × LANES` norms `|w_j|`.
    norms: Vec<Vec<f32>>,
    nodes: usize,
}

/// Grow a vector's capacity by about 1/16 at a time, so memory stays within ~6 % of what is used
/// while pushes stay amortised O(1).
fn grow_zeroed(v: &mut Vec<f32>, extra: usize) {
    let len = v.len();
    if v.capacity() < len + extra {
        v.reserve_exact(extra.max(len / 16));
    }
    v.resize(len + extra, 0.0);
}

impl WeightStore {
    /// An empty store for channels of the given widths.
    pub fn new(widths: &[usize]) -> Self {
        Self {
            widths: widths.to_vec(),
            data: vec![Vec::new(); widths.len()],
            norms: vec![Vec::new(); widths.len()],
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

    /// Channel widths.
    pub fn widths(&self) -> &[usize] {
        &self.widths
    }

    #[inline]
    fn index(&self, channel: usize, node: usize, dim: usize) -> usize {
        (node / LANES) * self.widths[channel] * LANES + dim * LANES + node % LANES
    }

    /// One weight.
    #[inline]
    pub fn get(&self, channel: usize, node: usize, dim: usize) -> f32 {
        self.data[channel][self.index(channel, node, dim)]
    }

    /// `|w_node^channel|`.
    #[inline]
    pub fn norm(&self, channel: usize, node: usize) -> f32 {
        self.norms[channel][node]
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
        let mut acc = 0.0f32;
        for (d, &xd) in x.iter().enumerate() {
            acc += min(xd, self.get(channel, node, d));
        }
        acc
    }

    /// Append a node; `weights[k]` is its template on channel k.
    pub fn push(&mut self, weights: &[&[f32]]) -> usize {
        let node = self.nodes;
        if node % LANES == 0 {
            for (k, &w) in self.widths.iter().enumerate() {
                grow_zeroed(&mut self.data[k], w * LANES);
                grow_zeroed(&mut self.norms[k], LANES);
            }
        }
        self.nodes += 1;
        for (k, w) in weights.iter().enumerate() {
            self.set(k, node, w);
        }
        node
    }

    /// Replace a node's template on one channel and refresh its norm.
    pub fn set(&mut self, channel: usize, node: usize, weights: &[f32]) {
        let mut norm = 0.0f32;
        for (d, &w) in weights.iter().enumerate() {
            let i = self.index(channel, node, d);
            self.data[channel][i] = w;
            norm += w;
        }
        self.norms[channel][node] = norm;
    }

    /// Bytes held by the weight and norm buffers (their capacity).
    pub fn heap_bytes(&self) -> usize {
        let floats: usize = self
            .data
            .iter()
            .chain(self.norms.iter())
            .map(Vec::capacity)
            .sum();
        floats * std::mem::size_of::<f32>()
    }
}

/// `min` written as a compare-and-select, which maps to one vector instruction (inputs are
/// validated, never NaN).
#[inline(always)]
pub fn min(a: f32, b: f32) -> f32 {
    if a < b { a } else { b }
}

/// Overlaps `|x ∧ w|` of one block's eight nodes.
#[inline(always)]
fn block_overlap(block: &[f32], x: &[f32]) -> [f32; LANES] {
    let mut acc = [0.0f32; LANES];
    for (row, &xd) in block.chunks_exact(LANES).zip(x) {
        for l in 0..LANES {
            acc[l] += min(xd, row[l]);
        }
    }
    acc
}

/// One block as seen by a [`scan`] visitor.
pub struct BlockView<'a> {
    /// Block index (nodes `LANES * block ..`).
    pub block: usize,
    /// `overlaps[k]`: `|x^k ∧ w^k|` per lane, for channels present in the input (zeros otherwise).
    pub overlaps: &'a [[f32; LANES]],
    /// The store, for norms and weights.
    pub store: &'a WeightStore,
}

impl BlockView<'_> {
    /// Norms of channel `k` for the block's lanes.
    #[inline(always)]
    pub fn norms(&self, channel: usize) -> &[f32] {
        &self.store.norms[channel][self.block * LANES..(self.block + 1) * LANES]
    }

    /// Weights of element `dim` of channel `k` for the block's lanes.
    #[inline(always)]
    pub fn row(&self, channel: usize, dim: usize) -> &[f32] {
        let w = self.store.widths[channel];
        let start = self.block * w * LANES + dim * LANES;
        &self.store.data[channel][start..start + LANES]
    }
}

#[inline(always)]
fn scan_body<F: FnMut(&BlockView<'_>)>(
    store: &WeightStore,
    inputs: &[Option<&[f32]>],
    visit: &mut F,
) {
    let mut overlaps = vec![[0.0f32; LANES]; inputs.len()];
    for block in 0..store.blocks() {
        for (k, x) in inputs.iter().enumerate() {
            if let Some(x) = x {
                let w = store.widths[k];
                let start = block * w * LANES;
                overlaps[k] = block_overlap(&store.data[k][start..start + w * LANES], x);
            }
        }
        visit(&BlockView {
            block,
            overlaps: &overlaps,
            store,
        });
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn scan_avx2<F: FnMut(&BlockView<'_>)>(
    store: &WeightStore,
    inputs: &[Option<&[f32]>],
    visit: &mut F,
) {
    scan_body(store, inputs, visit)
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
    scan_body(store, inputs, &mut visit)
}
