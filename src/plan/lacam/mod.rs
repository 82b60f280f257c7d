//! LaCAM (Okumura, AAAI 2023): a complete search over whole-fleet configurations, for the
//! instances that prioritized planning cannot finish.
//!
//! Prioritized planning fixes each robot's path once the robots above it have theirs, so a
//! robot parked on its goal in a one-cell aisle can never step aside for a robot below it; on
//! dense warehouse instances that leaves robots unsolved whatever the order. LaCAM instead
//! moves every robot one step at a time. Its high level is a depth-first search over
//! configurations (one cell per robot); each configuration's successors come from PIBT
//! (Okumura et al. 2022), a one-step planner in which a robot that wants a cell pushes the
//! robot on it, which inherits the pusher's priority. A lazily grown low-level tree of
//! constraints ("robot i goes to cell v") per configuration makes PIBT try other successors
//! when a configuration is revisited, so the search is complete: it finds a solution when one
//! exists and, given the memory, says so when none does.
//!
//! Solutions are feasible but not near-optimal (robots shuffle aside and back); the paths use
//! the vertex-edge separation rule only.

mod adapt;
mod pibt;
mod search;
mod store;

use crate::map::{CellIndex, DistanceCache, Grid, UNREACHABLE};

pub use adapt::lacam_solution;

/// No robot (in the occupancy arrays) or no parent (of a node or a constraint).
const NONE: u32 = u32::MAX;

/// The search keeps three numbers per robot per configuration (cell, priority, order) and
/// four per constraint it tried: it gives up once it holds this many, about 120 MB. (On an
/// instance without a solution the constraints grow with every step of the search, so this
/// also bounds its time: a few seconds.)
pub const LACAM_MAX_STORED: usize = 30_000_000;

/// One robot to move: from `start` to `goal` on the grid it is planned on.
#[derive(Debug, Clone, Copy)]
pub struct LacamRobot {
    pub start: CellIndex,
    pub goal: CellIndex,
}

/// What a LaCAM search ended with.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LacamOutcome {
    /// One cell per step per robot, all of the same length, the last configuration being the
    /// goals.
    Solved {
        configurations: Vec<Vec<CellIndex>>,
        /// Configurations the search generated.
        generated: u64,
    },
    /// The search went through every configuration it could reach: no solution exists.
    NoSolution { generated: u64 },
    /// Memory budget or `keep_going` ran out first.
    GaveUp { generated: u64 },
}

/// Searches for a solution moving every robot from its start to its goal. Every goal must be
/// reachable from its robot's start on `grid`, starts distinct and goals distinct (the caller
/// checks). Deterministic for a given `seed` unless `keep_going` stops it.
pub fn lacam(
    grid: &Grid,
    robots: &[LacamRobot],
    distances: &mut DistanceCache,
    seed: u64,
    keep_going: &mut dyn FnMut() -> bool,
) -> LacamOutcome {
    let distance: Vec<_> = robots.iter().map(|r| distances.get(grid, r.goal)).collect();
    debug_assert!(robots
        .iter()
        .zip(&distance)
        .all(|(r, d)| d.get(r.start) != UNREACHABLE));
    let starts: Vec<CellIndex> = robots.iter().map(|r| r.start).collect();
    let goals: Vec<CellIndex> = robots.iter().map(|r| r.goal).collect();
    search::Search::new(grid, &starts, &goals, &distance, seed).run(keep_going)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::test_grid;

    #[test]
    fn two_robots_that_must_swap_in_a_corridor_have_no_solution() {
        let grid = test_grid(&["...."]);
        let robots = [
            LacamRobot { start: 0, goal: 3 },
            LacamRobot { start: 3, goal: 0 },
        ];
        let outcome = lacam(&grid, &robots, &mut DistanceCache::new(), 0, &mut || true);
        assert!(
            matches!(outcome, LacamOutcome::NoSolution { .. }),
            "{outcome:?}"
        );
    }
}
