//! Per-action evaluation: the best node for every unit vector of a one-hot channel, in one
//! pass over the nodes.

use std::borrow::Cow;

use crate::art::store::{
    BlockView, LANES, add_choice_term_over, any_lane, best_lane, choice_denominators,
    coverage_floors, match_floor, require_floors, scan,
};

use super::query::*;
use super::types::*;

impl FusionArt {
    /// For a channel coded one-hot (e.g. FALCON's actions): present every unit vector `e_a` of
    /// `channel` together with the rest of `input`, in one pass over the nodes, and return the
    /// best qualifying node for each `a` (fixed vigilances, no learning). `input[channel]` is
    /// ignored. With a one-hot `e_a`, `|e_a ∧ w_j| = w_j[a]`, so each extra action costs one
    /// add per node, not another pass.
    pub fn evaluate_one_hot(
        &self,
        input: &Input<'_>,
        channel: usize,
        options: &SearchOptions<'_>,
    ) -> Result<Vec<Option<Winner>>, ArtError> {
        self.evaluate_one_hot_with(input, channel, options, <[Option<Winner>]>::to_vec)
    }

    /// [`FusionArt::evaluate_one_hot`], handing the winners to `read` instead of returning
    /// them, from buffers this thread reuses: no allocation once warm (when
    /// `input[channel]` is already `None`).
    pub fn evaluate_one_hot_with<R>(
        &self,
        input: &Input<'_>,
        channel: usize,
        options: &SearchOptions<'_>,
        read: impl FnOnce(&[Option<Winner>]) -> R,
    ) -> Result<R, ArtError> {
        self.check_channel_index(channel)?;
        let rest = &*without_channel(input, channel);
        self.check_input(rest)?;
        self.check_options(options)?;
        let width = self.params.channels()[channel].width;
        let use_one_hot = options.in_choice.is_none_or(|m| m[channel]);
        let mut q = self.scan_query(rest, options);
        let Query {
            vigilance,
            coverage,
            winners: best,
            terms,
            lane_tests,
            choice_channels,
            ..
        } = &mut *q;
        // `channel` is left out of `rest`, so the choice's channels split around it.
        let (before, after) =
            choice_channels.split_at(choice_channels.partition_point(|c| c.channel < channel));
        let c = &self.params.channels()[channel];
        // |e_a| = 1, so the match of the one-hot channel is w[a] itself.
        let floor = match_floor(1.0, vigilance[channel]);
        let coverage = coverage[channel];
        best.clear();
        best.resize(width, None);
        terms.clear();
        terms.resize(after.len(), [0.0f32; LANES]);
        scan(
            &self.store,
            rest,
            #[inline(always)]
            |view| {
                let ok = qualifying_lanes(view, lane_tests);
                if !any_lane(&ok) {
                    return;
                }
                // Sum in channel order, as the generic choice does: channels before `channel`,
                // then its term, then the channels after it.
                let mut t_before = [0.0f32; LANES];
                add_choice_terms(&mut t_before, view, before);
                // The terms after it are the same for every action: worked out once.
                each_choice_term(terms, view, after);
                // The same norms for every action: their denominators and coverage floors once.
                let norms = &view.norms[channel];
                let denominators = choice_denominators(c.alpha, norms);
                let coverage_floors = coverage_floors(norms, coverage);
                let (gamma, floor) = (c.gamma, floor);
                let first = view.block * LANES;
                for (row, best_a) in view.rows(channel).iter().zip(best.iter_mut()) {
                    let mut t = t_before;
                    if use_one_hot {
                        add_choice_term_over(&mut t, gamma, row, &denominators);
                    }
                    for term in terms.iter() {
                        for l in 0..LANES {
                            t[l] += term[l];
                        }
                    }
                    let mut ok_a = ok;
                    require_floors(&mut ok_a, row, floor, &coverage_floors);
                    if let Some((l, choice)) = best_lane(&t, &ok_a, best_a.map(|b| b.choice)) {
                        *best_a = Some(Winner {
                            node: first + l,
                            choice,
                        });
                    }
                }
            },
        );
        Ok(read(best))
    }
}

/// `input` with `channel` left out (borrowed when it is already `None`).
fn without_channel<'a>(input: &'a Input<'a>, channel: usize) -> Cow<'a, Input<'a>> {
    if input.get(channel).is_some_and(Option::is_some) {
        Cow::Owned(
            input
                .iter()
                .enumerate()
                .map(|(k, x)| if k == channel { None } else { *x })
                .collect(),
        )
    } else {
        Cow::Borrowed(input)
    }
}

/// `terms[i]`: the choice term of `channels[i]` alone, for one block.
#[inline(always)]
fn each_choice_term(terms: &mut [[f32; LANES]], view: &BlockView<'_>, channels: &[ChoiceChannel]) {
    for (term, c) in terms.iter_mut().zip(channels) {
        *term = [0.0; LANES];
        add_choice_terms(term, view, std::slice::from_ref(c));
    }
}
