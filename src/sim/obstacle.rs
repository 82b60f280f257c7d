//! Scripted obstacles: bodies that move cell to cell on a timed list, one step per `step_s`,
//! linearly between cell centres, from sim time 0.

use crate::control::{cell_centre_m, Pose};
use crate::map::{Cell, ScriptedObstacle};

/// One obstacle's cells per step and the heading it shows at each step.
#[derive(Debug, Clone, PartialEq)]
pub struct ObstacleTrack {
    /// The cell at every step; after the last it stays there for ever.
    cells: Vec<Cell>,
    /// The heading while moving from step k to k + 1 (the last move's when it waits).
    headings_rad: Vec<f64>,
}

impl ObstacleTrack {
    /// `None` for an obstacle without waypoints (the scenario parser refuses those).
    pub fn new(obstacle: &ScriptedObstacle) -> Option<Self> {
        Self::from_cells(obstacle.cells_per_step())
    }

    pub fn from_cells(cells: Vec<Cell>) -> Option<Self> {
        if cells.is_empty() {
            return None;
        }
        let mut headings_rad = Vec::with_capacity(cells.len());
        let mut heading_rad = 0.0;
        for k in 0..cells.len() {
            if let Some(next) = cells.get(k + 1) {
                let (dx, dy) = (
                    f64::from(next.x) - f64::from(cells[k].x),
                    f64::from(next.y) - f64::from(cells[k].y),
                );
                if dx != 0.0 || dy != 0.0 {
                    heading_rad = dy.atan2(dx);
                }
            }
            headings_rad.push(heading_rad);
        }
        Some(Self {
            cells,
            headings_rad,
        })
    }

    pub fn cells(&self) -> &[Cell] {
        &self.cells
    }

    /// The obstacle's pose at sim time `time_s` (before 0: its first cell).
    pub fn pose_at(&self, time_s: f64, step_s: f64, cell_m: f64) -> Pose {
        let steps = (time_s / step_s).max(0.0);
        let last = self.cells.len() - 1;
        let k = steps.floor();
        if k >= last as f64 {
            return Pose::from_parts(
                cell_centre_m(self.cells[last], cell_m),
                self.headings_rad[last],
            );
        }
        let k_index = k as usize;
        let fraction = steps - k;
        let from = cell_centre_m(self.cells[k_index], cell_m);
        let to = cell_centre_m(self.cells[k_index + 1], cell_m);
        Pose::from_parts(from + (to - from) * fraction, self.headings_rad[k_index])
    }
}

#[cfg(test)]
mod tests {
    use std::f64::consts::FRAC_PI_2;

    use nalgebra::Point2;

    use super::*;
    use crate::map::Waypoint;

    #[test]
    fn moves_linearly_between_cell_centres_and_stays_at_the_end() {
        let obstacle = ScriptedObstacle {
            waypoints: vec![
                Waypoint {
                    cell: Cell::new(1, 1),
                    step: 1,
                },
                Waypoint {
                    cell: Cell::new(1, 2),
                    step: 2,
                },
            ],
        };
        let track = ObstacleTrack::new(&obstacle).unwrap();
        let at = |t: f64| track.pose_at(t, 2.0, 0.5);
        assert_eq!(at(-1.0).position_m(), Point2::new(0.75, 0.75));
        assert_eq!(
            at(1.9).position_m(),
            Point2::new(0.75, 0.75),
            "waits until step 1"
        );
        let mid = at(3.0);
        assert!((mid.y_m() - 1.0).abs() < 1e-12 && mid.x_m() == 0.75);
        assert!((mid.heading_rad() - FRAC_PI_2).abs() < 1e-12);
        assert_eq!(at(4.0).position_m(), Point2::new(0.75, 1.25));
        assert_eq!(at(100.0).position_m(), Point2::new(0.75, 1.25));
        assert!((at(100.0).heading_rad() - FRAC_PI_2).abs() < 1e-12);
        assert!(ObstacleTrack::from_cells(Vec::new()).is_none());
    }
}
