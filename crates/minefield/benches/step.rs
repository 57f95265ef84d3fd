//! Benchmarks of the minefield's hot path: one step (move, sense, encode).

use divan::Bencher;
use minefield::{Minefield, MinefieldConfig, Move};
use tdfalcon::env::{Environment, Observation};

fn main() {
    divan::main();
}

/// A running field, its start observation and a feasible action from there.
fn fresh(seed: u64) -> (Minefield, Observation, usize) {
    let mut env = Minefield::new(MinefieldConfig::default()).expect("default config is valid");
    let mut obs = Observation::for_env(&env);
    env.reset(seed, &mut obs).expect("a minefield resets");
    let action = obs.action_mask.iter().position(|&ok| ok).unwrap_or(0);
    (env, obs, action)
}

/// One `Environment::step`: move, sense the five sonars and the bearing, write the 18-value
/// state and the mask into the caller's buffer.
#[divan::bench]
fn step(bencher: Bencher) {
    let mut seed = 0;
    bencher
        .with_inputs(|| {
            seed += 1;
            fresh(seed)
        })
        .bench_local_refs(|(env, obs, action)| env.step(*action, obs).map(|s| s.reward));
}

/// Steady state: `Environment::step` with the first feasible move on one field kept hot in
/// cache; when a trial ends the next iteration resets it (amortized over the trial).
#[divan::bench]
fn step_steady(bencher: Bencher) {
    let (mut env, mut obs, _) = fresh(1);
    let mut seed = 1;
    bencher.bench_local(|| {
        if !env.is_running() {
            seed += 1;
            let _ = env.reset(seed, &mut obs);
        }
        let action = obs.action_mask.iter().position(|&ok| ok).unwrap_or(0);
        let _ = env.step(action, &mut obs);
    });
}

/// One `Minefield::act` (the move alone) followed by reading the observation and mask.
#[divan::bench]
fn act_and_observe(bencher: Bencher) {
    let mut seed = 0;
    bencher
        .with_inputs(|| {
            seed += 1;
            fresh(seed)
        })
        .bench_local_refs(|(env, _, action)| {
            let t = env.act(Move::ALL[*action]);
            (t, env.observation(), env.action_mask())
        });
}

/// Sensing alone: sonars, bearing and encoding of the current state.
#[divan::bench]
fn observe(bencher: Bencher) {
    let (env, _, _) = fresh(1);
    bencher.bench_local(|| divan::black_box(&env).observation());
}

/// A whole trial (reset, then always the first feasible move until the end), as a learner
/// sees it.
#[divan::bench]
fn trial(bencher: Bencher) {
    let mut env = Minefield::new(MinefieldConfig::default()).expect("default config is valid");
    let mut obs = Observation::for_env(&env);
    let mut seed = 0;
    bencher.bench_local(|| {
        seed += 1;
        let _ = env.reset(seed, &mut obs);
        let mut steps = 0;
        while let Some(a) = obs.action_mask.iter().position(|&ok| ok) {
            match env.step(a, &mut obs) {
                Ok(s) if !(s.terminated || s.truncated) => {}
                _ => break,
            }
            steps += 1;
        }
        steps
    });
}
