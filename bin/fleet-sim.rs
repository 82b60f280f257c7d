//! `fleet-sim`: the world of a run. Owns the clock, moves the bodies from the robots' wheel
//! commands, detects collisions, records the trace, and ends the run when all are done.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use fleet::runtime::sim::{run, SimOptions};

#[derive(Parser)]
#[command(name = "fleet-sim", version, about = "The simulator of a fleet run")]
struct Args {
    /// The run's name: every process of one run is started with the same one.
    #[arg(long)]
    run: String,
    /// The scenario (.toml); without one, the embedded maze1.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Sim seconds per wall second.
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// Write the run trace (bincode) here.
    #[arg(long, value_name = "FILE")]
    trace: Option<PathBuf>,
    /// Write the result (collisions, clearance, phases; JSON) here.
    #[arg(long, value_name = "FILE")]
    result: Option<PathBuf>,
    /// Fail the run when it is not over after this many sim seconds.
    #[arg(long, value_name = "SECS", default_value_t = 3600.0)]
    max_sim_time: f64,
}

fn main() -> ExitCode {
    fleet::cli::init_logging();
    let args = Args::parse();
    let options = SimOptions {
        run: args.run,
        config: args.config,
        speed: args.speed,
        trace: args.trace,
        result: args.result,
        max_sim_time_s: args.max_sim_time,
    };
    match run(&options) {
        Ok(result) => {
            eprintln!(
                "fleet-sim: collisions {}  sim {:.1} s  unreachable {:?}",
                result.collisions, result.sim_time_s, result.unreachable
            );
            ExitCode::from(u8::from(!result.completed || result.collisions > 0))
        }
        Err(e) => {
            eprintln!("fleet-sim: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
