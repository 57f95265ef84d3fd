//! Benchmarks of the minefield's hot path: one step (move, sense, encode).

use divan::Bencher;
use minefield::{Minefield, MinefieldConfig, Move};
use tdfalcon::env::Environment;

fn main() {
    divan::main();
}

/// A running field and a feasible action from its start state.
fn fresh(seed: u64) -> (Minefield, usize) {
    let mut env = Minefield::new(MinefieldConfig::default()).expect("default config is valid");
    let start = env.reset(seed);
    let action = start.action_mask.iter().position(|&ok| ok).unwrap_or(0);
    (env, action)
}

/// One `Environment::step`: move, sense the five sonars and the bearing, encode the 18-value
/// state and the mask into vectors.
#[divan::bench]
fn step(bencher: Bencher) {
    let mut seed = 0;
    bencher
        .with_inputs(|| {
            seed += 1;
            fresh(seed)
        })
        .bench_local_refs(|(env, action)| env.step(*action));
}

/// Steady state: `Environment::step` with the first feasible move on one field kept hot in
/// cache; when a trial ends the next iteration resets it (amortized over the trial).
#[divan::bench]
fn step_steady(bencher: Bencher) {
    let (mut env, _) = fresh(1);
    let mut mask = env.action_mask().to_vec();
    let mut seed = 1;
    bencher.bench_local(|| {
        if !env.is_running() {
            seed += 1;
            mask = env.reset(seed).action_mask;
        }
        let action = mask.iter().position(|&ok| ok).unwrap_or(0);
        if let Ok(step) = env.step(action) {
            mask = step.action_mask;
        }
    });
}

/// One allocation-free `Minefield::act` followed by reading the observation and mask.
#[divan::bench]
fn act_and_observe(bencher: Bencher) {
    let mut seed = 0;
    bencher
        .with_inputs(|| {
            seed += 1;
            fresh(seed)
        })
        .bench_local_refs(|(env, action)| {
            let t = env.act(Move::ALL[*action]);
            (t, env.observation(), env.action_mask())
        });
}

/// Sensing alone: sonars, bearing and encoding of the current state.
#[divan::bench]
fn observe(bencher: Bencher) {
    let (env, _) = fresh(1);
    bencher.bench_local(|| divan::black_box(&env).observation());
}

/// A whole trial (reset, then always the first feasible move until the end), as a learner
/// sees it.
#[divan::bench]
fn trial(bencher: Bencher) {
    let mut env = Minefield::new(MinefieldConfig::default()).expect("default config is valid");
    let mut seed = 0;
    bencher.bench_local(|| {
        seed += 1;
        let mut mask = env.reset(seed).action_mask;
        let mut steps = 0;
        while let Some(a) = mask.iter().position(|&ok| ok) {
            match env.step(a) {
                Ok(s) if !(s.terminated || s.truncated) => mask = s.action_mask,
                _ => break,
            }
            steps += 1;
        }
        steps
    });
}
