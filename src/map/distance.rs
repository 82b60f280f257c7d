//! True 4-connected distances to a goal, by one backward breadth-first search.
//!
//! The planners use them as their heuristic: admissible and consistent (it is the exact
//! distance when no other robot is around), and far better informed than Manhattan distance
//! on maps with walls. A table is computed once per goal and shared through [`DistanceCache`],
//! so random-restart orders do not redo it.

use std::sync::Arc;

use rustc_hash::FxHashMap;

use super::grid::NO_CELL;
use super::{CellIndex, Grid};

/// Distance of a cell from which the goal cannot be reached.
pub const UNREACHABLE: u32 = u32::MAX;

/// Distances from every cell to one goal; [`UNREACHABLE`] for cells cut off from it and for
/// blocked cells.
#[derive(Debug, Clone)]
pub struct DistanceTable {
    goal: CellIndex,
    distance: Vec<u32>,
}

impl DistanceTable {
    /// Backward BFS from `goal` over the free cells of `grid`.
    pub fn new(grid: &Grid, goal: CellIndex) -> Self {
        let cells = grid.len();
        // One slot past the map stands for every missing neighbour; it reads as reached, so
        // the loop below needs no branch per neighbour (whether a neighbour is new is a coin
        // flip the branch predictor loses, and that cost most of the time).
        let sentinel = cells as CellIndex;
        let mut distance = vec![UNREACHABLE; cells + 1];
        distance[cells] = 0;
        // Every cell enters the queue at most once, so a vector with a read cursor is the
        // whole FIFO; a rejected neighbour is written past the tail and overwritten.
        let mut queue = vec![0 as CellIndex; cells + 4];
        let mut tail = 0;
        if grid.is_free_index(goal) {
            distance[goal as usize] = 0;
            queue[0] = goal;
            tail = 1;
        }
        let adjacency = grid.adjacency();
        let mut head = 0;
        while head < tail {
            let cell = queue[head];
            head += 1;
            let next = distance[cell as usize] + 1;
            for n in adjacency[cell as usize] {
                let n = if n == NO_CELL { sentinel } else { n };
                let d = &mut distance[n as usize];
                let new = *d == UNREACHABLE;
                *d = if new { next } else { *d };
                queue[tail] = n;
                tail += new as usize;
            }
        }
        distance.truncate(cells);
        Self { goal, distance }
    }

    /// The goal the distances lead to.
    pub fn goal(&self) -> CellIndex {
        self.goal
    }

    /// Steps from `cell` to the goal, or [`UNREACHABLE`].
    #[inline]
    pub fn get(&self, cell: CellIndex) -> u32 {
        self.distance[cell as usize]
    }
}

/// Distance tables by goal, computed on first use.
#[derive(Debug, Default)]
pub struct DistanceCache {
    tables: FxHashMap<CellIndex, Arc<DistanceTable>>,
}

impl DistanceCache {
    /// An empty cache.
    pub fn new() -> Self {
        Self::default()
    }

    /// The distance table to `goal` on `grid`, computed once (a backward BFS) and shared after.
    pub fn get(&mut self, grid: &Grid, goal: CellIndex) -> Arc<DistanceTable> {
        self.tables
            .entry(goal)
            .or_insert_with(|| Arc::new(DistanceTable::new(grid, goal)))
            .clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::{parse_map, Cell};

    #[test]
    fn distances_go_around_walls() {
        let grid = parse_map(
            "type octile\nheight 3\nwidth 3\nmap\n...\n.@.\n.@.\n",
            "t.map",
        )
        .unwrap();
        let goal = grid.index(Cell::new(2, 2));
        let table = DistanceTable::new(&grid, goal);
        assert_eq!(table.get(grid.index(Cell::new(0, 2))), 6);
        assert_eq!(table.get(grid.index(Cell::new(2, 0))), 2);
        assert_eq!(table.get(grid.index(Cell::new(1, 1))), UNREACHABLE);
    }
}
