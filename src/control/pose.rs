//! A body's pose in the world frame, angle wrapping, and cell ↔ metre conversions.

use std::f64::consts::{PI, TAU};

use nalgebra::{Isometry2, Point2, Vector2};

use crate::map::Cell;

/// Where a body is and where it points: the body's frame (x forward, y to its right on the
/// page) placed in the world frame. Positions are [`Point2`]s and displacements and
/// velocities [`Vector2`]s, so a point cannot be added to a point or used as a velocity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    pub in_world: Isometry2<f64>,
}

impl Default for Pose {
    /// At the world's origin, heading along +x.
    fn default() -> Self {
        Self {
            in_world: Isometry2::identity(),
        }
    }
}

impl Pose {
    /// The pose at (`x_m`, `y_m`) in the world frame (x right, y down), heading `heading_rad`
    /// from +x toward +y.
    pub fn new(x_m: f64, y_m: f64, heading_rad: f64) -> Self {
        Self::from_parts(Point2::new(x_m, y_m), heading_rad)
    }

    /// The pose at `position_m`, heading `heading_rad`.
    pub fn from_parts(position_m: Point2<f64>, heading_rad: f64) -> Self {
        Self {
            in_world: Isometry2::new(position_m.coords, heading_rad),
        }
    }

    /// A pose at the centre of `cell`, heading along +x.
    pub fn at_cell(cell: Cell, cell_m: f64) -> Self {
        Self::from_parts(cell_centre_m(cell, cell_m), 0.0)
    }

    /// The body's centre in the world frame.
    pub fn position_m(&self) -> Point2<f64> {
        self.in_world.translation.vector.into()
    }

    /// The centre's x (metres, to the right).
    pub fn x_m(&self) -> f64 {
        self.in_world.translation.x
    }

    /// The centre's y (metres, down).
    pub fn y_m(&self) -> f64 {
        self.in_world.translation.y
    }

    /// From +x toward +y, in (-π, π].
    pub fn heading_rad(&self) -> f64 {
        wrap_angle_rad(self.in_world.rotation.angle())
    }

    /// The unit vector the body points along.
    pub fn forward(&self) -> Vector2<f64> {
        self.in_world.rotation * Vector2::x()
    }

    /// The distance from the body's centre to `point_m`.
    pub fn distance_m(&self, point_m: Point2<f64>) -> f64 {
        nalgebra::distance(&self.position_m(), &point_m)
    }

    /// `point_m` in the body's frame: x ahead of the body, y to its turning side (+y of the
    /// world when it heads along +x). Its bearing `atan2(y, x)` is the heading error toward
    /// the point.
    pub fn to_body(&self, point_m: Point2<f64>) -> Point2<f64> {
        self.in_world.inverse_transform_point(&point_m)
    }

    /// `[x_m, y_m, heading_rad]`, the layout of a pose in a trace frame.
    pub fn to_array(&self) -> [f64; 3] {
        [self.x_m(), self.y_m(), self.heading_rad()]
    }

    /// No coordinate or angle is NaN or infinite.
    pub fn is_finite(&self) -> bool {
        let t = &self.in_world.translation;
        let r = &self.in_world.rotation;
        t.x.is_finite() && t.y.is_finite() && r.re.is_finite() && r.im.is_finite()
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
pub fn cell_centre_m(cell: Cell, cell_m: f64) -> Point2<f64> {
    Point2::new(
        (f64::from(cell.x) + 0.5) * cell_m,
        (f64::from(cell.y) + 0.5) * cell_m,
    )
}

/// How near a cell's centre a body must be to stand on the cell, in cells.
pub const STANDS_ON_FRACTION: f64 = 0.25;

/// Whether a body centred at `position_m` stands on `cell`: within
/// [`STANDS_ON_FRACTION`] of a cell of its centre. What "arrived" means to the simulator and
/// the supervisor alike, whatever any message says.
pub fn stands_on(position_m: Point2<f64>, cell: Cell, cell_m: f64) -> bool {
    nalgebra::distance(&position_m, &cell_centre_m(cell, cell_m)) <= STANDS_ON_FRACTION * cell_m
}

/// The cell whose square holds `point_m`, or `None` when the point is left of or above the
/// map's origin (or not finite), where no cell exists. A point on a border belongs to the cell
/// to its right or below.
pub fn cell_containing(point_m: Point2<f64>, cell_m: f64) -> Option<Cell> {
    let x = (point_m.x / cell_m).floor();
    let y = (point_m.y / cell_m).floor();
    let fits = |v: f64| v.is_finite() && (0.0..=f64::from(u32::MAX)).contains(&v);
    (fits(x) && fits(y)).then(|| Cell::new(x as u32, y as u32))
}

/// The point a robot should hold still on: the centre of the cell it stands in. The runtime
/// aims the tracker here for a robot that has no plan yet, a "no path" record, or must wait.
/// A pose outside the map's first quadrant (never a valid pose) holds where it is.
pub fn hold_point_m(pose: Pose, cell_m: f64) -> Point2<f64> {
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
        let p = Point2::new;
        assert_eq!(cell_centre_m(Cell::new(2, 1), 0.5), p(1.25, 0.75));
        assert_eq!(cell_containing(p(1.25, 0.75), 0.5), Some(Cell::new(2, 1)));
        assert_eq!(cell_containing(p(1.0, 0.0), 1.0), Some(Cell::new(1, 0)));
        assert_eq!(cell_containing(p(-0.1, 0.5), 1.0), None);
        assert_eq!(cell_containing(p(f64::NAN, 0.5), 1.0), None);
        let pose = Pose::new(3.9, 1.2, 1.0);
        assert_eq!(hold_point_m(pose, 1.0), p(3.5, 1.5));
    }

    #[test]
    fn a_pose_keeps_its_heading_in_the_half_open_interval_and_sees_points_in_its_frame() {
        assert!((Pose::new(0.0, 0.0, -PI).heading_rad() - PI).abs() < 1e-12);
        assert!((Pose::new(0.0, 0.0, 3.0 * PI / 2.0).heading_rad() + PI / 2.0).abs() < 1e-12);
        // Heading down the page (+y): a point below is straight ahead, one to the right of
        // the page is on the body's left (-y in its frame).
        let pose = Pose::new(1.0, 1.0, PI / 2.0);
        let ahead = pose.to_body(Point2::new(1.0, 3.0));
        assert!((ahead - Point2::new(2.0, 0.0)).norm() < 1e-12, "{ahead}");
        let side = pose.to_body(Point2::new(2.0, 1.0));
        assert!((side - Point2::new(0.0, -1.0)).norm() < 1e-12, "{side}");
        assert!((pose.forward() - Vector2::new(0.0, 1.0)).norm() < 1e-12);
        assert_eq!(pose.distance_m(Point2::new(4.0, 5.0)), 5.0);
        assert!(!Pose::new(f64::NAN, 0.0, 0.0).is_finite());
        assert!(!Pose::new(0.0, 0.0, f64::INFINITY).is_finite());
    }
}
