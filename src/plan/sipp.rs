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

use rustc_hash::FxHashMap;

use crate::map::{CellIndex, UNREACHABLE};

use super::{SearchOutcome, SearchProblem};

struct Node {
    cell: CellIndex,
    arrival: u32,
    parent: u32,
}

const NO_PARENT: u32 = u32::MAX;

pub fn sipp(problem: &SearchProblem) -> SearchOutcome {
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
        arrival: 0,
        parent: NO_PARENT,
    }];
    // Earliest arrival found so far per (cell, interval index).
    let mut best: FxHashMap<u64, u32> = FxHashMap::default();
    let key = |cell: CellIndex, interval: usize| ((cell as u64) << 32) | interval as u64;
    best.insert(key(start, start_interval), 0);
    // Ordered by f, then deeper first (larger g), then first pushed, for determinism.
    let mut open: BinaryHeap<Reverse<(u32, Reverse<u32>, u32, u32)>> = BinaryHeap::new();
    open.push(Reverse((h_start, Reverse(0), 0, 0)));
    let mut pushed = 1u32;

    while let Some(Reverse((_, Reverse(arrival), _, index))) = open.pop() {
        let cell = nodes[index as usize].cell;
        let Some((interval_index, interval)) = table.interval_at(cell, arrival) else {
            continue;
        };
        if best
            .get(&key(cell, interval_index))
            .is_some_and(|&b| b < arrival)
        {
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
                let mut t = iv.start.max(arrival + 1);
                while t <= iv.end
                    && t - 1 <= interval.end
                    && table.is_swap_blocked(cell, next, t - 1)
                {
                    t += 1;
                }
                if t > iv.end || t - 1 > interval.end {
                    continue;
                }
                let k = key(next, j);
                if best.get(&k).is_some_and(|&b| b <= t) {
                    continue;
                }
                best.insert(k, t);
                nodes.push(Node {
                    cell: next,
                    arrival: t,
                    parent: index,
                });
                open.push(Reverse((
                    t.saturating_add(h),
                    Reverse(t),
                    pushed,
                    (nodes.len() - 1) as u32,
                )));
                pushed += 1;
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
