//! The runtime's processes: the loops of `fleet-robot` and `fleet-sim`, which wire the pure
//! [`crate::robot::Agent`] and [`crate::sim::World`] to the [`crate::bus`]. Each loop sleeps
//! in a WaitSet, drains and validates what arrived, steps its state machine, and sends what
//! it decided. The binaries in bin/ only parse arguments and call [`robot::run`] or
//! [`sim::run`].

pub mod robot;
pub mod sim;

use std::path::{Path, PathBuf};

use crate::bus::{BusError, RunNamespace};
use crate::map::{Scenario, ScenarioError};
use crate::protocol::{BodyPose, PathContext, Rejected, WorldHeader};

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
    #[error("the run did not end within {seconds:.0} s of sim time")]
    SimTimeLimit { seconds: f64 },
    #[error("{path}: {message}")]
    Output { path: PathBuf, message: String },
}

impl RuntimeError {
    /// 2 for bad input, 1 for everything else (DESIGN.md exit codes).
    pub fn exit_code(&self) -> u8 {
        match self {
            RuntimeError::Scenario(_) | RuntimeError::Usage(_) => 2,
            RuntimeError::Bus(BusError::BadRunName { .. }) => 2,
            _ => 1,
        }
    }
}

/// The scenario a process runs: the file, or the embedded maze1 when none is given.
pub fn load_scenario(config: Option<&Path>) -> Result<Scenario, ScenarioError> {
    match config {
        Some(path) => crate::map::read_scenario(path),
        None => Ok(Scenario::default_scenario()),
    }
}

/// Joins the run `name`: loads its iceoryx2 config as the process's global one.
pub fn enter_run(name: &str) -> Result<(RunNamespace, crate::bus::Config), BusError> {
    let ns = RunNamespace::for_run(name)?;
    let config = ns.enter()?;
    Ok((ns, config))
}

/// What every received path is checked against, owned.
pub(crate) struct Validation {
    pub grid: crate::map::Grid,
    pub starts: Vec<crate::map::CellIndex>,
    pub max_path_len: usize,
}

impl Validation {
    pub fn new(scenario: &Scenario, max_path_len: usize) -> Self {
        Self {
            starts: scenario
                .robots
                .iter()
                .map(|r| scenario.grid.index(r.start))
                .collect(),
            grid: scenario.grid.clone(),
            max_path_len,
        }
    }

    pub fn context(&self) -> PathContext<'_> {
        PathContext {
            grid: &self.grid,
            starts: &self.starts,
            max_path_len: self.max_path_len,
        }
    }
}

/// Logs a dropped message.
pub(crate) fn log_rejected(what: &'static str, error: &Rejected) {
    tracing::warn!(message = what, reason = %error, "dropped an invalid message");
}

/// The newest world sample, copied out of shared memory.
#[derive(Debug, Clone, Default)]
pub(crate) struct WorldView {
    pub header: WorldHeader,
    pub bodies: Vec<BodyPose>,
}
