//! A planning problem: the map, the robots' tasks, and what else moves or stands in the way.
//! Every whole-fleet planner (prioritized, LaCAM, the improvement step) and the robot
//! processes plan an [`Instance`].

use crate::map::{CellIndex, Grid, Task};

/// A planning problem: the map, the robots' tasks, and what else moves or stands in the way.
#[derive(Debug, Clone, Copy)]
pub struct Instance<'a> {
    pub grid: &'a Grid,
    pub tasks: &'a [Task],
    /// Scripted moving obstacles, one cell per step; each stays on its last cell for ever.
    /// They come before every robot in priority.
    pub obstacles: &'a [Vec<CellIndex>],
    /// Cells blocked at every step besides walls, such as the bodies of dead robots.
    pub frozen: &'a [CellIndex],
}

impl<'a> Instance<'a> {
    /// The instance of `tasks` on `grid`, without scripted obstacles.
    pub fn new(grid: &'a Grid, tasks: &'a [Task]) -> Self {
        Self {
            grid,
            tasks,
            obstacles: &[],
            frozen: &[],
        }
    }
}
