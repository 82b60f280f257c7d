//! Lower bounds of an instance from the robots' distances alone, as if each were alone: what
//! SOC/LB and makespan/LB compare a plan with.

use crate::map::{DistanceCache, Grid, Task, UNREACHABLE};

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

/// Each robot's shortest distance to its goal alone, and their sum and maximum: no plan's SOC
/// or makespan can be lower.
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
