//! Learning: template learning of a node, committing a node, and a whole presentation
//! (search, then learn or commit).

use crate::art::store::LANES;

use super::query::*;
use super::types::*;

impl FusionArt {
    pub(super) fn check_learning_input(&self, input: &Input<'_>) -> Result<(), ArtError> {
        self.check_input(input)?;
        if input.iter().all(Option::is_none) {
            return Err(ArtError::NoChannelPresent);
        }
        Ok(())
    }

    /// Template learning (equation 6 of docs/concepts/fusion-art.md §1): `w ← (1 − β) w + β (x ∧ w)` on every present
    /// channel. A weight that would become subnormal (below `f32::MIN_POSITIVE`, left by slow
    /// learning shrinking a weight towards 0 step after step) is set to 0, so the network never
    /// holds subnormal weights: they are slow on x86 and unreadable as rules.
    pub fn learn(&mut self, node: usize, input: &Input<'_>) -> Result<(), ArtError> {
        self.learn_at_rate(node, input, None)
    }

    /// [`FusionArt::learn`] with channel `rate.0` learning at β = `rate.1` instead of its own
    /// (the agent's separate learning rate for rule nodes' state templates).
    pub fn learn_at_rate(
        &mut self,
        node: usize,
        input: &Input<'_>,
        rate: Option<(usize, f32)>,
    ) -> Result<(), ArtError> {
        self.check_learning_input(input)?;
        self.learn_at_rate_of_checked_values(node, input, rate)
    }

    /// [`FusionArt::learn_at_rate`] of an input whose values the caller has checked (the
    /// shape, the node and the rate are checked here).
    pub(crate) fn learn_at_rate_of_checked_values(
        &mut self,
        node: usize,
        input: &Input<'_>,
        rate: Option<(usize, f32)>,
    ) -> Result<(), ArtError> {
        self.check_shape(input)?;
        self.check_node(node)?;
        if let Some((channel, beta)) = rate
            && (channel >= self.channel_count() || !(0.0..=1.0).contains(&beta))
        {
            return Err(ArtError::Data(format!(
                "learning rate {beta} for channel {channel}: needs a channel below {} and a rate in [0, 1]",
                self.channel_count()
            )));
        }
        for (k, x) in input.iter().enumerate() {
            if let Some(x) = x {
                let beta = match rate {
                    Some((channel, beta)) if channel == k => beta,
                    _ => self.params.channels()[k].beta,
                };
                self.store.learn_template(k, node, x, beta);
            }
        }
        Ok(())
    }

    /// Commit a new node with `w = x` (one fast-learning step from an all-ones uncommitted
    /// node); channels left out of the input stay all ones (at least one must be present).
    /// Returns its index.
    pub fn commit(&mut self, input: &Input<'_>) -> Result<usize, ArtError> {
        self.check_learning_input(input)?;
        let node = self.store.push_or_ones(input);
        // Make room for the new size in this thread's query buffers now, so that the queries
        // and searches that follow allocate nothing.
        let mut q = PooledQuery::take();
        let room = self.store.blocks() * LANES;
        let (choices, heap) = (q.choices.len(), q.heap.len());
        q.choices.reserve(room.saturating_sub(choices));
        q.heap.reserve(room.saturating_sub(heap));
        // Past the size of one group, scans take the path with per-thread buffers.
        self.store.reserve_scan_buffers();
        Ok(node)
    }

    /// Replace a node's template on one channel (used by the perfect-mismatch options and by
    /// direct reward learning).
    pub fn overwrite(
        &mut self,
        node: usize,
        channel: usize,
        weights: &[f32],
    ) -> Result<(), ArtError> {
        self.check_node(node)?;
        self.check_channel(channel, weights)?;
        self.store.set(channel, node, weights);
        Ok(())
    }

    /// [`FusionArt::present`] through [`FusionArt::search_untraced`]: the same learning, no
    /// reset trace (fast at vigilance 1, as rule insertion presents).
    pub fn present_untraced(
        &mut self,
        input: &Input<'_>,
        options: &SearchOptions<'_>,
    ) -> Result<Presentation, ArtError> {
        self.check_learning_input(input)?;
        let search = self.search_untraced(input, options)?;
        self.learn_or_commit(input, search)
    }

    pub(super) fn learn_or_commit(
        &mut self,
        input: &Input<'_>,
        search: SearchResult,
    ) -> Result<Presentation, ArtError> {
        let (node, committed) = match search.resonance {
            Some(w) => {
                self.learn(w.node, input)?;
                (w.node, false)
            }
            None => (self.commit(input)?, true),
        };
        Ok(Presentation {
            node,
            committed,
            search,
        })
    }

    /// A whole learning presentation, read literally: search; learn in the resonating node, or
    /// commit a new one when nothing resonates (also after a perfect mismatch, which is
    /// reported so callers can react).
    pub fn present(
        &mut self,
        input: &Input<'_>,
        options: &SearchOptions<'_>,
    ) -> Result<Presentation, ArtError> {
        self.check_learning_input(input)?;
        let search = self.search(input, options)?;
        self.learn_or_commit(input, search)
    }
}
