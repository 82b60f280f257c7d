//! Safe interval path planning (Phillips & Likhachev 2011): A* over (cell, safe interval)
//! states, where each state keeps the earliest step at which the robot can be in that cell
//! within that interval. Waiting is implicit: a robot may stay in a cell for as long as the
//! interval lasts.
//!
//! Contract: returns a path with the earliest possible *final* arrival at the goal (the goal's
//! interval must be unbounded, so the robot can stay there for ever), avoiding every vertex
//! and swap reservation of the table and every cell of [`SearchProblem::avoid`]; or `None`
//! when no such path exists. The (cell, interval) space is finite, so the search always ends.
//! The cost equals that of space-time A* on the same problem (property-tested).

use crate::map::{CellIndex, UNREACHABLE};

use super::bucket_queue::BucketQueue;
use super::{SearchOutcome, SearchProblem};

struct Node {
    cell: CellIndex,
    /// Index of the safe interval of `cell` the node is in.
    interval: u32,
    arrival: u32,
    parent: u32,
}

const NO_PARENT: u32 = u32::MAX;
const NOT_REACHED: u32 = u32::MAX;

/// Buffers one robot's search reuses from the last: the earliest arrival per (cell, interval)
/// lives in one flat array, found through a per-cell offset that is valid only when the cell's
/// stamp equals the current search's generation. This replaces a hash map, which dominated the
/// search's time.
#[derive(Debug, Default)]
pub struct SippScratch {
    stamp: Vec<u32>,
    base: Vec<u32>,
    best: Vec<u32>,
    generation: u32,
    /// Per cell the latest step at which the robot may stand there and still reach its goal
    /// (see [`SippScratch::compute_deadlines`]); filled only for searches that run long.
    deadline: Vec<i64>,
    deadline_queue: Vec<CellIndex>,
    deadline_buckets: Vec<Vec<CellIndex>>,
    open: BucketQueue,
}

/// A deadline that nothing closes.
const NO_DEADLINE: i64 = i64::MAX;
/// The deadline of a cell from which the goal can never be reached.
const TOO_LATE: i64 = -1;

impl SippScratch {
    fn begin(&mut self, cells: usize) {
        if self.stamp.len() != cells || self.generation == u32::MAX {
            self.stamp = vec![0; cells];
            self.base = vec![0; cells];
            self.generation = 0;
        }
        self.generation += 1;
        self.best.clear();
    }

    /// The earliest arrival slot of interval `interval` of `cell`, which has `count` intervals.
    #[inline]
    fn slot(&mut self, cell: CellIndex, interval: usize, count: usize) -> &mut u32 {
        let c = cell as usize;
        if self.stamp[c] != self.generation {
            self.stamp[c] = self.generation;
            self.base[c] = self.best.len() as u32;
            self.best.resize(self.best.len() + count, NOT_REACHED);
        }
        &mut self.best[self.base[c] as usize + interval]
    }

    /// Latest departures to the goal in a relaxed world where only the cells' *final*
    /// closures count: a cell whose safe intervals end at step `e` (a higher robot parks
    /// there from `e + 1` on) is usable up to `e`, and every earlier reservation is ignored.
    /// `deadline[c]` is the latest step at which a robot on `c` can still get to the goal
    /// that way; a search state on `c` later than that cannot lead to the goal in the real
    /// world either, so pruning it is safe. A cell's deadline is the smaller of its own last free
    /// step and one less than its best neighbour's.
    fn compute_deadlines(
        &mut self,
        grid: &crate::map::Grid,
        table: super::TableView<'_>,
        goal: CellIndex,
        blocked: impl Fn(CellIndex) -> bool,
    ) {
        let last_free = |c: CellIndex| -> i64 {
            if blocked(c) {
                return TOO_LATE;
            }
            match table.intervals(c).last() {
                None => TOO_LATE,
                Some(iv) if iv.is_unbounded() => NO_DEADLINE,
                Some(iv) => iv.end as i64,
            }
        };
        self.deadline.clear();
        self.deadline.resize(grid.len(), TOO_LATE);
        let at_goal = last_free(goal);
        if at_goal == TOO_LATE {
            return;
        }
        // Cells that stay free for ever and are joined to the goal through such cells have
        // no deadline: a breadth-first sweep. Their other neighbours seed the finite part.
        let mut queue = std::mem::take(&mut self.deadline_queue);
        let mut buckets = std::mem::take(&mut self.deadline_buckets);
        queue.clear();
        buckets.iter_mut().for_each(Vec::clear);
        let seed =
            |deadline: &mut [i64], buckets: &mut Vec<Vec<CellIndex>>, c: CellIndex, d: i64| {
                if d > deadline[c as usize] {
                    deadline[c as usize] = d;
                    let d = d as usize;
                    if d >= buckets.len() {
                        buckets.resize_with(d + 1, Vec::new);
                    }
                    buckets[d].push(c);
                }
            };
        if at_goal == NO_DEADLINE {
            self.deadline[goal as usize] = NO_DEADLINE;
            queue.push(goal);
        } else {
            seed(&mut self.deadline, &mut buckets, goal, at_goal);
        }
        let mut head = 0;
        while let Some(&cell) = queue.get(head) {
            head += 1;
            for n in grid.neighbours(cell) {
                match last_free(n) {
                    NO_DEADLINE if self.deadline[n as usize] != NO_DEADLINE => {
                        self.deadline[n as usize] = NO_DEADLINE;
                        queue.push(n);
                    }
                    NO_DEADLINE => {}
                    d => seed(&mut self.deadline, &mut buckets, n, d),
                }
            }
        }
        // Finite deadlines only fall along the way out, so one sweep from the latest bucket
        // down settles every cell (a Dijkstra whose queue is the bucket array).
        for d in (0..buckets.len()).rev() {
            let mut k = 0;
            while k < buckets[d].len() {
                let cell = buckets[d][k];
                k += 1;
                if self.deadline[cell as usize] != d as i64 {
                    continue;
                }
                for n in grid.neighbours(cell) {
                    let candidate = (d as i64 - 1).min(last_free(n));
                    if candidate >= 0 {
                        seed(&mut self.deadline, &mut buckets, n, candidate);
                    }
                }
            }
        }
        self.deadline_queue = queue;
        self.deadline_buckets = buckets;
    }
}

/// After how many expansions per free cell a search computes deadlines: a search that finds
/// its path expands a few states per step of it, one that is walled in expands every
/// reachable (cell, safe interval) state, and deadlines cut that short.
const DEADLINE_AFTER_EXPANSIONS_PER_CELL: f64 = 0.25;

/// Safe interval path planning (Phillips and Likhachev 2011) for one robot around the
/// reservations of `problem`: the fewest steps to the goal, or no path; it always ends.
/// Allocates its own scratch (see [`sipp_with`]).
pub fn sipp(problem: &SearchProblem) -> SearchOutcome {
    sipp_with(problem, &mut SippScratch::default())
}

/// [`sipp`] with scratch memory reused across searches.
pub fn sipp_with(problem: &SearchProblem, scratch: &mut SippScratch) -> SearchOutcome {
    let SearchProblem {
        grid,
        table,
        start,
        goal,
        distance,
        avoid,
        arrival_limit,
    } = *problem;
    let limit = arrival_limit.unwrap_or(u32::MAX);
    let mut expansions = 0u64;
    let blocked = |c: CellIndex| avoid.is_some_and(|a| a[c as usize]);
    let h_start = distance.get(start);
    let Some((start_interval, _)) = table.interval_at(start, 0) else {
        return SearchOutcome::none(expansions);
    };
    if h_start == UNREACHABLE {
        return SearchOutcome::none(expansions);
    }
    // The robot can only finish in the goal's last safe interval, and only if nothing ever
    // closes it; its start bounds every arrival from below. That makes
    // `max(t + h, goal_ready)` an admissible and consistent estimate of the final arrival,
    // which keeps a search whose goal is passed late by a higher robot from expanding all of
    // space-time below that step.
    let Some(goal_ready) = table
        .intervals(goal)
        .last()
        .filter(|iv| iv.is_unbounded())
        .map(|iv| iv.start)
    else {
        return SearchOutcome::none(expansions);
    };

    let mut nodes: Vec<Node> = vec![Node {
        cell: start,
        interval: start_interval as u32,
        arrival: 0,
        parent: NO_PARENT,
    }];
    scratch.begin(grid.len());
    *scratch.slot(start, start_interval, table.intervals(start).len()) = 0;
    // Ordered by f, then nearer the goal (smaller h: where f = t + h that is the deeper
    // node, and on the plateau below `goal_ready` it leads towards the goal).
    let f_of = |t: u32, h: u32| t.saturating_add(h).max(goal_ready);
    // f bounds the final arrival from below, so a state above the limit leads nowhere useful.
    if f_of(0, h_start) > limit {
        return SearchOutcome::none(expansions);
    }
    let mut open = std::mem::take(&mut scratch.open);
    open.reset(f_of(0, h_start));
    open.push(f_of(0, h_start), h_start, 0);

    let deadline_after =
        (grid.free_cell_count() as f64 * DEADLINE_AFTER_EXPANSIONS_PER_CELL) as u64;
    let mut deadlines = false;
    let outcome = loop {
        let Some(index) = open.pop() else {
            break SearchOutcome::none(expansions);
        };
        let Node {
            cell,
            interval: interval_index,
            arrival,
            ..
        } = nodes[index as usize];
        let intervals = table.intervals(cell);
        let interval = intervals[interval_index as usize];
        if *scratch.slot(cell, interval_index as usize, intervals.len()) < arrival {
            continue; // a better arrival in this interval was expanded already
        }
        expansions += 1;
        if !deadlines && expansions > deadline_after {
            scratch.compute_deadlines(grid, table, goal, blocked);
            deadlines = true;
        }
        if deadlines && arrival as i64 > scratch.deadline[cell as usize] {
            continue;
        }
        if cell == goal && interval.is_unbounded() {
            break SearchOutcome {
                path: Some(reconstruct(&nodes, index)),
                expansions,
            };
        }
        for next in grid.neighbours(cell) {
            if blocked(next) {
                continue;
            }
            let h = distance.get(next);
            if h == UNREACHABLE {
                continue;
            }
            let list = table.intervals(next);
            let first = list.partition_point(|iv| iv.end <= arrival);
            for (j, iv) in list.iter().enumerate().skip(first) {
                // Leave `cell` no later than its interval ends.
                if iv.start > interval.end.saturating_add(1) {
                    break;
                }
                let t = iv.start.max(arrival + 1);
                if t > iv.end || t - 1 > interval.end {
                    continue;
                }
                // A swap needs the other robot to enter `cell` at step t, which can only
                // happen right after `cell`'s interval ends; leaving then is the only chance
                // (waiting longer would overstay the interval), so a blocked swap rules this
                // successor out.
                if t - 1 == interval.end && table.is_swap_blocked(cell, next, t - 1) {
                    continue;
                }
                if deadlines && t as i64 > scratch.deadline[next as usize] {
                    continue;
                }
                let f = f_of(t, h);
                if f > limit {
                    continue;
                }
                let slot = scratch.slot(next, j, list.len());
                if *slot <= t {
                    continue;
                }
                *slot = t;
                nodes.push(Node {
                    cell: next,
                    interval: j as u32,
                    arrival: t,
                    parent: index,
                });
                open.push(f, h, (nodes.len() - 1) as u32);
            }
        }
    };
    scratch.open = open;
    outcome
}

/// One cell per step from 0 to the arrival of `last`: the robot waits in each cell until the
/// step at which it enters the next.
fn reconstruct(nodes: &[Node], last: u32) -> Vec<CellIndex> {
    let mut chain = Vec::new();
    let mut i = last;
    while i != NO_PARENT {
        chain.push(i);
        i = nodes[i as usize].parent;
    }
    chain.reverse();
    let mut path = Vec::with_capacity(nodes[last as usize].arrival as usize + 1);
    for pair in chain.windows(2) {
        let (a, b) = (&nodes[pair[0] as usize], &nodes[pair[1] as usize]);
        path.extend(std::iter::repeat_n(
            a.cell,
            (b.arrival - a.arrival) as usize,
        ));
    }
    path.push(nodes[last as usize].cell);
    path
}
