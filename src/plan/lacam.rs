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
//! Solutions are feasible but not near-optimal (robots shuffle aside and back); the paths use
//! the vertex-edge separation rule only.

use std::collections::VecDeque;
use std::hash::{Hash, Hasher};
use std::sync::Arc;

use rustc_hash::{FxHashMap, FxHasher};

use super::rng::SplitMix64;
use super::Solution;
use crate::map::{CellIndex, DistanceCache, DistanceTable, Grid, Task, NO_CELL, UNREACHABLE};

/// No robot (in the occupancy arrays) or no constraint parent.
const NONE: u32 = u32::MAX;

/// The search keeps three numbers per robot per configuration (cell, priority, order) and
/// four per constraint it tried: it gives up once it holds this many, about 120 MB. (On an
/// instance without a solution the constraints grow with every step of the search, so this
/// also bounds its time: a few seconds.)
pub const LACAM_MAX_STORED: usize = 30_000_000;

/// One robot to move: from `start` to `goal` on the grid it is planned on.
#[derive(Debug, Clone, Copy)]
pub struct LacamRobot {
    pub start: CellIndex,
    pub goal: CellIndex,
}

/// What a LaCAM search ended with.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LacamOutcome {
    /// One cell per step per robot, all of the same length, the last configuration being the
    /// goals.
    Solved {
        configurations: Vec<Vec<CellIndex>>,
        /// Configurations the search generated.
        generated: u64,
    },
    /// The search went through every configuration it could reach: no solution exists.
    NoSolution { generated: u64 },
    /// Memory budget or `keep_going` ran out first.
    GaveUp { generated: u64 },
}

/// One low-level node: "robot `who` moves to `cell`" on top of its parent's constraints.
#[derive(Debug, Clone, Copy)]
struct Constraint {
    parent: u32,
    who: u32,
    cell: CellIndex,
    /// How many robots this constraint and its ancestors fix (0 at the root).
    depth: u32,
}

/// The root constraint: no robot fixed. Every configuration starts its low-level tree with it.
const ROOT_CONSTRAINT: u32 = 0;

/// A high-level node: a configuration, where it came from, and the constraints not yet tried.
struct Node {
    parent: u32,
    pending: VecDeque<u32>,
}

struct Search<'a> {
    grid: &'a Grid,
    robots: usize,
    goals: Vec<CellIndex>,
    distance: Vec<Arc<DistanceTable>>,
    /// Per node, `robots` entries each: its configuration, PIBT priorities, robot order.
    configurations: Vec<CellIndex>,
    priorities: Vec<f32>,
    orders: Vec<u32>,
    nodes: Vec<Node>,
    constraints: Vec<Constraint>,
    /// Configuration hash -> newest node with that hash; older ones chain through `same_hash`.
    by_hash: FxHashMap<u64, u32>,
    same_hash: Vec<u32>,
    // PIBT's working state, reused for every successor.
    now: Vec<CellIndex>,
    next: Vec<CellIndex>,
    occupied_now: Vec<u32>,
    occupied_next: Vec<u32>,
    fixed: Vec<(u32, CellIndex)>,
    rng: SplitMix64,
    generated: u64,
}

/// Searches for a solution moving every robot from its start to its goal. Every goal must be
/// reachable from its robot's start on `grid`, starts distinct and goals distinct (the caller
/// checks). Deterministic for a given `seed` unless `keep_going` stops it.
pub fn lacam(
    grid: &Grid,
    robots: &[LacamRobot],
    distances: &mut DistanceCache,
    seed: u64,
    keep_going: &mut dyn FnMut() -> bool,
) -> LacamOutcome {
    let n = robots.len();
    let distance: Vec<_> = robots.iter().map(|r| distances.get(grid, r.goal)).collect();
    debug_assert!(robots
        .iter()
        .zip(&distance)
        .all(|(r, d)| d.get(r.start) != UNREACHABLE));
    let mut search = Search {
        grid,
        robots: n,
        goals: robots.iter().map(|r| r.goal).collect(),
        distance,
        configurations: Vec::new(),
        priorities: Vec::new(),
        orders: Vec::new(),
        nodes: Vec::new(),
        constraints: vec![Constraint {
            parent: NONE,
            who: NONE,
            cell: NO_CELL,
            depth: 0,
        }],
        by_hash: FxHashMap::default(),
        same_hash: Vec::new(),
        now: vec![NO_CELL; n],
        next: vec![NO_CELL; n],
        occupied_now: vec![NONE; grid.len()],
        occupied_next: vec![NONE; grid.len()],
        fixed: Vec::new(),
        rng: SplitMix64::new(seed),
        generated: 0,
    };
    let starts: Vec<CellIndex> = robots.iter().map(|r| r.start).collect();
    search.add_node(&starts, None);
    search.run(keep_going)
}

impl Search<'_> {
    fn configuration(&self, node: u32) -> &[CellIndex] {
        let at = node as usize * self.robots;
        &self.configurations[at..at + self.robots]
    }

    fn run(&mut self, keep_going: &mut dyn FnMut() -> bool) -> LacamOutcome {
        let mut stack = vec![0u32];
        let mut successor = vec![NO_CELL; self.robots];
        let mut rounds = 0u64;
        while let Some(&top) = stack.last() {
            rounds += 1;
            if rounds.is_multiple_of(256) && !keep_going() {
                return LacamOutcome::GaveUp {
                    generated: self.generated,
                };
            }
            if self.configuration(top) == self.goals.as_slice() {
                return LacamOutcome::Solved {
                    configurations: self.backtrack(top),
                    generated: self.generated,
                };
            }
            let Some(constraint) = self.nodes[top as usize].pending.pop_front() else {
                stack.pop();
                continue;
            };
            if self.nodes.len() * self.robots * 3 + self.constraints.len() * 4 > LACAM_MAX_STORED {
                return LacamOutcome::GaveUp {
                    generated: self.generated,
                };
            }
            self.grow_constraints(top, constraint);
            if !self.successor(top, constraint) {
                continue;
            }
            self.generated += 1;
            successor.copy_from_slice(&self.next);
            match self.find(&successor) {
                Some(known) => stack.push(known),
                None => {
                    let node = self.add_node(&successor, Some(top));
                    stack.push(node);
                }
            }
        }
        LacamOutcome::NoSolution {
            generated: self.generated,
        }
    }

    fn hash(configuration: &[CellIndex]) -> u64 {
        let mut hasher = FxHasher::default();
        configuration.hash(&mut hasher);
        hasher.finish()
    }

    fn find(&self, configuration: &[CellIndex]) -> Option<u32> {
        let mut node = *self.by_hash.get(&Self::hash(configuration))?;
        while node != NONE {
            if self.configuration(node) == configuration {
                return Some(node);
            }
            node = self.same_hash[node as usize];
        }
        None
    }

    /// Stores a new configuration with PIBT's priorities: a robot away from its goal gains one
    /// each step, one at its goal drops back to its fraction, so long-waiting robots go first.
    fn add_node(&mut self, configuration: &[CellIndex], parent: Option<u32>) -> u32 {
        let node = self.nodes.len() as u32;
        let n = self.robots;
        for (i, &cell) in configuration.iter().enumerate() {
            let priority = match parent {
                None => self.distance[i].get(cell) as f32 / n as f32,
                Some(p) => {
                    let before = self.priorities[p as usize * n + i];
                    if cell == self.goals[i] {
                        before.fract()
                    } else {
                        before + 1.0
                    }
                }
            };
            self.priorities.push(priority);
        }
        self.configurations.extend_from_slice(configuration);
        let at = node as usize * n;
        let priorities = &self.priorities[at..at + n];
        let mut order: Vec<u32> = (0..n as u32).collect();
        // Stable: equal priorities keep the scenario order.
        order.sort_by(|&a, &b| priorities[b as usize].total_cmp(&priorities[a as usize]));
        self.orders.extend_from_slice(&order);
        let hash = Self::hash(configuration);
        let older = self.by_hash.insert(hash, node).unwrap_or(NONE);
        self.same_hash.push(older);
        self.nodes.push(Node {
            parent: parent.unwrap_or(NONE),
            pending: VecDeque::from([ROOT_CONSTRAINT]),
        });
        node
    }

    /// Adds the children of `constraint` at `node`: the next robot in the node's order fixed
    /// to each of its five moves, in random order.
    fn grow_constraints(&mut self, node: u32, constraint: u32) {
        let depth = self.constraints[constraint as usize].depth as usize;
        if depth >= self.robots {
            return;
        }
        let who = self.orders[node as usize * self.robots + depth];
        let from = self.configuration(node)[who as usize];
        let mut moves = [NO_CELL; 5];
        let mut count = 0;
        for cell in self.grid.adjacency()[from as usize] {
            if cell != NO_CELL {
                moves[count] = cell;
                count += 1;
            }
        }
        moves[count] = from;
        count += 1;
        self.rng.shuffle(&mut moves[..count]);
        for &cell in &moves[..count] {
            let id = self.constraints.len() as u32;
            self.constraints.push(Constraint {
                parent: constraint,
                who,
                cell,
                depth: depth as u32 + 1,
            });
            self.nodes[node as usize].pending.push_back(id);
        }
    }

    /// One PIBT step from `node`'s configuration that obeys `constraint`, into `self.next`;
    /// `false` when the constraints conflict or PIBT finds no move for some robot.
    fn successor(&mut self, node: u32, constraint: u32) -> bool {
        let n = self.robots;
        let at = node as usize * n;
        for robot in 0..n {
            let before = self.now[robot];
            if before != NO_CELL && self.occupied_now[before as usize] == robot as u32 {
                self.occupied_now[before as usize] = NONE;
            }
            let planned = self.next[robot];
            if planned != NO_CELL {
                self.occupied_next[planned as usize] = NONE;
                self.next[robot] = NO_CELL;
            }
            let cell = self.configurations[at + robot];
            self.now[robot] = cell;
            self.occupied_now[cell as usize] = robot as u32;
        }
        self.fixed.clear();
        let mut c = constraint;
        while c != ROOT_CONSTRAINT {
            let Constraint {
                parent, who, cell, ..
            } = self.constraints[c as usize];
            self.fixed.push((who, cell));
            c = parent;
        }
        for k in (0..self.fixed.len()).rev() {
            let (who, cell) = self.fixed[k];
            if self.occupied_next[cell as usize] != NONE {
                return false;
            }
            // The robot on the target cell must not be moving into this robot's cell.
            let from = self.now[who as usize];
            let into_from = self.occupied_next[from as usize];
            if into_from != NONE && into_from == self.occupied_now[cell as usize] {
                return false;
            }
            self.next[who as usize] = cell;
            self.occupied_next[cell as usize] = who;
        }
        for k in 0..n {
            let robot = self.orders[at + k];
            if self.next[robot as usize] == NO_CELL && !self.pibt(robot) {
                return false;
            }
        }
        true
    }

    /// PIBT for one robot: the free move closest to its goal (random among equals), pushing a
    /// robot that stands there to move first; `false` when every move is taken.
    ///
    /// With the swap rule of LaCAM* (Okumura, IJCAI 2023): when this robot and a robot in its
    /// way must pass each other in a corridor, where pushing alone would shuttle them back and
    /// forth, it instead backs off (its moves in reverse order) and pulls the other robot
    /// behind it, until they reach a place wide enough to pass.
    fn pibt(&mut self, robot: u32) -> bool {
        let r = robot as usize;
        let from = self.now[r];
        let mut moves = [(0f32, NO_CELL); 5];
        let mut count = 0;
        let around = self.grid.adjacency()[from as usize];
        for cell in around.into_iter().chain([from]) {
            if cell != NO_CELL {
                let jitter = (self.rng.next_u64() >> 40) as f32 / (1u64 << 24) as f32;
                moves[count] = (self.distance[r].get(cell) as f32 + jitter, cell);
                count += 1;
            }
        }
        moves[..count].sort_by(|a, b| a.0.total_cmp(&b.0));
        let partner = self.swap_partner(robot, moves[0].1);
        if partner != NONE {
            moves[..count].reverse();
        }
        for (k, &(_, cell)) in moves[..count].iter().enumerate() {
            if self.occupied_next[cell as usize] != NONE {
                continue;
            }
            let there = self.occupied_now[cell as usize];
            // No swap with a robot already moving into this robot's cell.
            if there != NONE && self.next[there as usize] == from {
                continue;
            }
            self.occupied_next[cell as usize] = robot;
            self.next[r] = cell;
            if there != NONE
                && there != robot
                && self.next[there as usize] == NO_CELL
                && !self.pibt(there)
            {
                continue;
            }
            if k == 0
                && partner != NONE
                && self.next[partner as usize] == NO_CELL
                && self.occupied_next[from as usize] == NONE
            {
                self.next[partner as usize] = from;
                self.occupied_next[from as usize] = partner;
            }
            return true;
        }
        self.occupied_next[from as usize] = robot;
        self.next[r] = from;
        false
    }

    /// The robot that `robot` should pull behind it instead of pushing, if any: the robot on
    /// its best move when the two must swap and can (case a/b of LaCAM*), or a robot next to
    /// it that can only get past by following it towards its best move (case c).
    fn swap_partner(&self, robot: u32, best: CellIndex) -> u32 {
        let from = self.now[robot as usize];
        if best == from {
            return NONE;
        }
        let ahead = self.occupied_now[best as usize];
        if ahead != NONE
            && self.next[ahead as usize] == NO_CELL
            && self.swap_required(robot, ahead, from, best)
            && self.swap_possible(best, from)
        {
            return ahead;
        }
        for cell in self.grid.neighbours(from) {
            let beside = self.occupied_now[cell as usize];
            if beside == NONE || cell == best {
                continue;
            }
            if self.swap_required(beside, robot, from, best) && self.swap_possible(best, from) {
                return beside;
            }
        }
        NONE
    }

    /// The ways on from `cell` other than back to `came_from`, not counting dead ends where a
    /// robot sits on its own goal: how many, and one of them.
    fn ways_on(&self, cell: CellIndex, came_from: CellIndex) -> (usize, CellIndex) {
        let mut ways = 0;
        let mut one = NO_CELL;
        for next in self.grid.neighbours(cell) {
            let parked = self.grid.neighbours(next).count() == 1 && {
                let on = self.occupied_now[next as usize];
                on != NONE && self.goals[on as usize] == next
            };
            if next != came_from && !parked {
                ways += 1;
                one = next;
            }
        }
        (ways, one)
    }

    /// Whether `pusher` (at `pusher_at`) heading through `puller_at` must swap with the robot
    /// there, `puller`: true when the corridor ahead has no place to step aside before the
    /// pusher would have passed, and each robot wants to be where the other is.
    fn swap_required(
        &self,
        pusher: u32,
        puller: u32,
        pusher_at: CellIndex,
        puller_at: CellIndex,
    ) -> bool {
        let to_pusher_goal = &self.distance[pusher as usize];
        let to_puller_goal = &self.distance[puller as usize];
        let (mut behind, mut ahead) = (pusher_at, puller_at);
        while to_pusher_goal.get(ahead) < to_pusher_goal.get(behind) {
            let (ways, one) = self.ways_on(ahead, behind);
            if ways >= 2 {
                return false;
            }
            if ways == 0 {
                break;
            }
            (behind, ahead) = (ahead, one);
        }
        to_puller_goal.get(behind) < to_puller_goal.get(ahead)
            && (to_pusher_goal.get(behind) == 0
                || to_pusher_goal.get(ahead) < to_pusher_goal.get(behind))
    }

    /// Whether backing from `puller_at` away from `pusher_at` reaches a cell with room to
    /// pass (two ways on) before a dead end or a loop back.
    fn swap_possible(&self, pusher_at: CellIndex, puller_at: CellIndex) -> bool {
        let (mut behind, mut ahead) = (pusher_at, puller_at);
        for _ in 0..self.grid.len() {
            if ahead == pusher_at {
                return false;
            }
            let (ways, one) = self.ways_on(ahead, behind);
            if ways >= 2 {
                return true;
            }
            if ways == 0 {
                return false;
            }
            (behind, ahead) = (ahead, one);
        }
        false
    }

    /// The configurations from the start to `node`.
    fn backtrack(&self, node: u32) -> Vec<Vec<CellIndex>> {
        let mut steps = Vec::new();
        let mut at = node;
        while at != NONE {
            steps.push(self.configuration(at).to_vec());
            at = self.nodes[at as usize].parent;
        }
        steps.reverse();
        steps
    }
}

/// LaCAM on a whole instance, as a [`Solution`]: robots whose goal cannot be reached stay on
/// their start as obstacles (as in prioritized planning) and the others are searched around
/// them. `None` when the search finds no solution for those or gives up; `order` is given
/// back as the solution's order (LaCAM has none of its own).
pub fn lacam_solution(
    grid: &Grid,
    tasks: &[Task],
    order: &[usize],
    distances: &mut DistanceCache,
    seed: u64,
    keep_going: &mut dyn FnMut() -> bool,
) -> Option<Solution> {
    let n = tasks.len();
    let starts: Vec<CellIndex> = tasks.iter().map(|t| grid.index(t.start)).collect();
    let goals: Vec<CellIndex> = tasks.iter().map(|t| grid.index(t.goal)).collect();
    // Robots left on their start block cells, which can cut further goals off: repeat until
    // no more robots are cut off.
    let mut stuck = vec![false; n];
    let mut blocked: Option<Grid> = None;
    let mut own_distances = DistanceCache::new();
    loop {
        let (g, cache) = match &blocked {
            None => (grid, &mut *distances),
            Some(g) => (g, &mut own_distances),
        };
        let mut changed = false;
        for a in 0..n {
            if !stuck[a] && cache.get(g, goals[a]).get(starts[a]) == UNREACHABLE {
                stuck[a] = true;
                changed = true;
            }
        }
        if !changed {
            break;
        }
        let mut free: Vec<bool> = (0..grid.len() as CellIndex)
            .map(|c| grid.is_free_index(c))
            .collect();
        for a in (0..n).filter(|&a| stuck[a]) {
            free[starts[a] as usize] = false;
        }
        blocked = Some(Grid::from_free(grid.width(), grid.height(), free));
        own_distances = DistanceCache::new();
    }
    let moving: Vec<usize> = (0..n).filter(|&a| !stuck[a]).collect();
    let robots: Vec<LacamRobot> = moving
        .iter()
        .map(|&a| LacamRobot {
            start: starts[a],
            goal: goals[a],
        })
        .collect();
    let (g, cache) = match &blocked {
        None => (grid, distances),
        Some(g) => (g, &mut own_distances),
    };
    let outcome = lacam(g, &robots, cache, seed, keep_going);
    let LacamOutcome::Solved {
        configurations,
        generated,
    } = outcome
    else {
        return None;
    };
    let mut paths: Vec<Vec<CellIndex>> = starts.iter().map(|&s| vec![s]).collect();
    for (k, &a) in moving.iter().enumerate() {
        // The path ends at the final arrival: SOC does not count waiting at the goal.
        let last_away = configurations
            .iter()
            .rposition(|c| c[k] != goals[a])
            .map_or(0, |t| t + 1);
        paths[a] = configurations[..=last_away].iter().map(|c| c[k]).collect();
    }
    Some(Solution {
        paths,
        solved: stuck.iter().map(|s| !s).collect(),
        order: order.to_vec(),
        expansions: generated,
        orders_tried: 1,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::{test_grid, Cell};
    use crate::plan::{check_solution, plan, Instance, PlanSettings, Separation, Workspace};

    fn task(start: (u32, u32), goal: (u32, u32)) -> Task {
        Task {
            start: Cell::new(start.0, start.1),
            goal: Cell::new(goal.0, goal.1),
        }
    }

    fn solve(grid: &Grid, tasks: &[Task], seed: u64) -> Option<Solution> {
        let order: Vec<usize> = (0..tasks.len()).collect();
        lacam_solution(
            grid,
            tasks,
            &order,
            &mut DistanceCache::new(),
            seed,
            &mut || true,
        )
    }

    fn assert_valid(grid: &Grid, tasks: &[Task], solution: &Solution) {
        let paths: Vec<Vec<Cell>> = solution
            .paths
            .iter()
            .map(|p| p.iter().map(|&c| grid.cell(c)).collect())
            .collect();
        let violations = check_solution(
            grid,
            tasks,
            &paths,
            &solution.solved,
            Separation::VertexEdge,
        );
        assert!(violations.is_empty(), "{violations:?}");
    }

    #[test]
    fn a_robot_parked_in_the_corridor_steps_into_the_pocket() {
        // Robot 1 parks at (4, 0), across robot 2's only way: prioritized planning in this
        // order cannot solve it, LaCAM moves robot 1 aside into the pocket and back.
        let grid = test_grid(&[".......", "@@@.@@@"]);
        let tasks = [task((1, 0), (4, 0)), task((6, 0), (0, 0))];
        let instance = Instance::new(&grid, &tasks);
        let given = plan(
            &instance,
            &PlanSettings::default(),
            &[0, 1],
            &mut Workspace::new(),
            &mut || true,
        );
        assert_eq!(given.solved, [true, false]);
        let solution = solve(&grid, &tasks, 0).expect("solvable");
        assert_eq!(solution.solved, [true, true]);
        assert_valid(&grid, &tasks, &solution);
        assert!(solution.paths[0].contains(&grid.index(Cell::new(3, 1))));
    }

    #[test]
    fn two_robots_that_must_swap_in_a_corridor_have_no_solution() {
        let grid = test_grid(&["...."]);
        let robots = [
            LacamRobot { start: 0, goal: 3 },
            LacamRobot { start: 3, goal: 0 },
        ];
        let outcome = lacam(&grid, &robots, &mut DistanceCache::new(), 0, &mut || true);
        assert!(
            matches!(outcome, LacamOutcome::NoSolution { .. }),
            "{outcome:?}"
        );
        assert_eq!(
            solve(&grid, &[task((0, 0), (3, 0)), task((3, 0), (0, 0))], 0),
            None
        );
    }

    #[test]
    fn a_robot_with_an_unreachable_goal_stays_as_an_obstacle() {
        // Robot 1's goal is walled in; it stays on (1, 1), which robot 2 must go around.
        let grid = test_grid(&["....@.", "....@.", "......"]);
        let tasks = [task((1, 1), (5, 0)), task((0, 1), (3, 1))];
        let grid = {
            let mut free: Vec<bool> = (0..grid.len() as CellIndex)
                .map(|c| grid.is_free_index(c))
                .collect();
            free[grid.index(Cell::new(5, 2)) as usize] = false;
            Grid::from_free(grid.width(), grid.height(), free)
        };
        let solution = solve(&grid, &tasks, 0).expect("robot 2 can go around");
        assert_eq!(solution.solved, [false, true]);
        assert_eq!(solution.paths[0], [grid.index(Cell::new(1, 1))]);
        assert_valid(&grid, &tasks, &solution);
        assert!(solution.paths[1].len() > 4, "a detour around robot 1");
    }

    #[test]
    fn crossing_robots_in_an_open_room_all_arrive_and_the_same_seed_gives_the_same_paths() {
        let grid = test_grid(&["......", "......", "......", "......"]);
        let tasks: Vec<Task> = (0..6)
            .map(|x| task((x, 0), (5 - x, 3)))
            .chain((0..6).map(|x| task((x, 3), (5 - x, 0))))
            .collect();
        let first = solve(&grid, &tasks, 5).expect("solvable");
        assert!(first.solved.iter().all(|s| *s));
        assert_valid(&grid, &tasks, &first);
        assert_eq!(solve(&grid, &tasks, 5), Some(first));
    }
}
