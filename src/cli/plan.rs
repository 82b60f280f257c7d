//! `fleet plan`: plan a scenario or a MovingAI instance, write the solution, print a summary.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use clap::{Args, ValueEnum};

use crate::plan::{self, Instance, PlanSettings, Planner, Separation, Solution};
use crate::solution_file::SolutionFile;

use super::{load_instance, write_output, CliError, LoadedInstance, EXIT_OK, EXIT_UNSOLVED};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PlannerArg {
    Sipp,
    Astar,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SeparationArg {
    VertexEdge,
    Seed,
}

impl From<SeparationArg> for Separation {
    fn from(s: SeparationArg) -> Self {
        match s {
            SeparationArg::VertexEdge => Separation::VertexEdge,
            SeparationArg::Seed => Separation::Seed,
        }
    }
}

/// The priority order `fleet plan` starts from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum OrderArg {
    /// The scenario's: its priorities, or a scen's line order (the first line is highest).
    Given,
    /// Robots whose goals few shortest paths cross first, busy goals last (ties in the given
    /// order); see `plan::goal_traffic_order`.
    GoalTraffic,
}

/// How `fleet plan` solves the whole instance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MethodArg {
    /// Prioritized planning: each robot in turn, around the paths of the robots above it
    /// (what the robot processes do).
    Prioritized,
    /// LaCAM: all robots one step at a time, complete, for instances prioritized planning
    /// leaves unsolved; longer paths. Vertex-edge separation, no scripted obstacles. Should
    /// it give up, the prioritized plan is returned.
    Lacam,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FormatArg {
    /// fleet's solution JSON (DESIGN.md).
    Json,
    /// Kei18's result.txt, for mapf-visualizer.
    Lacam,
}

/// How to plan; shared by `fleet plan` and the robot processes.
#[derive(Debug, Clone, Args)]
pub struct PlanningArgs {
    /// Single-robot planner.
    #[arg(long, value_enum, default_value = "sipp")]
    pub planner: PlannerArg,
    /// vertex-edge: no shared cell, no swap. seed: no two robots closer than Manhattan 2.
    #[arg(long, value_enum, default_value = "vertex-edge")]
    pub separation: SeparationArg,
    /// Every robot also keeps off the start cells of the robots below it (Čáp et al. 2015).
    #[arg(long)]
    pub rpp: bool,
    /// Other priority orders to try while robots remain unsolved.
    #[arg(long, default_value_t = 0)]
    pub restarts: u32,
    /// Seed of the random priority orders.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Stop trying new orders after this many seconds (the first order always completes).
    #[arg(long, value_name = "SECS")]
    pub time_limit: Option<f64>,
    /// How often a robot without a path that a robot above crossed moves up the order before
    /// it stays on its start as an obstacle (0: at once; more solves more, fewer is faster).
    #[arg(long, value_name = "N", default_value_t = plan::DEFAULT_PROMOTIONS)]
    pub promotions: u8,
}

impl PlanningArgs {
    pub fn settings(&self) -> PlanSettings {
        PlanSettings {
            planner: match self.planner {
                PlannerArg::Sipp => Planner::Sipp,
                PlannerArg::Astar => Planner::Astar,
            },
            separation: self.separation.into(),
            rpp: self.rpp,
            restarts: self.restarts,
            seed: self.seed,
            promotions: self.promotions,
        }
    }

    pub fn time_limit(&self) -> Result<Option<Duration>, CliError> {
        match self.time_limit {
            None => Ok(None),
            Some(s) if s.is_finite() && s >= 0.0 => Ok(Some(Duration::from_secs_f64(s))),
            Some(s) => Err(CliError::Usage(format!(
                "--time-limit must be 0 or more seconds, found {s}"
            ))),
        }
    }
}

#[derive(Debug, Clone, Args)]
pub struct PlanArgs {
    /// A fleet scenario file (.toml); or name a MovingAI instance with --map and --scen.
    /// Neither: the embedded default scenario, maze1.
    pub scenario: Option<PathBuf>,
    /// MovingAI .map file.
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// MovingAI .scen file.
    #[arg(long)]
    pub scen: Option<PathBuf>,
    /// Use the first N agents of the scen (default: all).
    #[arg(long, value_name = "N")]
    pub agents: Option<usize>,
    /// Write the solution here (`-` for standard output).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    #[arg(long, value_enum, default_value = "json")]
    pub format: FormatArg,
    /// The priority order to plan in (restarts start from it).
    #[arg(long, value_enum, default_value = "given")]
    pub order: OrderArg,
    #[arg(long, value_enum, default_value = "prioritized")]
    pub method: MethodArg,
    #[command(flatten)]
    pub planning: PlanningArgs,
}

/// A planned instance and what it took.
pub struct Planned {
    pub solution: Solution,
    /// Sum of the solved robots' distances to their goals.
    pub solved_lb: u64,
    pub file: SolutionFile,
    pub elapsed: Duration,
    /// What made the paths: the single-robot planner's name, or "lacam".
    pub planner: &'static str,
}

/// Plans a loaded instance: the core of `fleet plan`, also used by `fleet bench`.
pub fn plan_loaded(
    loaded: &LoadedInstance,
    settings: &PlanSettings,
    order: OrderArg,
    method: MethodArg,
    time_limit: Option<Duration>,
) -> Planned {
    let instance = Instance {
        grid: &loaded.grid,
        tasks: &loaded.tasks,
        obstacles: &loaded.obstacles,
        frozen: &[],
    };
    let started = Instant::now();
    let mut keep_going = || time_limit.is_none_or(|limit| started.elapsed() < limit);
    let mut workspace = plan::Workspace::new();
    // Computing the order is part of planning, so it is inside the measured time.
    let initial_order = match order {
        OrderArg::Given => loaded.order.clone(),
        OrderArg::GoalTraffic => plan::goal_traffic_order(
            &loaded.grid,
            &loaded.tasks,
            &loaded.order,
            &mut workspace.distances,
        ),
    };
    let by_lacam = match method {
        MethodArg::Prioritized => None,
        MethodArg::Lacam => plan::lacam_solution(
            &loaded.grid,
            &loaded.tasks,
            &initial_order,
            &mut workspace.distances,
            settings.seed,
            &mut keep_going,
        ),
    };
    let planner = match by_lacam {
        Some(_) => "lacam",
        None => settings.planner.name(),
    };
    let solution = by_lacam.unwrap_or_else(|| {
        plan::plan(
            &instance,
            settings,
            &initial_order,
            &mut workspace,
            &mut keep_going,
        )
    });
    let bounds = plan::lower_bounds(&loaded.grid, &loaded.tasks, &mut workspace.distances);
    let elapsed = started.elapsed();
    let mut file = SolutionFile::new(
        loaded.source.clone(),
        &loaded.grid,
        &loaded.tasks,
        &solution,
        settings,
        &bounds,
        elapsed.as_secs_f64() * 1e3,
    );
    file.planner = planner.to_string();
    let solved_lb = solution
        .solved
        .iter()
        .zip(&bounds.per_robot)
        .filter(|(s, _)| **s)
        .map(|(_, d)| *d)
        .sum();
    Planned {
        solution,
        solved_lb,
        file,
        elapsed,
        planner,
    }
}

/// One line: solved/N, SOC, SOC/LB, makespan, time.
/// SOC/LB compares the solved robots' costs with their own lower bound, so that unsolved
/// robots do not make it look better than it is.
pub fn summary_line(planned: &Planned, settings: &PlanSettings) -> String {
    let file = &planned.file;
    let ratio = match planned.solved_lb {
        0 => "-".to_string(),
        lb => format!("{:.3}", file.soc as f64 / lb as f64),
    };
    format!(
        "solved {}/{}  soc {}  soc/lb {}  makespan {}  time {:.2} ms  ({}, {}{}, {} order{})",
        file.solved,
        file.agents,
        file.soc,
        ratio,
        file.makespan,
        file.planning_ms,
        planned.planner,
        settings.separation.name(),
        if settings.rpp { ", rpp" } else { "" },
        file.orders_tried,
        if file.orders_tried == 1 { "" } else { "s" },
    )
}

pub fn run(args: &PlanArgs) -> Result<u8, CliError> {
    let loaded = load_instance(
        args.scenario.as_deref(),
        args.map.as_deref(),
        args.scen.as_deref(),
        args.agents,
    )?;
    if let Some(out) = &args.out {
        crate::check_output_file(out).map_err(CliError::Usage)?;
    }
    let settings = args.planning.settings();
    if args.method == MethodArg::Lacam {
        if settings.separation != Separation::VertexEdge {
            return Err(CliError::Usage(
                "--method lacam plans with --separation vertex-edge only".to_string(),
            ));
        }
        if !loaded.obstacles.is_empty() {
            return Err(CliError::Usage(format!(
                "--method lacam cannot plan around scripted obstacles, and {} has {} of them",
                loaded.source.map,
                loaded.obstacles.len()
            )));
        }
    }
    let planned = plan_loaded(
        &loaded,
        &settings,
        args.order,
        args.method,
        args.planning.time_limit()?,
    );
    if let Some(out) = &args.out {
        let text = match args.format {
            FormatArg::Json => planned.file.to_json(),
            FormatArg::Lacam => planned.file.to_lacam(&loaded.tasks),
        };
        write_output(out, &text)?;
    }
    let line = summary_line(&planned, &settings);
    if args.out.as_deref().is_some_and(|o| o.as_os_str() == "-") {
        eprintln!("{line}");
    } else {
        println!("{line}");
    }
    Ok(if planned.file.solved == planned.file.agents {
        EXIT_OK
    } else {
        EXIT_UNSOLVED
    })
}
