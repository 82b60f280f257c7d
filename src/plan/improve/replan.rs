//! One iteration of the improvement step: take a neighbourhood out of the plan, plan its
//! robots again with SIPP around everyone else, and keep or undo the result.

use std::sync::Arc;

use crate::map::{CellIndex, DistanceTable, Grid, UNREACHABLE};

use super::super::rng::SplitMix64;
use super::super::{
    search, Instance, Planner, ReservationTable, SearchProblem, Separation, Solution, Workspace,
};
use super::neighbourhood::{Chooser, Kind, PlanView};
use super::occupancy::Occupancy;

/// What one iteration did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Step {
    /// The new paths were kept: more robots solved, or as many at no higher cost.
    Kept,
    Rejected,
    /// Every robot that can arrive does, at its distance: nothing is left to improve.
    Optimal,
}

/// How one try of [`Lns::replan_in_order`] ended.
enum Attempt {
    Kept,
    /// Planned, but no better than before.
    Rejected,
    /// The member at this position of the order, which had a path, found none.
    Failed(usize),
}

/// How often a neighbourhood with a robot without a path is tried again, each time with the
/// robot that failed first.
const REPAIR_RETRIES: u32 = 3;

/// The plan being improved and everything an iteration needs.
pub(super) struct Lns<'a> {
    grid: &'a Grid,
    starts: Vec<CellIndex>,
    goals: Vec<CellIndex>,
    paths: Vec<Vec<CellIndex>>,
    solved: Vec<bool>,
    lower_bound: Vec<u32>,
    distance: Vec<Arc<DistanceTable>>,
    /// Scripted obstacles, frozen cells and every robot's path (or start).
    table: ReservationTable,
    occupancy: Occupancy,
    chooser: Chooser,
    rng: SplitMix64,
    /// Sum of the solved robots' costs, and of the lower bounds of all robots that can arrive.
    soc: u64,
    reachable_lb: u64,
    reachable: usize,
    solved_count: usize,
    pub(super) expansions: u64,
    iterations: u64,
}

impl<'a> Lns<'a> {
    pub(super) fn new(
        instance: &Instance<'a>,
        solution: &Solution,
        seed: u64,
        workspace: &mut Workspace,
    ) -> Self {
        let grid = instance.grid;
        let n = instance.tasks.len();
        let starts: Vec<CellIndex> = instance.tasks.iter().map(|t| grid.index(t.start)).collect();
        let goals: Vec<CellIndex> = instance.tasks.iter().map(|t| grid.index(t.goal)).collect();
        let distance: Vec<_> = goals
            .iter()
            .map(|&g| workspace.distances.get(grid, g))
            .collect();
        let lower_bound: Vec<u32> = (0..n).map(|a| distance[a].get(starts[a])).collect();
        let mut table = ReservationTable::new(grid, Separation::VertexEdge);
        for o in instance.obstacles {
            table.reserve_path(o);
        }
        for &f in instance.frozen {
            table.reserve_static(f);
        }
        let mut occupancy = Occupancy::new(grid.len());
        for (a, path) in solution.paths.iter().enumerate() {
            table.reserve_path(path);
            occupancy.add(a, path);
        }
        let reachable = (0..n).filter(|&a| lower_bound[a] != UNREACHABLE);
        Self {
            grid,
            reachable_lb: reachable.clone().map(|a| lower_bound[a] as u64).sum(),
            reachable: reachable.count(),
            starts,
            goals,
            paths: solution.paths.clone(),
            solved: solution.solved.clone(),
            lower_bound,
            distance,
            table,
            occupancy,
            chooser: Chooser::new(grid, n),
            rng: SplitMix64::new(seed),
            soc: solution.soc(),
            solved_count: solution.solved_count(),
            expansions: 0,
            iterations: 0,
        }
    }

    pub(super) fn soc(&self) -> u64 {
        self.soc
    }

    pub(super) fn solved_count(&self) -> usize {
        self.solved_count
    }

    pub(super) fn write_back(self, solution: &mut Solution) {
        solution.paths = self.paths;
        solution.solved = self.solved;
    }

    /// One iteration with a neighbourhood of about `size` robots.
    pub(super) fn iterate(&mut self, size: usize, workspace: &mut Workspace) -> Step {
        if self.solved_count == self.reachable && self.soc == self.reachable_lb {
            return Step::Optimal;
        }
        // While robots are without a path, every other neighbourhood is one around such a
        // robot (delay neighbourhoods start from it), whatever the weights say.
        self.iterations += 1;
        let kind = if self.solved_count < self.reachable && self.iterations % 2 == 1 {
            Kind::Delay
        } else {
            self.chooser.choose_kind(&mut self.rng)
        };
        let view = PlanView {
            grid: self.grid,
            paths: &self.paths,
            solved: &self.solved,
            lower_bound: &self.lower_bound,
            distance: &self.distance,
            occupancy: &self.occupancy,
        };
        let members = self.chooser.build(kind, &view, size, &mut self.rng);
        if members.is_empty() {
            self.chooser.reward(kind, 0.0);
            return Step::Rejected;
        }
        let before = (self.solved_count, self.soc);
        let kept = self.replan(&members, workspace);
        let gain = if kept {
            // A robot solved is worth more than any saving in steps.
            let solved = (self.solved_count - before.0) as f64 * 1000.0;
            solved + before.1.saturating_sub(self.soc) as f64
        } else {
            0.0
        };
        self.chooser.reward(kind, gain);
        if kept {
            Step::Kept
        } else {
            Step::Rejected
        }
    }

    fn cost(&self, robot: usize) -> u64 {
        if self.solved[robot] {
            (self.paths[robot].len() - 1) as u64
        } else {
            0
        }
    }

    fn take_out(&mut self, robot: usize) {
        self.table.unreserve_path(&self.paths[robot]);
        self.occupancy.remove(robot, &self.paths[robot]);
    }

    fn put_in(&mut self, robot: usize) {
        self.table.reserve_path(&self.paths[robot]);
        self.occupancy.add(robot, &self.paths[robot]);
    }

    /// Plans `members` again; keeps the new paths when the plan is no worse, else puts the
    /// old ones back. Returns whether it kept them.
    fn replan(&mut self, members: &[usize], workspace: &mut Workspace) -> bool {
        let old_solved: Vec<bool> = members.iter().map(|&a| self.solved[a]).collect();
        // Robots without a path first, each still on its start (reserved) until its turn, so
        // that one that finds no path again can stay there with nobody planned through it.
        let (mut order, mut rest): (Vec<usize>, Vec<usize>) =
            (0..members.len()).partition(|&k| !old_solved[k]);
        self.rng.shuffle(&mut order);
        self.rng.shuffle(&mut rest);
        let unsolved = order.len();
        order.extend(rest);
        let mut retries = if unsolved > 0 { REPAIR_RETRIES } else { 0 };
        loop {
            match self.replan_in_order(members, &order, workspace) {
                Attempt::Kept => return true,
                Attempt::Rejected => return false,
                // A robot that had a path found none once the robots before it had theirs:
                // it goes first in the next try (as a repair round of prioritized planning
                // moves a crossed robot up).
                Attempt::Failed(i) if retries > 0 => {
                    retries -= 1;
                    let k = order.remove(i);
                    order.insert(0, k);
                }
                Attempt::Failed(_) => return false,
            }
        }
    }

    /// [`Lns::replan`] in one order of the members (indices into `members`).
    fn replan_in_order(
        &mut self,
        members: &[usize],
        order: &[usize],
        workspace: &mut Workspace,
    ) -> Attempt {
        let old_paths: Vec<Vec<CellIndex>> =
            members.iter().map(|&a| self.paths[a].clone()).collect();
        let old_solved: Vec<bool> = members.iter().map(|&a| self.solved[a]).collect();
        let old_cost: u64 = members.iter().map(|&a| self.cost(a)).sum();
        let old_count = old_solved.iter().filter(|s| **s).count();
        for &k in order {
            if old_solved[k] {
                self.take_out(members[k]);
            }
        }
        // Without a robot to solve, the new paths together may cost what the old ones did:
        // each search gets what is left of that once the robots after it have their
        // distances, and stops short when it cannot do it.
        let bounded = old_count == members.len();
        let mut rest_lb: u64 = order
            .iter()
            .map(|&k| self.lower_bound[members[k]] as u64)
            .sum();
        let mut new_cost = 0u64;
        let mut planned = 0;
        let mut failed = false;
        for &k in order {
            let robot = members[k];
            rest_lb -= self.lower_bound[robot] as u64;
            if !old_solved[k] {
                self.take_out(robot);
            }
            let arrival_limit = bounded.then(|| {
                old_cost
                    .saturating_sub(new_cost + rest_lb)
                    .min(u32::MAX as u64 - 1) as u32
            });
            let problem = SearchProblem {
                grid: self.grid,
                table: self.table.view(),
                start: self.starts[robot],
                goal: self.goals[robot],
                distance: &self.distance[robot],
                avoid: None,
                arrival_limit,
            };
            let outcome = search(Planner::Sipp, &problem, workspace);
            self.expansions += outcome.expansions;
            planned += 1;
            match outcome.path {
                Some(path) => {
                    new_cost += (path.len() - 1) as u64;
                    self.paths[robot] = path;
                    self.solved[robot] = true;
                }
                None if !old_solved[k] => {
                    self.paths[robot] = vec![self.starts[robot]];
                    self.solved[robot] = false;
                }
                None => {
                    failed = true;
                    break;
                }
            }
            self.put_in(robot);
        }
        let new_count = members.iter().filter(|&&a| self.solved[a]).count();
        let kept =
            !failed && (new_count > old_count || (new_count == old_count && new_cost <= old_cost));
        if kept {
            self.soc = self.soc - old_cost + new_cost;
            self.solved_count = self.solved_count - old_count + new_count;
            return Attempt::Kept;
        }
        // Undo: first every robot planned so far gives its new path back (the one that failed
        // reserved nothing), then every robot taken out gets its old path back. In this order
        // because a new path may share cells and steps with another robot's old one, and
        // the table can only take back a reservation that nobody else holds.
        for (i, &k) in order.iter().enumerate() {
            if i < planned && !(failed && i == planned - 1) {
                self.take_out(members[k]);
            }
        }
        for (i, &k) in order.iter().enumerate() {
            let robot = members[k];
            self.paths[robot] = old_paths[k].clone();
            self.solved[robot] = old_solved[k];
            if old_solved[k] || i < planned {
                self.put_in(robot);
            }
        }
        if failed {
            Attempt::Failed(planned - 1)
        } else {
            Attempt::Rejected
        }
    }
}
