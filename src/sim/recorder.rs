//! Builds the run [`Trace`] while the world runs: the robots, every plan received, pose
//! frames at a fixed sim-time interval, and events.

use crate::control::Pose;
use crate::map::{Cell, Scenario};
use crate::trace::{Trace, TraceEvent, TraceFrame, TracePlan, TraceRobot, TRACE_VERSION};

use super::events::SimEvent;
use super::world::World;
use super::SimError;

/// Ten frames per sim second: smooth enough for a replay, small enough for long runs.
pub const DEFAULT_FRAME_INTERVAL_S: f64 = 0.1;

/// Frame times are compared with this slack so that a tick landing a hair before a frame
/// time (0.1 summed ten times is not 1.0) does not skip the frame.
const TIME_SLACK_S: f64 = 1e-9;

#[derive(Debug, Clone)]
pub struct TraceRecorder {
    trace: Trace,
    frame_interval_s: f64,
    /// Sim time of the next frame to record; frames fall on multiples of the interval.
    next_frame_s: f64,
    /// Per robot: holding still for another robot, as the robots last reported it.
    waiting: Vec<bool>,
}

impl TraceRecorder {
    /// A recorder for `scenario`, taking a frame every `frame_interval_s` sim seconds.
    pub fn new(scenario: &Scenario, frame_interval_s: f64) -> Result<Self, SimError> {
        if !(frame_interval_s.is_finite() && frame_interval_s > 0.0) {
            return Err(SimError::BadSetting {
                name: "frame_interval_s",
                value: frame_interval_s,
            });
        }
        let robots = scenario
            .robots
            .iter()
            .map(|r| TraceRobot {
                id: r.id,
                start: [r.start.x, r.start.y],
                goal: [r.goal.x, r.goal.y],
                priority: r.priority,
            })
            .collect();
        Ok(Self {
            trace: Trace {
                version: TRACE_VERSION,
                name: scenario.name.clone(),
                grid_rows: scenario.grid.to_rows(),
                cell_m: scenario.cell_m,
                step_s: scenario.step_s,
                radius_m: scenario.body.radius_m,
                robots,
                plans: Vec::new(),
                frames: Vec::new(),
                events: Vec::new(),
            },
            frame_interval_s,
            next_frame_s: 0.0,
            waiting: vec![false; scenario.robots.len()],
        })
    }

    /// Records a plan as received (robot id 1-based; empty `cells` is a "no path" record).
    pub fn record_plan(&mut self, robot_id: usize, epoch: u32, t0_s: f64, cells: &[Cell]) {
        self.trace.plans.push(TracePlan {
            robot: robot_id,
            epoch,
            t0_s,
            cells: cells.iter().map(|c| [c.x, c.y]).collect(),
        });
    }

    /// Marks a robot (by index, id − 1) as waiting or not in the frames from now on.
    /// An index out of range is ignored: the caller validated it against the scenario.
    pub fn set_waiting(&mut self, robot: usize, waiting: bool) {
        if let Some(w) = self.waiting.get_mut(robot) {
            *w = waiting;
        }
    }

    /// Records a frame of `world` if one is due; call it after every step. Returns
    /// whether it recorded one.
    pub fn offer_frame(&mut self, world: &World) -> bool {
        if world.time_s() + TIME_SLACK_S < self.next_frame_s {
            return false;
        }
        self.record_frame(world.time_s(), world.poses());
        true
    }

    /// Records a frame now, whether due or not (e.g. the last one at the end of a run).
    pub fn record_frame(&mut self, time_s: f64, poses: &[Pose]) {
        let mut waiting = self.waiting.clone();
        waiting.resize(poses.len(), false);
        self.trace.frames.push(TraceFrame {
            t_s: time_s,
            poses: poses.iter().map(Pose::to_array).collect(),
            waiting,
        });
        let next_index = ((time_s + TIME_SLACK_S) / self.frame_interval_s).floor() + 1.0;
        self.next_frame_s = next_index * self.frame_interval_s;
    }

    pub fn record_event(&mut self, event: TraceEvent) {
        self.trace.events.push(event);
    }

    pub fn record_sim_events(&mut self, events: &[SimEvent]) {
        self.trace
            .events
            .extend(events.iter().map(SimEvent::to_trace_event));
    }

    pub fn trace(&self) -> &Trace {
        &self.trace
    }

    /// The finished trace, with a last frame of `world` unless one was just taken at its
    /// time, so a replay ends where the run ended.
    pub fn finish(mut self, world: &World) -> Trace {
        let last_s = self.trace.frames.last().map(|f| f.t_s);
        if last_s.is_none_or(|t| (t - world.time_s()).abs() > TIME_SLACK_S) {
            self.record_frame(world.time_s(), world.poses());
        }
        self.trace
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;
    use crate::map::parse_scenario;
    use crate::sim::{read_trace, write_trace, SimError, SimSettings};

    fn scenario() -> Scenario {
        parse_scenario(
            "name = \"pair\"\n[map]\nrows = \"\"\"\n@@@@@\n@...@\n@@@@@\n\"\"\"\n\
             [[robots]]\nstart = [1, 1]\ngoal = [3, 1]\npriority = 2\n\
             [[robots]]\nstart = [3, 1]\ngoal = [2, 1]\npriority = 1\n",
            "pair.toml",
            Path::new("."),
        )
        .unwrap()
    }

    fn recorded() -> Trace {
        let s = scenario();
        let mut world = World::new(&s, SimSettings::default()).unwrap();
        let mut recorder = TraceRecorder::new(&s, 0.1).unwrap();
        recorder.record_plan(2, 0, 0.0, &[Cell::new(3, 1), Cell::new(2, 1)]);
        recorder.record_plan(1, 0, 0.0, &[]);
        recorder.offer_frame(&world);
        for tick in 0..20 {
            recorder.set_waiting(0, tick >= 10);
            let events = world.step(0.025);
            recorder.record_sim_events(&events);
            recorder.offer_frame(&world);
        }
        recorder.record_event(TraceEvent {
            t_s: world.time_s(),
            robot: Some(2),
            kind: "arrived".to_string(),
            detail: String::new(),
        });
        recorder.finish(&world)
    }

    #[test]
    fn frames_fall_on_the_interval_and_the_run_is_described() {
        let trace = recorded();
        assert_eq!(trace.version, TRACE_VERSION);
        assert_eq!(trace.name, "pair");
        assert_eq!(trace.grid_rows, vec!["@@@@@", "@...@", "@@@@@"]);
        assert_eq!(trace.robots[1].priority, 1);
        assert_eq!(trace.plans.len(), 2);
        assert_eq!(trace.plans[0].cells, vec![[3, 1], [2, 1]]);
        let times: Vec<f64> = trace.frames.iter().map(|f| f.t_s).collect();
        // 0.0, 0.1, 0.2, 0.3, 0.4, 0.5 (the last one also the run's end).
        assert_eq!(times.len(), 6, "{times:?}");
        for (k, t) in times.iter().enumerate() {
            assert!((t - 0.1 * k as f64).abs() < 1e-9, "{times:?}");
        }
        assert_eq!(
            trace.frames[0].poses,
            vec![[1.5, 1.5, 0.0], [3.5, 1.5, 0.0]]
        );
        assert_eq!(trace.frames[5].waiting, vec![true, false]);
        assert_eq!(trace.frames[1].waiting, vec![false, false]);
        assert_eq!(trace.events.len(), 1);
    }

    #[test]
    fn a_trace_survives_the_file_round_trip() {
        let trace = recorded();
        let dir = std::env::temp_dir().join(format!("fleet-sim-trace-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("run.trace");
        write_trace(&path, &trace).unwrap();
        assert_eq!(read_trace(&path).unwrap(), trace);

        // Corrupt files are errors, never panics or huge allocations.
        let bytes = std::fs::read(&path).unwrap();
        for cut in [0, 1, 7, bytes.len() / 2, bytes.len() - 1] {
            std::fs::write(&path, &bytes[..cut]).unwrap();
            assert!(
                matches!(read_trace(&path), Err(SimError::TraceDecode { .. })),
                "{cut}"
            );
        }
        let mut garbage = bytes.clone();
        for b in garbage.iter_mut().skip(1).take(40) {
            *b = 0xff;
        }
        std::fs::write(&path, &garbage).unwrap();
        assert!(read_trace(&path).is_err());
        let mut longer = bytes.clone();
        longer.push(0);
        std::fs::write(&path, &longer).unwrap();
        assert!(matches!(
            read_trace(&path),
            Err(SimError::TraceTrailingBytes { .. })
        ));
        let mut other = trace.clone();
        other.version = TRACE_VERSION + 1;
        write_trace(&path, &other).unwrap();
        assert!(matches!(
            read_trace(&path),
            Err(SimError::TraceVersion { .. })
        ));
        let missing = read_trace(&dir.join("missing.trace")).unwrap_err();
        assert!(missing
            .to_string()
            .contains("missing.trace: cannot read the trace"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_bad_interval_is_refused() {
        assert!(TraceRecorder::new(&scenario(), 0.0).is_err());
    }
}
