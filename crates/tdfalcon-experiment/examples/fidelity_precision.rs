//! Fidelity of the readable extraction against its precision and simplification, on AV agents
//! of the default preset (runs 1..=RUNS of `tdfalcon experiment`, 3000 trials each): for each
//! setting, the rule count, the most conditions of a rule, the most decimals of a number and
//! the agreement of the rules (inserted into a fresh agent) with the network's greedy action
//! on 10 000 states of greedy evaluation episodes (the fields `tdfalcon eval --seed 1` meets).
//! Writes `fidelity.csv` and `fidelity.svg` into the directory given (default: the current one).
//!
//! ```sh
//! cargo run --release -p tdfalcon-experiment --example fidelity_precision -- docs/rules 10
//! ```

use std::path::PathBuf;

use anyhow::{Result, anyhow};
use minefield::{Minefield, MinefieldConfig};
use plotters::prelude::*;
use rayon::prelude::*;
use tdfalcon::agent::fidelity::{evaluation_states, extract_and_simplify, fidelity};
use tdfalcon::agent::{TdFalconParams, train};
use tdfalcon::rules::{Contradictions, ExtractOptions, InsertOptions, Rule, SimplifyOptions};
use tdfalcon_experiment::experiment::{agent_seed, derive_seed, field_seed, minefield_agent};

const TRIALS: usize = 3000;
const STATES: usize = 10_000;
const SEED: u64 = 1;
/// The evaluation stream of `tdfalcon eval` (its fields never train an agent).
const EVAL_STREAM: u64 = 3;

/// One agent under one setting: rules, most conditions, most decimals, agreement.
type Measured = (usize, usize, usize, f64);

/// One extraction setting.
#[derive(Clone, Copy)]
struct Setting {
    name: &'static str,
    decimals: u32,
    widen: bool,
    tolerance: f32,
    prune: bool,
    merge: bool,
    top: Option<usize>,
}

fn decimals_of(x: f32) -> usize {
    let s = x.to_string();
    s.split_once('.').map_or(0, |(_, d)| d.len())
}

fn numbers(rule: &Rule) -> Vec<f32> {
    use tdfalcon::rules::{Test, Value};
    let mut out = vec![rule.reward];
    for c in &rule.conditions {
        match &c.test {
            Test::Is(Value::Number(v)) | Test::IsNot(Value::Number(v)) => out.push(*v),
            Test::Within { low, high } => out.extend([*low, *high]),
            Test::AtMost(v) | Test::AtLeast(v) => out.push(*v),
            _ => {}
        }
    }
    out
}

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let dir = PathBuf::from(args.next().unwrap_or_else(|| ".".into()));
    let runs: usize = args.next().map_or(Ok(10), |s| s.parse())?;
    let params = TdFalconParams::default();
    let settings = settings();
    // (setting, run) → (rules, max conditions, max decimals, agreement)
    let rows: Vec<Vec<Measured>> = (0..runs)
        .into_par_iter()
        .map(|run| measure_run(&params, run, &settings))
        .collect::<Result<_>>()?;
    let (csv, summary) = summary(&settings, &rows, runs);
    print!("{csv}");
    std::fs::write(dir.join("fidelity.csv"), &csv)?;
    std::fs::write(dir.join("fidelity.svg"), plot(&summary, runs)?)?;
    Ok(())
}

/// The extraction settings compared: 0 to 4 decimals, then simplifications at 2 decimals.
fn settings() -> Vec<Setting> {
    let mut settings: Vec<Setting> = (0..=4)
        .map(|decimals| Setting {
            name: [
                "0 decimals",
                "1 decimal",
                "2 decimals",
                "3 decimals",
                "4 decimals",
            ][decimals as usize],
            decimals,
            widen: false,
            tolerance: 0.05,
            prune: false,
            merge: false,
            top: None,
        })
        .collect();
    let two = |name, prune, merge, top| Setting {
        name,
        decimals: 2,
        widen: false,
        tolerance: 0.05,
        prune,
        merge,
        top,
    };
    settings.extend([
        two("2 dec. + prune", true, false, None),
        two("2 dec. + prune + merge", true, true, None),
        two("2 dec. + top 20", false, false, Some(20)),
        two("2 dec. + top 10", false, false, Some(10)),
        Setting {
            widen: true,
            ..two("2 dec. widened", false, false, None)
        },
        Setting {
            widen: true,
            decimals: 1,
            ..two("1 decimal widened", false, false, None)
        },
        Setting {
            tolerance: 0.07,
            ..two("2 dec. + tolerance 0.07", false, false, None)
        },
        Setting {
            tolerance: 0.07,
            ..two("2 dec. + tolerance 0.07 + prune", true, false, None)
        },
    ]);
    settings
}

/// Train run `run`'s AV agent and measure every setting's rules on it.
fn measure_run(params: &TdFalconParams, run: usize, settings: &[Setting]) -> Result<Vec<Measured>> {
    let schema = minefield::schema();
    let mut agent = minefield_agent(params.clone(), agent_seed(SEED, run))?;
    let mut env = Minefield::new(MinefieldConfig::default())?;
    train(
        &mut agent,
        &mut env,
        TRIALS,
        |t| field_seed(SEED, run, t),
        |_, _, _| {},
    )?;
    let states = evaluation_states(&agent, &mut env, STATES, 1_000_000, |t| {
        derive_seed(SEED, EVAL_STREAM, t as u64)
    })?;
    let insert = InsertOptions {
        contradictions: Contradictions::LaterWins,
        ..InsertOptions::default()
    };
    settings
        .iter()
        .map(|s| {
            let extract = ExtractOptions {
                decimals: s.decimals,
                widen_bounds: s.widen,
                dont_care_tolerance: s.tolerance,
                ..ExtractOptions::default()
            };
            let simplify = SimplifyOptions {
                prune_unused: s.prune,
                merge: s.merge,
                top: s.top,
                ..SimplifyOptions::default()
            };
            let rules: Vec<Rule> =
                extract_and_simplify(&agent, &schema, &states, &extract, &simplify)?
                    .into_iter()
                    .map(|r| r.rule)
                    .collect();
            let f = fidelity(&agent, &schema, &rules, &insert, &states)?;
            let conditions = rules.iter().map(|r| r.conditions.len()).max().unwrap_or(0);
            let decimals = rules
                .iter()
                .flat_map(numbers)
                .map(decimals_of)
                .max()
                .unwrap_or(0);
            Ok((rules.len(), conditions, decimals, f.agreement()))
        })
        .collect()
}

/// The CSV table of the settings over the runs, and per setting its mean and least fidelity.
fn summary<'a>(
    settings: &'a [Setting],
    rows: &[Vec<Measured>],
    runs: usize,
) -> (String, Vec<(&'a Setting, f64, f64)>) {
    let mut csv = String::from(
        "setting,runs,mean_rules,max_rules,max_conditions,max_decimals,mean_fidelity,min_fidelity\n",
    );
    let mut summary = Vec::new();
    for (i, s) in settings.iter().enumerate() {
        let col: Vec<_> = rows.iter().map(|r| r[i]).collect();
        let mean = |f: &dyn Fn(&Measured) -> f64| col.iter().map(f).sum::<f64>() / col.len() as f64;
        let max_rules = col.iter().map(|c| c.0).max().unwrap_or(0);
        let max_cond = col.iter().map(|c| c.1).max().unwrap_or(0);
        let max_dec = col.iter().map(|c| c.2).max().unwrap_or(0);
        let min_fid = col.iter().map(|c| c.3).fold(1.0, f64::min);
        let mean_fid = mean(&|c| c.3);
        csv += &format!(
            "{},{runs},{:.1},{max_rules},{max_cond},{max_dec},{:.4},{:.4}\n",
            s.name,
            mean(&|c| c.0 as f64),
            mean_fid,
            min_fid
        );
        summary.push((s, mean_fid, min_fid));
    }
    (csv, summary)
}

/// The SVG plot of fidelity against the decimals (the first five settings).
fn plot(summary: &[(&Setting, f64, f64)], runs: usize) -> Result<String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (720, 420)).into_drawing_area();
        let err = |e: &dyn std::fmt::Display| anyhow!("{e}");
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let lo = summary.iter().map(|s| s.2).fold(1.0, f64::min).min(0.9) * 100.0;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("Fidelity of the readable rules against precision ({runs} AV agents)"),
                ("sans-serif", 20),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(56)
            .build_cartesian_2d(-0.2f64..4.2, (lo - 1.0)..100.5)
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc("decimals of bounds and REWARD")
            .y_desc("agreement with the network (%)")
            .x_labels(5)
            .x_label_formatter(&|x| format!("{x:.0}"))
            .draw()
            .map_err(|e| err(&e))?;
        let by_decimals = || summary.iter().take(5);
        for (label, pick, c) in [
            ("mean over agents", 1usize, RGBColor(31, 119, 180)),
            ("worst agent", 2, RGBColor(214, 39, 40)),
        ] {
            let pts: Vec<(f64, f64)> = by_decimals()
                .map(|s| {
                    let v = if pick == 1 { s.1 } else { s.2 };
                    (s.0.decimals as f64, v * 100.0)
                })
                .collect();
            chart
                .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
                .map_err(|e| err(&e))?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                });
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 4, c.filled())))
                .map_err(|e| err(&e))?;
        }
        chart
            .configure_series_labels()
            .border_style(BLACK)
            .background_style(WHITE.mix(0.9))
            .position(SeriesLabelPosition::LowerRight)
            .draw()
            .map_err(|e| err(&e))?;
        root.present().map_err(|e| err(&e))?;
    }
    Ok(svg)
}
