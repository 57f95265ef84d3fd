//! Lane arithmetic of a block of LANES nodes: the choice term, the vigilance and coverage
//! tests and the best lane, each written so that the lanes vectorise.

/// Nodes per block.
pub const LANES: usize = 8;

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
pub(super) fn lane_bit(b: bool) -> u32 {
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
