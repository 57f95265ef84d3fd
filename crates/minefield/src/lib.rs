//! The minefield navigation task of the FALCON papers (Teng, Tan & Tan, IJCNN 2008).
//!
//! An autonomous vehicle must reach a target across a field with hidden mines, sensing the
//! mines with five sonars and the target by its bearing. [`Minefield`] implements
//! [`tdfalcon::env::Environment`]; [`schema`] gives the attribute names used by the rules.
//!
//! ```
//! use tdfalcon::env::{Environment, Observation};
//! use minefield::{Minefield, MinefieldConfig};
//!
//! let mut env = Minefield::new(MinefieldConfig::default())?;
//! // The caller owns the observation; reset and step overwrite it.
//! let mut obs = Observation::for_env(&env);
//! env.reset(7, &mut obs)?;
//! assert_eq!(obs.state.len(), 18);
//! let action = obs.action_mask.iter().position(|&ok| ok).unwrap_or(0);
//! let step = env.step(action, &mut obs)?;
//! println!("{env}\nreward {}, {:?}", step.reward, step.info);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # Coordinates
//!
//! A cell is a [`Position`] `(x, y)`: `x` is the column, 0 at the left, growing to the right;
//! `y` is the row, 0 at the **top**, growing **downwards** (screen convention). The text
//! rendering prints row 0 first. Fields are `width × height` cells (default 16 × 16).
//!
//! # Heading and moves
//!
//! The vehicle faces one of eight [`Heading`]s, indexed clockwise from north: North (up,
//! `Δy = −1`), NorthEast, East (right, `Δx = +1`), SouthEast, South, SouthWest, West,
//! NorthWest. Turning right is clockwise.
//!
//! The five actions ([`Move`], indices 0–4) are Left (−90°), DiagonalLeft (−45°), Front (0°),
//! DiagonalRight (+45°) and Right (+90°): the vehicle turns by that angle, then steps one cell
//! in its new heading, so after the move it faces the way it moved. Diagonal steps are one
//! step (Chebyshev geometry).
//!
//! **Feasibility.** A move whose cell lies outside the field is infeasible and masked out;
//! moving into a mine is feasible (and ends the trial). Stepping with an infeasible or an
//! out-of-range action, before a reset or after the end of a trial is an [`EnvError`].
//!
//! **Turn-around.** Whenever the environment is about to return a state in which the vehicle
//! can still act (after a reset, after a non-terminal move, after a time-out) and none of the
//! five moves is feasible, the vehicle turns by 180° on its cell and senses again; the
//! returned observation and mask are those of the turned vehicle, and
//! [`TrialInfo::turned_around`] is set. This costs no step and gives no reward. It happens
//! only in a corner, facing diagonally out of it (a corner is the only cell with five
//! consecutive directions leading outside); since both sides are at least 2 cells, every cell
//! has at least three neighbours inside the field and, after turning, they all lie among the
//! five move directions. **The returned mask of a non-terminal state therefore always has at
//! least one feasible action** (three, after a turn-around).
//!
//! **Initial heading.** At the start of a trial the vehicle faces the compass direction
//! nearest to the direction of the target ([`Heading::toward`]). There are never ties: see
//! *bearing* below.
//!
//! # Sensors
//!
//! Five sonars look left, diagonally left, front, diagonally right and right of the heading
//! (the directions of the five moves, in the same order). Each reads `1 / d`, where `d ≥ 1` is
//! the number of cells from the vehicle to the nearest obstacle in that direction, the
//! obstacle's cell included. Mines and the first cell outside the field are obstacles; the
//! target is not. So an adjacent mine or wall reads 1, one free cell before it 0.5, two free
//! cells 1/3; along a diagonal each diagonal step counts as one cell. Readings are in (0, 1].
//!
//! The target's [`Bearing`] is the direction of the target relative to the heading, in eight
//! 45° sectors centred on Front, DiagonalRight, Right, DiagonalBackRight, Back,
//! DiagonalBackLeft, Left, DiagonalLeft (clockwise): Front covers −22.5° to +22.5° from the
//! heading, and so on. **Sector boundaries.** A boundary at 22.5° (mod 45°) from a compass
//! direction has slope `tan 22.5° = √2 − 1`, which is irrational, so the offset between two
//! cells never lies exactly on one: every target is strictly inside one sector and there is no
//! tie to break. The classification is computed exactly in integer arithmetic (not with
//! floating-point angles), so offsets very close to a boundary, e.g. `(12, 5)` at 22.62° or
//! `(5, 2)` at 21.80°, get the right sector. The only degenerate case is the vehicle on the
//! target (the final state of a success), whose bearing is Front by convention.
//!
//! # State vector
//!
//! 18 values in [`schema`] order (see [`encode_state`]): each sonar followed by its complement
//! (`s_L, 1−s_L, s_DL, 1−s_DL, s_F, 1−s_F, s_DR, 1−s_DR, s_R, 1−s_R`), then the bearing
//! one-hot in the order above.
//!
//! # Trials
//!
//! [`reset(seed)`](tdfalcon::env::Environment::reset) draws a new field from
//! `rand_pcg::Pcg64Mcg::seed_from_u64(seed)`: the vehicle's cell, then the target's, then each
//! mine's, each uniform among the cells still free; the same seed and configuration always
//! give the same field. A trial ends
//! - with [`Outcome::Success`] when the vehicle enters the target's cell: reward 1,
//!   `terminated`;
//! - with [`Outcome::Mine`] when it enters a mine: reward 0, `terminated`;
//! - with [`Outcome::Timeout`] when `max_steps` steps (default 30) have been taken without
//!   either (reaching the target on the last step is a success): `truncated`, not terminated,
//!   because the state is not absorbing. The reward is that of an ordinary step (0 when
//!   delayed, `1 / (1 + d)` when immediate: see [`RewardMode`]).
//!
//! The mask returned with a terminated step is all false (there is no further decision); the
//! mask returned with a truncated step is the real mask of the final state, for learners that
//! bootstrap from it.
//!
//! # Measures
//!
//! Each observation carries a [`TrialInfo`]: the outcome, the steps taken and the Chebyshev
//! distance from the start to the target, whence [`TrialInfo::normalized_step`].

mod config;
mod encode;
mod field;
mod geometry;
mod grid;
pub mod layout;
mod rule_sets;

pub use config::{ConfigError, MinefieldConfig, RewardMode};
pub use encode::{
    BEARING_ATTRIBUTE, MOVE_ATTRIBUTE, SONAR_ATTRIBUTES, SONAR_COUNT, STATE_WIDTH, encode_state,
    schema, state_values,
};
pub use field::{Minefield, Outcome, Transition, TrialInfo};
pub use geometry::{Bearing, Heading, Move, Position};
pub use layout::{Layout, LayoutError};
#[cfg(feature = "synthetic")]
pub use rule_sets::synthetic_shape;
pub use rule_sets::{RuleSet, rule_set, rule_sets};
pub use tdfalcon::env::EnvError;
