//! What `tdfalcon experiment` writes: CSV files, the paper's three figures as SVG, and
//! `report.md` with the checkpoints next to the paper's figures.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result, anyhow};
use plotters::prelude::*;

use crate::experiment::{ExperimentResult, Scheme, SummaryRow};

/// The paper's success rates (Fig. 3, docs/concepts/minefield.md §6) where the text gives them, in %.
pub fn paper_success(scheme: Scheme, trial: usize) -> Option<&'static str> {
    match (scheme, trial) {
        (Scheme::Av, 200) => Some("19.3"),
        (Scheme::Av, 2000) => Some("~87 (plateau from ~2200)"),
        (Scheme::Av, 3000) => Some("87.3"),
        (Scheme::P1Av, 200) => Some("82.1"),
        (Scheme::P1Av, 1000 | 2000) => Some("~93"),
        (Scheme::P1Av, 3000) => Some("~93"),
        (Scheme::P1P2Av, 200) => Some("91.1"),
        (Scheme::P1P2Av, 600 | 1000 | 2000 | 3000) => Some("~97"),
        (Scheme::NAv, 2000) => Some("~88 (stable from ~1800)"),
        (Scheme::NAv, 3000) => Some("~88"),
        (Scheme::P1NAv, 200) => Some("80.5"),
        (Scheme::P1NAv, 3000) => Some("between P1-AV and P1P2-AV"),
        _ => None,
    }
}

/// The paper's node counts (Fig. 5) where the text gives them.
pub fn paper_nodes(scheme: Scheme, trial: usize) -> Option<&'static str> {
    match (scheme, trial) {
        (Scheme::P1Av, 200) => Some("~27"),
        (Scheme::P1NAv, 200) => Some("~33"),
        _ => None,
    }
}

/// The checkpoints the report tabulates.
pub const REPORT_CHECKPOINTS: [usize; 5] = [200, 600, 1000, 2000, 3000];

/// A run counts as collapsed when its final success rate is below this.
pub const COLLAPSE_THRESHOLD: f64 = 0.8;

const COLOURS: [RGBColor; 9] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
];

fn colour(scheme: Scheme) -> RGBColor {
    let i = Scheme::KNOWN.iter().position(|&s| s == scheme).unwrap_or(0);
    COLOURS[i % COLOURS.len()]
}

/// Which measure a figure shows.
#[derive(Debug, Clone, Copy)]
pub enum Measure {
    /// Success rate in % (Fig. 3).
    Success,
    /// Normalized step (Fig. 4).
    NormalizedStep,
    /// Node count (Fig. 5).
    Nodes,
}

impl Measure {
    fn value(self, row: &SummaryRow) -> Option<(f64, f64)> {
        match self {
            Measure::Success => Some((row.success_mean * 100.0, row.success_ci95 * 100.0)),
            Measure::NormalizedStep => row.normalized_step_mean.zip(row.normalized_step_ci95),
            Measure::Nodes => Some((row.nodes_mean, row.nodes_ci95)),
        }
    }

    fn label(self) -> &'static str {
        match self {
            Measure::Success => "success rate (%)",
            Measure::NormalizedStep => "normalized step",
            Measure::Nodes => "number of nodes",
        }
    }

    fn title(self) -> &'static str {
        match self {
            Measure::Success => "Success rate (Fig. 3)",
            Measure::NormalizedStep => "Normalized step (Fig. 4)",
            Measure::Nodes => "Network size (Fig. 5)",
        }
    }
}

/// Draw one figure: a line per scheme with its 95 % confidence band.
pub fn plot(result: &ExperimentResult, measure: Measure, path: &Path) -> Result<()> {
    let rows = result.summary();
    let max_trial = rows.iter().map(|r| r.trial).max().unwrap_or(1) as f64;
    let values: Vec<(f64, f64)> = rows.iter().filter_map(|r| measure.value(r)).collect();
    let (lo, hi) = match measure {
        Measure::Success => (0.0, 100.0),
        _ => {
            let hi = values.iter().map(|(m, c)| m + c).fold(0.0f64, f64::max);
            let lo = values.iter().map(|(m, c)| m - c).fold(hi, f64::min);
            let lo = if matches!(measure, Measure::NormalizedStep) {
                lo.min(1.0)
            } else {
                0.0
            };
            (lo, (hi * 1.05).max(lo + 1.0))
        }
    };
    let mut svg = String::new();
    draw(result, measure, &rows, max_trial, (lo, hi), &mut svg)
        .map_err(|e| anyhow!("cannot draw {}: {e}", path.display()))?;
    tdfalcon::persist::write_atomically(path, svg.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))
}

fn draw(
    result: &ExperimentResult,
    measure: Measure,
    rows: &[SummaryRow],
    max_trial: f64,
    (lo, hi): (f64, f64),
    svg: &mut String,
) -> Result<()> {
    let root = SVGBackend::with_string(svg, (720, 480)).into_drawing_area();
    let err = |e: &dyn std::fmt::Display| anyhow!("{e}");
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(measure.title(), ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..max_trial, lo..hi)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("trials")
        .y_desc(measure.label())
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&|y| match measure {
            Measure::NormalizedStep => format!("{y:.2}"),
            _ => format!("{y:.0}"),
        })
        .draw()
        .map_err(|e| err(&e))?;
    for scheme in result.schemes() {
        let points: Vec<(f64, f64, f64)> = rows
            .iter()
            .filter(|r| r.scheme == scheme)
            .filter_map(|r| measure.value(r).map(|(m, c)| (r.trial as f64, m, c)))
            .collect();
        let c = colour(scheme);
        let mut band: Vec<(f64, f64)> = points.iter().map(|&(x, m, ci)| (x, m + ci)).collect();
        band.extend(points.iter().rev().map(|&(x, m, ci)| (x, m - ci)));
        chart
            .draw_series(std::iter::once(Polygon::new(band, c.mix(0.18).filled())))
            .map_err(|e| err(&e))?;
        chart
            .draw_series(LineSeries::new(
                points.iter().map(|&(x, m, _)| (x, m)),
                c.stroke_width(2),
            ))
            .map_err(|e| err(&e))?
            .label(scheme.name())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .border_style(BLACK)
        .background_style(WHITE.mix(0.9))
        .position(match measure {
            Measure::Success => SeriesLabelPosition::LowerRight,
            _ => SeriesLabelPosition::UpperRight,
        })
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

/// What the report states about how the numbers were made.
pub struct ReportContext<'a> {
    /// The full configuration, as TOML.
    pub config_toml: &'a str,
    /// The command line that produced it.
    pub command: &'a str,
    /// Threads used.
    pub threads: usize,
}

fn pct(v: f64) -> String {
    format!("{:.1}", v * 100.0)
}

/// `report.md`.
pub fn report_markdown(result: &ExperimentResult, ctx: &ReportContext<'_>) -> String {
    let rows = result.summary();
    let mut out = String::new();
    let runs = result
        .schemes()
        .first()
        .map_or(0, |&s| result.runs_of(s).count());
    let _ = writeln!(
        out,
        "# TD-FALCON on the minefield: the paper's experiment\n"
    );
    let _ = writeln!(
        out,
        "tdfalcon {} · {} runs per scheme · wall time {:.1} s on {} threads\n",
        env!("CARGO_PKG_VERSION"),
        runs,
        result.wall_time.as_secs_f64(),
        ctx.threads
    );
    let _ = writeln!(out, "Command: `{}`\n", ctx.command);
    let _ = writeln!(
        out,
        "## Success rate (%), mean ± 95 % CI over runs, beside the paper (Fig. 3)\n"
    );
    let _ = writeln!(
        out,
        "| scheme | trial | success % | paper % | normalized step | nodes | paper nodes |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|");
    for scheme in result.schemes() {
        for row in rows.iter().filter(|r| r.scheme == scheme) {
            if !REPORT_CHECKPOINTS.contains(&row.trial) {
                continue;
            }
            let step = match (row.normalized_step_mean, row.normalized_step_ci95) {
                (Some(m), Some(c)) => format!("{m:.2} ± {c:.2}"),
                _ => "–".into(),
            };
            let _ = writeln!(
                out,
                "| {} | {} | {} ± {} | {} | {} | {:.1} ± {:.1} | {} |",
                scheme.name(),
                row.trial,
                pct(row.success_mean),
                pct(row.success_ci95),
                paper_success(scheme, row.trial).unwrap_or("–"),
                step,
                row.nodes_mean,
                row.nodes_ci95,
                paper_nodes(scheme, row.trial).unwrap_or("–"),
            );
        }
    }
    benchmark_table(result, &rows, &mut out);
    finals_table(result, &mut out);
    let _ = writeln!(
        out,
        "\n## Figures\n\n![success](success.svg)\n![normalized step](steps.svg)\n![nodes](nodes.svg)\n"
    );
    let _ = writeln!(out, "## Parameters\n\n```toml\n{}```", ctx.config_toml);
    out
}

/// The checkpoints of the rule-integration benchmark (docs/results/knowledge.md).
const BENCHMARK_CHECKPOINTS: [usize; 4] = [200, 600, 1000, 3000];
/// The trials the area under the success curve is taken over.
const AREA_TRIALS: usize = 1000;

/// One line per scheme: success at the benchmark's checkpoints, the area under the success
/// curve over the first 1000 trials and the final node count (a section of `report.md`).
fn benchmark_table(result: &ExperimentResult, rows: &[SummaryRow], out: &mut String) {
    let _ = writeln!(
        out,
        "\n## Per scheme: success (%) at 200, 600, 1000, 3000 trials, area under the success \
         curve over trials 1–{AREA_TRIALS} (%), final nodes\n"
    );
    let _ = writeln!(
        out,
        "| scheme | 200 | 600 | 1000 | 3000 | AUC 1–{AREA_TRIALS} | nodes |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|");
    for scheme in result.schemes() {
        let of = |trial: usize| {
            rows.iter()
                .find(|r| r.scheme == scheme && r.trial == trial)
                .map_or("–".to_string(), |r| {
                    format!("{} ± {}", pct(r.success_mean), pct(r.success_ci95))
                })
        };
        let cells: Vec<String> = BENCHMARK_CHECKPOINTS.iter().map(|&t| of(t)).collect();
        let auc = result
            .area_under_success_ci(scheme, AREA_TRIALS)
            .map_or("–".to_string(), |(m, c)| {
                format!("{} ± {}", pct(m), pct(c))
            });
        let nodes = rows
            .iter()
            .rfind(|r| r.scheme == scheme)
            .map_or("–".to_string(), |r| {
                format!("{:.1} ± {:.1}", r.nodes_mean, r.nodes_ci95)
            });
        let _ = writeln!(
            out,
            "| {} | {} | {auc} | {nodes} |",
            scheme.name(),
            cells.join(" | ")
        );
    }
}

/// The per-run final success rates of every scheme (a section of `report.md`).
fn finals_table(result: &ExperimentResult, out: &mut String) {
    let _ = writeln!(
        out,
        "\n## Per-run final success rates (%)\n\nA mean hides a bimodal outcome, so every run's \
         last checkpoint is listed; a run below {:.0} % counts as collapsed.\n",
        COLLAPSE_THRESHOLD * 100.0
    );
    let _ = writeln!(out, "| scheme | collapsed | min | median | finals |");
    let _ = writeln!(out, "|---|---|---|---|---|");
    for scheme in result.schemes() {
        let finals = result.finals(scheme);
        let mut sorted = finals.clone();
        sorted.sort_by(f64::total_cmp);
        let collapsed = finals.iter().filter(|&&f| f < COLLAPSE_THRESHOLD).count();
        let median = sorted.get(sorted.len() / 2).copied().unwrap_or(f64::NAN);
        let list: Vec<String> = finals
            .iter()
            .map(|&f| format!("{:.0}", f * 100.0))
            .collect();
        let _ = writeln!(
            out,
            "| {} | {} of {} | {} | {} | {} |",
            scheme.name(),
            collapsed,
            finals.len(),
            pct(sorted.first().copied().unwrap_or(f64::NAN)),
            pct(median),
            list.join(" ")
        );
    }
}

/// Write every output file into `dir` (created if needed).
pub fn write_all(result: &ExperimentResult, ctx: &ReportContext<'_>, dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let write = |name: &str, text: String| -> Result<()> {
        let path = dir.join(name);
        tdfalcon::persist::write_atomically(&path, text.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))
    };
    write("curves.csv", result.curves_csv())?;
    write("summary.csv", result.summary_csv())?;
    plot(result, Measure::Success, &dir.join("success.svg"))?;
    plot(result, Measure::NormalizedStep, &dir.join("steps.svg"))?;
    plot(result, Measure::Nodes, &dir.join("nodes.svg"))?;
    write("report.md", report_markdown(result, ctx))?;
    Ok(())
}
