//! Hand-computed fusion ART cases; the arithmetic is in the comments.

use tdfalcon::art::{
    ArtError, ChannelParams, FusionArt, FusionArtParams, MatchTracking, SearchOptions,
    complement_code,
};

fn close(a: f32, b: f32) {
    assert!((a - b).abs() < 1e-5, "{a} != {b}");
}

/// Two channels of width 2; α = 0.1, γ = 0.5, β = 1; ρ̄ = (0.75, 0.9), ε = 0.001.
/// Nodes:
///   0: w⁰ = (0.5, 0.4), w¹ = (0, 1)
///   1: w⁰ = (0.6, 0.1), w¹ = (1, 0)
///   2: w⁰ = (0.6, 0.4), w¹ = `node2_w1`
fn network(node2_w1: [f32; 2]) -> FusionArt {
    let params = FusionArtParams::new()
        .channel(ChannelParams::new(2).alpha(0.1).gamma(0.5).vigilance(0.75))
        .channel(ChannelParams::new(2).alpha(0.1).gamma(0.5).vigilance(0.9))
        .check()
        .unwrap();
    let mut net = FusionArt::new(params);
    net.commit(&[Some(&[0.5, 0.4]), Some(&[0.0, 1.0])]).unwrap();
    net.commit(&[Some(&[0.6, 0.1]), Some(&[1.0, 0.0])]).unwrap();
    net.commit(&[Some(&[0.6, 0.4]), Some(&node2_w1)]).unwrap();
    net
}

const X0: [f32; 2] = [0.6, 0.4];
const X1: [f32; 2] = [1.0, 0.0];

#[test]
fn choice_values_by_hand() {
    let net = network([0.95, 0.05]);
    let t = net.choice_values(&[Some(&X0), Some(&X1)]).unwrap();
    // node 0: |x⁰∧w⁰| = 0.5+0.4 = 0.9, |w⁰| = 0.9 → 0.5·0.9/1.0 = 0.45; |x¹∧w¹| = 0 → T = 0.45
    close(t[0], 0.45);
    // node 1: |x⁰∧w⁰| = 0.6+0.1 = 0.7, |w⁰| = 0.7 → 0.5·0.7/0.8 = 0.4375;
    //         |x¹∧w¹| = 1, |w¹| = 1 → 0.5·1/1.1 = 0.454545 → T = 0.892045
    close(t[1], 0.4375 + 0.5 / 1.1);
    // node 2: |x⁰∧w⁰| = 1.0, |w⁰| = 1.0 → 0.5/1.1 = 0.454545;
    //         |x¹∧w¹| = 0.95, |w¹| = 1.0 → 0.5·0.95/1.1 = 0.431818 → T = 0.886364
    close(t[2], 0.5 / 1.1 + 0.475 / 1.1);
}

#[test]
fn reset_match_tracking_resonance_and_learning_by_hand() {
    let mut net = network([0.95, 0.05]);
    let input = [Some(&X0[..]), Some(&X1[..])];
    // Order by T: node 1 (0.892), node 2 (0.886), node 0 (0.45).
    // Node 1: m⁰ = 0.7/1.0 = 0.7 < ρ⁰ = 0.75 → reset; match tracking would set ρ⁰ to
    // 0.7 + 0.001 = 0.701, below the current 0.75, so ρ⁰ stays 0.75.
    // Node 2: m⁰ = 1.0/1.0 = 1 ≥ 0.75, m¹ = 0.95/1 = 0.95 ≥ 0.9 → resonance.
    let m = net.match_values(1, &input).unwrap();
    close(m[0].unwrap(), 0.7);
    close(m[1].unwrap(), 1.0);
    let p = net.present(&input, &SearchOptions::default()).unwrap();
    assert_eq!(p.node, 2);
    assert!(!p.committed);
    assert_eq!(p.search.resets.len(), 1);
    assert_eq!(p.search.resets[0].node, 1);
    assert_eq!(p.search.resets[0].failed.iter().collect::<Vec<_>>(), [0]);
    close(p.search.resets[0].vigilance, 0.75);
    assert!(p.search.perfect_mismatch.is_none());
    // Learning with β = 1: w⁰ = (0.6,0.4)∧(0.6,0.4) = (0.6, 0.4); w¹ = (1,0)∧(0.95,0.05) = (0.95, 0).
    assert_eq!(net.weights(2, 0).unwrap(), vec![0.6, 0.4]);
    assert_eq!(net.weights(2, 1).unwrap(), vec![0.95, 0.0]);
    assert_eq!(net.node_count(), 3);
}

#[test]
fn perfect_mismatch_by_hand() {
    // Node 2 now has w¹ = (0.5, 0.5): T₂ = 0.454545 + 0.5·0.5/1.1 = 0.681818, still second.
    let mut net = network([0.5, 0.5]);
    let input = [Some(&X0[..]), Some(&X1[..])];
    // Node 1 resets as before (ρ⁰ stays 0.75). Node 2: m⁰ = 1 but m¹ = 0.5 < 0.9: a reset whose
    // match tracking would need ρ⁰ = 1.001 > 1: a perfect mismatch on channel 1.
    let s = net.search(&input, &SearchOptions::default()).unwrap();
    assert_eq!(s.resonance, None);
    let pm = s.perfect_mismatch.unwrap();
    assert_eq!(
        (pm.node, pm.failed.iter().collect::<Vec<_>>()),
        (2, vec![1])
    );
    // The literal presentation then commits a new node equal to the input.
    let p = net.present(&input, &SearchOptions::default()).unwrap();
    assert!(p.committed);
    assert_eq!(p.node, 3);
    assert_eq!(net.weights(3, 0).unwrap(), X0.to_vec());
    assert_eq!(net.weights(3, 1).unwrap(), X1.to_vec());
}

#[test]
fn slow_learning_by_hand() {
    // β = 0.5 on channel 0: w ← 0.5·w + 0.5·(x∧w).
    let params = FusionArtParams::new()
        .channel(ChannelParams::new(2).beta(0.5).gamma(1.0))
        .check()
        .unwrap();
    let mut net = FusionArt::new(params);
    net.commit(&[Some(&[0.8, 0.6])]).unwrap();
    net.learn(0, &[Some(&[0.4, 1.0])]).unwrap();
    // (0.5·0.8 + 0.5·0.4, 0.5·0.6 + 0.5·0.6) = (0.6, 0.6)
    let w = net.weights(0, 0).unwrap();
    close(w[0], 0.6);
    close(w[1], 0.6);
}

#[test]
fn channel_left_out_adds_nothing_and_is_not_matched() {
    let net = network([0.5, 0.5]);
    // Only channel 0: node 2 has T = 0.454545 (highest), node 1 0.4375, node 0 0.45.
    let t = net.choice_values(&[Some(&X0), None]).unwrap();
    close(t[2], 0.5 / 1.1);
    let s = net
        .search(&[Some(&X0), None], &SearchOptions::default())
        .unwrap();
    assert_eq!(s.resonance.unwrap().node, 2);
}

#[test]
fn queries_do_not_learn() {
    let net = network([0.95, 0.05]);
    let before = serde_json::to_string(&net).unwrap();
    let input = [Some(&X0[..]), Some(&X1[..])];
    net.choice_values(&input).unwrap();
    net.search(&input, &SearchOptions::default()).unwrap();
    net.best_match(&input, &SearchOptions::default()).unwrap();
    net.evaluate_one_hot(&input, 1, &SearchOptions::default())
        .unwrap();
    assert_eq!(before, serde_json::to_string(&net).unwrap());
}

#[test]
fn serde_round_trip_and_corrupt_data() {
    let net = network([0.95, 0.05]);
    let json = serde_json::to_string(&net).unwrap();
    let back: FusionArt = serde_json::from_str(&json).unwrap();
    assert_eq!(json, serde_json::to_string(&back).unwrap());
    let bad = json.replace("0.95", "1.95");
    let err = serde_json::from_str::<FusionArt>(&bad)
        .unwrap_err()
        .to_string();
    assert!(err.contains("not in [0, 1]"), "{err}");
    let bad = json.replace("\"nodes\":3", "\"nodes\":4");
    assert!(serde_json::from_str::<FusionArt>(&bad).is_err());
}

#[test]
fn match_tracking_raises_vigilance_by_hand() {
    // Channel 0 width 2 (tracked), channel 1 width 1; α = 0.1, γ = 0.5; ρ̄ = (0.2, 0.5).
    let params = FusionArtParams::new()
        .channel(ChannelParams::new(2).alpha(0.1).gamma(0.5).vigilance(0.2))
        .channel(ChannelParams::new(1).alpha(0.1).gamma(0.5).vigilance(0.5))
        .check()
        .unwrap();
    let mut net = FusionArt::new(params);
    net.commit(&[Some(&[0.5, 0.5]), Some(&[0.0])]).unwrap(); // A
    net.commit(&[Some(&[0.4, 0.4]), Some(&[0.3])]).unwrap(); // B
    let x0 = [0.6, 0.6];
    let input = [Some(&x0[..]), Some(&[1.0][..])];
    // A: |x⁰∧w⁰| = 1.0 → 0.5·1/1.1 = 0.454545; channel 1: 0 → T = 0.454545
    // B: |x⁰∧w⁰| = 0.8 → 0.5·0.8/0.9 = 0.444444; channel 1: 0.3 → 0.5·0.3/0.4 = 0.375 → T = 0.819444
    let t = net.choice_values(&input).unwrap();
    close(t[0], 0.5 / 1.1);
    close(t[1], 0.4 / 0.9 + 0.375);
    // B first: m⁰ = 0.8/1.2 = 0.666667 ≥ 0.2, m¹ = 0.3 < 0.5 → reset, ρ⁰ ← 0.667667.
    // A next: m⁰ = 1.0/1.2 = 0.833333 ≥ 0.667667, m¹ = 0 < 0.5 → reset, ρ⁰ ← 0.834333.
    // Nothing is left: a new node is committed.
    let p = net.present(&input, &SearchOptions::default()).unwrap();
    let trace: Vec<(usize, usize)> = p
        .search
        .resets
        .iter()
        .map(|r| (r.node, r.failed.first().unwrap()))
        .collect();
    assert_eq!(trace, vec![(1, 1), (0, 1)]);
    close(p.search.resets[0].vigilance, 0.8 / 1.2 + 0.001);
    close(p.search.resets[1].vigilance, 1.0 / 1.2 + 0.001);
    assert!(p.committed && p.node == 2);
}

#[test]
fn every_failed_channel_is_reported() {
    let mut net = network([0.5, 0.5]);
    // x = ((0, 1), (1, 0)): node 0 (w⁰ = (0.5, 0.4), w¹ = (0, 1)) has m⁰ = 0.4 < 0.75 and
    // m¹ = 0 < 0.9: both channels fail.
    let x0 = [0.0, 1.0];
    let input = [Some(&x0[..]), Some(&X1[..])];
    let s = net.search(&input, &SearchOptions::default()).unwrap();
    let reset = s.resets.iter().find(|r| r.node == 0).unwrap();
    assert_eq!(reset.failed.iter().collect::<Vec<_>>(), [0, 1]);
    net.present(&input, &SearchOptions::default()).unwrap();
}

#[test]
fn an_absent_tracked_channel_is_not_a_perfect_mismatch() {
    let net = network([0.5, 0.5]);
    // Channel 0 (tracked) left out; x¹ = (1, 1), |x¹| = 2. Every node has |w¹| = 1 and
    // |x¹∧w¹| = 1, so T_j = 0.5·1/1.1 for all three (ties to the lowest index) and m¹ = 0.5 < 0.9.
    // Node 0 resets; there is nothing to track (no perfect mismatch, ρ⁰ stays 0.75), so the
    // search goes on to node 1 and node 2, which reset too: no resonance.
    let x1 = [1.0, 1.0];
    let s = net
        .search(&[None, Some(&x1[..])], &SearchOptions::default())
        .unwrap();
    assert_eq!(s.perfect_mismatch, None);
    assert_eq!(s.resonance, None);
    let order: Vec<usize> = s.resets.iter().map(|r| r.node).collect();
    assert_eq!(order, [0, 1, 2]);
    // Every reset leaves the (untracked) vigilance at its baseline.
    assert!(s.resets.iter().all(|r| r.vigilance == 0.75));
}

#[test]
fn without_match_tracking_a_reset_only_excludes_the_node() {
    let mut net = network([0.5, 0.5]);
    let input = [Some(&X0[..]), Some(&X1[..])];
    // With tracking this is the perfect mismatch of perfect_mismatch_by_hand (node 2).
    // Without: node 1 resets (m⁰ = 0.7 < 0.75), node 2 resets (m¹ = 0.5 < 0.9), node 0:
    // m⁰ = (0.5+0.4)/1 = 0.9 ≥ 0.75, m¹ = 0/1 < 0.9: reset. No resonance, no perfect mismatch.
    let options = SearchOptions {
        match_tracking: MatchTracking::Off,
        ..SearchOptions::default()
    };
    let s = net.search(&input, &options).unwrap();
    assert_eq!(s.perfect_mismatch, None);
    let order: Vec<usize> = s.resets.iter().map(|r| r.node).collect();
    assert_eq!(order, [1, 2, 0]);
    assert!(s.resets.iter().all(|r| r.vigilance == 0.75));
    let p = net.present(&input, &options).unwrap();
    assert!(p.committed);
}

#[test]
fn learning_nothing_is_an_error() {
    let mut net = network([0.5, 0.5]);
    let none = [None, None];
    assert_eq!(
        net.present(&none, &SearchOptions::default()).unwrap_err(),
        ArtError::NoChannelPresent
    );
    assert_eq!(net.commit(&none).unwrap_err(), ArtError::NoChannelPresent);
    assert_eq!(net.learn(0, &none).unwrap_err(), ArtError::NoChannelPresent);
    assert_eq!(net.node_count(), 3);
}

#[test]
fn complement_coding_by_hand() {
    assert_eq!(complement_code(&[0.25, 1.0]), [0.25, 1.0, 0.75, 0.0]);
    assert!(complement_code(&[]).is_empty());
}

#[test]
fn slow_learning_never_leaves_subnormal_weights() {
    // β = 0.5 and x = 0 halve the weight at every step: 1, 0.5, 0.25, ... 2⁻¹²⁶ is the
    // smallest normal f32, so without the flush step 127 would give a subnormal 2⁻¹²⁷.
    let params = FusionArtParams::new()
        .channel(ChannelParams::new(2).gamma(1.0).beta(0.5))
        .check()
        .unwrap();
    let mut net = FusionArt::new(params);
    let node = net.commit(&[Some(&[1.0, 1.0])]).unwrap();
    for step in 1..=200 {
        net.learn(node, &[Some(&[0.0, 1.0])]).unwrap();
        let w = net.weights(node, 0).unwrap();
        assert!(!w[0].is_subnormal(), "step {step}: {}", w[0]);
        if step <= 126 {
            assert_eq!(w[0], 2f32.powi(-step), "step {step}");
        } else {
            assert_eq!(w[0], 0.0, "step {step}");
        }
        assert_eq!(w[1], 1.0);
    }
}
