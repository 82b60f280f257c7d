//! MCAP files from `fleet up --mcap` and `fleet render --mcap`, read by readers no one here
//! wrote: the PyPI package `mcap` (seeking and streaming readers) through tests/mcap_check.py,
//! which holds every schema and message against Foxglove's published JSON schemas (the npm
//! package @foxglove/schemas) with the PyPI package `jsonschema`. What it counted is held
//! against the run's trace and summary.
//!
//! Needs python3 with `mcap` and `jsonschema`, node, and @foxglove/schemas installed under
//! target/foxglove-schemas (or the npm prefix FLEET_FOXGLOVE_SCHEMAS names); .ci/run installs
//! them. Without them these tests fail, saying what to install.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use fleet::trace::{Trace, TraceEvent, TraceFrame, TracePlan, TraceRobot, TRACE_VERSION};
use serde_json::Value;

const FLEET: &str = env!("CARGO_BIN_EXE_fleet");

/// A run of maze1 at speed 25 takes about 1.5 s; this is for a machine loaded many times over.
const DEADLINE: Duration = Duration::from_secs(300);

/// A directory and run name of this test's own; the directory goes at the end.
struct Scratch {
    dir: PathBuf,
    run: String,
}

impl Scratch {
    fn new(tag: &str) -> Self {
        static COUNTER: AtomicUsize = AtomicUsize::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let pid = std::process::id();
        let dir = std::env::temp_dir().join(format!("fleet-mcap-{tag}-{pid}-{n}"));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("create a temp dir");
        Self {
            dir,
            run: format!("t-mcap-{tag}-{pid}-{n}"),
        }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

fn s(p: &Path) -> &str {
    p.to_str().expect("a UTF-8 temp path")
}

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

/// Runs `fleet ARGS` to its end (or the deadline, then kills it and fails).
fn fleet(args: &[&str], scratch: &Scratch) -> Output {
    let mut child = Command::new(FLEET)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(args)
        .env("FLEET_RUN_DIR", &scratch.dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start fleet");
    let started = Instant::now();
    while child.try_wait().expect("wait for fleet").is_none() {
        if started.elapsed() > DEADLINE {
            let _ = child.kill();
            panic!("fleet {args:?} did not end within {DEADLINE:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().expect("collect fleet's output")
}

fn schemas_prefix() -> PathBuf {
    std::env::var_os("FLEET_FOXGLOVE_SCHEMAS")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo("target/foxglove-schemas"))
}

/// tests/mcap_check.py on `file` (with `--self-test` when asked): its report, or a failed
/// test that quotes what it said.
fn check(file: &Path, self_test: bool) -> Value {
    let mut cmd = Command::new("python3");
    cmd.env("PYTHONDONTWRITEBYTECODE", "1")
        .arg(repo("tests/mcap_check.py"))
        .arg(file)
        .arg("--schemas")
        .arg(schemas_prefix());
    if self_test {
        cmd.arg("--self-test");
    }
    let out = cmd.output().unwrap_or_else(|e| {
        panic!("cannot run python3 ({e}): tests/mcap.rs needs python3 with mcap and jsonschema")
    });
    assert!(
        out.status.success(),
        "mcap_check.py refused {} (exit {:?}):\n{}",
        file.display(),
        out.status.code(),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("mcap_check.py prints JSON")
}

fn count(report: &Value, topic: &str) -> u64 {
    report["topics"][topic]["messages"].as_u64().unwrap_or(0)
}

fn log_kinds(report: &Value) -> BTreeMap<String, u64> {
    report["log_kinds"]
        .as_object()
        .expect("log kinds")
        .iter()
        .map(|(k, v)| (k.clone(), v.as_u64().unwrap()))
        .collect()
}

/// What every file of a trace must show, whatever the run: one message a frame on /robots
/// and /tf, every robot in each with its stable id, one /plans message a plan, the map's
/// walls, and a log line for every trace event and plan.
fn assert_report_matches(report: &Value, trace: &Trace) {
    let n = trace.robots.len();
    let frames = trace.frames.len() as u64;
    assert_eq!(count(report, "/robots"), frames, "{report}");
    assert_eq!(count(report, "/tf"), frames, "{report}");
    assert_eq!(count(report, "/plans"), trace.plans.len() as u64);
    for topic in ["/map", "/walls", "/goals"] {
        assert_eq!(count(report, topic), 1, "{topic}");
    }
    let ids: Vec<String> = (1..=n).map(|k| format!("robot/{k}")).collect();
    let mut sorted_ids = ids.clone();
    sorted_ids.sort();
    assert_eq!(report["robot_ids"], serde_json::json!(sorted_ids));
    assert_eq!(report["entities_per_update"], serde_json::json!([n]));
    let mut children: Vec<String> = (1..=n).map(|k| format!("robot_{k}")).collect();
    children.sort();
    assert_eq!(report["tf_children"], serde_json::json!(children));
    let last_ns = (trace.frames.last().unwrap().t_s * 1e9).round() as u64;
    assert_eq!(report["robot_times_ns"][1], last_ns);

    let walls = trace
        .grid_rows
        .iter()
        .map(|r| r.chars().filter(|&c| c == '@').count())
        .sum::<usize>();
    assert_eq!(report["grid"]["walls"], walls);
    assert_eq!(report["grid"]["rows"], trace.grid_rows.len());
    assert_eq!(report["grid"]["columns"], trace.grid_rows[0].len());

    let kinds = log_kinds(report);
    let mut from_events: BTreeMap<String, u64> = BTreeMap::new();
    for e in &trace.events {
        *from_events.entry(e.kind.clone()).or_default() += 1;
    }
    for (kind, expected) in &from_events {
        if kind != "arrived" {
            assert_eq!(kinds.get(kind), Some(expected), "{kind}: {kinds:?}");
        }
    }
    let plan_lines: u64 = ["planned", "replanned", "no-path"]
        .iter()
        .map(|k| kinds.get(*k).copied().unwrap_or(0))
        .sum();
    assert_eq!(plan_lines, trace.plans.len() as u64, "{kinds:?}");
    assert_eq!(
        count(report, "/events"),
        kinds.values().sum::<u64>(),
        "every log line has a kind"
    );
    let meta = &report["metadata"]["fleet.run"];
    assert_eq!(meta["scenario"], trace.name.as_str());
    assert_eq!(meta["robots"], n.to_string());
}

#[test]
fn fleet_up_writes_an_mcap_that_foxglove_readers_and_schemas_accept() {
    let scratch = Scratch::new("up");
    let (trace_path, mcap, summary) = (
        scratch.path("run.trace"),
        scratch.path("run.mcap"),
        scratch.path("summary.json"),
    );
    let config = repo("configs/maze1.toml");
    let out = fleet(
        &[
            "up",
            s(&config),
            "--speed",
            "25",
            "--run",
            &scratch.run,
            "--trace",
            s(&trace_path),
            "--mcap",
            s(&mcap),
            "--summary",
            s(&summary),
        ],
        &scratch,
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    assert!(stderr.contains("fleet up: wrote "), "{stderr}");

    let trace = fleet::sim::read_trace(&trace_path).expect("the run's trace");
    let summary: Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    let report = check(&mcap, false);
    assert_report_matches(&report, &trace);
    // The run records no arrival events; each arrival is read from the frames, and the
    // simulator's own count of robots on their goals must agree.
    assert_eq!(
        log_kinds(&report).get("arrived").copied(),
        summary["reached"].as_u64()
    );
    assert_eq!(summary["reached"], 3);

    // fleet render makes the same file from the trace.
    let again = scratch.path("again.mcap");
    let out = fleet(&["render", s(&trace_path), "--mcap", s(&again)], &scratch);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        std::fs::read(&again).unwrap(),
        std::fs::read(&mcap).unwrap()
    );

    // And the checker is one that can fail: faulty copies of this file are refused.
    let self_test = check(&mcap, true);
    assert_eq!(self_test["unchanged_copy"], "accepted");
    assert_eq!(
        self_test["refused"].as_object().unwrap().len(),
        6,
        "{self_test}"
    );
}

/// Robot 1 drives the corridor, collides once and replans; robot 2 has no path; the
/// watchdog stops and releases robot 1 once.
fn eventful_trace() -> Trace {
    let frames = (0..=30)
        .map(|k| {
            let t_s = f64::from(k) * 0.1;
            TraceFrame {
                t_s,
                poses: vec![[1.5 + t_s.min(2.0), 1.5, 0.1 * t_s], [0.5, 1.5, 3.0]],
                waiting: vec![k % 7 == 0, k > 20],
            }
        })
        .collect();
    let event = |t_s: f64, robot: Option<usize>, kind: &str, detail: &str| TraceEvent {
        t_s,
        robot,
        kind: kind.to_string(),
        detail: detail.to_string(),
    };
    Trace {
        version: TRACE_VERSION,
        name: "corridor".to_string(),
        grid_rows: vec!["@@@@@".into(), ".....".into(), "@@.@@".into()],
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
                goal: [2, 2],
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
                cells: Vec::new(),
            },
            TracePlan {
                robot: 1,
                epoch: 1,
                t0_s: 1.0,
                cells: vec![[2, 1], [2, 1], [3, 1]],
            },
        ],
        frames,
        events: vec![
            event(
                0.4,
                None,
                "collision",
                "robot 1 hit the wall cell (2, 0) at (2.0, 1.0) m",
            ),
            event(
                0.8,
                Some(1),
                "watchdog-stop",
                "robot 1's wheel commands stopped",
            ),
            event(
                0.9,
                Some(1),
                "watchdog-release",
                "robot 1's wheel commands resumed",
            ),
        ],
    }
}

#[test]
fn every_kind_of_trace_event_validates_and_is_counted() {
    let scratch = Scratch::new("render");
    let trace = eventful_trace();
    let trace_path = scratch.path("run.trace");
    fleet::sim::write_trace(&trace_path, &trace).unwrap();
    let mcap = scratch.path("run.mcap");
    let out = fleet(&["render", s(&trace_path), "--mcap", s(&mcap)], &scratch);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report = check(&mcap, false);
    assert_report_matches(&report, &trace);
    let kinds = log_kinds(&report);
    let expected: BTreeMap<String, u64> = [
        ("collision", 1),
        ("watchdog-stop", 1),
        ("watchdog-release", 1),
        ("planned", 1),
        ("replanned", 1),
        ("no-path", 1),
        // Robot 1 reaches x = 3 (its goal cell) at 1.5 s and stays; robot 2 never moves.
        ("arrived", 1),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect();
    assert_eq!(kinds, expected);
}

#[test]
fn mcap_outputs_are_checked_before_the_work() {
    let scratch = Scratch::new("bad");
    let nowhere = scratch.path("no/such/folder/run.mcap");
    let config = repo("configs/maze1.toml");
    let started = Instant::now();
    let out = fleet(
        &[
            "up",
            s(&config),
            "--run",
            &scratch.run,
            "--mcap",
            s(&nowhere),
        ],
        &scratch,
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("there is no folder"), "{stderr}");
    // Refused before any robot ran (maze1 drives for 13 s of sim time at speed 1).
    assert!(started.elapsed() < Duration::from_secs(10));

    let out = fleet(&["up", s(&config), "--mcap", "-"], &scratch);
    assert_eq!(out.status.code(), Some(2));

    // A solution has no run to show.
    let solution = scratch.path("maze1.json");
    let out = fleet(&["plan", s(&config), "--out", s(&solution)], &scratch);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mcap = scratch.path("plan.mcap");
    let out = fleet(&["render", s(&solution), "--mcap", s(&mcap)], &scratch);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("--mcap needs a run trace"), "{stderr}");
    assert!(!mcap.exists());

    // A trace that does not hold together: one line, exit 2, no file.
    let mut broken = eventful_trace();
    broken.frames[3].poses.pop();
    let trace_path = scratch.path("broken.trace");
    fleet::sim::write_trace(&trace_path, &broken).unwrap();
    let out = fleet(&["render", s(&trace_path), "--mcap", s(&mcap)], &scratch);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(!mcap.exists());
}
