//! Fidelity of extracted rules to an agent's greedy decisions, on a small corridor task.

use tdfalcon::agent::fidelity::{
    FidelityError, evaluation_states, extract_and_simplify, fidelity, node_decisions, rule_agent,
};
use tdfalcon::agent::{TdFalcon, TdFalconParams, train};
use tdfalcon::env::{EnvError, Environment, Observation, Step};
use tdfalcon::rules::{
    Contradictions, ExtractOptions, InsertOptions, Role, Schema, SimplifyOptions, parse_rules,
};

/// Positions 0..=4 of a corridor; the target is at 4; Left/Right; at most 12 steps.
struct Corridor {
    at: u32,
    steps: u32,
}

fn observe(at: u32, obs: &mut Observation) {
    let x = at as f32 / 4.0;
    obs.set(&[x, 1.0 - x], &[at > 0, true]);
}

impl Environment for Corridor {
    type Info = ();
    fn observation_width(&self) -> usize {
        2
    }
    fn action_count(&self) -> usize {
        2
    }
    fn reset(&mut self, seed: u64, obs: &mut Observation) -> Result<(), EnvError> {
        self.at = (seed % 4) as u32;
        self.steps = 0;
        observe(self.at, obs);
        Ok(())
    }
    fn step(&mut self, action: usize, obs: &mut Observation) -> Result<Step<()>, EnvError> {
        self.steps += 1;
        self.at = if action == 0 {
            self.at.saturating_sub(1)
        } else {
            self.at + 1
        };
        let terminated = self.at == 4;
        observe(self.at, obs);
        Ok(Step {
            reward: if terminated { 1.0 } else { 0.0 },
            terminated,
            truncated: !terminated && self.steps >= 12,
            info: (),
        })
    }
}

fn schema() -> Schema {
    Schema::builder()
        .numeric("X", Role::State)
        .categorical("Move", Role::Action, &["Left", "Right"])
        .build()
        .unwrap()
}

fn trained() -> TdFalcon {
    let mut agent = TdFalcon::new(TdFalconParams::default(), 2, 2, 5).unwrap();
    let mut env = Corridor { at: 0, steps: 0 };
    train(&mut agent, &mut env, 60, |t| t as u64, |_, _, _| {}).unwrap();
    agent
}

#[test]
fn evaluation_states_are_seeded_and_counted() {
    let agent = trained();
    let mut env = Corridor { at: 0, steps: 0 };
    let a = evaluation_states(&agent, &mut env, 50, 1000, |t| t as u64).unwrap();
    let b = evaluation_states(&agent, &mut env, 50, 1000, |t| t as u64).unwrap();
    assert_eq!(a.len(), 50);
    assert_eq!(a, b);
    // Every episode starts at seed % 4 with its mask.
    assert_eq!(a[0].state, [0.0, 1.0]);
    assert_eq!(a[0].mask, [false, true]);
    let err = evaluation_states(&agent, &mut env, 10_000, 3, |t| t as u64).unwrap_err();
    assert!(
        matches!(
            err,
            FidelityError::TooFewStates {
                wanted: 10_000,
                episodes: 3,
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn fidelity_counts_what_the_rule_agent_does() {
    let agent = trained();
    let schema = schema();
    let mut env = Corridor { at: 0, steps: 0 };
    let states = evaluation_states(&agent, &mut env, 200, 1000, |t| 100 + t as u64).unwrap();
    let rules: Vec<_> = extract_and_simplify(
        &agent,
        &schema,
        &states,
        &ExtractOptions::default(),
        &SimplifyOptions::default(),
    )
    .unwrap()
    .into_iter()
    .map(|r| r.rule)
    .collect();
    let insert = InsertOptions {
        contradictions: Contradictions::LaterWins,
        ..InsertOptions::default()
    };
    let report = fidelity(&agent, &schema, &rules, &insert, &states).unwrap();
    // The same comparison, done here.
    let taught = rule_agent(&agent, &schema, &rules, &insert).unwrap();
    let agreed = states
        .iter()
        .filter(|s| {
            taught.act_greedy(&s.state, &s.mask).unwrap().action
                == agent.act_greedy(&s.state, &s.mask).unwrap().action
        })
        .count();
    assert_eq!(report.states, 200);
    assert_eq!(report.agreed, agreed);
    let decided: usize = report.rules.iter().map(|r| r.decided).sum();
    assert_eq!(decided + report.undecided, 200);
    assert!(report.rules.iter().all(|r| r.agreed <= r.decided));
    let by_node = node_decisions(&agent, &states).unwrap();
    assert_eq!(
        by_node.iter().sum::<u64>() as usize + report.network_undecided,
        200
    );
}

#[test]
fn rules_that_were_inserted_reproduce_the_agent_exactly() {
    let schema = schema();
    let set = parse_rules(
        &schema,
        "corridor.rules",
        "A: IF X <= 0.5 THEN Move Right (REWARD 0.9)\nB: IF X >= 0.5 THEN Move Right (REWARD 1)\nC: IF TRUE THEN Move Left (REWARD 0.1)",
    )
    .unwrap();
    let mut agent = TdFalcon::new(TdFalconParams::default(), 2, 2, 5).unwrap();
    agent
        .insert_rules(&schema, &set, &InsertOptions::default())
        .unwrap();
    let mut env = Corridor { at: 0, steps: 0 };
    let states = evaluation_states(&agent, &mut env, 40, 100, |t| t as u64).unwrap();
    let extracted: Vec<_> = agent
        .extract_rules(&schema, &ExtractOptions::default())
        .unwrap()
        .into_iter()
        .map(|r| r.rule)
        .collect();
    let report = fidelity(
        &agent,
        &schema,
        &extracted,
        &InsertOptions::default(),
        &states,
    )
    .unwrap();
    assert_eq!(report.agreement(), 1.0);
    assert_eq!(report.undecided, 0);
    // An empty rule set decides nowhere: it agrees only where the network's greedy move is
    // the lowest feasible one.
    let empty = fidelity(&agent, &schema, &[], &InsertOptions::default(), &states).unwrap();
    assert_eq!(empty.undecided, 40);
    let lowest = states
        .iter()
        .filter(|s| {
            agent.act_greedy(&s.state, &s.mask).unwrap().action
                == s.mask.iter().position(|&m| m).unwrap()
        })
        .count();
    assert_eq!(empty.agreed, lowest);
    assert!(empty.agreed < 40);
}
