//! Scripted obstacles: timed lists of cells, their timelines one cell per step, and the
//! checks a list must pass.

use crate::map::{Cell, Grid};

use super::error::ObstacleError;

/// A cell that a scripted obstacle reaches at a plan step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Waypoint {
    pub cell: Cell,
    pub step: u32,
}

/// A moving obstacle that follows a timed list of cells: it waits at each waypoint until the
/// step of the next, moves one cell in that step, and stays at the last one for ever.
/// Consecutive waypoints are 4-adjacent (or equal) with increasing steps.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ScriptedObstacle {
    pub waypoints: Vec<Waypoint>,
}

impl ScriptedObstacle {
    /// The obstacle's cell at every step from 0 to its last waypoint. Before its first
    /// waypoint's step it stands on the first waypoint.
    pub fn cells_per_step(&self) -> Vec<Cell> {
        let mut cells = Vec::new();
        let mut iter = self.waypoints.iter();
        let Some(first) = iter.next() else {
            return cells;
        };
        cells.resize(first.step as usize + 1, first.cell);
        let mut previous = first;
        for w in iter {
            cells.resize(w.step as usize, previous.cell);
            cells.push(w.cell);
            previous = w;
        }
        cells
    }

    /// The length of [`ScriptedObstacle::cells_per_step`].
    pub fn timeline_len(&self) -> u64 {
        self.waypoints.last().map_or(0, |w| u64::from(w.step) + 1)
    }
}

/// How many steps the obstacles' timelines may add up to. [`ScriptedObstacle::cells_per_step`]
/// holds one cell per step up to the last waypoint, and the planner and every robot process
/// build that for each obstacle, so without a bound a ten-byte waypoint like `[1, 1,
/// 4000000000]` would ask for tens of gigabytes.
pub const MAX_OBSTACLE_STEPS: u64 = 1 << 20;

/// Checks one obstacle's `[x, y, step]` waypoints as written; `steps_before` is the timeline
/// length of the obstacles before it, which counts against [`MAX_OBSTACLE_STEPS`].
pub(super) fn check_obstacle(
    grid: &Grid,
    written: &[[i64; 3]],
    steps_before: u64,
) -> Result<ScriptedObstacle, ObstacleError> {
    let mut waypoints: Vec<Waypoint> = Vec::new();
    for &[x, y, step] in written {
        let in_range = |v: i64| (0..=i64::from(u32::MAX)).contains(&v);
        if !(in_range(x) && in_range(y) && in_range(step)) {
            return Err(ObstacleError::OutOfRange { x, y, step });
        }
        let w = Waypoint {
            cell: Cell::new(x as u32, y as u32),
            step: step as u32,
        };
        if !grid.is_free(w.cell) {
            return Err(ObstacleError::NotFree { cell: w.cell });
        }
        if let Some(p) = waypoints.last() {
            if w.step <= p.step || p.cell.manhattan(w.cell) > 1 {
                return Err(ObstacleError::DoesNotFollow {
                    cell: w.cell,
                    step: w.step,
                    previous: p.cell,
                    previous_step: p.step,
                });
            }
        }
        if steps_before + u64::from(w.step) + 1 > MAX_OBSTACLE_STEPS {
            return Err(ObstacleError::TooLate {
                cell: w.cell,
                step: w.step,
            });
        }
        waypoints.push(w);
    }
    if waypoints.is_empty() {
        return Err(ObstacleError::NoWaypoints);
    }
    Ok(ScriptedObstacle { waypoints })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::test_grid;

    #[test]
    fn obstacle_cells_wait_then_move() {
        let o = ScriptedObstacle {
            waypoints: vec![
                Waypoint {
                    cell: Cell::new(1, 1),
                    step: 1,
                },
                Waypoint {
                    cell: Cell::new(2, 1),
                    step: 3,
                },
            ],
        };
        let c = o.cells_per_step();
        assert_eq!(
            c,
            vec![
                Cell::new(1, 1),
                Cell::new(1, 1),
                Cell::new(1, 1),
                Cell::new(2, 1)
            ]
        );
        assert_eq!(o.timeline_len(), 4);
    }

    #[test]
    fn waypoints_must_be_free_neighbours_in_time_order() {
        let grid = test_grid(&["...", ".@."]);
        assert!(check_obstacle(&grid, &[[0, 0, 0], [1, 0, 2]], 0).is_ok());
        assert_eq!(
            check_obstacle(&grid, &[[1, 1, 0]], 0),
            Err(ObstacleError::NotFree {
                cell: Cell::new(1, 1)
            })
        );
        assert!(matches!(
            check_obstacle(&grid, &[[0, 0, 3], [1, 0, 3]], 0),
            Err(ObstacleError::DoesNotFollow { step: 3, .. })
        ));
        assert!(matches!(
            check_obstacle(&grid, &[[0, 0, 0], [2, 0, 1]], 0),
            Err(ObstacleError::DoesNotFollow { .. })
        ));
        assert_eq!(
            check_obstacle(&grid, &[[0, -1, 0]], 0),
            Err(ObstacleError::OutOfRange {
                x: 0,
                y: -1,
                step: 0
            })
        );
        assert_eq!(
            check_obstacle(&grid, &[], 0),
            Err(ObstacleError::NoWaypoints)
        );
        assert!(matches!(
            check_obstacle(&grid, &[[0, 0, 9]], MAX_OBSTACLE_STEPS - 9),
            Err(ObstacleError::TooLate { step: 9, .. })
        ));
    }
}
