//! `fleet up --events FILE`: what happened in a run, one JSON object a line, as the supervisor
//! sees it on the bus and among its children. For operators (what happened when), and for
//! tests, which read this instead of the wording of log lines.
//!
//! Every line has `event`, `wall_s` (since `fleet up` started) and `sim_s` (the clock as the
//! newest world sample said); most have `robot` (1-based). Kinds:
//!
//! | event | when | more fields |
//! |---|---|---|
//! | `started` | a robot process was spawned (again, after a death) | `pid`, `restart` |
//! | `died` | a robot process exited before the run was over | `status` |
//! | `joined` | the simulator names a driver for the robot's body | `pid` |
//! | `planned` | the robot reports the final plan of a generation | `generation`, `phase` |
//! | `moving` | the robot follows its path | |
//! | `lost` | the simulator declared the robot lost; its body is frozen | `generation` |
//! | `generation` | a new fault generation began: everyone replans | `generation` |
//! | `rejoined` | a lost robot's body is driven again | `pid` |
//! | `arrived` | the robot reports it arrived | |
//! | `collision` | the simulator counted a collision | `collisions` |
//! | `clock` | the clock started | |
//! | `over` | the simulator ended the run | |

use std::io::Write;
use std::path::Path;
use std::time::Instant;

use serde_json::{json, Value};

use crate::protocol::{Phase, RobotState, WorldHeader};

/// Where the events go, if anywhere.
pub struct EventLog {
    out: Option<std::io::BufWriter<std::fs::File>>,
    started: Instant,
    sim_s: f64,
    /// What the last world sample said of every robot, to tell what changed.
    last: Option<(WorldHeader, Vec<RobotState>)>,
}

impl EventLog {
    /// A log into `path` (none: nothing is written).
    pub fn create(path: Option<&Path>, started: Instant) -> std::io::Result<Self> {
        let out = match path {
            Some(p) => Some(std::io::BufWriter::new(std::fs::File::create(p)?)),
            None => None,
        };
        Ok(Self {
            out,
            started,
            sim_s: 0.0,
            last: None,
        })
    }

    /// Writes one event with `fields` added.
    pub fn write(&mut self, event: &str, robot: Option<usize>, fields: Value) {
        let Some(out) = self.out.as_mut() else {
            return;
        };
        let mut line = json!({
            "event": event,
            "wall_s": (self.started.elapsed().as_secs_f64() * 1e3).round() / 1e3,
            "sim_s": (self.sim_s * 1e3).round() / 1e3,
        });
        if let (Some(r), Some(map)) = (robot, line.as_object_mut()) {
            map.insert("robot".to_string(), json!(r + 1));
        }
        if let (Value::Object(extra), Some(map)) = (fields, line.as_object_mut()) {
            map.extend(extra);
        }
        let _ = writeln!(out, "{line}");
        // Written through: a test (or an operator's tail -f) reads the file while the run
        // goes on.
        let _ = out.flush();
    }

    /// Writes what changed between the last world sample and this one.
    pub fn world(&mut self, header: &WorldHeader, robots: &[RobotState]) {
        self.sim_s = header.sim_time_s;
        if self.out.is_none() {
            return;
        }
        let last = self.last.take();
        let (h0, r0) = match &last {
            Some((h, r)) => (*h, r.as_slice()),
            None => (WorldHeader::default(), &[][..]),
        };
        if header.generation > h0.generation {
            self.write(
                "generation",
                None,
                json!({ "generation": header.generation }),
            );
        }
        if header.clock_running() && !h0.clock_running() {
            self.write("clock", None, json!({}));
        }
        if header.collisions > h0.collisions {
            self.write(
                "collision",
                None,
                json!({ "collisions": header.collisions }),
            );
        }
        for (r, now) in robots.iter().enumerate() {
            let before = r0.get(r).copied().unwrap_or_default();
            self.robot_changes(r, &before, now, header.generation);
        }
        if header.run_over() && !h0.run_over() {
            self.write("over", None, json!({}));
        }
        self.last = Some((*header, robots.to_vec()));
    }

    fn robot_changes(&mut self, r: usize, before: &RobotState, now: &RobotState, generation: u32) {
        if now.is_lost() && !before.is_lost() {
            self.write("lost", Some(r), json!({ "generation": generation }));
        }
        if !now.is_lost() && now.owner != 0 {
            if before.owner == 0 && !before.is_lost() {
                self.write("joined", Some(r), json!({ "pid": now.owner }));
            } else if before.is_lost() {
                self.write("rejoined", Some(r), json!({ "pid": now.owner }));
            }
        }
        let (was, is) = (before.phase(), now.phase());
        if is == was || now.is_lost() {
            return;
        }
        let Some(phase) = is else {
            return;
        };
        let planned_before =
            was.is_some_and(Phase::has_final_plan) && before.generation == now.generation;
        if phase.has_final_plan() && !planned_before {
            self.write(
                "planned",
                Some(r),
                json!({ "generation": now.generation, "phase": phase.name() }),
            );
        }
        match phase {
            Phase::Executing => self.write("moving", Some(r), json!({})),
            Phase::Arrived => self.write("arrived", Some(r), json!({})),
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn changes_between_world_samples_become_events_once() {
        let dir = std::env::temp_dir().join(format!("fleet-events-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("events.jsonl");
        let mut log = EventLog::create(Some(&path), Instant::now()).unwrap();
        let mut h = WorldHeader::default();
        let mut robots = vec![RobotState::default(); 2];
        log.world(&h, &robots);
        robots[0].owner = 11;
        robots[0].phase = Phase::WaitingForReservations as u32;
        log.world(&h, &robots);
        log.world(&h, &robots);
        robots[0].phase = Phase::Executing as u32;
        h.flags = crate::protocol::WorldFlags::CLOCK_RUNNING.bits();
        log.world(&h, &robots);
        robots[1].flags = crate::protocol::RobotFlags::LOST.bits();
        h.generation = 1;
        h.collisions = 2;
        h.sim_time_s = 4.5;
        log.world(&h, &robots);
        robots[1].flags = 0;
        robots[1].owner = 12;
        robots[0].phase = Phase::Arrived as u32;
        log.world(&h, &robots);
        log.write("started", Some(0), json!({ "pid": 11, "restart": 0 }));
        drop(log);
        let text = std::fs::read_to_string(&path).unwrap();
        let events: Vec<Value> = text
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        let kinds: Vec<&str> = events
            .iter()
            .map(|e| e["event"].as_str().unwrap())
            .collect();
        assert_eq!(
            kinds,
            [
                "joined",
                "clock",
                "planned",
                "moving",
                "generation",
                "collision",
                "lost",
                "arrived",
                "rejoined",
                "started"
            ]
        );
        let lost = events.iter().find(|e| e["event"] == "lost").unwrap();
        assert_eq!(lost["robot"], 2);
        assert_eq!(lost["sim_s"], 4.5);
        assert_eq!(lost["generation"], 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
