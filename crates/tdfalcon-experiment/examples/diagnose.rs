//! Diagnose one run: train a scheme's run under a config and print, at chosen trials, the
//! window's outcomes, the network as rules and one greedy episode.
//! usage: cargo run --release -p tdfalcon-experiment --example diagnose -- CONFIG SCHEME RUN TRIAL [TRIAL...]
use minefield::{Minefield, Outcome};
use tdfalcon::agent::{Mode, TdFalcon, run_episode, train};
use tdfalcon::rules::Schema;
use tdfalcon_experiment::config::Config;
use tdfalcon_experiment::experiment::{ExperimentSpec, Scheme, field_seed};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let config = Config::load(std::path::Path::new(&args[1]), None)?;
    let scheme = Scheme::from_name(&args[2])?;
    let run: usize = args[3].parse()?;
    let stops: Vec<usize> = args[4..]
        .iter()
        .map(|a| a.parse())
        .collect::<Result<_, _>>()?;
    let spec = ExperimentSpec {
        agent: config.agent.clone(),
        insert: config.rules,
        minefield: config.minefield.clone(),
        schemes: vec![scheme],
        runs: 1,
        trials: 3000,
        checkpoint: 200,
        seed: config.experiment.seed,
    };
    let mut agent = spec.agent(scheme, run)?;
    let mut env = Minefield::new(config.minefield.clone())?;
    let mut probe_env = Minefield::new(config.minefield.clone())?;
    let mut outcomes = [0usize; 3];
    let schema = minefield::schema();
    let trials = stops.iter().copied().max().unwrap_or(0);
    let seed_of = |trial| field_seed(spec.seed, run, trial);
    let mut failure = None;
    train(&mut agent, &mut env, trials, seed_of, |trial, e, agent| {
        match e.last_info.outcome {
            Some(Outcome::Success) => outcomes[0] += 1,
            Some(Outcome::Mine) => outcomes[1] += 1,
            _ => outcomes[2] += 1,
        }
        if stops.contains(&(trial + 1)) {
            println!(
                "== trial {}: success/mine/timeout since last stop {:?}, eps {:.3}, nodes {}",
                trial + 1,
                outcomes,
                agent.epsilon(),
                agent.node_count()
            );
            outcomes = [0; 3];
            if let Err(e) = print_stop(agent, &schema, &mut probe_env) {
                failure.get_or_insert(e);
            }
        }
    })?;
    failure.map_or(Ok(()), Err)
}

/// The network as rules, then one greedy episode (which changes nothing in the agent).
fn print_stop(agent: &TdFalcon, schema: &Schema, env: &mut Minefield) -> anyhow::Result<()> {
    for r in agent.extract_rules(schema, &tdfalcon::rules::ExtractOptions::default())? {
        println!(
            "  {}  [selections {}]",
            r.rule,
            agent.selection_count(r.node)
        );
    }
    let mut probe = agent.clone();
    let ep = run_episode(&mut probe, env, 999_999, Mode::Evaluate, |s| {
        println!(
            "  step action {} {:?} reward {}",
            s.action, s.choice, s.reward
        );
    })?;
    println!(
        "  greedy probe: {:?} in {} steps",
        ep.last_info.outcome, ep.steps
    );
    Ok(())
}
