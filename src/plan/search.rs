//! One robot's search, whichever single-robot planner runs it: the problem (map, reservations,
//! start, goal, heuristic, forbidden cells), what it found, and the buffers that searches
//! reuse from one robot to the next.

use crate::map::{CellIndex, DistanceCache, DistanceTable, Grid};

use super::astar::space_time_astar;
use super::sipp::{sipp_with, SippScratch};
use super::{Planner, TableView};

/// One robot's search: from `start` at step 0 to `goal`, staying there for ever.
#[derive(Clone, Copy)]
pub struct SearchProblem<'a> {
    pub grid: &'a Grid,
    pub table: TableView<'a>,
    pub start: CellIndex,
    pub goal: CellIndex,
    /// Distances to `goal`: the heuristic.
    pub distance: &'a DistanceTable,
    /// Cells this robot must never enter (the RPP rule), indexed by cell.
    pub avoid: Option<&'a [bool]>,
    /// The latest final arrival the caller can use: a search with one finds only paths that
    /// arrive by then, and says `None` (sooner) when there is none. The improvement step
    /// passes what a re-planned robot may cost before the new plan would be worse.
    pub arrival_limit: Option<u32>,
}

/// What a single-robot search found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SearchOutcome {
    /// One cell per step from step 0 to the final arrival at the goal; `None` when no path
    /// exists.
    pub path: Option<Vec<CellIndex>>,
    /// States taken off the open list.
    pub expansions: u64,
}

impl SearchOutcome {
    pub(crate) fn none(expansions: u64) -> Self {
        Self {
            path: None,
            expansions,
        }
    }
}

/// What the searches keep between robots: distance tables by goal and scratch buffers.
/// Reusing one across robots (and priority orders) saves a BFS per goal and an allocation the
/// size of the map per search.
#[derive(Debug, Default)]
pub struct Workspace {
    pub distances: DistanceCache,
    pub(crate) sipp: SippScratch,
}

impl Workspace {
    /// Empty scratch memory; it grows to the largest search it serves.
    pub fn new() -> Self {
        Self::default()
    }
}

/// Runs the chosen single-robot planner.
pub fn search(
    planner: Planner,
    problem: &SearchProblem,
    workspace: &mut Workspace,
) -> SearchOutcome {
    match planner {
        Planner::Sipp => sipp_with(problem, &mut workspace.sipp),
        Planner::Astar => space_time_astar(problem),
    }
}
