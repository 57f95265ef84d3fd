//! The scan of every block and the view of a block its visitor gets: a general kernel over
//! the input's non-zero elements and a small-network kernel for the paper's sizes, compiled
//! twice and picked at run time; and the choice values of a small network.

use super::lanes::*;
use super::overlaps::*;
use super::weights::*;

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
pub(super) const LIVE: [LaneMask; LANES + 1] = {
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
pub(super) fn live_lanes(nodes: usize, block: usize) -> LaneMask {
    LIVE[(nodes - block * LANES).min(LANES)]
}

/// The per-call buffers of a [`scan`], kept per thread so that a warm scan allocates nothing.
#[derive(Default)]
pub(super) struct ScanScratch {
    /// Per channel: whether its input is all ones.
    pub(super) ones: Vec<bool>,
    /// Per channel: its input's non-zero elements.
    pub(super) sparse: Vec<Vec<(usize, f32)>>,
    /// The overlaps of the current group of blocks, block-major: block `g`'s of the `C`
    /// channels at `g * C ..` (so a block's overlaps are one slice of it).
    pub(super) views: Vec<[f32; LANES]>,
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
    pub(super) fn fit(&mut self, n: usize) {
        if self.sparse.len() < n {
            self.sparse.resize_with(n, Vec::new);
        }
        self.views.resize(GROUP * n, [0.0; LANES]);
    }

    /// The buffers, sized and filled for `inputs` of channels of `widths`: each non-zero list
    /// holds dimensions below its channel's width only (what the AVX2 kernel relies on).
    pub(super) fn prepare(&mut self, inputs: &[Option<&[f32]>], widths: &[usize]) {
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
pub(super) fn scan_small<F: FnMut(&BlockView<'_>)>(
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
pub(super) fn scan_small_of<const N: usize, F: FnMut(&BlockView<'_>)>(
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
pub(super) fn small_overlaps<const N: usize>(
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
    pub(super) fn small_choices_avx2(
        &self,
        inputs: &[Option<&[f32]>],
        terms: &[(f32, f32)],
        choices: &mut [[f32; LANES]],
        record: Option<&mut SmallOverlaps>,
    ) {
        self.small_choices_body(inputs, terms, choices, record);
    }

    #[inline(always)]
    pub(super) fn small_choices_body(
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
pub(super) fn small_choices_of<const N: usize>(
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
pub(super) fn add_small_terms<const N: usize>(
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
pub(super) fn dense_group_of<const N: usize>(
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
pub(super) fn scan_body<F: FnMut(&BlockView<'_>)>(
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
pub(super) fn scan_avx2<F: FnMut(&BlockView<'_>)>(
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
