//! The `fleet-sim` process: owns the clock and the world, publishes `world` every tick,
//! applies `wheels`, records the trace, and ends the run when every robot is done.
//!
//! The clock holds at 0 until every robot's status says it has its final plan (or no path),
//! so that planning, however long it takes, costs no sim time and robots all start together.
//! While it holds, the world is published ten times a wall second, as a sign of life.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use serde::Serialize;

use crate::bus::{run_until_error, Bus, Flow, Ipc};
use crate::control::WheelSpeeds;
use crate::map::Scenario;
use crate::protocol::{
    validate_path, validate_status, validate_wheels, BodyPose, Phase, RunShape, WorldHeader,
    BODY_WATCHDOG_STOPPED, WORLD_CLOCK_RUNNING, WORLD_RUN_OVER,
};
use crate::sim::{write_trace, SimSettings, TraceRecorder, World, DEFAULT_FRAME_INTERVAL_S};

use super::{enter_run, load_scenario, log_rejected, RuntimeError, Validation};

const HOLD_PUBLISH: Duration = Duration::from_millis(100);
/// After the run is over, the last sample is re-sent this long so that every process sees it.
const LINGER: Duration = Duration::from_millis(300);
/// The clock steps in lockstep with the robots: a tick follows only when every robot still
/// driving has answered the last world sample with a wheel command, so a robot process that
/// the OS runs late (a loaded machine, hundreds of processes on two cores) slows the run
/// instead of drifting behind its neighbours. A robot that has not answered after this much
/// wall time (hung, paused or dead) no longer holds the clock; its body runs on its last
/// command until the watchdog stops it.
const LOCKSTEP_GRACE: Duration = Duration::from_millis(250);

/// What `fleet-sim` is told.
#[derive(Debug, Clone)]
pub struct SimOptions {
    pub run: String,
    pub config: Option<PathBuf>,
    /// Sim seconds per wall second.
    pub speed: f64,
    pub trace: Option<PathBuf>,
    /// Where to write the result JSON (the supervisor reads it).
    pub result: Option<PathBuf>,
    /// The run fails when it is not over after this much sim time.
    pub max_sim_time_s: f64,
}

/// What the simulator saw, for the supervisor's summary.
#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq)]
pub struct SimResult {
    pub collisions: usize,
    /// `null` when fewer than two bodies ever existed.
    pub min_clearance_m: Option<f64>,
    pub sim_time_s: f64,
    /// Per robot (id − 1): the last phase it reported.
    pub phases: Vec<String>,
    /// Robots (1-based) whose final plan is a no-path record.
    pub unreachable: Vec<usize>,
    /// The highest epoch any robot published: repair rounds and replans.
    pub replans: u32,
    /// Every robot reported a final phase (the run ended by itself).
    pub completed: bool,
}

pub fn run(options: &SimOptions) -> Result<SimResult, RuntimeError> {
    if !(options.speed.is_finite() && options.speed > 0.0) {
        return Err(RuntimeError::Usage(format!(
            "--speed must be a positive number, found {}",
            options.speed
        )));
    }
    let scenario = load_scenario(options.config.as_deref())?;
    let (_ns, config) = enter_run(&options.run)?;
    let shape = RunShape::new(scenario.robots.len(), &scenario.grid);
    let bus = Bus::<Ipc>::join(&config, "sim", shape)?;
    let result = simulate(&bus, &scenario, options)?;
    if let Some(path) = &options.result {
        let text = serde_json::to_string_pretty(&result).unwrap_or_default();
        std::fs::write(path, text).map_err(|e| RuntimeError::Output {
            path: path.clone(),
            message: e.to_string(),
        })?;
    }
    Ok(result)
}

fn simulate(
    bus: &Bus<Ipc>,
    scenario: &Scenario,
    options: &SimOptions,
) -> Result<SimResult, RuntimeError> {
    let n = scenario.robots.len();
    let sim_error = |e: crate::sim::SimError| RuntimeError::Usage(e.to_string());
    let mut world = World::new(scenario, SimSettings::default()).map_err(sim_error)?;
    let mut recorder = TraceRecorder::new(scenario, DEFAULT_FRAME_INTERVAL_S).map_err(sim_error)?;
    let validation = Validation::new(scenario, bus.shape().max_path_len);
    let world_out = bus.world_outlet()?;
    let wheels_in = bus.wheels_inlet()?;
    let status_in = bus.status_inlet()?;
    let paths_in = bus.path_inlet()?;

    let tick_s = 1.0 / scenario.controller.control_hz;
    let interval = Duration::from_secs_f64(tick_s / options.speed);
    let mut phases: Vec<Option<Phase>> = vec![None; n];
    let mut status_epochs: Vec<Option<u32>> = vec![None; n];
    let mut path_epochs: Vec<Option<u32>> = vec![None; n];
    let mut no_path: Vec<bool> = vec![false; n];
    let mut running = false;
    let mut last_publish: Option<Instant> = None;
    let mut over_since: Option<Instant> = None;
    let mut bodies = vec![BodyPose::default(); n];
    // Per robot: the sim time of the newest wheel command it sent.
    let mut answered_s = vec![f64::NEG_INFINITY; n];
    let mut last_step = Instant::now();

    let outcome = run_until_error(
        &[
            status_in.listener(),
            paths_in.listener(),
            wheels_in.listener(),
        ],
        Some(interval),
        interval.min(HOLD_PUBLISH),
        |_wake| -> Result<Flow, RuntimeError> {
            world_out.update_connections()?;
            paths_in.drain(|header, cells| {
                let newest = (header.robot as usize)
                    .checked_sub(1)
                    .and_then(|r| path_epochs.get(r).copied().flatten());
                match validate_path(header, cells, &validation.context(), newest) {
                    Ok(p) => {
                        path_epochs[p.robot] = Some(p.epoch);
                        no_path[p.robot] = p.no_path;
                        let cells: Vec<_> = if p.no_path {
                            Vec::new()
                        } else {
                            p.cells.iter().map(|&c| scenario.grid.cell(c)).collect()
                        };
                        recorder.record_plan(p.robot + 1, p.epoch, p.t0_s, &cells);
                    }
                    Err(e) => log_rejected("path", &e),
                }
            })?;
            status_in.drain(|s| {
                let newest = (s.robot as usize)
                    .checked_sub(1)
                    .and_then(|r| status_epochs.get(r).copied().flatten());
                match validate_status(&s, n, newest) {
                    Ok(s) => {
                        if phases[s.robot] != Some(s.phase) {
                            tracing::info!(
                                robot = s.robot + 1,
                                phase = s.phase.name(),
                                t = world.time_s(),
                                "robot phase"
                            );
                        }
                        phases[s.robot] = Some(s.phase);
                        status_epochs[s.robot] = Some(s.epoch);
                        recorder.set_waiting(s.robot, s.waiting);
                    }
                    Err(e) => log_rejected("status", &e),
                }
            })?;
            let now_s = world.time_s();
            wheels_in.drain(|w| match validate_wheels(&w, n) {
                Ok(r) => {
                    answered_s[r] = answered_s[r].max(w.sim_time_s);
                    let speeds = WheelSpeeds::new(w.left_rad_s, w.right_rad_s);
                    if let Err(e) = world.set_wheels(r, speeds, w.sim_time_s) {
                        tracing::warn!(error = %e, "ignored a wheel command");
                    }
                }
                Err(e) => log_rejected("wheels", &e),
            })?;
            let ready = |p: &Option<Phase>| p.is_some_and(|p| p >= Phase::Executing);
            let mut just_started = false;
            if !running && phases.iter().all(ready) {
                running = true;
                just_started = true;
                // The robots answer the first running sample; the grace counts from it.
                last_step = Instant::now();
                tracing::info!(robots = n, "every robot has its plan; the clock starts");
            }
            let all_final = phases.iter().all(|p| p.is_some_and(Phase::is_final));
            if all_final && over_since.is_none() {
                over_since = Some(Instant::now());
            }
            let driving = |i: usize| phases[i].is_some_and(|p| !p.is_final());
            let all_answered =
                (0..n).all(|i| !driving(i) || answered_s[i] >= world.time_s() - 1e-9);
            let since_step = last_step.elapsed();
            let step_now = running
                && over_since.is_none()
                && since_step >= interval
                && (all_answered || since_step >= LOCKSTEP_GRACE);
            if step_now {
                last_step = Instant::now();
                let events = world.step(tick_s);
                for e in &events {
                    if e.is_collision() {
                        tracing::warn!(event = ?e.kind, t = now_s, "collision");
                    }
                }
                recorder.record_sim_events(&events);
                recorder.offer_frame(&world);
            }
            let hold_due = last_publish.is_none_or(|t| t.elapsed() >= HOLD_PUBLISH);
            if step_now || just_started || hold_due || over_since.is_some() {
                for (i, (b, p)) in bodies.iter_mut().zip(world.poses()).enumerate() {
                    *b = BodyPose {
                        x_m: p.x_m,
                        y_m: p.y_m,
                        heading_rad: p.heading_rad,
                        flags: if world.is_stopped_by_watchdog(i) {
                            BODY_WATCHDOG_STOPPED
                        } else {
                            0
                        },
                        _reserved: 0,
                    };
                }
                let clearance = world.min_clearance_m();
                let header = WorldHeader {
                    sim_time_s: world.time_s(),
                    tick: world.tick(),
                    min_clearance_m: if clearance.is_finite() {
                        clearance
                    } else {
                        -1.0
                    },
                    robots: n as u32,
                    flags: (u32::from(running) * WORLD_CLOCK_RUNNING)
                        | (u32::from(over_since.is_some()) * WORLD_RUN_OVER),
                    collisions: world.collisions() as u32,
                    _reserved: 0,
                };
                world_out.send_slice(header, &bodies)?;
                last_publish = Some(Instant::now());
            }
            if over_since.is_some_and(|t| t.elapsed() >= LINGER) {
                return Ok(Flow::Stop);
            }
            if world.time_s() > options.max_sim_time_s {
                return Err(RuntimeError::SimTimeLimit {
                    seconds: options.max_sim_time_s,
                });
            }
            Ok(Flow::Continue)
        },
    );
    let completed = over_since.is_some();
    let result = SimResult {
        collisions: world.collisions(),
        min_clearance_m: Some(world.min_clearance_m()).filter(|c| c.is_finite()),
        sim_time_s: world.time_s(),
        phases: phases
            .iter()
            .map(|p| p.map_or("unknown", Phase::name).to_string())
            .collect(),
        unreachable: (0..n).filter(|&r| no_path[r]).map(|r| r + 1).collect(),
        replans: path_epochs.iter().flatten().copied().max().unwrap_or(0),
        completed,
    };
    if let Some(path) = &options.trace {
        let trace = recorder.finish(&world);
        write_trace(path, &trace).map_err(|e| RuntimeError::Output {
            path: path.clone(),
            message: e.to_string(),
        })?;
    }
    // The trace is written first, so a failed run still leaves its record.
    outcome.map(|_| result)
}
