//! Property tests of fusion ART, and the fast path against the scalar reference in `common`.

mod common;

use common::Reference;
use proptest::prelude::*;
use tdfalcon::art::{ChannelParams, FusionArt, FusionArtParams, MatchTracking, SearchOptions};

/// A random network description: widths, per-channel (alpha, beta, vigilance), nodes.
#[derive(Debug, Clone)]
struct Case {
    widths: Vec<usize>,
    alpha: Vec<f32>,
    beta: Vec<f32>,
    vigilance: Vec<f32>,
    coverage: Vec<f32>,
    nodes: Vec<Vec<Vec<f32>>>,
    inputs: Vec<Vec<Vec<f32>>>,
}

/// Values on a coarse grid, so that ties and exact matches happen often.
fn unit() -> impl Strategy<Value = f32> {
    prop_oneof![(0u8..=4).prop_map(|v| v as f32 / 4.0), 0.0f32..=1.0]
}

fn vector(width: usize) -> BoxedStrategy<Vec<f32>> {
    proptest::collection::vec(unit(), width).boxed()
}

fn case(max_nodes: usize) -> impl Strategy<Value = Case> {
    sized_case(0..max_nodes)
}

/// Networks of a number of nodes in `nodes`.
fn sized_case(nodes: std::ops::Range<usize>) -> impl Strategy<Value = Case> {
    proptest::collection::vec(1usize..6, 1..4).prop_flat_map(move |widths| {
        let k = widths.len();
        let node = widths.iter().map(|&w| vector(w)).collect::<Vec<_>>();
        (
            Just(widths),
            proptest::collection::vec(0.001f32..1.0, k),
            proptest::collection::vec(prop_oneof![Just(1.0f32), 0.0f32..=1.0], k),
            proptest::collection::vec(unit(), k),
            proptest::collection::vec(prop_oneof![Just(0.0f32), unit()], k),
            proptest::collection::vec(node.clone(), nodes.clone()),
            proptest::collection::vec(node, 1..8),
        )
            .prop_map(
                |(widths, alpha, beta, vigilance, coverage, nodes, inputs)| Case {
                    widths,
                    alpha,
                    beta,
                    vigilance,
                    coverage,
                    nodes,
                    inputs,
                },
            )
    })
}

impl Case {
    fn gamma(&self) -> Vec<f32> {
        let k = self.widths.len();
        let mut g = vec![1.0 / k as f32; k];
        let rest: f32 = g[1..].iter().sum();
        g[0] = 1.0 - rest;
        g
    }

    fn network(&self) -> FusionArt {
        let mut p = FusionArtParams::new();
        for (k, &w) in self.widths.iter().enumerate() {
            p = p.channel(
                ChannelParams::new(w)
                    .alpha(self.alpha[k])
                    .beta(self.beta[k])
                    .gamma(self.gamma()[k])
                    .vigilance(self.vigilance[k]),
            );
        }
        let mut net = FusionArt::new(p.check().unwrap());
        for n in &self.nodes {
            let input: Vec<Option<&[f32]>> = n.iter().map(|w| Some(&w[..])).collect();
            net.commit(&input).unwrap();
        }
        net
    }

    fn reference(&self) -> Reference {
        Reference {
            alpha: self.alpha.clone(),
            gamma: self.gamma(),
            nodes: self.nodes.clone(),
        }
    }
}

fn as_input(x: &[Vec<f32>]) -> Vec<Option<&[f32]>> {
    x.iter().map(|v| Some(&v[..])).collect()
}

fn as_ref_input(x: &[Vec<f32>]) -> Vec<Option<Vec<f32>>> {
    x.iter().map(|v| Some(v.clone())).collect()
}

fn all_weights(net: &FusionArt) -> Vec<Vec<Vec<f32>>> {
    (0..net.node_count())
        .map(|j| {
            (0..net.channel_count())
                .map(|k| net.weights(j, k).unwrap())
                .collect()
        })
        .collect()
}

/// Every query of the network against the scalar reference, bit for bit.
fn check_against_reference(case: &Case) -> Result<(), TestCaseError> {
    let net = case.network();
    let reference = case.reference();
    let gammas = case.gamma();
    for x in &case.inputs {
        let input = as_input(x);
        let rinput = as_ref_input(x);
        // Choice values: bit-identical.
        let t = net.choice_values(&input).unwrap();
        for (j, tj) in t.iter().enumerate() {
            prop_assert_eq!(
                tj.to_bits(),
                reference.choice(j, &rinput, &gammas).to_bits()
            );
        }
        // Best match under fixed vigilances: same winner, same value.
        let opts = SearchOptions {
            vigilance: Some(&case.vigilance),
            coverage: Some(&case.coverage),
            ..SearchOptions::default()
        };
        let fast = net
            .best_match(&input, &opts)
            .unwrap()
            .map(|w| (w.node, w.choice.to_bits()));
        let slow = reference
            .best_match(&rinput, &gammas, &case.vigilance, &case.coverage)
            .map(|(j, t)| (j, t.to_bits()));
        prop_assert_eq!(fast, slow);
        // Resonance search, with and without match tracking: same node, same perfect
        // mismatch (every failed channel), same trace.
        for tracking in [MatchTracking::On, MatchTracking::Off] {
            let options = SearchOptions {
                match_tracking: tracking,
                ..SearchOptions::default()
            };
            let s = net.search(&input, &options).unwrap();
            let on = tracking == MatchTracking::On;
            let (node, pm, trace) =
                reference.search(&rinput, &gammas, &case.vigilance, 0, 0.001, on);
            prop_assert_eq!(s.resonance.map(|w| w.node), node);
            let fast_pm = s
                .perfect_mismatch
                .map(|p| (p.node, p.failed.iter().collect::<Vec<_>>()));
            prop_assert_eq!(fast_pm, pm);
            let fast_trace: Vec<f32> = s.resets.iter().map(|r| r.vigilance).collect();
            prop_assert_eq!(fast_trace, trace);
        }
        // One-hot evaluation of the last channel: each unit vector presented in turn.
        let last = case.widths.len() - 1;
        let one_hot = net.evaluate_one_hot(&input, last, &opts).unwrap();
        for (a, w) in one_hot.iter().enumerate() {
            let mut e = vec![0.0; case.widths[last]];
            e[a] = 1.0;
            let mut r = rinput.clone();
            r[last] = Some(e);
            let slow = reference
                .best_match(&r, &gammas, &case.vigilance, &case.coverage)
                .map(|(j, t)| (j, t.to_bits()));
            prop_assert_eq!(w.map(|w| (w.node, w.choice.to_bits())), slow);
        }
    }
    Ok(())
}

proptest! {
    #[test]
    fn fast_path_agrees_with_reference(case in case(40)) {
        check_against_reference(&case)?;
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// From 64 nodes (`GROUP * LANES`, where the AVX2 kernel takes over from the portable
    /// one) to a few hundred, with partial groups at the end.
    #[test]
    fn vectorized_path_agrees_with_reference_on_large_networks(case in sized_case(64..400)) {
        check_against_reference(&case)?;
    }
}

proptest! {
    #[test]
    fn weights_stay_in_unit_interval_and_fast_learning_never_raises_them(case in case(12)) {
        let mut net = case.network();
        let fast = case.beta.iter().all(|&b| b == 1.0);
        for x in &case.inputs {
            let before = all_weights(&net);
            let p = net.present(&as_input(x), &SearchOptions::default()).unwrap();
            let after = all_weights(&net);
            for node in &after {
                for w in node.iter().flatten() {
                    prop_assert!((0.0..=1.0).contains(w));
                }
            }
            if fast && !p.committed {
                for (b, a) in before[p.node].iter().flatten().zip(after[p.node].iter().flatten()) {
                    prop_assert!(a <= b);
                }
            }
        }
    }

    #[test]
    fn a_node_matches_its_own_weights_perfectly(case in case(12)) {
        let net = case.network();
        for j in 0..net.node_count() {
            let w: Vec<Vec<f32>> = (0..net.channel_count()).map(|k| net.weights(j, k).unwrap()).collect();
            let input = as_input(&w);
            for m in net.match_values(j, &input).unwrap() {
                prop_assert_eq!(m, Some(1.0));
            }
            // At vigilance 1 on every channel some node qualifies, and the input w_j is at
            // least as general as it (w_j ≤ its weights element-wise, so m = 1 everywhere).
            let ones = vec![1.0; net.channel_count()];
            let opts = SearchOptions { vigilance: Some(&ones), ..SearchOptions::default() };
            let winner = net.best_match(&input, &opts).unwrap().unwrap();
            for (k, wk) in w.iter().enumerate() {
                let other = net.weights(winner.node, k).unwrap();
                prop_assert!(other.iter().zip(wk).all(|(o, x)| o >= x));
            }
        }
    }

    #[test]
    fn match_tracking_never_lowers_vigilance(case in case(30)) {
        let net = case.network();
        for x in &case.inputs {
            let s = net.search(&as_input(x), &SearchOptions::default()).unwrap();
            let mut last = case.vigilance[0];
            for r in &s.resets {
                prop_assert!(r.vigilance >= last);
                last = r.vigilance;
            }
        }
    }

    /// The untraced search (rule insertion's) finds what the traced one finds, at the
    /// tracked channel's vigilance 1 (its fast path, one scan) and below (the plain search),
    /// with channels left out of the input and of the choice.
    #[test]
    fn untraced_search_finds_what_the_search_finds(
        case in case(40),
        tracked_at_one in any::<bool>(),
        absent in proptest::collection::vec(any::<bool>(), 3),
        in_choice in proptest::collection::vec(any::<bool>(), 3),
    ) {
        let mut net = case.network();
        let mut vigilance = case.vigilance.clone();
        if tracked_at_one {
            vigilance[0] = 1.0;
        }
        let in_choice = &in_choice[..case.widths.len()];
        for x in &case.inputs {
            let mut input = as_input(x);
            for (k, a) in absent.iter().enumerate().skip(1).take(input.len() - 1) {
                if *a {
                    input[k] = None;
                }
            }
            for choice in [None, Some(in_choice)] {
                let opts = SearchOptions {
                    vigilance: Some(&vigilance),
                    in_choice: choice,
                    ..SearchOptions::default()
                };
                let traced = net.search(&input, &opts).unwrap();
                let untraced = net.search_untraced(&input, &opts).unwrap();
                prop_assert!(untraced.resets.is_empty());
                prop_assert_eq!(
                    untraced.resonance.map(|w| (w.node, w.choice.to_bits())),
                    traced.resonance.map(|w| (w.node, w.choice.to_bits()))
                );
                prop_assert_eq!(untraced.perfect_mismatch, traced.perfect_mismatch);
            }
            // Learning through either leaves the same network.
            let opts = SearchOptions { vigilance: Some(&vigilance), ..SearchOptions::default() };
            let mut other = net.clone();
            let a = net.present(&input, &opts).unwrap();
            let b = other.present_untraced(&input, &opts).unwrap();
            prop_assert_eq!((a.node, a.committed), (b.node, b.committed));
            prop_assert_eq!(all_weights(&net), all_weights(&other));
        }
    }
}
