//! The overlap kernels `|x ∧ w_j|` of a block (dense) and of a group of blocks (interleaved,
//! with an AVX2 copy).

use super::lanes::*;

/// Blocks whose overlaps are computed together: their running sums are independent, so
/// interleaving them hides the latency of the additions (each sum stays sequential over
/// dimensions, so the result is unchanged).
pub(super) const GROUP: usize = 8;

/// Up to this many blocks (one group of `GROUP * LANES` = 64 nodes), a network is small:
/// [`scan`] takes its small-network kernel.
pub const SMALL_BLOCKS: usize = GROUP;

/// The non-zero elements of an input, `(dimension, value)`: a zero element adds
/// `min(0, w) = 0` to every sum, so skipping it changes no bit of the result (one-hot parts of
/// an input, like the minefield's bearing, then cost one element instead of eight).
/// [`scan`] builds the same list in its reused buffers.
#[cfg(test)]
pub(super) fn nonzero(x: &[f32]) -> Vec<(usize, f32)> {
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
pub(super) fn dense_overlaps(rows: &[[f32; LANES]], x: &[f32]) -> [f32; LANES] {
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
pub(super) fn group_overlaps(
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
pub(super) unsafe fn group_overlaps_avx2(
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
