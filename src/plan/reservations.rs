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
//!
//! The table is flat and position-independent: one [`CellSlot`] per cell with room for a few
//! intervals and moves inline, and two arenas for the cells that need more, found by index.
//! So the same bytes can live in a process's heap ([`ReservationTable`]) or in a shared-memory
//! sample that many processes read in place ([`TableView`] over borrowed slices, written through
//! a [`TableStore`]): the runtime keeps one table for the whole fleet instead of one per robot.

use bytemuck::{Pod, Zeroable};

use crate::map::{CellIndex, Grid};

use super::Separation;

/// The open end of a safe interval that nothing ever closes.
pub const FOREVER: u32 = u32::MAX;

/// A maximal run of steps `start..=end` at which a cell is free. `end == FOREVER` means the
/// cell stays free from `start` on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Pod, Zeroable)]
#[repr(C)]
pub struct Interval {
    pub start: u32,
    pub end: u32,
}

impl Interval {
    /// Whether step `t` lies in the interval (both ends included).
    pub fn contains(&self, t: u32) -> bool {
        self.start <= t && t <= self.end
    }

    /// The interval never ends: the cell stays free for ever from `start`.
    pub fn is_unbounded(&self) -> bool {
        self.end == FOREVER
    }
}

const ALWAYS_FREE: Interval = Interval {
    start: 0,
    end: FOREVER,
};

/// Intervals and moves a cell keeps in its own slot before it spills to an arena.
const INLINE: usize = 4;
/// The smallest run a spilled list gets in its arena.
const FIRST_SPILL: usize = 8;
/// The low bits of a [`CellSlot`] length word hold the length; the high bits the base-2
/// logarithm of the arena run's capacity (0 while the list is inline).
const LEN_BITS: u32 = 27;
const LEN_MASK: u32 = (1 << LEN_BITS) - 1;

/// One cell of a table: its safe intervals and the moves that leave it, inline up to
/// `INLINE` (4) each, otherwise in a run of an arena found by index. One cache line: reserving a
/// path visits cells all over the map, on cold caches. Measured (`cargo bench --bench
/// reservations`, 128 warehouse paths into one table): two of each inline, 3.4 us per path;
/// three intervals and four moves, 2.9 us; four and four, 2.3 us; six and four, no faster.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Pod, Zeroable)]
#[repr(C, align(64))]
pub struct CellSlot {
    /// Length and capacity exponent of the interval list (see [`LEN_BITS`]).
    interval_len: u32,
    departure_len: u32,
    /// Where a spilled list starts in its arena.
    interval_at: u32,
    departure_at: u32,
    intervals: [Interval; INLINE],
    /// Moves that leave the cell, by [`departure`]; a robot at most per step.
    departures: [u32; INLINE],
}

impl CellSlot {
    /// A cell nobody has reserved: free at every step.
    pub const FREE: CellSlot = CellSlot {
        interval_len: 1,
        departure_len: 0,
        interval_at: 0,
        departure_at: 0,
        intervals: [ALWAYS_FREE, ALWAYS_FREE, ALWAYS_FREE, ALWAYS_FREE],
        departures: [0; INLINE],
    };
}

fn list_len(word: u32) -> usize {
    (word & LEN_MASK) as usize
}

/// The capacity of a list with length word `word`: [`INLINE`], or its arena run's.
fn list_cap(word: u32) -> usize {
    match word >> LEN_BITS {
        0 => INLINE,
        log2 => 1 << log2,
    }
}

fn is_spilled(word: u32) -> bool {
    word >> LEN_BITS != 0
}

fn len_word(len: usize, cap_log2: u32) -> u32 {
    (len as u32 & LEN_MASK) | (cap_log2 << LEN_BITS)
}

/// What a table is besides its cells: the map's size, the separation rule, and how much of
/// each arena is in use. Plain data, so that it can travel with the cells in shared memory.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Pod, Zeroable)]
#[repr(C)]
pub struct TableMeta {
    pub width: u32,
    pub height: u32,
    /// 0: vertex-edge, 1: seed (see [`Separation`]).
    pub separation: u32,
    /// Whether any move is reserved at all (seed separation reserves none).
    pub any_move: u32,
    /// From this step on nothing in the table changes any more.
    pub settled_from: u32,
    pub intervals_used: u32,
    pub departures_used: u32,
    pub _reserved: u32,
}

impl TableMeta {
    /// The header of an empty table for `grid` under `separation`.
    pub fn new(grid: &Grid, separation: Separation) -> Self {
        Self {
            width: grid.width(),
            height: grid.height(),
            separation: match separation {
                Separation::VertexEdge => 0,
                Separation::Seed => 1,
            },
            any_move: 0,
            settled_from: 0,
            intervals_used: 0,
            departures_used: 0,
            _reserved: 0,
        }
    }

    /// The separation rule the table reserves for.
    pub fn separation(&self) -> Separation {
        if self.separation == 1 {
            Separation::Seed
        } else {
            Separation::VertexEdge
        }
    }

    /// How many cell slots the table has (the map's width times its height).
    pub fn cells(&self) -> usize {
        self.width as usize * self.height as usize
    }
}

/// A reservation table's cells, borrowed: what a search reads. Built from a
/// [`ReservationTable`] ([`ReservationTable::view`]) or from slices another process wrote
/// ([`TableView::from_parts`]); a view of inconsistent slices answers "never free" for the
/// cells it cannot read, and never panics.
#[derive(Debug, Clone, Copy)]
pub struct TableView<'a> {
    meta: TableMeta,
    slots: &'a [CellSlot],
    intervals: &'a [Interval],
    departures: &'a [u32],
}

impl<'a> TableView<'a> {
    /// A view of a table whose parts lie in `slots` (one per cell) and the two arenas.
    pub fn from_parts(
        meta: TableMeta,
        slots: &'a [CellSlot],
        intervals: &'a [Interval],
        departures: &'a [u32],
    ) -> Self {
        Self {
            meta,
            slots,
            intervals,
            departures,
        }
    }

    /// The table's header.
    pub fn meta(&self) -> TableMeta {
        self.meta
    }

    /// The separation rule the table reserves for.
    pub fn separation(&self) -> Separation {
        self.meta.separation()
    }

    /// The step from which the table is constant: a search state at a later step is
    /// equivalent to the same cell at this step.
    pub fn settled_from(&self) -> u32 {
        self.meta.settled_from
    }

    /// The safe intervals of a cell, sorted. Empty when the cell is never free.
    #[inline]
    pub fn intervals(&self, cell: CellIndex) -> &'a [Interval] {
        let Some(slot) = self.slots.get(cell as usize) else {
            return &[];
        };
        let len = list_len(slot.interval_len);
        if is_spilled(slot.interval_len) {
            let at = slot.interval_at as usize;
            self.intervals.get(at..at + len).unwrap_or(&[])
        } else {
            &slot.intervals[..len.min(INLINE)]
        }
    }

    fn departures(&self, cell: CellIndex) -> &'a [u32] {
        let Some(slot) = self.slots.get(cell as usize) else {
            return &[];
        };
        let len = list_len(slot.departure_len);
        if is_spilled(slot.departure_len) {
            let at = slot.departure_at as usize;
            self.departures.get(at..at + len).unwrap_or(&[])
        } else {
            &slot.departures[..len.min(INLINE)]
        }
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
            && self.meta.any_move != 0
            && self
                .departures(to)
                .contains(&departure(direction(self.meta.width, to, from), t))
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
}

/// A table's arena has no room for what a reservation needs (only a store of fixed size,
/// such as a shared-memory sample, runs full; the caller then writes into a larger one).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the reservation table's arenas are full ({intervals} intervals, {departures} moves)")]
pub struct TableFull {
    pub intervals: usize,
    pub departures: usize,
}

/// A table's parts, borrowed for writing.
pub struct TableParts<'a> {
    pub meta: &'a mut TableMeta,
    pub slots: &'a mut [CellSlot],
    pub intervals: &'a mut [Interval],
    pub departures: &'a mut [u32],
}

/// Where a table's parts are kept, for writing: a heap table grows its arenas, a table in a
/// shared-memory sample has the room it was given.
pub trait TableStore {
    fn parts(&mut self) -> TableParts<'_>;
    /// Makes each arena hold at least `intervals` and `departures` entries; false when it
    /// cannot.
    fn make_room(&mut self, intervals: usize, departures: usize) -> bool;
}

/// Resets a store to a table of `meta`'s map with nothing reserved.
pub fn clear_table<S: TableStore + ?Sized>(store: &mut S, meta: TableMeta) {
    let parts = store.parts();
    *parts.meta = meta;
    parts.slots.fill(CellSlot::FREE);
}

/// Reserves a path for its robot in `store`: its cell at every step from 0, its moves, and its
/// last cell for ever after. `free` is the map's free cells (seed separation keeps robots off
/// their neighbours, which only free cells take). On [`TableFull`] the table holds part of
/// the path and must be written again into a larger store.
pub fn reserve_path_in<S: TableStore + ?Sized>(
    store: &mut S,
    free: &[bool],
    path: &[CellIndex],
) -> Result<(), TableFull> {
    let Some((&last, _)) = path.split_last() else {
        return Ok(());
    };
    let meta = *store.parts().meta;
    if meta.separation() == Separation::Seed {
        for (t, &cell) in path.iter().enumerate() {
            occupy(store, free, cell, t as u32)?;
        }
    } else {
        // One visit per step to the slot of the cell the robot stands on: the step's
        // interval split and the move that leaves the cell go into the same slot, and a
        // path's cells are free (validated), so the wall map is not consulted.
        for (t, pair) in path.windows(2).enumerate() {
            let (from, to) = (pair[0], pair[1]);
            block_at(store, from, t as u32)?;
            if from != to {
                push_departure(
                    store,
                    from,
                    departure(direction(meta.width, from, to), t as u32),
                )?;
                store.parts().meta.any_move = 1;
            }
        }
        let m = store.parts().meta;
        m.settled_from = m.settled_from.max(path.len() as u32);
    }
    occupy_from(store, free, last, (path.len() - 1) as u32);
    Ok(())
}

/// Takes back what [`reserve_path_in`] reserved for `path`, so that its robot can be planned
/// again (the improvement step re-plans a few robots of a plan).
///
/// Vertex-edge separation only, and the caller guarantees that `path` was reserved and that
/// no other reservation shares one of its (cell, step) pairs or moves, which holds for the
/// paths of one collision-free plan: in that separation every reservation of a path is its
/// own, so freeing exactly its steps restores the table that never had it. (Seed
/// separation's reservations overlap, and would need counting.) The table's `settled_from`
/// stays where it was: a later step than needed is still correct. A freed step between two
/// reserved ones needs an interval more; on [`TableFull`] the table holds part of the change.
pub fn unreserve_path_in<S: TableStore + ?Sized>(
    store: &mut S,
    path: &[CellIndex],
) -> Result<(), TableFull> {
    let Some((&last, _)) = path.split_last() else {
        return Ok(());
    };
    let meta = *store.parts().meta;
    debug_assert_eq!(meta.separation(), Separation::VertexEdge);
    for (t, pair) in path.windows(2).enumerate() {
        let (from, to) = (pair[0], pair[1]);
        unblock_at(store, from, t as u32)?;
        if from != to {
            let move_ = departure(direction(meta.width, from, to), t as u32);
            remove_departure(store.parts(), from, move_);
        }
    }
    unblock_from(store, last, (path.len() - 1) as u32)
}

/// Reserves a cell at every step in `store`: a robot that does not move, or a frozen body.
/// Never needs room in the arenas.
pub fn reserve_static_in<S: TableStore + ?Sized>(store: &mut S, free: &[bool], cell: CellIndex) {
    occupy_from(store, free, cell, 0);
}

/// The cells a robot standing on `cell` at step `t` keeps others out of: the cell, and in
/// seed separation after step 0 its four neighbours (`None` where there is none).
fn footprint(meta: &TableMeta, cell: CellIndex, t: u32) -> [Option<CellIndex>; 5] {
    // Seed separation keeps others at Manhattan distance 2 or more, so a robot also claims
    // its four neighbours; at step 0 the robots stand where the scenario put them and
    // nobody can be asked to keep a distance.
    let spread = meta.separation() == Separation::Seed && t > 0;
    let (x, y, w) = (cell % meta.width, cell / meta.width, meta.width);
    [
        Some(cell),
        (spread && y > 0).then(|| cell - w),
        (spread && y + 1 < meta.height).then(|| cell + w),
        (spread && x > 0).then(|| cell - 1),
        (spread && x + 1 < meta.width).then(|| cell + 1),
    ]
}

fn is_free_cell(free: &[bool], cell: CellIndex) -> bool {
    free.get(cell as usize).copied().unwrap_or(false)
}

fn occupy<S: TableStore + ?Sized>(
    store: &mut S,
    free: &[bool],
    cell: CellIndex,
    t: u32,
) -> Result<(), TableFull> {
    let meta = *store.parts().meta;
    for c in footprint(&meta, cell, t).into_iter().flatten() {
        if is_free_cell(free, c) {
            block_at(store, c, t)?;
        }
    }
    let m = store.parts().meta;
    m.settled_from = m.settled_from.max(t.saturating_add(1));
    Ok(())
}

fn occupy_from<S: TableStore + ?Sized>(store: &mut S, free: &[bool], cell: CellIndex, t: u32) {
    let meta = *store.parts().meta;
    // A robot parked from step 0 still claims its seed neighbourhood from step 1 on.
    for c in footprint(&meta, cell, t.max(1)).into_iter().flatten() {
        if is_free_cell(free, c) {
            let from = if c == cell { t } else { t.max(1) };
            block_from(store.parts(), c, from);
        }
    }
    let m = store.parts().meta;
    m.settled_from = m.settled_from.max(t.max(1));
}

/// A list's storage at full capacity: the slot's inline array, or its arena run (empty when
/// the run lies outside the arena, which only a corrupted store has).
fn run_mut<'s, T>(inline: &'s mut [T], arena: &'s mut [T], word: u32, at: u32) -> &'s mut [T] {
    if is_spilled(word) {
        let at = at as usize;
        arena.get_mut(at..at + list_cap(word)).unwrap_or(&mut [])
    } else {
        inline
    }
}

/// Removes step `t` from a cell's safe intervals.
fn block_at<S: TableStore + ?Sized>(
    store: &mut S,
    cell: CellIndex,
    t: u32,
) -> Result<(), TableFull> {
    let p = store.parts();
    let Some(slot) = p.slots.get_mut(cell as usize) else {
        return Ok(());
    };
    let word = slot.interval_len;
    let len = list_len(word);
    let list = run_mut(&mut slot.intervals, p.intervals, word, slot.interval_at);
    let len = len.min(list.len());
    let i = list[..len].partition_point(|iv| iv.end < t);
    let Some(iv) = list[..len].get(i).copied().filter(|iv| iv.start <= t) else {
        return Ok(()); // already blocked
    };
    match (iv.start < t, t < iv.end) {
        (true, true) if len < list.len() => {
            list.copy_within(i + 1..len, i + 2);
            list[i].end = t - 1;
            list[i + 1] = Interval {
                start: t + 1,
                end: iv.end,
            };
            slot.interval_len = len_word(len + 1, word >> LEN_BITS);
        }
        (true, true) => {
            // No room for the split: move the list to a larger run and split there.
            grow_intervals(store, cell, len + 1)?;
            return block_at(store, cell, t);
        }
        (true, false) => list[i].end = t - 1,
        (false, true) => list[i].start = t + 1,
        (false, false) => {
            list.copy_within(i + 1..len, i);
            slot.interval_len = len_word(len - 1, word >> LEN_BITS);
        }
    }
    Ok(())
}

/// Removes every step from `t` on from the cell's safe intervals (never needs more room).
fn block_from(p: TableParts<'_>, cell: CellIndex, t: u32) {
    let Some(slot) = p.slots.get_mut(cell as usize) else {
        return;
    };
    let word = slot.interval_len;
    let list = run_mut(&mut slot.intervals, p.intervals, word, slot.interval_at);
    let len = list_len(word).min(list.len());
    let i = list[..len].partition_point(|iv| iv.end < t);
    let kept = match list[..len].get_mut(i) {
        Some(iv) if iv.start < t => {
            iv.end = t - 1;
            i + 1
        }
        _ => i,
    };
    slot.interval_len = len_word(kept, word >> LEN_BITS);
}

/// Gives step `t` back to a cell's safe intervals: the inverse of [`block_at`] when `t` was
/// blocked by that call alone.
fn unblock_at<S: TableStore + ?Sized>(
    store: &mut S,
    cell: CellIndex,
    t: u32,
) -> Result<(), TableFull> {
    let p = store.parts();
    let Some(slot) = p.slots.get_mut(cell as usize) else {
        return Ok(());
    };
    let word = slot.interval_len;
    let list = run_mut(&mut slot.intervals, p.intervals, word, slot.interval_at);
    let len = list_len(word).min(list.len());
    let i = list[..len].partition_point(|iv| iv.end < t);
    if list[..len].get(i).is_some_and(|iv| iv.start <= t) {
        return Ok(()); // already free
    }
    let joins_before = i > 0 && t > 0 && list[i - 1].end == t - 1;
    let joins_after = list[..len].get(i).is_some_and(|iv| iv.start == t + 1);
    match (joins_before, joins_after) {
        (true, true) => {
            list[i - 1].end = list[i].end;
            list.copy_within(i + 1..len, i);
            slot.interval_len = len_word(len - 1, word >> LEN_BITS);
        }
        (true, false) => list[i - 1].end = t,
        (false, true) => list[i].start = t,
        (false, false) if len < list.len() => {
            list.copy_within(i..len, i + 1);
            list[i] = Interval { start: t, end: t };
            slot.interval_len = len_word(len + 1, word >> LEN_BITS);
        }
        (false, false) => {
            // No room for the new interval: move the list to a larger run and free it there.
            grow_intervals(store, cell, len + 1)?;
            return unblock_at(store, cell, t);
        }
    }
    Ok(())
}

/// Gives every step from `t` on back to a cell's safe intervals: the inverse of blocking the
/// cell from `t` on for a robot parked there, which nobody else may use after it.
fn unblock_from<S: TableStore + ?Sized>(
    store: &mut S,
    cell: CellIndex,
    t: u32,
) -> Result<(), TableFull> {
    let p = store.parts();
    let Some(slot) = p.slots.get_mut(cell as usize) else {
        return Ok(());
    };
    let word = slot.interval_len;
    let list = run_mut(&mut slot.intervals, p.intervals, word, slot.interval_at);
    let len = list_len(word).min(list.len());
    match list[..len].last().copied() {
        Some(iv) if iv.is_unbounded() => {} // already free
        Some(iv) if t > 0 && iv.end >= t - 1 => list[len - 1].end = FOREVER,
        _ if len < list.len() => {
            list[len] = Interval {
                start: t,
                end: FOREVER,
            };
            slot.interval_len = len_word(len + 1, word >> LEN_BITS);
        }
        _ => {
            grow_intervals(store, cell, len + 1)?;
            return unblock_from(store, cell, t);
        }
    }
    Ok(())
}

/// Takes a reserved move out of the moves that leave `cell` (their order does not matter).
fn remove_departure(p: TableParts<'_>, cell: CellIndex, move_: u32) {
    let Some(slot) = p.slots.get_mut(cell as usize) else {
        return;
    };
    let word = slot.departure_len;
    let list = run_mut(&mut slot.departures, p.departures, word, slot.departure_at);
    let len = list_len(word).min(list.len());
    if let Some(i) = list[..len].iter().position(|&d| d == move_) {
        list.swap(i, len - 1);
        slot.departure_len = len_word(len - 1, word >> LEN_BITS);
    }
}

/// The capacity a list that must hold `len` entries moves to.
fn spill_capacity(len: usize) -> usize {
    len.next_power_of_two().max(FIRST_SPILL)
}

/// Moves `cell`'s intervals to a fresh arena run that holds at least `len`.
fn grow_intervals<S: TableStore + ?Sized>(
    store: &mut S,
    cell: CellIndex,
    len: usize,
) -> Result<(), TableFull> {
    let meta = *store.parts().meta;
    let (at, cap) = (meta.intervals_used as usize, spill_capacity(len));
    if !store.make_room(at + cap, meta.departures_used as usize) {
        return Err(TableFull {
            intervals: at + cap,
            departures: meta.departures_used as usize,
        });
    }
    let p = store.parts();
    let slot = &mut p.slots[cell as usize];
    let n = list_len(slot.interval_len);
    if is_spilled(slot.interval_len) {
        let from = slot.interval_at as usize;
        p.intervals.copy_within(from..from + n, at);
    } else {
        p.intervals[at..at + n].copy_from_slice(&slot.intervals[..n]);
    }
    slot.interval_at = at as u32;
    slot.interval_len = len_word(n, cap.trailing_zeros());
    p.meta.intervals_used = (at + cap) as u32;
    Ok(())
}

/// Adds a reserved move to the moves that leave `cell`.
fn push_departure<S: TableStore + ?Sized>(
    store: &mut S,
    cell: CellIndex,
    move_: u32,
) -> Result<(), TableFull> {
    let p = store.parts();
    let Some(slot) = p.slots.get_mut(cell as usize) else {
        return Ok(());
    };
    let word = slot.departure_len;
    let len = list_len(word);
    let list = run_mut(&mut slot.departures, p.departures, word, slot.departure_at);
    if len < list.len() {
        list[len] = move_;
        slot.departure_len = len_word(len + 1, word >> LEN_BITS);
        return Ok(());
    }
    let meta = *p.meta;
    let (at, cap) = (meta.departures_used as usize, spill_capacity(len + 1));
    if !store.make_room(meta.intervals_used as usize, at + cap) {
        return Err(TableFull {
            intervals: meta.intervals_used as usize,
            departures: at + cap,
        });
    }
    let p = store.parts();
    let slot = &mut p.slots[cell as usize];
    if is_spilled(slot.departure_len) {
        let from = slot.departure_at as usize;
        p.departures.copy_within(from..from + len, at);
    } else {
        p.departures[at..at + len].copy_from_slice(&slot.departures[..len]);
    }
    p.departures[at + len] = move_;
    slot.departure_at = at as u32;
    slot.departure_len = len_word(len + 1, cap.trailing_zeros());
    p.meta.departures_used = (at + cap) as u32;
    Ok(())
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

/// Reservations of higher-priority robots, queried by one lower robot's search: a table in
/// this process's memory, whose arenas grow as needed.
#[derive(Debug, Clone)]
pub struct ReservationTable {
    free: Vec<bool>,
    meta: TableMeta,
    slots: Vec<CellSlot>,
    intervals: Vec<Interval>,
    departures: Vec<u32>,
}

impl TableStore for ReservationTable {
    fn parts(&mut self) -> TableParts<'_> {
        TableParts {
            meta: &mut self.meta,
            slots: &mut self.slots,
            intervals: &mut self.intervals,
            departures: &mut self.departures,
        }
    }

    fn make_room(&mut self, intervals: usize, departures: usize) -> bool {
        if self.intervals.len() < intervals {
            let grown = intervals.max(2 * self.intervals.len());
            self.intervals.resize(grown, ALWAYS_FREE);
        }
        if self.departures.len() < departures {
            let grown = departures.max(2 * self.departures.len());
            self.departures.resize(grown, 0);
        }
        true
    }
}

impl ReservationTable {
    /// The header of an empty table for `grid` under `separation`.
    pub fn new(grid: &Grid, separation: Separation) -> Self {
        let free = (0..grid.len() as u32)
            .map(|i| grid.is_free_index(i))
            .collect();
        Self {
            free,
            meta: TableMeta::new(grid, separation),
            slots: vec![CellSlot::FREE; grid.len()],
            intervals: Vec::new(),
            departures: Vec::new(),
        }
    }

    /// The table for a search to read.
    pub fn view(&self) -> TableView<'_> {
        TableView::from_parts(self.meta, &self.slots, &self.intervals, &self.departures)
    }

    /// The separation rule the table reserves for.
    pub fn separation(&self) -> Separation {
        self.meta.separation()
    }

    /// See [`TableView::settled_from`].
    pub fn settled_from(&self) -> u32 {
        self.meta.settled_from
    }

    /// See [`TableView::intervals`].
    #[inline]
    pub fn intervals(&self, cell: CellIndex) -> &[Interval] {
        self.view().intervals(cell)
    }

    /// See [`TableView::interval_at`].
    pub fn interval_at(&self, cell: CellIndex, t: u32) -> Option<(usize, Interval)> {
        self.view().interval_at(cell, t)
    }

    /// See [`TableView::is_free`].
    #[inline]
    pub fn is_free(&self, cell: CellIndex, t: u32) -> bool {
        self.view().is_free(cell, t)
    }

    /// See [`TableView::is_swap_blocked`].
    #[inline]
    pub fn is_swap_blocked(&self, from: CellIndex, to: CellIndex, t: u32) -> bool {
        self.view().is_swap_blocked(from, to, t)
    }

    /// See [`TableView::admits`].
    pub fn admits(&self, path: &[CellIndex]) -> bool {
        self.view().admits(path)
    }

    /// Reserves a path for its robot: its cell at every step from 0, its moves, and its last
    /// cell for ever after.
    pub fn reserve_path(&mut self, path: &[CellIndex]) {
        let free = std::mem::take(&mut self.free);
        // A heap table grows its arenas: it is never full.
        let _ = reserve_path_in(self, &free, path);
        self.free = free;
    }

    /// Reserves a cell at every step: a robot that does not move, or a frozen body.
    pub fn reserve_static(&mut self, cell: CellIndex) {
        let free = std::mem::take(&mut self.free);
        reserve_static_in(self, &free, cell);
        self.free = free;
    }

    /// Takes back a path reserved with [`ReservationTable::reserve_path`]; see
    /// `unreserve_path_in` for what the caller guarantees (vertex-edge separation, a path
    /// of a collision-free plan).
    pub fn unreserve_path(&mut self, path: &[CellIndex]) {
        // A heap table grows its arenas: it is never full.
        let _ = unreserve_path_in(self, path);
    }
}

impl<'a> From<&'a ReservationTable> for TableView<'a> {
    fn from(table: &'a ReservationTable) -> Self {
        table.view()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(n: u32) -> Grid {
        Grid::from_free(n, 1, vec![true; n as usize])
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
        let same = |a: &ReservationTable, b: &ReservationTable| {
            for cell in 0..12 {
                assert_eq!(a.intervals(cell), b.intervals(cell), "cell {cell}");
                for to in grid.neighbours(cell) {
                    for t in 0..8 {
                        assert_eq!(
                            a.is_swap_blocked(to, cell, t),
                            b.is_swap_blocked(to, cell, t),
                            "move {to} -> {cell} at step {t}"
                        );
                    }
                }
            }
        };
        same(&with, &without);
        assert_eq!(with.intervals(4), &[ALWAYS_FREE]);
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
        assert_eq!(with.intervals(10), &[ALWAYS_FREE]);
    }

    #[test]
    fn unreserving_lists_that_spilled_to_the_arenas_restores_them() {
        // Two rows, 0 1 2 over 3 4 5. Six robots wait on 0, cross 1 at steps 0, 3, .., 15
        // and park on 2 (they overlap each other, which the table does not mind); the
        // removed robot waits on 4 and steps up into 1 and back at steps 1, 4, .., 13, so
        // cell 1's intervals and moves both spill past the four a slot holds.
        let grid = Grid::from_free(3, 2, vec![true; 6]);
        let others: Vec<Vec<CellIndex>> = (0..6)
            .map(|k| {
                let mut p = vec![0; 3 * k];
                p.extend([1, 2]);
                p
            })
            .collect();
        let mut removed = vec![4];
        for _ in 0..5 {
            removed.extend([1, 4, 4]);
        }
        let mut with = ReservationTable::new(&grid, Separation::VertexEdge);
        let mut without = ReservationTable::new(&grid, Separation::VertexEdge);
        for p in &others {
            with.reserve_path(p);
            without.reserve_path(p);
            if p.len() == 5 {
                with.reserve_path(&removed);
            }
        }
        assert!(with.intervals(1).len() > INLINE, "{:?}", with.intervals(1));
        with.unreserve_path(&removed);
        for cell in [1, 4] {
            assert_eq!(with.intervals(cell), without.intervals(cell), "cell {cell}");
            for to in grid.neighbours(cell) {
                for t in 0..20 {
                    assert_eq!(
                        with.is_swap_blocked(to, cell, t),
                        without.is_swap_blocked(to, cell, t),
                        "move {to} -> {cell} at step {t}"
                    );
                    assert_eq!(
                        with.is_swap_blocked(cell, to, t),
                        without.is_swap_blocked(cell, to, t),
                        "move {cell} -> {to} at step {t}"
                    );
                }
            }
        }
        // And back in: the same as reserving it once.
        with.reserve_path(&removed);
        without.reserve_path(&removed);
        assert_eq!(with.intervals(1), without.intervals(1));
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
    fn a_cell_slot_is_one_cache_line() {
        assert_eq!(std::mem::size_of::<CellSlot>(), 64);
        assert_eq!(std::mem::align_of::<CellSlot>(), 64);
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

    /// The rule written out directly: a cell is free at `t` unless a path stands on it then
    /// or has parked on it before; a move is blocked by the opposite move in the same step.
    fn free_by_scanning(paths: &[Vec<CellIndex>], cell: CellIndex, t: u32) -> bool {
        paths.iter().all(|p| {
            let at = |s: usize| p[s.min(p.len() - 1)];
            at(t as usize) != cell
        })
    }

    fn swap_by_scanning(paths: &[Vec<CellIndex>], from: CellIndex, to: CellIndex, t: u32) -> bool {
        from != to
            && paths.iter().any(|p| {
                let t = t as usize;
                t + 1 < p.len() && p[t] == to && p[t + 1] == from
            })
    }

    #[test]
    fn lists_that_spill_to_the_arenas_answer_as_the_rule_says() {
        // Many robots crossing a 3 x 3 grid at many steps: cells get far more than the
        // inline intervals and moves, and spill (and move within) the arenas.
        let grid = Grid::from_free(3, 3, vec![true; 9]);
        let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = |n: u64| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed % n
        };
        let mut paths: Vec<Vec<CellIndex>> = Vec::new();
        let mut table = ReservationTable::new(&grid, Separation::VertexEdge);
        for _ in 0..12 {
            let len = 60 + next(60) as usize;
            let mut cell = next(9) as CellIndex;
            let path: Vec<CellIndex> = (0..len)
                .map(|_| {
                    let (x, y) = (cell % 3, cell / 3);
                    cell = match next(5) {
                        0 if x > 0 => cell - 1,
                        1 if x < 2 => cell + 1,
                        2 if y > 0 => cell - 3,
                        3 if y < 2 => cell + 3,
                        _ => cell,
                    };
                    cell
                })
                .collect();
            // Walks may meet: reservations are sets, so the table's answer for a cell is the
            // union of the walks' visits, which is what the scan computes.
            table.reserve_path(&path);
            paths.push(path);
        }
        assert!(
            (0..9).any(|c| table.intervals(c).len() > INLINE),
            "some cell's intervals spilled"
        );
        assert!(
            (0..9).any(|c| table.view().departures(c).len() > INLINE),
            "some cell's moves spilled"
        );
        for cell in 0..9 {
            for t in 0..130 {
                assert_eq!(
                    table.is_free(cell, t),
                    free_by_scanning(&paths, cell, t),
                    "cell {cell} step {t}"
                );
                for to in 0..9 {
                    let neighbours = (cell as i32 - to as i32).abs() == 3
                        || ((cell as i32 - to as i32).abs() == 1 && cell / 3 == to / 3);
                    if neighbours {
                        assert_eq!(
                            table.is_swap_blocked(cell, to, t),
                            swap_by_scanning(&paths, cell, to, t),
                            "move {cell} -> {to} at {t}"
                        );
                    }
                }
            }
        }
    }

    /// A store of fixed size, as a shared-memory sample is.
    struct Fixed {
        meta: TableMeta,
        slots: Vec<CellSlot>,
        intervals: Vec<Interval>,
        departures: Vec<u32>,
    }

    impl TableStore for Fixed {
        fn parts(&mut self) -> TableParts<'_> {
            TableParts {
                meta: &mut self.meta,
                slots: &mut self.slots,
                intervals: &mut self.intervals,
                departures: &mut self.departures,
            }
        }
        fn make_room(&mut self, intervals: usize, departures: usize) -> bool {
            intervals <= self.intervals.len() && departures <= self.departures.len()
        }
    }

    #[test]
    fn a_fixed_store_says_when_it_is_full_and_a_view_of_it_reads_as_the_heap_table() {
        let grid = line(6);
        let paths: Vec<Vec<CellIndex>> = (0..6)
            .map(|k| {
                let mut p = vec![0; 2 * k];
                p.extend([1, 2, 3, 4, 5]);
                p.truncate(2 * k + 5);
                p
            })
            .collect();
        let mut heap = ReservationTable::new(&grid, Separation::VertexEdge);
        let free = vec![true; 6];
        let mut small = Fixed {
            meta: TableMeta::new(&grid, Separation::VertexEdge),
            slots: vec![CellSlot::zeroed(); 6],
            intervals: vec![ALWAYS_FREE; 8],
            departures: vec![0; 0],
        };
        clear_table(&mut small, TableMeta::new(&grid, Separation::VertexEdge));
        let mut full = None;
        for (k, p) in paths.iter().enumerate() {
            if let Err(e) = reserve_path_in(&mut small, &free, p) {
                full = Some((k, e));
                break;
            }
            heap.reserve_path(p);
        }
        assert!(full.is_some(), "a store without room for spills runs full");
        // With room, the fixed store's view is the heap table.
        let mut roomy = Fixed {
            meta: TableMeta::new(&grid, Separation::VertexEdge),
            slots: vec![CellSlot::FREE; 6],
            intervals: vec![ALWAYS_FREE; 256],
            departures: vec![0; 256],
        };
        let mut heap = ReservationTable::new(&grid, Separation::VertexEdge);
        for p in &paths {
            reserve_path_in(&mut roomy, &free, p).unwrap();
            heap.reserve_path(p);
        }
        let view = TableView::from_parts(
            roomy.meta,
            &roomy.slots,
            &roomy.intervals,
            &roomy.departures,
        );
        for c in 0..6 {
            assert_eq!(view.intervals(c), heap.intervals(c), "cell {c}");
        }
        assert_eq!(view.settled_from(), heap.settled_from());
        // A view of slices that do not fit together never panics: it says "never free".
        let broken = TableView::from_parts(roomy.meta, &roomy.slots, &[], &[]);
        assert!((0..6).all(|c| broken.intervals(c).len() <= INLINE));
        assert!(broken.intervals(99).is_empty());
    }
}
