//! The reservation table: which cells, and which moves between cells, robots of higher
//! priority have already claimed at which plan steps.
//!
//! Per cell it keeps the *safe intervals* (maximal runs of steps at which the cell is free),
//! which is what SIPP searches over and what space-time A* queries one step at a time, so both
//! planners see exactly the same constraints. Moves are kept separately as swap (edge)
//! reservations: in `vertex-edge` separation a robot may not move u→v during the step in which
//! a higher robot moves v→u.
//!
//! A path reserves its last cell for ever (goal persistence): a robot that has arrived stays,
//! so nobody below it may cross that cell after its arrival, and a lower robot may only finish
//! on a cell whose last safe interval is unbounded.

use smallvec::SmallVec;

use crate::map::{CellIndex, Grid};

use super::Separation;

/// The open end of a safe interval that nothing ever closes.
pub const FOREVER: u32 = u32::MAX;

/// A maximal run of steps `start..=end` at which a cell is free. `end == FOREVER` means the
/// cell stays free from `start` on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Interval {
    pub start: u32,
    pub end: u32,
}

impl Interval {
    pub fn contains(&self, t: u32) -> bool {
        self.start <= t && t <= self.end
    }

    pub fn is_unbounded(&self) -> bool {
        self.end == FOREVER
    }
}

const ALWAYS_FREE: [Interval; 1] = [Interval {
    start: 0,
    end: FOREVER,
}];

/// Reservations of higher-priority robots, queried by one lower robot's search.
#[derive(Debug, Clone)]
pub struct ReservationTable {
    separation: Separation,
    width: u32,
    height: u32,
    free: Vec<bool>,
    /// Per cell, its safe intervals and the moves that leave it, in one slot of one cache line
    /// per cell (see [`CellSlot`]): reserving a path visits cells all over the map, and a
    /// robot process reserves the path of every robot above it, on cold caches.
    cells: Vec<CellSlot>,
    /// Whether any move is reserved at all (seed separation reserves none).
    any_move: bool,
    /// From this step on nothing in the table changes any more.
    settled_from: u32,
}

impl ReservationTable {
    pub fn new(grid: &Grid, separation: Separation) -> Self {
        let free = (0..grid.len() as u32)
            .map(|i| grid.is_free_index(i))
            .collect();
        Self {
            separation,
            width: grid.width(),
            height: grid.height(),
            free,
            cells: vec![CellSlot::default(); grid.len()],
            any_move: false,
            settled_from: 0,
        }
    }

    pub fn separation(&self) -> Separation {
        self.separation
    }

    /// The step from which the table is constant: a search state at a later step is
    /// equivalent to the same cell at this step.
    pub fn settled_from(&self) -> u32 {
        self.settled_from
    }

    /// The safe intervals of a cell, sorted. Empty when the cell is never free.
    #[inline]
    pub fn intervals(&self, cell: CellIndex) -> &[Interval] {
        &self.cells[cell as usize].intervals
    }

    /// The safe interval of `cell` that contains step `t`, if the cell is free then.
    pub fn interval_at(&self, cell: CellIndex, t: u32) -> Option<(usize, Interval)> {
        let list = self.intervals(cell);
        let i = list.partition_point(|iv| iv.end < t);
        list.get(i).filter(|iv| iv.start <= t).map(|iv| (i, *iv))
    }

    /// Whether `cell` is free at step `t`.
    #[inline]
    pub fn is_free(&self, cell: CellIndex, t: u32) -> bool {
        self.interval_at(cell, t).is_some()
    }

    /// Whether a move `from → to` leaving at step `t` (arriving at `t + 1`) would swap with a
    /// higher robot. Always `false` in seed separation, where a swap is already a distance
    /// violation at step `t`.
    #[inline]
    pub fn is_swap_blocked(&self, from: CellIndex, to: CellIndex, t: u32) -> bool {
        from != to
            && self.any_move
            && self.cells[to as usize]
                .departures
                .contains(&departure(direction(self.width, to, from), t))
    }

    /// Whether a robot could follow `path` (one cell per step from step 0) and then stay on
    /// its last cell for ever without meeting any reservation: what a search's result
    /// satisfies, checked without searching.
    pub fn admits(&self, path: &[CellIndex]) -> bool {
        let Some((&last, _)) = path.split_last() else {
            return false;
        };
        let steps_free = path
            .iter()
            .enumerate()
            .all(|(t, &cell)| self.is_free(cell, t as u32));
        let no_swap = path
            .windows(2)
            .enumerate()
            .all(|(t, pair)| !self.is_swap_blocked(pair[0], pair[1], t as u32));
        steps_free
            && no_swap
            && self
                .interval_at(last, (path.len() - 1) as u32)
                .is_some_and(|(_, iv)| iv.is_unbounded())
    }

    /// Reserves a path for its robot: its cell at every step from 0, its moves, and its last
    /// cell for ever after.
    pub fn reserve_path(&mut self, path: &[CellIndex]) {
        let Some((&last, _)) = path.split_last() else {
            return;
        };
        if self.separation == Separation::Seed {
            for (t, &cell) in path.iter().enumerate() {
                self.occupy(cell, t as u32);
            }
        } else {
            // One visit per step to the slot of the cell the robot stands on: the step's
            // interval split and the move that leaves the cell go into the same slot, and a
            // path's cells are free (validated), so the wall map is not consulted. A robot
            // process reserves every path above its own, so this loop is most of what a
            // planning hop costs beyond the search.
            let width = self.width;
            for (t, pair) in path.windows(2).enumerate() {
                let (from, to) = (pair[0], pair[1]);
                let slot = &mut self.cells[from as usize];
                block_at(&mut slot.intervals, t as u32);
                if from != to {
                    slot.departures
                        .push(departure(direction(width, from, to), t as u32));
                    self.any_move = true;
                }
            }
            self.settled_from = self.settled_from.max(path.len() as u32);
        }
        self.occupy_from(last, (path.len() - 1) as u32);
    }

    /// Reserves a cell at every step: a robot that does not move, or a frozen body.
    pub fn reserve_static(&mut self, cell: CellIndex) {
        self.occupy_from(cell, 0);
    }

    /// Takes back what [`ReservationTable::reserve_path`] reserved for `path`, so that its
    /// robot can be planned again (the improvement step re-plans a few robots of a plan).
    ///
    /// Vertex-edge separation only, and the caller guarantees that `path` was reserved and
    /// that no other reservation shares one of its (cell, step) pairs or moves, which holds
    /// for the paths of one collision-free plan: in that separation every reservation of a
    /// path is its own, so freeing exactly its steps restores the table that never had it.
    /// (Seed separation's reservations overlap, and would need counting.) The table's
    /// `settled_from` stays where it was: a later step than needed is still correct.
    pub fn unreserve_path(&mut self, path: &[CellIndex]) {
        debug_assert_eq!(self.separation, Separation::VertexEdge);
        let Some((&last, _)) = path.split_last() else {
            return;
        };
        let width = self.width;
        for (t, pair) in path.windows(2).enumerate() {
            let (from, to) = (pair[0], pair[1]);
            let slot = &mut self.cells[from as usize];
            unblock_at(&mut slot.intervals, t as u32);
            if from != to {
                let reserved = departure(direction(width, from, to), t as u32);
                if let Some(i) = slot.departures.iter().position(|&d| d == reserved) {
                    slot.departures.swap_remove(i);
                }
            }
        }
        unblock_from(
            &mut self.cells[last as usize].intervals,
            (path.len() - 1) as u32,
        );
    }

    /// The cells a robot standing on `cell` at step `t` keeps others out of: the cell, and in
    /// seed separation after step 0 its four neighbours (`None` where there is none).
    fn footprint(&self, cell: CellIndex, t: u32) -> [Option<CellIndex>; 5] {
        // Seed separation keeps others at Manhattan distance 2 or more, so a robot also claims
        // its four neighbours; at step 0 the robots stand where the scenario put them and
        // nobody can be asked to keep a distance.
        let spread = self.separation == Separation::Seed && t > 0;
        let (x, y, w) = (cell % self.width, cell / self.width, self.width);
        [
            Some(cell),
            (spread && y > 0).then(|| cell - w),
            (spread && y + 1 < self.height).then(|| cell + w),
            (spread && x > 0).then(|| cell - 1),
            (spread && x + 1 < self.width).then(|| cell + 1),
        ]
    }

    fn occupy(&mut self, cell: CellIndex, t: u32) {
        for c in self.footprint(cell, t).into_iter().flatten() {
            if self.free[c as usize] {
                block_at(self.list_mut(c), t);
            }
        }
        self.settled_from = self.settled_from.max(t.saturating_add(1));
    }

    fn occupy_from(&mut self, cell: CellIndex, t: u32) {
        // A robot parked from step 0 still claims its seed neighbourhood from step 1 on.
        for c in self.footprint(cell, t.max(1)).into_iter().flatten() {
            if self.free[c as usize] {
                let from = if c == cell { t } else { t.max(1) };
                self.block_from(c, from);
            }
        }
        self.settled_from = self.settled_from.max(t.max(1));
    }

    fn list_mut(&mut self, cell: CellIndex) -> &mut SmallVec<[Interval; 4]> {
        &mut self.cells[cell as usize].intervals
    }

    /// Removes every step from `t` on from the cell's safe intervals.
    fn block_from(&mut self, cell: CellIndex, t: u32) {
        let list = self.list_mut(cell);
        let i = list.partition_point(|iv| iv.end < t);
        list.truncate(i + 1);
        if let Some(iv) = list.get_mut(i) {
            if iv.start >= t {
                list.truncate(i);
            } else {
                iv.end = t - 1;
            }
        }
    }
}

/// Removes step `t` from a cell's safe intervals.
fn block_at(list: &mut SmallVec<[Interval; 4]>, t: u32) {
    let i = list.partition_point(|iv| iv.end < t);
    let Some(iv) = list.get(i).copied().filter(|iv| iv.start <= t) else {
        return; // already blocked
    };
    let before = (iv.start < t).then(|| Interval {
        start: iv.start,
        end: t - 1,
    });
    let after = (t < iv.end).then(|| Interval {
        start: t + 1,
        end: iv.end,
    });
    match (before, after) {
        (Some(b), Some(a)) => {
            list[i] = b;
            list.insert(i + 1, a);
        }
        (Some(b), None) => list[i] = b,
        (None, Some(a)) => list[i] = a,
        (None, None) => {
            list.remove(i);
        }
    }
}

/// Gives step `t` back to a cell's safe intervals: the inverse of [`block_at`] when `t` was
/// blocked by that call alone.
fn unblock_at(list: &mut SmallVec<[Interval; 4]>, t: u32) {
    let i = list.partition_point(|iv| iv.end < t);
    if list.get(i).is_some_and(|iv| iv.start <= t) {
        return; // already free
    }
    let joins_before = i > 0 && t > 0 && list[i - 1].end == t - 1;
    let joins_after = list.get(i).is_some_and(|iv| iv.start == t + 1);
    match (joins_before, joins_after) {
        (true, true) => {
            list[i - 1].end = list[i].end;
            list.remove(i);
        }
        (true, false) => list[i - 1].end = t,
        (false, true) => list[i].start = t,
        (false, false) => list.insert(i, Interval { start: t, end: t }),
    }
}

/// Gives every step from `t` on back to a cell's safe intervals: the inverse of blocking the
/// cell from `t` on for a robot parked there, which nobody else may use after it.
fn unblock_from(list: &mut SmallVec<[Interval; 4]>, t: u32) {
    match list.last_mut() {
        Some(iv) if iv.is_unbounded() => {} // already free
        Some(iv) if t > 0 && iv.end >= t - 1 => iv.end = FOREVER,
        _ => list.push(Interval {
            start: t,
            end: FOREVER,
        }),
    }
}

/// The direction of a move between neighbours `from → to` on a map `width` cells wide:
/// 0 up, 1 down, 2 left, 3 right.
fn direction(width: u32, from: CellIndex, to: CellIndex) -> u32 {
    if to + width == from {
        0
    } else if from + width == to {
        1
    } else if to + 1 == from {
        2
    } else {
        3
    }
}

/// A reserved move out of a cell: its direction and the step it leaves at, packed.
fn departure(direction: u32, t: u32) -> u32 {
    (t << 2) | direction
}

/// One cell of a [`ReservationTable`]: up to four safe intervals and four departing moves
/// inline, 64 bytes. Measured (`cargo bench --bench reservations`, 128 warehouse paths into
/// one table): two of each inline, 3.4 us per path; three intervals and four moves, 2.9 us;
/// four and four, 2.3 us; six and four, no faster. Busy cells of a dense instance spill to
/// the heap, which costs an allocation and a second cache miss.
#[derive(Debug, Clone)]
#[repr(align(64))]
struct CellSlot {
    intervals: SmallVec<[Interval; 4]>,
    /// Moves that leave the cell, by [`departure`]; a robot at most per step.
    departures: SmallVec<[u32; 4]>,
}

impl Default for CellSlot {
    fn default() -> Self {
        Self {
            intervals: SmallVec::from_slice(&ALWAYS_FREE),
            departures: SmallVec::new(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(n: u32) -> Grid {
        Grid::from_free(n, 1, vec![true; n as usize])
    }

    #[test]
    fn path_splits_intervals_and_parks_forever() {
        let grid = line(4);
        let mut table = ReservationTable::new(&grid, Separation::VertexEdge);
        table.reserve_path(&[0, 1, 2]);
        assert_eq!(
            table.intervals(0),
            &[Interval {
                start: 1,
                end: FOREVER
            }]
        );
        assert_eq!(
            table.intervals(1),
            &[
                Interval { start: 0, end: 0 },
                Interval {
                    start: 2,
                    end: FOREVER
                }
            ]
        );
        assert_eq!(table.intervals(2), &[Interval { start: 0, end: 1 }]);
        assert!(table.is_swap_blocked(1, 0, 0));
        assert!(!table.is_swap_blocked(0, 1, 0));
        assert!(!table.is_swap_blocked(2, 1, 0));
        assert_eq!(table.settled_from(), 3);
    }

    #[test]
    fn admits_only_paths_clear_of_every_reservation() {
        let grid = line(4);
        let mut table = ReservationTable::new(&grid, Separation::VertexEdge);
        table.reserve_path(&[0, 1, 1]);
        assert!(table.admits(&[3, 2]));
        // Vertex: on cell 1 at step 1.
        assert!(!table.admits(&[2, 1]));
        // Swap: 1 → 0 while the other robot moves 0 → 1.
        let mut swap = ReservationTable::new(&grid, Separation::VertexEdge);
        swap.reserve_path(&[0, 1]);
        assert!(!swap.admits(&[1, 0, 0]));
        // Goal persistence: the other robot parks on 1 for ever, so 2 → 1 later is refused,
        // and so is ending on a cell that a higher robot enters afterwards.
        assert!(!table.admits(&[2, 2, 2, 1]));
        let mut later = ReservationTable::new(&grid, Separation::VertexEdge);
        later.reserve_path(&[3, 3, 3, 2]);
        assert!(!later.admits(&[1, 2]));
        assert!(later.admits(&[2, 1]));
        assert!(!table.admits(&[]));
    }

    #[test]
    fn unreserving_a_path_restores_the_table_without_it() {
        // 3 wide, 4 high; the three other robots never meet the removed one.
        let grid = Grid::from_free(3, 4, vec![true; 12]);
        let others = [vec![0, 1, 2, 5], vec![8, 8, 7, 6, 3], vec![10]];
        let removed = vec![3, 4, 4, 1, 0];
        // Different orders of reserving, and the removed path in the middle.
        let mut with = ReservationTable::new(&grid, Separation::VertexEdge);
        let mut without = ReservationTable::new(&grid, Separation::VertexEdge);
        with.reserve_path(&others[0]);
        with.reserve_path(&removed);
        with.reserve_path(&others[1]);
        for p in others.iter().rev() {
            without.reserve_path(p);
        }
        with.reserve_path(&others[2]);
        with.unreserve_path(&removed);
        for cell in 0..12 {
            assert_eq!(with.intervals(cell), without.intervals(cell), "cell {cell}");
            for to in grid.neighbours(cell) {
                for t in 0..8 {
                    assert_eq!(
                        with.is_swap_blocked(to, cell, t),
                        without.is_swap_blocked(to, cell, t),
                        "move {to} -> {cell} at step {t}"
                    );
                }
            }
        }
        assert_eq!(with.intervals(4), &ALWAYS_FREE);
        // The removed robot parked on cell 0, which robot 1 left at step 1: that step
        // stays reserved.
        assert_eq!(
            with.intervals(0),
            &[Interval {
                start: 1,
                end: FOREVER
            }]
        );
        // A robot standing still (a path of one cell) is taken back too.
        with.unreserve_path(&others[2]);
        assert_eq!(with.intervals(10), &ALWAYS_FREE);
    }

    #[test]
    fn a_cell_slot_is_one_cache_line() {
        assert_eq!(std::mem::size_of::<CellSlot>(), 64);
    }

    #[test]
    fn seed_separation_claims_neighbours_after_step_zero() {
        let grid = line(5);
        let mut table = ReservationTable::new(&grid, Separation::Seed);
        table.reserve_path(&[2, 2]);
        assert!(table.is_free(1, 0));
        assert!(!table.is_free(1, 1));
        assert!(!table.is_free(3, 7));
        assert!(table.is_free(0, 7));
        assert!(!table.is_swap_blocked(2, 1, 0));
    }
}
