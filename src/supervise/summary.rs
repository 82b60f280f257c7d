//! The run summary: DESIGN.md's `fleet up --summary` contract.

use serde::Serialize;

use crate::map::Scenario;
use crate::protocol::Phase;
use crate::runtime::sim::SimResult;

/// `{"robots", "reached", "collisions", "min_clearance_m", "restarts", "replans",
/// "unreachable", "sim_time_s", "wall_s"}`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    pub robots: usize,
    pub reached: usize,
    pub collisions: usize,
    /// `null` when it was never measured (no simulator result).
    pub min_clearance_m: Option<f64>,
    pub restarts: u32,
    pub replans: u32,
    /// Robot ids (1-based) that found no path to their goal.
    pub unreachable: Vec<usize>,
    pub sim_time_s: f64,
    pub wall_s: f64,
    /// Robot ids (1-based) that ended the run lost (their process died and did not come
    /// back): a failure.
    pub lost: Vec<usize>,
    /// What happened to each robot.
    pub details: Vec<RobotDetail>,
    /// Whether the simulator saw every robot finish (not part of the contract's verdict
    /// fields, but what tells a finished run from one cut short).
    #[serde(skip)]
    pub completed: bool,
}

/// What the supervisor saw in the newest world sample: what a summary says when the
/// simulator left no result (a run cut short, or a simulator that died).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Seen {
    pub collisions: usize,
    pub min_clearance_m: Option<f64>,
    /// Robots (1-based) whose bodies stood on their goal cells.
    pub on_goal: Vec<usize>,
}

/// One robot's story in the summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobotDetail {
    pub id: usize,
    /// `reached`, `unreachable`, `lost`, or the last phase it reported.
    pub outcome: String,
    /// How often the supervisor started its process again.
    pub restarts: u32,
    /// How often the simulator declared it lost (its process died, or was silent too long).
    pub times_lost: u32,
    /// How often a process of it rejoined the run.
    pub rejoins: u32,
}

fn outcome_name(phase: &str) -> String {
    match phase {
        "arrived" => "reached",
        "no-path" => "unreachable",
        other => other,
    }
    .to_string()
}

impl Summary {
    /// Records the supervisor's restarts per robot (index = id − 1).
    pub fn set_restarts(&mut self, restarts: &[u32]) {
        self.restarts = restarts.iter().sum();
        for d in &mut self.details {
            d.restarts = restarts.get(d.id - 1).copied().unwrap_or(0);
        }
    }

    /// From the simulator's result when there is one, else from what the supervisor saw in
    /// the world samples (`phases`, `seen`).
    pub fn new(
        scenario: &Scenario,
        sim: Option<&SimResult>,
        phases: &[Option<Phase>],
        seen: &Seen,
        wall_s: f64,
    ) -> Self {
        match sim {
            Some(sim) => Self {
                robots: scenario.robots.len(),
                // What the simulator saw: bodies on their goals, whatever the robots said.
                reached: sim.on_goal.len(),
                collisions: sim.collisions,
                min_clearance_m: sim.min_clearance_m.map(|c| (c * 1e4).round() / 1e4),
                restarts: 0,
                replans: sim.replans,
                unreachable: sim.unreachable.clone(),
                sim_time_s: (sim.sim_time_s * 1e3).round() / 1e3,
                wall_s: (wall_s * 1e3).round() / 1e3,
                lost: sim.lost.clone(),
                details: sim
                    .robots
                    .iter()
                    .map(|r| RobotDetail {
                        id: r.id,
                        outcome: if sim.on_goal.contains(&r.id) {
                            "reached".to_string()
                        } else if r.phase == Phase::Arrived.name() {
                            "not on its goal".to_string()
                        } else {
                            outcome_name(&r.phase)
                        },
                        restarts: 0,
                        times_lost: r.times_lost,
                        rejoins: r.rejoins,
                    })
                    .collect(),
                completed: sim.completed,
            },
            None => Self {
                robots: scenario.robots.len(),
                reached: seen.on_goal.len(),
                collisions: seen.collisions,
                min_clearance_m: seen.min_clearance_m.map(|c| (c * 1e4).round() / 1e4),
                restarts: 0,
                replans: 0,
                unreachable: phases
                    .iter()
                    .enumerate()
                    .filter(|(_, p)| **p == Some(Phase::NoPath))
                    .map(|(r, _)| r + 1)
                    .collect(),
                sim_time_s: 0.0,
                wall_s: (wall_s * 1e3).round() / 1e3,
                lost: Vec::new(),
                details: phases
                    .iter()
                    .enumerate()
                    .map(|(r, p)| RobotDetail {
                        id: r + 1,
                        outcome: if seen.on_goal.contains(&(r + 1)) {
                            "reached".to_string()
                        } else {
                            outcome_name(p.map_or("unknown", Phase::name))
                        },
                        restarts: 0,
                        times_lost: 0,
                        rejoins: 0,
                    })
                    .collect(),
                completed: false,
            },
        }
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default() + "\n"
    }

    /// DESIGN.md: 0 every robot reached its goal with no collision; 3 some goal unreachable,
    /// no collision; 1 a collision or a failure.
    pub fn exit_code(&self) -> u8 {
        if !self.completed
            || self.collisions > 0
            || self.reached + self.unreachable.len() < self.robots
        {
            1
        } else if self.unreachable.is_empty() {
            0
        } else {
            3
        }
    }

    /// One line for people.
    pub fn line(&self) -> String {
        format!(
            "reached {}/{}  collisions {}  min clearance {}  replans {}  restarts {}  \
             unreachable {:?}  lost {:?}  sim {:.1} s  wall {:.2} s",
            self.reached,
            self.robots,
            self.collisions,
            self.min_clearance_m
                .map_or("-".to_string(), |c| format!("{c:.3} m")),
            self.replans,
            self.restarts,
            self.unreachable,
            self.lost,
            self.sim_time_s,
            self.wall_s
        )
    }
}
