//! `fleet up`'s supervisor: creates the run namespace, spawns `fleet-sim` and one
//! `fleet-robot` per robot, watches them over the bus (status, paths, world) and as child
//! processes, shows progress, ends the run when every robot has arrived or given up (or on
//! Ctrl-C), removes the run's shared-memory files and returns the [`Summary`].
//!
//! Every child is owned by a [`Children`] guard that kills what is still running when it is
//! dropped, so no process outlives the supervisor, also on an error path.

mod children;
mod summary;
mod terminal;

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use crate::bus::{run_until_error, Bus, Flow, Ipc, LoopEnd, RunNamespace};
use crate::map::Scenario;
use crate::protocol::{validate_status, Phase, RunShape, WORLD_RUN_OVER};
use crate::runtime::sim::SimResult;
use crate::runtime::sim::{DEFAULT_FAILURE_TIMEOUT, DEFAULT_REJOIN_WAIT};
use crate::runtime::{log_rejected, RuntimeError};

use children::own_session;
pub use children::{sibling_binary, Children, ProcessMemory};
pub use summary::{RobotDetail, Summary};

/// What `fleet up` was asked to run.
#[derive(Debug, Clone)]
pub struct UpOptions {
    /// `None`: the embedded maze1.
    pub config: Option<PathBuf>,
    pub speed: f64,
    pub trace: Option<PathBuf>,
    /// The run's name (its namespace); a fresh unique one when `None`.
    pub run: Option<String>,
    /// Extra arguments for every `fleet-robot` (planner settings).
    pub robot_args: Vec<String>,
    /// Wall-time limit of the whole run.
    pub timeout: Duration,
    /// Draw progress on the terminal (when standard error is one).
    pub progress: bool,
    /// Benchmark mode: start the robots first, and the simulator (which opens their planning
    /// gate) only when all of them are connected; measure the planning pipeline.
    pub gate: bool,
    /// Start a robot process again when it dies before the run is over.
    pub restart: RestartPolicy,
    /// At most this many restarts per robot.
    pub max_restarts: u32,
    /// A robot silent this long is declared lost (the simulator's `--failure-timeout`).
    pub failure_timeout: Duration,
}

/// What `fleet up` does when a robot process dies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RestartPolicy {
    /// Start it again (up to the restart limit); it rejoins the run.
    #[default]
    OnFailure,
    /// Leave it dead: its body stays frozen and the others plan around it.
    Never,
}

impl UpOptions {
    /// The defaults for `config`: speed 1, restarts on failure (at most 3 per robot).
    pub fn new(config: Option<PathBuf>) -> Self {
        Self {
            config,
            speed: 1.0,
            trace: None,
            run: None,
            robot_args: Vec::new(),
            timeout: Duration::from_secs(600),
            progress: false,
            gate: false,
            restart: RestartPolicy::OnFailure,
            max_restarts: 3,
            failure_timeout: DEFAULT_FAILURE_TIMEOUT,
        }
    }
}

/// What benchmark mode measured.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Timings {
    pub robots: usize,
    /// From the first world sample that names a driver for every body (the simulator has
    /// heard every robot; the planning gate opens) to the last final-epoch path received by
    /// the supervisor.
    pub connected_to_last_path_ms: f64,
    /// Robot processes' resident set size once all had planned, KiB.
    pub rss_kib_mean: f64,
    pub rss_kib_max: u64,
    /// Their proportional set size then (each shared page divided among the processes that
    /// map it: the code, and the shared memory every robot maps), KiB.
    pub pss_kib_mean: f64,
    /// Their private memory then (pages no other process maps), KiB.
    pub private_kib_mean: f64,
    /// Spawn of the first robot to every robot's first status.
    pub all_connected_ms: f64,
}

/// How the run ended, besides the summary.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ending {
    /// Every robot reached a final phase and the simulator finished.
    Completed,
    /// Ctrl-C or SIGTERM.
    Interrupted,
    /// The wall-time limit passed.
    TimedOut,
    /// The simulator exited before the run was over.
    SimulatorFailed,
}

/// A fresh run name: unique per process and moment.
pub fn fresh_run_name() -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    format!("up-{}-{nanos:09}", std::process::id())
}

/// Runs the fleet to the end. `scenario` is what `options.config` holds (already checked).
pub fn up(
    scenario: &Scenario,
    options: &UpOptions,
) -> Result<(Summary, Ending, Timings), RuntimeError> {
    let started = Instant::now();
    let run = options.run.clone().unwrap_or_else(fresh_run_name);
    let ns = RunNamespace::for_run(&run)?;
    // Whatever happens below, the run's files go when this guard does (children first).
    let _cleanup = NamespaceGuard(ns.clone());
    let mut config = ns.enter()?;
    // The supervisor's node goes last, after every process of the run, and the guard above
    // then removes all of the run's files by their prefix. iceoryx2's own cleanup of dead
    // nodes as a node goes would do the same slowly after a run whose processes were killed:
    // it lists the whole shared-memory directory for every port of every dead node (a
    // minute after a 128-robot run ended by --timeout).
    config.global.node.cleanup_dead_nodes_on_destruction = false;
    let n = scenario.robots.len();
    let shape = RunShape::new(n, &scenario.grid);
    let bus = Bus::<Ipc>::join(
        &config,
        "supervisor",
        shape,
        crate::protocol::expired_connections(false, shape),
    )?;
    let status_in = bus.status_reader()?;
    let world_in = bus.world_inlet()?;
    let paths_in = bus.path_inlet()?;

    let sim_bin = sibling_binary("fleet-sim")?;
    let robot_bin = sibling_binary("fleet-robot")?;
    let result_file = ns.dir.join("sim-result.json");
    // Before any child starts: on a terminal, the children's standard error is the relay
    // that keeps their lines off the progress line.
    let mut progress = Progress::new(options.progress);
    let mut children = Children::default();
    let config_args: Vec<String> = match &options.config {
        Some(path) => vec!["--config".to_string(), absolute(path).display().to_string()],
        None => Vec::new(),
    };
    let rejoin_wait = match options.restart {
        RestartPolicy::OnFailure => DEFAULT_REJOIN_WAIT,
        RestartPolicy::Never => Duration::ZERO,
    };
    let mut sim = Command::new(&sim_bin);
    sim.arg("--run")
        .arg(&run)
        .args(&config_args)
        .arg("--speed")
        .arg(options.speed.to_string())
        .arg("--result")
        .arg(&result_file)
        .arg("--failure-timeout")
        .arg(options.failure_timeout.as_secs_f64().to_string())
        .arg("--rejoin-wait")
        .arg(rejoin_wait.as_secs_f64().to_string());
    if let Some(trace) = &options.trace {
        sim.arg("--trace").arg(absolute(trace));
    }
    own_session(&mut sim);
    if !options.gate {
        children.spawn("fleet-sim", &mut sim)?;
    }
    let spawned = Instant::now();
    let robot_command = |id: usize| {
        let mut cmd = Command::new(&robot_bin);
        cmd.arg("--run")
            .arg(&run)
            .args(&config_args)
            .arg("--id")
            .arg(id.to_string())
            .args(&options.robot_args);
        if options.gate {
            cmd.arg("--wait-for-sim");
        }
        cmd
    };
    for robot in &scenario.robots {
        children.spawn(&robot_name(robot.id), &mut robot_command(robot.id))?;
    }
    let mut restarts = vec![0u32; n];
    tracing::info!(run = %run, robots = n, "spawned the simulator and the robots");

    let mut phases: Vec<Option<Phase>> = vec![None; n];
    let mut epochs: Vec<Option<crate::protocol::Stamp>> = vec![None; n];
    let mut sim_time_s = 0.0;
    let mut run_over = false;
    let mut ending = Ending::Completed;
    let mut sim_spawned = !options.gate;
    let mut timings = Timings {
        robots: n,
        ..Timings::default()
    };
    let mut first_world: Option<Instant> = None;
    let mut path_arrivals: Vec<Option<(u32, Instant)>> = vec![None; n];
    let mut memory_taken = false;
    let mut world_source: Option<u128> = None;
    let end = run_until_error(
        &[world_in.listener(), paths_in.listener()],
        None,
        Duration::from_millis(100),
        |_| -> Result<Flow, RuntimeError> {
            status_in.drain(|s| {
                let newest = (s.robot as usize)
                    .checked_sub(1)
                    .and_then(|r| epochs.get(r).copied().flatten());
                // For the progress line only: the newest status of whichever process.
                let _ = newest;
                match validate_status(&s, &scenario.grid, n, None) {
                    Ok(s) => {
                        phases[s.robot] = Some(s.phase);
                        epochs[s.robot] = Some(s.stamp);
                    }
                    Err(e) => log_rejected("status", &e),
                }
            })?;
            world_in.drain_with_origin(|origin, h, bodies| {
                // The simulator's samples only (the first world publisher heard).
                if *world_source.get_or_insert(origin) != origin {
                    return;
                }
                sim_time_s = h.sim_time_s;
                run_over |= h.flags & WORLD_RUN_OVER != 0;
                // The robots' planning gate (`--wait-for-sim`) opens with this sample.
                if crate::protocol::every_body_driven(bodies) {
                    first_world.get_or_insert_with(Instant::now);
                }
            })?;
            paths_in.drain(|h, _| {
                let r = (h.robot as usize).wrapping_sub(1);
                if let Some(slot) = path_arrivals.get_mut(r) {
                    if slot.is_none_or(|(e, _)| h.epoch >= e) {
                        *slot = Some((h.epoch, Instant::now()));
                    }
                }
            })?;
            if !sim_spawned && phases.iter().all(Option::is_some) {
                timings.all_connected_ms = spawned.elapsed().as_secs_f64() * 1e3;
                children.spawn("fleet-sim", &mut sim)?;
                sim_spawned = true;
            }
            let all_planned = phases.iter().all(|p| p.is_some_and(Phase::has_final_plan));
            if all_planned && !memory_taken {
                memory_taken = true;
                let memory = children.robot_memory();
                let mean = |kib: fn(&ProcessMemory) -> u64| {
                    memory.iter().map(kib).sum::<u64>() as f64 / memory.len().max(1) as f64
                };
                timings.rss_kib_max = memory.iter().map(|m| m.rss_kib).max().unwrap_or(0);
                timings.rss_kib_mean = mean(|m| m.rss_kib);
                timings.pss_kib_mean = mean(|m| m.pss_kib);
                timings.private_kib_mean = mean(|m| m.private_kib);
            }
            progress.show(&phases, sim_time_s);
            for (name, status) in children.newly_exited() {
                let Some(id) = name
                    .strip_prefix("fleet-robot ")
                    .and_then(|i| i.parse().ok())
                else {
                    continue;
                };
                let id: usize = id;
                if status.success() || run_over {
                    continue;
                }
                let r = id - 1;
                let allowed = options.restart == RestartPolicy::OnFailure
                    && restarts[r] < options.max_restarts;
                if allowed {
                    restarts[r] += 1;
                    tracing::warn!(robot = id, status = %status, restart = restarts[r], "a robot process died; starting it again");
                    children.spawn(&name, &mut robot_command(id))?;
                } else {
                    tracing::warn!(robot = id, status = %status, "a robot process died; not restarting it");
                }
            }
            if children.exited("fleet-sim").is_some() {
                if !run_over && !result_file.exists() {
                    ending = Ending::SimulatorFailed;
                }
                return Ok(Flow::Stop);
            }
            if started.elapsed() > options.timeout {
                ending = Ending::TimedOut;
                return Ok(Flow::Stop);
            }
            Ok(Flow::Continue)
        },
    );
    let end = end?;
    if end == LoopEnd::Signal {
        ending = Ending::Interrupted;
        // Ctrl-C reached the terminal's session, but the simulator is in its own, and a
        // SIGINT or SIGTERM sent to the supervisor alone reaches no child: pass it on to
        // all, so each leaves by itself and removes its own files.
        children.interrupt_all();
    }
    if let (Some(first), Some(last)) = (
        first_world,
        path_arrivals.iter().flatten().map(|(_, t)| *t).max(),
    ) {
        timings.connected_to_last_path_ms =
            last.saturating_duration_since(first).as_secs_f64() * 1e3;
    }
    // The robots leave by themselves once the simulator says the run is over, or once it
    // has gone silent; give them a moment, then stop whoever is left.
    // Interrupted, they were told to stop and do so within a pass; a timed-out run may have
    // hung processes, which are killed at once.
    let grace = match ending {
        Ending::Completed | Ending::SimulatorFailed => Duration::from_secs(5),
        Ending::Interrupted => Duration::from_secs(2),
        Ending::TimedOut => Duration::from_millis(200),
    };
    children.wait_all(grace);
    // (A timed-out run's killing is worth a warning: its processes did not finish in time.)
    children.kill_all(ending == Ending::Interrupted);
    progress.finish();
    let cut_short = matches!(ending, Ending::Interrupted | Ending::TimedOut);
    // A run cut short ends its processes itself: their exit says nothing.
    let failed_children = if cut_short {
        Vec::new()
    } else {
        children.failures()
    };
    let sim_result: Option<SimResult> = std::fs::read_to_string(&result_file)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok());
    let mut summary = Summary::new(
        scenario,
        sim_result.as_ref(),
        &phases,
        started.elapsed().as_secs_f64(),
    );
    summary.set_restarts(&restarts);
    for (name, code) in failed_children {
        tracing::warn!(process = %name, code = ?code, "a process failed");
    }
    Ok((summary, ending, timings))
}

/// The supervisor's name of robot `id`'s process.
fn robot_name(id: usize) -> String {
    format!("fleet-robot {id}")
}

fn absolute(path: &Path) -> PathBuf {
    std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf())
}

/// Removes the run's shared memory and directory when dropped.
struct NamespaceGuard(RunNamespace);

impl Drop for NamespaceGuard {
    fn drop(&mut self) {
        let removed = self.0.remove();
        tracing::debug!(run = %self.0.name, removed, "removed the run's files");
    }
}

/// Live progress: a redrawn line on a terminal, a log line per change otherwise.
struct Progress {
    terminal: bool,
    /// On a terminal, every other line of the run goes above the progress line (`None` if
    /// the relay could not start: then lines may land on the end of the progress line).
    screen: Option<terminal::Screen>,
    last: Option<(usize, usize, usize, usize)>,
    last_draw: Option<Instant>,
}

impl Progress {
    fn new(terminal: bool) -> Self {
        let terminal = terminal && std::io::stderr().is_terminal();
        let screen = if terminal {
            terminal::Screen::start()
                .inspect_err(|e| tracing::warn!(error = %e, "cannot relay the run's lines above the progress line"))
                .ok()
        } else {
            None
        };
        Self {
            terminal,
            screen,
            last: None,
            last_draw: None,
        }
    }

    fn show(&mut self, phases: &[Option<Phase>], sim_time_s: f64) {
        let count = |f: &dyn Fn(Phase) -> bool| phases.iter().flatten().filter(|p| f(**p)).count();
        let planned = count(&|p| p == Phase::Planned || p.has_final_plan());
        let moving = count(&|p| p == Phase::Executing);
        let arrived = count(&|p| p == Phase::Arrived);
        let stuck = count(&|p| p == Phase::NoPath || p == Phase::Failed);
        let now = (planned, moving, arrived, stuck);
        let n = phases.len();
        if self.terminal {
            if self
                .last_draw
                .is_none_or(|t| t.elapsed() >= Duration::from_millis(100))
            {
                let text = format!(
                    "planned {planned}/{n}  moving {moving}  arrived {arrived}/{n}  \
                     no path/failed {stuck}  sim {sim_time_s:.1} s"
                );
                match &self.screen {
                    Some(screen) => screen.progress(text),
                    None => eprint!("\r\x1b[2K{text}"),
                }
                self.last_draw = Some(Instant::now());
            }
        } else if self.last != Some(now) {
            eprintln!(
                "fleet up: planned {planned}/{n}, moving {moving}, arrived {arrived}/{n}, \
                 no path/failed {stuck}, sim {sim_time_s:.1} s"
            );
        }
        self.last = Some(now);
    }

    /// Ends the progress line; on a terminal, once every child has gone (they write
    /// through the relay until then).
    fn finish(self) {
        match self.screen {
            Some(screen) => drop(screen),
            None if self.terminal => eprintln!(),
            None => {}
        }
    }
}
