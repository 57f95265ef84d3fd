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
    encode_state_into(sonar, bearing, &mut out);
    out
}

/// [`encode_state`] written straight into `out`: built in a local array and copied, the state
/// was stored in pieces and read back whole, which the processor cannot forward.
pub(crate) fn encode_state_into(
    sonar: &[f32; SONAR_COUNT],
    bearing: Bearing,
    out: &mut [f32; STATE_WIDTH],
) {
    let (sonars, bearings) = out.split_at_mut(2 * SONAR_COUNT);
    for (pair, &s) in sonars.chunks_exact_mut(2).zip(sonar) {
        let s = s.clamp(0.0, 1.0);
        pair[0] = s;
        pair[1] = 1.0 - s;
    }
    bearings.copy_from_slice(&BEARING_ONE_HOT[bearing.index()]);
}

/// The one-hot code of each bearing: copied whole, without a branch or a store at a computed
/// index.
const BEARING_ONE_HOT: [[f32; Bearing::COUNT]; Bearing::COUNT] = {
    let mut rows = [[0.0; Bearing::COUNT]; Bearing::COUNT];
    let mut i = 0;
    while i < Bearing::COUNT {
        rows[i][i] = 1.0;
        i += 1;
    }
    rows
};
