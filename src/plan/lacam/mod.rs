//! LaCAM (Okumura, AAAI 2023): a complete search over whole-fleet configurations, for the
//! instances that prioritized planning cannot finish.
//!
//! Prioritized planning fixes each robot's path once the robots above it have theirs, so a
//! robot parked on its goal in a one-cell aisle can never step aside for a robot below it; on
//! dense warehouse instances that leaves robots unsolved whatever the order. LaCAM instead
//! moves every robot one step at a time. Its high level is a depth-first search over
//! configurations (one cell per robot); each configuration's successors come from PIBT
//! (Okumura et al. 2022), a one-step planner in which a robot that wants a cell pushes the
//! robot on it, which inherits the pusher's priority. A lazily grown low-level tree of
//! constraints ("robot i goes to cell v") per configuration makes PIBT try other successors
//! when a configuration is revisited, so the search is complete: it finds a solution when one
//! exists and, given the memory, says so when none does.
//!
//! In practice a search either reaches the goals within a few hundred configurations or
//! walks for ever: PIBT keeps a few dozen robots circling in one room while the depth-first
//! search, whose low-level trees grow by one robot per level, never gets round to the
//! successor that would free them (room-32-32-4 with 341 robots: seeds 0 and 2 of issue 22;
//! LaCAM3 without its extras fails a quarter of the seeds the same way). So an attempt that
//! comes no closer to the goals for a while, or fills its memory, starts again with a new
//! seed, each attempt given twice the patience of the one before, which keeps the search
//! complete; only `keep_going` ends it without a plan, and the report says how it ended.
//!
//! Optional guide paths (see `guide`) spread the robots over the map before the search.
//! Solutions are feasible but not near-optimal (robots shuffle aside and back; the
//! improvement step makes them better); the paths use the vertex-edge separation rule only.

mod adapt;
mod guide;
mod pibt;
mod search;
mod store;

use crate::map::{CellIndex, DistanceCache, Grid, UNREACHABLE};

use super::rng::SplitMix64;

pub use adapt::lacam_solution;

/// No robot (in the occupancy arrays) or no parent (of a node or a constraint).
const NONE: u32 = u32::MAX;

/// The search keeps three numbers per robot per configuration (cell, priority, order) and
/// four per constraint it tried; an attempt that holds this many (about 120 MB) starts again.
pub const LACAM_MAX_STORED: usize = 30_000_000;

/// How many configurations the first attempt may generate without coming closer to the
/// goals before it starts again; each restart doubles it. See [`LacamSettings::patience`].
pub const LACAM_PATIENCE: u64 = 128;

/// One robot to move: from `start` to `goal` on the grid it is planned on.
#[derive(Debug, Clone, Copy)]
pub struct LacamRobot {
    pub start: CellIndex,
    pub goal: CellIndex,
}

/// How a LaCAM search runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LacamSettings {
    /// Seed of the first attempt (PIBT's tie-breaking and the order of the constraints);
    /// attempt k > 0 has a seed derived from it and k.
    pub seed: u64,
    /// What one attempt may hold ([`LACAM_MAX_STORED`]).
    pub max_stored: usize,
    /// Configurations the first attempt may generate without a new lowest sum of distances
    /// to the goals before a new attempt starts with a fresh seed; doubled for every attempt
    /// after, so that some attempt always gets as long as it needs (which keeps the search
    /// complete). Measured on room-32-32-4 with 341 robots (docs/BENCHMARKS-PLANNING.md):
    /// a search either reaches the goals within a few hundred configurations or walks for
    /// ever among the same few dozen robots.
    pub patience: u64,
    /// Attempts at most; `None`: until the search ends or `keep_going` says stop.
    pub max_attempts: Option<u32>,
    /// Guide PIBT along space-utilisation paths (see `guide`): lower sums of costs on crowded
    /// maps for the time the guide paths take.
    pub guide: bool,
}

impl Default for LacamSettings {
    fn default() -> Self {
        Self {
            seed: 0,
            max_stored: LACAM_MAX_STORED,
            patience: LACAM_PATIENCE,
            max_attempts: None,
            guide: true,
        }
    }
}

/// How a LaCAM search ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LacamEnd {
    Solved,
    /// An attempt went through every configuration it could reach: no solution exists.
    NoSolution,
    /// `keep_going` said stop (a time limit), or the attempts ran out, before either.
    GaveUp,
}

impl LacamEnd {
    /// The name the summary line and the JSON use.
    pub fn name(self) -> &'static str {
        match self {
            LacamEnd::Solved => "solved",
            LacamEnd::NoSolution => "no-solution",
            LacamEnd::GaveUp => "gave-up",
        }
    }
}

/// What a LaCAM search did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LacamReport {
    pub end: LacamEnd,
    /// Attempts started (1 when the first one ended the search).
    pub attempts: u32,
    /// Configurations generated by all attempts.
    pub generated: u64,
}

/// Searches for a solution moving every robot from its start to its goal: one cell per step
/// per robot, all of the same length, the last configuration being the goals; `None` when
/// there is none or the search gave up (the report says which). Every goal must be reachable
/// from its robot's start on `grid`, starts distinct and goals distinct (the caller checks).
/// Deterministic for given settings unless `keep_going` stops it.
pub fn lacam(
    grid: &Grid,
    robots: &[LacamRobot],
    distances: &mut DistanceCache,
    settings: &LacamSettings,
    keep_going: &mut dyn FnMut() -> bool,
) -> (Option<Vec<Vec<CellIndex>>>, LacamReport) {
    let distance: Vec<_> = robots.iter().map(|r| distances.get(grid, r.goal)).collect();
    debug_assert!(robots
        .iter()
        .zip(&distance)
        .all(|(r, d)| d.get(r.start) != UNREACHABLE));
    let starts: Vec<CellIndex> = robots.iter().map(|r| r.start).collect();
    let goals: Vec<CellIndex> = robots.iter().map(|r| r.goal).collect();
    let mut report = LacamReport {
        end: LacamEnd::GaveUp,
        attempts: 0,
        generated: 0,
    };
    let guides = settings
        .guide
        .then(|| guide::guides(grid, &starts, &goals, &distance, settings.seed, keep_going));
    let mut seeds = SplitMix64::new(settings.seed);
    while settings.max_attempts.is_none_or(|n| report.attempts < n) {
        let seed = match report.attempts {
            0 => settings.seed,
            _ => seeds.next_u64(),
        };
        let patience = settings
            .patience
            .saturating_mul(1u64 << report.attempts.min(40));
        report.attempts += 1;
        let mut search =
            search::Search::new(grid, &starts, &goals, &distance, guides.as_ref(), seed);
        let end = search.run(keep_going, patience, settings.max_stored);
        report.generated += search.generated();
        tracing::debug!(
            attempt = report.attempts,
            seed,
            patience,
            generated = search.generated(),
            ?end,
            "lacam attempt"
        );
        match end {
            search::AttemptEnd::Solved(configurations) => {
                report.end = LacamEnd::Solved;
                return (Some(configurations), report);
            }
            search::AttemptEnd::Exhausted => {
                report.end = LacamEnd::NoSolution;
                return (None, report);
            }
            search::AttemptEnd::Stopped => return (None, report),
            search::AttemptEnd::Stalled | search::AttemptEnd::OutOfMemory => {}
        }
    }
    (None, report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::test_grid;

    #[test]
    fn two_robots_that_must_swap_in_a_corridor_have_no_solution() {
        let grid = test_grid(&["...."]);
        let robots = [
            LacamRobot { start: 0, goal: 3 },
            LacamRobot { start: 3, goal: 0 },
        ];
        let settings = LacamSettings::default();
        let (solution, report) = lacam(
            &grid,
            &robots,
            &mut DistanceCache::new(),
            &settings,
            &mut || true,
        );
        assert_eq!(solution, None);
        assert_eq!(report.end, LacamEnd::NoSolution, "{report:?}");
    }

    /// The instance on which the property test `lacam_plans_pass_the_checker_and_exist_
    /// whenever_prioritized_planning_solves_all` failed now and then: the goals of robots 2,
    /// 3, 5 and 6 lie in the dead-end corridor at the bottom (its door is robot 2's goal),
    /// robot 4 starts inside it and must get out. PIBT sends the robots in in the wrong order,
    /// and the search circled among the same configurations for 45,000-57,000 of them before
    /// going back to the start (`search::BACK_TO_START_ONE_IN`).
    #[test]
    fn a_dead_end_corridor_that_robots_must_enter_in_order_is_solved_in_one_short_attempt() {
        let grid = test_grid(&[
            "@...@.", "@...@.", "@@....", "......", "......", ".@..@.", "@.@@@.", "......",
        ]);
        let tasks = [
            ((5, 4), (3, 0)),
            ((2, 3), (5, 3)),
            ((5, 1), (5, 7)),
            ((5, 0), (0, 7)),
            ((2, 7), (5, 2)),
            ((0, 4), (4, 7)),
            ((2, 4), (1, 6)),
        ];
        let index = |(x, y): (u32, u32)| grid.index(crate::map::Cell::new(x, y));
        let robots: Vec<LacamRobot> = tasks
            .iter()
            .map(|&(start, goal)| LacamRobot {
                start: index(start),
                goal: index(goal),
            })
            .collect();
        for seed in 0..4 {
            for guide in [false, true] {
                let settings = LacamSettings {
                    seed,
                    guide,
                    patience: u64::MAX,
                    max_attempts: Some(1),
                    ..LacamSettings::default()
                };
                let (solution, report) = lacam(
                    &grid,
                    &robots,
                    &mut DistanceCache::new(),
                    &settings,
                    &mut || true,
                );
                let context = format!("seed {seed}, guide {guide}: {report:?}");
                assert_eq!(report.end, LacamEnd::Solved, "{context}");
                assert!(report.generated <= 2_000, "{context}");
                let steps = solution.expect("solved");
                let goals: Vec<CellIndex> = robots.iter().map(|r| r.goal).collect();
                assert_eq!(steps.last(), Some(&goals), "{context}");
                let paths: Vec<Vec<crate::map::Cell>> = (0..robots.len())
                    .map(|a| steps.iter().map(|c| grid.cell(c[a])).collect())
                    .collect();
                let tasks: Vec<crate::map::Task> = robots
                    .iter()
                    .map(|r| crate::map::Task {
                        start: grid.cell(r.start),
                        goal: grid.cell(r.goal),
                    })
                    .collect();
                let violations = crate::plan::check_solution(
                    &grid,
                    &tasks,
                    &paths,
                    &vec![true; robots.len()],
                    crate::plan::Separation::VertexEdge,
                );
                assert!(violations.is_empty(), "{context}: {violations:?}");
            }
        }
    }
}
