//! Space-time A* over (cell, step) with the five actions of the original study (up, down,
//! left, right, wait), each of cost 1, and the true-distance heuristic.
//!
//! The original scheme searched for ever when a goal was blocked at some time. Here the state
//! space is finite: once the reservation table is settled (no reservation starts or ends after
//! [`ReservationTable::settled_from`]) the world is static, so a state at a later step is the
//! same state as its cell at the settled step, and the closed set identifies them. The search
//! therefore ends, and says `None`, when no path exists.
//!
//! [`ReservationTable::settled_from`]: super::ReservationTable::settled_from

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use rustc_hash::FxHashMap;

use crate::map::{CellIndex, UNREACHABLE};

use super::{SearchOutcome, SearchProblem};

struct Node {
    cell: CellIndex,
    parent: u32,
}

const NO_PARENT: u32 = u32::MAX;

/// Space-time A* over (x, y, t) with the five actions (the original study's search) for one
/// robot around the reservations of `problem`: the fewest steps to the goal, or no path. States
/// after the table's last change are identified with their cell, so it always ends.
pub fn space_time_astar(problem: &SearchProblem) -> SearchOutcome {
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
    if distance.get(start) == UNREACHABLE || !table.is_free(start, 0) || distance.get(start) > limit
    {
        return SearchOutcome::none(expansions);
    }
    let blocked = |c: CellIndex| avoid.is_some_and(|a| a[c as usize]);
    let settled = table.settled_from();
    let key = |cell: CellIndex, t: u32| ((cell as u64) << 32) | t.min(settled) as u64;

    let mut nodes = vec![Node {
        cell: start,
        parent: NO_PARENT,
    }];
    // Earliest step seen per state; only states at or after the settled step can be reached
    // at different steps, and there the earliest dominates.
    let mut seen: FxHashMap<u64, u32> = FxHashMap::default();
    seen.insert(key(start, 0), 0);
    // (f, deeper first, first pushed, node): g is the step itself, since every action costs 1.
    type Entry = Reverse<(u32, Reverse<u32>, u32, u32)>;
    let mut open: BinaryHeap<Entry> = BinaryHeap::new();
    open.push(Reverse((distance.get(start), Reverse(0), 0, 0)));
    let mut pushed = 1u32;
    while let Some(Reverse((_, Reverse(t), _, index))) = open.pop() {
        let cell = nodes[index as usize].cell;
        if seen.get(&key(cell, t)).is_some_and(|&best| best < t) {
            continue;
        }
        expansions += 1;
        if cell == goal
            && table
                .interval_at(goal, t)
                .is_some_and(|(_, iv)| iv.is_unbounded())
        {
            return SearchOutcome {
                path: Some(reconstruct(&nodes, index)),
                expansions,
            };
        }
        let next_t = t + 1;
        for next in std::iter::once(cell).chain(grid.neighbours(cell)) {
            if blocked(next)
                || !table.is_free(next, next_t)
                || (!table.is_free(cell, next_t) && table.is_swap_blocked(cell, next, t))
            {
                continue;
            }
            let h = distance.get(next);
            if h == UNREACHABLE || next_t + h > limit {
                continue;
            }
            let k = key(next, next_t);
            if seen.get(&k).is_some_and(|&best| best <= next_t) {
                continue;
            }
            seen.insert(k, next_t);
            nodes.push(Node {
                cell: next,
                parent: index,
            });
            open.push(Reverse((
                next_t + h,
                Reverse(next_t),
                pushed,
                (nodes.len() - 1) as u32,
            )));
            pushed += 1;
        }
    }
    SearchOutcome::none(expansions)
}

fn reconstruct(nodes: &[Node], last: u32) -> Vec<CellIndex> {
    let mut path = Vec::new();
    let mut i = last;
    while i != NO_PARENT {
        path.push(nodes[i as usize].cell);
        i = nodes[i as usize].parent;
    }
    path.reverse();
    path
}
