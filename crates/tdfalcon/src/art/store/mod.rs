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
//!
//! Files: `lanes` (a block's lanes), `overlaps` (the overlap kernels), `weights` (the store)
//! and `scan` (the scans).

mod lanes;
mod overlaps;
mod scan;
mod weights;

pub use lanes::*;
pub use overlaps::*;
#[cfg(test)]
pub(crate) use scan::tests;
pub use scan::*;
pub use weights::*;
