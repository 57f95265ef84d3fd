//! The check every decoded agent passes before it is used, so that no later call can panic
//! on it.

use crate::agent::td_falcon::{ACTION, REWARD, RawAgentData, STATE};
use crate::agent::{TdFalcon, TdFalconData};
use crate::art::FusionArt;

/// A saved agent, checked: how every read [`TdFalcon`] is made. Its parameters, its network
/// and its random generator's state are checked, then the whole (`validate`).
impl TryFrom<RawAgentData> for TdFalcon {
    type Error = String;
    fn try_from(raw: RawAgentData) -> Result<Self, String> {
        let params = raw.params.check().map_err(|e| format!("parameters: {e}"))?;
        let network = FusionArt::from_saved(raw.network).map_err(|e| e.to_string())?;
        // A PCG-64 MCG state is odd (it starts odd and is multiplied by an odd number); an
        // even one, 0 above all, would draw the same numbers for ever.
        let state = raw.rng.state;
        if state % 2 == 0 {
            return Err(format!(
                "random generator state {state} is even; a PCG-64 MCG state is always odd"
            ));
        }
        let agent = TdFalcon::from_data(TdFalconData {
            params,
            network,
            rng: rand_pcg::Pcg64Mcg::new(state),
            epsilon: raw.epsilon,
            trials: raw.trials,
            selections: raw.selections,
            rule_base: raw.rule_base,
            node_since: raw.node_since,
            trust: raw.trust,
            learning_state: raw.learning_state,
        });
        validate(&agent)?;
        Ok(agent)
    }
}

/// Check that a decoded agent holds together, so that no later call can panic on it.
fn validate(agent: &TdFalcon) -> Result<(), String> {
    let net = agent.network();
    let channels = net.params().channels();
    if channels.len() != 3 {
        return Err(format!(
            "the network has {} channels, TD-FALCON needs 3 (state, action, reward)",
            channels.len()
        ));
    }
    if channels[REWARD].width != 2 {
        return Err(format!(
            "the reward channel has {} elements, it needs 2",
            channels[REWARD].width
        ));
    }
    if channels[ACTION].width == 0 || channels[STATE].width == 0 {
        return Err("the state and action channels need at least one element".into());
    }
    agent
        .params()
        .check()
        .map_err(|e| format!("parameters: {e}"))?;
    let expected = agent
        .params()
        .art_params(channels[STATE].width, channels[ACTION].width)
        .map_err(|e| format!("parameters: {e}"))?;
    if &expected != net.params() {
        return Err(
            "the network's channel parameters differ from the agent's parameters".to_string(),
        );
    }
    let epsilon = agent.epsilon();
    if !(0.0..=1.0).contains(&epsilon) {
        return Err(format!("epsilon {epsilon} is not in [0, 1]"));
    }
    check_counts(agent)?;
    let nodes = agent.node_count();
    if let Some(e) = agent.rule_base().entries().iter().find(|e| e.node >= nodes) {
        return Err(format!(
            "rule {} is recorded at node {} but the network has {nodes} nodes",
            e.rule.reference(),
            e.node
        ));
    }
    for e in agent.rule_base().entries() {
        check_rule_record(e, channels[STATE].width, channels[ACTION].width)
            .map_err(|problem| format!("rule {}: {problem}", e.rule.reference()))?;
    }
    Ok(())
}

/// The trial count and the per-node records: counts below a bound no run reaches (so
/// counting on cannot overflow), and no more per-node records than nodes.
fn check_counts(agent: &TdFalcon) -> Result<(), String> {
    const COUNTER_LIMIT: u64 = 1 << 62;
    if agent.trials() >= COUNTER_LIMIT {
        return Err(format!(
            "trial count {} is out of range (at most 2^62)",
            agent.trials()
        ));
    }
    let nodes = agent.node_count();
    if let Some(j) = (0..nodes).find(|&j| agent.selection_count(j) >= COUNTER_LIMIT) {
        return Err(format!(
            "node {j}'s selection count {} is out of range (at most 2^62)",
            agent.selection_count(j)
        ));
    }
    // Selection counts grow as nodes are first selected (never past the nodes); creation
    // trials are recorded for every node, or for none (a file written before they were).
    let (selections, since) = agent.record_lengths();
    if selections > nodes {
        return Err(format!(
            "{selections} selection counts for {nodes} nodes (at most one per node)"
        ));
    }
    if since != 0 && since != nodes {
        return Err(format!(
            "{since} node creation trials (`node_since`) for {nodes} nodes (one per node, or none)"
        ));
    }
    agent.learning_state().check(nodes, COUNTER_LIMIT)?;
    let params = agent.params();
    params
        .check_state_width(agent.state_width())
        .map_err(|e| e.to_string())?;
    agent
        .learning_state()
        .check_split(agent.state_width() / 2, params.split.bins as usize)
}

/// A recorded rule holds what insertion records: vectors of the channels' widths with values
/// in [0, 1], a reward in [0, 1], and finite numbers in its conditions and consequents (in
/// the attributes' own units, which bounds may put outside [0, 1]), so that it also saves and
/// loads again (JSON has no NaN).
fn check_rule_record(
    e: &crate::rules::InsertedRule,
    state_width: usize,
    action_width: usize,
) -> Result<(), String> {
    use crate::rules::{Test, Value};
    let t = &e.translated;
    if t.state.len() != state_width || t.action.len() != action_width {
        return Err(format!(
            "its vectors have {} and {} elements, the network's channels {state_width} and {action_width}",
            t.state.len(),
            t.action.len()
        ));
    }
    let unit = |v: f32| (0.0..=1.0).contains(&v);
    if !t
        .state
        .iter()
        .chain(&t.action)
        .chain(&t.reward)
        .all(|&v| unit(v))
    {
        return Err("its vectors hold a value outside [0, 1]".into());
    }
    if !unit(e.rule.reward) {
        return Err(format!("its reward {} is outside [0, 1]", e.rule.reward));
    }
    let mut numbers = Vec::new();
    let value = |v: &Value| match v {
        Value::Number(x) => Some(*x),
        Value::Category(_) => None,
    };
    for c in &e.rule.conditions {
        match &c.test {
            Test::Is(v) | Test::IsNot(v) => numbers.extend(value(v)),
            Test::Within { low, high } => numbers.extend([*low, *high]),
            Test::AtMost(x) | Test::AtLeast(x) => numbers.push(*x),
            Test::OneOf(_) => {}
        }
    }
    numbers.extend(e.rule.consequents.iter().filter_map(|c| value(&c.value)));
    match numbers.iter().find(|x| !x.is_finite()) {
        Some(x) => Err(format!("its number {x} is not finite")),
        None => Ok(()),
    }
}
