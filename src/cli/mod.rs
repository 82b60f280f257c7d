//! The `fleet` subcommands. Each takes its parsed arguments and returns the exit code, or a
//! [`CliError`] whose one-line message the binary prints. Exit codes (DESIGN.md):
//! 0 success, 1 a failure (an invalid solution, a collision, a crashed run), 2 bad input,
//! 3 some goal unreachable.

pub mod args;
pub mod bench;
mod instance;
pub mod plan;
pub mod render;
pub mod up;
pub mod validate;

use std::path::PathBuf;

pub use instance::{load_instance, LoadedInstance};

use crate::map::{MapError, ScenarioError};
use crate::output::OutputError;
use crate::render::RenderError;
use crate::runtime::RuntimeError;

/// Success: everything planned, valid, arrived or written.
pub const EXIT_OK: u8 = 0;
/// A failure: an invalid solution, a collision, a crashed run, an output not written.
pub const EXIT_FAILURE: u8 = 1;
/// Bad input: a file, flag or output path; one line says which and where.
pub const EXIT_BAD_INPUT: u8 = 2;
/// Some robot unsolved (`fleet plan`) or some goal unreachable (`fleet up`).
pub const EXIT_UNSOLVED: u8 = 3;

/// Why a command could not do its job.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// A map, scen or scenario that does not parse (exit 2).
    #[error(transparent)]
    Input(#[from] MapError),
    /// A scenario file that does not parse or is out of range (exit 2).
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// An output path that cannot be written, found before the work (exit 2).
    #[error(transparent)]
    Output(#[from] OutputError),
    /// A flag that cannot be used (exit 2).
    #[error("{0}")]
    Usage(String),
    #[error("{}: cannot read the file: {source}", path.display())]
    Unreadable {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}:{line}: not a fleet solution: {source}", path.display())]
    NotASolution {
        path: PathBuf,
        line: usize,
        source: serde_json::Error,
    },
    #[error("{}: neither a solution (JSON) nor a run trace (bincode): {source}", path.display())]
    NeitherSolutionNorTrace {
        path: PathBuf,
        source: bincode::error::DecodeError,
    },
    #[error(
        "{}: the trace ends after {read} of {len} bytes; the file is not one trace",
        path.display()
    )]
    TraceTrailingBytes {
        path: PathBuf,
        read: usize,
        len: usize,
    },
    #[error(
        "{}: the solution carries no map rows and its map {map:?} is not a file here; name it \
         with --map M.map",
        path.display()
    )]
    NoMap { path: PathBuf, map: String },
    /// A figure that cannot be drawn from `path` (bad input, exit 2) or made (exit 1).
    #[error("{}: {source}", path.display())]
    Render { path: PathBuf, source: RenderError },
    /// An output that could not be written (exit 1).
    #[error("{}: cannot write the file: {source}", path.display())]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    /// `fleet up`'s run could not be started or carried out (its own exit code).
    #[error(transparent)]
    Run(#[from] RuntimeError),
    /// A `fleet bench --lacam3-results` file that does not parse (exit 2).
    #[error("{}:{line}: not a fleet bench results file: {source}", path.display())]
    NotBenchResults {
        path: PathBuf,
        line: usize,
        source: serde_json::Error,
    },
    /// A `fleet bench --lacam3-results` file without an instance of the suite (exit 2).
    #[error("{}: no LaCAM3 figures for {map} with {agents} robots", path.display())]
    NoBaselineFigures {
        path: PathBuf,
        map: String,
        agents: usize,
    },
    /// The baseline planner `fleet bench` runs could not be started (exit 1).
    #[error("{}: cannot run LaCAM3: {source}", bin.display())]
    BaselineNotStarted {
        bin: PathBuf,
        source: std::io::Error,
    },
    /// The baseline planner ran and failed (exit 1).
    #[error("{}: LaCAM3 failed on {map} with {agents} robots ({status})", bin.display())]
    BaselineFailed {
        bin: PathBuf,
        map: String,
        agents: usize,
        status: std::process::ExitStatus,
    },
    /// The baseline planner's result file cannot be read or makes no sense (exit 1: the
    /// baseline misbehaved, not the user's input).
    #[error("{}: LaCAM3's result: {reason}", path.display())]
    BadBaselineResult { path: PathBuf, reason: String },
}

impl CliError {
    /// The exit code of this error: [`EXIT_BAD_INPUT`] or [`EXIT_FAILURE`].
    pub fn exit_code(&self) -> u8 {
        match self {
            CliError::Input(_)
            | CliError::Scenario(_)
            | CliError::Output(_)
            | CliError::Usage(_)
            | CliError::Unreadable { .. }
            | CliError::NotASolution { .. }
            | CliError::NeitherSolutionNorTrace { .. }
            | CliError::TraceTrailingBytes { .. }
            | CliError::NoMap { .. }
            | CliError::NotBenchResults { .. }
            | CliError::NoBaselineFigures { .. } => EXIT_BAD_INPUT,
            CliError::Render { source, .. } if source.is_bad_input() => EXIT_BAD_INPUT,
            CliError::Render { .. }
            | CliError::Write { .. }
            | CliError::BaselineNotStarted { .. }
            | CliError::BaselineFailed { .. }
            | CliError::BadBaselineResult { .. } => EXIT_FAILURE,
            CliError::Run(e) => e.exit_code(),
        }
    }
}

/// A clap value parser for `ID:SECS` (a robot id and a non-negative number of seconds).
pub fn parse_robot_seconds(text: &str) -> Result<(usize, f64), String> {
    let bad = || format!("`{text}` is not ID:SECS (a robot id and a number of seconds)");
    let (id, secs) = text.split_once(':').ok_or_else(bad)?;
    let id: usize = id.trim().parse().map_err(|_| bad())?;
    let secs: f64 = secs.trim().parse().map_err(|_| bad())?;
    if !(secs.is_finite() && secs >= 0.0) {
        return Err(bad());
    }
    Ok((id, secs))
}

/// Parses the process's arguments. A mistake in them is one line on standard error (what
/// clap says, without its usage block) and exit 2; `--help` and `--version` print as usual.
pub fn parse_args<T: clap::Parser>(program: &str) -> Result<T, std::process::ExitCode> {
    T::try_parse().map_err(|e| argument_error(program, &e))
}

fn argument_error(program: &str, e: &clap::Error) -> std::process::ExitCode {
    use clap::error::ErrorKind;
    match e.kind() {
        ErrorKind::DisplayHelp | ErrorKind::DisplayVersion => {
            let _ = e.print();
            std::process::ExitCode::SUCCESS
        }
        ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
            let _ = e.print();
            std::process::ExitCode::from(EXIT_BAD_INPUT)
        }
        _ => {
            crate::output::eprint_line(&argument_error_line(program, &e.render().to_string()));
            std::process::ExitCode::from(EXIT_BAD_INPUT)
        }
    }
}

/// clap's message as one line: its first paragraph, without the `error:` label.
fn argument_error_line(program: &str, rendered: &str) -> String {
    let first: Vec<&str> = rendered
        .lines()
        .map(str::trim)
        .take_while(|l| !l.is_empty())
        .collect();
    let text = first.join(" ");
    let text = text.strip_prefix("error:").unwrap_or(&text).trim();
    format!("{program}: {text} (see {program} --help)")
}

/// Logs to standard error, quiet by default (warnings only, and of iceoryx2 only errors);
/// `RUST_LOG` sets it instead, as a list of `level` and `target=level`
/// (`warn,fleet::runtime::sim=info`; iceoryx2's lines have the target
/// `iceoryx2_bb_loggers`). Every fleet binary calls this first, so all processes of a run
/// log alike. iceoryx2 warns of what fleet expects and handles (a peer's node gone, ports of
/// a process that died, a run's services removed as it ends): at the end of an interrupted
/// 128-robot run those warnings were 51 MB. (A target filter, not `EnvFilter`: its regular
/// expressions weigh half a megabyte of code in every robot process.)
pub fn init_logging() {
    use tracing_subscriber::layer::SubscriberExt;
    use tracing_subscriber::util::SubscriberInitExt;
    let filter = std::env::var("RUST_LOG")
        .ok()
        .and_then(|spec| spec.parse::<tracing_subscriber::filter::Targets>().ok())
        .unwrap_or_else(|| {
            tracing_subscriber::filter::Targets::new()
                .with_default(tracing::Level::WARN)
                .with_target("iceoryx2_bb_loggers", tracing::Level::ERROR)
        });
    let stderr_is_terminal = std::io::IsTerminal::is_terminal(&std::io::stderr());
    tracing_subscriber::registry()
        .with(
            tracing_subscriber::fmt::layer()
                .with_writer(std::io::stderr)
                .with_ansi(stderr_is_terminal),
        )
        .with(filter)
        .init();
}

/// Writes `text` to `path`, or to standard output for `-`.
pub(crate) fn write_output(path: &std::path::Path, text: &str) -> Result<(), CliError> {
    if path.as_os_str() == "-" {
        use std::io::Write;
        let mut out = std::io::stdout().lock();
        return out
            .write_all(text.as_bytes())
            .map_err(|source| CliError::Write {
                path: path.to_path_buf(),
                source,
            });
    }
    std::fs::write(path, text).map_err(|source| CliError::Write {
        path: path.to_path_buf(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser, Debug)]
    #[command(name = "demo")]
    struct Demo {
        #[arg(long)]
        run: String,
        #[arg(long, default_value_t = 1.0)]
        speed: f64,
    }

    fn line_for(args: &[&str]) -> String {
        let e = Demo::try_parse_from(args).unwrap_err();
        argument_error_line("demo", &e.render().to_string())
    }

    #[test]
    fn only_bad_input_exits_2() {
        let render = |source| CliError::Render {
            path: PathBuf::from("x.svg"),
            source,
        };
        assert_eq!(render(RenderError::NoRobots).exit_code(), EXIT_BAD_INPUT);
        let too_big = RenderError::TooManyPixels {
            width: 9000,
            height: 9000,
        };
        assert_eq!(render(too_big).exit_code(), EXIT_FAILURE);
        let write = CliError::Write {
            path: PathBuf::from("x.json"),
            source: std::io::Error::other("disk full"),
        };
        assert_eq!(write.exit_code(), EXIT_FAILURE);
        let gone = CliError::Run(RuntimeError::SimulatorGone { seconds: 5.0 });
        assert_eq!(gone.exit_code(), EXIT_FAILURE);
        let nowhere = crate::output::check_output_file(std::path::Path::new("/no/such/x.json"));
        assert_eq!(
            CliError::from(nowhere.unwrap_err()).exit_code(),
            EXIT_BAD_INPUT
        );
    }

    #[test]
    fn an_argument_mistake_is_one_line_that_names_it() {
        let missing = line_for(&["demo"]);
        assert_eq!(
            missing,
            "demo: the following required arguments were not provided: --run <RUN> \
             (see demo --help)"
        );
        let bad = line_for(&["demo", "--run", "r", "--speed", "abc"]);
        assert!(!bad.contains('\n'));
        assert!(
            bad.starts_with("demo: invalid value 'abc' for '--speed"),
            "{bad}"
        );
        let unknown = line_for(&["demo", "--run", "r", "--bogus"]);
        assert!(
            unknown.starts_with("demo: unexpected argument '--bogus' found"),
            "{unknown}"
        );
        assert!(!unknown.contains("Usage"), "{unknown}");
    }
}
