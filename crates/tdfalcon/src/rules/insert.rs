//! Rule insertion (docs/concepts/rules.md §3.4): each translated rule is presented with every vigilance at 1
//! and learned with the fusion ART dynamics, before learning or at any point during it.
//!
//! At vigilance 1 a rule resonates with a node only when its vectors are element-wise ≤ the
//! node's (it is at least as general) with the same action and reward; the node then becomes
//! the rule. So identical rules share a node, a more general rule absorbs a more specific one
//! with the same consequent and reward, and every other rule gets a node of its own.
//!
//! **Contradictions.** A rule states the value of an action in a situation, `Q(s, a)`. Two
//! rules with the same antecedent and the same consequent (identical state and action
//! vectors) but different rewards contradict each other. Insertion checks the whole set first:
//! with [`Contradictions::Refuse`] (the default) it refuses the set, naming every
//! contradicting pair, and leaves the network unchanged; with [`Contradictions::LaterWins`]
//! the later rule replaces the earlier one. A rule is also checked against the nodes
//! themselves: a node with the rule's exact antecedent and consequent but another reward
//! (e.g. one whose value learning has changed, or one inserted without a record) is a
//! contradiction too.
//!
//! **Departure from the paper.** The paper calls any mismatch of the motor field during
//! insertion a contradiction. In TD-FALCON that would forbid stating the value of two actions
//! in one situation, so a perfect mismatch on the action channel simply leads to a new node.
//! A perfect mismatch on the reward channel whose antecedent is strictly more general than
//! the node's (a general rule with another value than a specific one) is not a contradiction
//! either: the general rule gets its own node and the specific one wins, by the choice
//! function, where it applies.

use std::fmt;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::art::{ArtError, FusionArt, Presentation, SearchOptions};
use crate::channels::{ACTION, REWARD, STATE};

use super::insert_index::{EntryIndex, Key, NodeIndex};
pub use super::inserted::InsertedRule;
use super::rule::{Rule, RuleRef};
use super::schema::Schema;
use super::translate::{
    SchemaMismatch, TranslateError, TranslateOptions, TranslatedRule, check_fit,
};

/// What to do when a rule contradicts an earlier one.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Contradictions {
    /// Refuse the whole set and name every contradiction (the default).
    #[default]
    Refuse,
    /// The later rule wins: when the earlier rule's node still holds exactly that antecedent
    /// and consequent, its reward weights are overwritten with the later rule's reward (and
    /// any more specific rule it had absorbed with the old reward gets a node of its own);
    /// otherwise (learning or a more general rule has changed the node) the later rule is
    /// inserted normally. The earlier rule is marked as superseded.
    LaterWins,
}

/// Options of [`insert_rules`] and [`RuleBase::insert`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InsertOptions {
    /// What to do with contradictions.
    pub contradictions: Contradictions,
    /// How rules are translated.
    pub translation: TranslateOptions,
}

impl InsertOptions {
    /// Check the options (the `!=` margin in [0, 1]).
    pub fn check(&self) -> Result<(), TranslateError> {
        self.translation.check()
    }
}

/// A rule contradicting an earlier rule or a node.
#[derive(Debug, Clone, PartialEq)]
pub struct Contradiction {
    /// The later rule (the one being inserted).
    pub rule: RuleRef,
    /// Its reward.
    pub reward: f32,
    /// The earlier rule with the same antecedent and consequent, and its reward; `None` when
    /// the contradicted node holds no such rule (its value was learned, or the rules were
    /// inserted without a record).
    pub earlier: Option<(RuleRef, f32)>,
    /// The node (index) holding the earlier knowledge.
    pub node: usize,
    /// The node's first reward weight (its Q under the literal read-out) at that moment.
    pub node_reward: f32,
}

impl fmt::Display for Contradiction {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.earlier {
            Some((earlier, p)) => write!(
                f,
                "rule {} contradicts rule {earlier}: same antecedent and consequent, REWARD {} against {} (node N{})",
                self.rule,
                self.reward,
                p,
                self.node + 1
            ),
            None => write!(
                f,
                "rule {} contradicts node N{}: same antecedent and consequent, REWARD {} against the node's {} (the node holds no rule with that value: it was learned)",
                self.rule,
                self.node + 1,
                self.reward,
                self.node_reward
            ),
        }
    }
}

fn contradictions_text(list: &[Contradiction]) -> String {
    let mut s = format!(
        "{} contradiction{} (rules with the same antecedent and consequent but different rewards); nothing was inserted:",
        list.len(),
        if list.len() == 1 { "" } else { "s" }
    );
    for c in list {
        s.push_str("\n  ");
        s.push_str(&c.to_string());
    }
    s
}

/// Why an insertion was refused. A refused insertion changes nothing.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum InsertError {
    /// Rules contradict earlier rules or nodes ([`Contradictions::Refuse`]).
    #[error("{}", contradictions_text(.0))]
    Contradictions(Vec<Contradiction>),
    /// A rule does not fit the schema.
    #[error("rule {rule}: {error}")]
    Translate {
        /// The rule.
        rule: RuleRef,
        /// Why.
        error: Box<TranslateError>,
    },
    /// The schema does not fit the network.
    #[error(transparent)]
    Schema(#[from] SchemaMismatch),
    /// A network error.
    #[error(transparent)]
    Art(#[from] ArtError),
}

/// What an insertion did.
#[derive(Debug, Clone, PartialEq)]
pub struct InsertReport {
    /// The rules given, in order, each with its node.
    pub inserted: Vec<InsertedRule>,
    /// Nodes committed.
    pub committed: usize,
    /// Contradictions resolved in favour of the later rule ([`Contradictions::LaterWins`]).
    pub superseded: Vec<Contradiction>,
}

/// The record of the rules inserted into one network (the node → rules map). Kept by
/// [`TdFalcon`](crate::agent::TdFalcon) for the refinement report, and used to name the earlier rule of a
/// contradiction.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RuleBase {
    entries: Vec<InsertedRule>,
}

const ALL_ONES: [f32; 3] = [1.0; 3];

fn rule_vigilance() -> SearchOptions<'static> {
    SearchOptions {
        vigilance: Some(&ALL_ONES),
        ..SearchOptions::default()
    }
}

impl RuleBase {
    /// An empty record.
    pub fn new() -> Self {
        Self::default()
    }

    /// Every rule inserted so far, in order of insertion.
    pub fn entries(&self) -> &[InsertedRule] {
        &self.entries
    }

    /// The rules held by a node.
    pub fn rules_of(&self, node: usize) -> impl Iterator<Item = &InsertedRule> {
        self.entries.iter().filter(move |e| e.node == node)
    }

    /// Number of rules recorded.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether no rule was recorded.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Forget every record (the network keeps its nodes).
    pub fn clear(&mut self) {
        self.entries.clear();
    }

    /// Insert `rules` into `network` at vigilance 1 and record them. The whole set is
    /// checked first: on any error neither the network nor the record changes.
    pub fn insert(
        &mut self,
        network: &mut FusionArt,
        schema: &Schema,
        rules: &[Rule],
        options: &InsertOptions,
    ) -> Result<InsertReport, InsertError> {
        check_fit(schema, network)?;
        let translated = translate_all(schema, rules, options)?;
        let first_new = self.entries.len();
        let mut insertion = Insertion::new(network, &self.entries, options.contradictions)?;
        for (rule, t) in rules.iter().zip(translated) {
            insertion.insert_one(rule, t)?;
        }
        if !insertion.refused.is_empty() {
            return Err(InsertError::Contradictions(insertion.refused));
        }
        *network = insertion.network.net;
        self.entries = insertion.entries;
        Ok(InsertReport {
            inserted: self.entries.get(first_new..).unwrap_or_default().to_vec(),
            committed: insertion.network.committed,
            superseded: insertion.superseded,
        })
    }
}

/// Translate every rule before anything is inserted, so that a rule that does not fit the
/// schema refuses the set with nothing changed.
fn translate_all(
    schema: &Schema,
    rules: &[Rule],
    options: &InsertOptions,
) -> Result<Vec<TranslatedRule>, InsertError> {
    rules
        .iter()
        .map(|r| {
            r.translate_with(schema, &options.translation)
                .map_err(|error| InsertError::Translate {
                    rule: r.reference(),
                    error: Box::new(error),
                })
        })
        .collect()
}

/// The network being changed, its node index kept up to date, and the nodes committed.
struct IndexedNetwork {
    net: FusionArt,
    node_index: NodeIndex,
    committed: usize,
}

impl IndexedNetwork {
    /// Learn one rule's vectors at vigilance 1 (docs/concepts/rules.md §3.4) and keep the index and the count
    /// of committed nodes true.
    fn learn_rule(&mut self, t: &TranslatedRule) -> Result<Presentation, ArtError> {
        let p = self.net.present_untraced(&t.input(), &rule_vigilance())?;
        self.node_index.refresh(&self.net, p.node)?;
        self.committed += usize::from(p.committed);
        Ok(p)
    }
}

/// One insertion under way: copies of the network and the record, changed rule by rule,
/// which [`RuleBase::insert`] keeps only when no rule was refused.
struct Insertion {
    network: IndexedNetwork,
    entries: Vec<InsertedRule>,
    entry_index: EntryIndex,
    policy: Contradictions,
    refused: Vec<Contradiction>,
    superseded: Vec<Contradiction>,
}

impl Insertion {
    fn new(
        network: &FusionArt,
        entries: &[InsertedRule],
        policy: Contradictions,
    ) -> Result<Self, ArtError> {
        let net = network.clone();
        let node_index = NodeIndex::new(&net)?;
        Ok(Self {
            network: IndexedNetwork {
                net,
                node_index,
                committed: 0,
            },
            entries: entries.to_vec(),
            entry_index: EntryIndex::new(entries),
            policy,
            refused: Vec::new(),
            superseded: Vec::new(),
        })
    }

    /// Insert one rule: refuse it, let it supersede the earlier knowledge it contradicts, or
    /// learn it as a new rule.
    fn insert_one(&mut self, rule: &Rule, t: TranslatedRule) -> Result<(), InsertError> {
        if let Some((node, earlier)) = self.find_contradiction(&t)? {
            let contradiction = self.contradiction(rule, &t, node, earlier)?;
            if self.policy == Contradictions::Refuse {
                self.refused.push(contradiction);
                return Ok(());
            }
            self.superseded.push(contradiction);
            self.mark_superseded(&t, rule);
            if self.holds_exactly(node, &t)? {
                return self.overwrite_reward(node, rule, t);
            }
        }
        let p = self.network.learn_rule(&t)?;
        self.record(rule, t, p.node, p.committed);
        Ok(())
    }

    /// The earlier knowledge `t` contradicts: (node, index of the earlier entry). The first
    /// such entry in order of insertion, else the lowest-numbered such node.
    fn find_contradiction(
        &self,
        t: &TranslatedRule,
    ) -> Result<Option<(usize, Option<usize>)>, ArtError> {
        let key = Key::of_rule(t);
        if let Some(&i) = self.entry_index.get(&key).iter().find(|&&i| {
            self.entries
                .get(i)
                .is_some_and(|e| e.superseded_by.is_none() && e.translated.reward != t.reward)
        }) {
            return Ok(self.entries.get(i).map(|e| (e.node, Some(i))));
        }
        for j in self.network.node_index.get(&key) {
            if self.network.net.weights(j, REWARD)? != t.reward {
                return Ok(Some((j, None)));
            }
        }
        Ok(None)
    }

    /// The contradiction between rule `t` and the earlier knowledge in `node` (the earlier
    /// entry's index, when a recorded rule holds it).
    fn contradiction(
        &self,
        rule: &Rule,
        t: &TranslatedRule,
        node: usize,
        earlier: Option<usize>,
    ) -> Result<Contradiction, ArtError> {
        Ok(Contradiction {
            rule: rule.reference(),
            reward: t.reward[0],
            earlier: earlier
                .and_then(|i| self.entries.get(i))
                .map(|e| (e.rule.reference(), e.translated.reward[0])),
            node,
            node_reward: self.network.net.weight(node, REWARD, 0)?,
        })
    }

    /// Mark every live entry with `t`'s antecedent and consequent as replaced by `rule`.
    fn mark_superseded(&mut self, t: &TranslatedRule, rule: &Rule) {
        for &i in self.entry_index.get(&Key::of_rule(t)) {
            if let Some(e) = self
                .entries
                .get_mut(i)
                .filter(|e| e.superseded_by.is_none())
            {
                e.superseded_by = Some(rule.reference());
            }
        }
    }

    /// Whether `node` still holds exactly `t`'s antecedent and consequent (neither learning
    /// nor a more general rule has changed it), so that only its reward needs replacing.
    fn holds_exactly(&self, node: usize, t: &TranslatedRule) -> Result<bool, ArtError> {
        let net = &self.network.net;
        Ok(net.weights(node, STATE)? == t.state && net.weights(node, ACTION)? == t.action)
    }

    /// [`Contradictions::LaterWins`] on a node that holds exactly the rule: its reward
    /// weights become the later rule's, and the rule joins the node.
    fn overwrite_reward(
        &mut self,
        node: usize,
        rule: &Rule,
        t: TranslatedRule,
    ) -> Result<(), InsertError> {
        let old_reward = self.network.net.weights(node, REWARD)?;
        self.network.net.overwrite(node, REWARD, &t.reward)?;
        self.rehome_absorbed(node, &old_reward)?;
        self.record(rule, t, node, false);
        Ok(())
    }

    /// More specific rules `node` had absorbed, still carrying its old reward, keep that
    /// value in nodes of their own.
    fn rehome_absorbed(&mut self, node: usize, old_reward: &[f32]) -> Result<(), ArtError> {
        for e in self.entries.iter_mut().filter(|e| {
            e.node == node && e.superseded_by.is_none() && e.translated.reward[..] == old_reward[..]
        }) {
            e.node = self.network.learn_rule(&e.translated)?.node;
        }
        Ok(())
    }

    /// Add a rule to the record (and its index).
    fn record(&mut self, rule: &Rule, t: TranslatedRule, node: usize, committed: bool) {
        self.entry_index.push(self.entries.len(), &t);
        self.entries.push(InsertedRule {
            rule: rule.clone(),
            translated: t,
            node,
            committed,
            superseded_by: None,
        });
    }
}

/// Insert `rules` into a network at vigilance 1 (see the [module docs](self)), without a
/// record of earlier insertions: contradictions are found within `rules` and against the
/// network's nodes. Use [`RuleBase::insert`] or
/// [`TdFalcon::insert_rules`](crate::agent::TdFalcon::insert_rules) to keep the record.
pub fn insert_rules(
    network: &mut FusionArt,
    schema: &Schema,
    rules: &[Rule],
    options: &InsertOptions,
) -> Result<InsertReport, InsertError> {
    RuleBase::new().insert(network, schema, rules, options)
}
