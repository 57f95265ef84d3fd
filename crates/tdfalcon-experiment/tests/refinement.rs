//! Rules stay refinable: a deliberately wrong rule inserted with REWARD 1 is driven down by
//! learning and stops being followed (docs/results/reproduction.md, "Refining rules").

use minefield::{Minefield, MinefieldConfig};
use tdfalcon::agent::{Credit, Mode, Preset, TdFalcon, TdFalconParams, Transition, run_episode};
use tdfalcon::env::{Environment, Observation};
use tdfalcon::rules::{Verdict, VerdictThresholds, parse_rules};
use tdfalcon_experiment::experiment::field_seed;

fn p1() -> &'static str {
    minefield::rule_set("p1").unwrap().text
}

/// Moving into an adjacent obstacle in front: wrong whenever that obstacle is a mine.
const WRONG: &str =
    "WRONG: IF FrontSonar = 1 AND TargetBearing = Front THEN Move Front (REWARD = 1)\n";

/// Train P1 plus the wrong rule for `trials` trials; return the wrong rule's (Q, selections,
/// verdict).
fn train(params: TdFalconParams, trials: usize) -> (f32, u64, Verdict) {
    let schema = minefield::schema();
    let mut rules = parse_rules(&schema, "p1.rules", p1()).unwrap();
    rules.extend(parse_rules(&schema, "wrong.rules", WRONG).unwrap());
    let mut agent = TdFalcon::new(params, 18, 5, 11).unwrap();
    agent
        .insert_rules(&schema, &rules, &Preset::Default.insert_options())
        .unwrap();
    let mut env = Minefield::new(MinefieldConfig::default()).unwrap();
    for trial in 0..trials {
        run_episode(
            &mut agent,
            &mut env,
            field_seed(5, 0, trial),
            Mode::Learn,
            |_| {},
        )
        .unwrap();
    }
    let report = agent
        .refinement_report(&VerdictThresholds::default())
        .unwrap();
    let row = report.iter().find(|r| r.rule.label == "WRONG").unwrap();
    (row.q, row.selections, row.verdict)
}

#[test]
fn a_wrong_rule_is_overruled_and_no_longer_followed() {
    let (q, selections, verdict) = train(TdFalconParams::project_default(), 600);
    // Its first use ends on a mine; the terminal credit sets the deciding node's value to
    // the outcome, 0, so it never wins a selection again.
    assert!(q < 0.1, "the wrong rule still has Q = {q}");
    assert_eq!(verdict, Verdict::Overruled);
    assert!(
        selections <= 3,
        "the wrong rule was followed {selections} times"
    );
}

#[test]
fn without_the_credit_the_wrong_rule_keeps_its_value() {
    // The literal learning: a target of 0 resets on the reward channel of a REWARD 1 node, so
    // it goes to another node and the rule keeps Q = 1 and keeps being followed.
    let mut params = TdFalconParams::project_default();
    params.learning.credit_deciding_node = Credit::Never;
    let (q, selections, verdict) = train(params, 600);
    assert_eq!(q, 1.0);
    assert_eq!(verdict, Verdict::Kept);
    assert!(selections > 10, "followed only {selections} times");
}

#[test]
fn the_credit_works_in_a_hand_written_loop_too() {
    // The Gymnasium order (act, step, learn, act, ...), as the Python bindings drive the agent:
    // the caller passes the decision with the transition (`decided_by`), as `run_episode` does.
    let schema = minefield::schema();
    let mut rules = parse_rules(&schema, "p1.rules", p1()).unwrap();
    rules.extend(parse_rules(&schema, "wrong.rules", WRONG).unwrap());
    let mut agent = TdFalcon::new(TdFalconParams::project_default(), 18, 5, 11).unwrap();
    agent
        .insert_rules(&schema, &rules, &Preset::Default.insert_options())
        .unwrap();
    let mut env = Minefield::new(MinefieldConfig::default()).unwrap();
    // The state acted in and the one the step writes, swapped after every step.
    let (mut now, mut next) = (Observation::for_env(&env), Observation::for_env(&env));
    for trial in 0..600 {
        env.reset(field_seed(5, 0, trial), &mut now).unwrap();
        loop {
            let decision = agent.act(&now.state, &now.action_mask).unwrap();
            let action = decision.action;
            let step = env.step(action, &mut next).unwrap();
            agent
                .learn(&Transition {
                    state: &now.state,
                    action,
                    reward: step.reward,
                    next_state: &next.state,
                    next_mask: &next.action_mask,
                    terminated: step.terminated,
                    next_action: None,
                    decided_by: decision.deciding_node(),
                })
                .unwrap();
            agent.end_step();
            if step.terminated || step.truncated {
                break;
            }
            std::mem::swap(&mut now, &mut next);
        }
        agent.end_trial();
    }
    let report = agent
        .refinement_report(&VerdictThresholds::default())
        .unwrap();
    let row = report.iter().find(|r| r.rule.label == "WRONG").unwrap();
    assert_eq!(row.verdict, Verdict::Overruled);
    assert!(
        row.selections <= 3,
        "the wrong rule was followed {} times",
        row.selections
    );
}
