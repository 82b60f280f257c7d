//! A whole-fleet plan: one path per robot, which robots are solved, and what it cost to find.
//! Prioritized planning, LaCAM and the improvement step all produce a [`Solution`]; the
//! solution file (`crate::solution_file`) writes one.

use crate::map::CellIndex;

/// A plan for every robot, whichever planner made it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Solution {
    /// Per robot (task order): one cell per step from step 0 to its final arrival; an
    /// unsolved robot's path is its start cell alone.
    pub paths: Vec<Vec<CellIndex>>,
    pub solved: Vec<bool>,
    /// The priority order that produced it, highest first.
    pub order: Vec<usize>,
    /// States expanded by every search of every order tried.
    pub expansions: u64,
    /// Priority orders planned, the given one included.
    pub orders_tried: u32,
}

impl Solution {
    /// How many robots have a path.
    pub fn solved_count(&self) -> usize {
        self.solved.iter().filter(|s| **s).count()
    }

    /// Robots (0-based, task order) without a path.
    pub fn unsolved(&self) -> Vec<usize> {
        (0..self.solved.len())
            .filter(|&a| !self.solved[a])
            .collect()
    }

    /// [`expected_cost`](super::expected_cost) of this plan: its sum of costs, and twice the
    /// distance of every robot without a path that can arrive.
    pub fn expected_cost(&self, lower_bounds: &[u64]) -> u64 {
        let paths = self.paths.iter().zip(&self.solved);
        super::expected_cost(
            paths.map(|(p, &solved)| solved.then_some(p.as_slice())),
            lower_bounds,
        )
    }

    /// Sum over solved robots of the step of their final arrival.
    pub fn soc(&self) -> u64 {
        self.paths
            .iter()
            .zip(&self.solved)
            .filter(|(_, s)| **s)
            .map(|(p, _)| (p.len() - 1) as u64)
            .sum()
    }

    /// The latest final arrival of a solved robot.
    pub fn makespan(&self) -> u64 {
        self.paths
            .iter()
            .zip(&self.solved)
            .filter(|(_, s)| **s)
            .map(|(p, _)| (p.len() - 1) as u64)
            .max()
            .unwrap_or(0)
    }
}
