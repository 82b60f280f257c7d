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

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use crate::map::{CellIndex, UNREACHABLE};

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
}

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
}

pub fn sipp(problem: &SearchProblem) -> SearchOutcome {
    sipp_with(problem, &mut SippScratch::default())
}

pub fn sipp_with(problem: &SearchProblem, scratch: &mut SippScratch) -> SearchOutcome {
    let SearchProblem {
        grid,
        table,
        start,
        goal,
        distance,
        avoid,
    } = *problem;
    let mut expansions = 0u64;
    let blocked = |c: CellIndex| avoid.is_some_and(|a| a[c as usize]);
    let h_start = distance.get(start);
    let Some((start_interval, _)) = table.interval_at(start, 0) else {
        return SearchOutcome::none(expansions);
    };
    if h_start == UNREACHABLE {
        return SearchOutcome::none(expansions);
    }

    let mut nodes: Vec<Node> = vec![Node {
        cell: start,
        interval: start_interval as u32,
        arrival: 0,
        parent: NO_PARENT,
    }];
    scratch.begin(grid.len());
    *scratch.slot(start, start_interval, table.intervals(start).len()) = 0;
    // Ordered by f, then deeper first (larger g), then first pushed (node indices grow with
    // every push), packed into one integer compare.
    let order_key = |f: u32, g: u32| ((f as u64) << 32) | (u32::MAX - g) as u64;
    let mut open: BinaryHeap<Reverse<(u64, u32)>> = BinaryHeap::new();
    open.push(Reverse((order_key(h_start, 0), 0)));

    while let Some(Reverse((_, index))) = open.pop() {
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
        if cell == goal && interval.is_unbounded() {
            return SearchOutcome {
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
                open.push(Reverse((
                    order_key(t.saturating_add(h), t),
                    (nodes.len() - 1) as u32,
                )));
            }
        }
    }
    SearchOutcome::none(expansions)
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
