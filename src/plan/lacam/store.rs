//! LaCAM's configuration store: every configuration the search has generated, with the PIBT
//! priorities and robot order it was generated with and the node it was reached from, found
//! again by a hash of its cells.
//!
//! Configurations live in flat arrays of `robots` entries per node, which is most of the
//! search's memory; [`Store::stored_numbers`] is what the memory budget counts.

use std::hash::{Hash, Hasher};
use std::sync::Arc;

use rustc_hash::{FxHashMap, FxHasher};

use crate::map::{CellIndex, DistanceTable};

use super::NONE;

pub(super) struct Store {
    robots: usize,
    /// Per node, `robots` entries each: its configuration, PIBT priorities, robot order.
    configurations: Vec<CellIndex>,
    priorities: Vec<f32>,
    orders: Vec<u32>,
    /// Per node: the node it was first reached from (`NONE` for the start).
    parents: Vec<u32>,
    /// Configuration hash -> newest node with that hash; older ones chain through `same_hash`.
    by_hash: FxHashMap<u64, u32>,
    same_hash: Vec<u32>,
}

impl Store {
    pub(super) fn new(robots: usize) -> Self {
        Self {
            robots,
            configurations: Vec::new(),
            priorities: Vec::new(),
            orders: Vec::new(),
            parents: Vec::new(),
            by_hash: FxHashMap::default(),
            same_hash: Vec::new(),
        }
    }

    pub(super) fn len(&self) -> usize {
        self.parents.len()
    }

    /// The numbers held per robot per node (cell, priority, order): what the memory budget
    /// counts.
    pub(super) fn stored_numbers(&self) -> usize {
        self.len() * self.robots * 3
    }

    pub(super) fn configuration(&self, node: u32) -> &[CellIndex] {
        let at = node as usize * self.robots;
        &self.configurations[at..at + self.robots]
    }

    /// The robots of `node` in PIBT's order, highest priority first.
    pub(super) fn order(&self, node: u32) -> &[u32] {
        let at = node as usize * self.robots;
        &self.orders[at..at + self.robots]
    }

    fn hash(configuration: &[CellIndex]) -> u64 {
        let mut hasher = FxHasher::default();
        configuration.hash(&mut hasher);
        hasher.finish()
    }

    /// The node holding `configuration`, if the search has generated it.
    pub(super) fn find(&self, configuration: &[CellIndex]) -> Option<u32> {
        let mut node = *self.by_hash.get(&Self::hash(configuration))?;
        while node != NONE {
            if self.configuration(node) == configuration {
                return Some(node);
            }
            node = self.same_hash[node as usize];
        }
        None
    }

    /// Stores a new configuration with PIBT's priorities: a robot away from its goal gains one
    /// each step, one at its goal drops back to its fraction, so long-waiting robots go first.
    pub(super) fn add(
        &mut self,
        configuration: &[CellIndex],
        parent: Option<u32>,
        goals: &[CellIndex],
        distance: &[Arc<DistanceTable>],
    ) -> u32 {
        let node = self.len() as u32;
        let n = self.robots;
        for (i, &cell) in configuration.iter().enumerate() {
            let priority = match parent {
                None => distance[i].get(cell) as f32 / n as f32,
                Some(p) => {
                    let before = self.priorities[p as usize * n + i];
                    if cell == goals[i] {
                        before.fract()
                    } else {
                        before + 1.0
                    }
                }
            };
            self.priorities.push(priority);
        }
        self.configurations.extend_from_slice(configuration);
        let at = node as usize * n;
        let priorities = &self.priorities[at..at + n];
        let mut order: Vec<u32> = (0..n as u32).collect();
        // Stable: equal priorities keep the scenario order.
        order.sort_by(|&a, &b| priorities[b as usize].total_cmp(&priorities[a as usize]));
        self.orders.extend_from_slice(&order);
        let hash = Self::hash(configuration);
        let older = self.by_hash.insert(hash, node).unwrap_or(NONE);
        self.same_hash.push(older);
        self.parents.push(parent.unwrap_or(NONE));
        node
    }

    /// The configurations from the start to `node`.
    pub(super) fn backtrack(&self, node: u32) -> Vec<Vec<CellIndex>> {
        let mut steps = Vec::new();
        let mut at = node;
        while at != NONE {
            steps.push(self.configuration(at).to_vec());
            at = self.parents[at as usize];
        }
        steps.reverse();
        steps
    }
}
