//! `fleet up`: run the fleet, one process per robot (see [`crate::supervise`]).

use std::path::PathBuf;
use std::time::Duration;

use clap::Args;

use crate::supervise::{self, Ending, RestartPolicy, UpOptions};

use super::args::{Positive, Seconds};
use super::plan::{PlannerArg, PlanningArgs, SeparationArg};
use super::{write_output, CliError};

/// `fleet up`'s arguments.
#[derive(Debug, Clone, Args)]
pub struct UpArgs {
    /// A fleet scenario file (.toml); without one, the embedded maze1 demo runs.
    pub config: Option<PathBuf>,
    /// Sim seconds per wall second.
    #[arg(long, default_value = "1", value_parser = Positive, allow_negative_numbers = true)]
    pub speed: f64,
    /// Write the run summary (JSON) here (`-` for standard output).
    #[arg(long, value_name = "FILE")]
    pub summary: Option<PathBuf>,
    /// Write the run trace (bincode) here.
    #[arg(long, value_name = "FILE")]
    pub trace: Option<PathBuf>,
    /// Draw the run's figures and HTML replay into this directory.
    #[arg(long, value_name = "DIR")]
    pub render: Option<PathBuf>,
    /// Write the run as an MCAP file here, with Foxglove's schemas (docs/MCAP.md).
    #[arg(long, value_name = "FILE")]
    pub mcap: Option<PathBuf>,
    /// Write what happens in the run here, one JSON object a line (started, joined, planned,
    /// moving, lost, generation, rejoined, arrived, collision, died, clock, over).
    #[arg(long, value_name = "FILE")]
    pub events: Option<PathBuf>,
    /// Name the run (its iceoryx2 namespace); default: a fresh unique name.
    #[arg(long)]
    pub run: Option<String>,
    /// Where the run folders are (each run's iceoryx2 config and files); default
    /// /tmp/fleet-runs.
    #[arg(long, value_name = "DIR", env = "FLEET_RUN_DIR")]
    pub run_dir: Option<PathBuf>,
    /// Give up after this many wall seconds.
    #[arg(long, value_name = "SECS", default_value = "600", value_parser = Seconds::POSITIVE,
          allow_negative_numbers = true)]
    pub timeout: Duration,
    /// Benchmark the planning pipeline: start all robots, then the simulator, and write the
    /// timings (JSON) to this file.
    #[arg(long, value_name = "FILE")]
    pub timings: Option<PathBuf>,
    /// What to do when a robot process dies before the run is over: start it again (it
    /// rejoins from where its body stands), or leave it dead (the others plan around it).
    #[arg(long, value_enum, default_value_t = RestartArg::OnFailure)]
    pub restart: RestartArg,
    /// At most this many restarts per robot.
    #[arg(long, value_name = "N", default_value_t = 3)]
    pub max_restarts: u32,
    /// Declare a robot lost when it is silent this many wall seconds (a killed process is
    /// found sooner, among iceoryx2's dead nodes).
    #[arg(long, value_name = "SECS", default_value = "2", value_parser = Seconds::POSITIVE,
          allow_negative_numbers = true)]
    pub failure_timeout: Duration,
    #[command(flatten)]
    pub planning: PlanningArgs,
}

/// A file in the temporary folder that only this process names, removed when dropped.
struct ScratchFile(PathBuf);

impl ScratchFile {
    fn new(extension: &str) -> Self {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.subsec_nanos());
        Self(std::env::temp_dir().join(format!(
            "fleet-up-{}-{nanos}.{extension}",
            std::process::id()
        )))
    }
}

impl Drop for ScratchFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// `--restart`: whether the supervisor starts a dead robot process again.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RestartArg {
    /// Start it again, up to `--max-restarts` times.
    OnFailure,
    /// Leave it dead; the others plan around its body.
    Never,
}

/// The planner flags in `fleet-sim`'s syntax (the simulator hosts the schedule the robots
/// plan against, and says in it how they plan).
fn planning_args(p: &PlanningArgs) -> Result<Vec<String>, CliError> {
    if p.restarts > 0 {
        return Err(CliError::Usage(
            "fleet up plans one priority order; --restarts is for fleet plan".to_string(),
        ));
    }
    let mut args = vec![
        "--planner".to_string(),
        match p.planner {
            PlannerArg::Sipp => "sipp",
            PlannerArg::Astar => "astar",
        }
        .to_string(),
        "--separation".to_string(),
        match p.separation {
            SeparationArg::VertexEdge => "vertex-edge",
            SeparationArg::Seed => "seed",
        }
        .to_string(),
    ];
    if p.rpp {
        args.push("--rpp".to_string());
    }
    args.push("--promotions".to_string());
    args.push(p.promotions.to_string());
    Ok(args)
}

/// Runs the fleet and returns the run's exit code (DESIGN.md: 0 all arrived without a
/// collision, 3 some goal unreachable, 1 a collision, a failure or an unfinished run). Every
/// output path is checked before anything starts; bad flags or a bad config are a
/// [`CliError`] with exit code 2.
pub fn run(args: &UpArgs) -> Result<u8, CliError> {
    // Every output is checked before the run: a path that cannot be written fails now,
    // not after minutes of running.
    if args.mcap.as_deref().is_some_and(|p| p.as_os_str() == "-") {
        return Err(CliError::Usage(
            "--mcap needs a file (an MCAP file is written with seeks, not to a pipe)".to_string(),
        ));
    }
    for path in [
        &args.summary,
        &args.trace,
        &args.timings,
        &args.mcap,
        &args.events,
    ]
    .into_iter()
    .flatten()
    {
        crate::output::check_output_file(path)?;
    }
    let scenario = crate::runtime::load_scenario(args.config.as_deref())?;
    // (The figures' folder is made once the scenario is known to be good.)
    if let Some(dir) = &args.render {
        crate::output::check_output_folder(dir)?;
    }
    let rotation_m = scenario.rotation_clearance_m();
    if args.planning.separation == SeparationArg::VertexEdge && rotation_m <= 0.0 {
        eprintln!(
            "fleet up: warning: bodies of radius {:.2} m on {:.2} m cells touch if the plan \
             rotates robots round a 2 x 2 block (clearance {rotation_m:.3} m there); \
             --separation seed keeps robots two cells apart",
            scenario.body.radius_m, scenario.cell_m
        );
    }
    let render_trace = args
        .render
        .as_ref()
        .filter(|_| args.trace.is_none())
        .map(|dir| dir.join("run.trace"));
    // The MCAP file is made from the run's trace; without --trace or --render the trace goes
    // to a file of this run's own, removed once it is converted.
    let scratch_trace = args
        .mcap
        .as_ref()
        .filter(|_| args.trace.is_none() && render_trace.is_none())
        .map(|_| ScratchFile::new("trace"));
    let options = UpOptions {
        config: args.config.clone(),
        speed: args.speed,
        trace: args
            .trace
            .clone()
            .or(render_trace.clone())
            .or_else(|| scratch_trace.as_ref().map(|f| f.0.clone())),
        run: args.run.clone(),
        run_dir: args.run_dir.clone(),
        events: args.events.clone(),
        planning_args: planning_args(&args.planning)?,
        timeout: args.timeout,
        progress: true,
        gate: args.timings.is_some(),
        restart: match args.restart {
            RestartArg::OnFailure => RestartPolicy::OnFailure,
            RestartArg::Never => RestartPolicy::Never,
        },
        max_restarts: args.max_restarts,
        failure_timeout: args.failure_timeout,
    };
    let (summary, ending, timings) = supervise::up(&scenario, &options)?;
    if let Some(path) = &args.summary {
        write_output(path, &summary.to_json())?;
    }
    if let Some(path) = &args.timings {
        let text = serde_json::to_string_pretty(&timings).unwrap_or_default() + "\n";
        write_output(path, &text)?;
    }
    if let (Some(dir), Some(trace_path)) = (&args.render, options.trace.as_ref()) {
        match crate::sim::read_trace(trace_path) {
            Ok(trace) => match crate::render::write_run_figures(&trace, dir) {
                Ok(files) => eprintln!(
                    "fleet up: wrote {} figures to {}",
                    files.len(),
                    dir.display()
                ),
                Err(e) => eprintln!("fleet up: cannot draw the figures: {e}"),
            },
            Err(e) => eprintln!("fleet up: cannot read the trace for the figures: {e}"),
        }
    }
    if let (Some(mcap), Some(trace_path)) = (&args.mcap, options.trace.as_ref()) {
        match crate::sim::read_trace(trace_path) {
            Ok(trace) => match crate::render::write_mcap(&trace, mcap) {
                Ok(stats) => eprintln!(
                    "fleet up: wrote {} ({} messages, {} frames)",
                    mcap.display(),
                    stats.messages,
                    stats.frames
                ),
                Err(e) => eprintln!("fleet up: cannot write the MCAP file: {e}"),
            },
            Err(e) => eprintln!("fleet up: cannot read the trace for the MCAP file: {e}"),
        }
    }
    drop(scratch_trace);
    let line = summary.line();
    match ending {
        Ending::Completed => eprintln!("fleet up: {line}"),
        Ending::Interrupted => eprintln!("fleet up: interrupted; {line}"),
        Ending::TimedOut => eprintln!(
            "fleet up: timed out after {} s; {line}",
            args.timeout.as_secs_f64()
        ),
        Ending::SimulatorFailed => eprintln!("fleet up: the simulator failed; {line}"),
    }
    Ok(if ending == Ending::Completed {
        summary.exit_code()
    } else {
        1
    })
}
