//! Hash indexes that let rule insertion find "the same antecedent and consequent" in O(1)
//! instead of comparing a rule with every earlier rule and every node (which made inserting
//! n rules cost O(n²) vector comparisons and allocations).
//!
//! Both indexes answer exactly what the linear scans answered: the first earlier entry (in
//! order of insertion) and the lowest-numbered node with the same state and action vectors.

use std::collections::{BTreeSet, HashMap};

use crate::art::{ArtError, FusionArt};
use crate::channels::{ACTION, STATE};

use super::inserted::InsertedRule;
use super::translate::TranslatedRule;

/// The state and action vectors as bit patterns (`-0.0` read as `0.0`, so that the key is
/// equal exactly when the vectors are equal under `==`; weights are never NaN).
#[derive(Clone, PartialEq, Eq, Hash)]
pub(crate) struct Key(Vec<u32>);

impl Key {
    fn of(state: &[f32], action: &[f32]) -> Self {
        Key(state
            .iter()
            .chain(action)
            .map(|&v| (v + 0.0).to_bits())
            .collect())
    }

    /// The key of a translated rule.
    pub(crate) fn of_rule(t: &TranslatedRule) -> Self {
        Self::of(&t.state, &t.action)
    }

    fn of_node(network: &FusionArt, node: usize) -> Result<Self, ArtError> {
        Ok(Self::of(
            &network.weights(node, STATE)?,
            &network.weights(node, ACTION)?,
        ))
    }
}

/// Entries (by position in the record) grouped by the key of their translated rule.
#[derive(Default)]
pub(crate) struct EntryIndex {
    by_key: HashMap<Key, Vec<usize>>,
}

impl EntryIndex {
    /// The index of a record.
    pub(crate) fn new(entries: &[InsertedRule]) -> Self {
        let mut index = Self::default();
        for (i, e) in entries.iter().enumerate() {
            index.push(i, &e.translated);
        }
        index
    }

    /// Record entry `i`.
    pub(crate) fn push(&mut self, i: usize, t: &TranslatedRule) {
        self.by_key.entry(Key::of_rule(t)).or_default().push(i);
    }

    /// The positions of the entries with this key, in order of insertion.
    pub(crate) fn get(&self, key: &Key) -> &[usize] {
        self.by_key.get(key).map_or(&[], Vec::as_slice)
    }
}

/// Nodes grouped by the key of their current state and action weights.
pub(crate) struct NodeIndex {
    keys: Vec<Key>,
    by_key: HashMap<Key, BTreeSet<usize>>,
}

impl NodeIndex {
    /// The index of every node of a network.
    pub(crate) fn new(network: &FusionArt) -> Result<Self, ArtError> {
        let mut index = Self {
            keys: Vec::with_capacity(network.node_count()),
            by_key: HashMap::new(),
        };
        for j in 0..network.node_count() {
            let key = Key::of_node(network, j)?;
            index.by_key.entry(key.clone()).or_default().insert(j);
            index.keys.push(key);
        }
        Ok(index)
    }

    /// Bring a node's entry up to date after it learned or was committed.
    pub(crate) fn refresh(&mut self, network: &FusionArt, node: usize) -> Result<(), ArtError> {
        // Nodes committed since the index was built (appended, in order).
        while self.keys.len() <= node {
            let j = self.keys.len();
            let key = Key::of_node(network, j)?;
            self.by_key.entry(key.clone()).or_default().insert(j);
            self.keys.push(key);
        }
        let key = Key::of_node(network, node)?;
        let old = &mut self.keys[node];
        if *old != key {
            if let Some(set) = self.by_key.get_mut(old) {
                set.remove(&node);
            }
            *old = key.clone();
            self.by_key.entry(key).or_default().insert(node);
        }
        Ok(())
    }

    /// The nodes with this key, lowest index first.
    pub(crate) fn get(&self, key: &Key) -> impl Iterator<Item = usize> + '_ {
        self.by_key.get(key).into_iter().flatten().copied()
    }
}
