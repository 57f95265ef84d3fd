//! The minefield environment: the world, its dynamics, sensors and rewards.

use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};
use tdfalcon::env::{EnvError, Environment, Observation, Step};

use crate::config::{ConfigError, MinefieldConfig, RewardMode};
use crate::encode::{SONAR_COUNT, STATE_WIDTH, encode_state, encode_state_into};
use crate::geometry::{Bearing, Heading, Move, Position};
use crate::grid::{Grid, Square};
use crate::layout::{Layout, LayoutError};

/// How a trial ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Outcome {
    /// The vehicle reached the target (terminal).
    Success,
    /// The vehicle entered a mine (terminal).
    Mine,
    /// The step limit passed without either (not terminal: truncated).
    Timeout,
}

impl std::fmt::Display for Outcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Outcome::Success => "success",
            Outcome::Mine => "mine",
            Outcome::Timeout => "timeout",
        })
    }
}

/// The measures of the current trial, returned with every observation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct TrialInfo {
    /// How the trial ended, or `None` while it is running.
    pub outcome: Option<Outcome>,
    /// Steps taken so far.
    pub steps: u32,
    /// Chebyshev distance from the vehicle's start cell to the target (at least 1): the
    /// fewest steps a trial can succeed in.
    pub start_distance: u32,
    /// The vehicle turned around before this observation because no move was feasible (see
    /// the [crate documentation](crate)).
    pub turned_around: bool,
}

impl TrialInfo {
    /// The normalized step `steps / start_distance` of a successful trial (1 is optimal), or
    /// `None` if the trial has not succeeded.
    pub fn normalized_step(&self) -> Option<f64> {
        (self.outcome == Some(Outcome::Success) && self.start_distance > 0)
            .then(|| f64::from(self.steps) / f64::from(self.start_distance))
    }
}

/// What one move did, without the observation (see [`Minefield::act`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition {
    /// The reward for the move.
    pub reward: f32,
    /// The trial ended on the target or a mine.
    pub terminated: bool,
    /// The trial ended at the step limit.
    pub truncated: bool,
}

/// The minefield navigation task: a field with mines, a target and a vehicle.
///
/// Implements [`Environment`] with 18-value observations ([`encode_state`]), 5 actions
/// ([`Move`]) and [`TrialInfo`] as the extra information. Conventions are in the
/// [crate documentation](crate).
#[derive(Debug, Clone)]
pub struct Minefield {
    config: MinefieldConfig,
    /// Mines and free cells, walled in.
    grid: Grid,
    /// The mines' cells as drawn (or as the layout lists them): put in row-major order only
    /// when asked for ([`Minefield::mines`]), not at every reset, where sorting them cost
    /// more than drawing them.
    mines: Vec<Position>,
    vehicle: Position,
    heading: Heading,
    target: Position,
    steps: u32,
    start_distance: u32,
    outcome: Option<Outcome>,
    /// A trial is running: `step` may be called.
    running: bool,
    turned_around: bool,
    /// [`Minefield::action_mask`]: sensed again whenever the cell or the heading changes
    /// (in `start` and `act`), read once or twice a step.
    feasible: [bool; Move::COUNT],
}

impl Minefield {
    /// A minefield with the given configuration. The field is drawn as by `reset(0)`, so the
    /// accessors and the rendering work, but no trial is running: call
    /// [`reset`](Environment::reset) before stepping.
    pub fn new(config: MinefieldConfig) -> Result<Self, ConfigError> {
        config.check()?;
        let mut field = Self {
            grid: Grid::new(config.width, config.height),
            mines: Vec::with_capacity(config.mines),
            config,
            vehicle: Position::new(0, 0),
            heading: Heading::North,
            target: Position::new(0, 0),
            steps: 0,
            start_distance: 0,
            outcome: None,
            running: false,
            turned_around: false,
            feasible: [false; Move::COUNT],
        };
        field.generate(0);
        field.start();
        Ok(field)
    }

    /// A field built by hand, with a trial running from it.
    ///
    /// The field's size and mine count are the layout's: they replace `config`'s `width`,
    /// `height` and `mines`, so later resets draw fields of the same size and mine count;
    /// `max_steps` and `reward` are taken from `config`. Without a heading in the layout the
    /// vehicle faces the compass direction nearest to the target, as after a reset. If no move
    /// is feasible from the given heading, the vehicle turns around (see
    /// [`TrialInfo::turned_around`]).
    pub fn from_layout(config: MinefieldConfig, layout: &Layout) -> Result<Self, LayoutError> {
        let config = MinefieldConfig {
            width: layout.width,
            height: layout.height,
            mines: layout.mines.len(),
            ..config
        };
        config.check()?;
        layout.check()?;
        let mut field = Self {
            grid: Grid::new(config.width, config.height),
            mines: layout.mines.clone(),
            config,
            vehicle: layout.vehicle,
            heading: layout.heading.unwrap_or(Heading::North),
            target: layout.target,
            steps: 0,
            start_distance: 0,
            outcome: None,
            running: true,
            turned_around: false,
            feasible: [false; Move::COUNT],
        };
        for i in 0..field.mines.len() {
            field.grid.set_mine(field.mines[i], true);
        }
        if layout.heading.is_none() {
            field.heading = field.heading_to_target();
        }
        field.start();
        Ok(field)
    }

    /// Parse a field drawn as text (see [`Layout::parse`]) and build it with
    /// [`Minefield::from_layout`].
    pub fn parse(config: MinefieldConfig, text: &str) -> Result<Self, LayoutError> {
        Self::from_layout(config, &Layout::parse(text)?)
    }

    /// The current field as a [`Layout`] (with the vehicle's heading), e.g. to record a
    /// trial's start for a replay.
    pub fn layout(&self) -> Layout {
        Layout {
            width: self.config.width,
            height: self.config.height,
            vehicle: self.vehicle,
            heading: Some(self.heading),
            target: self.target,
            mines: self.mines(),
        }
    }

    /// Draw a new field from `seed`: vehicle, target and mines on distinct cells, each
    /// uniformly among the cells still free (rejection sampling, in that order), from
    /// `Pcg64Mcg::seed_from_u64(seed)`.
    fn generate(&mut self, seed: u64) {
        let mut rng = Pcg64Mcg::seed_from_u64(seed);
        self.grid.clear_mines(&self.mines);
        self.mines.clear();
        // `check` bounds the cell count by MAX_SIDE², far below u32::MAX.
        let cells = u32::try_from(self.config.cells()).unwrap_or(u32::MAX);
        let width = self.config.width;
        let at = |cell: u32| {
            let cell = cell as usize;
            Position::new(cell % width, cell / width)
        };
        let vehicle = rng.random_range(0..cells);
        let mut target = rng.random_range(0..cells);
        while target == vehicle {
            target = rng.random_range(0..cells);
        }
        for _ in 0..self.config.mines {
            let mine = loop {
                let cell = rng.random_range(0..cells);
                let p = at(cell);
                if cell != vehicle
                    && cell != target
                    && self.grid.get(self.grid.index(p)) != Square::Mine
                {
                    break p;
                }
            };
            self.grid.set_mine(mine, true);
            self.mines.push(mine);
        }
        self.vehicle = at(vehicle);
        self.target = at(target);
        self.heading = self.heading_to_target();
    }

    /// Reset the trial counters and apply the turn-around rule to the start state.
    fn start(&mut self) {
        self.steps = 0;
        self.outcome = None;
        self.start_distance = u32::try_from(self.vehicle.chebyshev(self.target)).unwrap_or(0);
        self.turned_around = false;
        self.turn_around_if_stuck();
    }

    /// The compass direction nearest to the target (North if the vehicle is on it).
    fn heading_to_target(&self) -> Heading {
        let (dx, dy) = self.offset_to_target();
        Heading::toward(dx, dy).unwrap_or(Heading::North)
    }

    fn offset_to_target(&self) -> (i32, i32) {
        use crate::geometry::signed_diff;
        (
            signed_diff(self.target.x, self.vehicle.x),
            signed_diff(self.target.y, self.vehicle.y),
        )
    }

    /// If no move is feasible, turn by 180° (which always leaves one feasible: see the crate
    /// documentation).
    fn turn_around_if_stuck(&mut self) {
        self.feasible = self.sense_feasible();
        if !self.feasible.contains(&true) {
            self.heading = self.heading.opposite();
            self.turned_around = true;
            self.feasible = self.sense_feasible();
        }
    }

    /// What the square one step from the vehicle in `heading` holds.
    #[inline]
    fn ahead(&self, heading: Heading) -> Square {
        self.grid
            .get(self.grid.towards(self.grid.index(self.vehicle), heading))
    }

    // ----- accessors -----

    /// The configuration (after [`Minefield::from_layout`], with the layout's size and mine
    /// count).
    pub fn config(&self) -> &MinefieldConfig {
        &self.config
    }

    /// Number of columns.
    pub fn width(&self) -> usize {
        self.config.width
    }

    /// Number of rows.
    pub fn height(&self) -> usize {
        self.config.height
    }

    /// The vehicle's cell.
    pub fn vehicle(&self) -> Position {
        self.vehicle
    }

    /// The vehicle's heading.
    pub fn heading(&self) -> Heading {
        self.heading
    }

    /// The target's cell.
    pub fn target(&self) -> Position {
        self.target
    }

    /// The mines' cells, in row-major order (top row first, left to right within a row).
    pub fn mines(&self) -> Vec<Position> {
        let mut mines = self.mines.clone();
        mines.sort_unstable_by_key(|p| (p.y, p.x));
        mines
    }

    /// Whether `p` is a mine (false outside the field).
    pub fn is_mine(&self, p: Position) -> bool {
        p.x < self.config.width
            && p.y < self.config.height
            && self.grid.get(self.grid.index(p)) == Square::Mine
    }

    /// Steps taken in the current trial.
    pub fn steps(&self) -> u32 {
        self.steps
    }

    /// How the trial ended, or `None` while it runs (or before the first reset).
    pub fn outcome(&self) -> Option<Outcome> {
        self.outcome
    }

    /// Whether a trial is running (`step` may be called).
    pub fn is_running(&self) -> bool {
        self.running
    }

    /// The measures of the current trial.
    pub fn info(&self) -> TrialInfo {
        TrialInfo {
            outcome: self.outcome,
            steps: self.steps,
            start_distance: self.start_distance,
            turned_around: self.turned_around,
        }
    }

    /// Whether `action` may be taken from the current cell and heading: the cell it steps into
    /// is inside the field (entering a mine is feasible, and fatal). Ignores whether a trial
    /// is running.
    pub fn is_feasible(&self, action: Move) -> bool {
        self.ahead(action.heading_from(self.heading)) != Square::Wall
    }

    /// [`Minefield::is_feasible`] for every move, in action order.
    pub fn action_mask(&self) -> [bool; Move::COUNT] {
        self.feasible
    }

    /// [`Minefield::action_mask`], worked out from the cell and the heading.
    fn sense_feasible(&self) -> [bool; Move::COUNT] {
        let mut mask = [false; Move::COUNT];
        for (feasible, m) in mask.iter_mut().zip(Move::ALL) {
            *feasible = self.is_feasible(m);
        }
        mask
    }

    /// The sonar reading in the direction of `direction` (relative to the heading): `1 / d`,
    /// where `d ≥ 1` counts the cells from the vehicle to the nearest mine or to the first cell
    /// outside the field, that cell included. The target is not an obstacle.
    pub fn sonar_towards(&self, direction: Move) -> f32 {
        self.sonar()[direction.index()]
    }

    /// The five sonar readings, in move order (left, diagonal left, front, diagonal right,
    /// right); each in (0, 1].
    pub fn sonar(&self) -> [f32; SONAR_COUNT] {
        let headings = Move::ALL.map(|m| m.heading_from(self.heading));
        self.grid
            .obstacle_distances(self.vehicle, headings)
            .map(|d| 1.0 / d as f32)
    }

    /// The target's bearing relative to the heading (see [`Bearing::between`]).
    pub fn bearing(&self) -> Bearing {
        Bearing::between(self.heading, self.vehicle, self.target)
    }

    /// The encoded state: [`encode_state`] of the sonars and the bearing.
    pub fn observation(&self) -> [f32; STATE_WIDTH] {
        encode_state(&self.sonar(), self.bearing())
    }

    /// The mask returned with the current state: [`Minefield::action_mask`] while a trial
    /// runs or after a time-out, all false after the target or a mine.
    fn returned_mask(&self) -> [bool; Move::COUNT] {
        match self.outcome {
            Some(Outcome::Success | Outcome::Mine) => [false; Move::COUNT],
            _ => self.action_mask(),
        }
    }

    /// Write the current state and [`Minefield::returned_mask`] into `obs`.
    fn write_observation(&self, obs: &mut Observation) {
        // Resizing a buffer that has the width already does nothing (and the state's buffer
        // then always converts), and copies of a known length need no call.
        obs.state.resize(STATE_WIDTH, 0.0);
        if let Ok(state) = <&mut [f32; STATE_WIDTH]>::try_from(obs.state.as_mut_slice()) {
            encode_state_into(&self.sonar(), self.bearing(), state);
        }
        obs.action_mask.resize(Move::COUNT, false);
        obs.action_mask.copy_from_slice(&self.returned_mask());
    }

    /// Take one move without sensing (the core of [`Environment::step`], which then writes
    /// the observation); read the new state with the accessors.
    pub fn act(&mut self, action: Move) -> Result<Transition, EnvError> {
        if !self.running {
            return Err(EnvError::EpisodeOver);
        }
        let heading = action.heading_from(self.heading);
        let entered = self.ahead(heading);
        if entered == Square::Wall {
            return Err(EnvError::Infeasible {
                action: action.index(),
            });
        }
        let (dx, dy) = heading.delta();
        // Not a wall: the cell is inside the field.
        let next = Position::new(
            self.vehicle.x.wrapping_add_signed(dx),
            self.vehicle.y.wrapping_add_signed(dy),
        );
        self.heading = heading;
        self.vehicle = next;
        self.steps += 1;
        self.turned_around = false;
        let distance = self.vehicle.chebyshev(self.target);
        let shaped = match self.config.reward {
            RewardMode::Delayed => 0.0,
            RewardMode::Immediate => 1.0 / (1.0 + distance as f32),
        };
        let (reward, outcome) = if distance == 0 {
            (1.0, Some(Outcome::Success))
        } else if entered == Square::Mine {
            (0.0, Some(Outcome::Mine))
        } else if self.steps >= self.config.max_steps {
            (shaped, Some(Outcome::Timeout))
        } else {
            (shaped, None)
        };
        self.outcome = outcome;
        self.running = outcome.is_none();
        let terminated = matches!(outcome, Some(Outcome::Success | Outcome::Mine));
        if terminated {
            self.feasible = self.sense_feasible();
        } else {
            self.turn_around_if_stuck();
        }
        Ok(Transition {
            reward,
            terminated,
            truncated: outcome == Some(Outcome::Timeout),
        })
    }

    /// The text rendering of the field (the same as `Display`; see [`Layout::parse`] for the
    /// glyphs).
    pub fn render(&self) -> String {
        self.to_string()
    }
}

impl Environment for Minefield {
    type Info = TrialInfo;

    fn observation_width(&self) -> usize {
        STATE_WIDTH
    }

    fn action_count(&self) -> usize {
        Move::COUNT
    }

    fn reset(&mut self, seed: u64, obs: &mut Observation) -> Result<TrialInfo, EnvError> {
        self.generate(seed);
        self.running = true;
        self.start();
        self.write_observation(obs);
        Ok(self.info())
    }

    fn step(&mut self, action: usize, obs: &mut Observation) -> Result<Step<TrialInfo>, EnvError> {
        if !self.running {
            return Err(EnvError::EpisodeOver);
        }
        let Some(action) = Move::from_index(action) else {
            return Err(EnvError::ActionOutOfRange {
                action,
                count: Move::COUNT,
            });
        };
        let t = self.act(action)?;
        self.write_observation(obs);
        Ok(Step {
            reward: t.reward,
            terminated: t.terminated,
            truncated: t.truncated,
            info: self.info(),
        })
    }
}

impl std::fmt::Display for Minefield {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        crate::layout::write_grid(
            f,
            self.config.width,
            self.config.height,
            |p| self.is_mine(p),
            self.target,
            self.vehicle,
            Some(self.heading),
        )
    }
}
