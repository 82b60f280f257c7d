//! The solution checker: independent of the planners (it shares no code with the reservation
//! table or the searches), so a planner bug cannot hide behind the same bug in the check.
//!
//! A path is one cell per step from step 0; after its last step the robot stays on its last
//! cell for ever. Unsolved robots take part as what they physically are: bodies that stay
//! where their path leaves them, usually their start.

use std::fmt;

use rustc_hash::FxHashMap;

use crate::map::{Cell, Grid, Task};

use super::Separation;

/// One thing wrong with a solution. Robots are numbered from 1, in task order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Violation {
    WrongPathCount {
        expected: usize,
        found: usize,
    },
    EmptyPath {
        robot: usize,
    },
    WrongStart {
        robot: usize,
        expected: Cell,
        found: Cell,
    },
    MissesGoal {
        robot: usize,
        goal: Cell,
        last: Cell,
    },
    OffMap {
        robot: usize,
        step: usize,
        cell: Cell,
    },
    OnWall {
        robot: usize,
        step: usize,
        cell: Cell,
    },
    Jump {
        robot: usize,
        step: usize,
        from: Cell,
        to: Cell,
    },
    SameCell {
        robots: (usize, usize),
        step: usize,
        cell: Cell,
    },
    Swap {
        robots: (usize, usize),
        step: usize,
        cells: (Cell, Cell),
    },
    TooClose {
        robots: (usize, usize),
        step: usize,
        cells: (Cell, Cell),
    },
}

impl fmt::Display for Violation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use Violation::*;
        match self {
            WrongPathCount { expected, found } => {
                write!(f, "the solution has {found} paths for {expected} robots")
            }
            EmptyPath { robot } => write!(f, "robot {robot} has an empty path"),
            WrongStart { robot, expected, found } => {
                write!(f, "robot {robot} starts at {found} instead of {expected}")
            }
            MissesGoal { robot, goal, last } => {
                write!(f, "robot {robot} ends at {last}, not at its goal {goal}")
            }
            OffMap { robot, step, cell } => {
                write!(f, "robot {robot} is off the map at {cell} at step {step}")
            }
            OnWall { robot, step, cell } => {
                write!(f, "robot {robot} is on a wall at {cell} at step {step}")
            }
            Jump { robot, step, from, to } => write!(
                f,
                "robot {robot} jumps from {from} to {to} between steps {} and {step}",
                step - 1
            ),
            SameCell { robots, step, cell } => write!(
                f,
                "robots {} and {} are both on {cell} at step {step}",
                robots.0, robots.1
            ),
            Swap { robots, step, cells } => write!(
                f,
                "robots {} and {} swap {} and {} between steps {step} and {}",
                robots.0,
                robots.1,
                cells.0,
                cells.1,
                step + 1
            ),
            TooClose { robots, step, cells } => write!(
                f,
                "robots {} and {} are at {} and {}, closer than Manhattan distance 2, at step {step}",
                robots.0, robots.1, cells.0, cells.1
            ),
        }
    }
}

/// Checks `paths` (task order) against the map and tasks. `solved[i]` says whether robot i
/// claims to reach its goal; an unsolved robot only has to stay on free cells. Returns every
/// violation found (conflicts: the first per pair of robots), empty for a valid solution.
pub fn check_solution(
    grid: &Grid,
    tasks: &[Task],
    paths: &[Vec<Cell>],
    solved: &[bool],
    separation: Separation,
) -> Vec<Violation> {
    let mut violations = Vec::new();
    if paths.len() != tasks.len() || solved.len() != tasks.len() {
        violations.push(Violation::WrongPathCount {
            expected: tasks.len(),
            found: paths.len(),
        });
        return violations;
    }
    for (i, (path, task)) in paths.iter().zip(tasks).enumerate() {
        let robot = i + 1;
        let (Some(&first), Some(&last)) = (path.first(), path.last()) else {
            violations.push(Violation::EmptyPath { robot });
            continue;
        };
        if first != task.start {
            violations.push(Violation::WrongStart {
                robot,
                expected: task.start,
                found: first,
            });
        }
        if solved[i] && last != task.goal {
            violations.push(Violation::MissesGoal {
                robot,
                goal: task.goal,
                last,
            });
        }
        for (step, &cell) in path.iter().enumerate() {
            if !grid.contains(cell) {
                violations.push(Violation::OffMap { robot, step, cell });
            } else if !grid.is_free(cell) {
                violations.push(Violation::OnWall { robot, step, cell });
            }
            if step > 0 && path[step - 1].manhattan(cell) > 1 {
                violations.push(Violation::Jump {
                    robot,
                    step,
                    from: path[step - 1],
                    to: cell,
                });
            }
        }
    }
    if violations
        .iter()
        .any(|v| matches!(v, Violation::EmptyPath { .. }))
    {
        return violations;
    }

    let at = |robot: usize, step: usize| {
        let p = &paths[robot];
        p[step.min(p.len() - 1)]
    };
    // After the longest path ends nobody moves, so its last step is the last one to check.
    let horizon = paths.iter().map(Vec::len).max().unwrap_or(1);
    let mut reported: FxHashMap<(usize, usize), ()> = FxHashMap::default();
    let mut report = |violations: &mut Vec<Violation>, a: usize, b: usize, v: Violation| {
        let pair = (a.min(b), a.max(b));
        if reported.insert(pair, ()).is_none() {
            violations.push(v);
        }
    };
    let stationary: Vec<bool> = paths.iter().map(|p| p.iter().all(|&c| c == p[0])).collect();
    let mut occupant: FxHashMap<Cell, usize> = FxHashMap::default();
    for step in 0..horizon {
        occupant.clear();
        for robot in 0..paths.len() {
            let cell = at(robot, step);
            if let Some(&other) = occupant.get(&cell) {
                let v = Violation::SameCell {
                    robots: (other + 1, robot + 1),
                    step,
                    cell,
                };
                report(&mut violations, other, robot, v);
            } else {
                occupant.insert(cell, robot);
            }
        }
        for robot in 0..paths.len() {
            let here = at(robot, step);
            match separation {
                Separation::VertexEdge => {
                    let there = at(robot, step + 1);
                    if there == here {
                        continue;
                    }
                    if let Some(&other) = occupant.get(&there) {
                        if other != robot && at(other, step + 1) == here && robot < other {
                            let v = Violation::Swap {
                                robots: (robot + 1, other + 1),
                                step,
                                cells: (here, there),
                            };
                            report(&mut violations, robot, other, v);
                        }
                    }
                }
                // Seed separation is a margin for motion: two robots that never move (robots
                // left on adjacent starts) cannot close in, so they are no violation.
                Separation::Seed if step > 0 && !stationary[robot] => {
                    let around = [
                        here.y.checked_sub(1).map(|y| Cell::new(here.x, y)),
                        Some(Cell::new(here.x, here.y + 1)),
                        here.x.checked_sub(1).map(|x| Cell::new(x, here.y)),
                        Some(Cell::new(here.x + 1, here.y)),
                    ];
                    for cell in around.into_iter().flatten() {
                        if let Some(&other) = occupant.get(&cell) {
                            if robot < other || stationary[other] {
                                let v = Violation::TooClose {
                                    robots: (robot + 1, other + 1),
                                    step,
                                    cells: (here, cell),
                                };
                                report(&mut violations, robot, other, v);
                            }
                        }
                    }
                }
                Separation::Seed => {}
            }
        }
    }
    violations
}

/// Asserts that the checker finds nothing wrong with `solution` for `tasks` on `grid` (the
/// planner's unit tests check their plans with it, never with the planner that made them).
#[cfg(test)]
pub(crate) fn assert_valid(grid: &Grid, tasks: &[Task], solution: &super::Solution) {
    let paths: Vec<Vec<Cell>> = solution
        .paths
        .iter()
        .map(|p| p.iter().map(|&c| grid.cell(c)).collect())
        .collect();
    let violations = check_solution(
        grid,
        tasks,
        &paths,
        &solution.solved,
        Separation::VertexEdge,
    );
    assert!(violations.is_empty(), "{violations:?}");
}

#[cfg(test)]
mod tests {
    use super::*;

    fn open(w: u32, h: u32) -> Grid {
        Grid::from_free(w, h, vec![true; (w * h) as usize])
    }

    fn c(x: u32, y: u32) -> Cell {
        Cell::new(x, y)
    }

    #[test]
    fn finds_swap_and_vertex_conflicts() {
        let grid = open(3, 1);
        let tasks = [
            Task {
                start: c(0, 0),
                goal: c(1, 0),
            },
            Task {
                start: c(1, 0),
                goal: c(0, 0),
            },
        ];
        let paths = vec![vec![c(0, 0), c(1, 0)], vec![c(1, 0), c(0, 0)]];
        let v = check_solution(&grid, &tasks, &paths, &[true, true], Separation::VertexEdge);
        assert_eq!(
            v,
            vec![Violation::Swap {
                robots: (1, 2),
                step: 0,
                cells: (c(0, 0), c(1, 0))
            }]
        );
        let tasks = [
            Task {
                start: c(0, 0),
                goal: c(1, 0),
            },
            Task {
                start: c(2, 0),
                goal: c(1, 0),
            },
        ];
        let paths = vec![vec![c(0, 0), c(1, 0)], vec![c(2, 0), c(1, 0)]];
        let v = check_solution(&grid, &tasks, &paths, &[true, true], Separation::VertexEdge);
        assert!(matches!(v[0], Violation::SameCell { step: 1, .. }), "{v:?}");
    }

    #[test]
    fn parked_robot_is_hit_after_its_path_ends() {
        let grid = open(3, 1);
        let tasks = [
            Task {
                start: c(1, 0),
                goal: c(1, 0),
            },
            Task {
                start: c(0, 0),
                goal: c(2, 0),
            },
        ];
        let paths = vec![vec![c(1, 0)], vec![c(0, 0), c(0, 0), c(1, 0), c(2, 0)]];
        let v = check_solution(&grid, &tasks, &paths, &[true, true], Separation::VertexEdge);
        assert_eq!(
            v,
            vec![Violation::SameCell {
                robots: (1, 2),
                step: 2,
                cell: c(1, 0)
            }]
        );
    }

    #[test]
    fn seed_separation_rejects_following_closely() {
        let grid = open(4, 1);
        let tasks = [
            Task {
                start: c(1, 0),
                goal: c(3, 0),
            },
            Task {
                start: c(0, 0),
                goal: c(2, 0),
            },
        ];
        let paths = vec![
            vec![c(1, 0), c(2, 0), c(3, 0)],
            vec![c(0, 0), c(1, 0), c(2, 0)],
        ];
        assert!(
            check_solution(&grid, &tasks, &paths, &[true, true], Separation::VertexEdge).is_empty()
        );
        let v = check_solution(&grid, &tasks, &paths, &[true, true], Separation::Seed);
        assert!(matches!(v[0], Violation::TooClose { step: 1, .. }), "{v:?}");
    }

    #[test]
    fn jumps_walls_and_wrong_ends() {
        let grid = Grid::from_free(3, 1, vec![true, false, true]);
        let tasks = [Task {
            start: c(0, 0),
            goal: c(2, 0),
        }];
        let paths = vec![vec![c(0, 0), c(2, 0)]];
        let v = check_solution(&grid, &tasks, &paths, &[true], Separation::VertexEdge);
        assert!(matches!(v[0], Violation::Jump { step: 1, .. }));
        let paths = vec![vec![c(0, 0), c(1, 0)]];
        let v = check_solution(&grid, &tasks, &paths, &[true], Separation::VertexEdge);
        assert!(v.contains(&Violation::OnWall {
            robot: 1,
            step: 1,
            cell: c(1, 0)
        }));
        assert!(v.contains(&Violation::MissesGoal {
            robot: 1,
            goal: c(2, 0),
            last: c(1, 0)
        }));
    }
}
