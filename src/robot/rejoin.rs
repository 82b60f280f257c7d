//! A lost robot's way back into the final plan of its generation (DESIGN.md, faults): from
//! where its body stands, around every committed path and the other lost bodies, starting
//! [`JOIN_MARGIN_STEPS`] steps after the furthest step any robot has reached, so that every
//! other robot learns of the path before it binds.

use crate::map::{CellIndex, Grid, Scenario, Task};
use crate::plan::{plan_robot, Instance, PlanSettings, ReservationTable, Workspace};
use crate::schedule::{body_cells, cell_under, obstacles_from};

use super::plan::FinalPlan;
use super::world::WorldView;

/// Steps between the moment a lost robot plans its way back and the first move of that
/// path: time for every other robot to receive the path and wait for it where they must.
pub const JOIN_MARGIN_STEPS: u32 = 3;

/// A way back: the path (one cell per step of the plan, standing still until it joins).
#[derive(Debug, Clone, PartialEq)]
pub struct WayBack {
    pub cells: Vec<CellIndex>,
    /// The cell it starts from (under its body).
    pub here: CellIndex,
    /// The step from which it moves.
    pub from_step: u32,
}

/// Plans robot `me`'s way back into `plan` at sim time `now_s`, or `None` when there is no
/// way yet (try again later) or its body is not on a free cell.
pub fn plan_way_back(
    scenario: &Scenario,
    settings: &PlanSettings,
    plan: &FinalPlan,
    world: &WorldView<'_>,
    me: usize,
    workspace: &mut Workspace,
) -> Option<WayBack> {
    let grid: &Grid = &scenario.grid;
    let n = scenario.robots.len();
    let here = cell_under(grid, world.pose(me), scenario.cell_m)?;
    let mut frozen = Vec::new();
    let mut reached = 0;
    for r in (0..n).filter(|&r| r != me) {
        let body = world.robot(r)?;
        if body.is_lost() {
            frozen.extend(body_cells(
                grid,
                world.pose(r),
                scenario.body.radius_m,
                scenario.cell_m,
            ));
        } else {
            reached = reached.max(world.progress(r, plan.stamp).reached);
        }
    }
    let now_step = ((world.now_s() - plan.t0_s) / scenario.step_s)
        .ceil()
        .max(0.0) as u32;
    let join = now_step.max(reached) + JOIN_MARGIN_STEPS;
    let mut table = ReservationTable::new(grid, settings.separation);
    let absolute = plan.step_offset as usize + join as usize;
    for o in obstacles_from(&scenario.obstacle_paths(), absolute) {
        table.reserve_path(&o);
    }
    for &f in &frozen {
        table.reserve_static(f);
    }
    for (r, path) in plan.paths.iter().enumerate() {
        let lost = world.robot(r).is_some_and(|b| b.is_lost());
        if r == me || path.is_empty() || lost {
            continue;
        }
        let from = (join as usize).min(path.len() - 1);
        table.reserve_path(&path[from..]);
    }
    // Robots of the plan without a path stand on their cells for ever.
    for (r, start) in plan.stands.iter().enumerate() {
        let lost = world.robot(r).is_some_and(|b| b.is_lost());
        if let (Some(cell), false, true) = (start, lost, r != me) {
            table.reserve_static(*cell);
        }
    }
    let mut tasks: Vec<Task> = scenario.tasks();
    tasks[me].start = grid.cell(here);
    let instance = Instance::new(grid, &tasks);
    let route = plan_robot(&instance, settings, &table, None, me, workspace).path?;
    if join as usize + route.len() > crate::protocol::max_path_len(grid) {
        return None;
    }
    let mut cells = vec![here; join as usize];
    cells.extend_from_slice(&route);
    Some(WayBack {
        cells,
        here,
        from_step: join,
    })
}
