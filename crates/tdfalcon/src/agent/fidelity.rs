//! How faithfully a rule set reproduces an agent's greedy decisions.
//!
//! **How a rule set decides.** The rules are inserted (as [`TdFalcon::insert_rules`] does)
//! into a *fresh* agent with the same parameters and widths — the agent the rules would teach
//! — and that agent's greedy action ([`TdFalcon::act_greedy`]) is the rule set's decision. So
//! the rules decide by FALCON's own dynamics (choice function, vigilance, Q read-out), and a
//! high fidelity means "inserting these rules gives an agent that acts like the one they were
//! read from". Where no rule answers, the fresh agent takes the lowest feasible action, as
//! `act_greedy` does; those states count as disagreements unless the network did the same.
//!
//! **Which states.** The states met by greedy evaluation episodes ([`Mode::Evaluate`], seeded,
//! the agent left unchanged) of the agent itself: the situations its policy actually leads to.

use thiserror::Error;

use super::episode::{Mode, run_episode};
use super::td_falcon::{AgentError, TdFalcon};
use crate::env::{EnvError, Environment, Observation, Step};
use crate::rules::{InsertError, InsertOptions, Rule, Schema};

/// A state to decide in, with the feasible actions there.
#[derive(Debug, Clone, PartialEq)]
pub struct SampledState {
    /// The encoded state.
    pub state: Vec<f32>,
    /// Feasible actions.
    pub mask: Vec<bool>,
}

/// An environment that records every state an agent has to decide in.
struct Recording<'e, E> {
    env: &'e mut E,
    states: Vec<SampledState>,
}

impl<E: Environment> Environment for Recording<'_, E> {
    type Info = E::Info;

    fn observation_width(&self) -> usize {
        self.env.observation_width()
    }

    fn action_count(&self) -> usize {
        self.env.action_count()
    }

    fn reset(&mut self, seed: u64, obs: &mut Observation) -> Result<Self::Info, EnvError> {
        let info = self.env.reset(seed, obs)?;
        self.record(obs);
        Ok(info)
    }

    fn step(&mut self, action: usize, obs: &mut Observation) -> Result<Step<Self::Info>, EnvError> {
        let step = self.env.step(action, obs)?;
        if !(step.terminated || step.truncated) {
            self.record(obs);
        }
        Ok(step)
    }
}

impl<E> Recording<'_, E> {
    fn record(&mut self, obs: &Observation) {
        self.states.push(SampledState {
            state: obs.state.clone(),
            mask: obs.action_mask.clone(),
        });
    }
}

/// The states of greedy evaluation episodes of `agent` on `env`, episode `i` started from
/// `seed_of(i)`, until `count` states are collected (the last episode is cut there). The
/// agent is not changed. Errors when `max_episodes` episodes do not give `count` states.
pub fn evaluation_states<E: Environment>(
    agent: &TdFalcon,
    env: &mut E,
    count: usize,
    max_episodes: usize,
    mut seed_of: impl FnMut(usize) -> u64,
) -> Result<Vec<SampledState>, FidelityError> {
    // Evaluation leaves the agent unchanged; a clone keeps the borrow shared.
    let mut greedy = agent.clone();
    let mut recording = Recording {
        env,
        states: Vec::with_capacity(count),
    };
    let mut episode = 0;
    while recording.states.len() < count {
        if episode == max_episodes {
            return Err(FidelityError::TooFewStates {
                wanted: count,
                got: recording.states.len(),
                episodes: max_episodes,
            });
        }
        run_episode(
            &mut greedy,
            &mut recording,
            seed_of(episode),
            Mode::Evaluate,
            |_| {},
        )?;
        episode += 1;
    }
    recording.states.truncate(count);
    Ok(recording.states)
}

/// How often each node of `agent` gives its greedy decision on `states` (indexed by node).
pub fn node_decisions(agent: &TdFalcon, states: &[SampledState]) -> Result<Vec<u64>, AgentError> {
    let mut counts = vec![0u64; agent.node_count()];
    for s in states {
        if let Some(node) = agent.act_greedy(&s.state, &s.mask)?.deciding_node()
            && let Some(c) = counts.get_mut(node)
        {
            *c += 1;
        }
    }
    Ok(counts)
}

/// A fresh agent with `agent`'s parameters and widths and `rules` inserted: how a rule set
/// decides (see the [module docs](self)).
pub fn rule_agent(
    agent: &TdFalcon,
    schema: &Schema,
    rules: &[Rule],
    options: &InsertOptions,
) -> Result<TdFalcon, FidelityError> {
    let mut fresh = TdFalcon::new(
        agent.params().clone(),
        agent.state_width(),
        agent.action_count(),
        0,
    )?;
    fresh.insert_rules(schema, rules, options)?;
    Ok(fresh)
}

/// One rule's share of the decisions.
#[derive(Debug, Clone, PartialEq)]
pub struct RuleCoverage {
    /// The rule's label.
    pub label: String,
    /// States where the rule's node gave the rule agent's decision (rules that share a node
    /// count under the first of them).
    pub decided: usize,
    /// Of those, states where that decision is the network's.
    pub agreed: usize,
}

/// The fidelity of a rule set.
#[derive(Debug, Clone, PartialEq)]
pub struct Fidelity {
    /// States compared.
    pub states: usize,
    /// States where the rule set's decision is the network's.
    pub agreed: usize,
    /// States where no rule answered (the rule agent took the lowest feasible action).
    pub undecided: usize,
    /// States where no node of the network answered (it took the lowest feasible action).
    pub network_undecided: usize,
    /// Every rule, in the order given.
    pub rules: Vec<RuleCoverage>,
}

impl Fidelity {
    /// `agreed / states` (1 for no state).
    pub fn agreement(&self) -> f64 {
        if self.states == 0 {
            1.0
        } else {
            self.agreed as f64 / self.states as f64
        }
    }
}

/// Compare `agent`'s greedy decisions on `states` with those of `rules` (inserted into a fresh
/// agent, [`rule_agent`]).
pub fn fidelity(
    agent: &TdFalcon,
    schema: &Schema,
    rules: &[Rule],
    options: &InsertOptions,
    states: &[SampledState],
) -> Result<Fidelity, FidelityError> {
    let taught = rule_agent(agent, schema, rules, options)?;
    // node of the rule agent → the first rule it holds, as an index into `rules`.
    let mut rule_of_node = vec![None; taught.node_count()];
    for entry in taught.rule_base().entries() {
        let index = rules.iter().position(|r| r.label == entry.rule.label);
        if let Some(slot) = rule_of_node.get_mut(entry.node)
            && slot.is_none()
        {
            *slot = index;
        }
    }
    let mut coverage: Vec<RuleCoverage> = rules
        .iter()
        .map(|r| RuleCoverage {
            label: r.label.clone(),
            decided: 0,
            agreed: 0,
        })
        .collect();
    let (mut agreed, mut undecided, mut network_undecided) = (0, 0, 0);
    for s in states {
        let network = agent.act_greedy(&s.state, &s.mask)?;
        network_undecided += usize::from(network.deciding_node().is_none());
        let wanted = network.action;
        let decision = taught.act_greedy(&s.state, &s.mask)?;
        let same = decision.action == wanted;
        agreed += usize::from(same);
        match decision.deciding_node() {
            Some(node) => {
                if let Some(c) = rule_of_node
                    .get(node)
                    .copied()
                    .flatten()
                    .and_then(|i| coverage.get_mut(i))
                {
                    c.decided += 1;
                    c.agreed += usize::from(same);
                }
            }
            None => undecided += 1,
        }
    }
    Ok(Fidelity {
        states: states.len(),
        agreed,
        undecided,
        network_undecided,
        rules: coverage,
    })
}

/// Why a fidelity measurement failed.
#[derive(Debug, Error)]
pub enum FidelityError {
    /// The agent failed (bad state or mask, bad parameters).
    #[error(transparent)]
    Agent(#[from] AgentError),
    /// The rules could not be inserted into the fresh agent.
    #[error("cannot insert the rules into a fresh agent: {0}")]
    Insert(#[from] InsertError),
    /// Extraction failed.
    #[error(transparent)]
    Extract(#[from] crate::rules::ExtractError),
    /// The simplification options are out of range.
    #[error(transparent)]
    Simplify(#[from] crate::rules::SimplifyError),
    /// The episodes ended before giving enough states.
    #[error("{episodes} evaluation episodes gave only {got} of the {wanted} states asked for")]
    TooFewStates {
        /// States asked for.
        wanted: usize,
        /// States collected.
        got: usize,
        /// Episodes run.
        episodes: usize,
    },
}

/// Extract `agent`'s rules as `extract` says and simplify them as `simplify` says, a node's
/// decisions counted on `states` ([`node_decisions`]): the rules one agent hands to another.
pub fn extract_and_simplify(
    agent: &TdFalcon,
    schema: &Schema,
    states: &[SampledState],
    extract: &crate::rules::ExtractOptions,
    simplify: &crate::rules::SimplifyOptions,
) -> Result<Vec<crate::rules::SimplifiedRule>, FidelityError> {
    let extracted = agent.extract_rules(schema, extract)?;
    let decided = node_decisions(agent, states)?;
    Ok(crate::rules::simplify(
        &extracted, &decided, schema, simplify,
    )?)
}
