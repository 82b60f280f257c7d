//! Property tests of the planning core on random small maps: SIPP and space-time A* agree on
//! every robot's cost, every prioritized plan passes the independent checker (both separation
//! rules, with and without RPP, with restarts, in the given and the goal-traffic order, with
//! any number of promotions), and planning is deterministic. LaCAM's plans pass the checker
//! too, and it finds one whenever prioritized planning proves the instance solvable.

use fleet::map::{Cell, DistanceCache, DistanceTable, Grid, Task, UNREACHABLE};
use fleet::plan::{
    check_solution, goal_traffic_order, improve, lacam_solution, plan, plan_robot,
    reservations_for, ImproveSettings, Instance, LacamEnd, LacamSettings, PlanSettings, Planner,
    Round, Separation, Workspace,
};
use proptest::prelude::*;

/// A random grid with distinct free starts and goals for up to `max_agents` robots.
fn instance_strategy(max_agents: usize) -> impl Strategy<Value = (Grid, Vec<Task>)> {
    (3u32..10, 3u32..10, 0u32..35, any::<u64>(), 1..=max_agents).prop_map(
        move |(w, h, wall_percent, seed, agents)| {
            let mut state = seed | 1;
            let mut next = move || {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                state
            };
            let free: Vec<bool> = (0..w * h)
                .map(|_| next() % 100 >= wall_percent as u64)
                .collect();
            let grid = Grid::from_free(w, h, free);
            let mut cells: Vec<Cell> = (0..h)
                .flat_map(|y| (0..w).map(move |x| Cell::new(x, y)))
                .filter(|&c| grid.is_free(c))
                .collect();
            // Shuffle, then take starts from the front and goals from a second shuffle.
            let mut shuffle = |v: &mut Vec<Cell>| {
                for i in (1..v.len()).rev() {
                    let j = (next() % (i as u64 + 1)) as usize;
                    v.swap(i, j);
                }
            };
            shuffle(&mut cells);
            let starts = cells.clone();
            shuffle(&mut cells);
            let n = agents.min(starts.len());
            let tasks = (0..n)
                .map(|i| Task {
                    start: starts[i],
                    goal: cells[i],
                })
                .collect();
            (grid, tasks)
        },
    )
}

fn settings(planner: Planner, separation: Separation, rpp: bool) -> PlanSettings {
    PlanSettings {
        planner,
        separation,
        rpp,
        ..PlanSettings::default()
    }
}

fn run(grid: &Grid, tasks: &[Task], s: &PlanSettings) -> fleet::plan::Solution {
    run_ordered(grid, tasks, s, false)
}

/// Plans in the given order, or in the goal-traffic order.
fn run_ordered(
    grid: &Grid,
    tasks: &[Task],
    s: &PlanSettings,
    by_traffic: bool,
) -> fleet::plan::Solution {
    let instance = Instance::new(grid, tasks);
    let mut workspace = Workspace::new();
    let given: Vec<usize> = (0..tasks.len()).collect();
    let order = if by_traffic {
        goal_traffic_order(grid, tasks, &given, &mut workspace.distances)
    } else {
        given
    };
    plan(&instance, s, &order, &mut workspace, &mut || true)
}

fn cells_of(grid: &Grid, paths: &[Vec<u32>]) -> Vec<Vec<Cell>> {
    paths
        .iter()
        .map(|p| p.iter().map(|&i| grid.cell(i)).collect())
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn sipp_and_astar_agree_on_every_robots_cost(
        (grid, tasks) in instance_strategy(6),
        seed_rule in any::<bool>(),
    ) {
        let separation = if seed_rule { Separation::Seed } else { Separation::VertexEdge };
        let s = settings(Planner::Sipp, separation, false);
        let instance = Instance::new(&grid, &tasks);
        let order: Vec<usize> = (0..tasks.len()).collect();
        let round = Round::first(&order, tasks.len());
        let mut workspace = Workspace::new();
        let mut above: Vec<(usize, Option<Vec<u32>>)> = Vec::new();
        for &robot in &order {
            let table = reservations_for(
                &instance,
                &s,
                &round,
                above.iter().map(|(a, p)| (*a, p.as_deref())),
            );
            let sipp = plan_robot(&instance, &s, &table, None, robot, &mut workspace);
            let astar_settings = settings(Planner::Astar, separation, false);
            let astar = plan_robot(&instance, &astar_settings, &table, None, robot, &mut workspace);
            prop_assert_eq!(
                sipp.path.as_ref().map(Vec::len),
                astar.path.as_ref().map(Vec::len),
                "robot {} of {:?}", robot + 1, tasks
            );
            if let Some(p) = &sipp.path {
                let d = DistanceTable::new(&grid, grid.index(tasks[robot].goal))
                    .get(grid.index(tasks[robot].start));
                prop_assert!(d != UNREACHABLE && p.len() > d as usize);
            }
            above.push((robot, sipp.path));
        }
    }

    #[test]
    fn every_plan_passes_the_checker(
        (grid, tasks) in instance_strategy(8),
        astar in any::<bool>(),
        seed_rule in any::<bool>(),
        rpp in any::<bool>(),
        restarts in 0u32..3,
        promotions in 0u8..4,
        by_traffic in any::<bool>(),
    ) {
        let planner = if astar { Planner::Astar } else { Planner::Sipp };
        let separation = if seed_rule { Separation::Seed } else { Separation::VertexEdge };
        let s = PlanSettings { restarts, seed: 7, promotions, ..settings(planner, separation, rpp) };
        let solution = run_ordered(&grid, &tasks, &s, by_traffic);
        let paths = cells_of(&grid, &solution.paths);
        let violations = check_solution(&grid, &tasks, &paths, &solution.solved, separation);
        prop_assert!(violations.is_empty(), "{:?} on {:?}", violations, tasks);
        for (i, solved) in solution.solved.iter().enumerate() {
            if !solved {
                prop_assert_eq!(&paths[i], &vec![tasks[i].start]);
            }
        }
    }

    #[test]
    fn planning_is_deterministic((grid, tasks) in instance_strategy(8), restarts in 0u32..4) {
        let s = PlanSettings { restarts, seed: 3, ..PlanSettings::default() };
        prop_assert_eq!(run(&grid, &tasks, &s), run(&grid, &tasks, &s));
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn lacam_plans_pass_the_checker_and_exist_whenever_prioritized_planning_solves_all(
        (grid, tasks) in instance_strategy(10),
        seed in 0u64..4,
        guide in any::<bool>(),
    ) {
        let given: Vec<usize> = (0..tasks.len()).collect();
        // A budget, so that instances without a solution (robots that must swap in a
        // corridor) end in milliseconds: LaCAM asks every 256 steps whether to go on (the
        // guide paths once per robot).
        let settings = LacamSettings { seed, guide, ..LacamSettings::default() };
        let search = |budget: u32| {
            let mut asks = 0;
            lacam_solution(
                &grid, &tasks, &given, &mut DistanceCache::new(), &settings,
                &mut || { asks += 1; asks <= budget },
            )
        };
        let (mut lacam, mut report) = search(200);
        prop_assert_eq!(lacam.is_some(), report.end == LacamEnd::Solved);
        let prioritized = run_ordered(
            &grid, &tasks, &PlanSettings { restarts: 2, ..PlanSettings::default() }, false,
        );
        if prioritized.solved.iter().all(|s| *s) {
            prop_assert!(
                report.end != LacamEnd::NoSolution,
                "LaCAM says {:?} has no solution, and it has one", tasks
            );
            // Complete is not quick: over 1.18 million runs of instances drawn like these,
            // the most a solvable one needed was 143 asks, but a rare instance takes far more
            // (the one recorded last in planner_properties.proptest-regressions: three robots
            // whose goals fill a dead-end corridor reach it in the wrong order, and the two
            // that park first must leave it again, 1,100-2,020 asks; LaCAM3 takes 330,000-
            // 490,000 iterations and over 5 s on it). Such an instance gets a hundred times
            // the budget.
            if lacam.is_none() {
                (lacam, report) = search(20_000);
            }
            prop_assert!(
                lacam.is_some(),
                "LaCAM is complete, and {:?} has a solution ({:?})", tasks, report
            );
        }
        if let Some(solution) = lacam {
            let paths = cells_of(&grid, &solution.paths);
            let violations = check_solution(
                &grid, &tasks, &paths, &solution.solved, Separation::VertexEdge,
            );
            prop_assert!(violations.is_empty(), "{:?} on {:?}", violations, tasks);
            for (i, solved) in solution.solved.iter().enumerate() {
                let reachable = DistanceTable::new(&grid, grid.index(tasks[i].goal))
                    .get(grid.index(tasks[i].start)) != UNREACHABLE;
                // Robots whose goal is walled off stay on their start; a robot whose way only
                // such a robot blocks may stay too.
                prop_assert!(*solved || paths[i] == vec![tasks[i].start]);
                prop_assert!(!*solved || reachable);
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// The improvement step, from prioritized plans (which may leave robots on their start)
    /// and from LaCAM's: every plan passes the checker, solves at least as many robots, costs
    /// no more when it solves as many, and the same seed gives the same plan.
    #[test]
    fn improved_plans_pass_the_checker_and_are_never_worse(
        (grid, tasks) in instance_strategy(12),
        seed in 0u64..1000,
        iterations in 1u64..60,
        neighbourhood in 1usize..10,
        from_lacam in any::<bool>(),
    ) {
        let instance = Instance::new(&grid, &tasks);
        let given: Vec<usize> = (0..tasks.len()).collect();
        let first = if from_lacam {
            let mut asks = 0;
            let settings = LacamSettings { seed, ..LacamSettings::default() };
            lacam_solution(
                &grid, &tasks, &given, &mut DistanceCache::new(), &settings,
                &mut || { asks += 1; asks <= 200 },
            )
            .0
        } else {
            None
        };
        let first = first.unwrap_or_else(|| run(&grid, &tasks, &PlanSettings::default()));
        let settings = ImproveSettings { seed, iterations: Some(iterations), neighbourhood };
        let improved = |solution: &mut fleet::plan::Solution, kept: &mut Vec<(usize, u64)>| {
            improve(
                &instance, Separation::VertexEdge, solution, &settings,
                &mut Workspace::new(), &mut || true,
                &mut |soc, solved| kept.push((solved, soc)),
            )
        };
        let mut solution = first.clone();
        let mut kept = vec![(first.solved_count(), first.soc())];
        let report = improved(&mut solution, &mut kept);
        // Every plan kept on the way is no worse than the one before, the last is the result.
        for pair in kept.windows(2) {
            prop_assert!(pair[1].0 > pair[0].0 || (pair[1].0 == pair[0].0 && pair[1].1 <= pair[0].1));
        }
        prop_assert_eq!(kept.last(), Some(&(solution.solved_count(), solution.soc())));
        prop_assert_eq!(kept.len() as u64 - 1, report.accepted);
        let paths = cells_of(&grid, &solution.paths);
        let violations = check_solution(
            &grid, &tasks, &paths, &solution.solved, Separation::VertexEdge,
        );
        prop_assert!(violations.is_empty(), "{:?} on {:?}", violations, tasks);
        prop_assert!(report.iterations <= iterations);
        prop_assert_eq!(report.first_soc, first.soc());
        prop_assert!(solution.solved_count() >= first.solved_count());
        if solution.solved_count() == first.solved_count() {
            prop_assert!(solution.soc() <= first.soc(), "{} > {}", solution.soc(), first.soc());
        }
        for (i, solved) in solution.solved.iter().enumerate() {
            if !solved {
                prop_assert_eq!(&paths[i], &vec![tasks[i].start]);
            }
        }
        let mut again = first.clone();
        improved(&mut again, &mut Vec::new());
        prop_assert_eq!(again, solution);
    }
}
