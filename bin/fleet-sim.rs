//! `fleet-sim`: the world of a run. Owns the clock, moves the bodies from the robots' wheel
//! commands, detects collisions, records the trace, and ends the run when all are done.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use fleet::cli::args::{Positive, Seconds};
use fleet::runtime::sim::{run, SimOptions};
use fleet::runtime::{failure_line, RuntimeError};

#[derive(Parser)]
#[command(name = "fleet-sim", version, about = "The simulator of a fleet run")]
#[command(allow_negative_numbers = true)]
struct Args {
    /// The run's name: every process of one run is started with the same one.
    #[arg(long)]
    run: String,
    /// Where the run folders are; default /tmp/fleet-runs.
    #[arg(long, value_name = "DIR", env = "FLEET_RUN_DIR")]
    run_dir: Option<PathBuf>,
    /// The scenario (.toml); without one, the embedded maze1.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Sim seconds per wall second.
    #[arg(long, default_value = "1", value_parser = Positive)]
    speed: f64,
    /// Write the run trace (bincode) here.
    #[arg(long, value_name = "FILE")]
    trace: Option<PathBuf>,
    /// Write the result (collisions, clearance, phases; JSON) here.
    #[arg(long, value_name = "FILE")]
    result: Option<PathBuf>,
    /// Fail the run when it is not over after this many sim seconds.
    #[arg(long, value_name = "SECS", default_value = "3600", value_parser = Seconds::POSITIVE)]
    max_sim_time: Duration,
    /// Declare a robot lost when it is silent this many wall seconds (a dead process is
    /// found sooner).
    #[arg(long, value_name = "SECS", default_value = "2", value_parser = Seconds::POSITIVE)]
    failure_timeout: Duration,
    /// When everyone else is done, wait this many wall seconds for lost robots to rejoin.
    #[arg(long, value_name = "SECS", default_value = "3", value_parser = Seconds::NON_NEGATIVE)]
    rejoin_wait: Duration,
    /// How the fleet plans: the simulator hosts the schedule, built for these settings, and
    /// every robot plans with them.
    #[command(flatten)]
    planning: fleet::cli::plan::PlanningArgs,
}

fn run_sim(args: Args) -> Result<ExitCode, RuntimeError> {
    let result = run(&SimOptions {
        run: args.run,
        run_dir: args.run_dir,
        settings: args.planning.settings(),
        config: args.config,
        speed: args.speed,
        trace: args.trace,
        result: args.result,
        max_sim_time_s: args.max_sim_time.as_secs_f64(),
        failure_timeout: args.failure_timeout,
        rejoin_wait: args.rejoin_wait,
    })?;
    eprintln!(
        "fleet-sim: collisions {}  sim {:.1} s  unreachable {:?}",
        result.collisions, result.sim_time_s, result.unreachable
    );
    Ok(ExitCode::from(u8::from(
        !result.completed || result.collisions > 0,
    )))
}

fn main() -> ExitCode {
    fleet::cli::init_logging();
    fleet::runtime::limits::explain_bus_errors("fleet-sim");
    match fleet::cli::parse_args::<Args>("fleet-sim").map(run_sim) {
        Ok(Ok(code)) | Err(code) => code,
        Ok(Err(e)) => {
            fleet::output::eprint_line(&format!("fleet-sim: {}", failure_line(&e)));
            ExitCode::from(e.exit_code())
        }
    }
}
