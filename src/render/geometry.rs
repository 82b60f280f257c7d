//! Where things land on the page: the top-down map frame (cell → pixel) and the oblique
//! projection of the space-time figure ((x, y, t) → pixel), plus compact SVG path data.
//!
//! Coordinates in cells are continuous: cell (x, y) spans [x, x+1) × [y, y+1) and has its
//! centre at (x + 0.5, y + 0.5), like the world frame in metres divided by `cell_m`.

use std::fmt::Write as _;

use crate::map::Cell;

/// Cell sizes the map figure chooses between: below the minimum walls blur, above the
/// maximum a tiny maze turns into a poster.
const MIN_CELL_PX: f64 = 4.0;
const MAX_CELL_PX: f64 = 48.0;

/// Placement of a top-down map figure: cell (x, y)'s top-left corner is at
/// `origin_px + (x, y) · cell_px`, y growing downwards as on the map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapFrame {
    pub cell_px: f64,
    pub origin_px: [f64; 2],
    pub width_cells: u32,
    pub height_cells: u32,
}

impl MapFrame {
    /// Fits a `width_cells` × `height_cells` map so that its longer side is about
    /// `target_px`, with cells between 4 and 48 px, its top-left corner at `origin_px`.
    pub fn fit(width_cells: u32, height_cells: u32, target_px: f64, origin_px: [f64; 2]) -> Self {
        let side = f64::from(width_cells.max(height_cells).max(1));
        Self {
            cell_px: (target_px / side).clamp(MIN_CELL_PX, MAX_CELL_PX).floor(),
            origin_px,
            width_cells,
            height_cells,
        }
    }

    /// A point given in cells.
    pub fn point_px(&self, point_cells: [f64; 2]) -> [f64; 2] {
        [
            self.origin_px[0] + point_cells[0] * self.cell_px,
            self.origin_px[1] + point_cells[1] * self.cell_px,
        ]
    }

    pub fn cell_centre_px(&self, cell: Cell) -> [f64; 2] {
        self.point_px([f64::from(cell.x) + 0.5, f64::from(cell.y) + 0.5])
    }

    pub fn cell_corner_px(&self, cell: Cell) -> [f64; 2] {
        self.point_px([f64::from(cell.x), f64::from(cell.y)])
    }

    /// Width and height of the map itself in pixels.
    pub fn size_px(&self) -> [f64; 2] {
        [
            f64::from(self.width_cells) * self.cell_px,
            f64::from(self.height_cells) * self.cell_px,
        ]
    }
}

/// An oblique (cabinet-like) projection for the space-time figure: x runs to the right, the
/// map's rows recede up and to the right (row 0, the top of the map, is at the back), and
/// time rises straight up. Straight up means a robot that waits draws a vertical segment,
/// and parallel lines stay parallel, so the picture can be read like a plot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Oblique {
    /// Pixels per cell along x.
    pub cell_px: f64,
    /// Screen offset per cell of depth (towards the back of the map).
    pub depth_px: [f64; 2],
    /// Pixels per time unit, upwards.
    pub time_px: f64,
    /// Where the front-left floor corner (x = 0, y = height, t = 0) lands.
    pub origin_px: [f64; 2],
    pub width_cells: u32,
    pub height_cells: u32,
    pub horizon: f64,
}

/// Depth is drawn at half scale, 40° above the horizontal: deep enough to separate rows,
/// shallow enough that the time axis stays the dominant direction.
const DEPTH_RATIO: f64 = 0.5;
const DEPTH_ANGLE_DEG: f64 = 40.0;

impl Oblique {
    /// Fits the box [0, width] × [0, height] × [0, horizon] so that the floor is about
    /// `floor_px` wide and the time axis about `time_px_total` tall, with `margin_px` left
    /// free on every side. A horizon of 0 is drawn as 1.
    pub fn fit(
        width_cells: u32,
        height_cells: u32,
        horizon: f64,
        floor_px: f64,
        time_px_total: f64,
        margin_px: [f64; 4],
    ) -> Self {
        let (w, h) = (
            f64::from(width_cells.max(1)),
            f64::from(height_cells.max(1)),
        );
        let angle = DEPTH_ANGLE_DEG.to_radians();
        let depth_unit = [angle.cos() * DEPTH_RATIO, -angle.sin() * DEPTH_RATIO];
        let cell_px = floor_px / (w + h * depth_unit[0]);
        let horizon = if horizon > 0.0 { horizon } else { 1.0 };
        let time_px = time_px_total / horizon;
        let [top, _, _, left] = margin_px;
        let rise = -h * depth_unit[1] * cell_px + horizon * time_px;
        Self {
            cell_px,
            depth_px: [depth_unit[0] * cell_px, depth_unit[1] * cell_px],
            time_px,
            origin_px: [left, top + rise],
            width_cells,
            height_cells,
            horizon,
        }
    }

    /// Projects a floor point in cells (x, y) at time `t` to the page.
    pub fn project(&self, x_cells: f64, y_cells: f64, t: f64) -> [f64; 2] {
        let depth = f64::from(self.height_cells) - y_cells;
        [
            self.origin_px[0] + x_cells * self.cell_px + depth * self.depth_px[0],
            self.origin_px[1] + depth * self.depth_px[1] - t * self.time_px,
        ]
    }

    /// The page size the fitted box needs, margins included.
    pub fn page_px(&self, margin_px: [f64; 4]) -> [f64; 2] {
        let [_, right, bottom, _] = margin_px;
        let back_right = self.project(f64::from(self.width_cells), 0.0, 0.0);
        [back_right[0] + right, self.origin_px[1] + bottom]
    }
}

/// Formats a pixel value with at most two decimals and no trailing zeros: small files, and
/// the same bytes for the same figure.
pub(crate) fn px(value: f64) -> String {
    let mut text = format!("{value:.2}");
    if text.contains('.') {
        while text.ends_with('0') {
            text.pop();
        }
        if text.ends_with('.') {
            text.pop();
        }
    }
    if text == "-0" {
        text = "0".to_string();
    }
    text
}

/// SVG path data built from points: `M` to start a subpath, `L` to continue it.
#[derive(Debug, Default, Clone)]
pub(crate) struct PathData {
    text: String,
}

impl PathData {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn move_to(&mut self, [x, y]: [f64; 2]) {
        if !self.text.is_empty() {
            self.text.push(' ');
        }
        let _ = write!(self.text, "M{} {}", px(x), px(y));
    }

    pub fn line_to(&mut self, [x, y]: [f64; 2]) {
        let _ = write!(self.text, " L{} {}", px(x), px(y));
    }

    /// A closed polygon as one subpath.
    pub fn polygon(&mut self, corners: &[[f64; 2]]) {
        let Some((&first, rest)) = corners.split_first() else {
            return;
        };
        self.move_to(first);
        for &c in rest {
            self.line_to(c);
        }
        self.text.push_str(" Z");
    }

    /// An open polyline as one subpath, dropping points that repeat the previous one.
    pub fn polyline(&mut self, points: &[[f64; 2]]) {
        let mut last: Option<[f64; 2]> = None;
        for &p in points {
            match last {
                None => self.move_to(p),
                Some(l) if l == p => continue,
                Some(_) => self.line_to(p),
            }
            last = Some(p);
        }
    }

    pub fn is_empty(&self) -> bool {
        self.text.is_empty()
    }

    pub fn into_string(self) -> String {
        self.text
    }
}

/// Drops the middle of every run of collinear, evenly continuing points (a robot driving
/// straight, or waiting in the space-time view), keeping the corners. Exact comparison is
/// right here: the points come from integer cells.
pub(crate) fn corners_only(points: &[[f64; 3]]) -> Vec<[f64; 3]> {
    let mut kept: Vec<[f64; 3]> = Vec::with_capacity(points.len());
    for (i, &p) in points.iter().enumerate() {
        if let (Some(prev), Some(next)) = (i.checked_sub(1).map(|j| points[j]), points.get(i + 1)) {
            let a = [p[0] - prev[0], p[1] - prev[1], p[2] - prev[2]];
            let b = [next[0] - p[0], next[1] - p[1], next[2] - p[2]];
            if a == b {
                continue;
            }
        }
        kept.push(p);
    }
    kept
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cell_centres_and_corners_land_on_the_pixel_grid() {
        let frame = MapFrame::fit(10, 5, 200.0, [7.0, 3.0]);
        assert_eq!(frame.cell_px, 20.0);
        assert_eq!(frame.cell_corner_px(Cell::new(0, 0)), [7.0, 3.0]);
        assert_eq!(frame.cell_centre_px(Cell::new(0, 0)), [17.0, 13.0]);
        assert_eq!(frame.cell_centre_px(Cell::new(3, 2)), [77.0, 53.0]);
        assert_eq!(frame.size_px(), [200.0, 100.0]);
    }

    #[test]
    fn cell_size_is_clamped_for_tiny_and_huge_maps() {
        assert_eq!(MapFrame::fit(3, 3, 800.0, [0.0, 0.0]).cell_px, MAX_CELL_PX);
        assert_eq!(
            MapFrame::fit(1000, 10, 800.0, [0.0, 0.0]).cell_px,
            MIN_CELL_PX
        );
    }

    fn oblique() -> Oblique {
        Oblique::fit(10, 8, 20.0, 400.0, 300.0, [10.0, 10.0, 30.0, 40.0])
    }

    #[test]
    fn time_rises_straight_up() {
        let o = oblique();
        let a = o.project(3.5, 2.5, 0.0);
        let b = o.project(3.5, 2.5, 4.0);
        assert!((a[0] - b[0]).abs() < 1e-9, "a wait must be vertical");
        assert!((a[1] - b[1] - 4.0 * o.time_px).abs() < 1e-9);
        assert!((o.time_px - 15.0).abs() < 1e-9);
    }

    #[test]
    fn x_runs_right_and_rows_recede_up_right() {
        let o = oblique();
        let origin = o.project(0.0, 8.0, 0.0);
        assert_eq!(origin, o.origin_px);
        let right = o.project(1.0, 8.0, 0.0);
        assert!((right[0] - origin[0] - o.cell_px).abs() < 1e-9);
        assert!((right[1] - origin[1]).abs() < 1e-9);
        // One row further from the front: up and to the right, never straight up, so a
        // move in y cannot be mistaken for a wait.
        let back = o.project(0.0, 7.0, 0.0);
        assert!(back[0] > origin[0]);
        assert!(back[1] < origin[1]);
    }

    #[test]
    fn fitted_box_stays_inside_the_page_margins() {
        let margin = [10.0, 10.0, 30.0, 40.0];
        let o = oblique();
        let page = o.page_px(margin);
        for x in [0.0, 10.0] {
            for y in [0.0, 8.0] {
                for t in [0.0, 20.0] {
                    let [u, v] = o.project(x, y, t);
                    assert!(u >= margin[3] - 1e-9 && u <= page[0] - margin[1] + 1e-9);
                    assert!(v >= margin[0] - 1e-9 && v <= page[1] - margin[2] + 1e-9);
                }
            }
        }
        let floor_width = o.project(10.0, 0.0, 0.0)[0] - o.project(0.0, 8.0, 0.0)[0];
        assert!((floor_width - 400.0).abs() < 1e-6);
    }

    #[test]
    fn pixel_values_are_short() {
        assert_eq!(px(12.0), "12");
        assert_eq!(px(12.50), "12.5");
        assert_eq!(px(1.0 / 3.0), "0.33");
        assert_eq!(px(-0.001), "0");
    }

    #[test]
    fn straight_runs_collapse_to_their_corners() {
        let pts = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 1.0],
            [2.0, 0.0, 2.0],
            [2.0, 0.0, 3.0],
            [2.0, 0.0, 4.0],
            [2.0, 1.0, 5.0],
        ];
        assert_eq!(
            corners_only(&pts),
            vec![
                [0.0, 0.0, 0.0],
                [2.0, 0.0, 2.0],
                [2.0, 0.0, 4.0],
                [2.0, 1.0, 5.0]
            ]
        );
    }
}
