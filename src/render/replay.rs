//! The HTML replay: one self-contained file (inline CSS and JS, no network, works from
//! `file://`) that animates the run on a canvas: robots as oriented discs, their paths fading
//! behind them, play/pause, a time slider, speed control, and a readout of the time and of
//! which robots are waiting.
//!
//! The page draws from samples: a trace's frames (thinned to a size a browser handles), or,
//! for a solution, one sample per plan step, between which the page moves robots in straight
//! lines and turns them on the spot at cell centres. The page's script is
//! `replay.html` beside this file; the run's data goes in as JSON.
//!
//! For tests and links, the URL fragment `#t=SECONDS` opens the replay paused at that time
//! (`#t=3.5&play` plays on from there). The page keeps what it drew in `<pre id="state">`
//! (JSON: time, every robot's position in cells and in canvas pixels, who waits) and every
//! script error it caught in `<pre id="errors">` (a JSON list), so a headless browser's DOM
//! dump shows both.

use serde::Serialize;

use super::palette::robot_colour;
use super::scene::{Scene, TimeUnit};

const TEMPLATE: &str = include_str!("replay.html");
const DATA_MARK: &str = "__FLEET_RUN_DATA__";

/// A browser redraws every robot each frame from these samples; past this many poses in
/// total the file grows past tens of megabytes, so long traces are thinned to it.
const MAX_POSES: usize = 600_000;
const MAX_SAMPLES: usize = 6_000;

#[derive(Serialize)]
struct ReplayData<'a> {
    caption: String,
    width: u32,
    height: u32,
    rows: Vec<String>,
    unit: &'a str,
    step: f64,
    horizon: f64,
    radius: f64,
    /// Trace samples are dense: interpolate headings. Solution samples are per step: a
    /// robot turns at a cell, so the heading holds until the next sample.
    interpolate_heading: bool,
    robots: Vec<ReplayRobot>,
    times: Vec<f64>,
    /// Per sample, per robot x, y (cells) and heading (radians), flattened.
    poses: Vec<Vec<f64>>,
    /// Per sample, the ids of the robots waiting then.
    waiting: Vec<Vec<usize>>,
}

#[derive(Serialize)]
struct ReplayRobot {
    id: usize,
    colour: String,
    start: [u32; 2],
    goal: Option<[u32; 2]>,
    stuck: bool,
    plan: Vec<[u32; 2]>,
}

fn round3(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

/// One sample per plan step: position at the cell centre, heading along the move that
/// starts there (kept through waits), waiting while the robot holds a cell before its
/// arrival.
fn step_samples(scene: &Scene) -> (Vec<f64>, Vec<Vec<f64>>, Vec<Vec<usize>>) {
    let steps = scene.robots.iter().map(|r| r.plan.len()).max().unwrap_or(1);
    let mut headings: Vec<f64> = scene
        .robots
        .iter()
        .map(|r| {
            r.plan
                .windows(2)
                .find(|w| w[0] != w[1])
                .map_or(0.0, |w| move_heading(w[0], w[1]))
        })
        .collect();
    let mut times = Vec::with_capacity(steps);
    let mut poses = Vec::with_capacity(steps);
    let mut waiting = Vec::with_capacity(steps);
    for k in 0..steps {
        times.push(round3(k as f64 * scene.step));
        let mut sample = Vec::with_capacity(3 * scene.robots.len());
        let mut waits = Vec::new();
        for (i, robot) in scene.robots.iter().enumerate() {
            let Some(&here) = robot.plan.get(k).or(robot.plan.last()) else {
                sample.extend([0.0, 0.0, 0.0]);
                continue;
            };
            if let Some(&next) = robot.plan.get(k + 1) {
                if next != here {
                    headings[i] = move_heading(here, next);
                } else if k < robot.arrival_step() {
                    waits.push(robot.id);
                }
            }
            sample.extend([
                f64::from(here.x) + 0.5,
                f64::from(here.y) + 0.5,
                round3(headings[i]),
            ]);
        }
        poses.push(sample);
        waiting.push(waits);
    }
    (times, poses, waiting)
}

fn move_heading(from: crate::map::Cell, to: crate::map::Cell) -> f64 {
    let dx = f64::from(to.x) - f64::from(from.x);
    let dy = f64::from(to.y) - f64::from(from.y);
    dy.atan2(dx)
}

/// The trace's frames, every `stride`-th (and always the last).
fn frame_samples(scene: &Scene) -> (Vec<f64>, Vec<Vec<f64>>, Vec<Vec<usize>>) {
    let robots = scene.robots.len().max(1);
    let budget = (MAX_POSES / robots).clamp(2, MAX_SAMPLES);
    let stride = scene.frames.len().div_ceil(budget).max(1);
    let last = scene.frames.len().saturating_sub(1);
    let mut times = Vec::new();
    let mut poses = Vec::new();
    let mut waiting = Vec::new();
    for (index, frame) in scene.frames.iter().enumerate() {
        if index % stride != 0 && index != last {
            continue;
        }
        times.push(round3(frame.t_s));
        poses.push(
            frame
                .poses_cells
                .iter()
                .flat_map(|&[x, y, h]| [round3(x), round3(y), round3(h)])
                .collect(),
        );
        waiting.push(
            frame
                .waiting
                .iter()
                .zip(&scene.robots)
                .filter(|(w, _)| **w)
                .map(|(_, r)| r.id)
                .collect(),
        );
    }
    (times, poses, waiting)
}

/// The replay of `scene` as one HTML document.
pub fn render_replay_html(scene: &Scene) -> String {
    let count = scene.robots.len();
    let from_frames = !scene.frames.is_empty();
    let (times, poses, waiting) = if from_frames {
        frame_samples(scene)
    } else {
        step_samples(scene)
    };
    let data = ReplayData {
        caption: scene.caption(),
        width: scene.grid.width(),
        height: scene.grid.height(),
        rows: scene.grid.to_rows(),
        unit: match scene.time_unit {
            TimeUnit::Step => "steps",
            TimeUnit::Second => "s",
        },
        step: scene.step,
        horizon: round3(scene.horizon().max(scene.step)),
        radius: round3(scene.radius_cells.clamp(0.05, 0.5)),
        interpolate_heading: from_frames,
        robots: scene
            .robots
            .iter()
            .enumerate()
            .map(|(i, r)| ReplayRobot {
                id: r.id,
                colour: robot_colour(i, count),
                start: [r.start.x, r.start.y],
                goal: r.goal.map(|g| [g.x, g.y]),
                stuck: r.stuck,
                plan: r.plan.iter().map(|c| [c.x, c.y]).collect(),
            })
            .collect(),
        times,
        poses,
        waiting,
    };
    // Plain data of numbers and strings always serializes; an empty object would still
    // leave a page that reports the problem rather than a crash here.
    let json = serde_json::to_string(&data).unwrap_or_else(|_| "{}".to_string());
    // Inside <script>, "</script>" (or any "</") in a name would end the element early.
    let json = json.replace('<', "\\u003c");
    match TEMPLATE.split_once(DATA_MARK) {
        Some((head, tail)) => format!("{head}{json}{tail}"),
        None => TEMPLATE.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::Cell;
    use crate::render::scene::tests::small_trace;
    use crate::render::SceneRobot;

    fn data_of(html: &str) -> serde_json::Value {
        let mark = "type=\"application/json\">";
        let start = html.find(mark).unwrap() + mark.len();
        let end = start + html[start..].find("</script>").unwrap();
        serde_json::from_str(&html[start..end]).unwrap()
    }

    #[test]
    fn the_page_is_self_contained() {
        let scene = Scene::from_trace(&small_trace()).unwrap();
        let html = render_replay_html(&scene);
        assert!(!html.contains(DATA_MARK));
        assert!(!html.contains("http://") && !html.contains("https://"));
        assert!(!html.contains("<script src") && !html.contains("<link"));
        assert!(html.contains("id=\"slider\"") && html.contains("id=\"play\""));
        assert!(html.contains("id=\"speed\"") && html.contains("id=\"errors\""));
    }

    #[test]
    fn trace_frames_and_waiting_flags_reach_the_page() {
        let scene = Scene::from_trace(&small_trace()).unwrap();
        let data = data_of(&render_replay_html(&scene));
        assert_eq!(data["times"].as_array().unwrap().len(), 7);
        assert_eq!(data["waiting"][3], serde_json::json!([1]));
        assert_eq!(data["interpolate_heading"], true);
        assert_eq!(data["robots"][1]["stuck"], true);
    }

    #[test]
    fn solution_samples_turn_at_cells_and_flag_waits() {
        let mut scene = Scene::from_trace(&small_trace()).unwrap();
        scene.frames.clear();
        scene.robots[0] = SceneRobot {
            plan: vec![
                Cell::new(1, 1),
                Cell::new(2, 1),
                Cell::new(2, 1),
                Cell::new(2, 0),
            ],
            ..scene.robots[0].clone()
        };
        let (times, poses, waiting) = step_samples(&scene);
        assert_eq!(times, vec![0.0, 1.0, 2.0, 3.0]);
        assert_eq!(&poses[0][..3], &[1.5, 1.5, 0.0]);
        assert_eq!(
            &poses[1][..3],
            &[2.5, 1.5, 0.0],
            "keeps its heading while it waits"
        );
        assert_eq!(
            poses[2][2],
            round3(-std::f64::consts::FRAC_PI_2),
            "turns to go up"
        );
        assert_eq!(waiting, vec![vec![], vec![1], vec![], vec![]]);
    }

    #[test]
    fn names_cannot_close_the_script_element() {
        let mut scene = Scene::from_trace(&small_trace()).unwrap();
        scene.name = "</script><b>".to_string();
        let html = render_replay_html(&scene);
        assert!(!html.contains("</script><b>"));
        assert!(data_of(&html)["caption"]
            .as_str()
            .unwrap()
            .starts_with("</script><b>"));
    }
}
