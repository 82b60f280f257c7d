//! A robot's turn in the planning chain: its search against the schedule's table, read in
//! place, with the same settings, RPP rule and repair-round rule as `fleet plan`.

use crate::map::{Cell, CellIndex, Grid, Task};
use crate::plan::{replan_robot, Instance, Workspace};
use crate::protocol::{EntryFlags, ScheduleView};

/// What robot `me` plans at its turn in `view`: its path, or `None` for no path. `goals` are
/// the scenario's goal cells; `previous` is its own path of the round before (a repair round
/// keeps it when it still fits, as [`crate::plan::plan_in_order`] does).
pub fn plan_turn(
    view: &ScheduleView<'_>,
    grid: &Grid,
    goals: &[Cell],
    me: usize,
    previous: Option<&[CellIndex]>,
    workspace: &mut Workspace,
) -> Option<Vec<CellIndex>> {
    let settings = view.header().settings.settings();
    let entries = view.entries();
    let tasks: Vec<Task> = entries
        .iter()
        .zip(goals)
        .map(|(e, &goal)| Task {
            start: grid.cell(e.start.min(grid.len().saturating_sub(1) as u32)),
            goal,
        })
        .collect();
    let instance = Instance::new(grid, &tasks);
    let avoid = settings.rpp.then(|| rpp_avoid(view, grid, me));
    replan_robot(
        &instance,
        &settings,
        view.table(),
        avoid.as_deref(),
        me,
        previous,
        workspace,
    )
    .path
}

/// The RPP rule's forbidden cells for `me` (as [`crate::plan::rpp_avoid`]): the starts of
/// the members below it in the round's order that are not stuck.
fn rpp_avoid(view: &ScheduleView<'_>, grid: &Grid, me: usize) -> Vec<bool> {
    let mut avoid = vec![false; grid.len()];
    let Some(mine) = view.entry(me).map(|e| e.rank) else {
        return avoid;
    };
    for e in view.entries() {
        let flags = e.flags();
        let below = flags.contains(EntryFlags::MEMBER) && e.rank > mine && e.rank != u32::MAX;
        if below && !flags.contains(EntryFlags::STUCK) {
            if let Some(slot) = avoid.get_mut(e.start as usize) {
                *slot = true;
            }
        }
    }
    avoid
}
