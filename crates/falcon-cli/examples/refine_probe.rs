//! Probe: does learning drive a deliberately wrong rule down?
//! usage: cargo run --release -p falcon-cli --example refine_probe -- [CONFIG]
use falcon::agent::{Mode, Preset, TdFalcon, run_episode};
use falcon::rules::{InsertOptions, VerdictThresholds, parse_rules, render_refinement};
use falcon_cli::config::Config;
use falcon_cli::experiment::{RULES_P1, field_seed};
use minefield::Minefield;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let config = match args.get(1) {
        Some(p) => Config::load(std::path::Path::new(p), None)?,
        None => Config::from_preset(Preset::Default),
    };
    let schema = minefield::schema();
    let mut rules =
        parse_rules(&schema, "p1.rules", RULES_P1).map_err(|e| anyhow::anyhow!("{e}"))?;
    rules.extend(
        parse_rules(
            &schema,
            "wrong.rules",
            "WRONG: IF FrontSonar = 1 AND TargetBearing = Front THEN Move Front (REWARD = 1)\n",
        )
        .map_err(|e| anyhow::anyhow!("{e}"))?,
    );
    let mut agent = TdFalcon::new(config.agent.clone(), 18, 5, 7)?;
    let opts: InsertOptions = config.rules;
    agent
        .insert_rules(&schema, &rules, &opts)
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut env = Minefield::new(config.minefield.clone())?;
    for trial in 0..1000 {
        run_episode(
            &mut agent,
            &mut env,
            field_seed(3, 0, trial),
            Mode::Learn,
            |_| {},
        )?;
        if [10, 50, 200, 1000].contains(&(trial + 1)) {
            println!("== after {} trials", trial + 1);
            print!(
                "{}",
                render_refinement(&agent.refinement_report(&VerdictThresholds::default())?)
            );
        }
    }
    Ok(())
}
