//! Trace one run of a scheme trial by trial: the outcome, who decided the steps (rule nodes,
//! learned nodes, exploration, no node) and, at chosen trials, every step of the trial with
//! the deciding node's provenance and Q, and the Q and trust of every rule node. At an explored
//! or no-node step the line adds the Q that knowledge-based exploration predicted for the
//! action taken and the rules whose antecedent held and whose action it was, both as the agent
//! stood at the start of the trial.
//! usage: cargo run --release -p tdfalcon-experiment --example trace_run -- CONFIG SCHEME RUN TRIALS [TRACED...]
//! (RUN counts from 1, as in `report.md`; TRACED are trial numbers counting from 1.)
use minefield::{Minefield, Move, Outcome};
use tdfalcon::agent::{Choice, Mode, TdFalcon, run_episode};
use tdfalcon_experiment::config::Config;
use tdfalcon_experiment::experiment::{ExperimentSpec, Scheme, field_seed};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 5 {
        anyhow::bail!("usage: trace_run CONFIG SCHEME RUN TRIALS [TRACED...]");
    }
    let config = Config::load(std::path::Path::new(&args[1]), None)?;
    let scheme = Scheme::from_name(&args[2])?;
    let run = args[3].parse::<usize>()?.saturating_sub(1);
    let trials: usize = args[4].parse()?;
    let traced: Vec<usize> = args[5..]
        .iter()
        .map(|a| a.parse())
        .collect::<Result<_, _>>()?;
    let spec = ExperimentSpec::from_config(&config)?;
    let mut agent = spec.agent(scheme, run)?;
    let mut env = Minefield::new(config.minefield.clone())?;
    println!("trial outcome steps explored rule learned none eps nodes");
    for trial in 0..trials {
        let verbose = traced.contains(&(trial + 1));
        if verbose {
            print_rule_nodes(&agent)?;
        }
        let mut counts = [0usize; 4];
        let mut lines = Vec::new();
        let before = agent.clone();
        let ep = run_episode(
            &mut agent,
            &mut env,
            field_seed(spec.seed, run, trial),
            Mode::Learn,
            |s| {
                let mut who = count_decider(&before, s.choice, &mut counts);
                if verbose && !matches!(s.choice, Choice::Exploited { .. }) {
                    who.push_str(&advice(&before, s.state, s.action));
                }
                if verbose {
                    lines.push(format!(
                        "    {:>2} {} {:<13} -> {:<13} {}",
                        s.info.steps,
                        sonar(s.state),
                        bearing(s.state),
                        Move::ALL[s.action].name(),
                        who
                    ));
                }
            },
        )?;
        let outcome = match ep.last_info.outcome {
            Some(Outcome::Success) => "success",
            Some(Outcome::Mine) => "mine",
            _ => "timeout",
        };
        println!(
            "{} {outcome} {} {} {} {} {} {:.3} {}",
            trial + 1,
            ep.steps,
            counts[0],
            counts[1],
            counts[2],
            counts[3],
            agent.epsilon(),
            agent.node_count()
        );
        for l in lines {
            println!("{l}");
        }
    }
    print_rule_nodes(&agent)
}

/// Who decided a step, counted in `counts` (explored, rule node, learned node, no node).
fn count_decider(agent: &TdFalcon, choice: Choice, counts: &mut [usize; 4]) -> String {
    match choice {
        Choice::Explored => {
            counts[0] += 1;
            "explored".to_string()
        }
        Choice::NoNode => {
            counts[3] += 1;
            "no node".to_string()
        }
        Choice::Exploited { node } => {
            let rule = agent.is_rule_node(node);
            counts[if rule { 1 } else { 2 }] += 1;
            let q = agent.node_q(node).unwrap_or(f32::NAN);
            let prov = agent.provenance(node).map_or("?".into(), |p| p.to_string());
            format!("node {node} Q {q:.3} {prov}")
        }
    }
}

/// For an explored or no-node step: the predicted Q of `action` and the rules advising it.
fn advice(agent: &TdFalcon, state: &[f32], action: usize) -> String {
    let predicted = agent
        .predicted_q(state)
        .ok()
        .and_then(|p| p.get(action).copied().flatten())
        .map_or("untried".to_string(), |q| format!("{q:.2}"));
    let advising: Vec<String> = agent
        .rule_nodes()
        .into_iter()
        .filter(|&n| agent.advises(state, n, action).unwrap_or(false))
        .map(|n| agent.provenance(n).map_or("?".into(), |p| p.to_string()))
        .collect();
    format!(
        " predicted {predicted} advised by [{}]",
        advising.join(", ")
    )
}

/// The five sonar readings (the first of each complement pair), `1` an adjacent obstacle.
fn sonar(state: &[f32]) -> String {
    (0..5)
        .map(|i| format!("{:.1}", state[2 * i]))
        .collect::<Vec<_>>()
        .join(" ")
}

/// The target bearing (the one-hot tail of the state).
fn bearing(state: &[f32]) -> &'static str {
    let names = [
        "Front",
        "DiagRight",
        "Right",
        "DiagBackRight",
        "Back",
        "DiagBackLeft",
        "Left",
        "DiagLeft",
    ];
    state[10..]
        .iter()
        .position(|&v| v >= 1.0)
        .map_or("?", |i| names[i])
}

fn print_rule_nodes(agent: &TdFalcon) -> anyhow::Result<()> {
    for node in agent.rule_nodes() {
        println!(
            "  rule node {node}: Q {:.3} trust {:.3} selections {} {}",
            agent.node_q(node)?,
            agent.trust(node),
            agent.selection_count(node),
            agent.provenance(node).map_or("?".into(), |p| p.to_string())
        );
    }
    Ok(())
}
