//! From the scenario file as written ([`super::schema`]) to a checked [`Scenario`]: every
//! value in range, every cell on the map and free, every error on the line it is about.

use std::path::Path;

use toml::Spanned;

use crate::control::{check_pace, BodyParams, ControllerGains, ParamError};
use crate::map::movingai::check_task;
use crate::map::{read_map, Cell, MapError, Task};

use super::error::ScenarioError;
use super::obstacle::check_obstacle;
use super::rows::parse_rows;
use super::schema::{RawBody, RawController, RawScenario};
use super::{MapSource, RobotSpec, Scenario, ScriptedObstacle, STEP_S};

/// Where each line of a text starts, so that naming the line of an offset is a binary
/// search: errors and checks ask for two lines per robot, and counting newlines from the top
/// each time made a file of 20000 robots take seconds to check.
struct Lines(Vec<usize>);

impl Lines {
    fn of(text: &str) -> Self {
        Self(
            std::iter::once(0)
                .chain(text.match_indices('\n').map(|(i, _)| i + 1))
                .collect(),
        )
    }

    /// The 1-based line that holds byte `offset`.
    fn line_of(&self, offset: usize) -> usize {
        self.0.partition_point(|&start| start <= offset)
    }
}

/// Parses scenario text; `origin` names it in errors and `dir` resolves a relative map file.
pub fn parse_scenario(text: &str, origin: &str, dir: &Path) -> Result<Scenario, ScenarioError> {
    let lines = Lines::of(text);
    let at = |offset: usize| lines.line_of(offset);
    let path = || origin.to_string();
    let raw: RawScenario = toml::from_str(text).map_err(|source| ScenarioError::Toml {
        path: path(),
        line: at(source.span().map_or(0, |s| s.start)),
        message: source.message().trim().replace('\n', " "),
        parsed: Box::new(source),
    })?;

    let positive = |value: &Option<Spanned<f64>>, field| match value {
        None => Ok(1.0),
        Some(v) if v.get_ref().is_finite() && *v.get_ref() > 0.0 => Ok(*v.get_ref()),
        Some(v) => Err(ScenarioError::NotPositive {
            path: path(),
            line: at(v.span().start),
            field,
            value: *v.get_ref(),
        }),
    };
    let step_s = positive(&raw.step_s, "step_s")?;
    let cell_m = positive(&raw.cell_m, "cell_m")?;
    let line_or_first = |v: &Option<Spanned<f64>>| v.as_ref().map_or(1, |v| at(v.span().start));
    STEP_S
        .check("step_s", step_s)
        .map_err(|source| ScenarioError::Param {
            path: path(),
            line: line_or_first(&raw.step_s),
            table: "",
            source,
        })?;

    let map_span = raw.map.span();
    let raw_map = raw.map.get_ref();
    let (grid, map_source) = match (&raw_map.rows, &raw_map.file) {
        (Some(rows), None) => (parse_rows(rows, origin, &at)?, MapSource::Inline),
        (None, Some(file)) => {
            let map_path = dir.join(file.get_ref());
            let grid = match read_map(&map_path) {
                Ok(grid) => grid,
                // Name the scenario line that points at the missing file; errors inside
                // the map name the map's own line instead.
                Err(MapError::Unreadable { source, .. }) => {
                    return Err(ScenarioError::MapFileUnreadable {
                        path: path(),
                        line: at(file.span().start),
                        file: file.get_ref().clone(),
                        source,
                    })
                }
                Err(e) => return Err(e.into()),
            };
            (grid, MapSource::File(map_path))
        }
        _ => {
            return Err(ScenarioError::MapKind {
                path: path(),
                line: at(map_span.start),
            })
        }
    };

    if raw.robots.is_empty() {
        return Err(ScenarioError::NoRobots {
            path: path(),
            line: at(text.len()),
        });
    }
    let to_cell = |v: &Spanned<Vec<i64>>, what| {
        let line = at(v.span().start);
        let &[x, y] = v.get_ref().as_slice() else {
            return Err(ScenarioError::NotACell {
                path: path(),
                line,
                what,
                found: v.get_ref().len(),
            });
        };
        let fits = |c: i64| (0..=i64::from(u32::MAX)).contains(&c);
        if fits(x) && fits(y) {
            Ok(Cell::new(x as u32, y as u32))
        } else {
            Err(ScenarioError::CellOffMap {
                path: path(),
                line,
                what,
                x,
                y,
                width: grid.width(),
                height: grid.height(),
            })
        }
    };
    let mut tasks = Vec::new();
    let mut robots: Vec<RobotSpec> = Vec::new();
    for (i, r) in raw.robots.iter().enumerate() {
        let start = to_cell(&r.start, "start")?;
        let goal = to_cell(&r.goal, "goal")?;
        tasks.push(Task { start, goal });
        check_task(
            &grid,
            &tasks,
            origin,
            (at(r.start.span().start), at(r.goal.span().start)),
        )?;
        let priority = match &r.priority {
            None => (i + 1) as u32,
            Some(p) if (1..=i64::from(u32::MAX)).contains(p.get_ref()) => *p.get_ref() as u32,
            Some(p) => {
                return Err(ScenarioError::BadPriority {
                    path: path(),
                    line: at(p.span().start),
                    found: *p.get_ref(),
                })
            }
        };
        if let Some(other) = robots.iter().find(|o| o.priority == priority) {
            let offset = r
                .priority
                .as_ref()
                .map_or(r.start.span().start, |p| p.span().start);
            return Err(ScenarioError::SamePriority {
                path: path(),
                line: at(offset),
                robot: i + 1,
                priority,
                other: other.id,
            });
        }
        robots.push(RobotSpec {
            id: i + 1,
            start,
            goal,
            priority,
        });
    }

    // A value left at its default that is out of range with the rest is named on the line
    // that made it so: the cell size for the radius, the step for the pace.
    let fallback_line = |field: &str| match field {
        "radius_m" => line_or_first(&raw.cell_m),
        _ => line_or_first(&raw.step_s),
    };
    let (body, body_line) = written_body(raw.body.as_ref());
    let (controller, controller_line) = written_controller(raw.controller.as_ref());
    let param_error = |table, line: Option<usize>, source: ParamError| ScenarioError::Param {
        path: path(),
        line: line.unwrap_or_else(|| fallback_line(source.field())),
        table,
        source,
    };
    let in_body = |e: ParamError| param_error("[body] ", body_line(e.field()).map(at), e);
    let in_controller =
        |e: ParamError| param_error("[controller] ", controller_line(e.field()).map(at), e);
    body.check(cell_m).map_err(in_body)?;
    controller.check().map_err(in_controller)?;
    check_pace(&body, &controller, step_s, cell_m).map_err(|e| match e {
        ParamError::TooFewTicks { .. } => in_controller(e),
        _ => in_body(e),
    })?;

    let mut obstacles: Vec<ScriptedObstacle> = Vec::new();
    let mut steps_before = 0;
    for o in &raw.obstacles {
        let obstacle =
            check_obstacle(&grid, o.waypoints.get_ref(), steps_before).map_err(|source| {
                ScenarioError::Obstacle {
                    path: path(),
                    line: at(o.waypoints.span().start),
                    source,
                }
            })?;
        steps_before += obstacle.timeline_len();
        obstacles.push(obstacle);
    }

    Ok(Scenario {
        name: raw.name.unwrap_or_else(|| {
            Path::new(origin)
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "scenario".to_string())
        }),
        origin: origin.to_string(),
        grid,
        map_source,
        robots,
        step_s,
        cell_m,
        body,
        controller,
        obstacles,
    })
}

fn value(written: &Option<Spanned<f64>>, default: f64) -> f64 {
    written.as_ref().map_or(default, |v| *v.get_ref())
}

fn offset(written: &Option<Spanned<f64>>) -> Option<usize> {
    written.as_ref().map(|v| v.span().start)
}

/// The body as written (defaults for what is not), and where each field was written: its
/// own offset, else its table's, else `None`.
fn written_body(
    raw: Option<&Spanned<RawBody>>,
) -> (BodyParams, impl Fn(&str) -> Option<usize> + '_) {
    let d = BodyParams::default();
    let body = raw.map_or(d, |b| {
        let b = b.get_ref();
        BodyParams {
            radius_m: value(&b.radius_m, d.radius_m),
            wheel_radius_m: value(&b.wheel_radius_m, d.wheel_radius_m),
            axle_length_m: value(&b.axle_length_m, d.axle_length_m),
            max_wheel_speed_rad_s: value(&b.max_wheel_speed_rad_s, d.max_wheel_speed_rad_s),
        }
    });
    let offset_of = move |field: &str| {
        raw.and_then(|b| {
            let w = b.get_ref();
            match field {
                "radius_m" => offset(&w.radius_m),
                "wheel_radius_m" => offset(&w.wheel_radius_m),
                "axle_length_m" => offset(&w.axle_length_m),
                "max_wheel_speed_rad_s" => offset(&w.max_wheel_speed_rad_s),
                _ => None,
            }
            .or(Some(b.span().start))
        })
    };
    (body, offset_of)
}

/// [`written_body`] for the controller.
fn written_controller(
    raw: Option<&Spanned<RawController>>,
) -> (ControllerGains, impl Fn(&str) -> Option<usize> + '_) {
    let d = ControllerGains::default();
    let gains = raw.map_or(d, |c| {
        let c = c.get_ref();
        ControllerGains {
            kp: value(&c.kp, d.kp),
            ki: value(&c.ki, d.ki),
            kd: value(&c.kd, d.kd),
            control_hz: value(&c.control_hz, d.control_hz),
        }
    });
    let offset_of = move |field: &str| {
        raw.and_then(|c| {
            let w = c.get_ref();
            match field {
                "kp" => offset(&w.kp),
                "ki" => offset(&w.ki),
                "kd" => offset(&w.kd),
                "control_hz" => offset(&w.control_hz),
                _ => None,
            }
            .or(Some(c.span().start))
        })
    };
    (gains, offset_of)
}
