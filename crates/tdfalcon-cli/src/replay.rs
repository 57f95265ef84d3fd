//! `tdfalcon replay`: one greedy episode of a saved agent (no learning), as text frames or as
//! a self-contained HTML page.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use minefield::{Minefield, Move, TrialInfo};
use serde::Serialize;
use tdfalcon::agent::{Choice, Mode, TdFalcon, run_episode};
use tdfalcon::env::{EnvError, Environment, Observation, Step};
use tdfalcon::persist::write_atomically;

use crate::common::{load_agent, print};

/// Options of `tdfalcon replay`.
#[derive(Args, Debug)]
pub struct ReplayArgs {
    /// The agent file.
    pub agent: PathBuf,
    /// The field's seed (the same seed gives the same field: `Minefield::reset(seed)`).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Write one self-contained HTML page (inline SVG and script, works offline) instead of
    /// text frames.
    #[arg(long, value_name = "FILE")]
    pub html: Option<PathBuf>,
}

/// The state of the field after a reset or a step.
#[derive(Debug, Clone)]
struct Snapshot {
    x: usize,
    y: usize,
    heading: minefield::Heading,
    sonar: [f32; minefield::SONAR_COUNT],
    bearing: minefield::Bearing,
    mask: [bool; Move::COUNT],
    observation: Vec<f32>,
    info: TrialInfo,
    grid: String,
}

/// The minefield, recording a snapshot after every reset and step.
struct Recorder {
    env: Minefield,
    snapshots: Vec<Snapshot>,
}

impl Recorder {
    fn snap(&mut self) {
        let e = &self.env;
        self.snapshots.push(Snapshot {
            x: e.vehicle().x,
            y: e.vehicle().y,
            heading: e.heading(),
            sonar: e.sonar(),
            bearing: e.bearing(),
            mask: e.action_mask(),
            observation: e.observation().to_vec(),
            info: e.info(),
            grid: e.render(),
        });
    }
}

impl Environment for Recorder {
    type Info = TrialInfo;

    fn observation_width(&self) -> usize {
        self.env.observation_width()
    }

    fn action_count(&self) -> usize {
        self.env.action_count()
    }

    fn reset(&mut self, seed: u64, obs: &mut Observation) -> Result<TrialInfo, EnvError> {
        let info = self.env.reset(seed, obs)?;
        self.snap();
        Ok(info)
    }

    fn step(&mut self, action: usize, obs: &mut Observation) -> Result<Step<TrialInfo>, EnvError> {
        let s = self.env.step(action, obs)?;
        self.snap();
        Ok(s)
    }
}

/// One frame: where the vehicle is, what it senses, and what it does next.
#[derive(Debug, Clone, Serialize)]
struct Frame {
    step: u32,
    x: usize,
    y: usize,
    heading: &'static str,
    heading_index: usize,
    sonar: [f32; minefield::SONAR_COUNT],
    bearing: &'static str,
    bearing_index: usize,
    mask: [bool; Move::COUNT],
    /// `Q(s, a)` per action (per-action evaluation), `None` where no node answers.
    q: Vec<Option<f32>>,
    action: Option<&'static str>,
    choice: Option<String>,
    reward: Option<f32>,
    turned_around: bool,
    outcome: Option<String>,
    #[serde(skip)]
    grid: String,
}

/// The whole replay, as embedded in the HTML page.
#[derive(Debug, Clone, Serialize)]
struct Replay {
    agent: String,
    seed: u64,
    width: usize,
    height: usize,
    mines: Vec<[usize; 2]>,
    target: [usize; 2],
    max_steps: u32,
    start_distance: u32,
    nodes: usize,
    outcome: String,
    steps: u32,
    normalized_step: Option<f64>,
    moves: [&'static str; Move::COUNT],
    frames: Vec<Frame>,
}

/// How a step's action was chosen; a deciding node is named with its provenance (the rule it
/// holds, or learned, and since which trial), so the replay shows when a rule node decided.
fn choice_text(agent: &TdFalcon, choice: Choice) -> String {
    match choice {
        Choice::Explored => "explored (random)".into(),
        Choice::Exploited { node } => match agent.provenance(node) {
            Some(p) => format!("node N{}: {p}", node + 1),
            None => format!("node N{}", node + 1),
        },
        Choice::NoNode => "lowest feasible move: no node answers".into(),
    }
}

fn record(agent: &mut TdFalcon, env: Minefield, seed: u64, name: String) -> Result<Replay> {
    let mut recorder = Recorder {
        env,
        snapshots: Vec::new(),
    };
    // What each step did (action, choice, reward); the states are in the snapshots.
    let mut steps = Vec::new();
    let episode = run_episode(agent, &mut recorder, seed, Mode::Evaluate, |s| {
        steps.push((s.action, s.choice, s.reward))
    })
    .context("replaying the episode")?;
    let env = &recorder.env;
    let mut frames = Vec::with_capacity(recorder.snapshots.len());
    for (i, snap) in recorder.snapshots.iter().enumerate() {
        let q = agent
            .q_values(&snap.observation)?
            .into_iter()
            .map(|v| v.map(|(_, q)| q))
            .collect();
        let step = steps.get(i);
        frames.push(Frame {
            step: snap.info.steps,
            x: snap.x,
            y: snap.y,
            heading: snap.heading.name(),
            heading_index: snap.heading.index(),
            sonar: snap.sonar,
            bearing: snap.bearing.name(),
            bearing_index: snap.bearing.index(),
            mask: snap.mask,
            q,
            action: step
                .and_then(|&(action, _, _)| Move::from_index(action))
                .map(Move::name),
            choice: step.map(|&(_, choice, _)| choice_text(agent, choice)),
            reward: step.map(|&(_, _, reward)| reward),
            turned_around: snap.info.turned_around,
            outcome: snap.info.outcome.map(|o| o.to_string()),
            grid: snap.grid.clone(),
        });
    }
    let last = episode.last_info;
    Ok(Replay {
        agent: name,
        seed,
        width: env.width(),
        height: env.height(),
        mines: env.mines().iter().map(|p| [p.x, p.y]).collect(),
        target: [env.target().x, env.target().y],
        max_steps: env.config().max_steps,
        start_distance: last.start_distance,
        nodes: agent.node_count(),
        outcome: last
            .outcome
            .map_or_else(|| "unfinished".to_string(), |o| o.to_string()),
        steps: last.steps,
        normalized_step: last.normalized_step(),
        moves: Move::ALL.map(Move::name),
        frames,
    })
}

const SONAR_NAMES: [&str; 5] = ["L", "DL", "F", "DR", "R"];

fn text(replay: &Replay) -> String {
    let mut out = format!(
        "replay of {} on field {} ({} x {}, {} mines, at most {} steps); start distance {}; {} nodes\n",
        replay.agent,
        replay.seed,
        replay.width,
        replay.height,
        replay.mines.len(),
        replay.max_steps,
        replay.start_distance,
        replay.nodes
    );
    for f in &replay.frames {
        out += &format!(
            "\nstep {}: vehicle at ({}, {}) facing {}{}\n{}\n",
            f.step,
            f.x,
            f.y,
            f.heading,
            if f.turned_around {
                " (turned around: no move was feasible)"
            } else {
                ""
            },
            f.grid
        );
        let sonar: Vec<String> = SONAR_NAMES
            .iter()
            .zip(f.sonar)
            .map(|(n, s)| format!("{n} {s:.3}"))
            .collect();
        out += &format!("sonar   {}\nbearing {}\n", sonar.join("  "), f.bearing);
        match (f.action, &f.choice) {
            (Some(action), Some(choice)) => {
                let q: Vec<String> = SONAR_NAMES
                    .iter()
                    .zip(&f.q)
                    .zip(f.mask)
                    .map(|((n, q), ok)| match (ok, q) {
                        (false, _) => format!("{n} x"),
                        (true, None) => format!("{n} -"),
                        (true, Some(q)) => format!("{n} {q:.3}"),
                    })
                    .collect();
                out += &format!("Q       {}\naction  {action} ({choice})\n", q.join("  "));
            }
            _ => {
                if let Some(o) = &f.outcome {
                    out += &format!("outcome {o}\n");
                }
            }
        }
    }
    let normalized = replay
        .normalized_step
        .map_or(String::new(), |n| format!(", normalized step {n:.3}"));
    out += &format!(
        "\noutcome: {} after {} step{}{normalized}\n",
        replay.outcome,
        replay.steps,
        if replay.steps == 1 { "" } else { "s" }
    );
    out
}

/// The page: data embedded as JSON, drawn by the inline script into an inline SVG.
fn html(replay: &Replay) -> Result<String> {
    let json = serde_json::to_string(replay)?
        .replace('<', "\\u003c")
        .replace('>', "\\u003e")
        .replace('&', "\\u0026");
    Ok(HTML_TEMPLATE.replace("/*REPLAY_DATA*/", &json))
}

/// Run `tdfalcon replay`.
pub fn run(args: ReplayArgs) -> Result<()> {
    let loaded = load_agent(&args.agent)?;
    let mut agent = loaded.agent;
    let env = Minefield::new(loaded.minefield)?;
    let replay = record(&mut agent, env, args.seed, args.agent.display().to_string())?;
    match &args.html {
        Some(path) => {
            write_atomically(path, html(&replay)?.as_bytes())
                .with_context(|| format!("cannot write {}", path.display()))?;
            say!(
                "wrote {} ({} frames, {} after {} steps)",
                path.display(),
                replay.frames.len(),
                replay.outcome,
                replay.steps
            );
            Ok(())
        }
        None => print(&text(&replay)),
    }
}

const HTML_TEMPLATE: &str = r##"<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>tdfalcon replay</title>
<style>
  :root { --bg: #fafafa; --fg: #222; --muted: #777; --grid: #d8d8d8; --accent: #1f6feb; }
  body { margin: 0; padding: 16px; font: 14px/1.4 system-ui, -apple-system, "Segoe UI", sans-serif; background: var(--bg); color: var(--fg); }
  h1 { font-size: 18px; margin: 0 0 4px; }
  .sub { color: var(--muted); margin-bottom: 12px; }
  .main { display: flex; flex-wrap: wrap; gap: 20px; align-items: flex-start; }
  #field { background: #fff; border: 1px solid #ccc; width: min(80vh, 90vw, 640px); height: auto; }
  .panel { min-width: 280px; max-width: 360px; }
  .controls { display: flex; gap: 6px; align-items: center; margin: 10px 0; flex-wrap: wrap; }
  button { font-size: 15px; min-width: 38px; padding: 4px 8px; cursor: pointer; }
  input[type=range] { width: 220px; }
  table { border-collapse: collapse; width: 100%; }
  td { padding: 2px 4px; vertical-align: middle; }
  .bar { background: #eee; height: 12px; width: 150px; position: relative; }
  .bar > div { background: var(--accent); height: 100%; }
  .bar.hot > div { background: #d73a49; }
  .k { color: var(--muted); width: 80px; }
  .outcome { margin-top: 10px; padding: 8px; border-radius: 4px; font-weight: 600; display: none; }
  .outcome.success { background: #dcffe4; color: #165c26; display: block; }
  .outcome.mine { background: #ffdce0; color: #86181d; display: block; }
  .outcome.timeout { background: #fff5b1; color: #735c0f; display: block; }
  .infeasible { color: #bbb; }
  .chosen { font-weight: 700; }
  .legend { color: var(--muted); font-size: 12px; margin-top: 8px; }
</style>
</head>
<body>
<h1 id="title">tdfalcon replay</h1>
<div class="sub" id="subtitle"></div>
<div class="main">
  <svg id="field" xmlns="http://www.w3.org/2000/svg" role="img" aria-label="minefield"></svg>
  <div class="panel">
    <div class="controls">
      <button id="first" title="first frame (Home)">first</button>
      <button id="back" title="step back (&larr;)">back</button>
      <button id="play" title="play / pause (space)">play</button>
      <button id="step" title="step forward (&rarr;)">step</button>
      <button id="last" title="last frame (End)">last</button>
      <select id="speed" title="playback speed">
        <option value="1200">slow</option>
        <option value="600" selected>normal</option>
        <option value="250">fast</option>
      </select>
    </div>
    <input type="range" id="slider" min="0" value="0" aria-label="frame">
    <table>
      <tr><td class="k">step</td><td id="stepno"></td></tr>
      <tr><td class="k">vehicle</td><td id="pos"></td></tr>
      <tr><td class="k">bearing</td><td id="bearing"></td></tr>
      <tr><td class="k">action</td><td id="action"></td></tr>
    </table>
    <h3 style="margin:10px 0 4px;font-size:14px">sonar (1 = obstacle adjacent)</h3>
    <table id="sonar"></table>
    <h3 style="margin:10px 0 4px;font-size:14px">Q(s, a)</h3>
    <table id="qtable"></table>
    <div class="outcome" id="outcome"></div>
    <div class="legend">red: mines &middot; green: target &middot; blue: vehicle and its path &middot; lines: sonar rays to the nearest obstacle</div>
  </div>
</div>
<script type="application/json" id="replay-data">/*REPLAY_DATA*/</script>
<script>
(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("replay-data").textContent);
  var NS = "http://www.w3.org/2000/svg";
  var C = 32; // cell size in SVG units
  var svg = document.getElementById("field");
  var frames = data.frames;
  var current = 0, timer = null;
  var SONAR = ["Left", "DiagonalLeft", "Front", "DiagonalRight", "Right"];
  var DIRS = [[0, -1], [1, -1], [1, 0], [1, 1], [0, 1], [-1, 1], [-1, 0], [-1, -1]]; // N, NE, ... clockwise

  document.getElementById("title").textContent = "tdfalcon replay: " + data.agent + ", field " + data.seed;
  document.title = "tdfalcon replay: " + data.agent + " (field " + data.seed + ")";
  document.getElementById("subtitle").textContent =
    data.width + " \u00d7 " + data.height + " cells, " + data.mines.length + " mines, at most " +
    data.max_steps + " steps; start distance " + data.start_distance + "; " + data.nodes +
    " nodes; outcome: " + data.outcome + " after " + data.steps + " steps";

  function el(name, attrs, parent) {
    var e = document.createElementNS(NS, name);
    for (var k in attrs) { e.setAttribute(k, attrs[k]); }
    if (parent) { parent.appendChild(e); }
    return e;
  }
  function center(x, y) { return [x * C + C / 2, y * C + C / 2]; }

  svg.setAttribute("viewBox", "0 0 " + data.width * C + " " + data.height * C);
  var board = el("g", {}, svg);
  for (var y = 0; y < data.height; y++) {
    for (var x = 0; x < data.width; x++) {
      el("rect", { x: x * C, y: y * C, width: C, height: C, fill: "#fff", stroke: "#d8d8d8" }, board);
    }
  }
  data.mines.forEach(function (m) {
    var c = center(m[0], m[1]);
    el("circle", { cx: c[0], cy: c[1], r: C * 0.3, fill: "#d73a49" }, board);
    el("path", { d: "M" + (c[0] - C * 0.18) + " " + (c[1] - C * 0.18) + "l" + C * 0.36 + " " + C * 0.36 +
      "M" + (c[0] + C * 0.18) + " " + (c[1] - C * 0.18) + "l" + (-C * 0.36) + " " + C * 0.36,
      stroke: "#fff", "stroke-width": 2 }, board);
  });
  var tc = center(data.target[0], data.target[1]);
  el("circle", { cx: tc[0], cy: tc[1], r: C * 0.38, fill: "none", stroke: "#2da44e", "stroke-width": 3 }, board);
  el("circle", { cx: tc[0], cy: tc[1], r: C * 0.16, fill: "#2da44e" }, board);

  var rays = el("g", {}, svg);
  var trail = el("polyline", { fill: "none", stroke: "#1f6feb", "stroke-width": 3, "stroke-opacity": 0.35,
    "stroke-linejoin": "round", "stroke-linecap": "round" }, svg);
  var vehicle = el("g", {}, svg);
  var body = el("path", { d: "M0," + (-C * 0.38) + " L" + C * 0.28 + "," + C * 0.3 + " L0," + C * 0.15 +
    " L" + (-C * 0.28) + "," + C * 0.3 + " Z", fill: "#1f6feb", stroke: "#0b3d91", "stroke-width": 1.5 }, vehicle);
  var crash = el("path", { d: "M-12,-12 L12,12 M12,-12 L-12,12", stroke: "#000", "stroke-width": 4, visibility: "hidden" }, vehicle);

  var sonarTable = document.getElementById("sonar");
  var sonarCells = SONAR.map(function (name) {
    var tr = document.createElement("tr");
    var td1 = document.createElement("td"); td1.className = "k"; td1.textContent = name; tr.appendChild(td1);
    var td2 = document.createElement("td"); var bar = document.createElement("div"); bar.className = "bar";
    var fill = document.createElement("div"); bar.appendChild(fill); td2.appendChild(bar); tr.appendChild(td2);
    var td3 = document.createElement("td"); tr.appendChild(td3);
    sonarTable.appendChild(tr);
    return { bar: bar, fill: fill, value: td3 };
  });
  var qTable = document.getElementById("qtable");
  var qCells = data.moves.map(function (name) {
    var tr = document.createElement("tr");
    var td1 = document.createElement("td"); td1.className = "k"; td1.textContent = name; tr.appendChild(td1);
    var td2 = document.createElement("td"); tr.appendChild(td2);
    qTable.appendChild(tr);
    return { row: tr, value: td2 };
  });

  var slider = document.getElementById("slider");
  slider.max = frames.length - 1;

  function show(i) {
    current = Math.max(0, Math.min(frames.length - 1, i));
    var f = frames[current];
    slider.value = current;
    var c = center(f.x, f.y);
    vehicle.setAttribute("transform", "translate(" + c[0] + "," + c[1] + ") rotate(" + f.heading_index * 45 + ")");
    var hit = f.outcome === "mine";
    crash.setAttribute("visibility", hit ? "visible" : "hidden");
    body.setAttribute("fill", hit ? "#999" : (f.outcome === "success" ? "#2da44e" : "#1f6feb"));
    trail.setAttribute("points", frames.slice(0, current + 1).map(function (g) {
      var p = center(g.x, g.y); return p[0] + "," + p[1];
    }).join(" "));
    while (rays.firstChild) { rays.removeChild(rays.firstChild); }
    if (!f.outcome || f.outcome === "timeout") {
      f.sonar.forEach(function (s, k) {
        var d = DIRS[(f.heading_index + k - 2 + 8) % 8];
        var cells = 1 / s;
        el("line", { x1: c[0], y1: c[1], x2: c[0] + d[0] * cells * C, y2: c[1] + d[1] * cells * C,
          stroke: s >= 1 ? "#d73a49" : "#f0a040", "stroke-width": 2, "stroke-dasharray": "4 3",
          "stroke-opacity": 0.8 }, rays);
      });
    }
    document.getElementById("stepno").textContent = f.step + " of at most " + data.max_steps +
      " (frame " + (current + 1) + "/" + frames.length + ")";
    document.getElementById("pos").textContent = "(" + f.x + ", " + f.y + ") facing " + f.heading +
      (f.turned_around ? " (turned around)" : "");
    document.getElementById("bearing").textContent = "target " + f.bearing;
    document.getElementById("action").textContent = f.action ? f.action + " \u2014 " + f.choice : (f.outcome ? "(episode over)" : "");
    f.sonar.forEach(function (s, k) {
      sonarCells[k].fill.style.width = (s * 100).toFixed(0) + "%";
      sonarCells[k].bar.className = s >= 1 ? "bar hot" : "bar";
      sonarCells[k].value.textContent = s.toFixed(3);
    });
    f.q.forEach(function (q, k) {
      var cell = qCells[k];
      cell.row.className = !f.mask[k] ? "infeasible" : (f.action === data.moves[k] ? "chosen" : "");
      cell.value.textContent = !f.mask[k] ? "infeasible" : (q === null ? "no node" : q.toFixed(3));
    });
    var box = document.getElementById("outcome");
    if (f.outcome) {
      box.className = "outcome " + f.outcome;
      box.textContent = (f.outcome === "success" ? "Target reached" : f.outcome === "mine" ? "Hit a mine" : "Out of steps") +
        " after " + f.step + " steps" +
        (data.normalized_step ? " (normalized step " + data.normalized_step.toFixed(3) + ")" : "");
    } else {
      box.className = "outcome";
      box.textContent = "";
    }
  }

  function pause() {
    if (timer) { clearInterval(timer); timer = null; }
    document.getElementById("play").textContent = "play";
  }
  function play() {
    if (current >= frames.length - 1) { show(0); }
    document.getElementById("play").textContent = "pause";
    timer = setInterval(function () {
      if (current >= frames.length - 1) { pause(); return; }
      show(current + 1);
    }, Number(document.getElementById("speed").value));
  }
  document.getElementById("play").onclick = function () { if (timer) { pause(); } else { play(); } };
  document.getElementById("step").onclick = function () { pause(); show(current + 1); };
  document.getElementById("back").onclick = function () { pause(); show(current - 1); };
  document.getElementById("first").onclick = function () { pause(); show(0); };
  document.getElementById("last").onclick = function () { pause(); show(frames.length - 1); };
  document.getElementById("speed").onchange = function () { if (timer) { pause(); play(); } };
  slider.oninput = function () { pause(); show(Number(slider.value)); };
  document.addEventListener("keydown", function (e) {
    if (e.key === " ") { e.preventDefault(); document.getElementById("play").onclick(); }
    else if (e.key === "ArrowRight") { document.getElementById("step").onclick(); }
    else if (e.key === "ArrowLeft") { document.getElementById("back").onclick(); }
    else if (e.key === "Home") { document.getElementById("first").onclick(); }
    else if (e.key === "End") { document.getElementById("last").onclick(); }
  });
  // `#frame=N` (from 1) or `#last` in the address opens that frame.
  var m = /frame=(\d+)/.exec(location.hash);
  show(location.hash === "#last" ? frames.length - 1 : (m ? Number(m[1]) - 1 : 0));
})();
</script>
</body>
</html>
"##;
