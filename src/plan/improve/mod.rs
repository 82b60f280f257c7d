//! The improvement step: large-neighbourhood search over a complete plan (MAPF-LNS, Li et al.,
//! IJCAI 2021). Each iteration takes a few robots out of the plan (a neighbourhood, see
//! `neighbourhood`), plans them again one after another in a random order with SIPP around
//! everyone else, and keeps the new paths when the plan is no worse: when it solves more
//! robots, or as many at no higher sum of costs. So the plan only ever gets better, and every
//! plan on the way is collision-free (every new path is planned around all the others).
//!
//! Robots without a path in the first plan (prioritized planning leaves some on dense
//! instances) take part too: one in a neighbourhood is planned first, so that if it finds no
//! path again it stays on its start as before, with everyone else planned around it.
//!
//! Anytime and deterministic: the same plan, settings and seed give the same sequence of
//! plans; `keep_going` (a time limit) only decides where in it the caller stops.
//! Vertex-edge separation only (the reservation table can take back a path only there).

mod neighbourhood;
mod occupancy;
mod replan;

use super::{Instance, Separation, Solution, Workspace};

/// Robots an iteration plans again unless told otherwise. MAPF-LNS uses 8; here the budgets
/// are short (a third of what LaCAM3 takes), and 2 gained most in them: with a third of
/// LaCAM3's time, random-32-32-10 with 400 robots 1.73 × the lower bound against 1.80 with 8,
/// room-32-32-4 with 341 robots 5.22 against 5.60, warehouse-10-20-10-2-1 with 1000 robots
/// 1.85 against 1.92; given seconds, both end alike (random-32-32-10 with 400, 3 s: 1.356
/// and 1.359). An adaptive choice among 2, 4, 8 and 16 did worse than 2 in short budgets.
pub const DEFAULT_NEIGHBOURHOOD: usize = 2;

/// How the improvement step runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ImproveSettings {
    /// Seed of every random choice (neighbourhoods and orders).
    pub seed: u64,
    /// Stop after this many iterations; `None`: only `keep_going` stops it.
    pub iterations: Option<u64>,
    /// How many robots an iteration plans again ([`DEFAULT_NEIGHBOURHOOD`]); one around a
    /// robot without a path takes at least 8.
    pub neighbourhood: usize,
}

impl Default for ImproveSettings {
    fn default() -> Self {
        Self {
            seed: 0,
            iterations: None,
            neighbourhood: DEFAULT_NEIGHBOURHOOD,
        }
    }
}

/// What an improvement run did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ImproveReport {
    pub iterations: u64,
    /// Iterations whose new paths were kept.
    pub accepted: u64,
    /// The first plan's sum of costs and solved robots.
    pub first_soc: u64,
    pub first_solved: usize,
    /// States SIPP expanded in all iterations.
    pub expansions: u64,
}

/// Improves `solution`, a collision-free plan of `instance` in vertex-edge separation (robots
/// without a path stand on their start), until `settings.iterations` or `keep_going()` says
/// stop. Afterwards the plan is still collision-free, solves at least as many robots, and, if
/// it solves as many, costs no more. A seed-separation instance is left as it is.
/// `progress(soc, solved)` hears of every plan kept, so that a caller can time them.
pub fn improve(
    instance: &Instance,
    separation: Separation,
    solution: &mut Solution,
    settings: &ImproveSettings,
    workspace: &mut Workspace,
    keep_going: &mut dyn FnMut() -> bool,
    progress: &mut dyn FnMut(u64, usize),
) -> ImproveReport {
    let mut report = ImproveReport {
        first_soc: solution.soc(),
        first_solved: solution.solved_count(),
        ..ImproveReport::default()
    };
    if separation != Separation::VertexEdge || solution.paths.is_empty() {
        return report;
    }
    let mut lns = replan::Lns::new(instance, solution, settings.seed, workspace);
    while settings.iterations.is_none_or(|n| report.iterations < n) && keep_going() {
        report.iterations += 1;
        match lns.iterate(settings.neighbourhood, workspace) {
            replan::Step::Optimal => break,
            replan::Step::Kept => {
                report.accepted += 1;
                progress(lns.soc(), lns.solved_count());
            }
            replan::Step::Rejected => {}
        }
    }
    report.expansions = lns.expansions;
    lns.write_back(solution);
    report
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::{test_grid, Cell, CellIndex};
    use crate::plan::{check_solution, plan_in_order, PlanSettings, Solution};

    use crate::map::test_task as task;
    use crate::plan::check::assert_valid;

    /// `first` after one iteration of the improvement with `seed` (neighbourhoods of two).
    fn improve_once(
        instance: &Instance<'_>,
        first: &Solution,
        seed: u64,
        workspace: &mut Workspace,
    ) -> Solution {
        let mut solution = first.clone();
        let settings = ImproveSettings {
            seed,
            iterations: Some(1),
            neighbourhood: 2,
        };
        improve(
            instance,
            Separation::VertexEdge,
            &mut solution,
            &settings,
            workspace,
            &mut || true,
            &mut |_, _| {},
        );
        solution
    }

    #[test]
    fn improved_paths_keep_clear_of_scripted_obstacles_and_frozen_cells() {
        let grid = test_grid(&["........", "........", "........", "........"]);
        let tasks = [
            task((0, 0), (7, 3)),
            task((7, 0), (0, 3)),
            task((0, 3), (7, 0)),
            task((3, 0), (4, 3)),
        ];
        // An obstacle sweeping row 1 to the right and row 2 back, and a frozen body.
        let sweep: Vec<CellIndex> = (0..8)
            .map(|x| grid.index(Cell::new(x, 1)))
            .chain((0..8).rev().map(|x| grid.index(Cell::new(x, 2))))
            .collect();
        let obstacles = [sweep.clone()];
        let frozen = [grid.index(Cell::new(5, 3))];
        let instance = Instance {
            grid: &grid,
            tasks: &tasks,
            obstacles: &obstacles,
            frozen: &frozen,
        };
        let mut workspace = Workspace::new();
        let first = plan_in_order(
            &instance,
            &[1, 0, 3, 2],
            &PlanSettings::default(),
            &mut workspace,
        )
        .into_solution(&instance);
        let mut solution = first.clone();
        let settings = ImproveSettings {
            seed: 1,
            iterations: Some(200),
            neighbourhood: 3,
        };
        let report = improve(
            &instance,
            Separation::VertexEdge,
            &mut solution,
            &settings,
            &mut workspace,
            &mut || true,
            &mut |_, _| {},
        );
        assert_eq!(first.solved_count(), 4);
        // The given order is poor here: the improvement does change the plan.
        assert!(
            report.accepted > 0 && solution.soc() < first.soc(),
            "{report:?}"
        );
        // The checker sees the obstacle and the frozen body as two more robots.
        let mut all_tasks = tasks.to_vec();
        all_tasks.push(task((0, 1), (grid.cell(sweep[sweep.len() - 1]).x, 2)));
        all_tasks.push(task((5, 3), (5, 3)));
        let mut paths: Vec<Vec<Cell>> = solution
            .paths
            .iter()
            .map(|p| p.iter().map(|&c| grid.cell(c)).collect())
            .collect();
        paths.push(sweep.iter().map(|&c| grid.cell(c)).collect());
        paths.push(vec![Cell::new(5, 3)]);
        let mut solved = solution.solved.clone();
        solved.extend([true, true]);
        let violations = check_solution(&grid, &all_tasks, &paths, &solved, Separation::VertexEdge);
        assert!(violations.is_empty(), "{violations:?}");
    }

    #[test]
    fn the_first_iteration_goes_to_a_robot_without_a_path() {
        // Robot 0 parks in the corridor's side cell before robot 1 can pass: robot 1 has no
        // path in this order. Six more robots move about the room on the right.
        let grid = test_grid(&[
            ".....@......",
            "@@.@@@......",
            "@@@@@@......",
            "@@@@@@......",
        ]);
        let mut tasks = vec![task((2, 1), (2, 0)), task((0, 0), (4, 0))];
        for k in 0..6 {
            tasks.push(task((6 + k, k % 4), (6 + (k + 3) % 6, (k + 2) % 4)));
        }
        let instance = Instance::new(&grid, &tasks);
        let mut workspace = Workspace::new();
        let order: Vec<usize> = (0..tasks.len()).collect();
        let first = plan_in_order(&instance, &order, &PlanSettings::default(), &mut workspace)
            .into_solution(&instance);
        assert_eq!(first.unsolved(), [1]);
        for seed in 0..16 {
            let solution = improve_once(&instance, &first, seed, &mut workspace);
            assert_eq!(solution.solved_count(), tasks.len(), "seed {seed}");
        }
    }

    #[test]
    fn a_neighbourhood_that_fails_with_the_robot_without_a_path_first_is_tried_again() {
        // Robot 1 waits in the pocket below (1, 0) without a path; robot 0 runs the corridor.
        // Planned first, robot 1 parks on (2, 0) at step 2, before robot 0 can pass it; with
        // robot 0 first, robot 1 follows it out of the pocket.
        let grid = test_grid(&[".....", "@.@@@"]);
        let tasks = [task((0, 0), (4, 0)), task((1, 1), (2, 0))];
        let instance = Instance::new(&grid, &tasks);
        let cell = |x, y| grid.index(Cell::new(x, y));
        let first = Solution {
            paths: vec![(0..5).map(|x| cell(x, 0)).collect(), vec![cell(1, 1)]],
            solved: vec![true, false],
            order: vec![0, 1],
            expansions: 0,
            orders_tried: 1,
        };
        let mut workspace = Workspace::new();
        for seed in 0..8 {
            let solution = improve_once(&instance, &first, seed, &mut workspace);
            assert_eq!(solution.solved_count(), 2, "seed {seed}");
            assert_valid(&grid, &tasks, &solution);
        }
    }
}
