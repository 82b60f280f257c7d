//! The space-time figure: the map lies on the floor, time rises straight up, and every robot
//! is one curve through (x, y, t), drawn in an oblique projection like the original study's
//! Figure 2. Curves that never meet are robots that never collide; a vertical segment is a
//! robot waiting; after its arrival a robot's goal is a faint dashed post to the top, because
//! it keeps that cell reserved forever.

use svg::node::element::{Group, Path, Rectangle, Text, Title};
use svg::Document;

use crate::map::Cell;

use super::geometry::{corners_only, px, Oblique, PathData};
use super::legend::{self, goal_mark, label_at, start_mark, stuck_mark, STUCK_COLOUR};
use super::map_svg::{FONT, WALL_COLOUR};
use super::palette::{lane_offset_cells, robot_colour, Strokes};
use super::scene::Scene;

const FLOOR_PX: f64 = 560.0;
const TIME_PX: f64 = 440.0;
const LEGEND_GAP_PX: f64 = 24.0;
/// Top, right (without the legend), bottom, left.
const MARGIN_PX: [f64; 4] = [40.0, 16.0, 40.0, 64.0];
/// A driven point is kept once it is this far (pixels) from the last one kept.
const DRIVEN_MIN_STEP_PX: f64 = 1.5;

/// The space-time figure of `scene` as an SVG document.
pub fn render_space_time_svg(scene: &Scene) -> String {
    let grid = &scene.grid;
    let horizon = scene.horizon().max(scene.step);
    let count = scene.robots.len();
    let driven = !scene.frames.is_empty();
    let probe = legend::legend(scene, [0.0, 0.0], driven);
    let margin = [
        MARGIN_PX[0],
        MARGIN_PX[1] + LEGEND_GAP_PX + probe.size_px[0],
        MARGIN_PX[2],
        MARGIN_PX[3],
    ];
    let o = Oblique::fit(
        grid.width(),
        grid.height(),
        horizon,
        FLOOR_PX,
        TIME_PX,
        margin,
    );
    let [page_w, page_h_box] = o.page_px(margin);
    let legend_x = page_w - margin[1] + LEGEND_GAP_PX;
    let legend = legend::legend(scene, [legend_x, MARGIN_PX[0]], driven);
    let page_h = page_h_box.max(MARGIN_PX[0] + legend.size_px[1] + MARGIN_PX[2]);
    // The figure's cell size sets the strokes, as on the map, but never thinner than a
    // hairline.
    let strokes = Strokes::new(count, o.cell_px.max(8.0));

    let mut doc = Document::new()
        .set("width", px(page_w))
        .set("height", px(page_h))
        .set("viewBox", format!("0 0 {} {}", px(page_w), px(page_h)))
        .set("font-family", FONT)
        .set("font-size", 12)
        .add(Title::new(format!("space-time: {}", scene.caption())))
        .add(
            Rectangle::new()
                .set("width", "100%")
                .set("height", "100%")
                .set("fill", "#ffffff"),
        )
        .add(
            Text::new(format!("space-time: {}", scene.caption()))
                .set("class", "caption")
                .set("x", px(MARGIN_PX[3] - 40.0))
                .set("y", 20)
                .set("font-size", 14),
        );
    if let Some(defs) = legend.defs {
        doc = doc.add(defs);
    }
    doc = doc
        .add(floor(scene, &o))
        .add(frame_box(scene, &o))
        .add(time_axis(scene, &o))
        .add(curves(scene, &o, &strokes, horizon));
    if driven {
        doc = doc.add(driven_curves(scene, &o, &strokes));
    }
    doc.add(marks(scene, &o, &strokes, horizon))
        .add(legend.group)
        .to_string()
}

/// The floor at t = 0: the map's outline, its walls as one path of row runs, and a light
/// grid on small maps.
fn floor(scene: &Scene, o: &Oblique) -> Group {
    let grid = &scene.grid;
    let (w, h) = (f64::from(grid.width()), f64::from(grid.height()));
    let corners = |x0: f64, y0: f64, x1: f64, y1: f64| {
        [
            o.project(x0, y0, 0.0),
            o.project(x1, y0, 0.0),
            o.project(x1, y1, 0.0),
            o.project(x0, y1, 0.0),
        ]
    };
    let mut outline = PathData::new();
    outline.polygon(&corners(0.0, 0.0, w, h));
    let mut walls = PathData::new();
    for y in 0..grid.height() {
        let mut x = 0;
        while x < grid.width() {
            if grid.is_free(Cell::new(x, y)) {
                x += 1;
                continue;
            }
            let run_start = x;
            while x < grid.width() && !grid.is_free(Cell::new(x, y)) {
                x += 1;
            }
            walls.polygon(&corners(
                f64::from(run_start),
                f64::from(y),
                f64::from(x),
                f64::from(y + 1),
            ));
        }
    }
    let mut group = Group::new().set("class", "floor").add(
        Path::new()
            .set("class", "floor-outline")
            .set("d", outline.into_string())
            .set("fill", "#f3f3ef")
            .set("stroke", "#888")
            .set("stroke-width", 0.8),
    );
    if o.cell_px >= 12.0 {
        let mut lines = PathData::new();
        for x in 1..grid.width() {
            lines.move_to(o.project(f64::from(x), 0.0, 0.0));
            lines.line_to(o.project(f64::from(x), h, 0.0));
        }
        for y in 1..grid.height() {
            lines.move_to(o.project(0.0, f64::from(y), 0.0));
            lines.line_to(o.project(w, f64::from(y), 0.0));
        }
        group = group.add(
            Path::new()
                .set("class", "grid-lines")
                .set("d", lines.into_string())
                .set("stroke", "#deded8")
                .set("stroke-width", 0.5)
                .set("fill", "none"),
        );
    }
    if !walls.is_empty() {
        group = group.add(
            Path::new()
                .set("class", "walls")
                .set("d", walls.into_string())
                .set("fill", WALL_COLOUR)
                .set("fill-opacity", 0.55),
        );
    }
    group
        .add(label_at(
            {
                let [x, y] = o.project(w / 2.0, h, 0.0);
                [x - 4.0, y + 18.0]
            },
            "x",
        ))
        .add(label_at(
            {
                let [x, y] = o.project(w, h / 2.0, 0.0);
                [x + 8.0, y + 8.0]
            },
            "y",
        ))
}

/// The edges of the space-time box, thin and dashed, so the eye can place a curve's height.
fn frame_box(scene: &Scene, o: &Oblique) -> Path {
    let (w, h) = (
        f64::from(scene.grid.width()),
        f64::from(scene.grid.height()),
    );
    let t = o.horizon;
    let mut d = PathData::new();
    for (x, y) in [(0.0, h), (w, h), (w, 0.0), (0.0, 0.0)] {
        d.move_to(o.project(x, y, 0.0));
        d.line_to(o.project(x, y, t));
    }
    d.polygon(&[
        o.project(0.0, 0.0, t),
        o.project(w, 0.0, t),
        o.project(w, h, t),
        o.project(0.0, h, t),
    ]);
    Path::new()
        .set("class", "box")
        .set("d", d.into_string())
        .set("fill", "none")
        .set("stroke", "#b5b5b5")
        .set("stroke-width", 0.7)
        .set("stroke-dasharray", "4 3")
}

/// A tick spacing of 1, 2 or 5 times a power of ten that gives about `target` ticks.
pub(crate) fn tick_step(span: f64, target: f64) -> f64 {
    let raw = (span / target.max(1.0)).max(f64::MIN_POSITIVE);
    let power = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * power)
        .find(|&s| s >= raw)
        .unwrap_or(10.0 * power)
}

/// The time axis up the front-left edge, with ticks and the unit.
fn time_axis(scene: &Scene, o: &Oblique) -> Group {
    let h = f64::from(scene.grid.height());
    let base = o.project(0.0, h, 0.0);
    let top = o.project(0.0, h, o.horizon);
    let mut d = PathData::new();
    d.move_to(base);
    d.line_to(top);
    let step = match scene.time_unit {
        // Whole steps only: half a step has no meaning in a plan.
        super::TimeUnit::Step => tick_step(o.horizon, 8.0).max(1.0),
        super::TimeUnit::Second => tick_step(o.horizon, 8.0),
    };
    let mut group = Group::new().set("class", "time-axis");
    let mut k = 0.0;
    while k <= o.horizon + 1e-9 {
        let [x, y] = o.project(0.0, h, k);
        d.move_to([x - 5.0, y]);
        d.line_to([x, y]);
        group = group.add(
            Text::new(format_tick(k))
                .set("x", px(x - 8.0))
                .set("y", px(y + 4.0))
                .set("text-anchor", "end"),
        );
        k += step;
    }
    group
        .add(
            Path::new()
                .set("d", d.into_string())
                .set("stroke", "#444")
                .set("stroke-width", 1)
                .set("fill", "none"),
        )
        .add(
            Text::new(format!("t ({})", scene.time_unit.label()))
                .set("x", px(top[0]))
                .set("y", px(top[1] - 10.0))
                .set("text-anchor", "middle"),
        )
}

fn format_tick(value: f64) -> String {
    if (value - value.round()).abs() < 1e-9 {
        format!("{value:.0}")
    } else {
        px(value)
    }
}

/// One `path.curve` per robot through its plan up to its arrival (a robot without a path
/// stands still: its curve is the vertical line above its start), and a dashed `parked` post
/// above each goal from arrival to the horizon.
fn curves(scene: &Scene, o: &Oblique, strokes: &Strokes, horizon: f64) -> Group {
    let count = scene.robots.len();
    let mut curves = Group::new()
        .set("class", "curves")
        .set("fill", "none")
        .set("stroke-linejoin", "round")
        .set("stroke-linecap", "round")
        .set("stroke-width", px(strokes.plan_px));
    let mut parked = Group::new()
        .set("class", "parked-posts")
        .set("fill", "none")
        .set("stroke-width", px((strokes.plan_px * 0.5).max(0.5)))
        .set("stroke-opacity", 0.45)
        .set("stroke-dasharray", "2 3");
    for (index, robot) in scene.robots.iter().enumerate() {
        let colour = robot_colour(index, count);
        let offset = lane_offset_cells(index, count);
        let at = |cell: Cell, t: f64| {
            [
                f64::from(cell.x) + 0.5 + offset,
                f64::from(cell.y) + 0.5 + offset,
                t,
            ]
        };
        let Some(&end_cell) = robot.plan.last() else {
            continue;
        };
        let arrival = robot.arrival_step();
        let mut points: Vec<[f64; 3]> = robot.plan[..=arrival.min(robot.plan.len() - 1)]
            .iter()
            .enumerate()
            .map(|(k, &c)| at(c, k as f64 * scene.step))
            .collect();
        if robot.stuck {
            points.push(at(end_cell, horizon));
        }
        let flat: Vec<[f64; 2]> = corners_only(&points)
            .iter()
            .map(|&[x, y, t]| o.project(x, y, t))
            .collect();
        let mut d = PathData::new();
        d.polyline(&flat);
        if flat.len() == 1 {
            // Already on its goal at t = 0: a zero-length stroke with a round cap is a dot.
            d.line_to(flat[0]);
        }
        let mut curve = Path::new()
            .set("class", "curve")
            .set("data-robot", robot.id)
            .set("stroke", colour.clone())
            .set("d", d.into_string());
        if robot.stuck && count > legend::MAX_LEGEND_ENTRIES {
            // Hundreds of standing robots would wall the figure in; they stay visible but
            // step back behind the moving ones.
            curve = curve.set("stroke-opacity", 0.3);
        }
        curves = curves.add(curve);
        let arrived_t = arrival as f64 * scene.step;
        if !robot.stuck && arrived_t < horizon {
            let [x, y, _] = at(end_cell, 0.0);
            let mut post = PathData::new();
            post.move_to(o.project(x, y, arrived_t));
            post.line_to(o.project(x, y, horizon));
            parked = parked.add(
                Path::new()
                    .set("class", "parked")
                    .set("data-robot", robot.id)
                    .set("stroke", colour)
                    .set("d", post.into_string()),
            );
        }
    }
    Group::new().add(parked).add(curves)
}

/// The bodies' recorded (x, y, t), thin and dashed, to compare with the plan.
fn driven_curves(scene: &Scene, o: &Oblique, strokes: &Strokes) -> Group {
    let count = scene.robots.len();
    let mut group = Group::new()
        .set("class", "driven-paths")
        .set("fill", "none")
        .set("stroke-width", px(strokes.driven_px))
        .set("stroke-dasharray", "3 2");
    for (index, robot) in scene.robots.iter().enumerate() {
        let mut points: Vec<[f64; 2]> = Vec::new();
        for frame in &scene.frames {
            let Some(&[x, y, _]) = frame.poses_cells.get(index) else {
                continue;
            };
            let p = o.project(x, y, frame.t_s);
            match points.last() {
                Some(l) if (p[0] - l[0]).hypot(p[1] - l[1]) < DRIVEN_MIN_STEP_PX => {}
                _ => points.push(p),
            }
        }
        let mut d = PathData::new();
        d.polyline(&points);
        group = group.add(
            Path::new()
                .set("class", "driven")
                .set("data-robot", robot.id)
                .set("stroke", robot_colour(index, count))
                .set("d", d.into_string()),
        );
    }
    group
}

/// Starts on the floor, goals where each robot arrives, "no path" marks on the floor.
fn marks(scene: &Scene, o: &Oblique, strokes: &Strokes, horizon: f64) -> Group {
    let count = scene.robots.len();
    let few = count <= legend::MAX_LEGEND_ENTRIES;
    // Marks sized by the projected cell, smaller for a crowd so they do not hide the curves.
    let mark_px = if few {
        (o.cell_px * 0.3).clamp(3.0, 7.0)
    } else {
        (o.cell_px * 0.18).clamp(1.5, 4.0)
    };
    let mut group = Group::new().set("class", "marks");
    for (index, robot) in scene.robots.iter().enumerate() {
        let colour = robot_colour(index, count);
        let offset = lane_offset_cells(index, count);
        let floor_at = |cell: Cell, t: f64| {
            o.project(
                f64::from(cell.x) + 0.5 + offset,
                f64::from(cell.y) + 0.5 + offset,
                t,
            )
        };
        let start = floor_at(robot.start, 0.0);
        group = group.add(start_mark(start, mark_px, &colour, Some(robot.id)));
        if robot.stuck {
            group = group.add(stuck_mark(start, mark_px * 1.4, robot.id));
        }
        if robot.stuck && few {
            let [x, y] = floor_at(robot.start, horizon);
            group = group.add(
                Text::new("no path")
                    .set("class", "stuck-label")
                    .set("x", px(x))
                    .set("y", px(y - 6.0))
                    .set("text-anchor", "middle")
                    .set("fill", STUCK_COLOUR)
                    .set("font-size", 10),
            );
        } else if let Some(&end) = robot.plan.last() {
            let arrival = robot.arrival_step() as f64 * scene.step;
            group = group.add(goal_mark(
                floor_at(end, arrival),
                mark_px,
                &colour,
                (strokes.plan_px * 0.8).max(0.8),
                Some(robot.id),
            ));
        }
    }
    group
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::scene::tests::small_trace;

    #[test]
    fn one_curve_per_robot_and_a_wait_is_vertical() {
        let scene = Scene::from_trace(&small_trace()).unwrap();
        let svg = render_space_time_svg(&scene);
        assert_eq!(svg.matches("class=\"curve\"").count(), 2);
        assert_eq!(svg.matches("class=\"driven\"").count(), 2);
        assert_eq!(svg.matches("class=\"legend-entry\"").count(), 2);
        assert_eq!(svg.matches("class=\"stuck\" data-robot=\"2\"").count(), 2);
        // Robot 1: (1,1) → (2,1), waits one step on (2,1), → (3,1). Its curve has a corner
        // at the start of the wait and one at its end, with equal x: a vertical segment.
        let d = svg
            .split("class=\"curve\" d=\"")
            .nth(1)
            .and_then(|s| s.split('"').next())
            .unwrap_or_default();
        let points: Vec<(f64, f64)> = d
            .split(['M', 'L'])
            .filter(|s| !s.trim().is_empty())
            .map(|s| {
                let mut it = s.split_whitespace().map(|v| v.parse::<f64>().unwrap());
                (it.next().unwrap(), it.next().unwrap())
            })
            .collect();
        assert_eq!(points.len(), 4, "{d}");
        assert_eq!(points[1].0, points[2].0, "the wait is vertical: {d}");
        assert!(points[2].1 < points[1].1, "time rises upwards");
    }

    #[test]
    fn ticks_are_round_numbers() {
        assert_eq!(tick_step(14.0, 8.0), 2.0);
        assert_eq!(tick_step(100.0, 8.0), 20.0);
        assert_eq!(tick_step(3.0, 8.0), 0.5);
    }
}
