//! The export read back with the `mcap` crate's own reader: topics, counts, time order,
//! coordinates, the map's bytes, and bad traces refused. (tests/mcap.rs reads the files with
//! Python's `mcap` and holds them against Foxglove's published schemas.)

use std::collections::BTreeMap;

use serde_json::Value;

use super::*;
use crate::render::scene::tests::{rows, small_trace};
use crate::trace::TraceEvent;

/// Every message as (topic, log time, JSON), in file order.
fn read_back(bytes: &[u8]) -> Vec<(String, u64, Value)> {
    mcap::MessageStream::new(bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            let schema = m.channel.schema.as_ref().unwrap();
            assert_eq!(schema.encoding, "jsonschema");
            assert_eq!(m.channel.message_encoding, "json");
            (
                m.channel.topic.clone(),
                m.log_time,
                serde_json::from_slice(&m.data).unwrap(),
            )
        })
        .collect()
}

fn on<'a>(messages: &'a [(String, u64, Value)], topic: &str) -> Vec<&'a Value> {
    messages
        .iter()
        .filter(|(t, _, _)| t == topic)
        .map(|(_, _, v)| v)
        .collect()
}

#[test]
fn every_topic_has_its_messages_in_time_order() {
    let trace = small_trace();
    let (bytes, stats) = encode_mcap(&trace).unwrap();
    let messages = read_back(&bytes);
    let mut counts = BTreeMap::new();
    for (topic, _, _) in &messages {
        *counts.entry(topic.as_str()).or_insert(0) += 1;
    }
    // Plans: 2 records; events: 2 plan lines (planned, no-path) and robot 1's arrival.
    let expected = BTreeMap::from([
        ("/map", 1),
        ("/walls", 1),
        ("/goals", 1),
        ("/plans", 2),
        ("/robots", 7),
        ("/tf", 7),
        ("/events", 3),
    ]);
    assert_eq!(counts, expected);
    assert_eq!(
        stats,
        McapStats {
            messages: 22,
            frames: 7,
            plans: 2,
            logs: 3
        }
    );
    let times: Vec<u64> = messages.iter().map(|(_, t, _)| *t).collect();
    assert!(times.windows(2).all(|w| w[0] <= w[1]), "{times:?}");
    assert_eq!(*times.last().unwrap(), 3_000_000_000);

    for update in on(&messages, "/robots") {
        let ids: Vec<&str> = update["entities"]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| e["id"].as_str().unwrap())
            .collect();
        assert_eq!(ids, ["robot/1", "robot/2"]);
    }
    let events: Vec<&str> = on(&messages, "/events")
        .iter()
        .map(|l| l["message"].as_str().unwrap())
        .collect();
    assert_eq!(
        events,
        [
            "planned: epoch 0: 3 steps to [3, 1]",
            "no-path: epoch 0: no path; the robot holds still",
            "arrived: robot 1 stands on its goal cell [3, 1]",
        ]
    );
    // Robot 1 is at x = 1.5 + t / 1.5; its goal cell [3, 1] begins at x = 3, first reached
    // in the frame at 2.5 s.
    let arrival = &on(&messages, "/events")[2]["timestamp"];
    assert_eq!(arrival["sec"], 2);
    assert_eq!(arrival["nsec"], 500_000_000);
}

#[test]
fn bodies_are_drawn_z_up_with_fleet_rows_flipped() {
    let mut trace = small_trace();
    trace.grid_rows = rows("@@@@@\n.....\n.....");
    // Robot 2 faces down the rows (fleet +y), standing in the bottom row's cell 0.
    trace.robots[1].start = [0, 2];
    trace.plans[1].cells.clear();
    for frame in &mut trace.frames {
        frame.poses[1] = [0.5, 2.5, std::f64::consts::FRAC_PI_2];
    }
    let messages = read_back(&encode_mcap(&trace).unwrap().0);
    let robot2 = &on(&messages, "/robots")[0]["entities"][1];
    let disc = &robot2["cylinders"][0];
    // 3 rows of 1 m: fleet y = 2.5 is 0.5 m above the map's bottom edge.
    assert_eq!(disc["pose"]["position"]["x"], 0.5);
    assert_eq!(disc["pose"]["position"]["y"], 0.5);
    assert_eq!(disc["size"]["x"], 0.6);
    // Facing fleet's +y (down the rows) is facing the map frame's −y: a yaw of −90°.
    let q = &robot2["arrows"][0]["pose"]["orientation"];
    let half = -std::f64::consts::FRAC_PI_4;
    assert!((q["z"].as_f64().unwrap() - half.sin()).abs() < 1e-8, "{q}");
    assert!((q["w"].as_f64().unwrap() - half.cos()).abs() < 1e-8, "{q}");
    let tf = &on(&messages, "/tf")[0]["transforms"][1];
    assert_eq!(tf["parent_frame_id"], MAP_FRAME);
    assert_eq!(tf["child_frame_id"], "robot_2");
    assert_eq!(tf["translation"]["y"], 0.5);

    // The plan's first cell (1, 1) is the middle row: y = 3 − 1.5.
    let plan = &on(&messages, "/plans")[0]["entities"][0];
    assert_eq!(plan["id"], "plan/1");
    assert_eq!(plan["lines"][0]["points"][0]["x"], 1.5);
    assert_eq!(plan["lines"][0]["points"][0]["y"], 1.5);
    assert_eq!(plan["lines"][0]["points"].as_array().unwrap().len(), 4);
    // A "no path" record clears the robot's line.
    let no_path = &on(&messages, "/plans")[1]["entities"][0];
    assert_eq!(no_path["id"], "plan/2");
    assert_eq!(no_path["lines"], serde_json::json!([]));
}

#[test]
fn the_map_is_a_grid_bottom_row_first_and_walls_merge_along_rows() {
    let mut trace = small_trace();
    trace.grid_rows = rows("@@.@@\n.....\n@....");
    let messages = read_back(&encode_mcap(&trace).unwrap().0);
    let grid = on(&messages, "/map")[0];
    assert_eq!(grid["column_count"], 5);
    assert_eq!(grid["row_stride"], 5);
    assert_eq!(grid["cell_stride"], 1);
    assert_eq!(grid["fields"][0]["name"], "occupancy");
    let bottom_first = [100u8, 0, 0, 0, 0, 0, 0, 0, 0, 0, 100, 100, 0, 100, 100];
    assert_eq!(grid["data"], messages::base64(&bottom_first));
    let walls = &on(&messages, "/walls")[0]["entities"][0];
    let cubes = walls["cubes"].as_array().unwrap();
    // "@@.@@" is two boxes of two cells, "@...." one of one.
    assert_eq!(cubes.len(), 3);
    assert_eq!(cubes[0]["size"]["x"], 2.0);
    assert_eq!(cubes[0]["pose"]["position"]["x"], 1.0);
    assert_eq!(cubes[0]["pose"]["position"]["y"], 2.5);
    assert_eq!(cubes[2]["pose"]["position"]["y"], 0.5);
    let goals = on(&messages, "/goals")[0]["entities"].as_array().unwrap();
    assert_eq!(goals.len(), 2);
    assert_eq!(goals[1]["id"], "goal/2");
}

#[test]
fn recorded_events_become_log_lines_and_a_recorded_arrival_is_not_repeated() {
    let mut trace = small_trace();
    trace.events = vec![
        TraceEvent {
            t_s: 1.25,
            robot: Some(1),
            kind: "collision".to_string(),
            detail: "robot 1 and robot 2 collided at (2.000, 1.500) m".to_string(),
        },
        TraceEvent {
            t_s: 2.0,
            robot: Some(1),
            kind: "arrived".to_string(),
            detail: String::new(),
        },
    ];
    let (bytes, stats) = encode_mcap(&trace).unwrap();
    assert_eq!(stats.logs, 4);
    let messages = read_back(&bytes);
    let logs = on(&messages, "/events");
    let collision = logs
        .iter()
        .find(|l| l["message"].as_str().unwrap().starts_with("collision: "))
        .unwrap();
    assert_eq!(collision["level"], messages::ERROR);
    assert_eq!(collision["name"], "robot_1");
    let arrivals = logs
        .iter()
        .filter(|l| l["message"].as_str().unwrap().starts_with("arrived"))
        .count();
    assert_eq!(arrivals, 1);
}

#[test]
fn the_same_trace_gives_the_same_bytes() {
    let trace = small_trace();
    assert_eq!(
        encode_mcap(&trace).unwrap().0,
        encode_mcap(&trace).unwrap().0
    );
}

#[test]
fn a_trace_that_does_not_hold_together_is_refused() {
    let mut trace = small_trace();
    trace.events.push(TraceEvent {
        t_s: f64::NAN,
        robot: None,
        kind: "collision".to_string(),
        detail: String::new(),
    });
    let err = encode_mcap(&trace).unwrap_err();
    assert!(
        matches!(err, RenderError::BadEventTime { index: 0, .. }),
        "{err}"
    );
    assert!(err.is_bad_input());

    let mut trace = small_trace();
    trace.frames[2].poses.pop();
    assert!(encode_mcap(&trace).unwrap_err().is_bad_input());

    let dir = std::env::temp_dir().join(format!("fleet-mcap-refused-{}", std::process::id()));
    let path = dir.join("run.mcap");
    std::fs::create_dir_all(&dir).unwrap();
    let mut trace = small_trace();
    trace.grid_rows.clear();
    assert!(write_mcap(&trace, &path).is_err());
    assert!(!path.exists(), "nothing is written for a bad trace");
    std::fs::remove_dir_all(&dir).unwrap();
}
