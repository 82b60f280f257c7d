//! Where a body stands on the grid: the cells a frozen body blocks, and the cell under it.

use crate::control::Pose;
use crate::map::{Cell, CellIndex, Grid};

/// The cells a body covers: every free cell within its radius (and a small margin) of its
/// centre. A frozen body blocks these for every later plan.
pub fn body_cells(grid: &Grid, pose: Pose, radius_m: f64, cell_m: f64) -> Vec<CellIndex> {
    let reach_m = radius_m + 0.05 * cell_m;
    let cx = (pose.x_m() / cell_m).floor() as i64;
    let cy = (pose.y_m() / cell_m).floor() as i64;
    let mut cells = Vec::new();
    for y in cy - 1..=cy + 1 {
        for x in cx - 1..=cx + 1 {
            if x < 0 || y < 0 || x >= grid.width() as i64 || y >= grid.height() as i64 {
                continue;
            }
            let cell = Cell::new(x as u32, y as u32);
            if !grid.is_free(cell) {
                continue;
            }
            let (x0, y0) = (x as f64 * cell_m, y as f64 * cell_m);
            let nx = pose.x_m().clamp(x0, x0 + cell_m);
            let ny = pose.y_m().clamp(y0, y0 + cell_m);
            let inside = x == cx && y == cy;
            if inside || (pose.x_m() - nx).hypot(pose.y_m() - ny) < reach_m {
                cells.push(grid.index(cell));
            }
        }
    }
    cells
}

/// The cell whose square holds a body's centre, if it is a free cell of the map.
pub fn cell_under(grid: &Grid, pose: Pose, cell_m: f64) -> Option<CellIndex> {
    let (x, y) = ((pose.x_m() / cell_m).floor(), (pose.y_m() / cell_m).floor());
    if !(x >= 0.0 && y >= 0.0 && x < grid.width() as f64 && y < grid.height() as f64) {
        return None;
    }
    let cell = Cell::new(x as u32, y as u32);
    grid.is_free(cell).then(|| grid.index(cell))
}

/// Scripted obstacles from absolute step `offset` on (each stays on its last cell after its
/// script ends).
pub fn obstacles_from(obstacles: &[Vec<CellIndex>], offset: usize) -> Vec<Vec<CellIndex>> {
    obstacles
        .iter()
        .map(|o| match o.get(offset..) {
            Some(rest) if !rest.is_empty() => rest.to_vec(),
            _ => o.last().map(|&c| vec![c]).unwrap_or_default(),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frozen_body_blocks_the_cells_it_overlaps() {
        let grid = crate::map::test_grid(&["....", "....", "...."]);
        let centre = Pose::new(1.5, 1.5, 0.0);
        assert_eq!(
            body_cells(&grid, centre, 0.3, 1.0),
            vec![grid.index(Cell::new(1, 1))]
        );
        // Halfway between (1, 1) and (2, 1): both cells, nothing above or below.
        let between = Pose::new(2.0, 1.5, 0.0);
        let mut cells = body_cells(&grid, between, 0.3, 1.0);
        cells.sort_unstable();
        assert_eq!(
            cells,
            vec![grid.index(Cell::new(1, 1)), grid.index(Cell::new(2, 1))]
        );
        assert_eq!(
            cell_under(&grid, between, 1.0),
            Some(grid.index(Cell::new(2, 1)))
        );
        assert_eq!(cell_under(&grid, Pose::new(-0.5, 0.5, 0.0), 1.0), None);
        assert_eq!(cell_under(&grid, Pose::new(f64::NAN, 0.5, 0.0), 1.0), None);
    }

    #[test]
    fn a_script_that_has_ended_keeps_its_obstacle_on_its_last_cell() {
        let scripts = vec![vec![1, 2, 3], vec![7]];
        assert_eq!(obstacles_from(&scripts, 1), vec![vec![2, 3], vec![7]]);
        assert_eq!(obstacles_from(&scripts, 9), vec![vec![3], vec![7]]);
    }
}
