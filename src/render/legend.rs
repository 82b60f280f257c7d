//! The legend both figures share, and the marks it explains (start, goal, "no path").
//!
//! Up to [`MAX_LEGEND_ENTRIES`] robots get one labelled entry each; a larger fleet gets a
//! colour bar from robot 1 to robot N and a count instead, because 400 labels cannot be
//! read and only blur the figure.

use svg::node::element::{Circle, Definitions, Group, Line, LinearGradient, Rectangle, Stop, Text};

use super::geometry::px;
use super::palette::{colour_bar_stop, robot_colour};
use super::scene::Scene;

pub const MAX_LEGEND_ENTRIES: usize = 12;

/// The colour of the "no path" mark: a signal red that no robot colour reaches (robot
/// colours are darker and more muted).
pub const STUCK_COLOUR: &str = "#ff1a1a";

const ROW_PX: f64 = 18.0;
const SWATCH_PX: f64 = 26.0;
/// Room for a label of this many characters at the legend's 12 px font (DejaVu Sans
/// averages under 7 px a character).
const CHAR_PX: f64 = 7.0;
const MIN_WIDTH_PX: f64 = 150.0;
const GRADIENT_ID: &str = "robot-hues";

/// A laid-out legend: its group and the box it takes.
pub struct Legend {
    pub group: Group,
    pub size_px: [f64; 2],
    /// Definitions it needs (the colour bar's gradient), to put into the document.
    pub defs: Option<Definitions>,
}

/// What the robot's legend line says after its name.
fn detail(scene: &Scene, index: usize) -> String {
    let robot = &scene.robots[index];
    if robot.stuck {
        return format!("no path, stays at {}", robot.start);
    }
    match robot.arrival_step() {
        0 => "already on its goal".to_string(),
        1 => "arrives at step 1".to_string(),
        n => format!("arrives at step {n}"),
    }
}

/// The legend with its top-left corner at `origin`; `driven` adds the key for driven paths.
pub fn legend(scene: &Scene, origin: [f64; 2], driven: bool) -> Legend {
    let count = scene.robots.len();
    let mut group = Group::new().set("class", "legend").set(
        "transform",
        format!("translate({} {})", px(origin[0]), px(origin[1])),
    );
    let mut y = 0.0;
    let mut defs = None;
    let mut widest_label = 28;
    if count <= MAX_LEGEND_ENTRIES {
        for (index, robot) in scene.robots.iter().enumerate() {
            let colour = robot_colour(index, count);
            let mut entry = Group::new()
                .set("class", "legend-entry")
                .set("data-robot", robot.id)
                .add(swatch_line(&colour, y + ROW_PX / 2.0, 2.5, None));
            if driven {
                entry = entry.add(swatch_line(
                    &colour,
                    y + ROW_PX / 2.0 + 5.0,
                    1.2,
                    Some("3 2"),
                ));
            }
            if robot.stuck {
                entry = entry.add(stuck_mark(
                    [SWATCH_PX / 2.0, y + ROW_PX / 2.0],
                    6.0,
                    robot.id,
                ));
            }
            let label = format!("robot {} · {}", robot.id, detail(scene, index));
            widest_label = widest_label.max(label.chars().count());
            entry = entry.add(label_at([SWATCH_PX + 8.0, y + ROW_PX / 2.0 + 4.0], &label));
            group = group.add(entry);
            y += ROW_PX;
        }
    } else {
        let bar_height = 160.0;
        let mut gradient = LinearGradient::new()
            .set("id", GRADIENT_ID)
            .set("x1", 0)
            .set("y1", 0)
            .set("x2", 0)
            .set("y2", 1);
        for k in 0..=6 {
            let f = f64::from(k) / 6.0;
            gradient = gradient.add(
                Stop::new()
                    .set("offset", px(f))
                    .set("stop-color", colour_bar_stop(f)),
            );
        }
        defs = Some(Definitions::new().add(gradient));
        let stuck = scene.stuck_count();
        let mut headline = format!("{count} robots");
        if stuck > 0 {
            headline.push_str(&format!(", {stuck} without a path"));
        }
        group = group.add(label_at([0.0, 12.0], &headline));
        let bar = Group::new()
            .set("class", "colour-bar")
            .add(
                Rectangle::new()
                    .set("x", 0)
                    .set("y", 22)
                    .set("width", 14)
                    .set("height", px(bar_height))
                    .set("fill", format!("url(#{GRADIENT_ID})"))
                    .set("stroke", "#666")
                    .set("stroke-width", 0.5),
            )
            .add(label_at([20.0, 32.0], "robot 1"))
            .add(label_at(
                [20.0, 22.0 + bar_height],
                &format!("robot {count}"),
            ));
        group = group.add(bar);
        y = 22.0 + bar_height + 10.0;
    }
    y += 6.0;
    let mut key = Group::new().set("class", "legend-key");
    let key_row = |key: Group, mark: Group, text: &str, y: &mut f64| {
        let row = key
            .add(mark)
            .add(label_at([SWATCH_PX + 8.0, *y + ROW_PX / 2.0 + 4.0], text));
        *y += ROW_PX;
        row
    };
    let centre = |y: f64| [SWATCH_PX / 2.0, y + ROW_PX / 2.0];
    key = key_row(
        key,
        Group::new().add(start_mark(centre(y), 5.0, "#555", None)),
        "start",
        &mut y,
    );
    key = key_row(
        key,
        Group::new().add(goal_mark(centre(y), 5.0, "#555", 1.5, None)),
        "goal",
        &mut y,
    );
    key = key_row(
        key,
        Group::new().add(swatch_line("#555", y + ROW_PX / 2.0, 2.5, None)),
        "planned path",
        &mut y,
    );
    if driven {
        key = key_row(
            key,
            Group::new().add(swatch_line("#555", y + ROW_PX / 2.0, 1.2, Some("3 2"))),
            "driven path",
            &mut y,
        );
    }
    if scene.stuck_count() > 0 {
        key = key_row(
            key,
            Group::new().add(stuck_mark(centre(y), 6.0, 0)),
            "no path: stuck on its start",
            &mut y,
        );
    }
    group = group.add(key);
    Legend {
        group,
        size_px: [
            (SWATCH_PX + 8.0 + CHAR_PX * widest_label as f64).max(MIN_WIDTH_PX),
            y,
        ],
        defs,
    }
}

fn swatch_line(colour: &str, y: f64, width: f64, dash: Option<&str>) -> Line {
    let line = Line::new()
        .set("x1", 0)
        .set("y1", px(y))
        .set("x2", SWATCH_PX)
        .set("y2", px(y))
        .set("stroke", colour)
        .set("stroke-width", px(width));
    match dash {
        Some(d) => line.set("stroke-dasharray", d),
        None => line,
    }
}

pub fn label_at([x, y]: [f64; 2], text: &str) -> Text {
    Text::new(text).set("x", px(x)).set("y", px(y))
}

/// A start: a filled disc with a white rim.
pub fn start_mark(centre: [f64; 2], radius: f64, colour: &str, robot: Option<usize>) -> Circle {
    let circle = Circle::new()
        .set("class", "start")
        .set("cx", px(centre[0]))
        .set("cy", px(centre[1]))
        .set("r", px(radius))
        .set("fill", colour)
        .set("stroke", "#ffffff")
        .set("stroke-width", px((radius * 0.2).clamp(0.4, 1.5)));
    match robot {
        Some(id) => circle.set("data-robot", id),
        None => circle,
    }
}

/// A goal: a square outline.
pub fn goal_mark(
    centre: [f64; 2],
    half: f64,
    colour: &str,
    width: f64,
    robot: Option<usize>,
) -> Rectangle {
    let rect = Rectangle::new()
        .set("class", "goal")
        .set("x", px(centre[0] - half))
        .set("y", px(centre[1] - half))
        .set("width", px(2.0 * half))
        .set("height", px(2.0 * half))
        .set("fill", "none")
        .set("stroke", colour)
        .set("stroke-width", px(width));
    match robot {
        Some(id) => rect.set("data-robot", id),
        None => rect,
    }
}

/// "No path": a red no-entry sign (ring with a slash) on a white halo, so it shows on walls,
/// on free cells and on top of other paths alike. `robot` 0 is the legend's sample.
pub fn stuck_mark(centre: [f64; 2], radius: f64, robot: usize) -> Group {
    let [cx, cy] = centre;
    let d = radius * std::f64::consts::FRAC_1_SQRT_2;
    let width = (radius * 0.28).max(1.0);
    let mut group = Group::new().set("class", "stuck");
    if robot > 0 {
        group = group.set("data-robot", robot);
    }
    group
        .add(
            Circle::new()
                .set("cx", px(cx))
                .set("cy", px(cy))
                .set("r", px(radius + width))
                .set("fill", "#ffffff")
                .set("fill-opacity", 0.85),
        )
        .add(
            Circle::new()
                .set("cx", px(cx))
                .set("cy", px(cy))
                .set("r", px(radius))
                .set("fill", "none")
                .set("stroke", STUCK_COLOUR)
                .set("stroke-width", px(width)),
        )
        .add(
            Line::new()
                .set("x1", px(cx - d))
                .set("y1", px(cy + d))
                .set("x2", px(cx + d))
                .set("y2", px(cy - d))
                .set("stroke", STUCK_COLOUR)
                .set("stroke-width", px(width)),
        )
}
