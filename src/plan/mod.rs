//! Prioritized space-time planning: the reservation table, two single-robot planners (SIPP and
//! space-time A*) that agree on cost, priority orders with random restarts, and an independent
//! solution checker.
//!
//! Pure: no clock, no IO, no iceoryx2. The same instance, order and settings give the same
//! paths. The only outside influence is the `keep_going` callback of [`plan`], through which a
//! caller imposes a time limit on random restarts.

mod astar;
pub mod check;
mod lacam;
mod prioritized;
mod reservations;
mod rng;
#[cfg(test)]
mod search_tests;
mod sipp;

use serde::{Deserialize, Serialize};

use crate::map::{CellIndex, DistanceCache, DistanceTable, Grid, Task, UNREACHABLE};

pub use astar::space_time_astar;
pub use check::{check_solution, Violation};
pub use lacam::{lacam, lacam_solution, LacamOutcome, LacamRobot, LACAM_MAX_STORED};
pub use prioritized::{
    goal_traffic_order, next_round, plan, plan_in_order, plan_robot, replan_robot,
    reservations_for, reserve_outcome, rpp_avoid, Instance, OrderOutcome, Round, Solution,
    DEFAULT_PROMOTIONS,
};
pub use reservations::{
    clear_table, reserve_path_in, reserve_static_in, CellSlot, Interval, ReservationTable,
    TableFull, TableMeta, TableParts, TableStore, TableView, FOREVER,
};
pub use sipp::{sipp, sipp_with, SippScratch};

/// How far apart two robots must stay.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Separation {
    /// Standard MAPF: no two robots on one cell at one step (vertex conflict), and no two
    /// robots swapping cells in one step (edge conflict).
    #[default]
    VertexEdge,
    /// The original study's rule: no two robots at Manhattan distance below 2 at one step
    /// (checked from step 1; step 0 is where the scenario puts them).
    Seed,
}

impl Separation {
    pub fn name(self) -> &'static str {
        match self {
            Separation::VertexEdge => "vertex-edge",
            Separation::Seed => "seed",
        }
    }
}

/// Which single-robot search plans each robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Planner {
    /// Safe interval path planning: the default, much faster on long waits.
    #[default]
    Sipp,
    /// Space-time A* over (x, y, t) with five actions, the original study's search.
    Astar,
}

impl Planner {
    pub fn name(self) -> &'static str {
        match self {
            Planner::Sipp => "sipp",
            Planner::Astar => "astar",
        }
    }
}

/// Everything that changes how [`plan`] plans.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlanSettings {
    pub planner: Planner,
    pub separation: Separation,
    /// Revised prioritized planning (Čáp et al. 2015): every robot also keeps off the start
    /// cells of all robots below it. A robot that finds no path that way is planned again
    /// without the rule, so the rule never costs a solved robot.
    pub rpp: bool,
    /// How many other priority orders to try after the given one, while robots stay unsolved.
    pub restarts: u32,
    /// Seed of the random priority orders.
    pub seed: u64,
    /// How often a robot without a path that a robot above it crossed may be moved up the
    /// order (see [`next_round`]) before it stays on its start as a static obstacle: more
    /// solves more robots, fewer plans faster.
    pub promotions: u8,
}

impl Default for PlanSettings {
    fn default() -> Self {
        Self {
            planner: Planner::Sipp,
            separation: Separation::VertexEdge,
            rpp: false,
            restarts: 0,
            seed: 0,
            promotions: DEFAULT_PROMOTIONS,
        }
    }
}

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
    fn none(expansions: u64) -> Self {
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
    sipp: SippScratch,
}

impl Workspace {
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

/// Lower bounds of an instance from the robots' distances alone (as if each were alone).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct LowerBounds {
    /// Each robot's distance to its goal (0 when unreachable).
    pub per_robot: Vec<u64>,
    /// Sum of the distances of robots whose goal is reachable.
    pub soc: u64,
    /// The longest such distance.
    pub makespan: u64,
}

pub fn lower_bounds(grid: &Grid, tasks: &[Task], distances: &mut DistanceCache) -> LowerBounds {
    let mut bounds = LowerBounds::default();
    for task in tasks {
        let d = distances
            .get(grid, grid.index(task.goal))
            .get(grid.index(task.start));
        let d = if d == UNREACHABLE { 0 } else { d as u64 };
        bounds.per_robot.push(d);
        bounds.soc += d;
        bounds.makespan = bounds.makespan.max(d);
    }
    bounds
}
