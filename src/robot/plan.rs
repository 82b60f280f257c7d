//! The final plan of a generation as a robot keeps it: every robot's path, read once from the
//! final schedule, which its action dependencies and the chains of robots it follows are
//! worked out from.

use crate::map::{CellIndex, Grid};
use crate::plan::PlanSettings;
use crate::protocol::{EntryFlags, ScheduleView, Stamp};
use crate::schedule::obstacles_from;

use super::execute::{dependencies, Dependency};

/// A final plan, copied out of the schedule.
#[derive(Debug, Clone, PartialEq)]
pub struct FinalPlan {
    pub stamp: Stamp,
    pub version: u64,
    /// When step 0 is due.
    pub t0_s: f64,
    /// The absolute step of step 0 (where the scripted obstacles are).
    pub step_offset: u32,
    /// Rejoin paths taken in.
    pub rejoins: u32,
    /// The settings the plan was made with (a way back is planned with them too).
    pub settings: PlanSettings,
    /// Every robot's path; empty for a robot without one.
    pub paths: Vec<Vec<CellIndex>>,
    /// Robots without a path that stand on their cell for ever (members with no path).
    pub stands: Vec<Option<CellIndex>>,
    /// Scripted obstacles from step 0 on.
    pub obstacles: Vec<Vec<CellIndex>>,
}

/// Why a schedule's plan cannot be followed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PlanError {
    #[error("robot {robot}'s path in the schedule leaves the map's free cells at step {step}")]
    BadCell { robot: usize, step: usize },
    #[error("robot {robot}'s path in the schedule jumps at step {step}")]
    Jump { robot: usize, step: usize },
}

/// Robot `robot`'s path from the schedule, checked: free cells, each next to the one before.
fn checked(grid: &Grid, robot: usize, cells: &[u32]) -> Result<Vec<CellIndex>, PlanError> {
    for (step, &c) in cells.iter().enumerate() {
        if c as usize >= grid.len() || !grid.is_free_index(c) {
            return Err(PlanError::BadCell {
                robot: robot + 1,
                step,
            });
        }
        if step > 0 && grid.cell(c).manhattan(grid.cell(cells[step - 1])) > 1 {
            return Err(PlanError::Jump {
                robot: robot + 1,
                step,
            });
        }
    }
    Ok(cells.to_vec())
}

impl FinalPlan {
    /// The plan of a final schedule. `scripted` are the scenario's obstacles from sim time 0.
    pub fn from_view(
        view: &ScheduleView<'_>,
        grid: &Grid,
        scripted: &[Vec<CellIndex>],
    ) -> Result<Self, PlanError> {
        let h = view.header();
        let n = view.entries().len();
        let mut paths = Vec::with_capacity(n);
        let mut stands = Vec::with_capacity(n);
        for (r, e) in view.entries().iter().enumerate() {
            match view.path(r) {
                Some(cells) => {
                    paths.push(checked(grid, r, cells)?);
                    stands.push(None);
                }
                None => {
                    paths.push(Vec::new());
                    let member = e.flags().contains(EntryFlags::MEMBER);
                    let start = (e.start as usize) < grid.len();
                    stands.push((member && start).then_some(e.start));
                }
            }
        }
        Ok(Self {
            stamp: h.stamp(),
            version: h.version,
            t0_s: h.t0_s,
            step_offset: h.step_offset,
            rejoins: h.rejoins,
            settings: h.settings.settings(),
            paths,
            stands,
            obstacles: obstacles_from(scripted, h.step_offset as usize),
        })
    }

    /// Takes in the rejoin paths the schedule holds beyond those this plan has; returns the
    /// robots whose paths joined.
    pub fn take_rejoins(
        &mut self,
        view: &ScheduleView<'_>,
        grid: &Grid,
    ) -> Result<Vec<usize>, PlanError> {
        let h = view.header();
        if h.stamp() != self.stamp || h.rejoins <= self.rejoins {
            return Ok(Vec::new());
        }
        let mut joined = Vec::new();
        for (r, e) in view.entries().iter().enumerate() {
            if !e.flags().contains(EntryFlags::REJOIN) || e.rejoin_base < self.rejoins {
                continue;
            }
            if let Some(cells) = view.path(r) {
                self.paths[r] = checked(grid, r, cells)?;
                self.stands[r] = None;
                joined.push(r);
            }
        }
        self.rejoins = h.rejoins;
        Ok(joined)
    }

    /// The action dependencies of robot `me`'s path on every other path and on the scripted
    /// obstacles (numbered after the robots).
    pub fn dependencies_of(&self, me: usize) -> Vec<Vec<Dependency>> {
        let mine = &self.paths[me];
        let mut others: Vec<Option<&[CellIndex]>> = self
            .paths
            .iter()
            .enumerate()
            .map(|(r, p)| (r != me && p.len() > 1).then_some(p.as_slice()))
            .collect();
        others.extend(self.obstacles.iter().map(|o| Some(o.as_slice())));
        dependencies(mine, &others)
    }

    /// The robot whose path has `cell` at step `t`.
    pub fn occupant(&self, cell: CellIndex, t: u32) -> Option<usize> {
        self.paths
            .iter()
            .position(|p| p.get(t as usize) == Some(&cell))
    }
}
