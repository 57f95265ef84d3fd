//! The paper's rule sets for the minefield, built into the crate (the files of `rules/`), and
//! the shape of its states for synthetic benchmarks. The rule sets are the task's knowledge,
//! so they live with the task; the command, its experiment and the Python package all read
//! them from here.

/// One built-in rule set: its name (`p1`, `n`, `p2`, `h`, `w`), the file name it is reported under and
/// its text.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RuleSet {
    /// Short name, e.g. `p1`.
    pub name: &'static str,
    /// File name, e.g. `p1.rules` (for messages).
    pub file: &'static str,
    /// The rules, in the language of `docs/reference/rule-language.md`.
    pub text: &'static str,
    /// What the set is.
    pub description: &'static str,
}

const RULE_SETS: [RuleSet; 5] = [
    RuleSet {
        name: "p1",
        file: "p1.rules",
        text: include_str!("../rules/p1.rules"),
        description: "Table IV of the paper: the best move for each target bearing",
    },
    RuleSet {
        name: "n",
        file: "n.rules",
        text: include_str!("../rules/n.rules"),
        description: "Table III of the paper: moving towards an adjacent mine fails",
    },
    RuleSet {
        name: "p2",
        file: "p2.rules",
        text: include_str!("../rules/p2.rules"),
        description: "our reconstruction of the lost Table V: the second-best moves",
    },
    RuleSet {
        name: "h",
        file: "h.rules",
        text: include_str!("../rules/h.rules"),
        description: "half of Table IV (4 of the 8 P1 rules): partial knowledge",
    },
    RuleSet {
        name: "w",
        file: "w.rules",
        text: include_str!("../rules/w.rules"),
        description: "deliberately wrong rules (REWARD 1 for bad moves), for the benchmark",
    },
];

/// The built-in rule sets, in the order p1, n, p2, h, w.
pub fn rule_sets() -> &'static [RuleSet] {
    &RULE_SETS
}

/// A built-in rule set by name (`p1`, `n`, `p2`, `h`, `w`).
pub fn rule_set(name: &str) -> Option<&'static RuleSet> {
    RULE_SETS.iter().find(|r| r.name == name)
}

/// The minefield's state shape for `tdfalcon::synthetic` (cargo feature `synthetic`): five complement-coded sonars, an
/// eight-way bearing and five moves.
#[cfg(feature = "synthetic")]
pub fn synthetic_shape() -> tdfalcon::synthetic::Shape {
    use crate::encode::SONAR_COUNT;
    use crate::geometry::{Bearing, Move};
    tdfalcon::synthetic::Shape {
        readings: SONAR_COUNT,
        categories: Bearing::COUNT,
        actions: Move::COUNT,
    }
}
