//! Prioritized planning: robots are planned one after another in priority order, each around
//! the reservations of all robots before it (Erdmann & Lozano-Pérez 1987; the original study's
//! scheme).
//!
//! A robot that finds no path stays on its start cell for ever, as an obstacle. Robots planned
//! *after* it see it at once; robots planned *before* it may have planned through that cell,
//! which in a real fleet is a collision. So when that happens another round follows (see
//! [`next_round`]): the crossed robot moves up the order to plan before the robot that
//! crossed it, and from there on everyone plans again; a robot moved too often becomes a
//! static obstacle instead. Every returned solution is therefore collision-free including its
//! unsolved robots, which is what the checker verifies.

use crate::map::{CellIndex, Grid};

use super::rng::SplitMix64;
use super::{
    search, Instance, PlanSettings, ReservationTable, SearchOutcome, SearchProblem, Separation,
    Solution, TableView, Workspace,
};

/// The result of planning one priority order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OrderOutcome {
    /// Per robot (task order): its path, or `None` when it stays on its start.
    pub paths: Vec<Option<Vec<CellIndex>>>,
    /// The order of the last round: the given one, with crossed robots moved up.
    pub order: Vec<usize>,
    pub expansions: u64,
    /// How many rounds were planned (1 when no failed robot was crossed).
    pub rounds: u32,
}

impl OrderOutcome {
    /// How many robots have a path.
    pub fn solved_count(&self) -> usize {
        self.paths.iter().filter(|p| p.is_some()).count()
    }

    /// The plan as a [`Solution`]: robots without a path stand on their start. One order
    /// tried, this order's expansions.
    pub fn into_solution(self, instance: &Instance) -> Solution {
        let solved = self.paths.iter().map(Option::is_some).collect();
        let paths = self
            .paths
            .into_iter()
            .enumerate()
            .map(|(a, p)| p.unwrap_or_else(|| vec![instance.grid.index(instance.tasks[a].start)]))
            .collect();
        Solution {
            paths,
            solved,
            order: self.order,
            expansions: self.expansions,
            orders_tried: 1,
        }
    }

    /// Sum of the solved robots' arrival steps.
    pub fn soc(&self) -> u64 {
        self.paths
            .iter()
            .flatten()
            .map(|p| (p.len() - 1) as u64)
            .sum()
    }
}

/// How often one robot may be moved up the order before it is left standing instead, unless
/// [`PlanSettings::promotions`] says otherwise.
pub const DEFAULT_PROMOTIONS: u8 = 2;

/// One planning round: the order it plans in, which robots it treats as static, and which
/// robots keep their paths from the round before. Rounds after the first exist only when a
/// robot that found no path was crossed by a robot above it (see the module doc).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Round {
    /// Robot indices, highest priority first.
    pub order: Vec<usize>,
    /// Per robot: stands on its start for ever, reserved before anyone plans.
    pub stuck: Vec<bool>,
    /// Per robot: how often it was moved up the order.
    pub promotions: Vec<u8>,
    /// Robots at ranks `0..keep_before` of the order keep their paths from the round before;
    /// the rest plan again.
    pub keep_before: usize,
}

impl Round {
    /// The first round: `order` as given, nobody promoted, nothing kept.
    pub fn first(order: &[usize], robots: usize) -> Self {
        Self {
            order: order.to_vec(),
            stuck: vec![false; robots],
            promotions: vec![0; robots],
            keep_before: 0,
        }
    }
}

/// The reservation table a robot plans against: scripted obstacles, frozen cells, the round's
/// stuck robots, and the robots above it in order — each `(robot, Some(path))`, or
/// `(robot, None)` for one that found no path and so stands on its start.
pub fn reservations_for<'p>(
    instance: &Instance,
    settings: &PlanSettings,
    round: &Round,
    above: impl IntoIterator<Item = (usize, Option<&'p [CellIndex]>)>,
) -> ReservationTable {
    let grid = instance.grid;
    let mut table = ReservationTable::new(grid, settings.separation);
    for o in instance.obstacles {
        table.reserve_path(o);
    }
    for &f in instance.frozen {
        table.reserve_static(f);
    }
    for (a, _) in round.stuck.iter().enumerate().filter(|(_, s)| **s) {
        table.reserve_static(grid.index(instance.tasks[a].start));
    }
    for (a, path) in above {
        reserve_outcome(&mut table, instance, a, path);
    }
    table
}

/// Reserves one robot above in `table`, as [`reservations_for`] does: its path, or its start
/// for ever when it found none. Reservations are sets, so the order in which robots are
/// reserved does not change the table: a robot process adds each path as it arrives.
pub fn reserve_outcome(
    table: &mut ReservationTable,
    instance: &Instance,
    robot: usize,
    path: Option<&[CellIndex]>,
) {
    match path {
        Some(p) => table.reserve_path(p),
        None => table.reserve_static(instance.grid.index(instance.tasks[robot].start)),
    }
}

/// The RPP rule's forbidden cells for `robot`: the starts of the robots below it in `order`
/// in the round's order that are not stuck. `None` when the rule is off.
pub fn rpp_avoid(
    instance: &Instance,
    settings: &PlanSettings,
    round: &Round,
    robot: usize,
) -> Option<Vec<bool>> {
    settings.rpp.then(|| {
        let mut avoid = vec![false; instance.grid.len()];
        let below = round.order.iter().skip_while(|&&a| a != robot).skip(1);
        for &a in below.filter(|&&a| !round.stuck[a]) {
            avoid[instance.grid.index(instance.tasks[a].start) as usize] = true;
        }
        avoid
    })
}

/// Plans one robot against `table`. With the RPP rule, a robot that finds no path while
/// avoiding `avoid` is planned again without it.
pub fn plan_robot<'t>(
    instance: &Instance,
    settings: &PlanSettings,
    table: impl Into<TableView<'t>>,
    avoid: Option<&[bool]>,
    robot: usize,
    workspace: &mut Workspace,
) -> SearchOutcome {
    let grid = instance.grid;
    let task = instance.tasks[robot];
    let distance = workspace.distances.get(grid, grid.index(task.goal));
    let mut problem = SearchProblem {
        grid,
        table: table.into(),
        start: grid.index(task.start),
        goal: grid.index(task.goal),
        distance: &distance,
        avoid,
        arrival_limit: None,
    };
    let mut outcome = search(settings.planner, &problem, workspace);
    if outcome.path.is_none() && avoid.is_some() {
        problem.avoid = None;
        let again = search(settings.planner, &problem, workspace);
        outcome = SearchOutcome {
            path: again.path,
            expansions: outcome.expansions + again.expansions,
        };
    }
    outcome
}

/// Plans one robot of a repair round: the path it had in the round before stands when the
/// new table still admits it, otherwise it searches ([`plan_robot`]). A repair round changes
/// the paths of a few robots; most robots below them still fit around the new paths, and
/// checking a path costs its length where a search costs thousands of expansions.
pub fn replan_robot<'t>(
    instance: &Instance,
    settings: &PlanSettings,
    table: impl Into<TableView<'t>>,
    avoid: Option<&[bool]>,
    robot: usize,
    previous: Option<&[CellIndex]>,
    workspace: &mut Workspace,
) -> SearchOutcome {
    let table = table.into();
    match previous {
        Some(path) if table.admits(path) => SearchOutcome {
            path: Some(path.to_vec()),
            expansions: 0,
        },
        _ => plan_robot(instance, settings, table, avoid, robot, workspace),
    }
}

/// After a round with these `paths` (per robot; `None` for stuck or failed robots): the next
/// round, or `None` when this round's plan stands because no robot that found no path is
/// crossed by a robot above it. A crossed robot moves up the order to just before the first
/// robot that crossed it, so that it plans first and the crosser plans around it; one that
/// has been moved [`PlanSettings::promotions`] times already becomes stuck instead (a static obstacle
/// for everyone). Every robot from the first changed rank on plans again. Each robot can be
/// promoted only so often and stuck robots stay stuck, so the rounds end.
pub fn next_round(
    instance: &Instance,
    settings: &PlanSettings,
    round: &Round,
    paths: &[Option<Vec<CellIndex>>],
) -> Option<Round> {
    let grid = instance.grid;
    let order = &round.order;
    let mut next = round.clone();
    // (robot to move, the robot it moves in front of)
    let mut moves: Vec<(usize, usize)> = Vec::new();
    let mut first_changed = usize::MAX;
    for (rank, &f) in order.iter().enumerate() {
        if round.stuck[f] || paths[f].is_some() {
            continue;
        }
        let cell = grid.cell(grid.index(instance.tasks[f].start));
        let crosser = order[..rank].iter().position(|&b| {
            paths[b]
                .as_deref()
                .is_some_and(|p| touches(grid, p, cell, settings.separation))
        });
        let Some(c) = crosser else {
            continue;
        };
        first_changed = first_changed.min(c);
        if round.promotions[f] < settings.promotions {
            next.promotions[f] += 1;
            moves.push((f, order[c]));
        } else {
            next.stuck[f] = true;
        }
    }
    if first_changed == usize::MAX {
        return None;
    }
    if !moves.is_empty() {
        let moved: Vec<usize> = moves.iter().map(|&(f, _)| f).collect();
        next.order.clear();
        for &a in order {
            for &(f, before) in &moves {
                if before == a {
                    next.order.push(f);
                }
            }
            if !moved.contains(&a) {
                next.order.push(a);
            }
        }
    }
    next.keep_before = first_changed;
    Some(next)
}

/// Plans the robots in `order` (indices into `instance.tasks`, highest priority first),
/// round after round until no failed robot is crossed (see [`next_round`]).
pub fn plan_in_order(
    instance: &Instance,
    order: &[usize],
    settings: &PlanSettings,
    workspace: &mut Workspace,
) -> OrderOutcome {
    plan_in_order_unless(instance, order, settings, workspace, usize::MAX)
        .expect("no failure limit")
}

/// [`plan_in_order`], but `None` as soon as more than `max_failed` robots of a round are
/// without a path (stuck ones included): for a caller that has a better method for instances
/// where prioritized planning fails, and wants to know without paying for the repair rounds.
pub fn plan_in_order_unless(
    instance: &Instance,
    order: &[usize],
    settings: &PlanSettings,
    workspace: &mut Workspace,
    max_failed: usize,
) -> Option<OrderOutcome> {
    plan_in_order_within(instance, order, settings, workspace, max_failed, u64::MAX)
}

/// What a plan is expected to cost once the improvement step has planned its robots without
/// a path: each solved robot its arrival, each robot without a path twice its distance (a
/// guess: it has to find its way around robots that are already planned), a robot that can
/// never arrive nothing. `lower_bounds`: [`LowerBounds::per_robot`](super::LowerBounds).
/// Lets `--method auto` compare a plan that leaves a few robots without a path with one that
/// solves them all.
pub fn expected_cost<'p>(
    paths: impl IntoIterator<Item = Option<&'p [CellIndex]>>,
    lower_bounds: &[u64],
) -> u64 {
    paths
        .into_iter()
        .zip(lower_bounds)
        .map(|(path, &lb)| match path {
            Some(p) => (p.len() - 1) as u64,
            None => 2 * lb,
        })
        .sum()
}

/// [`plan_in_order_unless`], and also `None` as soon as the plan can no longer have an
/// [`expected_cost`] of at most `max_cost`: the robots planned so far at their cost, those
/// left without a path at twice their distance, and the robots still to plan at their
/// distance already come to more. For a caller that has a plan of that cost already.
pub fn plan_in_order_within(
    instance: &Instance,
    order: &[usize],
    settings: &PlanSettings,
    workspace: &mut Workspace,
    max_failed: usize,
    max_cost: u64,
) -> Option<OrderOutcome> {
    let n = instance.tasks.len();
    let lower_bounds =
        super::lower_bounds(instance.grid, instance.tasks, &mut workspace.distances).per_robot;
    let mut round = Round::first(order, n);
    let mut paths: Vec<Option<Vec<CellIndex>>> = vec![None; n];
    let mut expansions = 0;
    let mut rounds = 0;
    loop {
        rounds += 1;
        let (kept, rest) = round.order.split_at(round.keep_before);
        let mut table = reservations_for(
            instance,
            settings,
            &round,
            kept.iter().map(|&a| (a, paths[a].as_deref())),
        );
        let mut previous: Vec<Option<Vec<CellIndex>>> = vec![None; n];
        for &a in rest {
            previous[a] = paths[a].take();
        }
        let mut failed = round.stuck.iter().filter(|s| **s).count()
            + kept.iter().filter(|&&a| paths[a].is_none()).count();
        // The expected cost with every robot of `rest` not yet planned at its distance.
        let mut expected = expected_cost(paths.iter().map(Option::as_deref), &lower_bounds);
        for &a in rest.iter().filter(|&&a| !round.stuck[a]) {
            expected -= lower_bounds[a];
        }
        if expected > max_cost {
            return None;
        }
        for &a in rest.iter().filter(|&&a| !round.stuck[a]) {
            let avoid = rpp_avoid(instance, settings, &round, a);
            let outcome = replan_robot(
                instance,
                settings,
                &table,
                avoid.as_deref(),
                a,
                previous[a].as_deref(),
                workspace,
            );
            expansions += outcome.expansions;
            reserve_outcome(&mut table, instance, a, outcome.path.as_deref());
            failed += usize::from(outcome.path.is_none());
            if failed > max_failed {
                return None;
            }
            // Its distance becomes its cost, or twice its distance.
            expected += match &outcome.path {
                Some(p) => (p.len() - 1) as u64 - lower_bounds[a],
                None => lower_bounds[a],
            };
            if expected > max_cost {
                return None;
            }
            paths[a] = outcome.path;
        }
        tracing::debug!(
            rounds,
            replanned = rest.len(),
            failed = rest.iter().filter(|&&a| paths[a].is_none()).count(),
            expansions,
            "planned a round"
        );
        match next_round(instance, settings, &round, &paths) {
            Some(next) => round = next,
            None => {
                return Some(OrderOutcome {
                    paths,
                    order: round.order,
                    expansions,
                    rounds,
                })
            }
        }
    }
}

/// Whether a robot following `path` (and staying on its last cell) ever comes too close to a
/// robot standing on `cell` for ever.
fn touches(
    grid: &Grid,
    path: &[CellIndex],
    cell: crate::map::Cell,
    separation: Separation,
) -> bool {
    match separation {
        Separation::VertexEdge => path.iter().any(|&c| grid.cell(c) == cell),
        Separation::Seed => {
            let near = |c: CellIndex| grid.cell(c).manhattan(cell) < 2;
            path.iter().skip(1).any(|&c| near(c)) || path.last().is_some_and(|&c| near(c))
        }
    }
}

/// Plans `initial_order`, then, while robots stay unsolved and `keep_going()` says so, up to
/// `settings.restarts` other orders: the robots that failed in the best order so far move to
/// the front, and the rest are shuffled. The best order (most robots solved, then lowest sum of
/// costs, then first found) wins. Deterministic for a given seed as long as `keep_going` does
/// not cut the restarts short.
pub fn plan(
    instance: &Instance,
    settings: &PlanSettings,
    initial_order: &[usize],
    workspace: &mut Workspace,
    keep_going: &mut dyn FnMut() -> bool,
) -> Solution {
    let mut rng = SplitMix64::new(settings.seed);
    let mut order = initial_order.to_vec();
    let mut best = plan_in_order(instance, &order, settings, workspace);
    let mut expansions = best.expansions;
    let mut orders_tried = 1;
    let n = instance.tasks.len();
    while orders_tried <= settings.restarts && best.solved_count() < n && keep_going() {
        let (mut failed, mut rest): (Vec<usize>, Vec<usize>) =
            best.order.iter().partition(|&&a| best.paths[a].is_none());
        rng.shuffle(&mut failed);
        rng.shuffle(&mut rest);
        order.clear();
        order.extend(failed);
        order.extend(rest);
        let outcome = plan_in_order(instance, &order, settings, workspace);
        expansions += outcome.expansions;
        orders_tried += 1;
        let better = (outcome.solved_count(), std::cmp::Reverse(outcome.soc()))
            > (best.solved_count(), std::cmp::Reverse(best.soc()));
        if better {
            best = outcome;
        }
    }
    Solution {
        expansions,
        orders_tried,
        ..best.into_solution(instance)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(rows: &[&str]) -> Grid {
        crate::map::test_grid(rows)
    }

    use crate::map::test_task as task;

    #[test]
    fn robot_behind_a_stuck_robot_goes_around() {
        let g = grid(&[
            "@@@@@@@@@",
            "@.......@",
            "@.@@@@@.@",
            "@.@...@.@",
            "@.@@@@@.@",
            "@.......@",
            "@@@@@@@@@",
        ]);
        let tasks = [task((1, 3), (4, 3)), task((1, 1), (1, 5))];
        let instance = Instance::new(&g, &tasks);
        let out = plan_in_order(
            &instance,
            &[0, 1],
            &PlanSettings::default(),
            &mut Workspace::new(),
        );
        assert!(out.paths[0].is_none());
        assert_eq!(out.paths[1].as_ref().map(|p| p.len() - 1), Some(16));
    }

    #[test]
    fn a_repair_round_keeps_paths_that_still_fit() {
        let g = grid(&["....."]);
        let tasks = [task((0, 0), (4, 0))];
        let instance = Instance::new(&g, &tasks);
        let settings = PlanSettings::default();
        let mut workspace = Workspace::new();
        let mut table = ReservationTable::new(&g, settings.separation);
        // A detour-free path with a wait: still admitted, so kept as it is, unsearched.
        let previous = [0, 0, 1, 2, 3, 4];
        let mut replan = |table: &ReservationTable| {
            replan_robot(
                &instance,
                &settings,
                table,
                None,
                0,
                Some(&previous),
                &mut workspace,
            )
        };
        let kept = replan(&table);
        assert_eq!(kept.path.as_deref(), Some(&previous[..]));
        assert_eq!(kept.expansions, 0);
        // Once a higher robot stands on (2, 0) at step 3, it is searched again.
        table.reserve_path(&[2, 2, 2, 2, 3]);
        let again = replan(&table);
        assert!(again.expansions > 0);
        assert_ne!(again.path.as_deref(), Some(&previous[..]));
    }

    #[test]
    fn promotions_bound_how_often_a_crossed_robot_moves_up() {
        // Robot 2 cannot reach its goal (a wall is in the way) and robot 1 drives over its
        // start: it moves in front of robot 1, or with no promotions left stays as an
        // obstacle that robot 1 must plan around.
        let g = grid(&["...@."]);
        let tasks = [task((0, 0), (2, 0)), task((1, 0), (4, 0))];
        let instance = Instance::new(&g, &tasks);
        let crossed = vec![Some(vec![0, 1, 2]), None];
        let round = Round::first(&[0, 1], 2);
        let promoting = PlanSettings::default();
        let next = next_round(&instance, &promoting, &round, &crossed).expect("a repair round");
        assert_eq!(next.order, [1, 0]);
        assert_eq!(next.stuck, [false, false]);
        let stubborn = PlanSettings {
            promotions: 0,
            ..promoting
        };
        let next = next_round(&instance, &stubborn, &round, &crossed).expect("a repair round");
        assert_eq!(next.order, [0, 1]);
        assert_eq!(next.stuck, [false, true]);
        assert_eq!(next.keep_before, 0);
    }

    #[test]
    fn a_plan_that_cannot_beat_a_given_cost_is_given_up() {
        // Robot 0 parks on (2, 0) at step 2 before robot 1 can pass it: robot 1 has no path,
        // and counts twice its distance of 3.
        let g = grid(&["....."]);
        let tasks = [task((0, 0), (2, 0)), task((4, 0), (1, 0))];
        let instance = Instance::new(&g, &tasks);
        let settings = PlanSettings::default();
        let mut workspace = Workspace::new();
        let mut within = |max_failed, max_cost| {
            plan_in_order_within(
                &instance,
                &[0, 1],
                &settings,
                &mut workspace,
                max_failed,
                max_cost,
            )
        };
        let outcome = within(1, 8).expect("expected cost 8");
        assert_eq!(outcome.solved_count(), 1);
        assert_eq!(
            expected_cost(outcome.paths.iter().map(Option::as_deref), &[2, 3]),
            2 + 2 * 3
        );
        assert!(within(1, 7).is_none());
        assert!(within(0, 8).is_none());
        // Robot 0 alone at its distance: 1 already exceeds what robot 0 costs.
        assert!(within(1, 1).is_none());
        assert_eq!(expected_cost([None, Some(&[0u32, 1][..])], &[0, 5]), 1);
    }
}
