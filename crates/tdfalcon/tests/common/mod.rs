//! A plain scalar fusion ART, written straight from docs/concepts/fusion-art.md §1 with `Vec<Vec<f32>>` weights, to
//! check the blocked fast path against (same summation order, so results must be identical).
#![allow(dead_code)]

/// One node: weights per channel.
pub type Node = Vec<Vec<f32>>;

/// Reference parameters per channel: (alpha, gamma, vigilance).
pub struct Reference {
    pub alpha: Vec<f32>,
    pub gamma: Vec<f32>,
    pub nodes: Vec<Node>,
}

fn overlap(x: &[f32], w: &[f32]) -> f32 {
    let mut acc = 0.0f32;
    for (a, b) in x.iter().zip(w) {
        acc += if *a < *b { *a } else { *b };
    }
    acc
}

fn norm(w: &[f32]) -> f32 {
    let mut acc = 0.0f32;
    for v in w {
        acc += v;
    }
    acc
}

/// What [`Reference::search`] found: the resonating node, the perfect mismatch `(node, every
/// failed channel)` and the tracked vigilance after each reset.
pub type SearchTrace = (Option<usize>, Option<(usize, Vec<usize>)>, Vec<f32>);

impl Reference {
    /// Choice value of node j; `gammas[k] == 0` leaves channel k out.
    pub fn choice(&self, j: usize, input: &[Option<Vec<f32>>], gammas: &[f32]) -> f32 {
        let mut t = 0.0f32;
        for (k, x) in input.iter().enumerate() {
            if let Some(x) = x
                && gammas[k] != 0.0
            {
                let w = &self.nodes[j][k];
                t += gammas[k] * overlap(x, w) / (self.alpha[k] + norm(w));
            }
        }
        t
    }

    pub fn matches(&self, j: usize, input: &[Option<Vec<f32>>]) -> Vec<Option<f32>> {
        input
            .iter()
            .enumerate()
            .map(|(k, x)| {
                x.as_ref().map(|x| {
                    let n = norm(x);
                    if n == 0.0 {
                        1.0
                    } else {
                        overlap(x, &self.nodes[j][k]) / n
                    }
                })
            })
            .collect()
    }

    /// The vigilance test `m ≥ ρ`, written as `|x ∧ w| ≥ ρ·|x|` (the network's definition,
    /// which needs no division and makes `|x| = 0` pass).
    fn meets(&self, j: usize, k: usize, x: &[f32], rho: f32) -> bool {
        overlap(x, &self.nodes[j][k]) >= rho * norm(x)
    }

    fn passes(&self, j: usize, input: &[Option<Vec<f32>>], vigilance: &[f32]) -> bool {
        input
            .iter()
            .enumerate()
            .all(|(k, x)| x.as_ref().is_none_or(|x| self.meets(j, k, x, vigilance[k])))
    }

    /// Coverage `|x ∧ w| / |w|` of node j per present channel (1 when `|w| = 0`).
    pub fn covers(&self, j: usize, input: &[Option<Vec<f32>>], coverage: &[f32]) -> bool {
        input.iter().enumerate().all(|(k, x)| {
            x.as_ref().is_none_or(|x| {
                let w = &self.nodes[j][k];
                let n = norm(w);
                overlap(x, w) >= coverage[k] * n
            })
        })
    }

    /// Best node meeting fixed vigilances: (node, choice).
    pub fn best_match(
        &self,
        input: &[Option<Vec<f32>>],
        gammas: &[f32],
        vigilance: &[f32],
        coverage: &[f32],
    ) -> Option<(usize, f32)> {
        let mut best: Option<(usize, f32)> = None;
        for j in 0..self.nodes.len() {
            if self.passes(j, input, vigilance) && self.covers(j, input, coverage) {
                let t = self.choice(j, input, gammas);
                if best.is_none_or(|(_, bt)| t > bt) {
                    best = Some((j, t));
                }
            }
        }
        best
    }

    /// Resonance search with match tracking on `tracked`: (resonating node, perfect mismatch
    /// (node, channel), vigilances after each reset).
    /// The resonance search read literally: nodes by decreasing choice; a node failing any
    /// present channel is reset; with `tracking` and the tracked channel present, its
    /// vigilance rises to `m + ε` and `m = 1` ends the search as a perfect mismatch. Returns
    /// the resonating node, the perfect mismatch `(node, every failed channel)`, and the
    /// tracked vigilance after each reset.
    #[allow(clippy::too_many_arguments)]
    pub fn search(
        &self,
        input: &[Option<Vec<f32>>],
        gammas: &[f32],
        baseline: &[f32],
        tracked: usize,
        epsilon: f32,
        tracking: bool,
    ) -> SearchTrace {
        let mut order: Vec<(usize, f32)> = (0..self.nodes.len())
            .map(|j| (j, self.choice(j, input, gammas)))
            .collect();
        order.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        let mut rho = baseline.to_vec();
        let mut trace = Vec::new();
        for (j, _) in order {
            let m = self.matches(j, input);
            let failed: Vec<usize> = (0..m.len())
                .filter(|&k| {
                    input[k]
                        .as_ref()
                        .is_some_and(|x| !self.meets(j, k, x, rho[k]))
                })
                .collect();
            if failed.is_empty() {
                return (Some(j), None, trace);
            }
            if let (true, Some(mt)) = (tracking, m[tracked]) {
                if mt >= 1.0 {
                    trace.push(rho[tracked]);
                    return (None, Some((j, failed)), trace);
                }
                rho[tracked] = rho[tracked].max(mt + epsilon);
            }
            trace.push(rho[tracked]);
            if rho[tracked] > 1.0 {
                return (None, None, trace);
            }
        }
        (None, None, trace)
    }
}
