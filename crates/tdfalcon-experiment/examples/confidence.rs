//! What stating a rule's CONFIDENCE does under rule trust: the W rules (deliberately wrong)
//! and P1 + W, inserted as written or with every W rule marked doubtful (0.3) or sure
//! (0.99), each run exactly as the experiment runs its schemes (the same agent and field
//! seeds, so run r of every variant meets the same fields).
//!
//! usage: cargo run --release -p tdfalcon-experiment --example confidence -- [PRESET [SEED [RUNS]]]
//! (defaults: trust, 1, 30). Prints one table row per variant: success % (mean ± 95 % CI)
//! at 200, 1000 and 3000 trials, the area under the success curve over trials 1–1000, the
//! runs below 80 % at the last checkpoint, and the worst run.
use std::ops::ControlFlow;

use anyhow::{Context, Result, anyhow};
use rayon::prelude::*;
use tdfalcon::agent::Preset;
use tdfalcon::rules::Rule;
use tdfalcon_experiment::config::Config;
use tdfalcon_experiment::experiment::{
    ExperimentResult, ExperimentSpec, RunResult, Scheme, agent_seed, mean_ci95, minefield_agent,
};

/// A rule set: P1 as written (if any), then W with `confidence` on every W rule.
struct Variant {
    name: &'static str,
    scheme: Scheme,
    with_p1: bool,
    confidence: Option<f32>,
}

const VARIANTS: [Variant; 6] = [
    Variant {
        name: "W as written",
        scheme: Scheme::WAv,
        with_p1: false,
        confidence: None,
    },
    Variant {
        name: "W, CONFIDENCE 0.3",
        scheme: Scheme::WAv,
        with_p1: false,
        confidence: Some(0.3),
    },
    Variant {
        name: "W, CONFIDENCE 0.99",
        scheme: Scheme::WAv,
        with_p1: false,
        confidence: Some(0.99),
    },
    Variant {
        name: "P1 + W as written",
        scheme: Scheme::P1WAv,
        with_p1: true,
        confidence: None,
    },
    Variant {
        name: "P1 + W, W at 0.3",
        scheme: Scheme::P1WAv,
        with_p1: true,
        confidence: Some(0.3),
    },
    Variant {
        name: "P1 + W, W at 0.99",
        scheme: Scheme::P1WAv,
        with_p1: true,
        confidence: Some(0.99),
    },
];

fn rules_of(v: &Variant) -> Result<Vec<Rule>> {
    let mut rules = if v.with_p1 {
        Scheme::P1Av.rules()?
    } else {
        Vec::new()
    };
    for rule in Scheme::WAv.rules()? {
        rules.push(match v.confidence {
            Some(c) => rule.with_confidence(c),
            None => rule,
        });
    }
    Ok(rules)
}

fn run(spec: &ExperimentSpec, v: &Variant, run: usize) -> Result<RunResult> {
    let mut agent = minefield_agent(spec.agent.clone(), agent_seed(spec.seed, run))?;
    agent
        .insert_rules(&minefield::schema(), &rules_of(v)?, &spec.insert)
        .map_err(|e| anyhow!("{}: {e}", v.name))?;
    spec.run_agent(agent, v.scheme, run, &|| ControlFlow::Continue(()))
}

fn pct(x: Option<(f64, f64)>) -> String {
    x.map_or("–".into(), |(m, c)| {
        format!("{:.1} ± {:.1}", 100.0 * m, 100.0 * c)
    })
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let preset = args.first().map_or("trust", String::as_str);
    let preset = Preset::from_name(preset).with_context(|| format!("no preset {preset}"))?;
    let seed: u64 = args.get(1).map_or(Ok(1), |s| s.parse())?;
    let runs: usize = args.get(2).map_or(Ok(30), |s| s.parse())?;
    let mut config = Config::from_preset(preset);
    config.experiment.seed = seed;
    config.experiment.runs = runs;
    let spec = ExperimentSpec::from_config(&config)?;
    println!(
        "{} preset, seed {seed}, {runs} runs × {} trials\n",
        preset.name(),
        spec.trials
    );
    println!("| rules | 200 | 1000 | 3000 | AUC 1–1000 | collapsed (<80 %) | worst |");
    println!("|---|---|---|---|---|---|---|");
    for v in &VARIANTS {
        let results: Result<Vec<RunResult>> = (0..runs)
            .into_par_iter()
            .map(|r| run(&spec, v, r))
            .collect();
        let result = ExperimentResult {
            runs: results?,
            wall_time: Default::default(),
        };
        let at = |trial: usize| {
            let rates: Vec<f64> = result
                .runs
                .iter()
                .filter_map(|r| r.checkpoints.iter().find(|c| c.trial == trial))
                .map(|c| c.success_rate)
                .collect();
            mean_ci95(&rates)
        };
        let finals = result.finals(v.scheme);
        let collapsed = finals.iter().filter(|&&f| f < 0.8).count();
        let worst = finals.iter().copied().fold(f64::INFINITY, f64::min);
        println!(
            "| {} | {} | {} | {} | {} | {collapsed} of {runs} | {:.1} |",
            v.name,
            pct(at(200)),
            pct(at(1000)),
            pct(at(spec.trials)),
            pct(result.area_under_success_ci(v.scheme, 1000)),
            100.0 * worst,
        );
    }
    Ok(())
}
