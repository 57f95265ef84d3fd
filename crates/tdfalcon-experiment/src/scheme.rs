//! The rule-initialisation schemes of the experiment: which built-in rule sets each inserts.

use anyhow::{Result, anyhow};
use minefield::RuleSet;
use tdfalcon::rules::{Rule, parse_rules};

use crate::seeds::derive_seed;

/// The degradation benchmark's choice of corrupted rules (a seed stream of its own; the
/// experiment's streams are in `experiment.rs`).
const STREAM_CORRUPTION: u64 = 19;

/// A rule-initialisation scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Scheme {
    /// No rules.
    Av,
    /// P1.
    P1Av,
    /// P1 + P2.
    P1P2Av,
    /// N.
    NAv,
    /// P1 + N.
    P1NAv,
    /// The wrong rules of `rules/w.rules` (the rule-integration benchmark).
    WAv,
    /// Half of P1 (`rules/h.rules`).
    HAv,
    /// P1 + the wrong rules.
    P1WAv,
    /// Our design: rules learned by another AV agent on other fields, extracted (readable),
    /// simplified and inserted ([`crate::experiment::ExperimentSpec::learned_rules`]).
    XAv,
    /// The degradation benchmark: P1 with `k` of its rules corrupted, the `draw`-th seeded
    /// choice of which ([`corrupt_rules`]); named `P1-wrongK.D-AV` or `P1-dropK.D-AV`.
    Corrupted {
        /// Wrong actions or dropped rules.
        corruption: Corruption,
        /// How many of P1's rules, 0 to 8.
        k: u8,
        /// Which seeded draw, 1 to [`MAX_DRAW`].
        draw: u8,
    },
}

/// How the degradation benchmark corrupts a rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Corruption {
    /// Its action replaced by another one (drawn uniformly among the other moves).
    Wrong,
    /// The rule left out.
    Drop,
}

/// The most draws per corruption and `k` that scheme names can ask for.
pub const MAX_DRAW: u8 = 20;
/// Rules in P1 (the largest `k`).
const P1_RULES: u8 = 8;

/// The names of the degradation benchmark's schemes, built once (scheme names are `&'static`).
static CORRUPTED_NAMES: std::sync::LazyLock<Vec<String>> = std::sync::LazyLock::new(|| {
    let mut names = Vec::new();
    for corruption in ["wrong", "drop"] {
        for k in 0..=P1_RULES {
            for draw in 1..=MAX_DRAW {
                names.push(format!("P1-{corruption}{k}.{draw}-AV"));
            }
        }
    }
    names
});

/// The place of a corrupted scheme's name in [`CORRUPTED_NAMES`].
fn corrupted_index(corruption: Corruption, k: u8, draw: u8) -> usize {
    let per_kind = (P1_RULES as usize + 1) * MAX_DRAW as usize;
    let kind = match corruption {
        Corruption::Wrong => 0,
        Corruption::Drop => 1,
    };
    kind * per_kind + k as usize * MAX_DRAW as usize + (draw as usize - 1)
}

/// P1 with `k` of its rules corrupted, the `draw`-th seeded choice: which rules, and for
/// [`Corruption::Wrong`] which wrong move each gets (uniform among the other moves), come from
/// SplitMix64 draws of `(k, draw)` alone, so a scheme name always means the same rule set.
/// A corrupted rule keeps its conditions and reward; its label gets `_wrong`.
pub fn corrupt_rules(p1: &[Rule], corruption: Corruption, k: usize, draw: u64) -> Vec<Rule> {
    let seed = derive_seed(draw, STREAM_CORRUPTION, k as u64);
    // Fisher-Yates over the rule indices; the first k are corrupted.
    let mut order: Vec<usize> = (0..p1.len()).collect();
    for i in (1..order.len()).rev() {
        let j = (derive_seed(seed, 0, i as u64) % (i as u64 + 1)) as usize;
        order.swap(i, j);
    }
    let chosen = &order[..k.min(order.len())];
    let moves = minefield::Move::ALL.map(minefield::Move::name);
    let mut out = Vec::new();
    for (i, rule) in p1.iter().enumerate() {
        if !chosen.contains(&i) {
            out.push(rule.clone());
            continue;
        }
        if corruption == Corruption::Drop {
            continue;
        }
        let mut wrong = rule.clone();
        for c in &mut wrong.consequents {
            if let tdfalcon::rules::Value::Category(m) = &mut c.value {
                let others: Vec<&str> = moves.iter().copied().filter(|o| o != m).collect();
                let pick = derive_seed(seed, 1, i as u64) % others.len() as u64;
                *m = others[pick as usize].to_string();
            }
        }
        wrong.label = format!("{}_wrong", rule.label);
        wrong.source = wrong.to_string();
        out.push(wrong);
    }
    out
}

impl Scheme {
    /// The five schemes in the paper's order.
    pub const ALL: [Scheme; 5] = [
        Scheme::Av,
        Scheme::P1Av,
        Scheme::P1P2Av,
        Scheme::NAv,
        Scheme::P1NAv,
    ];

    /// Every scheme [`Scheme::from_name`] knows: the paper's five, the benchmark's, then the
    /// learned-rules scheme.
    pub const KNOWN: [Scheme; 9] = [
        Scheme::Av,
        Scheme::P1Av,
        Scheme::P1P2Av,
        Scheme::NAv,
        Scheme::P1NAv,
        Scheme::WAv,
        Scheme::HAv,
        Scheme::P1WAv,
        Scheme::XAv,
    ];

    /// The name used in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Scheme::Av => "AV",
            Scheme::P1Av => "P1-AV",
            Scheme::P1P2Av => "P1P2-AV",
            Scheme::NAv => "N-AV",
            Scheme::P1NAv => "P1N-AV",
            Scheme::WAv => "W-AV",
            Scheme::HAv => "H-AV",
            Scheme::P1WAv => "P1W-AV",
            Scheme::XAv => "X-AV",
            Scheme::Corrupted {
                corruption,
                k,
                draw,
            } => &CORRUPTED_NAMES[corrupted_index(corruption, k, draw)],
        }
    }

    /// A scheme by name.
    pub fn from_name(name: &str) -> Result<Scheme> {
        if let Some(s) = Scheme::KNOWN
            .into_iter()
            .find(|s| s.name().eq_ignore_ascii_case(name))
        {
            return Ok(s);
        }
        let index = CORRUPTED_NAMES
            .iter()
            .position(|n| n.eq_ignore_ascii_case(name))
            .ok_or_else(|| {
                anyhow!(
                    "unknown scheme `{name}` (expected one of {}, or P1-wrongK.D-AV / \
                     P1-dropK.D-AV with K from 0 to {P1_RULES} and D from 1 to {MAX_DRAW})",
                    Scheme::KNOWN.map(|s| s.name()).join(", ")
                )
            })?;
        let per_kind = (P1_RULES as usize + 1) * MAX_DRAW as usize;
        let corruption = if index < per_kind {
            Corruption::Wrong
        } else {
            Corruption::Drop
        };
        let rest = index % per_kind;
        Ok(Scheme::Corrupted {
            corruption,
            k: (rest / MAX_DRAW as usize) as u8,
            draw: (rest % MAX_DRAW as usize) as u8 + 1,
        })
    }

    /// The built-in rule sets it inserts ([`minefield::rule_sets`]), in order.
    pub fn rule_sources(self) -> Vec<&'static RuleSet> {
        self.rule_set_names()
            .iter()
            .map(|n| {
                minefield::rule_set(n).expect("every scheme names built-in rule sets (tested)")
            })
            .collect()
    }

    /// The names of the rule sets it inserts.
    fn rule_set_names(self) -> &'static [&'static str] {
        match self {
            Scheme::Av | Scheme::XAv => &[],
            Scheme::P1Av | Scheme::Corrupted { .. } => &["p1"],
            Scheme::P1P2Av => &["p1", "p2"],
            Scheme::NAv => &["n"],
            Scheme::P1NAv => &["p1", "n"],
            Scheme::WAv => &["w"],
            Scheme::HAv => &["h"],
            Scheme::P1WAv => &["p1", "w"],
        }
    }

    /// The parsed rules of the scheme.
    pub fn rules(self) -> Result<Vec<Rule>> {
        let schema = minefield::schema();
        let mut all = Vec::new();
        for set in self.rule_sources() {
            all.extend(parse_rules(&schema, set.file, set.text).map_err(|e| anyhow!("{e}"))?);
        }
        if let Scheme::Corrupted {
            corruption,
            k,
            draw,
        } = self
        {
            return Ok(corrupt_rules(&all, corruption, k.into(), draw.into()));
        }
        Ok(all)
    }
}

#[cfg(test)]
mod tests {
    use super::Scheme;

    /// A corrupted scheme's name reads back as the same scheme, and its rule set has the
    /// corruption it names: k rules with another action than P1's, or k rules fewer.
    #[test]
    fn corrupted_schemes_round_trip_and_corrupt_k_rules() {
        let p1 = Scheme::P1Av.rules().unwrap();
        for name in [
            "P1-wrong0.1-AV",
            "P1-wrong2.3-AV",
            "P1-wrong8.20-AV",
            "P1-drop4.2-AV",
        ] {
            let scheme = Scheme::from_name(name).unwrap();
            assert_eq!(scheme.name(), name);
            let Scheme::Corrupted { corruption, k, .. } = scheme else {
                panic!("{name} is not a corrupted scheme");
            };
            let rules = scheme.rules().unwrap();
            match corruption {
                super::Corruption::Wrong => {
                    assert_eq!(rules.len(), p1.len());
                    let changed = rules
                        .iter()
                        .zip(&p1)
                        .filter(|(r, p)| r.consequents != p.consequents)
                        .count();
                    assert_eq!(changed, k as usize, "{name}");
                    for (r, p) in rules.iter().zip(&p1) {
                        assert_eq!(r.conditions, p.conditions);
                    }
                }
                super::Corruption::Drop => assert_eq!(rules.len(), p1.len() - k as usize),
            }
        }
        // Different draws choose different rules.
        let a = Scheme::from_name("P1-wrong1.1-AV")
            .unwrap()
            .rules()
            .unwrap();
        let b = Scheme::from_name("P1-wrong1.2-AV")
            .unwrap()
            .rules()
            .unwrap();
        assert_ne!(a, b);
        assert!(Scheme::from_name("P1-wrong9.1-AV").is_err());
        assert!(Scheme::from_name("P1-wrong1.0-AV").is_err());
    }

    /// Every scheme's rule sets are built in (`rule_sources` may then take them as given).
    #[test]
    fn every_scheme_names_built_in_rule_sets() {
        for scheme in Scheme::KNOWN {
            for name in scheme.rule_set_names() {
                assert!(
                    minefield::rule_set(name).is_some(),
                    "{}: no rule set `{name}`",
                    scheme.name()
                );
            }
        }
    }
}
