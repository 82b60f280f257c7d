//! A run trace as an MCAP file, the log format that Foxglove and other robotics viewers open,
//! with Foxglove's well-known schemas in JSON (schema encoding `jsonschema`, message encoding
//! `json`). `fleet render TRACE --mcap FILE` and `fleet up --mcap FILE` write one.
//!
//! | topic | schema | messages |
//! |---|---|---|
//! | `/map` | `foxglove.Grid` | one, at 0 s: one byte a cell, 0 free, 100 wall |
//! | `/walls` | `foxglove.SceneUpdate` | one, at 0 s: entity `walls`, a box per run of wall cells in a row |
//! | `/goals` | `foxglove.SceneUpdate` | one, at 0 s: entity `goal/K` per robot, a flat square on its goal |
//! | `/plans` | `foxglove.SceneUpdate` | one per plan, at its step 0: entity `plan/K`, a line through its cells (none for "no path") |
//! | `/robots` | `foxglove.SceneUpdate` | one per trace frame: entity `robot/K` per robot, a disc and a heading arrow |
//! | `/tf` | `foxglove.FrameTransforms` | one per trace frame: `map` → `robot_K` for every robot |
//! | `/events` | `foxglove.Log` | the trace's events, its plans (planned, replanned, no path), and arrivals |
//!
//! Everything is drawn in the frame `map`, which is z-up as ROS and Foxglove expect: x is
//! fleet's x (along the columns), y = rows × cell_m − fleet's y (fleet's y runs down the rows),
//! so the map seen from above looks as in fleet's figures; a heading θ (fleet: from +x towards
//! +y) is a yaw of −θ. Times are sim seconds from the run's start (0 s is the Unix epoch in a
//! viewer). Robot K's colour is the one fleet's figures give it
//! ([`super::robot_colour`]); a robot waiting for another is drawn half transparent.
//!
//! A robot's arrival is read from the frames (its body stands on its goal cell from that frame
//! to the end of the trace) unless the trace records an `arrived` event for it.

mod messages;
pub mod schemas;

use std::collections::BTreeMap;
use std::io::{Seek, Write};
use std::path::Path;

use messages::{
    ArrowPrimitive, Color, CubePrimitive, CylinderPrimitive, FrameTransform, FrameTransforms, Grid,
    KeyValuePair, LinePrimitive, Log, PackedElementField, Pose, Quaternion, SceneEntity,
    SceneUpdate, Time, Vector2, Vector3,
};

use super::{palette, RenderError, Scene};
use crate::trace::{Trace, TraceFrame};

/// The frame every entity is drawn in.
pub const MAP_FRAME: &str = "map";

/// The topics, in the order their channels are added to the file.
pub const TOPICS: [&str; 7] = [
    "/map", "/walls", "/goals", "/plans", "/robots", "/tf", "/events",
];

/// Walls are drawn this high, in cells.
const WALL_HEIGHT_CELLS: f64 = 0.6;
/// A robot's disc is this high, in body radii.
const BODY_HEIGHT_RADII: f64 = 0.5;
/// Plans float this far above the floor, in cells, so the floor does not hide them.
const PLAN_LIFT_CELLS: f64 = 0.02;

/// What [`write_mcap`] wrote.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct McapStats {
    /// Messages in the file, all topics together.
    pub messages: u64,
    /// Trace frames, each one `/robots` and one `/tf` message.
    pub frames: usize,
    /// `/plans` messages (one per trace plan).
    pub plans: usize,
    /// `/events` messages.
    pub logs: usize,
}

/// Writes `trace` as an MCAP file at `path` (replacing it). A trace that does not hold
/// together is a [`RenderError`] with [`RenderError::is_bad_input`] true, and nothing is
/// written then.
pub fn write_mcap(trace: &Trace, path: &Path) -> Result<McapStats, RenderError> {
    let bytes_and_stats = encode_mcap(trace)?;
    std::fs::write(path, &bytes_and_stats.0).map_err(|source| RenderError::Write {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(bytes_and_stats.1)
}

/// [`write_mcap`] into memory: the file's bytes. The same trace always gives the same bytes.
pub fn encode_mcap(trace: &Trace) -> Result<(Vec<u8>, McapStats), RenderError> {
    let mut out = std::io::Cursor::new(Vec::new());
    let stats = write_to(trace, &mut out)?;
    Ok((out.into_inner(), stats))
}

/// A message waiting for its turn: written in time order with the frames.
struct Pending {
    log_time_ns: u64,
    topic: usize,
    data: Vec<u8>,
}

fn write_to<W: Write + Seek>(trace: &Trace, out: W) -> Result<McapStats, RenderError> {
    // The figures' validation: version, scales, map, ids, plan cells, finite poses.
    Scene::from_trace(trace)?;
    let layout = Layout::new(trace);
    let count = trace.robots.len();
    let colours: Vec<Color> = (0..count)
        .map(|i| Color::from_rgb(palette::robot_rgb(i, count), 1.0))
        .collect();

    let mut pending = vec![
        Pending {
            log_time_ns: 0,
            topic: 0,
            data: json(&map_grid(trace, &layout)),
        },
        Pending {
            log_time_ns: 0,
            topic: 1,
            data: json(&walls(trace, &layout)),
        },
        Pending {
            log_time_ns: 0,
            topic: 2,
            data: json(&goals(trace, &layout, &colours)),
        },
    ];
    for plan in &trace.plans {
        let t_ns = ns(plan.t0_s);
        let index = plan.robot - 1;
        let mut entity = SceneEntity::new(
            Time::from_ns(t_ns),
            MAP_FRAME,
            format!("plan/{}", plan.robot),
        );
        entity.metadata = vec![
            KeyValuePair::new("robot", plan.robot),
            KeyValuePair::new("epoch", plan.epoch),
            KeyValuePair::new("steps", plan.cells.len().saturating_sub(1)),
        ];
        if !plan.cells.is_empty() {
            entity.lines.push(LinePrimitive {
                line_type: messages::LINE_STRIP,
                pose: layout.origin(),
                thickness: 0.12 * layout.cell_m,
                scale_invariant: false,
                points: plan
                    .cells
                    .iter()
                    .map(|&c| layout.cell_centre(c, PLAN_LIFT_CELLS * layout.cell_m))
                    .collect(),
                color: Color {
                    a: 0.75,
                    ..colours[index]
                },
                colors: Vec::new(),
                indices: Vec::new(),
            });
        }
        pending.push(Pending {
            log_time_ns: t_ns,
            topic: 3,
            data: json(&SceneUpdate {
                deletions: Vec::new(),
                entities: vec![entity],
            }),
        });
    }
    let logs = event_logs(trace)?;
    let log_count = logs.len();
    for log in logs {
        let log_time_ns = log.timestamp.sec * 1_000_000_000 + u64::from(log.timestamp.nsec);
        pending.push(Pending {
            log_time_ns,
            topic: 6,
            data: json(&log),
        });
    }
    // Stable: at one time, the map comes first and a robot's plans keep their order.
    pending.sort_by_key(|p| p.log_time_ns);

    let mut file = McapWriter::new(out)?;
    file.metadata(trace)?;
    let mut pending = pending.into_iter().peekable();
    for frame in &trace.frames {
        let t_ns = ns(frame.t_s);
        while let Some(p) = pending.next_if(|p| p.log_time_ns <= t_ns) {
            file.message(p.topic, p.log_time_ns, &p.data)?;
        }
        file.message(4, t_ns, &json(&robots(frame, t_ns, &layout, &colours)))?;
        file.message(5, t_ns, &json(&transforms(frame, t_ns, &layout)))?;
    }
    for p in pending {
        file.message(p.topic, p.log_time_ns, &p.data)?;
    }
    let messages = file.finish()?;
    Ok(McapStats {
        messages,
        frames: trace.frames.len(),
        plans: trace.plans.len(),
        logs: log_count,
    })
}

fn json<T: serde::Serialize>(message: &T) -> Vec<u8> {
    // The message types hold only numbers, strings and lists, which always serialize.
    serde_json::to_vec(message).unwrap_or_default()
}

/// Sim seconds as MCAP nanoseconds (times were checked finite and not negative).
fn ns(t_s: f64) -> u64 {
    (t_s.max(0.0) * 1e9).round() as u64
}

/// fleet's world frame (y down the rows) → the `map` frame (z up).
struct Layout {
    cell_m: f64,
    height_m: f64,
    radius_m: f64,
}

impl Layout {
    fn new(trace: &Trace) -> Self {
        Self {
            cell_m: trace.cell_m,
            height_m: trace.grid_rows.len() as f64 * trace.cell_m,
            radius_m: trace.radius_m,
        }
    }

    fn point(&self, x_m: f64, y_m: f64, z_m: f64) -> Vector3 {
        let r = |v: f64| messages::rounded(v, messages::POSITIONS_PER_M);
        Vector3 {
            x: r(x_m),
            y: r(self.height_m - y_m),
            z: r(z_m),
        }
    }

    fn cell_centre(&self, [x, y]: [u32; 2], z_m: f64) -> Vector3 {
        self.point(
            (f64::from(x) + 0.5) * self.cell_m,
            (f64::from(y) + 0.5) * self.cell_m,
            z_m,
        )
    }

    /// A pose at `(x_m, y_m)` in fleet's frame, facing fleet's `heading_rad`.
    fn pose(&self, x_m: f64, y_m: f64, z_m: f64, heading_rad: f64) -> Pose {
        Pose {
            position: self.point(x_m, y_m, z_m),
            orientation: Quaternion::yaw(-heading_rad),
        }
    }

    fn origin(&self) -> Pose {
        Pose {
            position: Vector3 {
                x: 0.0,
                y: 0.0,
                z: 0.0,
            },
            orientation: Quaternion::IDENTITY,
        }
    }
}

/// The map as a grid: its rows bottom first, since the grid's y (the map frame's) runs up.
fn map_grid(trace: &Trace, layout: &Layout) -> Grid {
    let width = trace.grid_rows.first().map_or(0, |r| r.chars().count());
    let mut data = Vec::with_capacity(width * trace.grid_rows.len());
    for row in trace.grid_rows.iter().rev() {
        data.extend(row.chars().map(|c| if c == '@' { 100u8 } else { 0 }));
    }
    Grid {
        timestamp: Time::from_ns(0),
        frame_id: MAP_FRAME.to_string(),
        pose: layout.origin(),
        column_count: width as u32,
        cell_size: Vector2 {
            x: layout.cell_m,
            y: layout.cell_m,
        },
        row_stride: width as u32,
        cell_stride: 1,
        fields: vec![PackedElementField {
            name: "occupancy".to_string(),
            offset: 0,
            numeric_type: messages::UINT8,
        }],
        data: messages::base64(&data),
    }
}

/// The walls as boxes, one per run of wall cells along a row.
fn walls(trace: &Trace, layout: &Layout) -> SceneUpdate {
    let c = layout.cell_m;
    let height = WALL_HEIGHT_CELLS * c;
    let colour = Color {
        r: 0.27,
        g: 0.29,
        b: 0.33,
        a: 1.0,
    };
    let mut entity = SceneEntity::new(Time::from_ns(0), MAP_FRAME, "walls".to_string());
    for (y, row) in trace.grid_rows.iter().enumerate() {
        let cells: Vec<bool> = row.chars().map(|ch| ch == '@').collect();
        let mut x = 0;
        while x < cells.len() {
            if !cells[x] {
                x += 1;
                continue;
            }
            let first = x;
            while x < cells.len() && cells[x] {
                x += 1;
            }
            let run = (x - first) as f64;
            entity.cubes.push(CubePrimitive {
                pose: layout.pose(
                    (first as f64 + run / 2.0) * c,
                    (y as f64 + 0.5) * c,
                    height / 2.0,
                    0.0,
                ),
                size: Vector3 {
                    x: run * c,
                    y: c,
                    z: height,
                },
                color: colour,
            });
        }
    }
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![entity],
    }
}

fn goals(trace: &Trace, layout: &Layout, colours: &[Color]) -> SceneUpdate {
    let c = layout.cell_m;
    let entities = trace
        .robots
        .iter()
        .zip(colours)
        .map(|(robot, &colour)| {
            let mut entity =
                SceneEntity::new(Time::from_ns(0), MAP_FRAME, format!("goal/{}", robot.id));
            entity.metadata = vec![
                KeyValuePair::new("robot", robot.id),
                KeyValuePair::new("start", format!("{:?}", robot.start)),
                KeyValuePair::new("goal", format!("{:?}", robot.goal)),
                KeyValuePair::new("priority", robot.priority),
            ];
            entity.cubes.push(CubePrimitive {
                pose: Pose {
                    position: layout.cell_centre(robot.goal, 0.01 * c),
                    orientation: Quaternion::IDENTITY,
                },
                size: Vector3 {
                    x: 0.55 * c,
                    y: 0.55 * c,
                    z: 0.02 * c,
                },
                color: Color { a: 0.5, ..colour },
            });
            entity
        })
        .collect();
    SceneUpdate {
        deletions: Vec::new(),
        entities,
    }
}

/// Every body of one frame: a disc and, on top of it, an arrow along its heading.
fn robots(frame: &TraceFrame, t_ns: u64, layout: &Layout, colours: &[Color]) -> SceneUpdate {
    let m = |v: f64| messages::rounded(v, messages::POSITIONS_PER_M);
    let r = layout.radius_m;
    let height = m(BODY_HEIGHT_RADII * r);
    let entities = frame
        .poses
        .iter()
        .zip(colours)
        .enumerate()
        .map(|(index, (&[x, y, heading], &colour))| {
            let waiting = frame.waiting.get(index).copied().unwrap_or(false);
            let colour = Color {
                a: if waiting { 0.5 } else { 1.0 },
                ..colour
            };
            let mut entity = SceneEntity::new(
                Time::from_ns(t_ns),
                MAP_FRAME,
                format!("robot/{}", index + 1),
            );
            entity.metadata = vec![
                KeyValuePair::new("robot", index + 1),
                KeyValuePair::new("waiting", waiting),
            ];
            entity.cylinders.push(CylinderPrimitive {
                pose: layout.pose(x, y, height / 2.0, heading),
                size: Vector3 {
                    x: m(2.0 * r),
                    y: m(2.0 * r),
                    z: height,
                },
                bottom_scale: 1.0,
                top_scale: 1.0,
                color: colour,
            });
            let head_diameter = m(0.45 * r);
            entity.arrows.push(ArrowPrimitive {
                pose: layout.pose(x, y, height + head_diameter / 2.0, heading),
                shaft_length: m(0.55 * r),
                shaft_diameter: m(0.2 * r),
                head_length: m(0.4 * r),
                head_diameter,
                color: colour.darker(0.5),
            });
            entity
        })
        .collect();
    SceneUpdate {
        deletions: Vec::new(),
        entities,
    }
}

fn transforms(frame: &TraceFrame, t_ns: u64, layout: &Layout) -> FrameTransforms {
    FrameTransforms {
        transforms: frame
            .poses
            .iter()
            .enumerate()
            .map(|(index, &[x, y, heading])| {
                let pose = layout.pose(x, y, 0.0, heading);
                FrameTransform {
                    timestamp: Time::from_ns(t_ns),
                    parent_frame_id: MAP_FRAME.to_string(),
                    child_frame_id: format!("robot_{}", index + 1),
                    translation: pose.position,
                    rotation: pose.orientation,
                }
            })
            .collect(),
    }
}

/// How serious a trace event's kind is, as a log level.
fn level(kind: &str) -> u8 {
    match kind {
        "collision" => messages::ERROR,
        "no-path" | "robot-died" | "lost" | "watchdog-stop" => messages::WARNING,
        _ => messages::INFO,
    }
}

fn node_name(robot: Option<usize>) -> String {
    robot.map_or_else(|| "fleet-sim".to_string(), |id| format!("robot_{id}"))
}

/// Every `/events` line: the trace's events, one per plan, and the arrivals the trace does
/// not record as events. Each message starts with its kind and a colon (`collision: ...`).
fn event_logs(trace: &Trace) -> Result<Vec<Log>, RenderError> {
    let mut logs = Vec::new();
    for (index, event) in trace.events.iter().enumerate() {
        if !(event.t_s.is_finite() && event.t_s >= 0.0) {
            return Err(RenderError::BadEventTime {
                index,
                t_s: event.t_s,
            });
        }
        let message = if event.detail.is_empty() {
            event.kind.clone()
        } else {
            format!("{}: {}", event.kind, event.detail)
        };
        logs.push(Log {
            timestamp: Time::from_ns(ns(event.t_s)),
            level: level(&event.kind),
            message,
            name: node_name(event.robot),
            file: String::new(),
            line: 0,
        });
    }
    let mut planned = vec![false; trace.robots.len()];
    for plan in &trace.plans {
        let seen = &mut planned[plan.robot - 1];
        let (kind, detail) = match (plan.cells.last(), *seen) {
            (None, _) => (
                "no-path",
                format!("epoch {}: no path; the robot holds still", plan.epoch),
            ),
            (Some(goal), false) => (
                "planned",
                format!(
                    "epoch {}: {} steps to {goal:?}",
                    plan.epoch,
                    plan.cells.len() - 1
                ),
            ),
            (Some(goal), true) => (
                "replanned",
                format!(
                    "epoch {}: {} steps to {goal:?}",
                    plan.epoch,
                    plan.cells.len() - 1
                ),
            ),
        };
        *seen = true;
        logs.push(Log {
            timestamp: Time::from_ns(ns(plan.t0_s)),
            level: level(kind),
            message: format!("{kind}: {detail}"),
            name: node_name(Some(plan.robot)),
            file: String::new(),
            line: 0,
        });
    }
    for (index, robot) in trace.robots.iter().enumerate() {
        let recorded = trace
            .events
            .iter()
            .any(|e| e.kind == "arrived" && e.robot == Some(robot.id));
        if recorded {
            continue;
        }
        if let Some(t_s) = arrival_s(trace, index) {
            logs.push(Log {
                timestamp: Time::from_ns(ns(t_s)),
                level: messages::INFO,
                message: format!(
                    "arrived: robot {} stands on its goal cell {:?}",
                    robot.id, robot.goal
                ),
                name: node_name(Some(robot.id)),
                file: String::new(),
                line: 0,
            });
        }
    }
    Ok(logs)
}

/// The time of the first frame from which robot `index`'s body stands on its goal cell to
/// the end of the trace; `None` when the last frame has it elsewhere.
fn arrival_s(trace: &Trace, index: usize) -> Option<f64> {
    let goal = trace.robots[index].goal;
    let on_goal = |frame: &TraceFrame| {
        frame.poses.get(index).is_some_and(|&[x, y, _]| {
            let cell = |v: f64| (v / trace.cell_m).floor();
            cell(x) == f64::from(goal[0]) && cell(y) == f64::from(goal[1])
        })
    };
    let mut arrival = None;
    for frame in trace.frames.iter().rev() {
        if !on_goal(frame) {
            break;
        }
        arrival = Some(frame.t_s);
    }
    arrival
}

/// The `mcap` writer with fleet's schemas and channels added.
struct McapWriter<W: Write + Seek> {
    writer: mcap::Writer<W>,
    channels: Vec<u16>,
    sequences: Vec<u32>,
    messages: u64,
}

fn mcap_error(e: mcap::McapError) -> RenderError {
    RenderError::Mcap(e.to_string())
}

impl<W: Write + Seek> McapWriter<W> {
    fn new(out: W) -> Result<Self, RenderError> {
        // Uncompressed chunks (the crate is built without zstd and lz4), with the indexes
        // and summary that let a viewer seek.
        let mut writer = mcap::WriteOptions::new()
            .compression(None)
            .library(format!("fleet {}", env!("CARGO_PKG_VERSION")))
            .create(out)
            .map_err(mcap_error)?;
        let mut schema_ids = BTreeMap::new();
        for (name, schema) in [
            ("foxglove.Grid", schemas::grid()),
            ("foxglove.SceneUpdate", schemas::scene_update()),
            ("foxglove.FrameTransforms", schemas::frame_transforms()),
            ("foxglove.Log", schemas::log()),
        ] {
            let text = serde_json::to_vec(&schema).unwrap_or_default();
            let id = writer
                .add_schema(name, "jsonschema", &text)
                .map_err(mcap_error)?;
            schema_ids.insert(name, id);
        }
        let schema_of = |topic: &str| match topic {
            "/map" => "foxglove.Grid",
            "/tf" => "foxglove.FrameTransforms",
            "/events" => "foxglove.Log",
            _ => "foxglove.SceneUpdate",
        };
        let mut channels = Vec::with_capacity(TOPICS.len());
        for topic in TOPICS {
            let id = writer
                .add_channel(
                    schema_ids[schema_of(topic)],
                    topic,
                    "json",
                    &BTreeMap::new(),
                )
                .map_err(mcap_error)?;
            channels.push(id);
        }
        Ok(Self {
            writer,
            channels,
            sequences: vec![0; TOPICS.len()],
            messages: 0,
        })
    }

    fn metadata(&mut self, trace: &Trace) -> Result<(), RenderError> {
        let metadata = [
            ("scenario", trace.name.clone()),
            ("robots", trace.robots.len().to_string()),
            ("cell_m", trace.cell_m.to_string()),
            ("step_s", trace.step_s.to_string()),
            ("radius_m", trace.radius_m.to_string()),
            (
                "frame",
                "map: z up; x = fleet x, y = rows * cell_m - fleet y; yaw = -heading".to_string(),
            ),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
        self.writer
            .write_metadata(&mcap::records::Metadata {
                name: "fleet.run".to_string(),
                metadata,
            })
            .map_err(mcap_error)
    }

    fn message(&mut self, topic: usize, log_time_ns: u64, data: &[u8]) -> Result<(), RenderError> {
        self.sequences[topic] += 1;
        let header = mcap::records::MessageHeader {
            channel_id: self.channels[topic],
            sequence: self.sequences[topic],
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        self.writer
            .write_to_known_channel(&header, data)
            .map_err(mcap_error)?;
        self.messages += 1;
        Ok(())
    }

    fn finish(mut self) -> Result<u64, RenderError> {
        self.writer.finish().map_err(mcap_error)?;
        Ok(self.messages)
    }
}

#[cfg(test)]
mod tests;
