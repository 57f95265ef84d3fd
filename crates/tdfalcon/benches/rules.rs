//! Rule insertion at scale: 10 000 distinct rules into an empty agent (it took 8.5 s before
//! insertion was indexed; the goal is under 0.5 s). Run: `cargo bench -p tdfalcon --bench rules`.

use divan::Bencher;
use tdfalcon::agent::{TdFalcon, TdFalconParams};
use tdfalcon::rules::{InsertOptions, Rule, parse_rules};

#[path = "../tests/rules_support/mod.rs"]
mod rules_support;

use rules_support::{MOVES, minefield_schema};

fn main() {
    divan::main();
}

/// 10 000 distinct rules, as a rule file: two sonar bounds, a bearing, a move and a reward
/// from a fixed pseudo-random sequence, no two with the same antecedent and consequent.
fn ten_thousand_rules() -> String {
    use rules_support::BEARINGS;
    let mut x: u64 = 1;
    let mut next = |m: u64| {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (x >> 33) % m
    };
    let mut seen = std::collections::HashSet::new();
    let mut text = String::new();
    while seen.len() < 10_000 {
        let key = (next(1000), next(1000), next(8) as usize, next(5) as usize);
        if seen.insert(key) {
            let (a, b, bearing, m) = key;
            text += &format!(
                "R{}: IF FrontSonar <= {} AND LeftSonar >= {} AND TargetBearing = {} THEN Move {} (REWARD = {})\n",
                seen.len(),
                a as f32 / 1000.0,
                b as f32 / 1000.0,
                BEARINGS[bearing],
                MOVES[m],
                next(101) as f32 / 100.0
            );
        }
    }
    text
}

/// Parse and insert 10 000 rules into a fresh agent (every sample starts empty).
#[divan::bench(sample_count = 5, sample_size = 1)]
fn insert_ten_thousand_rules(bencher: Bencher) {
    let schema = minefield_schema();
    let rules: Vec<Rule> = parse_rules(&schema, "many.rules", &ten_thousand_rules()).unwrap();
    bencher
        .with_inputs(|| {
            TdFalcon::new(TdFalconParams::default(), schema.state_width(), 5, 1).unwrap()
        })
        .bench_local_values(|mut agent| {
            agent
                .insert_rules(&schema, &rules, &InsertOptions::default())
                .unwrap();
            assert!(agent.node_count() > 9_000);
            agent
        });
}
