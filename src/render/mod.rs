//! Figures and the HTML replay: how a person sees a plan or a run.
//!
//! Everything here draws a [`Scene`]: the map, and per robot its start, goal, planned cells
//! per step and (from a run trace) the path its body drove and its pose over time. A scene is
//! built from a `fleet plan` solution ([`Scene::from_solution`]) or from a `fleet up` trace
//! ([`Scene::from_trace`]); every figure then reads only the scene, so the two sources always
//! look alike. This module does no argument parsing and reads no files; `fleet render`
//! (cli::render) loads the inputs, and [`write_run_figures`] is the one call that writes
//! files, for `fleet up --render DIR`.
//!
//! - `scene`: the drawn model and its validation (bad input is an error, never a panic).
//! - `geometry`: cell → pixel placement of the map figure, the oblique space-time projection.
//! - `palette`: one colour per robot, line widths for the robot count.
//! - `legend`: the legend or colour bar both figures share.
//! - `map_svg`: the top-down map figure.
//! - `space_time`: the (x, y, t) figure, like the original study's Figure 2.
//! - `replay`: the self-contained HTML replay.
//! - `png`: SVG → PNG, pure Rust (resvg).
//! - `mcap`: a run trace as an MCAP file with Foxglove's schemas, for robotics viewers.

mod geometry;
mod legend;
mod map_svg;
pub mod mcap;
mod palette;
mod png;
mod replay;
mod scene;
mod space_time;

use std::path::{Path, PathBuf};

pub use geometry::{MapFrame, Oblique};
pub use map_svg::render_map_svg;
pub use mcap::{encode_mcap, write_mcap, McapStats};
pub use palette::{robot_colour, robot_rgb};
pub use png::svg_to_png;
pub use replay::render_replay_html;
pub use scene::{grid_from_rows, Scene, SceneFrame, SceneRobot, TimeUnit};
pub use space_time::render_space_time_svg;

use crate::trace::Trace;

/// Everything that can stop a figure from being drawn or written.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("the map has no rows")]
    EmptyMap,
    #[error("map row {row} has {found} cells, but the first row has {expected}")]
    RaggedRow {
        row: usize,
        expected: usize,
        found: usize,
    },
    #[error("map row {row}, column {column}: unknown map character {ch:?} (free: ., blocked: @)")]
    UnknownCharacter { row: usize, column: usize, ch: char },
    #[error(
        "the map is {width}x{height} cells, more than a figure can show (at most 4096 a side)"
    )]
    MapTooLarge { width: usize, height: usize },
    #[error("there are no robots to draw")]
    NoRobots,
    #[error("robot {robot} has an empty path")]
    EmptyPath { robot: usize },
    #[error("robot {robot}'s {what} ({x}, {y}) lies outside the {width}x{height} map")]
    OffMap {
        robot: usize,
        what: &'static str,
        x: u32,
        y: u32,
        width: u32,
        height: u32,
    },
    #[error("the trace has version {found}, but this fleet reads version {expected}")]
    TraceVersion { found: u32, expected: u32 },
    #[error("the trace has {name} = {value}, which must be a positive number")]
    BadScale { name: &'static str, value: f64 },
    #[error("trace robot number {index} has id {id}; ids must run 1, 2, 3, ... in order")]
    RobotIds { index: usize, id: usize },
    #[error("a trace plan names robot {robot}, but the trace has {count} robots")]
    UnknownRobot { robot: usize, count: usize },
    #[error("trace frame {frame} has {found} {what} for {expected} robots")]
    FrameSize {
        frame: usize,
        what: &'static str,
        expected: usize,
        found: usize,
    },
    #[error("robot {robot} has a plan starting at {t0_s} s, which is not a time in the run")]
    BadPlanTime { robot: usize, t0_s: f64 },
    #[error("trace frame {frame} holds a time or pose that is not a finite number")]
    NotFinite { frame: usize },
    #[error("trace event number {index} has the time {t_s} s, which is not a time in the run")]
    BadEventTime { index: usize, t_s: f64 },
    #[error("cannot turn the figure into a PNG: its SVG does not parse: {source}")]
    Svg { source: resvg::usvg::Error },
    #[error(
        "the figure would be {width}x{height} pixels, more than a PNG figure may take; use SVG"
    )]
    TooManyPixels { width: u32, height: u32 },
    #[error("cannot turn the figure into a PNG: cannot make a {width}x{height} pixel image")]
    NoPixmap { width: u32, height: u32 },
    /// tiny-skia's PNG error type is not reachable from here, so only its words are kept.
    #[error("cannot turn the figure into a PNG: {message}")]
    PngEncode { message: String },
    #[error("cannot encode the MCAP file: {0}")]
    Mcap(String),
    #[error("{path}: cannot write the file: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
}

impl RenderError {
    /// True when the input was at fault (bad solution or trace), false when writing,
    /// rasterizing or encoding failed.
    pub fn is_bad_input(&self) -> bool {
        !matches!(
            self,
            RenderError::Svg { .. }
                | RenderError::TooManyPixels { .. }
                | RenderError::NoPixmap { .. }
                | RenderError::PngEncode { .. }
                | RenderError::Mcap(_)
                | RenderError::Write { .. }
        )
    }
}

/// The file names [`write_run_figures`] writes inside its directory.
pub const RUN_FIGURE_FILES: [&str; 3] = ["map.svg", "space-time.svg", "replay.html"];

/// Writes the figures of one run into `dir`: `map.svg` (map, plans, driven paths),
/// `space-time.svg` (the space-time figure) and `replay.html` (the self-contained replay).
///
/// `dir` is created if it does not exist; existing files of those names are replaced.
/// Returns the paths written, in that order. A trace that does not hold together (version,
/// robot ids, pose counts, cells off the map) is a [`RenderError`] with
/// [`RenderError::is_bad_input`] true; nothing is written then. This is what
/// `fleet up --render DIR` calls at the end of a run.
pub fn write_run_figures(trace: &Trace, dir: &Path) -> Result<Vec<PathBuf>, RenderError> {
    let scene = Scene::from_trace(trace)?;
    let contents = [
        render_map_svg(&scene),
        render_space_time_svg(&scene),
        render_replay_html(&scene),
    ];
    std::fs::create_dir_all(dir).map_err(|source| RenderError::Write {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut written = Vec::with_capacity(RUN_FIGURE_FILES.len());
    for (name, text) in RUN_FIGURE_FILES.iter().zip(contents) {
        let path = dir.join(name);
        std::fs::write(&path, text).map_err(|source| RenderError::Write {
            path: path.clone(),
            source,
        })?;
        written.push(path);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_figures_are_written_into_a_new_directory() {
        let dir = std::env::temp_dir().join(format!("fleet-run-figures-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let written = write_run_figures(&scene::tests::small_trace(), &dir.join("run")).unwrap();
        let names: Vec<String> = written
            .iter()
            .filter_map(|p| p.file_name()?.to_str().map(str::to_string))
            .collect();
        assert_eq!(names, RUN_FIGURE_FILES);
        for path in &written {
            assert!(
                std::fs::metadata(path).unwrap().len() > 500,
                "{}",
                path.display()
            );
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_broken_trace_writes_nothing() {
        let dir = std::env::temp_dir().join(format!("fleet-run-broken-{}", std::process::id()));
        let mut trace = scene::tests::small_trace();
        trace.grid_rows.clear();
        let err = write_run_figures(&trace, &dir).unwrap_err();
        assert!(err.is_bad_input());
        assert!(!dir.exists());
    }
}
