//! `fleet plan`: plan a scenario or a MovingAI instance, write the solution, print a summary.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use clap::{Args, ValueEnum};

use crate::plan::{self, Instance, PlanSettings, Planner, Separation, Solution};
use crate::solution_file::{ImprovementSummary, LacamSummary, SolutionFile};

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
    /// Robots with the shortest way to go first (ties in the given order); much lower sums
    /// of costs on open maps, more robots left unsolved on dense ones. See
    /// `plan::shortest_first_order`.
    ShortestFirst,
}

/// How `fleet plan` finds its first plan of the whole instance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MethodArg {
    /// Prioritized planning: each robot in turn, around the paths of the robots above it
    /// (what the robot processes do).
    Prioritized,
    /// LaCAM: all robots one step at a time, complete, for instances prioritized planning
    /// leaves unsolved; the plan is then improved (see --improve). Vertex-edge separation, no
    /// scripted obstacles. Should it give up, the prioritized plan is returned and the summary
    /// and the JSON say so.
    Lacam,
    /// Prioritized planning in the given --order while it leaves at most one robot in a
    /// hundred without a path (the improvement plans those too); LaCAM once it leaves more,
    /// decided before any repair round, and then, on maps with 6 or more free cells per
    /// robot, prioritized planning in the goal-traffic order as well, kept when it too leaves
    /// at most one in a hundred and is expected to cost less than LaCAM's plan (robots
    /// without a path counted at twice their distance). Improved by default, as --method
    /// lacam. The same limits as --method lacam.
    Auto,
}

/// `--method auto` gives up on prioritized planning once more than one robot in this many
/// has no path.
pub const AUTO_FAILED_SHARE: usize = 100;

/// `--method auto` tries the goal-traffic order beside LaCAM only when the map has at least
/// this many free cells per robot. On crowded maps prioritized planning in any order leaves
/// many robots without a path, and finding that out again cost 20-40 % on top of LaCAM's
/// plan: random-32-32-10 with 400 robots (2.3 free cells per robot) 7.6 ms on top of 35,
/// room-32-32-4 with 341 (2.0) 4 ms, the warehouse with 1000 (5.7) 118 ms on top of 280. It
/// paid off at 6.7 and 6.8 (maze-32-32-2 and room-32-32-4 with 100 robots), and at 14 (the
/// warehouse with 400) its search stopped after 7 ms, once it could no longer beat LaCAM's
/// plan. The threshold lies between the instances measured; no more is known of it.
pub const AUTO_ROOM_PER_ROBOT: usize = 6;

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
    /// Seed of every random choice: restarts' priority orders, LaCAM's tie-breaking and
    /// restarts, the improvement's neighbourhoods.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// fleet plan: plan for at most this many seconds. Restarts and LaCAM stop at it (the
    /// first priority order always completes), and the time left after the first plan goes
    /// to improving it (vertex-edge separation; see --improve).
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
    /// The priority order to plan in (restarts start from it). Default: given; shortest-first
    /// when the plan is improved.
    #[arg(long, value_enum)]
    pub order: Option<OrderArg>,
    #[arg(long, value_enum, default_value = "prioritized")]
    pub method: MethodArg,
    #[command(flatten)]
    pub planning: PlanningArgs,
    /// Improve the first plan by large-neighbourhood search for at most this many iterations
    /// (0: not at all); stops earlier at --time-limit. Without --improve, a plan is improved
    /// until --time-limit when one is given, by --method lacam and auto for one iteration
    /// per 4 robots, and otherwise not at all. Vertex-edge separation only.
    #[arg(long, value_name = "ITERATIONS")]
    pub improve: Option<u64>,
    /// How many robots one improvement iteration plans again together (one around a robot
    /// without a path takes at least 8).
    #[arg(long, value_name = "N", default_value_t = plan::DEFAULT_NEIGHBOURHOOD)]
    pub neighbourhood: usize,
    /// --method lacam: guide PIBT along space-utilisation paths computed first (as LaCAM3
    /// does): much lower sums of costs on crowded maps, for the time the paths take.
    #[arg(long, value_enum, default_value = "on")]
    pub guide: Switch,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Switch {
    On,
    Off,
}

/// How long `--method lacam` may search when no --time-limit is given, seconds: restarts go
/// on until then, and a search that has not found a plan by then gives up (and says so).
pub const LACAM_DEFAULT_SECONDS: f64 = 10.0;

/// `--method lacam` and `auto` improve for one iteration per this many robots (each
/// re-plans eight) when neither --improve nor --time-limit says otherwise: a modest default
/// that stays deterministic.
pub const LACAM_DEFAULT_ROBOTS_PER_ITERATION: u64 = 4;

/// How `fleet plan` (and `fleet bench`) plans an instance beyond the planning settings, with
/// every default resolved.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Request {
    pub order: OrderArg,
    pub method: MethodArg,
    /// For the whole of planning: restarts, LaCAM and the improvement stop at it.
    pub time_limit: Option<Duration>,
    pub improve: Improve,
    pub neighbourhood: usize,
    /// LaCAM's guide paths.
    pub guide: bool,
}

/// Whether and how long the first plan is improved.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Improve {
    No,
    /// At most this many iterations (and no longer than the time limit).
    Iterations(u64),
    /// Until the time limit.
    UntilTimeLimit,
}

impl Request {
    /// The request `fleet plan` makes of these arguments: errors are bad usage.
    pub fn from_args(args: &PlanArgs, robots: usize) -> Result<Self, CliError> {
        let time_limit = args.planning.time_limit()?;
        let vertex_edge = args.planning.separation == SeparationArg::VertexEdge;
        if args.improve.is_some_and(|n| n > 0) && !vertex_edge {
            return Err(CliError::Usage(
                "--improve plans with --separation vertex-edge only".to_string(),
            ));
        }
        if args.neighbourhood == 0 {
            return Err(CliError::Usage(
                "--neighbourhood must be at least 1".to_string(),
            ));
        }
        let improve = match (args.improve, time_limit, args.method) {
            (Some(0), _, _) => Improve::No,
            (Some(n), _, _) => Improve::Iterations(n),
            // With seed separation --time-limit only bounds the restarts, as it always did.
            (None, _, _) if !vertex_edge => Improve::No,
            (None, Some(_), _) => Improve::UntilTimeLimit,
            (None, None, MethodArg::Lacam | MethodArg::Auto) => {
                Improve::Iterations((robots as u64).div_ceil(LACAM_DEFAULT_ROBOTS_PER_ITERATION))
            }
            (None, None, MethodArg::Prioritized) => Improve::No,
        };
        let order = args.order.unwrap_or(match improve {
            Improve::No => OrderArg::Given,
            _ => OrderArg::ShortestFirst,
        });
        let time_limit = match (time_limit, args.method) {
            (None, MethodArg::Lacam | MethodArg::Auto) => {
                Some(Duration::from_secs_f64(LACAM_DEFAULT_SECONDS))
            }
            (limit, _) => limit,
        };
        Ok(Self {
            order,
            method: args.method,
            time_limit,
            improve,
            neighbourhood: args.neighbourhood,
            guide: args.guide == Switch::On,
        })
    }
}

/// A planned instance and what it took.
pub struct Planned {
    pub solution: Solution,
    /// Sum of the solved robots' distances to their goals.
    pub solved_lb: u64,
    pub file: SolutionFile,
    pub elapsed: Duration,
    /// Until the first plan (before any improvement).
    pub first_elapsed: Duration,
    /// What made the first plan: the single-robot planner's name, or "lacam".
    pub planner: &'static str,
    /// What LaCAM did, for `--method lacam`.
    pub lacam: Option<plan::LacamReport>,
    /// What the improvement step did, when it ran.
    pub improved: Option<plan::ImproveReport>,
    /// The plan's (time, sum of costs, solved robots), first plan and every improvement.
    pub curve: Vec<(Duration, u64, usize)>,
}

/// Plans a loaded instance: the core of `fleet plan`, also used by `fleet bench`.
pub fn plan_loaded(loaded: &LoadedInstance, settings: &PlanSettings, request: &Request) -> Planned {
    let instance = Instance {
        grid: &loaded.grid,
        tasks: &loaded.tasks,
        obstacles: &loaded.obstacles,
        frozen: &[],
    };
    let started = Instant::now();
    let time_limit = request.time_limit;
    let mut keep_going = || time_limit.is_none_or(|limit| started.elapsed() < limit);
    let mut workspace = plan::Workspace::new();
    // Computing the order is part of planning, so it is inside the measured time.
    let given = &loaded.order;
    let distances = &mut workspace.distances;
    let initial_order = match request.order {
        OrderArg::Given => given.clone(),
        OrderArg::GoalTraffic => {
            plan::goal_traffic_order(&loaded.grid, &loaded.tasks, given, distances)
        }
        OrderArg::ShortestFirst => {
            plan::shortest_first_order(&loaded.grid, &loaded.tasks, given, distances)
        }
    };
    // Auto: prioritized planning when it fails for few robots (the improvement step then
    // plans those too), LaCAM when it fails for many, found out before the repair rounds.
    let by_priority = match request.method {
        MethodArg::Auto => plan::plan_in_order_unless(
            &instance,
            &initial_order,
            settings,
            &mut workspace,
            loaded.tasks.len() / AUTO_FAILED_SHARE,
        )
        .map(|outcome| outcome.into_solution(&instance)),
        _ => None,
    };
    let (by_lacam, lacam) = match request.method {
        MethodArg::Lacam | MethodArg::Auto if by_priority.is_none() => {
            let lacam_settings = plan::LacamSettings {
                seed: settings.seed,
                guide: request.guide,
                ..plan::LacamSettings::default()
            };
            let (solution, report) = plan::lacam_solution(
                &loaded.grid,
                &loaded.tasks,
                &initial_order,
                &mut workspace.distances,
                &lacam_settings,
                &mut keep_going,
            );
            (solution, Some(report))
        }
        _ => (None, None),
    };
    // Auto, when LaCAM planned: prioritized planning in the goal-traffic order as well, kept
    // when it leaves at most one robot in a hundred without a path and is expected to cost
    // less (`plan::expected_cost`). On maps of
    // corridors (maze-32-32-2) shortest-first leaves many robots without a path and LaCAM's
    // robots shuffle back and forth, while the goal-traffic order plans nearly all of them
    // well; on the warehouse's aisles LaCAM's plan is the better one. Its search stops as
    // soon as it can no longer beat LaCAM's plan.
    let (by_lacam, by_priority) = match (&by_lacam, request.method) {
        (Some(lacam_plan), MethodArg::Auto)
            if request.order != OrderArg::GoalTraffic
                && loaded.tasks.len() * AUTO_ROOM_PER_ROBOT <= loaded.grid.free_cell_count() =>
        {
            let bounds = plan::lower_bounds(&loaded.grid, &loaded.tasks, &mut workspace.distances);
            let order = plan::goal_traffic_order(
                &loaded.grid,
                &loaded.tasks,
                given,
                &mut workspace.distances,
            );
            let lacam_cost = lacam_plan.expected_cost(&bounds.per_robot);
            let alternative = plan::plan_in_order_within(
                &instance,
                &order,
                settings,
                &mut workspace,
                loaded.tasks.len() / AUTO_FAILED_SHARE,
                lacam_cost.saturating_sub(1),
            )
            .map(|outcome| outcome.into_solution(&instance));
            match alternative {
                Some(plan) => (None, Some(plan)),
                None => (by_lacam, by_priority),
            }
        }
        _ => (by_lacam, by_priority),
    };
    let planner = match by_lacam {
        Some(_) => "lacam",
        None => settings.planner.name(),
    };
    let mut solution = by_lacam.or(by_priority).unwrap_or_else(|| {
        plan::plan(
            &instance,
            settings,
            &initial_order,
            &mut workspace,
            &mut keep_going,
        )
    });
    let first_elapsed = started.elapsed();
    let mut curve = vec![(first_elapsed, solution.soc(), solution.solved_count())];
    let iterations = match request.improve {
        Improve::No => Some(0),
        Improve::Iterations(n) => Some(n),
        Improve::UntilTimeLimit => None,
    };
    let improved = (iterations != Some(0)).then(|| {
        plan::improve(
            &instance,
            settings.separation,
            &mut solution,
            &plan::ImproveSettings {
                seed: settings.seed,
                iterations,
                neighbourhood: request.neighbourhood,
            },
            &mut workspace,
            &mut keep_going,
            &mut |soc, solved| curve.push((started.elapsed(), soc, solved)),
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
    file.method = match request.method {
        MethodArg::Prioritized => None,
        MethodArg::Lacam => Some("lacam".to_string()),
        MethodArg::Auto => Some("auto".to_string()),
    };
    file.lacam = lacam.map(|r| LacamSummary {
        end: r.end.name().to_string(),
        attempts: r.attempts,
        configurations: r.generated,
    });
    file.improvement = improved.map(|r| ImprovementSummary {
        iterations: r.iterations,
        accepted: r.accepted,
        first_soc: r.first_soc,
        first_solved: r.first_solved,
        first_ms: first_elapsed.as_secs_f64() * 1e3,
        expansions: r.expansions,
    });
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
        first_elapsed,
        planner,
        lacam,
        improved,
        curve,
    }
}

/// One line: solved/N, SOC, SOC/LB, makespan, time, and how the plan was made.
/// SOC/LB compares the solved robots' costs with their own lower bound, so that unsolved
/// robots do not make it look better than it is.
pub fn summary_line(planned: &Planned, settings: &PlanSettings) -> String {
    let file = &planned.file;
    let ratio = match planned.solved_lb {
        0 => "-".to_string(),
        lb => format!("{:.3}", file.soc as f64 / lb as f64),
    };
    let mut how = format!(
        "{}, {}{}, {} order{}",
        planned.planner,
        settings.separation.name(),
        if settings.rpp { ", rpp" } else { "" },
        file.orders_tried,
        if file.orders_tried == 1 { "" } else { "s" },
    );
    if let Some(r) = &planned.improved {
        how.push_str(&format!(
            ", improved from soc {} in {:.2} ms by {} iteration{} ({} kept)",
            r.first_soc,
            planned.first_elapsed.as_secs_f64() * 1e3,
            r.iterations,
            if r.iterations == 1 { "" } else { "s" },
            r.accepted,
        ));
    }
    if let Some(r) = planned.lacam.filter(|r| r.end != plan::LacamEnd::Solved) {
        let why = match r.end {
            plan::LacamEnd::NoSolution => "found that no plan exists".to_string(),
            _ => format!(
                "gave up after {} attempt{} ({} configurations)",
                r.attempts,
                if r.attempts == 1 { "" } else { "s" },
                r.generated
            ),
        };
        how.push_str(&format!(
            "; lacam {why}, so these are the prioritized paths"
        ));
    }
    format!(
        "solved {}/{}  soc {}  soc/lb {}  makespan {}  time {:.2} ms  ({how})",
        file.solved, file.agents, file.soc, ratio, file.makespan, file.planning_ms,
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
    if args.method != MethodArg::Prioritized {
        let method = args
            .method
            .to_possible_value()
            .map(|v| v.get_name().to_string());
        let method = method.unwrap_or_default();
        if settings.separation != Separation::VertexEdge {
            return Err(CliError::Usage(format!(
                "--method {method} plans with --separation vertex-edge only"
            )));
        }
        if !loaded.obstacles.is_empty() {
            return Err(CliError::Usage(format!(
                "--method {method} cannot plan around scripted obstacles, and {} has {} of them",
                loaded.source.map,
                loaded.obstacles.len()
            )));
        }
    }
    let request = Request::from_args(args, loaded.tasks.len())?;
    let planned = plan_loaded(&loaded, &settings, &request);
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
