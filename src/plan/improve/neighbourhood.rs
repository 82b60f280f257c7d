//! Which robots one iteration of the improvement step re-plans together: three ways of
//! choosing a neighbourhood (those of MAPF-LNS, Li et al. IJCAI 2021), picked adaptively by
//! how much each has improved the plan lately.
//!
//! - **delay**: the robot that arrives latest compared with its distance (or a robot without
//!   a path), and the robots in its way: random walks through space-time from points of its
//!   path, each step to a cell from which it could still arrive earlier, collect the robots
//!   that stand there then. A tabu list makes the next iterations start from other robots,
//!   except from a robot without a path: that one starts every delay neighbourhood until it
//!   has one (with the tabu list it waited for every delayed robot to have had its turn, a
//!   hundred iterations on room-32-32-4 with 100 robots, longer than the budget).
//! - **intersection**: the robots that pass the cells around a random junction of the map
//!   (a cell with three or more free neighbours), where robots wait for each other.
//! - **random**: robots drawn at random, which mixes the plan where the others do not reach.

use std::sync::Arc;

use crate::map::{CellIndex, DistanceTable, Grid, NO_CELL, UNREACHABLE};

use super::super::rng::SplitMix64;
use super::occupancy::Occupancy;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Kind {
    Delay,
    Intersection,
    Random,
}

const KINDS: [Kind; 3] = [Kind::Delay, Kind::Intersection, Kind::Random];

/// How fast a kind's weight follows its latest improvements. MAPF-LNS uses 0.01; here the
/// runs are short (often a few hundred iterations), and 0.1 lets the delay neighbourhoods,
/// which make most of the gains, take over sooner (random-32-32-10 with 100 robots, 100
/// iterations: sum of costs 1.047 × the lower bound against 1.072).
const REACTION: f64 = 0.1;

/// What the neighbourhoods are chosen from: the plan as it stands.
pub(super) struct PlanView<'a> {
    pub grid: &'a Grid,
    pub paths: &'a [Vec<CellIndex>],
    pub solved: &'a [bool],
    /// Per robot its distance to its goal, [`UNREACHABLE`] for a robot that can never arrive
    /// (which no neighbourhood takes).
    pub lower_bound: &'a [u32],
    pub distance: &'a [Arc<DistanceTable>],
    pub occupancy: &'a Occupancy,
}

impl PlanView<'_> {
    fn eligible(&self, robot: usize) -> bool {
        self.lower_bound[robot] != UNREACHABLE
    }

    /// Steps lost against the robot's distance; `u32::MAX` for a robot without a path.
    fn delay(&self, robot: usize) -> u32 {
        if self.solved[robot] {
            (self.paths[robot].len() - 1) as u32 - self.lower_bound[robot]
        } else {
            u32::MAX
        }
    }
}

/// A delay neighbourhood around a robot without a path takes at least this many robots: it
/// usually has several robots in its way (Berlin_1_256 with 1000 robots: its last two robots
/// were solved by neighbourhoods of 8, never by ones of 2 or 4).
const UNSOLVED_SIZE: usize = 8;

/// The adaptive choice of neighbourhoods and what it remembers between iterations.
pub(super) struct Chooser {
    weights: [f64; 3],
    /// Robots that started a delay neighbourhood lately.
    tabu: Vec<bool>,
    junctions: Vec<CellIndex>,
}

impl Chooser {
    pub(super) fn new(grid: &Grid, robots: usize) -> Self {
        let free = (0..grid.len() as CellIndex).filter(|&c| grid.is_free_index(c));
        let mut junctions: Vec<CellIndex> = free
            .clone()
            .filter(|&c| grid.neighbours(c).count() >= 3)
            .collect();
        if junctions.is_empty() {
            junctions = free.collect();
        }
        Self {
            weights: [1.0; 3],
            tabu: vec![false; robots],
            junctions,
        }
    }

    pub(super) fn choose_kind(&self, rng: &mut SplitMix64) -> Kind {
        KINDS[pick(&self.weights, rng)]
    }

    /// Records what a neighbourhood of `kind` gained (0 when it was rejected or equal).
    pub(super) fn reward(&mut self, kind: Kind, gain: f64) {
        let k = KINDS.iter().position(|&c| c == kind).unwrap_or(0);
        self.weights[k] = REACTION * gain + (1.0 - REACTION) * self.weights[k];
    }

    /// Up to `size` robots (distinct, eligible); empty when there is nothing to improve.
    pub(super) fn build(
        &mut self,
        kind: Kind,
        plan: &PlanView,
        size: usize,
        rng: &mut SplitMix64,
    ) -> Vec<usize> {
        match kind {
            Kind::Delay => self.by_delay(plan, size, rng),
            Kind::Intersection => self.by_junction(plan, size, rng),
            Kind::Random => by_chance(plan, size, rng),
        }
    }

    fn by_delay(&mut self, plan: &PlanView, size: usize, rng: &mut SplitMix64) -> Vec<usize> {
        let most_delayed = |tabu: &[bool]| {
            (0..plan.paths.len())
                .filter(|&a| plan.eligible(a) && (!tabu[a] || !plan.solved[a]) && plan.delay(a) > 0)
                .max_by_key(|&a| (plan.delay(a), std::cmp::Reverse(a)))
        };
        let first = match most_delayed(&self.tabu) {
            Some(a) => a,
            None => {
                self.tabu.iter_mut().for_each(|t| *t = false);
                match most_delayed(&self.tabu) {
                    Some(a) => a,
                    None => return Vec::new(),
                }
            }
        };
        self.tabu[first] = true;
        let size = if plan.solved[first] {
            size
        } else {
            size.max(UNSOLVED_SIZE)
        };
        let mut members = vec![first];
        if !plan.solved[first] {
            // The robots parked for ever where it must pass, if it must; then, since walks
            // from its start rarely get far, the robots along its shortest way, up to its
            // goal.
            parked_in_the_way(plan, first, &mut members, size);
            shortest_way(plan, first, &mut members, size, rng);
        }
        // As many walks as it takes, within reason: a robot with room around it has no one
        // in its way.
        for _ in 0..size * 4 {
            if members.len() >= size {
                break;
            }
            let walker = members[rng.below(members.len())];
            random_walk(plan, walker, &mut members, size, rng);
        }
        members
    }

    fn by_junction(&self, plan: &PlanView, size: usize, rng: &mut SplitMix64) -> Vec<usize> {
        let grid = plan.grid;
        let start = self.junctions[rng.below(self.junctions.len())];
        let mut members = Vec::new();
        let mut seen = vec![start];
        let mut head = 0;
        // Breadth first from the junction; at most a few cells per robot wanted, so that the
        // robots stay close together.
        while head < seen.len() && head < size * 8 && members.len() < size {
            let cell = seen[head];
            head += 1;
            for robot in plan.occupancy.visitors(cell) {
                if members.len() < size && plan.eligible(robot) && !members.contains(&robot) {
                    members.push(robot);
                }
            }
            for n in grid.neighbours(cell) {
                if !seen.contains(&n) {
                    seen.push(n);
                }
            }
        }
        members
    }
}

/// An index drawn with probability proportional to its weight.
fn pick(weights: &[f64], rng: &mut SplitMix64) -> usize {
    let total: f64 = weights.iter().sum();
    let mut x = (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * total;
    for (i, &w) in weights.iter().enumerate() {
        if x < w {
            return i;
        }
        x -= w;
    }
    weights.len() - 1
}

fn by_chance(plan: &PlanView, size: usize, rng: &mut SplitMix64) -> Vec<usize> {
    let n = plan.paths.len();
    let mut members = Vec::new();
    for _ in 0..size * 4 {
        if members.len() >= size {
            break;
        }
        let robot = rng.below(n);
        if plan.eligible(robot) && !members.contains(&robot) {
            members.push(robot);
        }
    }
    members
}

/// The robots parked for ever on a way of `robot` from its start to its goal that crosses as
/// few of them as there are (a 0-1 breadth-first search over cells, a cell with a robot parked
/// on it costing 1; when it arrives is not looked at): the robots without which it may have a
/// way. On room-32-32-4 with 100 robots the last robot of the goal-traffic plan was walled
/// out of its goal's room by two robots parked at its doors, which no walk along its
/// shortest way met when they were there.
fn parked_in_the_way(plan: &PlanView, robot: usize, members: &mut Vec<usize>, size: usize) {
    let grid = plan.grid;
    let start = plan.paths[robot][0];
    let goal = plan.distance[robot].goal();
    let parked = |cell: CellIndex| {
        plan.occupancy
            .parked_on(cell)
            .filter(|&other| other != robot && plan.eligible(other))
    };
    let mut cost = vec![u32::MAX; grid.len()];
    let mut parent = vec![NO_CELL; grid.len()];
    let mut queue = std::collections::VecDeque::new();
    cost[start as usize] = 0;
    queue.push_back(start);
    while let Some(cell) = queue.pop_front() {
        if cell == goal {
            break;
        }
        for next in grid.neighbours(cell) {
            let step = u32::from(parked(next).is_some());
            let c = cost[cell as usize] + step;
            if c < cost[next as usize] {
                cost[next as usize] = c;
                parent[next as usize] = cell;
                if step == 0 {
                    queue.push_front(next);
                } else {
                    queue.push_back(next);
                }
            }
        }
    }
    if cost[goal as usize] == u32::MAX {
        return;
    }
    let mut cell = goal;
    while cell != start && members.len() < size {
        if let Some(other) = parked(cell) {
            if !members.contains(&other) {
                members.push(other);
            }
        }
        cell = parent[cell as usize];
    }
}

/// The robots on a shortest way of `robot` (random among equals) from its start at step 0,
/// each where it is when the robot would be, and those that come onto its goal after it.
fn shortest_way(
    plan: &PlanView,
    robot: usize,
    members: &mut Vec<usize>,
    size: usize,
    rng: &mut SplitMix64,
) {
    let distance = &plan.distance[robot];
    let add = |other: usize, members: &mut Vec<usize>| {
        if members.len() < size
            && other != robot
            && plan.eligible(other)
            && !members.contains(&other)
        {
            members.push(other);
        }
    };
    let mut cell = plan.paths[robot][0];
    let mut t = 0;
    let mut closer = [0 as CellIndex; 4];
    while distance.get(cell) > 0 {
        let mut count = 0;
        for n in plan.grid.neighbours(cell) {
            if distance.get(n) < distance.get(cell) {
                closer[count] = n;
                count += 1;
            }
        }
        if count == 0 {
            return;
        }
        cell = closer[rng.below(count)];
        t += 1;
        if let Some(other) = plan.occupancy.at(cell, t) {
            add(other, members);
        }
    }
    for other in plan.occupancy.visitors(cell) {
        add(other, members);
    }
}

/// One random walk through space-time for `walker`, from a random step of its path (from its
/// start at step 0 when it has none), each step to a neighbour or staying, only where it could
/// still arrive earlier than it does now; the robots met on the way join `members`.
fn random_walk(
    plan: &PlanView,
    walker: usize,
    members: &mut Vec<usize>,
    size: usize,
    rng: &mut SplitMix64,
) {
    let path = &plan.paths[walker];
    let distance = &plan.distance[walker];
    let (mut t, mut cell, arrival) = if plan.solved[walker] {
        let arrival = (path.len() - 1) as u32;
        if arrival == 0 {
            return;
        }
        let t = rng.below(arrival as usize) as u32;
        (t, path[t as usize], arrival)
    } else {
        // Without a path: anything up to twice the distance and a margin is an improvement.
        (0, path[0], plan.lower_bound[walker] * 2 + 8)
    };
    let mut next = [0 as CellIndex; 5];
    while t + 1 < arrival {
        let mut count = 0;
        for n in plan.grid.neighbours(cell).chain([cell]) {
            if (t + 1).saturating_add(distance.get(n)) < arrival {
                next[count] = n;
                count += 1;
            }
        }
        if count == 0 {
            return;
        }
        cell = next[rng.below(count)];
        t += 1;
        if let Some(robot) = plan.occupancy.at(cell, t) {
            if robot != walker && plan.eligible(robot) && !members.contains(&robot) {
                members.push(robot);
                if members.len() >= size {
                    return;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::{test_grid, Cell};

    /// What a [`PlanView`] of `paths` (robots going to `goals`) is made of: the goals'
    /// distance tables, each robot's lower bound from its start, and who stands where when.
    fn plan_parts(
        grid: &Grid,
        paths: &[Vec<CellIndex>],
        goals: &[CellIndex],
    ) -> (Vec<Arc<DistanceTable>>, Vec<u32>, Occupancy) {
        let distance: Vec<_> = goals
            .iter()
            .map(|&g| Arc::new(DistanceTable::new(grid, g)))
            .collect();
        let lower_bound = (0..goals.len())
            .map(|a| distance[a].get(paths[a][0]))
            .collect();
        let mut occupancy = Occupancy::new(grid.len());
        for (a, path) in paths.iter().enumerate() {
            occupancy.add(a, path);
        }
        (distance, lower_bound, occupancy)
    }

    #[test]
    fn a_robot_without_a_path_starts_every_delay_neighbourhood_until_it_has_one() {
        // Robot 0 has no path; robot 1 arrives two steps late; robot 2 is on time.
        let grid = test_grid(&["......", "......"]);
        let cell = |x, y| grid.index(Cell::new(x, y));
        let paths = vec![
            vec![cell(0, 0)],
            vec![cell(0, 1), cell(0, 1), cell(0, 1), cell(1, 1)],
            vec![cell(5, 0), cell(5, 1)],
        ];
        let goals = [cell(5, 0), cell(1, 1), cell(5, 1)];
        let (distance, lower_bound, occupancy) = plan_parts(&grid, &paths, &goals);
        let solved = [false, true, true];
        let view = PlanView {
            grid: &grid,
            paths: &paths,
            solved: &solved,
            lower_bound: &lower_bound,
            distance: &distance,
            occupancy: &occupancy,
        };
        let mut chooser = Chooser::new(&grid, 3);
        let mut rng = SplitMix64::new(0);
        for _ in 0..3 {
            let members = chooser.build(Kind::Delay, &view, 2, &mut rng);
            assert_eq!(members.first(), Some(&0), "{members:?}");
        }
        // Once it has a path, the tabu list sends the next neighbourhoods elsewhere.
        let solved = [true, true, true];
        let paths = {
            let mut p = paths.clone();
            p[0] = vec![
                cell(0, 0),
                cell(1, 0),
                cell(2, 0),
                cell(3, 0),
                cell(4, 0),
                cell(5, 0),
            ];
            p
        };
        let view = PlanView {
            paths: &paths,
            solved: &solved,
            ..view
        };
        let first = chooser.build(Kind::Delay, &view, 2, &mut rng);
        assert_eq!(first.first(), Some(&1), "{first:?}");
    }

    #[test]
    fn the_robots_parked_in_the_way_of_a_robot_without_a_path_are_found() {
        // Robot 1 parks on (1, 0), the only way from robot 0's start to its goal; robot 2
        // parks out of the way.
        let grid = test_grid(&["...", "@.@", "..."]);
        let cell = |x, y| grid.index(Cell::new(x, y));
        let paths = vec![
            vec![cell(0, 0)],
            vec![cell(1, 1), cell(1, 0)],
            vec![cell(2, 2), cell(1, 2), cell(0, 2)],
        ];
        let goals = [cell(2, 0), cell(1, 0), cell(0, 2)];
        let (distance, lower_bound, occupancy) = plan_parts(&grid, &paths, &goals);
        let view = PlanView {
            grid: &grid,
            paths: &paths,
            solved: &[false, true, true],
            lower_bound: &lower_bound,
            distance: &distance,
            occupancy: &occupancy,
        };
        let mut members = vec![0];
        parked_in_the_way(&view, 0, &mut members, 8);
        assert_eq!(members, [0, 1]);
    }
}
