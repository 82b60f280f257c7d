//! A body's pose in the world frame, angle wrapping, and cell ↔ metre conversions.

use std::f64::consts::{PI, TAU};

use crate::map::Cell;

/// Where a body is and where it points, in the world frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    pub x_m: f64,
    pub y_m: f64,
    /// From +x toward +y, in (-π, π].
    pub heading_rad: f64,
}

impl Pose {
    pub const fn new(x_m: f64, y_m: f64, heading_rad: f64) -> Self {
        Self {
            x_m,
            y_m,
            heading_rad,
        }
    }

    /// A pose at the centre of `cell`, heading along +x.
    pub fn at_cell(cell: Cell, cell_m: f64) -> Self {
        let (x_m, y_m) = cell_centre_m(cell, cell_m);
        Self::new(x_m, y_m, 0.0)
    }

    pub fn position_m(&self) -> (f64, f64) {
        (self.x_m, self.y_m)
    }

    pub fn distance_m(&self, point_m: (f64, f64)) -> f64 {
        (point_m.0 - self.x_m).hypot(point_m.1 - self.y_m)
    }

    /// `[x_m, y_m, heading_rad]`, the layout of a pose in a trace frame.
    pub fn to_array(&self) -> [f64; 3] {
        [self.x_m, self.y_m, self.heading_rad]
    }

    pub fn is_finite(&self) -> bool {
        self.x_m.is_finite() && self.y_m.is_finite() && self.heading_rad.is_finite()
    }
}

/// `angle_rad` brought into (-π, π]. A non-finite angle stays non-finite.
pub fn wrap_angle_rad(angle_rad: f64) -> f64 {
    let wrapped = angle_rad.rem_euclid(TAU);
    if wrapped > PI {
        wrapped - TAU
    } else {
        wrapped
    }
}

/// The centre of `cell` in metres.
pub fn cell_centre_m(cell: Cell, cell_m: f64) -> (f64, f64) {
    (
        (f64::from(cell.x) + 0.5) * cell_m,
        (f64::from(cell.y) + 0.5) * cell_m,
    )
}

/// The cell whose square holds `point_m`, or `None` when the point is left of or above the
/// map's origin (or not finite), where no cell exists. A point on a border belongs to the cell
/// to its right or below.
pub fn cell_containing(point_m: (f64, f64), cell_m: f64) -> Option<Cell> {
    let x = (point_m.0 / cell_m).floor();
    let y = (point_m.1 / cell_m).floor();
    let fits = |v: f64| v.is_finite() && (0.0..=f64::from(u32::MAX)).contains(&v);
    (fits(x) && fits(y)).then(|| Cell::new(x as u32, y as u32))
}

/// The point a robot should hold still on: the centre of the cell it stands in. The runtime
/// aims the tracker here for a robot that has no plan yet, a "no path" record, or must wait.
/// A pose outside the map's first quadrant (never a valid pose) holds where it is.
pub fn hold_point_m(pose: Pose, cell_m: f64) -> (f64, f64) {
    match cell_containing(pose.position_m(), cell_m) {
        Some(cell) => cell_centre_m(cell, cell_m),
        None => pose.position_m(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_keeps_the_half_open_interval() {
        assert_eq!(wrap_angle_rad(PI), PI);
        assert!((wrap_angle_rad(-PI) - PI).abs() < 1e-12);
        assert!((wrap_angle_rad(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle_rad(1.5 * PI) + 0.5 * PI).abs() < 1e-12);
        assert!((wrap_angle_rad(-7.0) - (-7.0 + TAU)).abs() < 1e-12);
        assert_eq!(wrap_angle_rad(0.25), 0.25);
        assert!(wrap_angle_rad(f64::NAN).is_nan());
    }

    #[test]
    fn cell_centres_and_back() {
        assert_eq!(cell_centre_m(Cell::new(2, 1), 0.5), (1.25, 0.75));
        assert_eq!(cell_containing((1.25, 0.75), 0.5), Some(Cell::new(2, 1)));
        assert_eq!(cell_containing((1.0, 0.0), 1.0), Some(Cell::new(1, 0)));
        assert_eq!(cell_containing((-0.1, 0.5), 1.0), None);
        assert_eq!(cell_containing((f64::NAN, 0.5), 1.0), None);
        let pose = Pose::new(3.9, 1.2, 1.0);
        assert_eq!(hold_point_m(pose, 1.0), (3.5, 1.5));
    }
}
