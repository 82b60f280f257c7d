//! The map figure: walls and free cells from above, every robot's start, goal and planned
//! path in its own colour, from a trace also the path its body drove, and a "no path" mark
//! on every robot that could not plan.
//!
//! SVG is written through the `svg` crate: it has no dependencies, builds the element tree
//! and escapes text, which is all a figure needs; path data is formatted here
//! ([`PathData`]) with two decimals so that a 400-robot figure stays small.

use svg::node::element::{Group, Path, Rectangle, Text, Title};
use svg::Document;

use crate::map::Cell;

use super::geometry::{px, MapFrame, PathData};
use super::legend::{self, goal_mark, start_mark, stuck_mark};
use super::palette::{lane_offset_cells, robot_colour, Strokes};
use super::scene::Scene;

const MARGIN_PX: f64 = 12.0;
const TITLE_PX: f64 = 24.0;
const MAP_TARGET_PX: f64 = 640.0;
const LEGEND_GAP_PX: f64 = 16.0;
/// Grid lines only where cells are big enough for them not to grey the map out.
const MIN_GRID_LINE_CELL_PX: f64 = 10.0;
/// Robot numbers inside the start discs only for a few robots on cells large enough to
/// hold them legibly.
const MIN_NUMBERED_CELL_PX: f64 = 20.0;

pub(crate) const WALL_COLOUR: &str = "#3b3b3b";
pub(crate) const FONT: &str = "DejaVu Sans, Liberation Sans, Arial, Helvetica, sans-serif";

/// The map figure of `scene` as an SVG document.
pub fn render_map_svg(scene: &Scene) -> String {
    let grid = &scene.grid;
    let frame = MapFrame::fit(
        grid.width(),
        grid.height(),
        MAP_TARGET_PX,
        [MARGIN_PX, MARGIN_PX + TITLE_PX],
    );
    let [map_w, map_h] = frame.size_px();
    let count = scene.robots.len();
    let strokes = Strokes::new(count, frame.cell_px);
    let driven = scene.robots.iter().any(|r| !r.driven_cells.is_empty());
    let legend = legend::legend(
        scene,
        [MARGIN_PX + map_w + LEGEND_GAP_PX, MARGIN_PX + TITLE_PX],
        driven,
    );
    let width = MARGIN_PX + map_w + LEGEND_GAP_PX + legend.size_px[0] + MARGIN_PX;
    let height = MARGIN_PX + TITLE_PX + map_h.max(legend.size_px[1]) + MARGIN_PX;

    let mut doc = Document::new()
        .set("width", px(width))
        .set("height", px(height))
        .set("viewBox", format!("0 0 {} {}", px(width), px(height)))
        .set("font-family", FONT)
        .set("font-size", 12)
        .add(Title::new(scene.caption()))
        .add(
            Rectangle::new()
                .set("width", "100%")
                .set("height", "100%")
                .set("fill", "#ffffff"),
        )
        .add(
            Text::new(scene.caption())
                .set("class", "caption")
                .set("x", px(MARGIN_PX))
                .set("y", px(MARGIN_PX + 12.0))
                .set("font-size", 14),
        );
    if let Some(defs) = legend.defs {
        doc = doc.add(defs);
    }
    doc = doc
        .add(floor_and_walls(scene, &frame))
        .add(plans(scene, &frame, &strokes));
    if driven {
        doc = doc.add(driven_paths(scene, &frame, &strokes));
    }
    doc.add(marks(scene, &frame, &strokes))
        .add(legend.group)
        .to_string()
}

/// The free floor as one rectangle, the walls as one path of row runs, and grid lines on
/// maps with big cells.
fn floor_and_walls(scene: &Scene, frame: &MapFrame) -> Group {
    let grid = &scene.grid;
    let [x0, y0] = frame.origin_px;
    let [w, h] = frame.size_px();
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
            let a = frame.cell_corner_px(Cell::new(run_start, y));
            let b = frame.point_px([f64::from(x), f64::from(y + 1)]);
            walls.polygon(&[a, [b[0], a[1]], b, [a[0], b[1]]]);
        }
    }
    let mut group = Group::new().set("class", "map").add(
        Rectangle::new()
            .set("class", "floor")
            .set("x", px(x0))
            .set("y", px(y0))
            .set("width", px(w))
            .set("height", px(h))
            .set("fill", "#fbfbf8"),
    );
    if frame.cell_px >= MIN_GRID_LINE_CELL_PX {
        let mut lines = PathData::new();
        for x in 1..grid.width() {
            lines.move_to(frame.point_px([f64::from(x), 0.0]));
            lines.line_to(frame.point_px([f64::from(x), f64::from(grid.height())]));
        }
        for y in 1..grid.height() {
            lines.move_to(frame.point_px([0.0, f64::from(y)]));
            lines.line_to(frame.point_px([f64::from(grid.width()), f64::from(y)]));
        }
        if !lines.is_empty() {
            group = group.add(
                Path::new()
                    .set("class", "grid-lines")
                    .set("d", lines.into_string())
                    .set("stroke", "#e4e4df")
                    .set("stroke-width", 0.6)
                    .set("fill", "none"),
            );
        }
    }
    if !walls.is_empty() {
        group = group.add(
            Path::new()
                .set("class", "walls")
                .set("d", walls.into_string())
                .set("fill", WALL_COLOUR),
        );
    }
    group.add(
        Rectangle::new()
            .set("class", "border")
            .set("x", px(x0))
            .set("y", px(y0))
            .set("width", px(w))
            .set("height", px(h))
            .set("fill", "none")
            .set("stroke", WALL_COLOUR)
            .set("stroke-width", 1),
    )
}

/// The centre line of robot `index`'s lane through `cell`.
fn lane_point(frame: &MapFrame, cell: Cell, offset_cells: f64) -> [f64; 2] {
    frame.point_px([
        f64::from(cell.x) + 0.5 + offset_cells,
        f64::from(cell.y) + 0.5 + offset_cells,
    ])
}

/// One `path.plan` per robot, in scenario order (a robot without moves gets an empty one,
/// so the count always matches the robots).
fn plans(scene: &Scene, frame: &MapFrame, strokes: &Strokes) -> Group {
    let count = scene.robots.len();
    let opacity = if count > 40 { 0.75 } else { 0.9 };
    let mut group = Group::new()
        .set("class", "plans")
        .set("fill", "none")
        .set("stroke-linejoin", "round")
        .set("stroke-linecap", "round")
        .set("stroke-opacity", opacity)
        .set("stroke-width", px(strokes.plan_px));
    for (index, robot) in scene.robots.iter().enumerate() {
        let offset = lane_offset_cells(index, count);
        let points: Vec<[f64; 3]> = robot
            .plan
            .iter()
            .map(|&c| {
                let [x, y] = lane_point(frame, c, offset);
                [x, y, 0.0]
            })
            .collect();
        let mut d = PathData::new();
        let flat: Vec<[f64; 2]> = super::geometry::corners_only(&dedup(&points))
            .iter()
            .map(|p| [p[0], p[1]])
            .collect();
        d.polyline(&flat);
        group = group.add(
            Path::new()
                .set("class", "plan")
                .set("data-robot", robot.id)
                .set("stroke", robot_colour(index, count))
                .set("d", d.into_string()),
        );
    }
    group
}

fn dedup(points: &[[f64; 3]]) -> Vec<[f64; 3]> {
    let mut out: Vec<[f64; 3]> = Vec::with_capacity(points.len());
    for &p in points {
        if out.last() != Some(&p) {
            out.push(p);
        }
    }
    out
}

/// One dashed `path.driven` per robot with a recorded body path.
fn driven_paths(scene: &Scene, frame: &MapFrame, strokes: &Strokes) -> Group {
    let count = scene.robots.len();
    let mut group = Group::new()
        .set("class", "driven-paths")
        .set("fill", "none")
        .set("stroke-linejoin", "round")
        .set("stroke-width", px(strokes.driven_px))
        .set(
            "stroke-dasharray",
            format!(
                "{} {}",
                px(strokes.driven_px * 3.0),
                px(strokes.driven_px * 2.0)
            ),
        );
    for (index, robot) in scene.robots.iter().enumerate() {
        if robot.driven_cells.is_empty() {
            continue;
        }
        let points: Vec<[f64; 2]> = robot
            .driven_cells
            .iter()
            .map(|&p| frame.point_px(p))
            .collect();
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

/// Goals under starts under "no path" marks, so the most important mark is on top.
fn marks(scene: &Scene, frame: &MapFrame, strokes: &Strokes) -> Group {
    let count = scene.robots.len();
    let mut goals = Group::new().set("class", "goals");
    let mut starts = Group::new().set("class", "starts");
    let mut stuck = Group::new().set("class", "stuck-marks");
    let numbered = count <= legend::MAX_LEGEND_ENTRIES && frame.cell_px >= MIN_NUMBERED_CELL_PX;
    let goal_width = (strokes.plan_px * 0.9).max(0.8);
    for (index, robot) in scene.robots.iter().enumerate() {
        let colour = robot_colour(index, count);
        if let Some(goal) = robot.goal {
            goals = goals.add(goal_mark(
                frame.cell_centre_px(goal),
                strokes.goal_px,
                &colour,
                goal_width,
                Some(robot.id),
            ));
        }
        let centre = frame.cell_centre_px(robot.start);
        starts = starts.add(start_mark(
            centre,
            strokes.start_px,
            &colour,
            Some(robot.id),
        ));
        if numbered {
            starts = starts.add(
                Text::new(robot.id.to_string())
                    .set("class", "robot-number")
                    .set("x", px(centre[0]))
                    .set("y", px(centre[1] + strokes.start_px * 0.38))
                    .set("text-anchor", "middle")
                    .set("font-size", px(strokes.start_px * 1.1))
                    .set("font-weight", "bold")
                    .set("fill", "#ffffff"),
            );
        }
        if robot.stuck {
            let fraction = if count <= 40 { 0.42 } else { 0.3 };
            let radius = (frame.cell_px * fraction).max(3.0);
            stuck = stuck.add(stuck_mark(centre, radius, robot.id));
        }
    }
    Group::new()
        .set("class", "marks")
        .add(goals)
        .add(starts)
        .add(stuck)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::Grid;
    use crate::render::scene::tests::{rows, small_trace};
    use crate::render::scene::{grid_from_rows, SceneRobot};
    use crate::render::TimeUnit;

    fn count(svg: &str, needle: &str) -> usize {
        svg.matches(needle).count()
    }

    fn scene_with(robots: usize, grid: Grid) -> Scene {
        let w = grid.width();
        let robots = (0..robots)
            .map(|i| {
                let i = i as u32;
                let start = Cell::new(i % w, i / w);
                SceneRobot {
                    id: i as usize + 1,
                    start,
                    goal: Some(Cell::new(w - 1 - i % w, i / w)),
                    plan: vec![start, Cell::new((i + 1) % w, i / w)],
                    stuck: i == 5,
                    driven_cells: Vec::new(),
                }
            })
            .collect();
        Scene {
            name: "test".to_string(),
            grid,
            step: 1.0,
            time_unit: TimeUnit::Step,
            radius_cells: 0.3,
            robots,
            frames: Vec::new(),
        }
    }

    #[test]
    fn one_plan_path_and_legend_entry_per_robot() {
        let scene = Scene::from_trace(&small_trace()).unwrap();
        let svg = render_map_svg(&scene);
        assert_eq!(count(&svg, "class=\"plan\""), 2);
        assert_eq!(count(&svg, "class=\"driven\""), 2);
        assert_eq!(count(&svg, "class=\"legend-entry\""), 2);
        assert_eq!(count(&svg, "class=\"start\""), 3, "two robots and the key");
        assert!(svg.contains("robot 1 · arrives at step 3"));
        assert!(svg.contains("driven path"));
        assert!(svg.starts_with("<svg"));
    }

    #[test]
    fn an_unsolved_robot_gets_a_stuck_mark_on_its_start() {
        let scene = Scene::from_trace(&small_trace()).unwrap();
        let svg = render_map_svg(&scene);
        // On the map for robot 2, in its legend entry, and in the key.
        assert_eq!(count(&svg, "class=\"stuck\" data-robot=\"2\""), 2);
        assert_eq!(count(&svg, "class=\"stuck\""), 3);
        assert!(svg.contains("no path, stays at (0, 1)"));
        let solved_only = {
            let mut s = scene.clone();
            s.robots.truncate(1);
            render_map_svg(&s)
        };
        assert_eq!(count(&solved_only, "class=\"stuck\""), 0);
    }

    #[test]
    fn walls_are_one_path_of_row_runs() {
        let scene = Scene::from_trace(&small_trace()).unwrap();
        let svg = render_map_svg(&scene);
        assert_eq!(count(&svg, "class=\"walls\""), 1);
        // Two full wall rows: two rectangles.
        let walls = svg
            .split("class=\"walls\"")
            .nth(1)
            .and_then(|s| s.split("/>").next())
            .unwrap_or_default()
            .to_string();
        let d = walls.split("d=\"").nth(1).unwrap_or_default();
        assert_eq!(d.matches('M').count(), 2);
    }

    #[test]
    fn a_big_fleet_gets_a_colour_bar_not_four_hundred_labels() {
        let grid = grid_from_rows(&rows(&vec![".".repeat(32); 32].join("\n"))).unwrap();
        let scene = scene_with(400, grid);
        let svg = render_map_svg(&scene);
        assert_eq!(count(&svg, "class=\"plan\""), 400);
        assert_eq!(count(&svg, "class=\"legend-entry\""), 0);
        assert_eq!(count(&svg, "class=\"colour-bar\""), 1);
        assert!(svg.contains("400 robots, 1 without a path"));
        assert_eq!(count(&svg, "class=\"robot-number\""), 0);
        assert_eq!(count(&svg, "class=\"stuck\" data-robot=\"6\""), 1);
    }

    #[test]
    fn a_few_robots_are_numbered_on_their_starts() {
        let grid = grid_from_rows(&rows(&vec![".".repeat(9); 9].join("\n"))).unwrap();
        let svg = render_map_svg(&scene_with(3, grid));
        assert_eq!(count(&svg, "class=\"robot-number\""), 3);
        assert_eq!(count(&svg, "class=\"legend-entry\""), 3);
    }

    #[test]
    fn text_is_escaped() {
        let mut scene = Scene::from_trace(&small_trace()).unwrap();
        scene.name = "a<b & c".to_string();
        let svg = render_map_svg(&scene);
        assert!(svg.contains("a&lt;b &amp; c"));
        assert!(!svg.contains("a<b"));
    }
}
