//! `fleet up`'s supervisor: creates the run namespace, spawns `fleet-sim` and one
//! `fleet-robot` per robot, watches them over the bus (status, paths, world) and as child
//! processes, shows progress, ends the run when every robot has arrived or given up (or on
//! Ctrl-C), removes the run's shared-memory files and returns the [`Summary`].
//!
//! Every child is owned by a [`Children`] guard that kills what is still running when it is
//! dropped, so no process outlives the supervisor, also on an error path.

mod children;
mod events;

mod summary;
mod terminal;

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use crate::bus::{run_until_error, Bus, Flow, Inlet, Ipc, LoopEnd, Role, RunNamespace};
use crate::map::Scenario;
use crate::protocol::{
    every_body_driven, validate_world, Phase, RobotState, RunShape, WorldHeader,
};
use crate::runtime::sim::SimResult;
use crate::runtime::sim::{DEFAULT_FAILURE_TIMEOUT, DEFAULT_REJOIN_WAIT};
use crate::runtime::RuntimeError;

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
    /// Write the run's events here (JSON lines, see `fleet up --events`).
    pub events: Option<PathBuf>,
    /// Where the run folders are (default [`crate::bus::DEFAULT_RUN_BASE`]); passed on to
    /// every process.
    pub run_dir: Option<std::path::PathBuf>,
    /// Planner settings for `fleet-sim`, which hosts the schedule that every robot plans
    /// against (and says in it how they plan).
    pub planning_args: Vec<String>,
    /// Wall-time limit of the whole run.
    pub timeout: Duration,
    /// Draw progress on the terminal (when standard error is one).
    pub progress: bool,
    /// Benchmark mode: measure the planning pipeline (the memory of the robot processes once
    /// all have planned; the times are taken in every run).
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
            events: None,
            run_dir: None,
            planning_args: Vec::new(),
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
    /// From the moment every robot had joined and the first turn rang to the publication of
    /// the first world sample that says the plan of generation 0 is final (both as the
    /// simulator stamped its samples).
    pub connected_to_last_path_ms: f64,
    /// Robot processes' resident set size once all had planned, KiB.
    pub rss_kib_mean: f64,
    pub rss_kib_max: u64,
    /// Their proportional set size then (each shared page divided among the processes that
    /// map it: the code, and the shared memory every robot maps), KiB.
    pub pss_kib_mean: f64,
    /// Their private memory then (pages no other process maps), KiB.
    pub private_kib_mean: f64,
    /// Spawn of the first robot to every robot joined (the simulator's stamp).
    pub all_connected_ms: f64,
    /// Open file descriptors per robot process once all had planned.
    pub fds_mean: f64,
    pub fds_max: u64,
    /// The simulator's open file descriptors then.
    pub sim_fds: u64,
    /// The run's files in /dev/shm then.
    pub shm_files: usize,
    /// How far the machine's available memory (MemAvailable) fell below what it was before
    /// the run, at its lowest while the run lasted, MB.
    pub memory_drop_mb: f64,
    /// Spawn of the first robot to every robot done (arrived, no path, or lost).
    pub all_done_ms: f64,
    /// From the first world sample that said the run is over (as the supervisor took it) to
    /// the last process gone, or to the end of the grace when some were still there.
    pub run_over_to_all_exited_ms: f64,
    /// Processes still running when the grace after the run was over, killed.
    pub killed_at_end: usize,
}

/// The machine's available memory (`MemAvailable` of /proc/meminfo), kB.
fn mem_available_kb() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    text.lines()
        .find_map(|l| l.strip_prefix("MemAvailable:"))
        .and_then(|rest| rest.split_whitespace().next())
        .and_then(|kb| kb.parse().ok())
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

/// What the supervisor sees of the run on the bus: every robot's phase (which the world
/// sample relays), the clock, and the moments the benchmark times are taken at.
struct Watch {
    events: events::EventLog,
    phases: Vec<Option<Phase>>,
    sim_time_s: f64,
    /// When the supervisor took the first world sample that said the run is over.
    run_over_at: Option<Instant>,
    /// The simulator's world publisher (the first heard).
    sim: Option<u32>,
    /// When every robot had joined and the first turn was rung, as the world samples say (ns
    /// since the Unix epoch).
    all_connected: Option<u64>,
    /// The first world sample that said the plan of generation 0 was final.
    planned: Option<u64>,
    /// What the newest world sample showed, for a summary without the simulator's result
    /// (a run cut short): collisions so far, the least clearance, the bodies on their goals.
    seen: summary::Seen,
    goals: Vec<crate::map::Cell>,
    cell_m: f64,
}

impl Watch {
    fn new(scenario: &Scenario, events: events::EventLog) -> Self {
        let robots = scenario.robots.len();
        Self {
            seen: summary::Seen::default(),
            goals: scenario.robots.iter().map(|r| r.goal).collect(),
            cell_m: scenario.cell_m,
            events,
            phases: vec![None; robots],
            sim_time_s: 0.0,
            run_over_at: None,
            sim: None,
            all_connected: None,
            planned: None,
        }
    }

    fn take(
        &mut self,
        world_in: &Inlet<Ipc, [RobotState], WorldHeader>,
    ) -> Result<(), RuntimeError> {
        let n = self.phases.len();
        world_in.drain(|origin, h, robots| {
            let pid = crate::bus::sender_pid(origin);
            if *self.sim.get_or_insert(pid) != pid || validate_world(h, robots, n).is_err() {
                return;
            }
            self.sim_time_s = h.sim_time_s;
            if h.run_over() && self.run_over_at.is_none() {
                self.run_over_at = Some(Instant::now());
            }
            self.events.world(h, robots);
            for (slot, r) in self.phases.iter_mut().zip(robots) {
                *slot = r.phase().filter(|_| r.owner != 0 || r.is_lost());
            }
            if every_body_driven(robots) && h.planning_began_unix_ns != 0 {
                self.all_connected.get_or_insert(h.planning_began_unix_ns);
            }
            if h.generation == 0 && h.schedule_final != 0 {
                self.planned.get_or_insert(h.published_unix_ns);
            }
            self.seen.collisions = h.collisions as usize;
            self.seen.min_clearance_m = (h.min_clearance_m >= 0.0).then_some(h.min_clearance_m);
            self.seen.on_goal = robots
                .iter()
                .zip(&self.goals)
                .enumerate()
                .filter(|(_, (r, goal))| {
                    let at = nalgebra::Point2::new(r.x_m, r.y_m);
                    crate::control::stands_on(at, **goal, self.cell_m)
                })
                .map(|(i, _)| i + 1)
                .collect();
        })?;
        Ok(())
    }
}

/// Runs the fleet to the end. `scenario` is what `options.config` holds (already checked).
pub fn up(
    scenario: &Scenario,
    options: &UpOptions,
) -> Result<(Summary, Ending, Timings), RuntimeError> {
    let started = Instant::now();
    let n = scenario.robots.len();
    crate::runtime::limits::raise_file_limit(n)?;
    crate::runtime::limits::check_shm_space(n, scenario.grid.len())?;
    let run = options.run.clone().unwrap_or_else(fresh_run_name);
    let ns = RunNamespace::for_run(&run, options.run_dir.as_deref())?;
    // A name in use is refused, before anything of it is touched.
    ns.claim()?;
    // Whatever happens below, the run's files go when this guard does (children first).
    let _cleanup = NamespaceGuard(ns.clone());
    let config = ns.enter()?;
    let shape = RunShape::new(n, &scenario.grid);
    let bus = Bus::<Ipc>::join(&config, "supervisor", shape, Role::Watcher)?;
    let world_in = bus.world_inlet()?;

    let launcher = Launcher::new(&run, options, ns.dir.join("sim-result.json"))?;
    // Before any child starts: on a terminal, the children's standard error is the relay
    // that keeps their lines off the progress line.
    let progress = Progress::new(options.progress);
    let mut children = Children::default();
    children.spawn("fleet-sim", &mut launcher.simulator())?;
    let spawned = Instant::now();
    let spawned_unix_ns = crate::protocol::unix_now_ns();
    for robot in &scenario.robots {
        children.spawn(&robot_name(robot.id), &mut launcher.robot(robot.id))?;
    }
    let announced: Vec<(usize, u32)> = children
        .pids("fleet-robot ")
        .into_iter()
        .filter_map(|(name, pid)| Some((robot_id(&name)?, pid)))
        .collect();
    tracing::info!(run = %run, robots = n, "spawned the simulator and the robots");

    let events =
        events::EventLog::create(options.events.as_deref(), started).map_err(|source| {
            RuntimeError::Output {
                path: options.events.clone().unwrap_or_default(),
                what: "events",
                source,
            }
        })?;
    let mut supervision = Supervision {
        options,
        launcher,
        children,
        watch: Watch::new(scenario, events),
        progress,
        restarts: vec![0; n],
        announced,
        started,
        spawned,
        spawned_unix_ns,
        memory: MemoryWatch::new(options.gate),
        timings: Timings {
            robots: n,
            ..Timings::default()
        },
        robots_measured: false,
        told_shm_full: false,
        ending: Ending::Completed,
    };
    let end = run_until_error(
        &[world_in.listener()],
        None,
        Duration::from_millis(100),
        |_| supervision.pass(&world_in, &bus, &ns),
    )?;
    Ok(supervision.finish(end, scenario))
}

/// How the supervisor starts its children: the binaries beside it and the arguments every
/// process of the run takes.
struct Launcher {
    sim_bin: PathBuf,
    robot_bin: PathBuf,
    /// `--run RUN [--run-dir DIR] [--config FILE]`.
    common: Vec<String>,
    sim_args: Vec<String>,
    result_file: PathBuf,
}

impl Launcher {
    fn new(run: &str, options: &UpOptions, result_file: PathBuf) -> Result<Self, RuntimeError> {
        let mut common = vec!["--run".to_string(), run.to_string()];
        if let Some(dir) = &options.run_dir {
            common.push("--run-dir".to_string());
            common.push(absolute(dir).display().to_string());
        }
        if let Some(path) = &options.config {
            common.push("--config".to_string());
            common.push(absolute(path).display().to_string());
        }
        let rejoin_wait = match options.restart {
            RestartPolicy::OnFailure => DEFAULT_REJOIN_WAIT,
            RestartPolicy::Never => Duration::ZERO,
        };
        let mut sim_args = vec![
            "--speed".to_string(),
            options.speed.to_string(),
            "--result".to_string(),
            result_file.display().to_string(),
            "--failure-timeout".to_string(),
            options.failure_timeout.as_secs_f64().to_string(),
            "--rejoin-wait".to_string(),
            rejoin_wait.as_secs_f64().to_string(),
        ];
        sim_args.extend(options.planning_args.iter().cloned());
        if let Some(trace) = &options.trace {
            sim_args.push("--trace".to_string());
            sim_args.push(absolute(trace).display().to_string());
        }
        Ok(Self {
            sim_bin: sibling_binary("fleet-sim")?,
            robot_bin: sibling_binary("fleet-robot")?,
            common,
            sim_args,
            result_file,
        })
    }

    /// `fleet-sim`, in a session of its own (see `own_session`).
    fn simulator(&self) -> Command {
        let mut sim = Command::new(&self.sim_bin);
        sim.args(&self.common).args(&self.sim_args);
        own_session(&mut sim);
        sim
    }

    fn robot(&self, id: usize) -> Command {
        let mut robot = Command::new(&self.robot_bin);
        robot.args(&self.common).arg("--id").arg(id.to_string());
        robot
    }
}

/// The machine's available memory over a benchmark run (`None`: not measured).
struct MemoryWatch {
    before: Option<u64>,
    least: Option<u64>,
}

impl MemoryWatch {
    fn new(measure: bool) -> Self {
        let before = if measure { mem_available_kb() } else { None };
        Self {
            before,
            least: before,
        }
    }

    fn sample(&mut self) {
        if self.before.is_some() {
            self.least = self.least.min(mem_available_kb());
        }
    }

    fn drop_mb(&self) -> f64 {
        match (self.before, self.least) {
            (Some(before), Some(least)) => before.saturating_sub(least) as f64 / 1e3,
            _ => 0.0,
        }
    }
}

/// The supervisor's state over a run: its children, what it has seen on the bus, and what
/// it has measured.
struct Supervision<'a> {
    options: &'a UpOptions,
    launcher: Launcher,
    children: Children,
    watch: Watch,
    progress: Progress,
    restarts: Vec<u32>,
    /// Robot processes spawned whose `started` event is not written yet: (robot id, pid).
    announced: Vec<(usize, u32)>,
    started: Instant,
    /// The first robot's spawn.
    spawned: Instant,
    /// The same on the real-time clock, which world samples are stamped with.
    spawned_unix_ns: u64,
    memory: MemoryWatch,
    timings: Timings,
    robots_measured: bool,
    /// The supervisor said that /dev/shm is full (a robot died of SIGBUS).
    told_shm_full: bool,
    ending: Ending,
}

impl Supervision<'_> {
    /// One pass of the supervisor's loop: what the bus and the children say, and whether
    /// the run goes on.
    fn pass(
        &mut self,
        world_in: &Inlet<Ipc, [RobotState], WorldHeader>,
        bus: &Bus<Ipc>,
        ns: &RunNamespace,
    ) -> Result<Flow, RuntimeError> {
        for (id, pid) in self.announced.drain(..) {
            let restart = self.restarts[id - 1];
            self.watch.events.write(
                "started",
                Some(id - 1),
                serde_json::json!({ "pid": pid, "restart": restart }),
            );
        }
        self.watch.take(world_in)?;
        self.memory.sample();
        let phases = &self.watch.phases;
        if self.timings.all_done_ms == 0.0
            && phases
                .iter()
                .all(|p| p.is_some_and(|p| p.is_final() || p == Phase::Lost))
        {
            self.timings.all_done_ms = self.spawned.elapsed().as_secs_f64() * 1e3;
        }
        if !self.robots_measured
            && phases
                .iter()
                .all(|p| p.is_some_and(|p| p.has_final_plan() || p == Phase::Lost))
        {
            self.robots_measured = true;
            self.measure_processes(ns);
        }
        self.progress
            .show(&self.watch.phases, self.watch.sim_time_s);
        if self.restart_the_dead()? {
            // Nobody scans for dead nodes when a node starts (see `Bus::join`): what a
            // dead robot left behind goes now.
            let census = bus.node_census();
            tracing::debug!(removed = census.dead.len(), "removed dead nodes' resources");
        }
        if self.children.exited("fleet-sim").is_some() {
            if self.watch.run_over_at.is_none() && !self.launcher.result_file.exists() {
                self.ending = Ending::SimulatorFailed;
            }
            return Ok(Flow::Stop);
        }
        if self.started.elapsed() > self.options.timeout {
            self.ending = Ending::TimedOut;
            return Ok(Flow::Stop);
        }
        Ok(Flow::Continue)
    }

    /// The robot processes' memory and fds, the simulator's fds and the run's files, once
    /// every robot holds its plan.
    fn measure_processes(&mut self, ns: &RunNamespace) {
        let memory = self.children.robot_memory();
        let mean = |kib: fn(&ProcessMemory) -> u64| {
            memory.iter().map(kib).sum::<u64>() as f64 / memory.len().max(1) as f64
        };
        let t = &mut self.timings;
        t.rss_kib_max = memory.iter().map(|m| m.rss_kib).max().unwrap_or(0);
        t.rss_kib_mean = mean(|m| m.rss_kib);
        t.pss_kib_mean = mean(|m| m.pss_kib);
        t.private_kib_mean = mean(|m| m.private_kib);
        t.fds_mean = mean(|m| m.fds);
        t.fds_max = memory.iter().map(|m| m.fds).max().unwrap_or(0);
        t.sim_fds = self
            .children
            .pids("fleet-sim")
            .first()
            .map_or(0, |(_, pid)| ProcessMemory::of(*pid).map_or(0, |m| m.fds));
        t.shm_files = ns.shm_files().len();
    }

    /// Robot processes that died since the last pass, started again where the policy
    /// allows. Whether any died.
    fn restart_the_dead(&mut self) -> Result<bool, RuntimeError> {
        let mut died = false;
        for (name, status) in self.children.newly_exited() {
            let Some(id) = robot_id(&name) else {
                continue;
            };
            if status.success() || self.watch.run_over_at.is_some() {
                continue;
            }
            died = true;
            self.watch.events.write(
                "died",
                Some(id - 1),
                serde_json::json!({ "status": status.to_string() }),
            );
            self.explain_bus_error(id, status);
            let r = id - 1;
            let allowed = self.options.restart == RestartPolicy::OnFailure
                && self.restarts[r] < self.options.max_restarts;
            if !allowed {
                tracing::warn!(robot = id, status = %status, "a robot process died; not restarting it");
                continue;
            }
            self.restarts[r] += 1;
            tracing::warn!(robot = id, status = %status, restart = self.restarts[r], "a robot process died; starting it again");
            self.children.spawn(&name, &mut self.launcher.robot(id))?;
            if let Some((_, pid)) = self.children.pids(&name).last() {
                self.announced.push((id, *pid));
            }
        }
        Ok(died)
    }

    /// A robot process that dies of SIGBUS touched shared memory the kernel could not back:
    /// /dev/shm is full (or its size limit reached). Said once a run, with how full it is.
    fn explain_bus_error(&mut self, id: usize, status: std::process::ExitStatus) {
        use std::os::unix::process::ExitStatusExt;
        if self.told_shm_full || status.signal() != Some(rustix::process::Signal::BUS.as_raw()) {
            return;
        }
        self.told_shm_full = true;
        let free_mb = crate::runtime::limits::shm_free_bytes()
            .map_or("?".to_string(), |bytes| (bytes >> 20).to_string());
        tracing::error!(
            robot = id,
            "a robot process died of SIGBUS: its shared memory could not be backed, so \
             /dev/shm is full ({free_mb} MB free now); free it or make it larger \
             (mount -o remount,size=... /dev/shm)"
        );
    }

    /// Ends the run: the children told to stop where they were not done, given their grace,
    /// and the rest killed; then the summary.
    fn finish(mut self, end: LoopEnd, scenario: &Scenario) -> (Summary, Ending, Timings) {
        if end == LoopEnd::Signal {
            self.ending = Ending::Interrupted;
        }
        // Interrupted: Ctrl-C reached the terminal's session, but the simulator is in its
        // own, and a SIGINT or SIGTERM sent to the supervisor alone reaches no child: it is
        // passed on to all, so each leaves by itself and removes its own files. Timed out:
        // asked to stop, the simulator writes what it saw (collisions, clearance, phases)
        // before it leaves; a hung process is killed after the grace below.
        if matches!(self.ending, Ending::Interrupted | Ending::TimedOut) {
            self.children.interrupt_all();
        }
        let t = &mut self.timings;
        t.memory_drop_mb = self.memory.drop_mb();
        // Timed by the samples' own stamps: the supervisor may drain a sample long after it
        // was published (a sample without news for the robots wakes nobody).
        if let Some(connected) = self.watch.all_connected {
            t.all_connected_ms = connected.saturating_sub(self.spawned_unix_ns) as f64 / 1e6;
            if let Some(planned) = self.watch.planned {
                t.connected_to_last_path_ms = planned.saturating_sub(connected) as f64 / 1e6;
            }
        }
        // The robots leave by themselves once the simulator says the run is over, or once
        // it has gone silent; give them a moment, then stop whoever is left. Interrupted,
        // they were told to stop and do so within a pass; a timed-out run may have hung
        // processes, which are killed after a short grace.
        let grace = match self.ending {
            Ending::Completed | Ending::SimulatorFailed => Duration::from_secs(5),
            Ending::Interrupted | Ending::TimedOut => Duration::from_secs(2),
        };
        self.children.wait_all(grace);
        if let Some(at) = self.watch.run_over_at {
            self.timings.run_over_to_all_exited_ms = at.elapsed().as_secs_f64() * 1e3;
        }
        self.timings.killed_at_end = self.children.running_count();
        // (A timed-out run's killing is worth a warning: its processes did not finish in time.)
        self.children.kill_all(self.ending == Ending::Interrupted);
        self.progress.finish();
        // A run cut short ends its processes itself: their exit says nothing.
        if !matches!(self.ending, Ending::Interrupted | Ending::TimedOut) {
            for (name, code) in self.children.failures() {
                tracing::warn!(process = %name, code = ?code, "a process failed");
            }
        }
        let sim_result: Option<SimResult> = std::fs::read_to_string(&self.launcher.result_file)
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok());
        let mut summary = Summary::new(
            scenario,
            sim_result.as_ref(),
            &self.watch.phases,
            &self.watch.seen,
            self.started.elapsed().as_secs_f64(),
        );
        summary.set_restarts(&self.restarts);
        (summary, self.ending, self.timings)
    }
}

/// The supervisor's name of robot `id`'s process.
fn robot_name(id: usize) -> String {
    format!("fleet-robot {id}")
}

/// The robot id of a supervisor's name of a robot process.
fn robot_id(name: &str) -> Option<usize> {
    name.strip_prefix("fleet-robot ")?.parse().ok()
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
