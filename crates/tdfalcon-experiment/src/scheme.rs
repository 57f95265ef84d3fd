//! The rule-initialisation schemes of the experiment: which built-in rule sets each inserts.

use anyhow::{Result, anyhow};
use minefield::RuleSet;
use tdfalcon::rules::{Rule, parse_rules};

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
        }
    }

    /// A scheme by name.
    pub fn from_name(name: &str) -> Result<Scheme> {
        Scheme::KNOWN
            .into_iter()
            .find(|s| s.name().eq_ignore_ascii_case(name))
            .ok_or_else(|| {
                anyhow!(
                    "unknown scheme `{name}` (expected one of {})",
                    Scheme::KNOWN.map(|s| s.name()).join(", ")
                )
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
            Scheme::P1Av => &["p1"],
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
        Ok(all)
    }
}

#[cfg(test)]
mod tests {
    use super::Scheme;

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
