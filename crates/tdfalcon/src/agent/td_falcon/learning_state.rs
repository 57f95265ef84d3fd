//! What TD learning carries from step to step besides the network: the per-node counts of
//! `td.learning_rate_schedule`, the running episode's eligibility traces (`td.trace_decay`)
//! and the TD errors state splitting counts (`split`). Saved with the agent, so a loaded
//! agent learns on as it would have.

use serde::{Deserialize, Serialize};

use crate::agent::params::LearningRateSchedule;

/// The trace below which a node leaves the eligibility traces (`td.trace_decay`): a bound on
/// their length, `ln(TRACE_CUTOFF) / ln(γλ)` nodes.
pub(crate) const TRACE_CUTOFF: f32 = 0.01;

/// The most nodes the eligibility traces hold (the oldest leaves first): the bound when
/// `γλ` is 1 or so near it that the cutoff takes longer.
pub(crate) const TRACE_LIMIT: usize = 1024;

/// The learning-rate counts and eligibility traces of an agent.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearningState {
    /// Per node, the count its learning rate falls with: its TD updates (`visits`) or the
    /// sign changes of its TD error (`sign-changes`); empty under `constant`.
    #[serde(default)]
    pub(crate) rate_counts: Vec<u64>,
    /// Per node, the sign of its last nonzero TD error (−1, 0 before any, 1), kept under
    /// `sign-changes` only.
    #[serde(default)]
    pub(crate) td_signs: Vec<i8>,
    /// The running episode's earlier nodes, each with its trace in (0, 1], oldest first;
    /// empty between episodes.
    #[serde(default)]
    pub(crate) traces: Vec<(usize, f32)>,
    /// Per node, the TD errors state splitting counts (`split`); empty with splitting off.
    #[serde(default)]
    pub(crate) split_stats: Vec<SplitStats>,
}

/// A node's TD errors for state splitting, counted since its box last changed.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SplitStats {
    /// TD updates since its cuts were last tested.
    pub(crate) since_test: u32,
    /// Per attribute, then per bin of the box's side: the count, the sum and the sum of
    /// squares of the TD errors (empty before the node's first update).
    pub(crate) bins: Vec<[f64; 3]>,
}

/// The learning state of agent file format versions 4 to 7, which had no split statistics.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct LearningStateV7 {
    #[serde(default)]
    rate_counts: Vec<u64>,
    #[serde(default)]
    td_signs: Vec<i8>,
    #[serde(default)]
    traces: Vec<(usize, f32)>,
}

impl From<LearningStateV7> for LearningState {
    fn from(s: LearningStateV7) -> Self {
        Self {
            rate_counts: s.rate_counts,
            td_signs: s.td_signs,
            traces: s.traces,
            split_stats: Vec::new(),
        }
    }
}

impl LearningState {
    /// Node `node`'s count (0 when it has none).
    pub(crate) fn rate_count(&self, node: usize) -> u64 {
        self.rate_counts.get(node).copied().unwrap_or(0)
    }

    /// Count an update of `node` whose TD error was `td_error` under `schedule`.
    pub(crate) fn count_update(
        &mut self,
        schedule: LearningRateSchedule,
        node: usize,
        td_error: f32,
    ) {
        if schedule == LearningRateSchedule::Constant {
            return;
        }
        if self.rate_counts.len() <= node {
            self.rate_counts.resize(node + 1, 0);
        }
        if schedule == LearningRateSchedule::Visits {
            self.rate_counts[node] += 1;
            return;
        }
        if self.td_signs.len() <= node {
            self.td_signs.resize(node + 1, 0);
        }
        let sign = if td_error > 0.0 {
            1
        } else if td_error < 0.0 {
            -1
        } else {
            return;
        };
        if self.td_signs[node] == -sign {
            self.rate_counts[node] += 1;
        }
        self.td_signs[node] = sign;
    }

    /// Room for the counts of `nodes` nodes under `schedule`, so that a warm step allocates
    /// nothing.
    pub(crate) fn reserve(&mut self, schedule: LearningRateSchedule, nodes: usize) {
        if schedule != LearningRateSchedule::Constant {
            self.rate_counts
                .reserve(nodes.saturating_sub(self.rate_counts.len()));
            self.td_signs
                .reserve(nodes.saturating_sub(self.td_signs.len()));
        }
    }

    /// Whether the split statistics fit states of `attributes` numeric attributes cut into
    /// `bins` bins: each node's empty or one entry per attribute and bin, with whole counts
    /// and finite sums.
    pub(crate) fn check_split(&self, attributes: usize, bins: usize) -> Result<(), String> {
        for (node, stats) in self.split_stats.iter().enumerate() {
            if !stats.bins.is_empty() && stats.bins.len() != attributes * bins {
                return Err(format!(
                    "node {node}'s split statistics have {} bins; {attributes} attributes of {bins} bins need {}",
                    stats.bins.len(),
                    attributes * bins
                ));
            }
            let bad = stats.bins.iter().any(|[n, sum, squares]| {
                !(n.is_finite()
                    && *n >= 0.0
                    && n.fract() == 0.0
                    && sum.is_finite()
                    && squares.is_finite()
                    && *squares >= 0.0)
            });
            if bad {
                return Err(format!(
                    "node {node}'s split statistics hold a count that is not a whole number at least 0, or a sum that is not finite"
                ));
            }
        }
        Ok(())
    }

    /// Whether the state fits a network of `nodes` nodes: at most one count and sign per
    /// node, counts below `limit`, signs −1, 0 or 1, traces at existing nodes and in (0, 1].
    pub(crate) fn check(&self, nodes: usize, limit: u64) -> Result<(), String> {
        for (what, len) in [
            ("learning-rate counts", self.rate_counts.len()),
            ("TD error signs", self.td_signs.len()),
            ("split statistics", self.split_stats.len()),
        ] {
            if len > nodes {
                return Err(format!(
                    "{len} {what} for {nodes} nodes (at most one per node)"
                ));
            }
        }
        if let Some((j, count)) = self
            .rate_counts
            .iter()
            .enumerate()
            .find(|(_, c)| **c >= limit)
        {
            return Err(format!(
                "node {j}'s learning-rate count {count} is out of range (at most 2^62)"
            ));
        }
        if let Some(sign) = self.td_signs.iter().find(|s| !(-1..=1).contains(*s)) {
            return Err(format!(
                "a TD error sign (`td_signs`) is {sign}; signs are -1, 0 or 1"
            ));
        }
        if let Some((node, trace)) = self
            .traces
            .iter()
            .find(|(node, trace)| *node >= nodes || !(*trace > 0.0 && *trace <= 1.0))
        {
            return Err(format!(
                "an eligibility trace ({trace} at node {node}) needs a node of the network's {nodes} and a trace in (0, 1]"
            ));
        }
        Ok(())
    }
}

/// How many nodes the traces hold at most with decay `γλ` per step.
pub(crate) fn trace_bound(decay: f32) -> usize {
    if decay <= 0.0 {
        return 1;
    }
    let steps = (TRACE_CUTOFF.ln() / decay.ln()).ceil();
    if steps.is_finite() && steps >= 0.0 {
        (steps as usize + 1).min(TRACE_LIMIT)
    } else {
        TRACE_LIMIT
    }
}
