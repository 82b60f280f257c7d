//! Colours and line widths: one colour per robot, and strokes that thin out as robots grow
//! many, so 3 robots read boldly and 400 do not merge into one smear.

/// Hues run from red (robot 1) through green and blue to violet (robot N) and stop short of
/// wrapping back to red, so the colour bar of a large fleet reads one way.
const HUE_SPAN_DEG: f64 = 300.0;

/// Above this many robots, paths share the cell centre line; at or below it, each robot gets
/// its own lane inside a cell so that two paths along one corridor stay apart.
pub const MAX_LANED_ROBOTS: usize = 8;

/// Robot `index` (0-based) of `count`, as `#rrggbb`.
pub fn robot_colour(index: usize, count: usize) -> String {
    let [r, g, b] = robot_rgb(index, count);
    format!("#{r:02x}{g:02x}{b:02x}")
}

/// [`robot_colour`] as red, green and blue bytes, for formats that take numbers (MCAP).
pub fn robot_rgb(index: usize, count: usize) -> [u8; 3] {
    let hue = HUE_SPAN_DEG * index as f64 / count.max(1) as f64;
    hsl_to_rgb(hue, 0.75, 0.42)
}

/// The hue for a point of the colour bar at `fraction` (0 = robot 1, 1 = robot N), as hex.
pub(crate) fn colour_bar_stop(fraction: f64) -> String {
    let [r, g, b] = hsl_to_rgb(HUE_SPAN_DEG * fraction.clamp(0.0, 1.0), 0.75, 0.42);
    format!("#{r:02x}{g:02x}{b:02x}")
}

fn hsl_to_rgb(hue_deg: f64, saturation: f64, lightness: f64) -> [u8; 3] {
    let chroma = (1.0 - (2.0 * lightness - 1.0).abs()) * saturation;
    let h = hue_deg.rem_euclid(360.0) / 60.0;
    let x = chroma * (1.0 - (h % 2.0 - 1.0).abs());
    let (r, g, b) = match h as u32 {
        0 => (chroma, x, 0.0),
        1 => (x, chroma, 0.0),
        2 => (0.0, chroma, x),
        3 => (0.0, x, chroma),
        4 => (x, 0.0, chroma),
        _ => (chroma, 0.0, x),
    };
    let m = lightness - chroma / 2.0;
    let byte = |v: f64| ((v + m) * 255.0).round().clamp(0.0, 255.0) as u8;
    [byte(r), byte(g), byte(b)]
}

/// Stroke widths and mark sizes in pixels for `robots` robots on cells of `cell_px`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Strokes {
    pub plan_px: f64,
    pub driven_px: f64,
    /// Radius of the start disc.
    pub start_px: f64,
    /// Half the side of the goal square.
    pub goal_px: f64,
}

impl Strokes {
    pub fn new(robots: usize, cell_px: f64) -> Self {
        let fraction = if robots <= MAX_LANED_ROBOTS {
            0.12
        } else {
            (0.12 * (MAX_LANED_ROBOTS as f64 / robots as f64).sqrt()).max(0.04)
        };
        let plan_px = (fraction * cell_px).max(0.6);
        let mark = if robots <= 40 { 0.26 } else { 0.2 };
        Self {
            plan_px,
            driven_px: (plan_px * 0.55).max(0.5),
            start_px: mark * cell_px,
            goal_px: mark * cell_px,
        }
    }
}

/// Where robot `index` of `count` runs inside a cell, as an offset from the centre in cells
/// (0 for large fleets).
pub fn lane_offset_cells(index: usize, count: usize) -> f64 {
    if count <= 1 || count > MAX_LANED_ROBOTS {
        return 0.0;
    }
    let spacing = 0.5 / count as f64;
    (index as f64 - (count - 1) as f64 / 2.0) * spacing
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colours_are_distinct_hex_and_start_at_red() {
        assert_eq!(robot_colour(0, 3), "#bb1b1b");
        let colours: Vec<String> = (0..400).map(|i| robot_colour(i, 400)).collect();
        assert!(colours.iter().all(|c| c.len() == 7 && c.starts_with('#')));
        let few: std::collections::BTreeSet<String> =
            (0..12).map(|i| robot_colour(i, 12)).collect();
        assert_eq!(few.len(), 12);
    }

    #[test]
    fn strokes_thin_out_with_many_robots() {
        let few = Strokes::new(3, 40.0);
        let many = Strokes::new(400, 40.0);
        assert!(many.plan_px < few.plan_px / 2.0);
        assert!(many.plan_px >= 0.6);
        assert!(many.driven_px < many.plan_px + 1e-9);
    }

    #[test]
    fn lanes_are_symmetric_and_vanish_for_big_fleets() {
        assert_eq!(lane_offset_cells(1, 3), 0.0);
        assert!((lane_offset_cells(0, 3) + lane_offset_cells(2, 3)).abs() < 1e-12);
        assert_eq!(lane_offset_cells(5, 100), 0.0);
    }
}
