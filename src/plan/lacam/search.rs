//! LaCAM's two-level search. The high level is a depth-first search over configurations; the
//! low level, per configuration, is a lazily grown tree of constraints ("robot i moves to
//! cell v", one robot more per level, robots in the configuration's PIBT order), each of
//! which PIBT must obey when it makes that configuration's next successor. Revisiting a
//! configuration thus makes PIBT try something else from it, which is what makes the search
//! complete.

use std::collections::VecDeque;
use std::sync::Arc;

use crate::map::{CellIndex, DistanceTable, Grid, NO_CELL};

use super::super::rng::SplitMix64;
use super::guide::Guides;
use super::pibt::Pibt;
use super::store::Store;
use super::NONE;

/// How one attempt ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) enum AttemptEnd {
    /// The configurations from the starts to the goals.
    Solved(Vec<Vec<CellIndex>>),
    /// Every reachable configuration was tried: there is no solution.
    Exhausted,
    /// No new lowest sum of distances for longer than the attempt's patience.
    Stalled,
    /// The memory budget ran out.
    OutOfMemory,
    /// `keep_going` said stop.
    Stopped,
}

/// One low-level node: "robot `who` moves to `cell`" on top of its parent's constraints.
#[derive(Debug, Clone, Copy)]
struct Constraint {
    parent: u32,
    who: u32,
    cell: CellIndex,
    /// How many robots this constraint and its ancestors fix (0 at the root).
    depth: u32,
}

/// The root constraint: no robot fixed. Every configuration starts its low-level tree with it.
const ROOT_CONSTRAINT: u32 = 0;

/// The node of the start configuration.
const START: u32 = 0;

/// When a successor is a configuration the search already holds, the search goes on from the
/// start configuration instead of that one, one time in this many (LaCAM3's "random insert", at
/// its default probability of 0.1). Without it, once PIBT cycles among a few configurations the
/// depth-first search keeps taking the next constraint of those same nodes, and the constraint
/// that breaks the cycle may lie thousands of visits deep in their low-level trees; a fresh
/// attempt (see `super::lacam`) often runs into the same cycle, and a search that must first
/// move robots away from their goals never looks like progress. Measured on the instance of the
/// property test that failed now and then (7 robots, 6 x 8 map, a dead-end corridor they must
/// enter in the right order; see the test in `super`), one attempt, seeds 0-3 with and without
/// guide paths: 45,000-57,000 configurations for six of the eight, about 900 and 1,700 for the
/// others; with it, 61-294. Over 1.18 million runs of instances drawn like the property test's,
/// the most any run needed fell from 65,406 configurations to 19,706; room-32-32-4 with 341
/// robots, seeds 0-9, stays solved (docs/BENCHMARKS-PLANNING.md). The search stays complete:
/// every node keeps its low-level tree, and the start node, once exhausted, is only popped
/// again.
const BACK_TO_START_ONE_IN: usize = 10;

pub(super) struct Search<'a> {
    grid: &'a Grid,
    robots: usize,
    goals: &'a [CellIndex],
    distance: &'a [Arc<DistanceTable>],
    store: Store,
    /// Per node: the constraints not yet tried, oldest first.
    pending: Vec<VecDeque<u32>>,
    constraints: Vec<Constraint>,
    pibt: Pibt<'a>,
    /// The constraints of the successor being made, deepest first.
    fixed: Vec<(u32, CellIndex)>,
    rng: SplitMix64,
    generated: u64,
    /// The lowest sum of distances to the goals of any configuration so far, and how many
    /// configurations had been generated when it was found.
    closest: u64,
    closest_at: u64,
}

impl<'a> Search<'a> {
    pub(super) fn new(
        grid: &'a Grid,
        starts: &[CellIndex],
        goals: &'a [CellIndex],
        distance: &'a [Arc<DistanceTable>],
        guides: Option<&'a Guides>,
        seed: u64,
    ) -> Self {
        let robots = goals.len();
        let mut search = Self {
            grid,
            robots,
            goals,
            distance,
            store: Store::new(robots),
            pending: Vec::new(),
            constraints: vec![Constraint {
                parent: NONE,
                who: NONE,
                cell: NO_CELL,
                depth: 0,
            }],
            pibt: Pibt::new(grid, goals, distance, guides),
            fixed: Vec::new(),
            rng: SplitMix64::new(seed),
            generated: 0,
            closest: u64::MAX,
            closest_at: 0,
        };
        search.add_node(starts, None);
        search
    }

    pub(super) fn generated(&self) -> u64 {
        self.generated
    }

    fn add_node(&mut self, configuration: &[CellIndex], parent: Option<u32>) -> u32 {
        let to_go: u64 = configuration
            .iter()
            .zip(self.distance)
            .map(|(&cell, d)| d.get(cell) as u64)
            .sum();
        if to_go < self.closest {
            self.closest = to_go;
            self.closest_at = self.generated;
        }
        let node = self
            .store
            .add(configuration, parent, self.goals, self.distance);
        self.pending.push(VecDeque::from([ROOT_CONSTRAINT]));
        node
    }

    /// Searches until the goals, exhaustion, `patience` configurations without coming
    /// closer to the goals, `max_stored` numbers held, or `keep_going()` says stop.
    pub(super) fn run(
        &mut self,
        keep_going: &mut dyn FnMut() -> bool,
        patience: u64,
        max_stored: usize,
    ) -> AttemptEnd {
        let mut stack = vec![0u32];
        let mut successor = vec![NO_CELL; self.robots];
        let mut rounds = 0u64;
        while let Some(&top) = stack.last() {
            rounds += 1;
            if rounds.is_multiple_of(256) && !keep_going() {
                return AttemptEnd::Stopped;
            }
            if self.store.configuration(top) == self.goals {
                return AttemptEnd::Solved(self.store.backtrack(top));
            }
            if self.generated - self.closest_at > patience {
                return AttemptEnd::Stalled;
            }
            let Some(constraint) = self.pending[top as usize].pop_front() else {
                stack.pop();
                continue;
            };
            if self.store.stored_numbers() + self.constraints.len() * 4 > max_stored {
                return AttemptEnd::OutOfMemory;
            }
            self.grow_constraints(top, constraint);
            if !self.successor(top, constraint) {
                continue;
            }
            self.generated += 1;
            successor.copy_from_slice(&self.pibt.next);
            match self.store.find(&successor) {
                // Now and then go on from the start instead (see `BACK_TO_START_ONE_IN`).
                Some(_) if self.rng.below(BACK_TO_START_ONE_IN) == 0 => stack.push(START),
                Some(known) => stack.push(known),
                None => {
                    let node = self.add_node(&successor, Some(top));
                    stack.push(node);
                }
            }
        }
        AttemptEnd::Exhausted
    }

    /// Adds the children of `constraint` at `node`: the next robot in the node's order fixed
    /// to each of its five moves, in random order.
    fn grow_constraints(&mut self, node: u32, constraint: u32) {
        let depth = self.constraints[constraint as usize].depth as usize;
        if depth >= self.robots {
            return;
        }
        let who = self.store.order(node)[depth];
        let from = self.store.configuration(node)[who as usize];
        let mut moves = [NO_CELL; 5];
        let mut count = 0;
        for cell in self.grid.adjacency()[from as usize] {
            if cell != NO_CELL {
                moves[count] = cell;
                count += 1;
            }
        }
        moves[count] = from;
        count += 1;
        self.rng.shuffle(&mut moves[..count]);
        for &cell in &moves[..count] {
            let id = self.constraints.len() as u32;
            self.constraints.push(Constraint {
                parent: constraint,
                who,
                cell,
                depth: depth as u32 + 1,
            });
            self.pending[node as usize].push_back(id);
        }
    }

    /// One PIBT step from `node`'s configuration that obeys `constraint`, into `pibt.next`;
    /// `false` when the constraints conflict or PIBT finds no move for some robot.
    fn successor(&mut self, node: u32, constraint: u32) -> bool {
        self.pibt.load(self.store.configuration(node));
        self.fixed.clear();
        let mut c = constraint;
        while c != ROOT_CONSTRAINT {
            let Constraint {
                parent, who, cell, ..
            } = self.constraints[c as usize];
            self.fixed.push((who, cell));
            c = parent;
        }
        for k in (0..self.fixed.len()).rev() {
            let (who, cell) = self.fixed[k];
            if !self.pibt.fix(who, cell) {
                return false;
            }
        }
        self.pibt.step(self.store.order(node), &mut self.rng)
    }
}
