//! Trace one run of per-action evaluation: at every learning step, which node answers
//! `(S, e_a)` for the action taken (the node whose Q the selection read), which node the
//! learning presentation then changed, and the Q of both. Printed per window of trials.
//!
//! usage: cargo run --release -p tdfalcon-experiment --example peract_trace -- CONFIG SCHEME SEED RUN
//! TRIALS [WINDOW [DUMP_TRIAL]]
//!
//! With `DUMP_TRIAL` (1-based), every step of that trial is printed: the node answering the
//! action taken and the node that learned, each with its state match `|S ∧ w|/|S|`, coverage
//! `|S ∧ w|/|w|`, state choice term `|S ∧ w|/(α + |w|)` and Q before the step.
//!
//! The loop is the one of `tdfalcon::agent::learning_step` (act in `s'`, then learn the
//! transition), with reads that change nothing in between, so the run is the experiment's run
//! `RUN` (0-based) of `SCHEME` at `SEED`.
use std::collections::HashMap;

use minefield::{Minefield, Outcome};
use tdfalcon::agent::{ACTION, Choice, Decision, LearnReport, REWARD, STATE, TdFalcon, Transition};
use tdfalcon::env::{Environment, Observation};
use tdfalcon_experiment::config::Config;
use tdfalcon_experiment::experiment::{ExperimentSpec, Scheme, field_seed};

/// Counts of one window of trials.
#[derive(Default)]
struct Window {
    outcomes: [usize; 3],
    steps: usize,
    explored: usize,
    exploited: usize,
    no_node: usize,
    /// Learning steps by where the update went, against the node that answered `(S, e_a)`.
    learned_read_node: usize,
    learned_other_node: usize,
    committed: usize,
    unanswered: usize,
    /// The `Q(s, a)` of the TD target differs from the answering node's Q.
    q_old_not_read: usize,
    /// The answering node's reward template fails the reward vigilance for the target
    /// `(q, 1 − q)` (it cannot learn it), and of those, because its reward box is wider than
    /// the vigilance allows for any target (`|w_R| < ρ_R`).
    answer_fails_reward: usize,
    answer_frozen: usize,
    /// Exploited steps into a mine, and the deciding node's Q on them.
    exploited_mine: usize,
    exploited_mine_q: f64,
    /// Exploited steps: the deciding node's Q minus the target it was then given.
    exploited_error: f64,
}

/// What happened to one node over the run.
#[derive(Default, Clone, Copy)]
struct NodeLog {
    decided: usize,
    answered_taken: usize,
    learned: usize,
    learned_when_answering: usize,
}

/// The options of the command line.
struct Options {
    spec: ExperimentSpec,
    scheme: Scheme,
    run: usize,
    window: usize,
    dump: Option<usize>,
}

fn options() -> anyhow::Result<(Options, Config)> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 6 {
        anyhow::bail!("usage: peract_trace CONFIG SCHEME SEED RUN TRIALS [WINDOW]");
    }
    let config = Config::load(std::path::Path::new(&args[1]), None)?;
    let scheme = Scheme::from_name(&args[2])?;
    let seed: u64 = args[3].parse()?;
    let run: usize = args[4].parse()?;
    let trials: usize = args[5].parse()?;
    let window: usize = args.get(6).map_or(Ok(200), |w| w.parse())?;
    let dump: Option<usize> = args.get(7).map(|t| t.parse()).transpose()?;
    let spec = ExperimentSpec {
        agent: config.agent.clone(),
        insert: config.rules,
        minefield: config.minefield.clone(),
        schemes: vec![scheme],
        runs: run + 1,
        trials,
        checkpoint: window,
        seed,
    };
    let options = Options {
        spec,
        scheme,
        run,
        window,
        dump,
    };
    Ok((options, config))
}

fn main() -> anyhow::Result<()> {
    let (o, config) = options()?;
    let (seed, run) = (o.spec.seed, o.run);
    let mut agent = o.spec.agent(o.scheme, run)?;
    let mut env = Minefield::new(config.minefield.clone())?;
    let mut counts = Counts {
        nodes: HashMap::new(),
        window: Window::default(),
        rho_reward: agent.params().reward.vigilance,
    };
    println!(
        "trial  success mine timeout | steps explored exploited no-node | learned: read-node other-node committed unanswered | q_old!=read | answer fails rho_R (box too wide) | mines exploited (their Q) | exploited Q - target | nodes"
    );
    for trial in 0..o.spec.trials {
        let dump = o.dump == Some(trial + 1);
        trace_trial(
            &mut agent,
            &mut env,
            field_seed(seed, run, trial),
            dump,
            &mut counts,
        )?;
        if (trial + 1) % o.window == 0 {
            counts.window.print(trial + 1, agent.node_count());
            counts.window = Window::default();
        }
    }
    print_ranked_nodes(&agent, counts.nodes)
}

/// What the trace counts: per node over the run, and per window.
struct Counts {
    nodes: HashMap<usize, NodeLog>,
    window: Window,
    rho_reward: f32,
}

/// One trial on the field of `field_seed`, counted (and every step printed when `dump`).
fn trace_trial(
    agent: &mut TdFalcon,
    env: &mut Minefield,
    field_seed: u64,
    dump: bool,
    counts: &mut Counts,
) -> anyhow::Result<()> {
    let mut current = Observation::for_env(env);
    let mut next = Observation::for_env(env);
    env.reset(field_seed, &mut current)?;
    let mut decision = agent.act(&current.state, &current.action_mask)?;
    let mut step_in_trial = 0;
    loop {
        step_in_trial += 1;
        let step = env.step(decision.action, &mut next)?;
        let done = step.terminated || step.truncated;
        let next_decision = if done {
            None
        } else {
            Some(agent.act(&next.state, &next.action_mask)?)
        };
        // Who answers (S, e_a) for the action taken: a read, changes nothing.
        let answer = agent.q_values(&current.state)?[decision.action];
        let answer_reward: Option<Vec<f32>> = match answer {
            Some((node, _)) => Some(agent.network().weights_iter(node, REWARD)?.collect()),
            None => None,
        };
        let transition = Transition {
            state: &current.state,
            action: decision.action,
            reward: step.reward,
            next_state: &next.state,
            next_mask: &next.action_mask,
            terminated: step.terminated,
            next_action: next_decision.map(|d| d.action),
            decided_by: decision.deciding_node(),
        };
        let before = dump.then(|| agent.clone());
        let report = agent.learn(&transition)?;
        if let Some(before) = &before {
            let taken = Taken {
                number: step_in_trial,
                state: &current.state,
                mask: &current.action_mask,
                decision,
                reward: step.reward,
                answer,
            };
            print_step(before, &taken, &report)?;
        }
        agent.end_step();
        counts.count(
            decision.choice,
            step.info.outcome,
            answer,
            answer_reward.as_deref(),
            &report,
        );
        match next_decision {
            Some(d) => {
                decision = d;
                std::mem::swap(&mut current, &mut next);
            }
            None => {
                agent.end_trial();
                let i = match step.info.outcome {
                    Some(Outcome::Success) => 0,
                    Some(Outcome::Mine) => 1,
                    _ => 2,
                };
                counts.window.outcomes[i] += 1;
                break;
            }
        }
    }
    Ok(())
}

/// A step taken, as the dump prints it.
struct Taken<'a> {
    number: usize,
    state: &'a [f32],
    mask: &'a [bool],
    decision: Decision,
    reward: f32,
    /// The node answering `(S, e_a)` for the action taken, and its Q.
    answer: Option<(usize, f32)>,
}

/// Print one step of the dumped trial, `before` the agent as it was before learning it.
fn print_step(before: &TdFalcon, t: &Taken<'_>, report: &LearnReport) -> anyhow::Result<()> {
    let describe = |node: usize| -> anyhow::Result<String> {
        if node >= before.node_count() {
            return Ok(format!("{node} (new)"));
        }
        let w: Vec<f32> = before.network().weights_iter(node, STATE)?.collect();
        let overlap: f32 = t.state.iter().zip(&w).map(|(x, w)| x.min(*w)).sum();
        let (s, wn): (f32, f32) = (t.state.iter().sum(), w.iter().sum());
        Ok(format!(
            "{node} m {:.3} cov {:.3} T_S {:.3} Q {:.3}",
            overlap / s,
            overlap / wn,
            overlap / (before.params().state.alpha + wn),
            before.node_q(node)?
        ))
    };
    let answers: Vec<String> = before
        .q_values(t.state)?
        .iter()
        .enumerate()
        .filter(|(a, _)| t.mask[*a])
        .map(|(a, v)| match v {
            Some((n, q)) => format!("{a}:{n}={q:.3}"),
            None => format!("{a}:-"),
        })
        .collect();
    println!(
        "  step {:3} [{}] action {} {:?} r {:.1} target {:.3} | answer {} | learned {}{}",
        t.number,
        answers.join(" "),
        t.decision.action,
        t.decision.choice,
        t.reward,
        report.q_new,
        match t.answer {
            Some((n, _)) => describe(n)?,
            None => "-".into(),
        },
        describe(report.node)?,
        if report.committed { " committed" } else { "" },
    );
    Ok(())
}

impl Counts {
    /// Count one learning step: how it was chosen, how its trial went on, the node answering
    /// `(S, e_a)` for the action taken (its Q and reward weights) and what learning did.
    fn count(
        &mut self,
        choice: Choice,
        outcome: Option<Outcome>,
        answer: Option<(usize, f32)>,
        answer_reward: Option<&[f32]>,
        report: &LearnReport,
    ) {
        let (w, nodes, rho_reward) = (&mut self.window, &mut self.nodes, self.rho_reward);
        w.steps += 1;
        match choice {
            Choice::Explored => w.explored += 1,
            Choice::NoNode => w.no_node += 1,
            Choice::Exploited { node } => {
                w.exploited += 1;
                nodes.entry(node).or_default().decided += 1;
                let q = answer.map_or(f32::NAN, |(_, q)| q);
                w.exploited_error += f64::from(q - report.q_new);
                if outcome == Some(Outcome::Mine) {
                    w.exploited_mine += 1;
                    w.exploited_mine_q += f64::from(q);
                }
            }
        }
        nodes.entry(report.node).or_default().learned += 1;
        match answer {
            None => w.unanswered += 1,
            Some((node, q)) => {
                nodes.entry(node).or_default().answered_taken += 1;
                if q != report.q_old {
                    w.q_old_not_read += 1;
                }
                if let Some(r) = answer_reward {
                    let t = report.q_new;
                    let matched = t.min(r[0]) + (1.0 - t).min(r[1]);
                    if matched < rho_reward {
                        w.answer_fails_reward += 1;
                        if r[0] + r[1] < rho_reward {
                            w.answer_frozen += 1;
                        }
                    }
                }
                if report.node == node {
                    w.learned_read_node += 1;
                    nodes.entry(node).or_default().learned_when_answering += 1;
                } else if report.committed {
                    w.committed += 1;
                } else {
                    w.learned_other_node += 1;
                }
            }
        }
    }
}

impl Window {
    /// Print the window's line, ending at trial `trials`.
    fn print(&self, trials: usize, node_count: usize) {
        let w = self;
        let answered = (w.steps - w.unanswered).max(1) as f64;
        let pct = |n: usize| 100.0 * n as f64 / answered;
        println!(
            "{:5}  {:4} {:4} {:4} | {:5} {:5} {:5} {:5} | {:5.1}% {:5.1}% {:5.1}% {:5} | {:5.1}% | {:5.1}% ({:5.1}%) | {:4} ({:.2}) | {:+.3} | {}",
            trials,
            w.outcomes[0],
            w.outcomes[1],
            w.outcomes[2],
            w.steps,
            w.explored,
            w.exploited,
            w.no_node,
            pct(w.learned_read_node),
            pct(w.learned_other_node),
            pct(w.committed),
            w.unanswered,
            pct(w.q_old_not_read),
            pct(w.answer_fails_reward),
            pct(w.answer_frozen),
            w.exploited_mine,
            w.exploited_mine_q / w.exploited_mine.max(1) as f64,
            w.exploited_error / w.exploited.max(1) as f64,
            node_count,
        );
    }
}

/// The nodes that decided most, with what happened to them.
fn print_ranked_nodes(agent: &TdFalcon, nodes: HashMap<usize, NodeLog>) -> anyhow::Result<()> {
    println!(
        "\nthe nodes that decided most (node, action, Q, reward template, |w_S|, decided, answered the action taken, learned, learned when answering):"
    );
    let mut ranked: Vec<(usize, NodeLog)> = nodes.into_iter().collect();
    ranked.sort_by_key(|(n, l)| (std::cmp::Reverse(l.decided), *n));
    for (node, log) in ranked.iter().take(12) {
        let action: Vec<f32> = agent.network().weights_iter(*node, ACTION)?.collect();
        let action = action.iter().position(|&x| x == 1.0);
        let state_norm: f32 = agent.network().weights_iter(*node, STATE)?.sum();
        let reward: Vec<f32> = agent.network().weights_iter(*node, REWARD)?.collect();
        println!(
            "  node {node:3}  action {action:?}  Q {:.3}  w_R ({:.3}, {:.3})  |w_S| {state_norm:.2}  decided {:6}  answered {:6}  learned {:6}  learned when answering {:6}",
            agent.node_q(*node)?,
            reward[0],
            reward[1],
            log.decided,
            log.answered_taken,
            log.learned,
            log.learned_when_answering,
        );
    }
    Ok(())
}
