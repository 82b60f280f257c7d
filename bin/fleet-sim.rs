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
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    speed: f64,
    /// Write the run trace (bincode) here.
    #[arg(long, value_name = "FILE")]
    trace: Option<PathBuf>,
    /// Write the result (collisions, clearance, phases; JSON) here.
    #[arg(long, value_name = "FILE")]
    result: Option<PathBuf>,
    /// Fail the run when it is not over after this many sim seconds.
    #[arg(
        long,
        value_name = "SECS",
        allow_negative_numbers = true,
        default_value_t = 3600.0
    )]
    max_sim_time: f64,
    /// Declare a robot lost when it is silent this many wall seconds (a dead process is
    /// found sooner, among iceoryx2's dead nodes).
    #[arg(
        long,
        value_name = "SECS",
        allow_negative_numbers = true,
        default_value_t = 2.0
    )]
    failure_timeout: f64,
    /// When everyone else is done, wait this many wall seconds for lost robots to rejoin.
    #[arg(
        long,
        value_name = "SECS",
        allow_negative_numbers = true,
        default_value_t = 3.0
    )]
    rejoin_wait: f64,
}

/// A number of seconds (above zero, or `zero_ok`), or exit 2 with one line.
fn seconds(flag: &str, value: f64, zero_ok: bool) -> Result<std::time::Duration, ExitCode> {
    if value.is_finite() && (value > 0.0 || (zero_ok && value == 0.0)) {
        Ok(std::time::Duration::from_secs_f64(value))
    } else {
        let what = if zero_ok {
            "a non-negative"
        } else {
            "a positive"
        };
        fleet::output::eprint_line(&format!(
            "fleet-sim: {flag} must be {what} number of seconds, found {value}"
        ));
        Err(ExitCode::from(2))
    }
}

fn main() -> ExitCode {
    fleet::cli::init_logging();
    let args = match fleet::cli::parse_args::<Args>("fleet-sim") {
        Ok(args) => args,
        Err(code) => return code,
    };
    let options = SimOptions {
        run: args.run,
        config: args.config,
        speed: args.speed,
        trace: args.trace,
        result: args.result,
        max_sim_time_s: match seconds("--max-sim-time", args.max_sim_time, false) {
            Ok(d) => d.as_secs_f64(),
            Err(code) => return code,
        },
        failure_timeout: match seconds("--failure-timeout", args.failure_timeout, false) {
            Ok(d) => d,
            Err(code) => return code,
        },
        rejoin_wait: match seconds("--rejoin-wait", args.rejoin_wait, true) {
            Ok(d) => d,
            Err(code) => return code,
        },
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
            fleet::output::eprint_line(&format!("fleet-sim: {e}"));
            ExitCode::from(e.exit_code())
        }
    }
}
