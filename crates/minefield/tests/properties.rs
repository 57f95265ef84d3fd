//! Property tests: generated fields, determinism, and invariants along random trials.

use std::collections::HashSet;

use minefield::{
    Heading, Minefield, MinefieldConfig, Move, Outcome, Position, RewardMode, schema, state_values,
};
use proptest::prelude::*;
mod common;

use common::{reset, step};
use tdfalcon::rules::Role;

fn configs() -> impl Strategy<Value = MinefieldConfig> {
    (2usize..=12, 2usize..=12, 1u32..=40, any::<bool>()).prop_flat_map(|(w, h, steps, shaped)| {
        (0..=w * h - 2).prop_map(move |mines| MinefieldConfig {
            width: w,
            height: h,
            mines,
            max_steps: steps,
            reward: if shaped {
                RewardMode::Immediate
            } else {
                RewardMode::Delayed
            },
        })
    })
}

/// The sonar reading recomputed naively: walk `k` cells until a mine or the outside.
fn reference_sonar(env: &Minefield, heading: Heading) -> f32 {
    let (dx, dy) = heading.delta();
    let v = env.vehicle();
    for k in 1.. {
        let x = v.x as isize + k * dx;
        let y = v.y as isize + k * dy;
        let outside = x < 0 || y < 0 || x >= env.width() as isize || y >= env.height() as isize;
        if outside || env.is_mine(Position::new(x as usize, y as usize)) {
            return 1.0 / k as f32;
        }
    }
    unreachable!()
}

/// The feasibility of each move recomputed naively: the cell it steps into is inside.
fn reference_mask(env: &Minefield) -> [bool; 5] {
    Move::ALL.map(|m| {
        let (dx, dy) = m.heading_from(env.heading()).delta();
        let (x, y) = (env.vehicle().x as isize + dx, env.vehicle().y as isize + dy);
        x >= 0 && y >= 0 && x < env.width() as isize && y < env.height() as isize
    })
}

/// [`Heading::toward`]'s sector test as first written, in 128-bit arithmetic.
fn reference_toward(dx: i32, dy: i32) -> Option<Heading> {
    if dx == 0 && dy == 0 {
        return None;
    }
    let ax = u128::from(dx.unsigned_abs());
    let ay = u128::from(dy.unsigned_abs());
    let sum_sq = (ax + ay) * (ax + ay);
    Some(if sum_sq < 2 * ax * ax {
        if dx > 0 { Heading::East } else { Heading::West }
    } else if sum_sq < 2 * ay * ay {
        if dy > 0 {
            Heading::South
        } else {
            Heading::North
        }
    } else {
        match (dx > 0, dy > 0) {
            (true, false) => Heading::NorthEast,
            (true, true) => Heading::SouthEast,
            (false, true) => Heading::SouthWest,
            (false, false) => Heading::NorthWest,
        }
    })
}

#[test]
fn toward_agrees_with_the_wide_arithmetic_at_the_extremes() {
    let extremes = [i32::MIN, i32::MIN + 1, -1, 0, 1, i32::MAX - 1, i32::MAX];
    for dx in extremes {
        for dy in extremes {
            assert_eq!(
                Heading::toward(dx, dy),
                reference_toward(dx, dy),
                "({dx}, {dy})"
            );
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn toward_agrees_with_the_wide_arithmetic(dx in any::<i32>(), dy in any::<i32>(), small in -40i32..=40) {
        prop_assert_eq!(Heading::toward(dx, dy), reference_toward(dx, dy));
        prop_assert_eq!(Heading::toward(dx, small), reference_toward(dx, small));
        prop_assert_eq!(Heading::toward(small, dy), reference_toward(small, dy));
    }

    #[test]
    fn generated_fields_have_distinct_cells(config in configs(), seed in any::<u64>()) {
        let mut env = Minefield::new(config.clone()).expect("valid");
        reset(&mut env, seed);
        let mut cells = HashSet::new();
        let inside = |p: Position| p.x < config.width && p.y < config.height;
        prop_assert!(inside(env.vehicle()) && inside(env.target()));
        cells.insert(env.vehicle());
        cells.insert(env.target());
        for m in env.mines() {
            prop_assert!(inside(m));
            prop_assert!(env.is_mine(m));
            cells.insert(m);
        }
        prop_assert_eq!(env.mines().len(), config.mines);
        let row_major = |p: &Position| (p.y, p.x);
        prop_assert!(env.mines().is_sorted_by_key(row_major), "mines in row-major order");
        prop_assert_eq!(cells.len(), config.mines + 2);
        let mine_cells = (0..config.width)
            .flat_map(|x| (0..config.height).map(move |y| Position::new(x, y)))
            .filter(|&p| env.is_mine(p))
            .count();
        prop_assert_eq!(mine_cells, config.mines);
        let info = env.info();
        prop_assert!(info.start_distance >= 1);
        prop_assert_eq!(info.start_distance as usize, env.vehicle().chebyshev(env.target()));
    }

    #[test]
    fn same_seed_same_field(config in configs(), seed in any::<u64>(), other in any::<u64>()) {
        let mut a = Minefield::new(config.clone()).expect("valid");
        let mut b = Minefield::new(config).expect("valid");
        let first = reset(&mut a, seed);
        reset(&mut b, other);
        let again = reset(&mut b, seed);
        prop_assert_eq!(first, again);
        prop_assert_eq!(a.layout(), b.layout());
        prop_assert_eq!(a.render(), b.render());
    }

    #[test]
    fn trials_keep_their_invariants(
        config in configs(),
        seed in any::<u64>(),
        choices in proptest::collection::vec(any::<u8>(), 40),
    ) {
        let schema = schema();
        let mut env = Minefield::new(config.clone()).expect("valid");
        let (start, _) = reset(&mut env, seed);
        let mut mask = start.action_mask;
        let mut observation = start.state;
        let mut ended = false;
        for choice in choices {
            // The state just returned.
            for (m, s) in Move::ALL.into_iter().zip(env.sonar()) {
                prop_assert!(s > 0.0 && s <= 1.0, "sonar {} = {}", m, s);
                prop_assert_eq!(s, reference_sonar(&env, m.heading_from(env.heading())));
            }
            // The mask kept by the field is the one its cell and heading give, also after
            // the end of a trial.
            prop_assert_eq!(env.action_mask(), reference_mask(&env));
            prop_assert!(observation.iter().all(|v| (0.0..=1.0).contains(v)));
            let encoded = schema
                .encode(Role::State, &state_values(&env.sonar(), env.bearing()))
                .expect("valid values");
            prop_assert_eq!(&observation, &encoded);
            if ended {
                break;
            }
            let feasible: Vec<usize> = (0..5).filter(|&a| mask[a]).collect();
            prop_assert!(!feasible.is_empty(), "a running trial always has a move");
            prop_assert_eq!(mask.clone(), env.action_mask().to_vec());
            let action = feasible[choice as usize % feasible.len()];
            let before = env.vehicle();
            let step = step(&mut env, action).expect("feasible");
            prop_assert_eq!(before.chebyshev(env.vehicle()), 1);
            prop_assert!(step.info.steps <= config.max_steps);
            prop_assert!((0.0..=1.0).contains(&step.reward));
            prop_assert!(!(step.terminated && step.truncated));
            match step.info.outcome {
                None => prop_assert!(!step.terminated && !step.truncated),
                Some(Outcome::Success) => {
                    prop_assert!(step.terminated);
                    prop_assert_eq!(step.reward, 1.0);
                    prop_assert_eq!(env.vehicle(), env.target());
                }
                Some(Outcome::Mine) => {
                    prop_assert!(step.terminated);
                    prop_assert_eq!(step.reward, 0.0);
                    prop_assert!(env.is_mine(env.vehicle()));
                }
                Some(Outcome::Timeout) => {
                    prop_assert!(step.truncated);
                    prop_assert_eq!(step.info.steps, config.max_steps);
                    prop_assert!(step.action_mask.contains(&true));
                }
            }
            if step.terminated {
                prop_assert!(!step.action_mask.contains(&true));
            }
            ended = step.terminated || step.truncated;
            mask = step.action_mask;
            observation = step.observation;
        }
    }
}

/// From `seed`, a walk of the feasible moves `choices` picks: in every state on the way, each
/// sonar reading (`sonar()` and `sonar_towards` of each move) is the naive walk's.
fn check_sonar_along_a_walk(
    config: MinefieldConfig,
    seed: u64,
    choices: &[u8],
) -> Result<(), TestCaseError> {
    let mut env = Minefield::new(config).expect("valid");
    reset(&mut env, seed);
    for &choice in choices {
        for (m, s) in Move::ALL.into_iter().zip(env.sonar()) {
            let expected = reference_sonar(&env, m.heading_from(env.heading()));
            prop_assert_eq!(s, expected);
            prop_assert_eq!(env.sonar_towards(m), expected);
        }
        let feasible: Vec<usize> = (0..5).filter(|&a| env.action_mask()[a]).collect();
        let step = step(&mut env, feasible[choice as usize % feasible.len()]).expect("feasible");
        if step.terminated || step.truncated {
            break;
        }
    }
    Ok(())
}

/// Long, narrow fields (60 to 68 cells one way, 2 to 6 the other) with up to a third of the
/// cells mined: rays both long and short, walls and mines close together.
fn wide_configs() -> impl Strategy<Value = MinefieldConfig> {
    (60usize..=68, 2usize..=6, any::<bool>()).prop_flat_map(|(long, short, tall)| {
        let (width, height) = if tall { (short, long) } else { (long, short) };
        (0..=width * height / 3).prop_map(move |mines| MinefieldConfig {
            width,
            height,
            mines,
            max_steps: 200,
            reward: RewardMode::Delayed,
        })
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn sonar_reads_the_nearest_obstacle_on_long_fields(
        config in wide_configs(),
        seed in any::<u64>(),
        choices in proptest::collection::vec(any::<u8>(), 60),
    ) {
        check_sonar_along_a_walk(config, seed, &choices)?;
    }
}

/// Large fields, 58 to 66 cells a side with up to a fifth of the cells mined: both sides of
/// the largest side (62) whose rays are read from one 64-bit word a line, and long diagonals.
fn large_configs() -> impl Strategy<Value = MinefieldConfig> {
    (58usize..=66, 58usize..=66).prop_flat_map(|(width, height)| {
        (0..=width * height / 5).prop_map(move |mines| MinefieldConfig {
            width,
            height,
            mines,
            max_steps: 200,
            reward: RewardMode::Delayed,
        })
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn sonar_reads_the_nearest_obstacle_on_large_fields(
        config in large_configs(),
        seed in any::<u64>(),
        choices in proptest::collection::vec(any::<u8>(), 60),
    ) {
        check_sonar_along_a_walk(config, seed, &choices)?;
    }
}

/// Vehicle cells are drawn uniformly: on a 4 × 4 field, 16 000 trials put the vehicle about
/// 1 000 times on each cell (the bounds are about ±7 standard deviations).
#[test]
fn start_cells_are_uniform() {
    let config = MinefieldConfig {
        width: 4,
        height: 4,
        mines: 3,
        ..MinefieldConfig::default()
    };
    let mut env = Minefield::new(config).expect("valid");
    let mut vehicle = [0u32; 16];
    let mut target = [0u32; 16];
    let mut mine = [0u32; 16];
    for seed in 0..16_000 {
        reset(&mut env, seed);
        vehicle[env.vehicle().y * 4 + env.vehicle().x] += 1;
        target[env.target().y * 4 + env.target().x] += 1;
        for m in env.mines() {
            mine[m.y * 4 + m.x] += 1;
        }
    }
    for cell in 0..16 {
        assert!((790..=1210).contains(&vehicle[cell]), "vehicle {vehicle:?}");
        assert!((790..=1210).contains(&target[cell]), "target {target:?}");
        assert!((2650..=3350).contains(&mine[cell]), "mine {mine:?}");
    }
}
