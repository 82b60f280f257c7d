//! `fleet validate`: check a solution file against its instance with the independent checker.

use std::path::{Path, PathBuf};

use clap::Args;

use crate::map::Cell;
use crate::plan::{check_solution, Separation};
use crate::solution_file::SolutionFile;

use super::plan::SeparationArg;
use super::{load_instance, CliError, LoadedInstance, EXIT_FAILURE, EXIT_OK};

#[derive(Debug, Clone, Args)]
pub struct ValidateArgs {
    /// `MAP SCEN N SOLUTION.json` for a MovingAI instance, or `SCENARIO.toml SOLUTION.json`.
    #[arg(num_args = 2..=4, required = true, value_name = "FILES")]
    pub inputs: Vec<PathBuf>,
    /// Separation rule to check (default: the one the file names, else vertex-edge).
    #[arg(long, value_enum)]
    pub separation: Option<SeparationArg>,
}

/// Reads a solution file; any problem is bad input.
pub fn read_solution(path: &Path) -> Result<SolutionFile, CliError> {
    let text = std::fs::read_to_string(path).map_err(|source| CliError::Unreadable {
        path: path.to_path_buf(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|source| CliError::NotASolution {
        path: path.to_path_buf(),
        line: source.line(),
        source,
    })
}

/// Checks a solution file against an instance; returns every problem as a sentence.
pub fn validate(
    loaded: &LoadedInstance,
    file: &SolutionFile,
    separation: Separation,
) -> Vec<String> {
    let solved = file.solved_flags();
    let paths = file.cell_paths();
    let mut problems: Vec<String> =
        check_solution(&loaded.grid, &loaded.tasks, &paths, &solved, separation)
            .iter()
            .map(ToString::to_string)
            .collect();
    if !problems.is_empty() {
        return problems;
    }
    if let Some(&bad) = file
        .unsolved
        .iter()
        .find(|&&id| id == 0 || id > file.paths.len())
    {
        problems.push(format!("unsolved robot {bad} does not exist"));
    }
    // SOC and makespan count each robot's final arrival, not its waiting after it.
    let arrival = |path: &[Cell], goal: Cell| {
        path.iter().rposition(|&c| c != goal).map_or(0, |i| i + 1) as u64
    };
    let arrivals: Vec<u64> = paths
        .iter()
        .zip(&loaded.tasks)
        .zip(&solved)
        .filter(|(_, s)| **s)
        .map(|((p, t), _)| arrival(p, t.goal))
        .collect();
    let soc: u64 = arrivals.iter().sum();
    let makespan = arrivals.iter().copied().max().unwrap_or(0);
    let solved_count = solved.iter().filter(|s| **s).count();
    for (name, claimed, actual) in [
        ("agents", file.agents as u64, paths.len() as u64),
        ("solved", file.solved as u64, solved_count as u64),
        ("soc", file.soc, soc),
        ("makespan", file.makespan, makespan),
    ] {
        if claimed != actual {
            problems.push(format!(
                "the file says {name} {claimed}, the paths give {actual}"
            ));
        }
    }
    problems
}

pub fn run(args: &ValidateArgs) -> Result<u8, CliError> {
    let (loaded, solution_path) =
        match args.inputs.as_slice() {
            [scenario, solution] => (load_instance(Some(scenario), None, None, None)?, solution),
            [map, scen, n, solution] => {
                let n: usize = n.to_string_lossy().parse().map_err(|_| {
                    CliError::Usage(format!("N must be a whole number, found `{}`", n.display()))
                })?;
                (
                    load_instance(None, Some(map), Some(scen), Some(n))?,
                    solution,
                )
            }
            _ => return Err(CliError::Usage(
                "usage: fleet validate MAP SCEN N SOLUTION.json, or SCENARIO.toml SOLUTION.json"
                    .to_string(),
            )),
        };
    let file = read_solution(solution_path)?;
    let separation = match (args.separation, file.separation.as_deref()) {
        (Some(s), _) => s.into(),
        (None, Some("seed")) => Separation::Seed,
        _ => Separation::VertexEdge,
    };
    let problems = validate(&loaded, &file, separation);
    if problems.is_empty() {
        println!(
            "valid: {} robots, {} solved, soc {}, makespan {} ({} separation)",
            file.agents,
            file.solved,
            file.soc,
            file.makespan,
            separation.name()
        );
        Ok(EXIT_OK)
    } else {
        for p in problems.iter().take(20) {
            println!("{p}");
        }
        println!("invalid: {} problems", problems.len());
        Ok(EXIT_FAILURE)
    }
}
