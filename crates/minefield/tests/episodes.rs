//! Trials end to end, errors, configurations, the encoder and the rendering.

use minefield::{
    Bearing, ConfigError, Heading, Layout, LayoutError, Minefield, MinefieldConfig, Move, Outcome,
    Position, RewardMode, encode_state, schema, state_values,
};
mod common;

use common::{reset, step};
use tdfalcon::env::{EnvError, Environment, Observation};
use tdfalcon::rules::{Kind, Role};

fn config(reward: RewardMode, max_steps: u32) -> MinefieldConfig {
    MinefieldConfig {
        reward,
        max_steps,
        ..MinefieldConfig::default()
    }
}

// ----- trials -----

const TO_TARGET: &str = "
    . . . . .
    . . . . .
    → . T . .
    . . . . .
    . . . . .
";

#[test]
fn success_with_delayed_reward() {
    let mut env = Minefield::parse(config(RewardMode::Delayed, 30), TO_TARGET).expect("ok");
    assert_eq!(env.info().start_distance, 2);
    let s = step(&mut env, Move::Front.index()).expect("ok");
    assert_eq!((s.reward, s.terminated, s.truncated), (0.0, false, false));
    assert_eq!(s.info.outcome, None);
    let s = step(&mut env, Move::Front.index()).expect("ok");
    assert_eq!((s.reward, s.terminated, s.truncated), (1.0, true, false));
    assert_eq!(s.info.outcome, Some(Outcome::Success));
    assert_eq!(s.info.steps, 2);
    assert_eq!(s.info.normalized_step(), Some(1.0));
    assert_eq!(s.action_mask, vec![false; 5]);
    assert_eq!(env.bearing(), Bearing::Front);
    assert!(!env.is_running());
    assert_eq!(
        step(&mut env, Move::Front.index()),
        Err(EnvError::EpisodeOver)
    );
}

#[test]
fn success_with_immediate_reward() {
    let mut env = Minefield::parse(config(RewardMode::Immediate, 30), TO_TARGET).expect("ok");
    // A detour north and back; every step is rewarded 1 / (1 + d).
    let s = step(&mut env, Move::DiagonalLeft.index()).expect("ok");
    assert_eq!(env.vehicle(), Position::new(1, 1));
    assert_eq!((s.reward, s.terminated), (0.5, false));
    let s = step(&mut env, Move::DiagonalLeft.index()).expect("ok");
    assert_eq!(env.vehicle(), Position::new(1, 0));
    assert_eq!((s.reward, s.terminated), (1.0 / 3.0, false));
    let s = step(&mut env, Move::Right.index()).expect("ok"); // N → E
    assert_eq!(env.vehicle(), Position::new(2, 0));
    assert_eq!(s.reward, 1.0 / 3.0);
    let s = step(&mut env, Move::Right.index()).expect("ok"); // E → S
    assert_eq!(env.vehicle(), Position::new(2, 1));
    assert_eq!(s.reward, 0.5);
    let s = step(&mut env, Move::Front.index()).expect("ok");
    assert_eq!((s.reward, s.terminated, s.truncated), (1.0, true, false));
    assert_eq!(s.info.outcome, Some(Outcome::Success));
    assert_eq!(s.info.steps, 5);
    assert_eq!(s.info.normalized_step(), Some(2.5));
}

const INTO_MINE: &str = "
    . . . . .
    . . . . .
    → * . . T
    . . . . .
    . . . . .
";

#[test]
fn mine_in_both_reward_modes() {
    for mode in [RewardMode::Delayed, RewardMode::Immediate] {
        let mut env = Minefield::parse(config(mode, 30), INTO_MINE).expect("ok");
        assert_eq!(env.sonar()[2], 1.0, "the mine is adjacent in front");
        let s = step(&mut env, Move::Front.index()).expect("moving into a mine is feasible");
        assert_eq!(
            (s.reward, s.terminated, s.truncated),
            (0.0, true, false),
            "{mode:?}"
        );
        assert_eq!(s.info.outcome, Some(Outcome::Mine));
        assert_eq!(s.info.normalized_step(), None);
        assert_eq!(s.action_mask, vec![false; 5]);
        assert_eq!(env.render().lines().nth(2), Some(". X . . T"));
        assert_eq!(
            step(&mut env, Move::Front.index()),
            Err(EnvError::EpisodeOver)
        );
    }
}

const FAR: &str = "
    → . . . .
    . . . . .
    . . . . .
    . . . . .
    . . . . T
";

#[test]
fn timeout_with_delayed_reward() {
    let mut env = Minefield::parse(config(RewardMode::Delayed, 3), FAR).expect("ok");
    for _ in 0..2 {
        let s = step(&mut env, Move::Front.index()).expect("ok");
        assert_eq!((s.reward, s.terminated, s.truncated), (0.0, false, false));
    }
    let s = step(&mut env, Move::Front.index()).expect("ok");
    assert_eq!(env.vehicle(), Position::new(3, 0));
    assert_eq!((s.reward, s.terminated, s.truncated), (0.0, false, true));
    assert_eq!(s.info.outcome, Some(Outcome::Timeout));
    assert_eq!(s.info.steps, 3);
    assert_eq!(s.info.normalized_step(), None);
    // The state is not absorbing: its real mask comes back, for bootstrapping.
    assert_eq!(s.action_mask, vec![false, false, true, true, true]);
    assert_eq!(
        step(&mut env, Move::Front.index()),
        Err(EnvError::EpisodeOver)
    );
}

#[test]
fn timeout_with_immediate_reward() {
    let mut env = Minefield::parse(config(RewardMode::Immediate, 3), FAR).expect("ok");
    let s = step(&mut env, Move::DiagonalRight.index()).expect("ok"); // SE to (1,1), d = 3
    assert_eq!((s.reward, s.truncated), (0.25, false));
    let s = step(&mut env, Move::DiagonalLeft.index()).expect("ok"); // E to (2,1), d = 3
    assert_eq!((s.reward, s.truncated), (0.25, false));
    let s = step(&mut env, Move::Right.index()).expect("ok"); // S to (2,2), d = 2
    assert_eq!(env.vehicle(), Position::new(2, 2));
    assert_eq!(
        (s.reward, s.terminated, s.truncated),
        (1.0 / 3.0, false, true)
    );
    assert_eq!(s.info.outcome, Some(Outcome::Timeout));
}

#[test]
fn reaching_the_target_on_the_last_step_is_a_success() {
    let mut env = Minefield::parse(config(RewardMode::Delayed, 2), TO_TARGET).expect("ok");
    step(&mut env, Move::Front.index()).expect("ok");
    let s = step(&mut env, Move::Front.index()).expect("ok");
    assert_eq!((s.reward, s.terminated, s.truncated), (1.0, true, false));
    assert_eq!(s.info.outcome, Some(Outcome::Success));
    assert_eq!(env.render().lines().nth(2), Some(". . @ . ."));
}

#[test]
fn step_errors_leave_the_state_alone() {
    let mut env = Minefield::new(MinefieldConfig::default()).expect("ok");
    assert_eq!(
        step(&mut env, 0),
        Err(EnvError::EpisodeOver),
        "before the first reset"
    );
    let mut env = Minefield::parse(MinefieldConfig::default(), FAR).expect("ok");
    let before = env.layout();
    assert_eq!(
        step(&mut env, 5),
        Err(EnvError::ActionOutOfRange {
            action: 5,
            count: 5
        })
    );
    assert_eq!(
        step(&mut env, usize::MAX),
        Err(EnvError::ActionOutOfRange {
            action: usize::MAX,
            count: 5
        })
    );
    // Facing east in the top-left corner, Left (north) leaves the field.
    assert_eq!(step(&mut env, 0), Err(EnvError::Infeasible { action: 0 }));
    assert_eq!(
        env.act(Move::DiagonalLeft),
        Err(EnvError::Infeasible { action: 1 })
    );
    assert_eq!(env.layout(), before);
    assert_eq!(env.steps(), 0);
    assert!(env.is_running());
}

#[test]
fn reset_starts_a_fresh_trial() {
    let mut env = Minefield::parse(config(RewardMode::Delayed, 1), FAR).expect("ok");
    let s = step(&mut env, Move::Front.index()).expect("ok");
    assert!(s.truncated);
    let (r, info) = reset(&mut env, 3);
    assert!(env.is_running());
    assert_eq!(info.steps, 0);
    assert_eq!(info.outcome, None);
    assert_eq!(r.state.len(), env.observation_width());
    assert_eq!(r.action_mask.len(), env.action_count());
    // from_layout took the layout's size and mine count: later fields have them too.
    assert_eq!((env.width(), env.height(), env.mines().len()), (5, 5, 0));
    assert_eq!(
        info.start_distance as usize,
        env.vehicle().chebyshev(env.target())
    );
    assert_eq!(env.heading(), {
        let (v, t) = (env.vehicle(), env.target());
        Heading::toward(t.x as i32 - v.x as i32, t.y as i32 - v.y as i32).expect("distinct")
    });
}

#[test]
fn reset_and_step_overwrite_the_callers_buffer() {
    let mut env = Minefield::parse(config(RewardMode::Delayed, 30), TO_TARGET).expect("ok");
    // A buffer left with another task's width and values is overwritten whole.
    let mut obs = Observation {
        state: vec![0.5; 40],
        action_mask: vec![true; 9],
    };
    let s = env.step(Move::Front.index(), &mut obs).expect("ok");
    assert!(!s.terminated);
    assert_eq!(obs.state, env.observation().to_vec());
    assert_eq!(obs.action_mask, env.action_mask().to_vec());
    // The terminal step writes into the same memory: the state sensed on the target and an
    // all-false mask.
    let state_at = obs.state.as_ptr();
    let s = env.step(Move::Front.index(), &mut obs).expect("ok");
    assert!(s.terminated);
    assert_eq!(obs.state.as_ptr(), state_at);
    assert_eq!(obs.state, env.observation().to_vec());
    assert_eq!(obs.action_mask, vec![false; 5]);
    let info = env.reset(9, &mut obs).expect("ok");
    assert_eq!(info, env.info());
    assert_eq!(obs.state.as_ptr(), state_at);
    assert_eq!(obs.state, env.observation().to_vec());
    assert_eq!(obs.action_mask, env.action_mask().to_vec());
}

// ----- configurations -----

#[test]
fn default_config_is_the_papers() {
    let c = MinefieldConfig::default();
    assert_eq!((c.width, c.height, c.mines, c.max_steps), (16, 16, 10, 30));
    assert_eq!(c.reward, RewardMode::Delayed);
    assert_eq!(c.check(), Ok(()));
    assert_eq!(c.clone().validated(), Ok(c));
}

fn invalid(c: MinefieldConfig) -> ConfigError {
    let err = c.check().expect_err("invalid");
    assert_eq!(c.clone().validated(), Err(err.clone()));
    assert_eq!(Minefield::new(c).err(), Some(err.clone()));
    err
}

#[test]
fn invalid_width_below_two() {
    let err = invalid(MinefieldConfig {
        width: 1,
        ..MinefieldConfig::default()
    });
    assert_eq!(
        err,
        ConfigError::TooSmall {
            width: 1,
            height: 16
        }
    );
    assert_eq!(
        err.to_string(),
        "the field must be at least 2 × 2 cells, got 1 × 16"
    );
}

#[test]
fn invalid_height_zero() {
    let err = invalid(MinefieldConfig {
        height: 0,
        mines: 0,
        ..MinefieldConfig::default()
    });
    assert_eq!(
        err,
        ConfigError::TooSmall {
            width: 16,
            height: 0
        }
    );
}

#[test]
fn invalid_too_many_mines() {
    let err = invalid(MinefieldConfig {
        width: 3,
        height: 3,
        mines: 8,
        ..MinefieldConfig::default()
    });
    assert_eq!(
        err,
        ConfigError::TooManyMines {
            mines: 8,
            width: 3,
            height: 3,
            max: 7
        }
    );
    assert!(err.to_string().contains("at most 7 mines"), "{err}");
}

#[test]
fn full_field_is_valid() {
    let c = MinefieldConfig {
        width: 3,
        height: 3,
        mines: 7,
        ..MinefieldConfig::default()
    };
    let mut env = Minefield::new(c).expect("mines + 2 == cells is allowed");
    reset(&mut env, 11);
    assert_eq!(env.mines().len(), 7);
}

#[test]
fn invalid_zero_steps() {
    let err = invalid(MinefieldConfig {
        max_steps: 0,
        ..MinefieldConfig::default()
    });
    assert_eq!(err, ConfigError::ZeroSteps);
    assert!(err.to_string().contains("at least 1"));
}

#[test]
fn invalid_side_too_large() {
    let err = invalid(MinefieldConfig {
        width: MinefieldConfig::MAX_SIDE + 1,
        ..MinefieldConfig::default()
    });
    assert!(matches!(err, ConfigError::TooLarge { .. }), "{err:?}");
}

#[test]
fn invalid_layout_size() {
    let err = Minefield::parse(MinefieldConfig::default(), "A T").expect_err("1 row");
    assert_eq!(
        err,
        LayoutError::Config(ConfigError::TooSmall {
            width: 2,
            height: 1
        })
    );
    let err = Minefield::parse(
        MinefieldConfig {
            max_steps: 0,
            ..MinefieldConfig::default()
        },
        "A T\n. .",
    )
    .expect_err("zero steps");
    assert_eq!(err, LayoutError::Config(ConfigError::ZeroSteps));
}

#[test]
fn config_serde_round_trip_and_defaults() {
    let c = MinefieldConfig {
        width: 8,
        height: 6,
        mines: 4,
        max_steps: 20,
        reward: RewardMode::Immediate,
    };
    let json = serde_json::to_string(&c).expect("serializes");
    assert_eq!(
        serde_json::from_str::<MinefieldConfig>(&json).expect("parses"),
        c
    );
    let partial: MinefieldConfig = serde_json::from_str(r#"{"mines": 3}"#).expect("parses");
    assert_eq!(
        partial,
        MinefieldConfig {
            mines: 3,
            ..MinefieldConfig::default()
        }
    );
    assert!(serde_json::from_str::<MinefieldConfig>(r#"{"mine": 3}"#).is_err());
}

// ----- layouts -----

#[test]
#[allow(clippy::too_many_lines)] // a table of bad layouts and their messages
fn layout_errors() {
    let parse = |text| Layout::parse(text).expect_err("invalid");
    assert_eq!(
        parse(". x\nA T"),
        LayoutError::UnknownGlyph {
            line: 1,
            column: 3,
            glyph: 'x'
        }
    );
    assert_eq!(
        parse("A T .\n. ."),
        LayoutError::RaggedRow {
            line: 2,
            got: 2,
            expected: 3
        }
    );
    assert_eq!(
        parse("A T\nT ."),
        LayoutError::Duplicate {
            what: "target",
            line: 2,
            column: 1
        }
    );
    assert_eq!(
        parse("A T\n. →"),
        LayoutError::Duplicate {
            what: "vehicle",
            line: 2,
            column: 3
        }
    );
    assert_eq!(parse(". T\n. ."), LayoutError::NoVehicle);
    assert_eq!(parse("A .\n. ."), LayoutError::NoTarget);

    let base = Layout {
        width: 4,
        height: 4,
        vehicle: Position::new(0, 0),
        heading: None,
        target: Position::new(3, 3),
        mines: vec![Position::new(1, 1)],
    };
    let build = |layout: Layout| Minefield::from_layout(MinefieldConfig::default(), &layout).err();
    assert_eq!(build(base.clone()), None);
    assert!(matches!(
        build(Layout {
            target: Position::new(4, 0),
            ..base.clone()
        }),
        Some(LayoutError::OutOfBounds {
            what: "the target",
            ..
        })
    ));
    assert!(matches!(
        build(Layout {
            mines: vec![Position::new(0, 9)],
            ..base.clone()
        }),
        Some(LayoutError::OutOfBounds { what: "a mine", .. })
    ));
    assert!(matches!(
        build(Layout {
            target: Position::new(0, 0),
            ..base.clone()
        }),
        Some(LayoutError::Overlap { .. })
    ));
    assert!(matches!(
        build(Layout {
            mines: vec![Position::new(3, 3)],
            ..base.clone()
        }),
        Some(LayoutError::Overlap {
            second: "the target",
            ..
        })
    ));
    let err = build(Layout {
        mines: vec![Position::new(1, 1), Position::new(1, 1)],
        ..base
    })
    .expect("duplicate mine");
    assert_eq!(
        err.to_string(),
        "a mine and another mine are both at (1, 1)"
    );
}

#[test]
fn render_and_parse_round_trip() {
    let text = "\
. . . . . T
. * . . . .
. . ↗ . * .
. . . . . .";
    let env = Minefield::parse(MinefieldConfig::default(), text).expect("ok");
    assert_eq!(env.render(), text);
    assert_eq!(env.to_string(), text);
    assert_eq!(env.vehicle(), Position::new(2, 2));
    assert_eq!(env.heading(), Heading::NorthEast);
    assert_eq!(env.target(), Position::new(5, 0));
    assert_eq!(env.mines(), &[Position::new(1, 1), Position::new(4, 2)]);
    assert!(env.is_mine(Position::new(4, 2)));
    assert!(!env.is_mine(Position::new(40, 2)));
    assert_eq!(Layout::parse(&env.render()).expect("ok"), env.layout());
    assert_eq!(env.layout().to_string(), text);

    // A random field round-trips too.
    let mut env = Minefield::new(MinefieldConfig::default()).expect("ok");
    reset(&mut env, 42);
    let rendered = env.render();
    assert_eq!(rendered.lines().count(), 16);
    assert_eq!(rendered.matches('*').count(), 10);
    let again = Minefield::parse(MinefieldConfig::default(), &rendered).expect("ok");
    assert_eq!(again.layout(), env.layout());
}

// ----- encoder and schema -----

#[test]
fn schema_has_the_papers_names() {
    let s = schema();
    let names: Vec<&str> = s.attributes().iter().map(|a| a.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "LeftSonar",
            "DiagonalLeftSonar",
            "FrontSonar",
            "DiagonalRightSonar",
            "RightSonar",
            "TargetBearing",
            "Move"
        ]
    );
    assert_eq!(s.state_width(), 18);
    assert_eq!(s.action_width(), 5);
    for a in &s.attributes()[..5] {
        assert_eq!((a.role, &a.kind), (Role::State, &Kind::Numeric));
    }
    let values = |name: &str| match &s.attribute(name).expect("present").kind {
        Kind::Categorical(v) => v.clone(),
        Kind::Numeric => panic!("{name} is categorical"),
    };
    assert_eq!(
        values("TargetBearing"),
        [
            "Front",
            "DiagonalRight",
            "Right",
            "DiagonalBackRight",
            "Back",
            "DiagonalBackLeft",
            "Left",
            "DiagonalLeft"
        ]
    );
    assert_eq!(
        values("Move"),
        ["Left", "DiagonalLeft", "Front", "DiagonalRight", "Right"]
    );
    assert_eq!(s.attribute("Move").map(|a| a.role), Some(Role::Action));
}

#[test]
fn encoder_equals_schema_encode() {
    let s = schema();
    let sonar = [1.0, 0.5, 1.0 / 3.0, 0.25, 0.0625];
    for bearing in Bearing::ALL {
        let direct = encode_state(&sonar, bearing);
        let via = s
            .encode(Role::State, &state_values(&sonar, bearing))
            .expect("valid");
        assert_eq!(direct.to_vec(), via);
    }
    let v = encode_state(&sonar, Bearing::DiagonalBackLeft);
    assert_eq!(
        &v[..10],
        &[
            1.0,
            0.0,
            0.5,
            0.5,
            1.0 / 3.0,
            1.0 - 1.0 / 3.0,
            0.25,
            0.75,
            0.0625,
            0.9375
        ]
    );
    assert_eq!(&v[10..], &[0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]);

    // Along real trials.
    let mut env = Minefield::new(MinefieldConfig::default()).expect("ok");
    for seed in 0..50 {
        let mut obs = reset(&mut env, seed).0.state;
        loop {
            let via = s
                .encode(Role::State, &state_values(&env.sonar(), env.bearing()))
                .expect("valid");
            assert_eq!(obs, via);
            let Some(a) = env.action_mask().iter().position(|&ok| ok) else {
                break;
            };
            let step = step(&mut env, a).expect("feasible");
            obs = step.observation;
            if step.terminated || step.truncated {
                let via = s
                    .encode(Role::State, &state_values(&env.sonar(), env.bearing()))
                    .expect("valid");
                assert_eq!(obs, via);
                break;
            }
        }
    }
}
