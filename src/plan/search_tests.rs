//! Both single-robot planners on the same tiny hand-made maps, with the exact paths expected.
//! Each case runs SIPP and space-time A* and asserts they agree.

use crate::map::{Cell, CellIndex, DistanceTable, Grid};

use super::{search, Planner, ReservationTable, SearchProblem, Separation, Workspace};

fn grid(rows: &[&str]) -> Grid {
    crate::map::test_grid(rows)
}

fn cells(grid: &Grid, xy: &[(u32, u32)]) -> Vec<CellIndex> {
    xy.iter()
        .map(|&(x, y)| grid.index(Cell::new(x, y)))
        .collect()
}

/// Plans from `start` to `goal` around `higher` with both planners; asserts they agree on the
/// cost and returns SIPP's path as (x, y) pairs.
fn plan_both(
    grid: &Grid,
    separation: Separation,
    higher: &[Vec<(u32, u32)>],
    start: (u32, u32),
    goal: (u32, u32),
) -> Option<Vec<(u32, u32)>> {
    plan_both_by(grid, separation, higher, start, goal, None)
}

/// [`plan_both`] with a latest final arrival.
fn plan_both_by(
    grid: &Grid,
    separation: Separation,
    higher: &[Vec<(u32, u32)>],
    start: (u32, u32),
    goal: (u32, u32),
    arrival_limit: Option<u32>,
) -> Option<Vec<(u32, u32)>> {
    let mut table = ReservationTable::new(grid, separation);
    for p in higher {
        table.reserve_path(&cells(grid, p));
    }
    let goal_index = grid.index(Cell::new(goal.0, goal.1));
    let distance = DistanceTable::new(grid, goal_index);
    let problem = SearchProblem {
        grid,
        table: table.view(),
        start: grid.index(Cell::new(start.0, start.1)),
        goal: goal_index,
        distance: &distance,
        avoid: None,
        arrival_limit,
    };
    let mut workspace = Workspace::new();
    let sipp = search(Planner::Sipp, &problem, &mut workspace).path;
    let astar = search(Planner::Astar, &problem, &mut workspace).path;
    assert_eq!(
        sipp.as_ref().map(Vec::len),
        astar.as_ref().map(Vec::len),
        "SIPP and A* disagree on the cost"
    );
    sipp.map(|p| {
        p.iter()
            .map(|&i| {
                let c = grid.cell(i);
                (c.x, c.y)
            })
            .collect()
    })
}

#[test]
fn free_corridor_is_the_straight_line() {
    let g = grid(&["....."]);
    let path = plan_both(&g, Separation::VertexEdge, &[], (0, 0), (4, 0));
    assert_eq!(path, Some(vec![(0, 0), (1, 0), (2, 0), (3, 0), (4, 0)]));
}

#[test]
fn an_arrival_limit_below_the_best_arrival_finds_nothing() {
    // The higher robot crosses the junction at step 1, so the lower robot arrives at step 3
    // at the earliest (as in the test below).
    let g = grid(&["@.@", "..."]);
    let higher = vec![vec![(0, 1), (1, 1), (2, 1)]];
    let by = |limit| plan_both_by(&g, Separation::VertexEdge, &higher, (1, 0), (0, 1), limit);
    assert_eq!(by(Some(3)).map(|p| p.len() - 1), Some(3));
    assert_eq!(by(Some(2)), None);
    assert_eq!(by(Some(0)), None);
}

#[test]
fn waits_at_a_junction_for_a_higher_robot_to_pass() {
    // The higher robot crosses the junction (1,1) at step 1; the lower robot waits one step.
    let g = grid(&["@.@", "..."]);
    let higher = vec![vec![(0, 1), (1, 1), (2, 1)]];
    let path = plan_both(&g, Separation::VertexEdge, &higher, (1, 0), (0, 1));
    assert_eq!(path, Some(vec![(1, 0), (1, 0), (1, 1), (0, 1)]));
}

#[test]
fn swap_is_forbidden_so_the_lower_robot_ducks_into_the_pocket() {
    // Swapping back through (2,0) would be as short; only the pocket (1,1) avoids the swap.
    let g = grid(&["....", "@.@@"]);
    let higher = vec![vec![(0, 0), (1, 0), (2, 0), (3, 0)]];
    let path = plan_both(&g, Separation::VertexEdge, &higher, (1, 0), (0, 0));
    assert_eq!(path, Some(vec![(1, 0), (1, 1), (1, 0), (0, 0)]));
}

#[test]
fn goal_crossed_later_by_a_higher_robot_is_reached_after_it() {
    // The higher robot passes the lower robot's goal (2,0) at step 2 and parks at (4,0); the
    // swap rule and the wall leave arrival at step 5 as the earliest for good.
    let g = grid(&[".....", "..@.."]);
    let higher = vec![vec![(0, 0), (1, 0), (2, 0), (3, 0), (4, 0)]];
    let path = plan_both(&g, Separation::VertexEdge, &higher, (3, 1), (2, 0)).unwrap();
    assert_eq!(path.len() - 1, 5, "{path:?}");
    assert_eq!(*path.last().unwrap(), (2, 0));
}

#[test]
fn parked_robot_in_a_corridor_means_no_path() {
    let g = grid(&["....."]);
    let higher = vec![vec![(2, 0)]];
    assert_eq!(
        plan_both(&g, Separation::VertexEdge, &higher, (0, 0), (4, 0)),
        None
    );
}

#[test]
fn goal_taken_for_ever_means_no_path_in_bounded_time() {
    // The higher robot parks on the lower robot's goal: the original scheme searched for
    // ever here.
    let g = grid(&["...", "..."]);
    let higher = vec![vec![(0, 0), (1, 0), (2, 0)]];
    assert_eq!(
        plan_both(&g, Separation::VertexEdge, &higher, (0, 1), (2, 0)),
        None
    );
}

#[test]
fn walled_goal_means_no_path() {
    let g = grid(&["..@.", "..@."]);
    assert_eq!(
        plan_both(&g, Separation::VertexEdge, &[], (0, 0), (3, 1)),
        None
    );
}

#[test]
fn seed_separation_makes_a_follower_keep_one_cell_free() {
    let g = grid(&["......"]);
    let higher = vec![vec![(1, 0), (2, 0), (3, 0), (4, 0), (5, 0)]];
    let vertex = plan_both(&g, Separation::VertexEdge, &higher, (0, 0), (3, 0));
    assert_eq!(vertex, Some(vec![(0, 0), (1, 0), (2, 0), (3, 0)]));
    let seed = plan_both(&g, Separation::Seed, &higher, (0, 0), (3, 0));
    assert_eq!(seed, Some(vec![(0, 0), (0, 0), (1, 0), (2, 0), (3, 0)]));
}

#[test]
fn seed_separation_forbids_a_goal_next_to_a_parked_robot() {
    let g = grid(&["......"]);
    let higher = vec![vec![(5, 0)]];
    let vertex = plan_both(&g, Separation::VertexEdge, &higher, (0, 0), (4, 0));
    assert_eq!(vertex.map(|p| p.len() - 1), Some(4));
    assert_eq!(
        plan_both(&g, Separation::Seed, &higher, (0, 0), (4, 0)),
        None
    );
}

/// A higher robot waits in a side pocket, then parks at the mouth of the dead end that holds
/// the goal. Whether the robot gets in first depends on one step; both planners must agree,
/// and SIPP's deadline pruning (which applies to searches this long on a map this small)
/// must not cut the path that exists.
#[test]
fn a_goal_sealed_later_is_reached_only_if_there_is_time() {
    let g = grid(&[".......", "@@@@@.@"]);
    let parks_at = |step: usize| {
        let mut p = vec![(5, 1); step];
        p.push((5, 0));
        p
    };
    let just_in_time = plan_both(&g, Separation::VertexEdge, &[parks_at(6)], (0, 0), (6, 0));
    assert_eq!(
        just_in_time,
        Some(vec![(0, 0), (1, 0), (2, 0), (3, 0), (4, 0), (5, 0), (6, 0)])
    );
    let too_late = plan_both(&g, Separation::VertexEdge, &[parks_at(5)], (0, 0), (6, 0));
    assert_eq!(too_late, None);
}
