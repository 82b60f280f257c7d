//! `fleet render` through the real binary: solutions and traces told apart by content, every
//! output kind written, and bad input answered with one line and exit code 2, never a panic.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use fleet::trace::{Trace, TraceFrame, TracePlan, TraceRobot, TRACE_VERSION};

mod deadline;

const FLEET: &str = env!("CARGO_BIN_EXE_fleet");

/// A directory of this test's own, removed at the end.
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> Self {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos());
        let dir =
            std::env::temp_dir().join(format!("fleet-render-{tag}-{}-{nanos}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("create a temp dir");
        Self(dir)
    }

    fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn fleet(args: &[&str]) -> Output {
    deadline::output(
        Command::new(FLEET)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(args),
    )
}

/// A regression test for the helpers' hang: `fleet plan` used to be run without a deadline,
/// and a binary that hung hung the whole test run instead of failing it.
#[test]
fn a_child_that_hangs_is_killed_at_the_deadline_and_fails_the_test() {
    let hung = std::panic::catch_unwind(|| {
        deadline::output_within(
            Command::new("sleep").arg("30"),
            std::time::Duration::from_millis(300),
        )
    });
    let message = *hung
        .expect_err("the deadline fails the test")
        .downcast::<String>()
        .expect("a message");
    assert!(message.contains("did not end within"), "{message}");
    assert!(message.contains("sleep"), "{message}");
    let quick = deadline::output_within(
        Command::new("sh").args(["-c", "echo out; echo err >&2; exit 3"]),
        std::time::Duration::from_secs(60),
    );
    assert_eq!(quick.status.code(), Some(3));
    assert_eq!(
        (&quick.stdout[..], &quick.stderr[..]),
        (&b"out\n"[..], &b"err\n"[..])
    );
}

fn s(p: &Path) -> &str {
    p.to_str().expect("a UTF-8 temp path")
}

/// Robot 1 drives along the corridor's row; robot 2 replans once and then has no path.
fn corridor_trace() -> Trace {
    let frames = (0..=30)
        .map(|k| {
            let t_s = f64::from(k) * 0.1;
            TraceFrame {
                t_s,
                poses: vec![[1.5 + t_s.min(2.0), 1.5, 0.0], [0.5, 1.5, 0.0]],
                waiting: vec![false, k > 20],
            }
        })
        .collect();
    Trace {
        version: TRACE_VERSION,
        name: "corridor".to_string(),
        grid_rows: vec!["@@@@@".into(), ".....".into(), "@@@@@".into()],
        cell_m: 1.0,
        step_s: 1.0,
        radius_m: 0.3,
        robots: vec![
            TraceRobot {
                id: 1,
                start: [1, 1],
                goal: [3, 1],
                priority: 1,
            },
            TraceRobot {
                id: 2,
                start: [0, 1],
                goal: [4, 1],
                priority: 2,
            },
        ],
        plans: vec![
            TracePlan {
                robot: 1,
                epoch: 0,
                t0_s: 0.0,
                cells: vec![[1, 1], [2, 1], [3, 1]],
            },
            TracePlan {
                robot: 2,
                epoch: 0,
                t0_s: 0.0,
                cells: vec![[0, 1]],
            },
            TracePlan {
                robot: 2,
                epoch: 1,
                t0_s: 2.0,
                cells: Vec::new(),
            },
        ],
        frames,
        events: Vec::new(),
    }
}

fn write_trace(path: &Path, trace: &Trace) {
    let bytes = bincode::serde::encode_to_vec(trace, bincode::config::standard())
        .expect("encode the trace");
    std::fs::write(path, bytes).expect("write the trace");
}

fn assert_bad_input(out: &Output, needle: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "one line: {stderr}");
    assert!(stderr.contains(needle), "{needle:?} not in: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn a_trace_renders_to_every_output_kind() {
    let dir = TempDir::new("trace");
    let trace = dir.path("run.trace");
    write_trace(&trace, &corridor_trace());
    let (map, st, png, html) = (
        dir.path("map.svg"),
        dir.path("st.svg"),
        dir.path("map.png"),
        dir.path("replay.html"),
    );
    let out = fleet(&["render", s(&trace), "--out", s(&map), "--html", s(&html)]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = fleet(&["render", s(&trace), "--space-time", "--out", s(&st)]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = fleet(&["render", s(&trace), "--out", s(&png)]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let map = std::fs::read_to_string(&map).expect("map.svg");
    assert_eq!(map.matches("class=\"plan\"").count(), 2);
    assert_eq!(map.matches("class=\"driven\"").count(), 2);
    assert_eq!(map.matches("class=\"stuck\" data-robot=\"2\"").count(), 2);
    let st = std::fs::read_to_string(&st).expect("st.svg");
    assert_eq!(st.matches("class=\"curve\"").count(), 2);
    assert!(std::fs::read(&png)
        .expect("map.png")
        .starts_with(b"\x89PNG"));
    let html = std::fs::read_to_string(&html).expect("replay.html");
    assert!(html.contains("\"interpolate_heading\":true"));
}

#[test]
fn solutions_render_without_a_map_flag() {
    let dir = TempDir::new("solution");
    let solution = dir.path("blocked.json");
    let out = fleet(&["plan", "configs/blocked.toml", "--out", s(&solution)]);
    assert_eq!(out.status.code(), Some(3), "blocked has an unsolved robot");
    let svg = dir.path("blocked.svg");
    let out = fleet(&["render", s(&solution), "--out", s(&svg)]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let svg = std::fs::read_to_string(&svg).expect("svg");
    assert_eq!(svg.matches("class=\"plan\"").count(), 3);
    assert_eq!(svg.matches("class=\"stuck\" data-robot=\"1\"").count(), 2);
    // The walled-up goal comes from the scenario the solution names.
    assert_eq!(svg.matches("class=\"goal\" data-robot=\"1\"").count(), 1);
}

#[test]
fn a_movingai_solution_takes_its_map_from_the_flag_or_the_path_it_names() {
    let dir = TempDir::new("movingai");
    let map = dir.path("tiny.map");
    std::fs::write(
        &map,
        "type octile\nheight 3\nwidth 4\nmap\n....\n.@@.\n....\n",
    )
    .unwrap();
    let scen = dir.path("tiny.scen");
    std::fs::write(
        &scen,
        "version 1\n0\ttiny.map\t4\t3\t0\t0\t3\t2\t5\n0\ttiny.map\t4\t3\t3\t0\t0\t2\t5\n",
    )
    .unwrap();
    let solution = dir.path("tiny.json");
    let out = fleet(&[
        "plan",
        "--map",
        s(&map),
        "--scen",
        s(&scen),
        "--out",
        s(&solution),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let svg = dir.path("tiny.svg");
    let out = fleet(&["render", s(&solution), "--out", s(&svg)]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = fleet(&["render", s(&solution), "--map", s(&map), "--out", s(&svg)]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::remove_file(&map).unwrap();
    let out = fleet(&["render", s(&solution), "--out", s(&svg)]);
    assert_bad_input(&out, "--map");
}

#[test]
fn bad_input_is_one_line_and_exit_2() {
    let dir = TempDir::new("bad");
    let svg = dir.path("out.svg");

    let out = fleet(&["render", s(&dir.path("missing.json")), "--out", s(&svg)]);
    assert_bad_input(&out, "cannot read the file");

    let garbage = dir.path("garbage.bin");
    std::fs::write(&garbage, [0xff_u8; 64]).unwrap();
    let out = fleet(&["render", s(&garbage), "--out", s(&svg)]);
    assert_bad_input(&out, "neither a solution");

    let trace = dir.path("run.trace");
    write_trace(&trace, &corridor_trace());
    let bytes = std::fs::read(&trace).unwrap();
    let cut = dir.path("cut.trace");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let out = fleet(&["render", s(&cut), "--out", s(&svg)]);
    assert_bad_input(&out, "neither a solution");

    let mut broken = corridor_trace();
    broken.frames[4].poses.pop();
    write_trace(&trace, &broken);
    let out = fleet(&["render", s(&trace), "--out", s(&svg)]);
    assert_bad_input(&out, "trace frame 4 has 1 poses for 2 robots");

    let mut future = corridor_trace();
    future.version = TRACE_VERSION + 1;
    write_trace(&trace, &future);
    let out = fleet(&["render", s(&trace), "--out", s(&svg)]);
    assert_bad_input(&out, "version");

    let json = dir.path("other.json");
    std::fs::write(&json, "{\"hello\": 1}").unwrap();
    let out = fleet(&["render", s(&json), "--out", s(&svg)]);
    assert_bad_input(&out, "not a fleet solution");

    let off_map = dir.path("off.json");
    std::fs::write(
        &off_map,
        r#"{"map":"m","agents":1,"solved":1,"unsolved":[],"soc":1,"makespan":1,"soc_lb":1,
            "planning_ms":0.1,"planner":"sipp","grid":["..",".."],"paths":[[[0,0],[5,0]]]}"#,
    )
    .unwrap();
    let out = fleet(&["render", s(&off_map), "--out", s(&svg)]);
    assert_bad_input(&out, "robot 1's path cell (5, 0) lies outside the 2x2 map");

    write_trace(&trace, &corridor_trace());
    let out = fleet(&["render", s(&trace), "--out", s(&dir.path("out.jpg"))]);
    assert_bad_input(&out, "--out must name a .svg or .png file");
    let out = fleet(&["render", s(&trace)]);
    assert_bad_input(&out, "nothing to write");
}
