//! Cells, compass headings, relative moves and target bearings.
//!
//! See the [crate documentation](crate) for the conventions (x to the right, y downwards,
//! headings clockwise from north).

use std::fmt;

use serde::{Deserialize, Serialize};

/// A cell of the field: `x` is the column (0 at the left, growing to the right) and `y` the
/// row (0 at the top, growing downwards), as in the text rendering.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Position {
    /// Column, 0 at the left edge.
    pub x: usize,
    /// Row, 0 at the top edge.
    pub y: usize,
}

impl Position {
    /// The cell at column `x`, row `y`.
    pub const fn new(x: usize, y: usize) -> Self {
        Self { x, y }
    }

    /// Chebyshev (king-move) distance: `max(|Δx|, |Δy|)`, the least number of moves between
    /// the two cells when diagonal steps are allowed.
    pub fn chebyshev(self, other: Position) -> usize {
        self.x.abs_diff(other.x).max(self.y.abs_diff(other.y))
    }
}

impl fmt::Display for Position {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "({}, {})", self.x, self.y)
    }
}

/// One of the eight compass directions, in clockwise order from north (index 0 to 7).
///
/// North is up (towards row 0, `Δy = −1`), east is right (`Δx = +1`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Heading {
    /// Up: `(0, −1)`.
    North,
    /// Up and right: `(+1, −1)`.
    NorthEast,
    /// Right: `(+1, 0)`.
    East,
    /// Down and right: `(+1, +1)`.
    SouthEast,
    /// Down: `(0, +1)`.
    South,
    /// Down and left: `(−1, +1)`.
    SouthWest,
    /// Left: `(−1, 0)`.
    West,
    /// Up and left: `(−1, −1)`.
    NorthWest,
}

impl Heading {
    /// All headings, in index (clockwise) order.
    pub const ALL: [Heading; 8] = [
        Heading::North,
        Heading::NorthEast,
        Heading::East,
        Heading::SouthEast,
        Heading::South,
        Heading::SouthWest,
        Heading::West,
        Heading::NorthWest,
    ];

    /// Index 0 (north) to 7 (north-west), clockwise.
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The heading with this index, if it is below 8.
    pub fn from_index(index: usize) -> Option<Heading> {
        Self::ALL.get(index).copied()
    }

    /// The step `(Δx, Δy)` one cell in this direction.
    pub const fn delta(self) -> (isize, isize) {
        // By index: a table read, not a branch per heading.
        const DELTAS: [(isize, isize); 8] = [
            (0, -1),
            (1, -1),
            (1, 0),
            (1, 1),
            (0, 1),
            (-1, 1),
            (-1, 0),
            (-1, -1),
        ];
        DELTAS[self as usize]
    }

    /// The heading turned by `eighths` × 45°, clockwise (to the right) when positive.
    pub const fn rotated(self, eighths: i32) -> Heading {
        // `& 7` is `rem_euclid(8)` for every i32 (8 divides 2³²), in one instruction.
        Self::ALL[((self as i32).wrapping_add(eighths) & 7) as usize]
    }

    /// The heading turned by 180°.
    pub const fn opposite(self) -> Heading {
        self.rotated(4)
    }

    /// The arrow drawn for a vehicle with this heading: `↑ ↗ → ↘ ↓ ↙ ← ↖`.
    pub const fn arrow(self) -> char {
        match self {
            Heading::North => '↑',
            Heading::NorthEast => '↗',
            Heading::East => '→',
            Heading::SouthEast => '↘',
            Heading::South => '↓',
            Heading::SouthWest => '↙',
            Heading::West => '←',
            Heading::NorthWest => '↖',
        }
    }

    /// The heading drawn as `arrow`, if it is one of [`Heading::arrow`]'s arrows.
    pub fn from_arrow(arrow: char) -> Option<Heading> {
        Self::ALL.into_iter().find(|h| h.arrow() == arrow)
    }

    /// The compass direction nearest to the direction of the offset `(dx, dy)` (x right,
    /// y down), or `None` for the zero offset.
    ///
    /// The eight directions own 45° sectors centred on them. A sector boundary lies at
    /// 22.5° (mod 45°) from an axis, where `|minor| / |major| = tan 22.5° = √2 − 1`; that ratio
    /// is irrational, so **no integer offset lies on a boundary** and the answer is never a
    /// tie. The test is done exactly in integer arithmetic (`(|dx| + |dy|)² < 2·dx²` means
    /// "within 22.5° of the horizontal axis"), so offsets very close to a boundary, such as
    /// `(12, 5)` (22.6°, diagonal) and `(5, 2)` (21.8°, axis), are classified correctly.
    pub fn toward(dx: i32, dy: i32) -> Option<Heading> {
        if dx == 0 && dy == 0 {
            return None;
        }
        let ax = u64::from(dx.unsigned_abs());
        let ay = u64::from(dy.unsigned_abs());
        // `(ax + ay)² < 2·ax²` less `ax²` on both sides: `ay·(ay + 2·ax) < ax²`, which fits
        // in 64 bits (ax, ay ≤ 2³¹, so the left side is below 3·2⁶²).
        let near_horizontal = ay * (ay + 2 * ax) < ax * ax;
        let near_vertical = ax * (ax + 2 * ay) < ay * ay;
        // Within 22.5° of an axis, the other component's sign is dropped; within 22.5° of a
        // diagonal both components are non-zero. The heading is then read from a table by the
        // signs: the sector is data, not a branch the predictor must guess every step.
        let sx = dx.signum() * i32::from(!near_vertical);
        let sy = dy.signum() * i32::from(!near_horizontal);
        Some(Self::of_signs(sx, sy))
    }

    /// The heading of the step `(sx, sy)`, each in {−1, 0, 1} and not both 0.
    fn of_signs(sx: i32, sy: i32) -> Heading {
        use Heading::*;
        // By `3·(sy + 1) + sx + 1`; the centre, `(0, 0)`, is never asked for.
        const BY_SIGNS: [Heading; 9] = [
            NorthWest, North, NorthEast, West, North, East, SouthWest, South, SouthEast,
        ];
        BY_SIGNS[(3 * (sy + 1) + sx + 1) as usize]
    }

    /// The heading's name, e.g. `"NorthEast"`.
    pub const fn name(self) -> &'static str {
        match self {
            Heading::North => "North",
            Heading::NorthEast => "NorthEast",
            Heading::East => "East",
            Heading::SouthEast => "SouthEast",
            Heading::South => "South",
            Heading::SouthWest => "SouthWest",
            Heading::West => "West",
            Heading::NorthWest => "NorthWest",
        }
    }
}

impl fmt::Display for Heading {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The five actions, relative to the heading: turn, then step one cell in the new heading.
///
/// The action index (0..5) is the discriminant; the same order is used for the five sonars.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Move {
    /// Turn −90° (to the left), then step.
    Left,
    /// Turn −45°, then step.
    DiagonalLeft,
    /// Keep the heading and step.
    Front,
    /// Turn +45°, then step.
    DiagonalRight,
    /// Turn +90° (to the right), then step.
    Right,
}

impl Move {
    /// Number of actions.
    pub const COUNT: usize = 5;

    /// All moves, in action-index order.
    pub const ALL: [Move; 5] = [
        Move::Left,
        Move::DiagonalLeft,
        Move::Front,
        Move::DiagonalRight,
        Move::Right,
    ];

    /// The action index, 0 (left) to 4 (right).
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The move with this action index, if it is below 5.
    pub fn from_index(index: usize) -> Option<Move> {
        Self::ALL.get(index).copied()
    }

    /// The turn in 45° steps, clockwise positive: −2, −1, 0, +1, +2.
    pub const fn turn(self) -> i32 {
        self as i32 - 2
    }

    /// The heading after turning from `heading` (the direction the step is taken in, and the
    /// direction this move's sonar looks in).
    pub const fn heading_from(self, heading: Heading) -> Heading {
        heading.rotated(self.turn())
    }

    /// The name used in the schema and in rules, e.g. `"DiagonalLeft"`.
    pub const fn name(self) -> &'static str {
        match self {
            Move::Left => "Left",
            Move::DiagonalLeft => "DiagonalLeft",
            Move::Front => "Front",
            Move::DiagonalRight => "DiagonalRight",
            Move::Right => "Right",
        }
    }
}

impl fmt::Display for Move {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The direction of the target relative to the heading, in eight 45° sectors, clockwise
/// from the front (the index is the number of 45° steps clockwise from the heading).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Bearing {
    /// Within 22.5° of the heading.
    Front,
    /// Around +45°.
    DiagonalRight,
    /// Around +90°.
    Right,
    /// Around +135°.
    DiagonalBackRight,
    /// Around 180°.
    Back,
    /// Around −135°.
    DiagonalBackLeft,
    /// Around −90°.
    Left,
    /// Around −45°.
    DiagonalLeft,
}

impl Bearing {
    /// Number of bearings.
    pub const COUNT: usize = 8;

    /// All bearings, in schema (clockwise) order.
    pub const ALL: [Bearing; 8] = [
        Bearing::Front,
        Bearing::DiagonalRight,
        Bearing::Right,
        Bearing::DiagonalBackRight,
        Bearing::Back,
        Bearing::DiagonalBackLeft,
        Bearing::Left,
        Bearing::DiagonalLeft,
    ];

    /// Index in schema order, 0 (front) to 7 (diagonal left).
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The bearing with this index, if it is below 8.
    pub fn from_index(index: usize) -> Option<Bearing> {
        Self::ALL.get(index).copied()
    }

    /// The bearing of the absolute direction `direction` seen with heading `heading`.
    pub const fn relative(heading: Heading, direction: Heading) -> Bearing {
        Self::ALL[(direction as usize + 8 - heading as usize) % 8]
    }

    /// The bearing of cell `to` seen from cell `from` with heading `heading`: the sector of
    /// [`Heading::toward`] relative to the heading (exact, never a tie). When the two cells
    /// coincide (the vehicle is on the target, which only happens in the final state of a
    /// successful trial) the bearing is [`Bearing::Front`] by convention.
    pub fn between(heading: Heading, from: Position, to: Position) -> Bearing {
        match Heading::toward(signed_diff(to.x, from.x), signed_diff(to.y, from.y)) {
            Some(direction) => Self::relative(heading, direction),
            None => Bearing::Front,
        }
    }

    /// The name used in the schema and in rules, e.g. `"DiagonalBackLeft"`.
    pub const fn name(self) -> &'static str {
        match self {
            Bearing::Front => "Front",
            Bearing::DiagonalRight => "DiagonalRight",
            Bearing::Right => "Right",
            Bearing::DiagonalBackRight => "DiagonalBackRight",
            Bearing::Back => "Back",
            Bearing::DiagonalBackLeft => "DiagonalBackLeft",
            Bearing::Left => "Left",
            Bearing::DiagonalLeft => "DiagonalLeft",
        }
    }
}

impl fmt::Display for Bearing {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// `a − b` as an `i32`, saturating (field sides are far below `i32::MAX`).
pub(crate) fn signed_diff(a: usize, b: usize) -> i32 {
    let magnitude = i32::try_from(a.abs_diff(b)).unwrap_or(i32::MAX);
    if a >= b { magnitude } else { -magnitude }
}
