//! Contact geometry: disc against disc, disc against wall cells and the map's edge.

use nalgebra::{Point2, Vector2};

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
pub fn disc_square_distance_m(point_m: Point2<f64>, column: i64, row: i64, cell_m: f64) -> f64 {
    nalgebra::distance(&point_m, &closest_in_square_m(point_m, column, row, cell_m))
}

/// The point of the square of [`disc_square_distance_m`] closest to `point_m`.
fn closest_in_square_m(point_m: Point2<f64>, column: i64, row: i64, cell_m: f64) -> Point2<f64> {
    let top_left_m = Point2::new(column as f64, row as f64) * cell_m;
    let bottom_right_m = top_left_m + Vector2::repeat(cell_m);
    Point2::new(
        point_m.x.clamp(top_left_m.x, bottom_right_m.x),
        point_m.y.clamp(top_left_m.y, bottom_right_m.y),
    )
}

/// The first wall cell or map edge that a disc of `radius_m` at `centre_m` overlaps (closer
/// than its radius, so a disc that only touches a wall is not in contact), scanning the
/// cells under the disc's bounding box row by row; with the closest point of it.
pub(crate) fn wall_contact(
    grid: &Grid,
    centre_m: Point2<f64>,
    radius_m: f64,
    cell_m: f64,
) -> Option<(Contact, Point2<f64>)> {
    let span = |c: f64| {
        (
            ((c - radius_m) / cell_m).floor() as i64,
            ((c + radius_m) / cell_m).floor() as i64,
        )
    };
    let (x0, x1) = span(centre_m.x);
    let (y0, y1) = span(centre_m.y);
    let mut best: Option<(f64, Contact, Point2<f64>)> = None;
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
            let closest_m = closest_in_square_m(centre_m, column, row, cell_m);
            let distance_m = nalgebra::distance(&centre_m, &closest_m);
            if distance_m < radius_m && best.is_none_or(|(d, _, _)| distance_m < d) {
                best = Some((distance_m, contact, closest_m));
            }
        }
    }
    best.map(|(_, contact, point_m)| (contact, point_m))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(x: f64, y: f64) -> Point2<f64> {
        Point2::new(x, y)
    }

    #[test]
    fn distance_to_a_square() {
        assert_eq!(disc_square_distance_m(p(0.5, 0.5), 0, 0, 1.0), 0.0);
        assert!((disc_square_distance_m(p(1.3, 0.5), 0, 0, 1.0) - 0.3).abs() < 1e-12);
        assert!((disc_square_distance_m(p(1.3, 1.4), 0, 0, 1.0) - 0.5).abs() < 1e-12);
        assert!((disc_square_distance_m(p(-0.2, 0.5), 0, 0, 1.0) - 0.2).abs() < 1e-12);
        assert!((disc_square_distance_m(p(1.5, 1.5), 1, 1, 0.5) - 0.5f64.hypot(0.5)).abs() < 1e-12);
    }

    #[test]
    fn walls_and_edges_are_found_but_grazing_is_not_contact() {
        // .@
        // ..
        let grid = Grid::from_free(2, 2, vec![true, false, true, true]);
        assert_eq!(wall_contact(&grid, p(0.5, 0.5), 0.3, 1.0), None);
        assert_eq!(
            wall_contact(&grid, p(0.7, 1.5), 0.3, 1.0),
            None,
            "exactly touching"
        );
        let (c, point) = wall_contact(&grid, p(0.75, 0.5), 0.3, 1.0).unwrap();
        assert_eq!(c, Contact::Wall(Cell::new(1, 0)));
        assert_eq!(point, p(1.0, 0.5));
        // A diagonal graze of the wall's corner: distance √(0.2² + 0.2²) ≈ 0.28 < 0.3.
        let (c, _) = wall_contact(&grid, p(0.8, 1.2), 0.3, 1.0).unwrap();
        assert_eq!(c, Contact::Wall(Cell::new(1, 0)));
        assert_eq!(wall_contact(&grid, p(0.75, 1.25), 0.3, 1.0), None);
        let (c, _) = wall_contact(&grid, p(0.2, 1.5), 0.3, 1.0).unwrap();
        assert_eq!(c, Contact::MapEdge);
        let (c, _) = wall_contact(&grid, p(1.5, 1.9), 0.3, 1.0).unwrap();
        assert_eq!(c, Contact::MapEdge);
    }
}
