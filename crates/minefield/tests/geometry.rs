//! Sonars, bearings, moves, feasibility masks and the turn-around, on hand-made fields.

mod common;

use common::step as env_step;
use minefield::{Bearing, Heading, Layout, Minefield, MinefieldConfig, Move, Position};

fn field(text: &str) -> Minefield {
    Minefield::parse(MinefieldConfig::default(), text).expect("valid layout")
}

/// The same field with the vehicle turned to `heading`.
fn facing(text: &str, heading: Heading) -> Minefield {
    let mut layout = Layout::parse(text).expect("valid layout");
    layout.heading = Some(heading);
    Minefield::from_layout(MinefieldConfig::default(), &layout).expect("valid layout")
}

const THIRD: f32 = 1.0 / 3.0;

// ----- sonars -----

/// Vehicle in the middle of a 7 × 7 field with mines adjacent (left), two cells away
/// (north-west), three cells away (north) and two cells away (east); the south-east diagonal
/// passes over the target, which is not an obstacle.
const MINES_AROUND: &str = "
    . . . * . . .
    . * . . . . .
    . . . . . . .
    . . * A * . .
    . . . . . . .
    . . . . . . .
    . . . . . . T
";

#[test]
fn sonar_with_mines_heading_north() {
    let env = facing(MINES_AROUND, Heading::North);
    // left W: adjacent mine; diag-left NW: one free cell then a mine; front N: two free cells
    // then a mine; diag-right NE: three free cells then the wall; right E: adjacent mine.
    assert_eq!(env.sonar(), [1.0, 0.5, THIRD, 0.25, 1.0]);
}

#[test]
fn sonar_with_mines_heading_east() {
    let env = facing(MINES_AROUND, Heading::East);
    // left N, diag-left NE, front E, diag-right SE (over the target), right S.
    assert_eq!(env.sonar(), [THIRD, 0.25, 1.0, 0.25, 0.25]);
}

#[test]
fn sonar_with_mines_diagonal_headings() {
    let env = facing(MINES_AROUND, Heading::NorthEast);
    // left NW, diag-left N, front NE, diag-right E, right SE.
    assert_eq!(env.sonar(), [0.5, THIRD, 0.25, 1.0, 0.25]);
    let env = facing(MINES_AROUND, Heading::SouthWest);
    // left SE, diag-left S, front SW, diag-right W, right NW.
    assert_eq!(env.sonar(), [0.25, 0.25, 0.25, 1.0, 0.5]);
    let env = facing(MINES_AROUND, Heading::NorthWest);
    // left SW, diag-left W, front NW, diag-right N, right NE.
    assert_eq!(env.sonar(), [0.25, 1.0, 0.5, THIRD, 0.25]);
}

#[test]
fn sonar_with_mines_heading_south_and_west() {
    let env = facing(MINES_AROUND, Heading::South);
    // left E, diag-left SE, front S, diag-right SW, right W.
    assert_eq!(env.sonar(), [1.0, 0.25, 0.25, 0.25, 1.0]);
    let env = facing(MINES_AROUND, Heading::West);
    // left S, diag-left SW, front W, diag-right NW, right N.
    assert_eq!(env.sonar(), [0.25, 0.25, 1.0, 0.5, THIRD]);
}

#[test]
fn sonar_individual_directions_match_the_array() {
    let env = facing(MINES_AROUND, Heading::SouthEast);
    let each = Move::ALL.map(|m| env.sonar_towards(m));
    assert_eq!(env.sonar(), each);
    // left NE, diag-left E, front SE, diag-right S, right SW.
    assert_eq!(each, [0.25, 1.0, 0.25, 0.25, 0.25]);
}

#[test]
fn sonar_walls_in_a_corner() {
    let env = field(
        "
        → . . .
        . . . .
        . . . .
        . . . T
        ",
    );
    // left N and diag-left NE: the wall is adjacent; front E, diag-right SE (over the
    // target) and right S: three free cells, then the wall.
    assert_eq!(env.sonar(), [1.0, 1.0, 0.25, 0.25, 0.25]);
}

#[test]
fn sonar_walls_along_an_edge() {
    let env = field(
        "
        . . . . .
        . . . . .
        ↑ . . . .
        . . . . .
        . . . . T
        ",
    );
    // left W, diag-left NW: wall adjacent; front N: 2 free; diag-right NE: 2 free (1,1) (2,0);
    // right E: 4 free.
    assert_eq!(env.sonar(), [1.0, 1.0, THIRD, THIRD, 0.2]);
}

#[test]
fn sonar_open_field_reads_the_walls() {
    let env = facing(
        "
        . . . . . . .
        . . . . . . .
        . . . . . . .
        . . . A . . .
        . . . . . . .
        . . . . . . .
        . . . . . . T
        ",
        Heading::North,
    );
    assert_eq!(env.sonar(), [0.25; 5]);
}

#[test]
fn sonar_mine_several_cells_away_on_a_diagonal() {
    let env = field(
        "
        . . . . . . T
        . . . . . . .
        . . . . . . .
        . . . . * . .
        . . . . . . .
        . . . . . . .
        ↗ . . . . . .
        ",
    );
    // The mine at (4,3) is off every ray from (0,6): diag-left N, front NE (over the target)
    // and diag-right E each cross six free cells to the wall; left NW and right SE hit it.
    assert_eq!(env.sonar(), [1.0, 1.0 / 7.0, 1.0 / 7.0, 1.0 / 7.0, 1.0]);
    let env = field(
        "
        . . . . . . T
        . . . . . . .
        . . . . * . .
        . . . . . . .
        . . . . . . .
        . . . . . . .
        ↗ . . . . . .
        ",
    );
    // Mine at (4,2) on the NE diagonal from (0,6): cells (1,5) (2,4) (3,3) free, d = 4.
    assert_eq!(env.sonar()[2], 0.25);
}

// ----- bearings -----

/// Vehicle at (4,4) in a 9 × 9 field; the target at `(4 + dx, 4 + dy)`.
fn bearing_of(heading: Heading, dx: isize, dy: isize) -> Bearing {
    let layout = Layout {
        width: 9,
        height: 9,
        vehicle: Position::new(4, 4),
        heading: Some(heading),
        target: Position::new(
            4usize.wrapping_add_signed(dx),
            4usize.wrapping_add_signed(dy),
        ),
        mines: vec![],
    };
    let env = Minefield::from_layout(MinefieldConfig::default(), &layout).expect("valid");
    assert_eq!(env.heading(), heading);
    env.bearing()
}

/// One target per compass direction (dx, dy), near and far, in clockwise order from north.
const COMPASS: [[(isize, isize); 2]; 8] = [
    [(0, -1), (0, -4)],
    [(1, -1), (3, -3)],
    [(1, 0), (4, 0)],
    [(1, 1), (4, 4)],
    [(0, 1), (0, 3)],
    [(-1, 1), (-2, 2)],
    [(-1, 0), (-4, 0)],
    [(-1, -1), (-4, -4)],
];

#[test]
fn bearing_all_sectors_heading_north() {
    use Bearing::*;
    let expected = [
        Front,
        DiagonalRight,
        Right,
        DiagonalBackRight,
        Back,
        DiagonalBackLeft,
        Left,
        DiagonalLeft,
    ];
    for (offsets, want) in COMPASS.iter().zip(expected) {
        for &(dx, dy) in offsets {
            assert_eq!(bearing_of(Heading::North, dx, dy), want, "({dx}, {dy})");
        }
    }
}

#[test]
fn bearing_all_sectors_heading_east() {
    use Bearing::*;
    let expected = [
        Left,
        DiagonalLeft,
        Front,
        DiagonalRight,
        Right,
        DiagonalBackRight,
        Back,
        DiagonalBackLeft,
    ];
    for (offsets, want) in COMPASS.iter().zip(expected) {
        for &(dx, dy) in offsets {
            assert_eq!(bearing_of(Heading::East, dx, dy), want, "({dx}, {dy})");
        }
    }
}

#[test]
fn bearing_all_sectors_heading_south_west() {
    use Bearing::*;
    let expected = [
        DiagonalBackRight,
        Back,
        DiagonalBackLeft,
        Left,
        DiagonalLeft,
        Front,
        DiagonalRight,
        Right,
    ];
    for (offsets, want) in COMPASS.iter().zip(expected) {
        for &(dx, dy) in offsets {
            assert_eq!(bearing_of(Heading::SouthWest, dx, dy), want, "({dx}, {dy})");
        }
    }
}

#[test]
fn bearing_every_heading_is_a_rotation() {
    for heading in Heading::ALL {
        for (direction, offsets) in COMPASS.iter().enumerate() {
            let want = Bearing::ALL[(direction + 8 - heading.index()) % 8];
            for &(dx, dy) in offsets {
                assert_eq!(bearing_of(heading, dx, dy), want, "{heading} ({dx}, {dy})");
            }
        }
    }
}

#[test]
fn bearing_off_axis_targets() {
    // Knight-move offsets are 26.6° from an axis: in the diagonal sector.
    assert_eq!(bearing_of(Heading::North, 1, -2), Bearing::DiagonalRight);
    assert_eq!(bearing_of(Heading::North, 2, -1), Bearing::DiagonalRight);
    assert_eq!(bearing_of(Heading::North, -2, 1), Bearing::DiagonalBackLeft);
    // 18.4° from an axis: in the axis sector.
    assert_eq!(bearing_of(Heading::North, 1, -3), Bearing::Front);
    assert_eq!(bearing_of(Heading::North, 3, 1), Bearing::Right);
    assert_eq!(bearing_of(Heading::East, -4, -1), Bearing::Back);
}

/// Sector boundaries (22.5° + k·45°) have an irrational slope, so no cell offset lies on one;
/// the offsets nearest to them are classified exactly, on the correct side.
#[test]
fn bearing_next_to_sector_boundaries() {
    // (5, 2): 21.80° below the east axis, inside East; (12, 5): 22.62°, inside SouthEast.
    assert_eq!(Heading::toward(5, 2), Some(Heading::East));
    assert_eq!(Heading::toward(12, 5), Some(Heading::SouthEast));
    assert_eq!(Heading::toward(29, 12), Some(Heading::East)); // 22.48°
    assert_eq!(Heading::toward(70, 29), Some(Heading::SouthEast)); // 22.50009°
    assert_eq!(Heading::toward(169, 70), Some(Heading::East)); // 22.49997°
    // The same near the vertical and the other quadrants.
    assert_eq!(Heading::toward(2, -5), Some(Heading::North));
    assert_eq!(Heading::toward(5, -12), Some(Heading::NorthEast));
    assert_eq!(Heading::toward(-12, 5), Some(Heading::SouthWest));
    assert_eq!(Heading::toward(-5, -2), Some(Heading::West));
    assert_eq!(Heading::toward(0, 0), None);

    // Relative to a heading, through the environment: vehicle at (1, 1) of a 16 × 16 field.
    let at = |heading, dx: usize, dy: usize| {
        let layout = Layout {
            width: 16,
            height: 16,
            vehicle: Position::new(1, 1),
            heading: Some(heading),
            target: Position::new(1 + dx, 1 + dy),
            mines: vec![],
        };
        Minefield::from_layout(MinefieldConfig::default(), &layout)
            .expect("valid")
            .bearing()
    };
    assert_eq!(at(Heading::East, 5, 2), Bearing::Front);
    assert_eq!(at(Heading::East, 12, 5), Bearing::DiagonalRight);
    assert_eq!(at(Heading::South, 5, 2), Bearing::Left);
    assert_eq!(at(Heading::South, 12, 5), Bearing::DiagonalLeft);
    assert_eq!(at(Heading::South, 2, 5), Bearing::Front);
    assert_eq!(at(Heading::South, 5, 13), Bearing::Front); // 21.0° from south
    assert_eq!(at(Heading::South, 5, 12), Bearing::DiagonalLeft); // 22.6° from south
    assert_eq!(at(Heading::NorthWest, 12, 5), Bearing::Back);
    assert_eq!(at(Heading::NorthWest, 5, 2), Bearing::DiagonalBackRight);
}

/// The exact classification agrees with floating-point angles everywhere on a 31 × 31 grid
/// of offsets, and no offset comes within 0.001° of a boundary.
#[test]
fn bearing_agrees_with_atan2() {
    for dx in -15i32..=15 {
        for dy in -15i32..=15 {
            if dx == 0 && dy == 0 {
                continue;
            }
            // Clockwise angle from north (y down), in degrees, in [0, 360).
            let angle = f64::from(dx)
                .atan2(-f64::from(dy))
                .to_degrees()
                .rem_euclid(360.0);
            let off_boundary = (angle - 22.5).rem_euclid(45.0);
            assert!(
                off_boundary > 1e-3 && off_boundary < 45.0 - 1e-3,
                "({dx}, {dy})"
            );
            let sector = ((angle + 22.5) / 45.0).floor() as usize % 8;
            assert_eq!(
                Heading::toward(dx, dy),
                Some(Heading::ALL[sector]),
                "({dx}, {dy})"
            );
        }
    }
}

// ----- moves and masks -----

/// Heading after each move (Left, DiagonalLeft, Front, DiagonalRight, Right), per heading.
const TURNS: [(Heading, [Heading; 5]); 8] = {
    use Heading::*;
    [
        (North, [West, NorthWest, North, NorthEast, East]),
        (NorthEast, [NorthWest, North, NorthEast, East, SouthEast]),
        (East, [North, NorthEast, East, SouthEast, South]),
        (SouthEast, [NorthEast, East, SouthEast, South, SouthWest]),
        (South, [East, SouthEast, South, SouthWest, West]),
        (SouthWest, [SouthEast, South, SouthWest, West, NorthWest]),
        (West, [South, SouthWest, West, NorthWest, North]),
        (NorthWest, [SouthWest, West, NorthWest, North, NorthEast]),
    ]
};

/// Where a step from (3, 3) in each heading lands.
fn landing(heading: Heading) -> Position {
    use Heading::*;
    let (x, y) = match heading {
        North => (3, 2),
        NorthEast => (4, 2),
        East => (4, 3),
        SouthEast => (4, 4),
        South => (3, 4),
        SouthWest => (2, 4),
        West => (2, 3),
        NorthWest => (2, 2),
    };
    Position::new(x, y)
}

#[test]
fn move_table_for_every_heading() {
    for (heading, after) in TURNS {
        for (m, want) in Move::ALL.into_iter().zip(after) {
            assert_eq!(m.heading_from(heading), want, "{heading} {m}");
            let layout = Layout {
                width: 7,
                height: 7,
                vehicle: Position::new(3, 3),
                heading: Some(heading),
                target: Position::new(0, 6),
                mines: vec![],
            };
            let mut env = Minefield::from_layout(MinefieldConfig::default(), &layout).expect("ok");
            let t = env.act(m).expect("feasible");
            assert_eq!(env.heading(), want, "{heading} {m}");
            assert_eq!(env.vehicle(), landing(want), "{heading} {m}");
            assert_eq!(env.steps(), 1);
            assert!(!t.terminated && !t.truncated);
        }
    }
}

fn mask_at(x: usize, y: usize, heading: Heading) -> (Heading, [bool; 5], bool) {
    let target = if (x, y) == (1, 2) { (2, 1) } else { (1, 2) };
    let layout = Layout {
        width: 4,
        height: 4,
        vehicle: Position::new(x, y),
        heading: Some(heading),
        target: Position::new(target.0, target.1),
        mines: vec![],
    };
    let env = Minefield::from_layout(MinefieldConfig::default(), &layout).expect("ok");
    (env.heading(), env.action_mask(), env.info().turned_around)
}

#[test]
fn masks_in_corners() {
    use Heading::*;
    const T: bool = true;
    const F: bool = false;
    // Top-left corner (0, 0).
    assert_eq!(mask_at(0, 0, North), (North, [F, F, F, F, T], false));
    assert_eq!(mask_at(0, 0, East), (East, [F, F, T, T, T], false));
    assert_eq!(
        mask_at(0, 0, SouthEast),
        (SouthEast, [F, T, T, T, F], false)
    );
    assert_eq!(mask_at(0, 0, South), (South, [T, T, T, F, F], false));
    assert_eq!(mask_at(0, 0, West), (West, [T, F, F, F, F], false));
    // Bottom-right corner (3, 3).
    assert_eq!(mask_at(3, 3, North), (North, [T, T, T, F, F], false));
    assert_eq!(mask_at(3, 3, East), (East, [T, F, F, F, F], false));
    assert_eq!(
        mask_at(3, 3, NorthWest),
        (NorthWest, [F, T, T, T, F], false)
    );
    // Top-right (3, 0) and bottom-left (0, 3).
    assert_eq!(mask_at(3, 0, West), (West, [T, T, T, F, F], false));
    assert_eq!(
        mask_at(0, 3, NorthEast),
        (NorthEast, [F, T, T, T, F], false)
    );
}

#[test]
fn masks_along_edges() {
    use Heading::*;
    const T: bool = true;
    const F: bool = false;
    // Top edge, facing out, along and in.
    assert_eq!(mask_at(2, 0, North), (North, [T, F, F, F, T], false));
    assert_eq!(
        mask_at(2, 0, NorthEast),
        (NorthEast, [F, F, F, T, T], false)
    );
    assert_eq!(mask_at(2, 0, East), (East, [F, F, T, T, T], false));
    assert_eq!(mask_at(2, 0, South), (South, [T, T, T, T, T], false));
    // Left edge.
    assert_eq!(mask_at(0, 2, West), (West, [T, F, F, F, T], false));
    // Right edge.
    assert_eq!(mask_at(3, 1, South), (South, [F, F, T, T, T], false));
    // Bottom edge.
    assert_eq!(mask_at(1, 3, East), (East, [T, T, T, F, F], false));
    assert_eq!(
        mask_at(1, 3, SouthWest),
        (SouthWest, [F, F, F, T, T], false)
    );
    // Inside: everything is feasible.
    assert_eq!(mask_at(1, 1, NorthWest), (NorthWest, [T; 5], false));
}

#[test]
fn turn_around_in_each_corner() {
    use Heading::*;
    let open = [false, true, true, true, false];
    assert_eq!(mask_at(0, 0, NorthWest), (SouthEast, open, true));
    assert_eq!(mask_at(3, 0, NorthEast), (SouthWest, open, true));
    assert_eq!(mask_at(3, 3, SouthEast), (NorthWest, open, true));
    assert_eq!(mask_at(0, 3, SouthWest), (NorthEast, open, true));
}

#[test]
fn turn_around_after_a_move_into_a_corner() {
    let mut env = field(
        "
        . . . .
        . ↖ . .
        . . . .
        . . . T
        ",
    );
    assert!(!env.info().turned_around);
    let step = env_step(&mut env, Move::Front.index()).expect("feasible");
    assert_eq!(env.vehicle(), Position::new(0, 0));
    assert_eq!(env.heading(), Heading::SouthEast);
    assert!(step.info.turned_around);
    assert_eq!(step.info.steps, 1);
    assert_eq!(step.reward, 0.0);
    assert!(!step.terminated && !step.truncated);
    assert_eq!(step.action_mask, vec![false, true, true, true, false]);
    // The observation is sensed after turning: left NE wall, diag-left E, front SE (over the
    // target), diag-right S, right SW wall; the target is straight ahead.
    assert_eq!(env.sonar(), [1.0, 0.25, 0.25, 0.25, 1.0]);
    assert_eq!(env.bearing(), Bearing::Front);
    assert_eq!(step.observation, env.observation().to_vec());
    // The next move clears the flag.
    let step = env_step(&mut env, Move::DiagonalLeft.index()).expect("ok");
    assert!(!step.info.turned_around);
    assert_eq!(env.vehicle(), Position::new(1, 0));
}

#[test]
fn turn_around_in_the_smallest_field() {
    // In a 2 × 2 field every cell is a corner.
    let mut env = field(
        "
        ↖ .
        . T
        ",
    );
    assert_eq!(env.heading(), Heading::SouthEast);
    assert!(env.info().turned_around);
    assert_eq!(env.action_mask(), [false, true, true, true, false]);
    let step = env_step(&mut env, Move::DiagonalLeft.index()).expect("ok");
    // Moved east to (1, 0), facing east: every move but Right (south, onto the target) leaves
    // the field, and one feasible move is enough: no turn-around.
    assert_eq!(env.vehicle(), Position::new(1, 0));
    assert!(!step.info.turned_around);
    assert_eq!(step.action_mask, vec![false, false, false, false, true]);
}
