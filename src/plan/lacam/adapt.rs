//! Adapting an instance to LaCAM: robots whose goal cannot be reached stay on their start as
//! obstacles (as in prioritized planning), which can cut off further goals, and the others are
//! searched around them on a grid where those starts are walls. The search's configurations
//! become per-robot paths that end at each robot's final arrival.

use crate::map::{CellIndex, DistanceCache, Grid, Task, UNREACHABLE};
use crate::plan::Solution;

use super::{lacam, LacamReport, LacamRobot, LacamSettings};

/// LaCAM on a whole instance, as a [`Solution`]: robots whose goal cannot be reached stay on
/// their start as obstacles (as in prioritized planning) and the others are searched around
/// them. `None` when the search finds no solution for those or gives up (the report says
/// which); `order` is given back as the solution's order (LaCAM has none of its own).
pub fn lacam_solution(
    grid: &Grid,
    tasks: &[Task],
    order: &[usize],
    distances: &mut DistanceCache,
    settings: &LacamSettings,
    keep_going: &mut dyn FnMut() -> bool,
) -> (Option<Solution>, LacamReport) {
    let n = tasks.len();
    let starts: Vec<CellIndex> = tasks.iter().map(|t| grid.index(t.start)).collect();
    let goals: Vec<CellIndex> = tasks.iter().map(|t| grid.index(t.goal)).collect();
    // Robots left on their start block cells, which can cut further goals off: repeat until
    // no more robots are cut off.
    let mut stuck = vec![false; n];
    let mut blocked: Option<Grid> = None;
    let mut own_distances = DistanceCache::new();
    loop {
        let (g, cache) = match &blocked {
            None => (grid, &mut *distances),
            Some(g) => (g, &mut own_distances),
        };
        let mut changed = false;
        for a in 0..n {
            if !stuck[a] && cache.get(g, goals[a]).get(starts[a]) == UNREACHABLE {
                stuck[a] = true;
                changed = true;
            }
        }
        if !changed {
            break;
        }
        let mut free: Vec<bool> = (0..grid.len() as CellIndex)
            .map(|c| grid.is_free_index(c))
            .collect();
        for a in (0..n).filter(|&a| stuck[a]) {
            free[starts[a] as usize] = false;
        }
        blocked = Some(Grid::from_free(grid.width(), grid.height(), free));
        own_distances = DistanceCache::new();
    }
    let moving: Vec<usize> = (0..n).filter(|&a| !stuck[a]).collect();
    let robots: Vec<LacamRobot> = moving
        .iter()
        .map(|&a| LacamRobot {
            start: starts[a],
            goal: goals[a],
        })
        .collect();
    let (g, cache) = match &blocked {
        None => (grid, distances),
        Some(g) => (g, &mut own_distances),
    };
    let (configurations, report) = lacam(g, &robots, cache, settings, keep_going);
    let Some(configurations) = configurations else {
        return (None, report);
    };
    let mut paths: Vec<Vec<CellIndex>> = starts.iter().map(|&s| vec![s]).collect();
    for (k, &a) in moving.iter().enumerate() {
        // The path ends at the final arrival: SOC does not count waiting at the goal.
        let last_away = configurations
            .iter()
            .rposition(|c| c[k] != goals[a])
            .map_or(0, |t| t + 1);
        paths[a] = configurations[..=last_away].iter().map(|c| c[k]).collect();
    }
    let solution = Solution {
        paths,
        solved: stuck.iter().map(|s| !s).collect(),
        order: order.to_vec(),
        expansions: report.generated,
        orders_tried: 1,
    };
    (Some(solution), report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::{test_grid, Cell};
    use crate::plan::check::assert_valid;
    use crate::plan::{plan, Instance, PlanSettings, Workspace};

    fn task(start: (u32, u32), goal: (u32, u32)) -> Task {
        Task {
            start: Cell::new(start.0, start.1),
            goal: Cell::new(goal.0, goal.1),
        }
    }

    #[test]
    fn two_robots_that_must_swap_in_a_corridor_have_no_solution() {
        let grid = test_grid(&["...."]);
        assert_eq!(
            solve(&grid, &[task((0, 0), (3, 0)), task((3, 0), (0, 0))], 0),
            None
        );
    }

    fn solve(grid: &Grid, tasks: &[Task], seed: u64) -> Option<Solution> {
        let order: Vec<usize> = (0..tasks.len()).collect();
        let settings = LacamSettings {
            seed,
            ..LacamSettings::default()
        };
        lacam_solution(
            grid,
            tasks,
            &order,
            &mut DistanceCache::new(),
            &settings,
            &mut || true,
        )
        .0
    }

    #[test]
    fn a_robot_parked_in_the_corridor_steps_into_the_pocket() {
        // Robot 1 parks at (4, 0), across robot 2's only way: prioritized planning in this
        // order cannot solve it, LaCAM moves robot 1 aside into the pocket and back.
        let grid = test_grid(&[".......", "@@@.@@@"]);
        let tasks = [task((1, 0), (4, 0)), task((6, 0), (0, 0))];
        let instance = Instance::new(&grid, &tasks);
        let given = plan(
            &instance,
            &PlanSettings::default(),
            &[0, 1],
            &mut Workspace::new(),
            &mut || true,
        );
        assert_eq!(given.solved, [true, false]);
        let solution = solve(&grid, &tasks, 0).expect("solvable");
        assert_eq!(solution.solved, [true, true]);
        assert_valid(&grid, &tasks, &solution);
        assert!(solution.paths[0].contains(&grid.index(Cell::new(3, 1))));
    }

    #[test]
    fn a_robot_with_an_unreachable_goal_stays_as_an_obstacle() {
        // Robot 1's goal is walled in; it stays on (1, 1), which robot 2 must go around.
        let grid = test_grid(&["....@.", "....@.", "......"]);
        let tasks = [task((1, 1), (5, 0)), task((0, 1), (3, 1))];
        let grid = {
            let mut free: Vec<bool> = (0..grid.len() as CellIndex)
                .map(|c| grid.is_free_index(c))
                .collect();
            free[grid.index(Cell::new(5, 2)) as usize] = false;
            Grid::from_free(grid.width(), grid.height(), free)
        };
        let solution = solve(&grid, &tasks, 0).expect("robot 2 can go around");
        assert_eq!(solution.solved, [false, true]);
        assert_eq!(solution.paths[0], [grid.index(Cell::new(1, 1))]);
        assert_valid(&grid, &tasks, &solution);
        assert!(solution.paths[1].len() > 4, "a detour around robot 1");
    }

    #[test]
    fn crossing_robots_in_an_open_room_all_arrive_and_the_same_seed_gives_the_same_paths() {
        let grid = test_grid(&["......", "......", "......", "......"]);
        let tasks: Vec<Task> = (0..6)
            .map(|x| task((x, 0), (5 - x, 3)))
            .chain((0..6).map(|x| task((x, 3), (5 - x, 0))))
            .collect();
        let first = solve(&grid, &tasks, 5).expect("solvable");
        assert!(first.solved.iter().all(|s| *s));
        assert_valid(&grid, &tasks, &first);
        assert_eq!(solve(&grid, &tasks, 5), Some(first));
    }
}
