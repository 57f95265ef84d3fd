//! `tdfalcon bench`: timings of the hot paths at growing network sizes, and memory.
//!
//! Every measurement runs a calibrated number of operations taking at least `--min-ms`
//! (50 ms by default), repeats that `--repeats` times (5) and reports the median time per
//! operation. Operations that change the network (learning) are timed one by one, on a copy
//! of the network that is renewed (untimed) before it has grown by a tenth, so the size
//! stays what it says; the cost of reading the clock is measured and subtracted.

use std::hint::black_box;
use std::time::{Duration, Instant};

use anyhow::{Result, bail};
use clap::Args;
use minefield::{Minefield, MinefieldConfig, Move, synthetic_shape};
use serde::Serialize;
use tdfalcon::agent::{EpisodeRunner, Mode, Selection, TdFalcon, TdFalconParams, train};
use tdfalcon::env::{Environment, Observation};
use tdfalcon_experiment::experiment::{agent_seed, field_seed, minefield_agent};

use crate::common::{load_config, print};

/// Every benchmark, in output order.
pub const NAMES: [&str; 7] = [
    "select",
    "select_per_action",
    "learn",
    "stream",
    "env_step",
    "trial",
    "workload",
];

/// Trials the `workload` agent trains before it is timed: the experiment's length, which
/// brings an AV agent to its usual size (about 30 nodes with the default preset).
const WORKLOAD_TRAINING_TRIALS: usize = 3000;

/// Options of `tdfalcon bench`.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Network sizes (committed nodes), comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = [10usize, 100, 1_000, 10_000, 100_000])]
    pub nodes: Vec<usize>,
    /// One JSON object per line instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Least time of one measurement, in milliseconds.
    #[arg(long, default_value_t = 50)]
    pub min_ms: u64,
    /// Measurements per benchmark; the median is reported.
    #[arg(long, default_value_t = 5)]
    pub repeats: usize,
    /// Only these benchmarks (comma-separated: select, select_per_action, learn, stream,
    /// env_step, trial, workload, memory). `workload` is the real one: an agent trained on the
    /// minefield as in the experiment (AV, 3000 trials), then timed per step (act + learn +
    /// environment step) and per trial as it goes on learning; its `nodes` is the trained
    /// agent's size. `stream` reads a buffer the size of the network's weights once, at the
    /// memory's bandwidth: the floor under a selection that reads every weight.
    #[arg(long, value_delimiter = ',')]
    pub only: Option<Vec<String>>,
    /// Parameter preset of the agents: paper, java-lineage, default, knowledge or trust.
    #[arg(long)]
    pub preset: Option<String>,
}

/// One timing.
#[derive(Debug, Clone, Serialize)]
struct Timing {
    name: &'static str,
    /// Network size; `None` for the environment alone.
    nodes: Option<usize>,
    ns_per_op: f64,
    ns_per_node: Option<f64>,
    /// Operations per measurement.
    iterations: u64,
    repeats: usize,
    /// Mean steps per trial of the measured batches (for `trial` and `workload_trial`).
    #[serde(skip_serializing_if = "Option::is_none")]
    steps_per_trial: Option<f64>,
}

/// Memory of the weights at one size.
#[derive(Debug, Clone, Serialize)]
struct Memory {
    name: &'static str,
    nodes: usize,
    weight_heap_bytes: usize,
    raw_weight_bytes: usize,
    ratio: f64,
}

struct Bench {
    min: Duration,
    repeats: usize,
    /// Cost of one `Instant::now()` pair, subtracted from per-operation timings.
    clock: Duration,
}

impl Bench {
    /// Run `batch(n)` (which returns the time of `n` operations) with `n` grown until it
    /// takes `min` (calibration), then `repeats` times (the measured batches, always the
    /// last `repeats` calls); the median time per operation in nanoseconds and `n`.
    fn measure(&self, mut batch: impl FnMut(u64) -> Duration) -> (f64, u64) {
        let mut n = 1u64;
        loop {
            let t = batch(n);
            if t >= self.min || n >= 1 << 40 {
                break;
            }
            // Aim straight for the target once there is a usable time.
            let factor = if t.as_nanos() > 0 {
                (self.min.as_secs_f64() / t.as_secs_f64() * 1.1).clamp(2.0, 100.0)
            } else {
                100.0
            };
            n = ((n as f64) * factor).ceil() as u64;
        }
        let mut samples: Vec<f64> = (0..self.repeats)
            .map(|_| batch(n).as_nanos() as f64 / n as f64)
            .collect();
        samples.sort_by(f64::total_cmp);
        (samples[samples.len() / 2], n)
    }

    /// Time of one call of `f`, the clock's cost removed.
    fn time_one<T>(&self, f: impl FnOnce() -> T) -> Duration {
        let start = Instant::now();
        black_box(f());
        start.elapsed().saturating_sub(self.clock)
    }
}

/// What one batch of trials did: its time, and the trials and steps it ran.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Batch {
    elapsed: Duration,
    trials: u64,
    steps: u64,
}

/// Every batch of trials one [`Bench::measure`] ran, in order. The calibration batches come
/// first and may be much shorter or longer than the measured ones, so what is reported is
/// taken from the measured batches alone: the last `repeats`.
#[derive(Debug, Default)]
struct BatchLog {
    batches: Vec<Batch>,
}

impl BatchLog {
    fn push(&mut self, batch: Batch) {
        self.batches.push(batch);
    }

    /// The measured batches: the last `repeats`.
    fn measured(&self, repeats: usize) -> &[Batch] {
        let skip = self.batches.len().saturating_sub(repeats);
        self.batches.get(skip..).unwrap_or_default()
    }

    /// Mean steps per trial over the measured batches.
    fn steps_per_trial(&self, repeats: usize) -> f64 {
        let measured = self.measured(repeats);
        let steps: u64 = measured.iter().map(|b| b.steps).sum();
        let trials: u64 = measured.iter().map(|b| b.trials).sum();
        steps as f64 / trials.max(1) as f64
    }

    /// Mean steps per measured batch.
    fn steps_per_batch(&self, repeats: usize) -> u64 {
        let measured = self.measured(repeats);
        measured.iter().map(|b| b.steps).sum::<u64>() / measured.len().max(1) as u64
    }

    /// Median over the measured batches of their time per step, in nanoseconds.
    fn median_ns_per_step(&self, repeats: usize) -> f64 {
        let mut per_step: Vec<f64> = self
            .measured(repeats)
            .iter()
            .map(|b| b.elapsed.as_nanos() as f64 / b.steps.max(1) as f64)
            .collect();
        per_step.sort_by(f64::total_cmp);
        per_step.get(per_step.len() / 2).copied().unwrap_or(0.0)
    }
}

fn clock_cost() -> Duration {
    let mut samples: Vec<Duration> = (0..5)
        .map(|_| {
            let n = 100_000u32;
            let start = Instant::now();
            for _ in 0..n {
                black_box(Instant::now().elapsed());
            }
            start.elapsed() / n
        })
        .collect();
    samples.sort();
    samples[2]
}

/// Real minefield states (starts of trials and the states after a few moves).
fn states(count: usize) -> Result<Vec<Vec<f32>>> {
    let mut env = Minefield::new(MinefieldConfig::default())?;
    let mut obs = Observation::for_env(&env);
    let mut out = Vec::with_capacity(count);
    let mut seed = 0;
    while out.len() < count {
        seed += 1;
        env.reset(seed, &mut obs)?;
        out.push(obs.state.clone());
        for k in 0..3 {
            let Some(a) = (0..Move::COUNT)
                .map(|i| (i + k) % Move::COUNT)
                .find(|&a| obs.action_mask[a])
            else {
                break;
            };
            let step = env.step(a, &mut obs)?;
            if step.terminated || step.truncated {
                break;
            }
            out.push(obs.state.clone());
        }
    }
    out.truncate(count);
    Ok(out)
}

fn with_selection(params: &TdFalconParams, selection: Selection) -> TdFalconParams {
    let mut p = params.clone();
    p.selection.mode = selection;
    p
}

fn select(bench: &Bench, agent: &TdFalcon, states: &[Vec<f32>]) -> Result<(f64, u64)> {
    let mask = [true; Move::COUNT];
    agent.greedy_action(&states[0], &mask)?;
    Ok(bench.measure(|n| {
        let start = Instant::now();
        for i in 0..n as usize {
            let _ = black_box(agent.greedy_action(&states[i % states.len()], &mask));
        }
        start.elapsed()
    }))
}

/// A cache line of floats, so that the stream's buffer is aligned as the weight store's rows
/// are (a load straddling two lines costs two).
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C, align(64))]
struct Line([f32; 16]);

/// One read of `floats` floats (a buffer the size of a network's weights) at a time.
fn stream(bench: &Bench, floats: usize) -> (f64, u64) {
    let lines: Vec<Line> = (0..floats.div_ceil(16))
        .map(|i| Line(std::array::from_fn(|l| ((i * 16 + l) % 7) as f32)))
        .collect();
    let data: &[f32] = &bytemuck::cast_slice(&lines)[..floats];
    bench.measure(|n| {
        let start = Instant::now();
        for _ in 0..n {
            black_box(stream_sum(black_box(data)));
        }
        start.elapsed()
    })
}

/// The sum of `data`, read once in order at the widest vectors the CPU has (AVX2 where it is
/// present), with enough independent sums that the additions never wait on each other: a pass
/// limited by the memory's bandwidth alone.
fn stream_sum(data: &[f32]) -> f32 {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2, checked just above.
            return unsafe { stream_sum_avx2(data) };
        }
    }
    stream_sum_body(data)
}

/// [`stream_sum`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn stream_sum_avx2(data: &[f32]) -> f32 {
    stream_sum_body(data)
}

#[inline(always)]
fn stream_sum_body(data: &[f32]) -> f32 {
    let mut sums = [[0.0f32; 8]; 8];
    let (chunks, rest) = data.as_chunks::<64>();
    for chunk in chunks {
        for (g, sum) in sums.iter_mut().enumerate() {
            for (l, s) in sum.iter_mut().enumerate() {
                *s += chunk[g * 8 + l];
            }
        }
    }
    sums.iter().flatten().sum::<f32>() + rest.iter().sum::<f32>()
}

fn learn(bench: &Bench, agent: &TdFalcon, states: &[Vec<f32>]) -> Result<(f64, u64)> {
    let nodes = agent.node_count();
    let renew_after = (nodes / 10).max(1);
    let mut work = agent.clone();
    let mut since = 0usize;
    let mut i = 0usize;
    let mut error = None;
    let result = bench.measure(|n| {
        let mut total = Duration::ZERO;
        for _ in 0..n {
            if since >= renew_after {
                work = agent.clone();
                since = 0;
            }
            i = (i + 1) % (states.len() - 1);
            let t = synthetic_shape().transition(states, i, &[true; Move::COUNT]);
            total += bench.time_one(|| {
                if let Err(e) = work.learn(&t) {
                    error = Some(e);
                }
            });
            since += 1;
        }
        total
    });
    match error {
        Some(e) => Err(e.into()),
        None => Ok(result),
    }
}

fn env_step(bench: &Bench) -> Result<(f64, u64)> {
    let mut env = Minefield::new(MinefieldConfig::default())?;
    let mut obs = Observation::for_env(&env);
    let mut seed = 1;
    env.reset(seed, &mut obs)?;
    let mut running = true;
    Ok(bench.measure(|n| {
        let start = Instant::now();
        for _ in 0..n {
            if !running {
                seed += 1;
                running = env.reset(seed, &mut obs).is_ok();
            }
            let action = obs.action_mask.iter().position(|&ok| ok).unwrap_or(0);
            running = match env.step(action, &mut obs) {
                Ok(step) => !(step.terminated || step.truncated),
                Err(_) => false,
            };
        }
        start.elapsed()
    }))
}

fn trial(bench: &Bench, agent: &TdFalcon) -> Result<(f64, u64, f64)> {
    let mut env = Minefield::new(MinefieldConfig::default())?;
    // One runner for all trials, as `train` keeps one: its buffers are warm after the first.
    let mut runner = EpisodeRunner::new();
    let mut seed = 0u64;
    let mut log = BatchLog::default();
    let mut error = None;
    let result = bench.measure(|n| {
        let mut batch = Batch {
            elapsed: Duration::ZERO,
            trials: 0,
            steps: 0,
        };
        for _ in 0..n {
            let mut work = agent.clone();
            seed += 1;
            batch.elapsed += bench.time_one(|| {
                match runner.run(&mut work, &mut env, seed, Mode::Learn, |_| {}) {
                    Ok(e) => {
                        batch.steps += e.steps as u64;
                        batch.trials += 1;
                    }
                    Err(e) => error = Some(e),
                }
            });
        }
        log.push(batch);
        batch.elapsed
    });
    if let Some(e) = error {
        return Err(e.into());
    }
    Ok((result.0, result.1, log.steps_per_trial(bench.repeats)))
}

/// What the real workload measured.
struct Workload {
    /// The trained agent's size.
    nodes: usize,
    /// Median over the measured batches of time per step.
    ns_per_step: f64,
    /// Median time per trial.
    ns_per_trial: f64,
    /// Mean steps per trial of the measured batches.
    steps_per_trial: f64,
    /// Steps per measured batch.
    steps: u64,
    /// Trials per measured batch.
    trials: u64,
}

/// The experiment's workload: an AV agent trained [`WORKLOAD_TRAINING_TRIALS`] trials (run 0
/// of experiment seed 1), then timed on the following trials, learning as it goes (it is
/// trained, so it hardly grows). A step is the agent loop's step: act, learn, environment.
fn workload(bench: &Bench, params: &TdFalconParams) -> Result<Workload> {
    let mut agent = minefield_agent(params.clone(), agent_seed(1, 0))?;
    let mut env = Minefield::new(MinefieldConfig::default())?;
    train(
        &mut agent,
        &mut env,
        WORKLOAD_TRAINING_TRIALS,
        |t| field_seed(1, 0, t),
        |_, _, _| {},
    )?;
    let nodes = agent.node_count();
    let mut runner = EpisodeRunner::new();
    let mut trial = WORKLOAD_TRAINING_TRIALS;
    let mut error = None;
    let mut log = BatchLog::default();
    let (ns_per_trial, iterations) = bench.measure(|n| {
        let mut batch_steps = 0u64;
        let start = Instant::now();
        for _ in 0..n {
            match runner.run(
                &mut agent,
                &mut env,
                field_seed(1, 0, trial),
                Mode::Learn,
                |_| {},
            ) {
                Ok(e) => batch_steps += e.steps as u64,
                Err(e) => error = Some(e),
            }
            trial += 1;
        }
        let elapsed = start.elapsed();
        log.push(Batch {
            elapsed,
            trials: n,
            steps: batch_steps,
        });
        elapsed
    });
    if let Some(e) = error {
        return Err(e.into());
    }
    Ok(Workload {
        nodes,
        ns_per_step: log.median_ns_per_step(bench.repeats),
        ns_per_trial,
        steps_per_trial: log.steps_per_trial(bench.repeats),
        steps: log.steps_per_batch(bench.repeats),
        trials: iterations,
    })
}

/// Run `tdfalcon bench`.
pub fn run(args: BenchArgs) -> Result<()> {
    if args.nodes.is_empty() {
        bail!("--nodes is empty");
    }
    if args.repeats == 0 {
        bail!("--repeats must be at least 1");
    }
    if let Some(&n) = args.nodes.iter().find(|&&n| n > 10_000_000) {
        bail!("--nodes {n} is too large (at most 10000000)");
    }
    let wanted: Vec<String> = match &args.only {
        Some(list) => {
            for name in list {
                if !NAMES.contains(&name.as_str()) && name != "memory" {
                    bail!(
                        "unknown benchmark `{name}` (expected {} or memory)",
                        NAMES.join(", ")
                    );
                }
            }
            list.clone()
        }
        None => NAMES
            .iter()
            .map(|s| s.to_string())
            .chain(["memory".into()])
            .collect(),
    };
    let want = |name: &str| wanted.iter().any(|w| w == name);
    if cfg!(debug_assertions) {
        say!(
            "warning: this is a debug build; timings are not representative (build with --release)"
        );
    }
    let params = load_config(args.preset.as_deref(), None)?.agent;
    let bench = Bench {
        min: Duration::from_millis(args.min_ms),
        repeats: args.repeats,
        clock: clock_cost(),
    };
    let states = states(64)?;
    let mut results = Results {
        json: args.json,
        repeats: args.repeats,
        timings: Vec::new(),
        memory: Vec::new(),
    };
    for &nodes in &args.nodes {
        bench_size(&bench, &params, &states, nodes, &want, &mut results)?;
    }
    if want("env_step") {
        results.timing("env_step", None, env_step(&bench)?, None)?;
    }
    if want("workload") {
        let w = workload(&bench, &params)?;
        let nodes = Some(w.nodes);
        results.timing("workload_step", nodes, (w.ns_per_step, w.steps), None)?;
        results.timing(
            "workload_trial",
            nodes,
            (w.ns_per_trial, w.trials),
            Some(w.steps_per_trial),
        )?;
    }
    if args.json {
        return Ok(());
    }
    print(&results.table())
}

/// Every wanted benchmark at one network size.
fn bench_size(
    bench: &Bench,
    params: &TdFalconParams,
    states: &[Vec<f32>],
    nodes: usize,
    want: &dyn Fn(&str) -> bool,
    results: &mut Results,
) -> Result<()> {
    let shape = synthetic_shape();
    let n = Some(nodes);
    if want("select") {
        let direct = shape.random_agent(
            with_selection(params, Selection::DirectCodeAccess),
            nodes,
            1,
        )?;
        results.timing("select", n, select(bench, &direct, states)?, None)?;
    }
    if want("select_per_action") {
        let per_action = shape.random_agent(
            with_selection(params, Selection::PerActionEvaluation),
            nodes,
            1,
        )?;
        results.timing(
            "select_per_action",
            n,
            select(bench, &per_action, states)?,
            None,
        )?;
    }
    let agent = shape.random_agent(params.clone(), nodes, 1)?;
    if want("learn") {
        results.timing("learn", n, learn(bench, &agent, states)?, None)?;
    }
    if want("stream") {
        let floats = agent.network().weight_heap_bytes() / std::mem::size_of::<f32>();
        results.timing("stream", n, stream(bench, floats), None)?;
    }
    if want("trial") {
        let (ns, iterations, steps) = trial(bench, &agent)?;
        results.timing("trial", n, (ns, iterations), Some(steps))?;
    }
    if want("memory") {
        let heap = agent.network().weight_heap_bytes();
        let raw = shape.raw_weight_bytes(nodes);
        results.memory(Memory {
            name: "memory",
            nodes,
            weight_heap_bytes: heap,
            raw_weight_bytes: raw,
            ratio: if raw == 0 {
                0.0
            } else {
                heap as f64 / raw as f64
            },
        })?;
    }
    Ok(())
}

/// The measurements so far; in JSON mode each is also printed as it comes.
struct Results {
    json: bool,
    repeats: usize,
    timings: Vec<Timing>,
    memory: Vec<Memory>,
}

impl Results {
    fn timing(
        &mut self,
        name: &'static str,
        nodes: Option<usize>,
        (ns, iterations): (f64, u64),
        steps_per_trial: Option<f64>,
    ) -> Result<()> {
        let t = Timing {
            name,
            nodes,
            ns_per_op: ns,
            ns_per_node: nodes.map(|n| ns / n.max(1) as f64),
            iterations,
            repeats: self.repeats,
            steps_per_trial,
        };
        if self.json {
            print(&(serde_json::to_string(&t)? + "\n"))?;
        }
        self.timings.push(t);
        Ok(())
    }

    fn memory(&mut self, m: Memory) -> Result<()> {
        if self.json {
            print(&(serde_json::to_string(&m)? + "\n"))?;
        }
        self.memory.push(m);
        Ok(())
    }

    /// The text tables.
    fn table(&self) -> String {
        let mut out = format!(
            "{:<18} {:>8} {:>14} {:>10} {:>12}\n",
            "benchmark", "nodes", "ns/op", "ns/node", "iterations"
        );
        for t in &self.timings {
            out += &format!(
                "{:<18} {:>8} {:>14.1} {:>10} {:>12}{}\n",
                t.name,
                t.nodes.map_or("-".to_string(), |n| n.to_string()),
                t.ns_per_op,
                t.ns_per_node.map_or("-".to_string(), |n| format!("{n:.3}")),
                t.iterations,
                t.steps_per_trial
                    .map_or(String::new(), |s| format!("  ({s:.1} steps per trial)")),
            );
        }
        if !self.memory.is_empty() {
            out += &format!(
                "\n{:>8} {:>18} {:>16} {:>7}\n",
                "nodes", "weight heap bytes", "raw weight bytes", "ratio"
            );
            for m in &self.memory {
                out += &format!(
                    "{:>8} {:>18} {:>16} {:>7.3}\n",
                    m.nodes, m.weight_heap_bytes, m.raw_weight_bytes, m.ratio
                );
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn batch(ms: f64, trials: u64, steps: u64) -> Batch {
        Batch {
            elapsed: Duration::from_secs_f64(ms / 1000.0),
            trials,
            steps,
        }
    }

    #[test]
    fn batch_log_reports_the_measured_batches_only() {
        let mut log = BatchLog::default();
        // A calibration batch of one long trial, then three measured batches of 20 trials.
        for b in [
            batch(4.0, 1, 400),
            batch(10.0, 20, 200),
            batch(15.6, 20, 260),
            batch(6.0, 20, 240),
        ] {
            log.push(b);
        }
        // (200 + 260 + 240) / 60, not (400 + 700) / 61.
        assert_eq!(log.steps_per_trial(3), 700.0 / 60.0);
        assert_eq!(log.steps_per_batch(3), 233);
        // Time per step: 50 000, 60 000 and 25 000 ns; the median is 50 000.
        assert!((log.median_ns_per_step(3) - 50_000.0).abs() < 1e-6);
        // Fewer batches than repeats: all of them.
        assert_eq!(log.measured(9).len(), 4);
        assert_eq!(BatchLog::default().steps_per_trial(3), 0.0);
    }

    /// `measure` with a clock that says a batch of `n` takes `n` ms: the measured batches
    /// are the last `repeats` calls, all of the size it returns, and the log's steps per
    /// trial comes from them alone.
    #[test]
    fn measure_ends_with_the_measured_batches() {
        let bench = Bench {
            min: Duration::from_millis(50),
            repeats: 5,
            clock: Duration::ZERO,
        };
        let mut sizes = Vec::new();
        let mut log = BatchLog::default();
        let (ns_per_op, n) = bench.measure(|n| {
            sizes.push(n);
            // The k-th call's trials take k steps each.
            let k = sizes.len() as u64;
            let b = batch(n as f64, n, n * k);
            log.push(b);
            b.elapsed
        });
        let calibration = sizes.len() - 5;
        assert!(calibration >= 2, "{sizes:?}");
        assert!(sizes[..calibration - 1].iter().all(|&m| m < n), "{sizes:?}");
        assert!(sizes[calibration..].iter().all(|&m| m == n), "{sizes:?}");
        assert!(n >= 50, "{n}");
        assert!((ns_per_op - 1e6).abs() < 1.0, "{ns_per_op}");
        // Calls calibration + 1 ..= calibration + 5, each of n trials: mean calibration + 3.
        assert_eq!(log.steps_per_trial(bench.repeats), (calibration + 3) as f64);
    }

    /// The stream's sum reads every float once, the tail past the last 64 included: with
    /// small integers every partial sum is exact, so it equals the plain sum.
    #[test]
    fn the_stream_sum_reads_every_float() {
        for len in [0, 1, 63, 64, 65, 1000, 4099] {
            let data: Vec<f32> = (0..len).map(|i| (i % 7) as f32).collect();
            let expected: usize = (0..len).map(|i| i % 7).sum();
            assert_eq!(stream_sum(&data), expected as f32, "{len} floats");
        }
    }
}
