//! The task's schema and the 18-value state vector.

use tdfalcon::rules::{AttrValue, Role, Schema};

use crate::geometry::{Bearing, Move};

/// Width of the state vector: 5 complement-coded sonars and the one-hot bearing.
pub const STATE_WIDTH: usize = 2 * SONAR_COUNT + Bearing::COUNT;

/// Number of sonars (one per move direction).
pub const SONAR_COUNT: usize = 5;

/// Names of the numeric sonar attributes, in sonar (and move) order.
pub const SONAR_ATTRIBUTES: [&str; SONAR_COUNT] = [
    "LeftSonar",
    "DiagonalLeftSonar",
    "FrontSonar",
    "DiagonalRightSonar",
    "RightSonar",
];

/// Name of the categorical bearing attribute.
pub const BEARING_ATTRIBUTE: &str = "TargetBearing";

/// Name of the categorical action attribute.
pub const MOVE_ATTRIBUTE: &str = "Move";

/// The minefield's schema: the state attributes `LeftSonar`, `DiagonalLeftSonar`,
/// `FrontSonar`, `DiagonalRightSonar`, `RightSonar` (numeric) and `TargetBearing`
/// (categorical: `Front`, `DiagonalRight`, `Right`, `DiagonalBackRight`, `Back`,
/// `DiagonalBackLeft`, `Left`, `DiagonalLeft`), and the action attribute `Move` (categorical:
/// `Left`, `DiagonalLeft`, `Front`, `DiagonalRight`, `Right`).
pub fn schema() -> Schema {
    let mut builder = Schema::builder();
    for name in SONAR_ATTRIBUTES {
        builder = builder.numeric(name, Role::State);
    }
    let bearings = Bearing::ALL.map(Bearing::name);
    let moves = Move::ALL.map(Move::name);
    builder
        .categorical(BEARING_ATTRIBUTE, Role::State, &bearings)
        .categorical(MOVE_ATTRIBUTE, Role::Action, &moves)
        .build()
        // The names above are constants checked by the tests; building cannot fail.
        .expect("the minefield schema is valid")
}

/// The state's attribute values in schema order, for [`Schema::encode`].
pub fn state_values(sonar: &[f32; SONAR_COUNT], bearing: Bearing) -> [AttrValue; 6] {
    [
        AttrValue::Numeric(sonar[0]),
        AttrValue::Numeric(sonar[1]),
        AttrValue::Numeric(sonar[2]),
        AttrValue::Numeric(sonar[3]),
        AttrValue::Numeric(sonar[4]),
        AttrValue::Category(bearing.index()),
    ]
}

/// Encode sonar readings and a bearing into the state vector, without allocating:
/// `s_L, 1−s_L, s_DL, 1−s_DL, s_F, 1−s_F, s_DR, 1−s_DR, s_R, 1−s_R`, then the bearing one-hot
/// in [`Bearing::ALL`] order. Equal to `schema().encode(Role::State, &state_values(..))` for
/// readings in [0, 1] (readings outside are clamped).
pub fn encode_state(sonar: &[f32; SONAR_COUNT], bearing: Bearing) -> [f32; STATE_WIDTH] {
    let mut out = [0.0; STATE_WIDTH];
    for (i, &s) in sonar.iter().enumerate() {
        let s = s.clamp(0.0, 1.0);
        out[2 * i] = s;
        out[2 * i + 1] = 1.0 - s;
    }
    out[2 * SONAR_COUNT + bearing.index()] = 1.0;
    out
}
