//! The simulated world: differential-drive bodies, walls, scripted moving obstacles, contact
//! detection, the wheel-command watchdog, and the run trace.
//!
//! This layer is pure apart from the trace file: the caller (the `fleet-sim` process, or a
//! test) owns the clock and calls [`World::step`] with the time to advance, so the same
//! world runs at any speed factor and in tests without processes. Bodies move with
//! [`crate::control::DiffDrive::integrate`], the same kinematics the robots plan their wheel
//! speeds with.

mod collision;
mod events;
mod obstacle;
mod recorder;
mod trace_file;
mod world;

pub use collision::{disc_square_distance_m, Contact};
pub use events::{BodyId, SimEvent, SimEventKind};
pub use obstacle::ObstacleTrack;
pub use recorder::{TraceRecorder, DEFAULT_FRAME_INTERVAL_S};
pub use trace_file::{decode_trace, encode_trace, read_trace, write_trace, TRACE_LIMIT_BYTES};
pub use world::{SimSettings, World};

/// Everything that can go wrong in this layer.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("a wheel command names robot index {robot}, but the world has {count} robots")]
    UnknownRobot { robot: usize, count: usize },
    #[error("robot index {robot}'s wheel command ({left_rad_s}, {right_rad_s}) is not finite")]
    BadWheels {
        robot: usize,
        left_rad_s: f64,
        right_rad_s: f64,
    },
    #[error("robot index {robot}'s wheel command is for sim time {time_s}, not a finite number")]
    BadCommandTime { robot: usize, time_s: f64 },
    #[error("{name} is {value}, but it must be a positive number")]
    BadSetting { name: &'static str, value: f64 },
    #[error("the body cannot be simulated: {source}")]
    BadBody { source: crate::control::ParamError },
    #[error("{path}: cannot write the trace: {source}")]
    TraceWrite {
        path: String,
        source: std::io::Error,
    },
    #[error("cannot encode the trace: {source}")]
    TraceEncode { source: bincode::error::EncodeError },
    #[error("{path}: cannot read the trace: {source}")]
    TraceRead {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: not a fleet run trace (bincode): {source}")]
    TraceDecode {
        path: String,
        source: bincode::error::DecodeError,
    },
    #[error("{path}: the trace ends after {read} of {len} bytes; the file is not one trace")]
    TraceTrailingBytes {
        path: String,
        read: usize,
        len: usize,
    },
    #[error("{path}: the trace has version {found}, but this fleet reads version {expected}")]
    TraceVersion {
        path: String,
        found: u32,
        expected: u32,
    },
}
