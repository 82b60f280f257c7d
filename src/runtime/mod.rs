//! The runtime's processes: the loops of `fleet-robot` and `fleet-sim`, which wire the pure
//! [`crate::robot::Agent`], [`crate::schedule::ScheduleHost`] and [`crate::sim::World`] to the
//! [`crate::bus`]. Each loop sleeps in a WaitSet, drains and validates what arrived, steps its
//! state machines, and sends what they decided. The binaries in bin/ only parse arguments
//! and call [`robot::run`] or [`sim::run`].

pub mod limits;
mod liveness;
mod pace;
mod rejections;
pub mod robot;
pub mod sim;

use std::path::{Path, PathBuf};

use crate::bus::{BusError, RunNamespace};
use crate::map::{Scenario, ScenarioError};

pub use liveness::{process_alive, Liveness, Silence};
pub use pace::Pace;
pub use rejections::Rejections;

/// Why a runtime process stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error(transparent)]
    Bus(#[from] BusError),
    #[error("{0}")]
    Usage(String),
    #[error("no world sample from the simulator for {seconds:.1} s: it is gone, stopping")]
    SimulatorGone { seconds: f64 },
    #[error(
        "robot {robot}: process {by} drives its body now, so this process ({incarnation}) stops"
    )]
    Replaced {
        robot: usize,
        by: u32,
        incarnation: u32,
    },
    #[error("robot {robot}: its path publisher had no sample free; the path could not go out")]
    PathNotSent { robot: usize },
    #[error("{0}")]
    Limit(String),
    /// A binary of the run is not beside the running one (an installation without it).
    #[error("cannot find `{name}` next to {}; build all binaries (cargo build --bins)", beside.display())]
    MissingBinary { name: String, beside: PathBuf },
    /// A process of the run could not be started (not bad input: the binary is there but
    /// the machine refused, say out of processes or memory).
    #[error("cannot start {name} ({}): {source}", program.display())]
    Spawn {
        name: String,
        program: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("the run did not end within {seconds:.0} s of sim time")]
    SimTimeLimit { seconds: f64 },
    #[error("{}: cannot write the {what}", path.display())]
    Output {
        path: PathBuf,
        what: &'static str,
        #[source]
        source: std::io::Error,
    },
}

impl RuntimeError {
    /// 2 for bad input, 1 for everything else (DESIGN.md exit codes).
    pub fn exit_code(&self) -> u8 {
        match self {
            RuntimeError::Scenario(_) | RuntimeError::Usage(_) => 2,
            RuntimeError::Bus(BusError::BadRunName { .. } | BusError::RunInUse { .. }) => 2,
            _ => 1,
        }
    }
}

/// The last line of a runtime process that failed with `e`: the error and its causes, and,
/// where the machine's limits are why (open files, /dev/shm), which limit and the fix.
pub fn failure_line(e: &RuntimeError) -> String {
    let line = error_chain(e);
    match e {
        RuntimeError::Scenario(_) | RuntimeError::Usage(_) | RuntimeError::Limit(_) => line,
        _ => match limits::exhausted() {
            Some(limit) => format!("{line}: {limit}"),
            None => line,
        },
    }
}

/// An error and every error below it, as one line (`what: why: why`).
pub fn error_chain(e: &dyn std::error::Error) -> String {
    let mut line = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        let text = s.to_string();
        if !line.ends_with(&text) {
            line.push_str(": ");
            line.push_str(&text);
        }
        source = s.source();
    }
    line
}

/// The scenario a process runs: the file, or the embedded maze1 when none is given.
pub fn load_scenario(config: Option<&Path>) -> Result<Scenario, ScenarioError> {
    match config {
        Some(path) => crate::map::read_scenario(path),
        None => Ok(Scenario::default_scenario()),
    }
}

/// Joins the run `name` under the run folder `base` (default [`crate::bus::DEFAULT_RUN_BASE`]):
/// loads its iceoryx2 config as the process's global one.
pub fn enter_run(
    name: &str,
    base: Option<&Path>,
) -> Result<(RunNamespace, crate::bus::Config), BusError> {
    let ns = RunNamespace::for_run(name, base)?;
    let config = ns.enter()?;
    Ok((ns, config))
}

/// The iceoryx2 node name of robot `id` run by process `incarnation`: the simulator tells a
/// dead process of a robot from its live successor by it.
pub fn robot_node_name(id: usize, incarnation: u32) -> String {
    format!("robot-{id}-{incarnation}")
}

/// The robot id and incarnation of a robot node name.
pub fn parse_robot_node_name(name: &str) -> Option<(usize, u32)> {
    let rest = name.strip_prefix("robot-")?;
    let (id, incarnation) = rest.split_once('-')?;
    Some((id.parse().ok()?, incarnation.parse().ok()?))
}
