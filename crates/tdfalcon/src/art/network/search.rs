//! The resonance search of a learning presentation (choice order, resets, match tracking,
//! perfect mismatch), and the same search completing a pass over its first channels.

use std::collections::BinaryHeap;

use crate::art::store::{LANES, SMALL_BLOCKS, SMALL_CHANNELS, SmallOverlaps, meets, scan};

use super::query::*;
use super::types::*;

/// One pass over the nodes for the first channels of a learning presentation (the agent's
/// `(S, a)` pass, whose arg-max is `Q(s, a)`): every node's choice value over those channels
/// and, in a small network, every node's overlaps on them, so that the search completing it
/// ([`FusionArt::search_after_pass`]) neither scans those channels again nor sums a
/// candidate's overlaps again for its vigilance test. Kept by its owner, so a warm pass
/// allocates nothing.
#[derive(Debug, Clone, Default)]
pub(crate) struct PrefixPass {
    /// Per node, the choice value.
    pub(super) choices: Vec<f32>,
    /// `[block][channel][lane]`: the overlaps, when `recorded` (sized at the first pass; a
    /// vector, so that an empty pass, which the agent swaps in while it learns, allocates
    /// nothing).
    pub(super) overlaps: Vec<[[f32; LANES]; SMALL_CHANNELS]>,
    /// Whether `overlaps` holds the present channels' overlaps of every node.
    pub(super) recorded: bool,
    /// The channels present in the pass's input.
    pub(super) present: ChannelSet,
    /// The nodes when the pass was made.
    pub(super) nodes: usize,
}

impl PrefixPass {
    /// Every node's choice value.
    pub(crate) fn choices(&self) -> &[f32] {
        &self.choices
    }

    /// The record of overlaps.
    pub(super) fn record(overlaps: &mut Vec<[[f32; LANES]; SMALL_CHANNELS]>) -> &mut SmallOverlaps {
        overlaps.resize(SMALL_BLOCKS, [[0.0; LANES]; SMALL_CHANNELS]);
        (&mut overlaps[..])
            .try_into()
            .expect("the record holds SMALL_BLOCKS blocks")
    }

    /// Room for the choice values of `nodes` nodes in whole blocks, so that the next pass
    /// allocates nothing.
    pub(crate) fn reserve(&mut self, nodes: usize) {
        let room = nodes.div_ceil(LANES) * LANES;
        self.choices
            .reserve(room.saturating_sub(self.choices.len()));
    }
}

impl FusionArt {
    /// Every present channel on which `node` fails the vigilance or the coverage;
    /// `overlap(k, node, x)` gives `|x ∧ w_node^k|` (summed from the weights, or as a pass
    /// recorded it).
    pub(super) fn failed_channels(
        &self,
        node: usize,
        input: &Input<'_>,
        q: &Query,
        overlap: &impl Fn(usize, usize, &[f32]) -> f32,
    ) -> ChannelSet {
        input
            .iter()
            .enumerate()
            .filter(|(k, x)| {
                x.is_some_and(|x| {
                    let o = overlap(*k, node, x);
                    !meets(o, q.input_norms[*k], q.vigilance[*k])
                        || !meets(o, self.store.norm(*k, node), q.coverage[*k])
                })
            })
            .map(|(k, _)| k)
            .collect()
    }

    /// The resonance search of a learning presentation, without learning: nodes are tried in
    /// decreasing order of `T_j` (ties to the lowest index); a node failing a vigilance (or a
    /// coverage) is reset and, with match tracking, the tracked channel's vigilance raised to
    /// `m + ε`. Ends at the first node that resonates, or with no resonance (a new node would
    /// be committed), reporting a perfect mismatch when one ended it. When the tracked channel
    /// is left out of the input there is nothing to track: a failing node is reset and the
    /// search goes on.
    pub fn search(
        &self,
        input: &Input<'_>,
        options: &SearchOptions<'_>,
    ) -> Result<SearchResult, ArtError> {
        let mut resets = Vec::new();
        let (resonance, perfect_mismatch) =
            self.search_with(input, options, |event| resets.push(event))?;
        Ok(SearchResult {
            resonance,
            perfect_mismatch,
            resets,
        })
    }

    /// [`FusionArt::search`], telling each reset to `on_reset` instead of recording it: with
    /// a warm thread it allocates nothing. Returns the resonance and the perfect mismatch.
    pub fn search_with(
        &self,
        input: &Input<'_>,
        options: &SearchOptions<'_>,
        mut on_reset: impl FnMut(ResetEvent),
    ) -> Result<(Option<Winner>, Option<PerfectMismatch>), ArtError> {
        self.check_input(input)?;
        self.check_options(options)?;
        let mut pooled = self.query(input, options);
        let q = &mut *pooled;
        let mut choices = std::mem::take(&mut q.choices);
        self.all_choices(input, &q.gammas, &mut choices);
        let overlap = |k: usize, j: usize, x: &[f32]| self.store.overlap(k, j, x);
        let outcome = self.search_choices(input, options, q, &choices, &overlap, &mut on_reset);
        q.choices = choices;
        Ok(outcome)
    }

    /// The [`PrefixPass`] of an input whose values the caller has checked (its shape is
    /// checked here): every node's choice value, every present channel in the choice, as
    /// [`FusionArt::choice_values_into`] gives them, and, in a small network, every node's
    /// overlaps.
    pub(crate) fn prefix_pass(
        &self,
        input: &Input<'_>,
        pass: &mut PrefixPass,
    ) -> Result<(), ArtError> {
        self.check_shape(input)?;
        let channels = self.params.channels();
        pass.present = present_channels(input);
        pass.nodes = self.node_count();
        pass.recorded = if channels.len() <= SMALL_TERMS {
            // FALCON's three channels: the choice weights on the stack, not in a pooled query.
            let mut gammas = [0.0f32; SMALL_TERMS];
            for (k, (gamma, c)) in gammas.iter_mut().zip(channels).enumerate() {
                *gamma = choice_weight(c, k, input, None);
            }
            let gammas = &gammas[..channels.len()];
            let record = PrefixPass::record(&mut pass.overlaps);
            self.all_choices_recording(input, gammas, &mut pass.choices, Some(record))
        } else {
            let mut q = PooledQuery::take();
            self.fill_choice_weights(input, None, &mut q.gammas);
            self.all_choices(input, &q.gammas, &mut pass.choices);
            false
        };
        Ok(())
    }

    /// [`FusionArt::search_with`] completing a [`PrefixPass`] of the same input with channels
    /// `prefix..` left out: only the later channels' choice terms are added (in channel
    /// order, so the choice values are the bits a full pass gives), for an input and options
    /// whose values the caller has checked (the shape, and that the pass covers every node
    /// and this input's channels below `prefix`, are checked here). In a small network the
    /// later channels' terms come from the small-network kernel, and a candidate's vigilance
    /// test reads the overlaps the pass and that kernel recorded instead of summing them
    /// again: the same sums, so the bits of [`FusionArt::search`]. The pass's choice values
    /// are used up (they end holding the search's).
    pub(crate) fn search_after_pass(
        &self,
        input: &Input<'_>,
        options: &SearchOptions<'_>,
        prefix: usize,
        pass: &mut PrefixPass,
        mut on_reset: impl FnMut(ResetEvent),
    ) -> Result<(Option<Winner>, Option<PerfectMismatch>), ArtError> {
        self.check_prefix(input, prefix, pass.choices.len())?;
        if pass.nodes != self.node_count() || pass.present != present_channels(&input[..prefix]) {
            return Err(ArtError::Data(
                "the prefix pass was made for another input or network than the search's"
                    .to_string(),
            ));
        }
        let mut pooled = self.query(input, options);
        let q = &mut *pooled;
        let channels = self.params.channels();
        let PrefixPass {
            choices,
            overlaps,
            recorded,
            ..
        } = pass;
        if *recorded {
            // The later channels (present even when out of the choice, to record their
            // overlaps) through the small-network kernel, on whole blocks.
            let mut later: [Option<&[f32]>; SMALL_TERMS] = [None; SMALL_TERMS];
            let mut terms = [(0.0f32, 0.0f32); SMALL_TERMS];
            for k in prefix..channels.len() {
                later[k] = input[k];
                terms[k] = (q.gammas[k], channels[k].alpha);
            }
            let n = choices.len();
            choices.resize(self.store.blocks() * LANES, 0.0);
            let blocks = choices.as_chunks_mut::<LANES>().0;
            let m = channels.len();
            let record = PrefixPass::record(overlaps);
            *recorded = self
                .store
                .small_choices(&later[..m], &terms[..m], blocks, Some(record));
            choices.truncate(n);
        }
        if *recorded {
            let overlap = |k: usize, j: usize, _: &[f32]| overlaps[j / LANES][k][j % LANES];
            Ok(self.search_choices(input, options, q, choices, &overlap, &mut on_reset))
        } else {
            self.add_later_terms(input, prefix, q, choices);
            let overlap = |k: usize, j: usize, x: &[f32]| self.store.overlap(k, j, x);
            Ok(self.search_choices(input, options, q, choices, &overlap, &mut on_reset))
        }
    }

    /// The prefix and the number of prefix choice values suit this network and input.
    pub(super) fn check_prefix(
        &self,
        input: &Input<'_>,
        prefix: usize,
        values: usize,
    ) -> Result<(), ArtError> {
        self.check_shape(input)?;
        if prefix > self.channel_count() {
            return Err(ArtError::Data(format!(
                "a prefix of {prefix} channels for {} channels",
                self.channel_count()
            )));
        }
        if values != self.node_count() {
            return Err(ArtError::Data(format!(
                "{values} prefix choice values for {} nodes",
                self.node_count()
            )));
        }
        Ok(())
    }

    /// Add the choice terms of channels `prefix..` to `choices`, in channel order.
    pub(super) fn add_later_terms(
        &self,
        input: &Input<'_>,
        prefix: usize,
        q: &Query,
        choices: &mut [f32],
    ) {
        let channels = self.params.channels();
        for (k, x) in input.iter().enumerate().skip(prefix) {
            let (Some(x), gamma) = (x, q.gammas[k]) else {
                continue;
            };
            if gamma == 0.0 {
                continue;
            }
            self.store
                .add_choice_terms(k, x, gamma, channels[k].alpha, choices);
        }
    }

    /// The search proper over complete choice values, with the options' match tracking;
    /// `overlap` as [`FusionArt::failed_channels`] takes it.
    fn search_choices(
        &self,
        input: &Input<'_>,
        options: &SearchOptions<'_>,
        q: &mut Query,
        choices: &[f32],
        overlap: &impl Fn(usize, usize, &[f32]) -> f32,
        on_reset: &mut impl FnMut(ResetEvent),
    ) -> (Option<Winner>, Option<PerfectMismatch>) {
        let tracked = self.params.tracked_channel();
        let tracked_input = match options.match_tracking {
            MatchTracking::On => input[tracked],
            MatchTracking::Off => None,
        };
        let epsilon = self.params.match_tracking_epsilon();
        // The first candidate usually resonates, so build the heap only after a reset.
        let Some((first, first_t)) = arg_max_of(choices) else {
            return (None, None);
        };
        let mut heap: Option<BinaryHeap<Candidate>> = None;
        let mut next = Some((first_t, first));
        let mut outcome = (None, None);
        while let Some((choice, node)) = next {
            let failed = self.failed_channels(node, input, q, overlap);
            if failed.is_empty() {
                outcome.0 = Some(Winner { node, choice });
                break;
            }
            let mut perfect = false;
            if let Some(x) = tracked_input {
                let m = match_value(overlap(tracked, node, x), q.input_norms[tracked]);
                perfect = m >= 1.0;
                if !perfect {
                    q.vigilance[tracked] = q.vigilance[tracked].max(m + epsilon);
                }
            }
            on_reset(ResetEvent {
                node,
                failed,
                vigilance: q.vigilance[tracked],
            });
            if perfect {
                outcome.1 = Some(PerfectMismatch { node, failed });
                break;
            }
            if q.vigilance[tracked] > 1.0 {
                break;
            }
            let heap = heap.get_or_insert_with(|| {
                // Every candidate has its own index, so the order of the pops is the same
                // however the heap is built (here in the buffer of the last search).
                let mut buffer = std::mem::take(&mut q.heap);
                buffer.clear();
                buffer.extend(
                    choices
                        .iter()
                        .enumerate()
                        .filter(|&(j, _)| j != first)
                        .map(|(j, &t)| Candidate::new(t, j)),
                );
                BinaryHeap::from(buffer)
            });
            next = heap.pop().map(|c| {
                let node = c.node();
                (choices[node], node)
            });
        }
        if let Some(heap) = heap {
            q.heap = heap.into_vec();
        }
        outcome
    }

    /// [`FusionArt::search`] without the trace: the same resonance and perfect mismatch, with
    /// `resets` left empty.
    ///
    /// When the tracked channel is present, match tracking is on and its vigilance starts at 1
    /// (rule insertion), match tracking can only raise it above 1, which ends the search; so
    /// whether a node ends the search (it resonates, is a perfect mismatch, or lifts the
    /// vigilance above 1) depends on that node alone, and one vectorised scan finds the first
    /// such node in the search's order. Walking the nodes one by one instead made inserting n
    /// rules cost O(n² log n). Every other case goes through [`FusionArt::search`].
    pub fn search_untraced(
        &self,
        input: &Input<'_>,
        options: &SearchOptions<'_>,
    ) -> Result<SearchResult, ArtError> {
        self.check_input(input)?;
        self.check_options(options)?;
        let q = self.scan_query(input, options);
        let tracked = self.params.tracked_channel();
        if q.vigilance[tracked] < 1.0
            || input[tracked].is_none()
            || options.match_tracking == MatchTracking::Off
        {
            let mut result = self.search(input, options)?;
            result.resets.clear();
            return Ok(result);
        }
        let epsilon = self.params.match_tracking_epsilon();
        let n = self.node_count();
        let channels = self.params.channels();
        let mut choices = Vec::with_capacity(n.div_ceil(LANES) * LANES);
        let mut ends = Vec::with_capacity(n.div_ceil(LANES) * LANES);
        scan(
            &self.store,
            input,
            #[inline(always)]
            |view| {
                let t = block_choices(channels, &q.gammas, view);
                let ok = qualifying_lanes(view, &q.lane_tests);
                // Per lane, without branches (so the lanes vectorise): the tracked match,
                // then whether the node ends the search.
                let mut lane_ends = [false; LANES];
                for ((end, &lane_ok), &o) in
                    lane_ends.iter_mut().zip(&ok).zip(&view.overlaps[tracked])
                {
                    let m = match_value(o, q.input_norms[tracked]);
                    *end =
                        (lane_ok != 0) | (m >= 1.0) | (q.vigilance[tracked].max(m + epsilon) > 1.0);
                }
                ends.extend_from_slice(&lane_ends);
                choices.extend_from_slice(&t);
            },
        );
        choices.truncate(n);
        ends.truncate(n);
        let mut result = SearchResult {
            resonance: None,
            perfect_mismatch: None,
            resets: Vec::new(),
        };
        // The search's order: its first candidate, then the heap's order.
        let Some((first, _)) = arg_max(choices.iter().copied().enumerate()) else {
            return Ok(result);
        };
        let end = if ends[first] {
            Some(first)
        } else {
            (0..n)
                .filter(|&j| j != first && ends[j])
                .max_by_key(|&j| Candidate::new(choices[j], j))
        };
        let Some(node) = end else {
            return Ok(result);
        };
        let failed = self.failed_channels(node, input, &q, &|k, j, x| self.store.overlap(k, j, x));
        if failed.is_empty() {
            result.resonance = Some(Winner {
                node,
                choice: choices[node],
            });
        } else if let Some(x) = input[tracked]
            && match_value(self.store.overlap(tracked, node, x), q.input_norms[tracked]) >= 1.0
        {
            result.perfect_mismatch = Some(PerfectMismatch { node, failed });
        }
        Ok(result)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::art::params::{ChannelParams, FusionArtParams};
    use crate::art::store::tests::vector;
    use rand::{RngExt, SeedableRng};
    use rand_pcg::Pcg64Mcg;

    /// The vector arg-max gives the scalar one's index and value bits: ties (among them −0
    /// and +0), values on a coarse grid so that ties are common, NaN anywhere, every length
    /// from empty to a few blocks and a partial one.
    #[test]
    fn arg_max_of_is_arg_max() {
        let mut rng = Pcg64Mcg::seed_from_u64(22);
        for len in 0..60 {
            for round in 0..40 {
                let mut v: Vec<f32> = (0..len)
                    .map(|_| match rng.random_range(0..6) {
                        0 => 0.0,
                        1 => -0.0,
                        2 => rng.random_range(0..4) as f32 / 4.0,
                        _ => rng.random(),
                    })
                    .collect();
                if round % 8 == 7 && len > 0 {
                    v[rng.random_range(0..len)] = f32::NAN;
                }
                let bits = |r: Option<(usize, f32)>| r.map(|(j, t)| (j, t.to_bits()));
                assert_eq!(
                    bits(arg_max_of(&v)),
                    bits(arg_max(v.iter().copied().enumerate())),
                    "{v:?}"
                );
            }
        }
    }

    /// The agent's learning search (an `(S, a)` pass, then the search completing it with the
    /// reward) against the plain search of `(S, a, R)`, bit for bit, from 1 node to past
    /// one group (where the pass records no overlaps), with vigilances high enough for
    /// resets and match tracking, and the reward in and out of the choice.
    #[test]
    fn a_search_after_a_pass_is_the_plain_search() {
        let mut rng = Pcg64Mcg::seed_from_u64(21);
        let widths = [18, 5, 2];
        for nodes in [1, 7, 9, 31, 64, 65, 130] {
            for (vigilance, reward_in_choice) in [(0.2, true), (0.7, true), (0.9, false)] {
                let mut p = FusionArtParams::new();
                for (k, &w) in widths.iter().enumerate() {
                    p = p.channel(
                        ChannelParams::new(w)
                            .alpha([0.1, 0.001, 0.01][k])
                            .gamma(1.0 / 3.0)
                            .vigilance(vigilance),
                    );
                }
                let mut net = FusionArt::new(p.check().unwrap());
                for _ in 0..nodes {
                    let w: Vec<Vec<f32>> = widths.iter().map(|&n| vector(n, &mut rng)).collect();
                    net.commit(&[Some(&w[0][..]), Some(&w[1][..]), Some(&w[2][..])])
                        .unwrap();
                }
                let mut pass = PrefixPass::default();
                for _ in 0..8 {
                    let s = vector(18, &mut rng);
                    let mut a = [0.0f32; 5];
                    a[rng.random_range(0..5)] = 1.0;
                    let q: f32 = rng.random();
                    let r = [q, 1.0 - q];
                    let input = [Some(&s[..]), Some(&a[..]), Some(&r[..])];
                    let in_choice = [true, true, reward_in_choice];
                    let options = SearchOptions {
                        in_choice: Some(&in_choice),
                        ..SearchOptions::default()
                    };
                    let plain = net.search_with(&input, &options, |_| {}).unwrap();
                    net.prefix_pass(&[Some(&s[..]), Some(&a[..]), None], &mut pass)
                        .unwrap();
                    let completed = net
                        .search_after_pass(&input, &options, 2, &mut pass, |_| {})
                        .unwrap();
                    let bits = |(w, pm): (Option<Winner>, Option<PerfectMismatch>)| {
                        (w.map(|w| (w.node, w.choice.to_bits())), pm)
                    };
                    assert_eq!(bits(completed), bits(plain), "{nodes} nodes, ρ {vigilance}");
                }
                // A pass of another input is refused, not misread.
                let s = vector(18, &mut rng);
                let r = [0.5, 0.5];
                net.prefix_pass(&[Some(&s[..]), None, None], &mut pass)
                    .unwrap();
                let a = [1.0, 0.0, 0.0, 0.0, 0.0];
                let input = [Some(&s[..]), Some(&a[..]), Some(&r[..])];
                assert!(matches!(
                    net.search_after_pass(&input, &SearchOptions::default(), 2, &mut pass, |_| {}),
                    Err(ArtError::Data(_))
                ));
            }
        }
    }

    /// One node's choice value, match value and overlap give the bits of the queries over
    /// every node (`choice_values`, `match_values`) and of the plain sums, with channels
    /// absent, left out of the choice, and networks from one node to past one group (where
    /// the whole-network pass takes the sparse kernel).
    #[test]
    fn one_node_s_values_are_the_whole_network_s() {
        let mut rng = Pcg64Mcg::seed_from_u64(23);
        let widths = [18, 5, 2];
        for nodes in [1, 9, 64, 65, 130] {
            let mut p = FusionArtParams::new();
            for (k, &w) in widths.iter().enumerate() {
                p = p.channel(
                    ChannelParams::new(w)
                        .alpha([0.1, 0.001, 0.01][k])
                        .gamma(1.0 / 3.0),
                );
            }
            let mut net = FusionArt::new(p.check().unwrap());
            for _ in 0..nodes {
                let w: Vec<Vec<f32>> = widths.iter().map(|&n| vector(n, &mut rng)).collect();
                net.commit(&[Some(&w[0][..]), Some(&w[1][..]), Some(&w[2][..])])
                    .unwrap();
            }
            for round in 0..6 {
                let x: Vec<Vec<f32>> = widths.iter().map(|&n| vector(n, &mut rng)).collect();
                let mut input = [Some(&x[0][..]), Some(&x[1][..]), Some(&x[2][..])];
                if round % 3 == 1 {
                    input[2] = None;
                }
                let choices = net.choice_values(&input).unwrap();
                let in_choice = [true, round % 2 == 0, false];
                let gammas = net.choice_weights(&input, Some(&in_choice));
                let mut partial = Vec::new();
                net.all_choices(&input, &gammas, &mut partial);
                for node in 0..nodes {
                    let one = net.node_choice(node, &input, None).unwrap();
                    assert_eq!(one.to_bits(), choices[node].to_bits(), "node {node}");
                    let one = net.node_choice(node, &input, Some(&in_choice)).unwrap();
                    assert_eq!(one.to_bits(), partial[node].to_bits(), "node {node}");
                    let matches = net.match_values(node, &input).unwrap();
                    for (k, x) in input.iter().enumerate() {
                        let Some(x) = x else { continue };
                        let m = net.channel_match(node, k, x).unwrap();
                        assert_eq!(Some(m.to_bits()), matches[k].map(f32::to_bits));
                        let w = net.weights(node, k).unwrap();
                        let (overlap, norm) = net.overlap_and_norm(node, k, x).unwrap();
                        let sum: f32 = w.iter().sum();
                        let plain: f32 = x.iter().zip(&w).map(|(x, w)| x.min(*w)).sum();
                        assert_eq!(
                            (overlap.to_bits(), norm.to_bits()),
                            (plain.to_bits(), sum.to_bits())
                        );
                    }
                }
                assert!(net.node_choice(nodes, &input, None).is_err());
            }
        }
    }
}
