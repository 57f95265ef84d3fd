//! State splitting (`split`; our design after adaptive tile coding, Whiteson, Taylor & Stone
//! 2007): a node's box is cut in two along one attribute where the TD errors of its learning
//! presentations say the two parts are worth different amounts
//! ([`SplitSettings`](crate::agent::params::SplitSettings)).

use super::learning_state::SplitStats;
use super::{ACTION, AgentError, REWARD, STATE, TdFalcon};
use crate::agent::params::AgentParamError;

/// How far from 1 the two elements of a complement-coded pair may sum (f32 rounding of
/// `(v, 1 − v)`).
const PAIR_TOLERANCE: f32 = 1e-5;

/// The cut a test chose: an attribute, and the bin boundary below bin `boundary`.
struct Cut {
    attribute: usize,
    boundary: usize,
}

impl TdFalcon {
    /// Under state splitting, whether `state` is made of complement-coded pairs
    /// `(v, 1 − v)`, the layout a box's side is read from.
    pub(super) fn check_split_state(&self, state: &[f32]) -> Result<(), AgentError> {
        if !self.state.params.split.on() {
            return Ok(());
        }
        for (i, pair) in state.chunks_exact(2).enumerate() {
            if (pair[0] + pair[1] - 1.0).abs() > PAIR_TOLERANCE {
                return Err(AgentParamError::Split(format!(
                    "state splitting needs a state of complement-coded pairs (v, 1 - v); elements {} and {} are {} and {}",
                    2 * i,
                    2 * i + 1,
                    pair[0],
                    pair[1]
                ))
                .into());
            }
        }
        Ok(())
    }

    /// Count the TD error `td_error` of a learning presentation of `state` that `node`
    /// learned, in the bins of the node's box where the state lies; every `split.interval`
    /// updates of the node, test the cuts of its box and make the best one that passes.
    pub(super) fn count_for_split(
        &mut self,
        node: usize,
        state: &[f32],
        td_error: f32,
    ) -> Result<(), AgentError> {
        let split = self.state.params.split;
        if !split.on() {
            return Ok(());
        }
        let bins = split.bins as usize;
        let stats = &mut self.state.learning_state.split_stats;
        if stats.len() <= node {
            stats.resize(node + 1, SplitStats::default());
        }
        let mut entry = std::mem::take(&mut stats[node]);
        if entry.bins.is_empty() {
            entry.bins = vec![[0.0; 3]; state.len() / 2 * bins];
        }
        let weights = self.state.network.weights_iter(node, STATE)?;
        let delta = f64::from(td_error);
        let mut low = 0.0;
        for (k, w) in weights.enumerate() {
            if k % 2 == 0 {
                low = w;
                continue;
            }
            let i = k / 2;
            let cell = &mut entry.bins[i * bins + bin_of(state[2 * i], low, 1.0 - w, bins)];
            cell[0] += 1.0;
            cell[1] += delta;
            cell[2] += delta * delta;
        }
        entry.since_test += 1;
        let due = entry.since_test >= split.interval;
        if due {
            entry.since_test = 0;
        }
        self.state.learning_state.split_stats[node] = entry;
        if due {
            let sharing = self.nodes_of_the_box(node)?;
            if let Some(cut) = self.best_cut(node, &sharing)? {
                for j in sharing {
                    self.make_cut(j, &cut)?;
                }
            }
        }
        Ok(())
    }

    /// The nodes whose state template is `node`'s, bit for bit (the box's nodes of every
    /// action), `node` among them.
    fn nodes_of_the_box(&self, node: usize) -> Result<Vec<usize>, AgentError> {
        let network = &self.state.network;
        let own = network.weights(node, STATE)?;
        let mut sharing = Vec::new();
        for j in 0..network.node_count() {
            let same = network
                .weights_iter(j, STATE)?
                .zip(&own)
                .all(|(w, o)| w.to_bits() == o.to_bits());
            if same {
                sharing.push(j);
            }
        }
        Ok(sharing)
    }

    /// The cut of `node`'s box with the largest Welch statistic above `split.statistic`, on
    /// the TD errors of every node in `sharing` (the box's nodes), both sides with
    /// `split.interval` of them and bins no narrower than `split.narrowest`.
    fn best_cut(&self, node: usize, sharing: &[usize]) -> Result<Option<Cut>, AgentError> {
        let split = self.state.params.split;
        let bins = split.bins as usize;
        let least = f64::from(split.interval);
        let weights = self.state.network.weights(node, STATE)?;
        let mut pooled = vec![[0.0; 3]; weights.len() / 2 * bins];
        for &j in sharing {
            if let Some(stats) = self.state.learning_state.split_stats.get(j) {
                for (p, b) in pooled.iter_mut().zip(&stats.bins) {
                    *p = add(*p, b);
                }
            }
        }
        let mut best: Option<(f64, Cut)> = None;
        for (i, side) in pooled.chunks_exact(bins).enumerate() {
            let width = 1.0 - weights[2 * i + 1] - weights[2 * i];
            if width / (bins as f32) < split.narrowest {
                continue;
            }
            let total = side.iter().fold([0.0; 3], add);
            let mut low = [0.0; 3];
            for (boundary, bin) in side.iter().enumerate().take(bins - 1) {
                low = add(low, bin);
                let high = sub(total, &low);
                if low[0] < least || high[0] < least {
                    continue;
                }
                let t = welch(&low, &high);
                if t > f64::from(split.statistic) && best.as_ref().is_none_or(|(b, _)| t > *b) {
                    let cut = Cut {
                        attribute: i,
                        boundary: boundary + 1,
                    };
                    best = Some((t, cut));
                }
            }
        }
        Ok(best.map(|(_, cut)| cut))
    }

    /// Cut node `node`'s box at `cut`: the node keeps the lower part, a new node with the
    /// same action takes the upper one. Each part starts from the node's Q plus the mean TD
    /// error of the node's own updates on its side (none: the node's Q), with no split
    /// statistics and, under a falling learning rate, its count started again.
    fn make_cut(&mut self, node: usize, cut: &Cut) -> Result<(), AgentError> {
        let bins = self.state.params.split.bins as usize;
        let mut lower = self.state.network.weights(node, STATE)?;
        let action = self.state.network.weights(node, ACTION)?;
        let q = self.node_q(node)?;
        let i = cut.attribute;
        let side = self
            .state
            .learning_state
            .split_stats
            .get(node)
            .and_then(|s| s.bins.get(i * bins..(i + 1) * bins))
            .unwrap_or(&[]);
        let below = side.iter().take(cut.boundary).fold([0.0; 3], add);
        let above = side.iter().skip(cut.boundary).fold([0.0; 3], add);
        let q_of = |part: [f64; 3]| {
            let correction = if part[0] > 0.0 {
                part[1] / part[0]
            } else {
                0.0
            };
            (q + correction as f32).clamp(0.0, 1.0)
        };
        let (q_low, q_high) = (q_of(below), q_of(above));
        let (low, high) = (lower[2 * i], 1.0 - lower[2 * i + 1]);
        let at = low + (high - low) * cut.boundary as f32 / bins as f32;
        let mut upper = lower.clone();
        upper[2 * i] = at;
        lower[2 * i + 1] = 1.0 - at;
        self.state.network.overwrite(node, STATE, &lower)?;
        self.state
            .network
            .overwrite(node, REWARD, &[q_low, 1.0 - q_low])?;
        let reward = [q_high, 1.0 - q_high];
        self.state
            .network
            .commit(&[Some(&upper), Some(&action), Some(&reward)])?;
        self.note_new_nodes();
        self.reserve_for_nodes();
        let learning = &mut self.state.learning_state;
        if let Some(stats) = learning.split_stats.get_mut(node) {
            *stats = SplitStats::default();
        }
        // Both parts are new cells: their learning rates start again (the new node has no
        // count yet).
        if let Some(count) = learning.rate_counts.get_mut(node) {
            *count = 0;
        }
        if let Some(sign) = learning.td_signs.get_mut(node) {
            *sign = 0;
        }
        self.greedy_cache.valid = false;
        Ok(())
    }
}

/// The bin of `x` among `bins` equal bins of `[low, high]` (the last for `x = high`, the
/// first for an empty side).
fn bin_of(x: f32, low: f32, high: f32, bins: usize) -> usize {
    if high <= low {
        return 0;
    }
    let at = ((x - low) / (high - low) * bins as f32).floor();
    if at.is_nan() || at < 0.0 {
        0
    } else {
        (at as usize).min(bins - 1)
    }
}

fn add(a: [f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn sub(a: [f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// Welch's statistic `|mean_a − mean_b| / sqrt(var_a / n_a + var_b / n_b)` of two counted
/// samples (0 when neither varies).
fn welch(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let (mean_a, var_a) = mean_and_variance(a);
    let (mean_b, var_b) = mean_and_variance(b);
    let spread = (var_a / a[0] + var_b / b[0]).sqrt();
    if spread > 0.0 {
        (mean_a - mean_b).abs() / spread
    } else {
        0.0
    }
}

/// The mean and the unbiased variance of counted values `[n, sum, sum of squares]` (`n` ≥ 2).
fn mean_and_variance(s: &[f64; 3]) -> (f64, f64) {
    let mean = s[1] / s[0];
    if s[0] < 2.0 {
        return (mean, 0.0);
    }
    let variance = ((s[2] / s[0] - mean * mean) * s[0] / (s[0] - 1.0)).max(0.0);
    (mean, variance)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_cover_the_side() {
        assert_eq!(bin_of(0.0, 0.0, 1.0, 8), 0);
        assert_eq!(bin_of(0.124, 0.0, 1.0, 8), 0);
        assert_eq!(bin_of(0.126, 0.0, 1.0, 8), 1);
        assert_eq!(bin_of(1.0, 0.0, 1.0, 8), 7);
        assert_eq!(bin_of(0.75, 0.5, 1.0, 2), 1);
        assert_eq!(bin_of(0.3, 0.5, 0.5, 4), 0);
    }

    #[test]
    fn welch_of_worked_samples() {
        // 1, 2, 3 against 4, 5, 6: means 2 and 5, variances 1, so 3 / sqrt(2 / 3).
        let t = welch(&[3.0, 6.0, 14.0], &[3.0, 15.0, 77.0]);
        assert!((t - 3.0 / (2.0f64 / 3.0).sqrt()).abs() < 1e-9, "{t}");
        assert_eq!(welch(&[2.0, 2.0, 2.0], &[2.0, 4.0, 8.0]), 0.0);
    }

    #[test]
    fn mean_and_variance_of_counts() {
        // 1, 2, 3: mean 2, unbiased variance 1.
        let (mean, variance) = mean_and_variance(&[3.0, 6.0, 14.0]);
        assert!((mean - 2.0).abs() < 1e-12);
        assert!((variance - 1.0).abs() < 1e-12);
    }
}
