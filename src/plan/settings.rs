//! What changes how the planners plan: the separation rule, the single-robot search, and the
//! settings of prioritized planning.

use serde::{Deserialize, Serialize};

use super::DEFAULT_PROMOTIONS;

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
    /// The name the CLI and the solution JSON use.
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
    /// The name the CLI and the solution JSON use.
    pub fn name(self) -> &'static str {
        match self {
            Planner::Sipp => "sipp",
            Planner::Astar => "astar",
        }
    }
}

/// Everything that changes how [`plan`](super::plan) plans.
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
    /// order (see [`next_round`](super::next_round)) before it stays on its start as a static obstacle: more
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
