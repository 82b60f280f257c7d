//! Contact geometry: disc against disc, disc against wall cells and the map's edge.

use crate::map::{Cell, Grid};

/// What a body touched besides another body.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Contact {
    /// A blocked cell of the map.
    Wall(Cell),
    /// The outside of the map (left of or above it, or past its last column or row).
    MapEdge,
}

/// Distance from `point_m` to the square of side `cell_m` whose top-left corner is at
/// (`column`·cell_m, `row`·cell_m); 0 inside it. Columns and rows may lie off the map.
pub fn disc_square_distance_m(point_m: (f64, f64), column: i64, row: i64, cell_m: f64) -> f64 {
    let left = column as f64 * cell_m;
    let top = row as f64 * cell_m;
    let dx = (left - point_m.0).max(0.0).max(point_m.0 - (left + cell_m));
    let dy = (top - point_m.1).max(0.0).max(point_m.1 - (top + cell_m));
    dx.hypot(dy)
}

/// The first wall cell or map edge that a disc of `radius_m` at `centre_m` overlaps (closer
/// than its radius, so a disc that only touches a wall is not in contact), scanning the
/// cells under the disc's bounding box row by row; with the closest point of it.
pub(crate) fn wall_contact(
    grid: &Grid,
    centre_m: (f64, f64),
    radius_m: f64,
    cell_m: f64,
) -> Option<(Contact, (f64, f64))> {
    let span = |c: f64| {
        (
            ((c - radius_m) / cell_m).floor() as i64,
            ((c + radius_m) / cell_m).floor() as i64,
        )
    };
    let (x0, x1) = span(centre_m.0);
    let (y0, y1) = span(centre_m.1);
    let mut best: Option<(f64, Contact, (f64, f64))> = None;
    for row in y0..=y1 {
        for column in x0..=x1 {
            let contact = if column < 0
                || row < 0
                || column >= i64::from(grid.width())
                || row >= i64::from(grid.height())
            {
                Contact::MapEdge
            } else {
                let cell = Cell::new(column as u32, row as u32);
                if grid.is_free(cell) {
                    continue;
                }
                Contact::Wall(cell)
            };
            let distance_m = disc_square_distance_m(centre_m, column, row, cell_m);
            if distance_m < radius_m && best.is_none_or(|(d, _, _)| distance_m < d) {
                let left = column as f64 * cell_m;
                let top = row as f64 * cell_m;
                let closest_m = (
                    centre_m.0.clamp(left, left + cell_m),
                    centre_m.1.clamp(top, top + cell_m),
                );
                best = Some((distance_m, contact, closest_m));
            }
        }
    }
    best.map(|(_, contact, point_m)| (contact, point_m))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_to_a_square() {
        assert_eq!(disc_square_distance_m((0.5, 0.5), 0, 0, 1.0), 0.0);
        assert!((disc_square_distance_m((1.3, 0.5), 0, 0, 1.0) - 0.3).abs() < 1e-12);
        assert!((disc_square_distance_m((1.3, 1.4), 0, 0, 1.0) - 0.5).abs() < 1e-12);
        assert!((disc_square_distance_m((-0.2, 0.5), 0, 0, 1.0) - 0.2).abs() < 1e-12);
    }

    #[test]
    fn walls_and_edges_are_found_but_grazing_is_not_contact() {
        // .@
        // ..
        let grid = Grid::from_free(2, 2, vec![true, false, true, true]);
        assert_eq!(wall_contact(&grid, (0.5, 0.5), 0.3, 1.0), None);
        assert_eq!(
            wall_contact(&grid, (0.7, 1.5), 0.3, 1.0),
            None,
            "exactly touching"
        );
        let (c, point) = wall_contact(&grid, (0.75, 0.5), 0.3, 1.0).unwrap();
        assert_eq!(c, Contact::Wall(Cell::new(1, 0)));
        assert_eq!(point, (1.0, 0.5));
        // A diagonal graze of the wall's corner: distance √(0.2² + 0.2²) ≈ 0.28 < 0.3.
        let (c, _) = wall_contact(&grid, (0.8, 1.2), 0.3, 1.0).unwrap();
        assert_eq!(c, Contact::Wall(Cell::new(1, 0)));
        assert_eq!(wall_contact(&grid, (0.75, 1.25), 0.3, 1.0), None);
        let (c, _) = wall_contact(&grid, (0.2, 1.5), 0.3, 1.0).unwrap();
        assert_eq!(c, Contact::MapEdge);
        let (c, _) = wall_contact(&grid, (1.5, 1.9), 0.3, 1.0).unwrap();
        assert_eq!(c, Contact::MapEdge);
    }
}
