//! The fleet's reservation schedule on the wire: one sample that holds the reservation table
//! of the current planning round (every path reserved so far, read in place by the robot
//! whose turn it is), the round's directory (every robot's rank, role and start cell) and the
//! paths themselves (which every robot reads once the plan is final).
//!
//! A sample is a run of 64-byte [`ScheduleBlock`]s in regions whose sizes the
//! [`ScheduleHeader`] gives, so that every process computes the same [`ScheduleLayout`]:
//!
//! | blocks | what |
//! |---|---|
//! | 1 | the writer's mark: which base and how many outcomes the sample's table holds |
//! | 1 | the table's [`TableMeta`] |
//! | cells | one [`CellSlot`] per map cell |
//! | ⌈8·intervals / 64⌉ | the table's interval arena |
//! | ⌈4·departures / 64⌉ | the table's move arena |
//! | ⌈32·robots / 64⌉ | the directory, one [`DirectoryEntry`] per robot |
//! | ⌈4·path cells / 64⌉ | the paths' cells (grid indices), each path a run |
//!
//! Reading never trusts the sizes: a sample whose regions do not fit its length is refused
//! ([`ScheduleView::new`]), and a view of a table whose slots point outside its arenas answers
//! "never free" there (see [`TableView`]).

use bitflags::bitflags;
use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;

use crate::map::CellIndex;
use crate::plan::{
    CellSlot, Interval, PlanSettings, Planner, Separation, TableMeta, TableParts, TableStore,
    TableView,
};

use super::Stamp;

/// The unit of a schedule sample: 64 bytes, aligned as a cache line (one table cell slot).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Pod, Zeroable, ZeroCopySend)]
#[type_name("fleet::ScheduleBlock")]
#[repr(C)]
#[repr(align(64))]
pub struct ScheduleBlock(pub [u64; 8]);

bitflags! {
    /// [`ScheduleHeader::flags`].
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub struct ScheduleFlags: u32 {
        /// The plan of this stamp is settled: every member has its path (or none) and no
        /// repair round follows. Robots execute it.
        const FINAL = 1;
    }
}

/// The user header of a schedule sample.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[type_name("fleet::ScheduleHeader")]
#[repr(C)]
pub struct ScheduleHeader {
    /// Names the table's base (the stamp's obstacles, frozen cells, stuck robots and kept
    /// paths), one new number for every stamp: paths are planned against a version.
    pub version: u64,
    /// The sim time at which step 0 of the stamp's plan is due.
    pub t0_s: f64,
    pub generation: u32,
    pub epoch: u32,
    /// How many outcomes (paths or no-path records) the table holds beyond its base.
    pub seq: u32,
    /// [`ScheduleFlags`].
    pub flags: u32,
    pub robots: u32,
    /// The 1-based robot whose turn it is to plan against this table; 0 for none.
    pub turn: u32,
    /// Rejoin paths accepted into the final plan so far (see [`super::PathFlags::REJOIN`]).
    pub rejoins: u32,
    /// The absolute step (since sim time 0) of the plan's step 0: where scripted obstacles are.
    pub step_offset: u32,
    /// Region sizes (see the module doc).
    pub cells: u32,
    pub interval_capacity: u32,
    pub departure_capacity: u32,
    pub path_cell_capacity: u32,
    /// The run's planning settings, which every robot plans with (see [`WireSettings`]).
    pub settings: WireSettings,
}

impl ScheduleHeader {
    pub fn stamp(&self) -> Stamp {
        Stamp::new(self.generation, self.epoch)
    }

    pub fn flags(&self) -> ScheduleFlags {
        ScheduleFlags::from_bits_truncate(self.flags)
    }

    pub fn is_final(&self) -> bool {
        self.flags().contains(ScheduleFlags::FINAL)
    }

    /// The 0-based robot whose turn it is, if any.
    pub fn turn(&self) -> Option<usize> {
        (self.turn as usize).checked_sub(1)
    }

    pub fn layout(&self) -> ScheduleLayout {
        ScheduleLayout {
            cells: self.cells as usize,
            robots: self.robots as usize,
            intervals: self.interval_capacity as usize,
            departures: self.departure_capacity as usize,
            path_cells: self.path_cell_capacity as usize,
        }
    }
}

/// [`PlanSettings`] on the wire: the simulator hosts the schedule and says how it was built,
/// so every robot plans with the settings its table was made for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("fleet::WireSettings")]
#[repr(C)]
pub struct WireSettings {
    /// 0: SIPP, 1: space-time A*.
    pub planner: u32,
    /// 0: vertex-edge, 1: seed.
    pub separation: u32,
    pub rpp: u32,
    pub promotions: u32,
}

impl WireSettings {
    pub fn from_settings(s: &PlanSettings) -> Self {
        Self {
            planner: match s.planner {
                Planner::Sipp => 0,
                Planner::Astar => 1,
            },
            separation: match s.separation {
                Separation::VertexEdge => 0,
                Separation::Seed => 1,
            },
            rpp: u32::from(s.rpp),
            promotions: u32::from(s.promotions),
        }
    }

    pub fn settings(&self) -> PlanSettings {
        PlanSettings {
            planner: if self.planner == 1 {
                Planner::Astar
            } else {
                Planner::Sipp
            },
            separation: if self.separation == 1 {
                Separation::Seed
            } else {
                Separation::VertexEdge
            },
            rpp: self.rpp != 0,
            restarts: 0,
            seed: 0,
            promotions: self.promotions.min(u8::MAX as u32) as u8,
        }
    }
}

bitflags! {
    /// [`DirectoryEntry::flags`].
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub struct EntryFlags: u32 {
        /// The robot plans in this generation (it was not lost when the generation began).
        const MEMBER = 1;
        /// It stands on its start for ever this round, reserved in the base.
        const STUCK = 2;
        /// Its path is kept from the round before (reserved in the base).
        const KEPT = 4;
        /// Its outcome of this stamp is in: a path (cells) or a no-path record.
        const DONE = 8;
        /// Its outcome is a no-path record: it stands on its start cell.
        const NO_PATH = 16;
        /// Its path is a rejoin path, accepted into the final plan.
        const REJOIN = 32;
    }
}

/// One robot's line of the directory.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Pod, Zeroable)]
#[repr(C)]
pub struct DirectoryEntry {
    /// Its place in the round's order; `u32::MAX` for a robot that is not a member.
    pub rank: u32,
    /// [`EntryFlags`].
    pub flags: u32,
    /// The cell its plan of this generation starts from.
    pub start: u32,
    /// Where its cells are in the paths region, and how many.
    pub cells_at: u32,
    pub cells_len: u32,
    /// For a rejoin path: the rejoin count it was planned with.
    pub rejoin_base: u32,
    pub _reserved: [u32; 2],
}

impl DirectoryEntry {
    pub const NOT_A_MEMBER: u32 = u32::MAX;

    pub fn flags(&self) -> EntryFlags {
        EntryFlags::from_bits_truncate(self.flags)
    }
}

/// The writer's mark in a sample: which table base it holds and how much of the stamp.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Pod, Zeroable, Default)]
#[repr(C)]
pub struct SampleMark {
    /// The [`ScheduleHeader::version`] of the table the sample holds (0: none).
    pub version: u64,
    /// How many outcomes beyond the base the table holds.
    pub seq: u64,
    /// Path cells written so far.
    pub path_cells_used: u64,
    /// Rejoin paths in the directory.
    pub rejoins: u64,
    pub _reserved: [u64; 4],
}

/// Region sizes of a schedule sample, from which every region's place follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ScheduleLayout {
    pub cells: usize,
    pub robots: usize,
    pub intervals: usize,
    pub departures: usize,
    pub path_cells: usize,
}

const BLOCK: usize = std::mem::size_of::<ScheduleBlock>();

fn blocks_for(bytes: usize) -> usize {
    bytes.div_ceil(BLOCK)
}

impl ScheduleLayout {
    /// The sizes a run of `robots` robots on a map of `cells` cells starts with: room for
    /// every slot, and for arenas and paths of a usual run (the host moves to larger samples
    /// when a run needs more, see [`crate::schedule`]).
    pub fn initial(cells: usize, robots: usize, map_side: usize) -> Self {
        let path_cells = robots * 4 * map_side.max(16);
        Self {
            cells,
            robots,
            intervals: cells / 2 + path_cells,
            departures: path_cells / 2,
            path_cells,
        }
    }

    /// The same layout with every variable region at least doubled (and large enough for
    /// `intervals`, `departures` and `path_cells`).
    pub fn grown(&self, intervals: usize, departures: usize, path_cells: usize) -> Self {
        Self {
            intervals: (2 * self.intervals).max(intervals),
            departures: (2 * self.departures).max(departures),
            path_cells: (2 * self.path_cells).max(path_cells),
            ..*self
        }
    }

    fn sizes(&self) -> [usize; 7] {
        [
            1,
            1,
            self.cells,
            blocks_for(self.intervals * std::mem::size_of::<Interval>()),
            blocks_for(self.departures * 4),
            blocks_for(self.robots * std::mem::size_of::<DirectoryEntry>()),
            blocks_for(self.path_cells * 4),
        ]
    }

    /// The sample's length in blocks.
    pub fn blocks(&self) -> usize {
        self.sizes().iter().sum()
    }

    /// Writes the region sizes into `header`.
    pub fn describe(&self, header: &mut ScheduleHeader) {
        header.cells = self.cells as u32;
        header.robots = self.robots as u32;
        header.interval_capacity = self.intervals as u32;
        header.departure_capacity = self.departures as u32;
        header.path_cell_capacity = self.path_cells as u32;
    }

    /// Splits `blocks` into the regions, or `None` when it is too short.
    fn split<'a>(&self, blocks: &'a [ScheduleBlock]) -> Option<[&'a [ScheduleBlock]; 7]> {
        let mut rest = blocks.get(..self.blocks())?;
        Some(self.sizes().map(|n| {
            let (region, tail) = rest.split_at(n);
            rest = tail;
            region
        }))
    }

    fn split_mut<'a>(
        &self,
        blocks: &'a mut [ScheduleBlock],
    ) -> Option<[&'a mut [ScheduleBlock]; 7]> {
        let mut rest = blocks.get_mut(..self.blocks())?;
        Some(self.sizes().map(|n| {
            let (region, tail) = std::mem::take(&mut rest).split_at_mut(n);
            rest = tail;
            region
        }))
    }
}

/// Why a schedule sample cannot be read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum LayoutError {
    #[error("the schedule sample has {found} blocks where its header needs {needed}")]
    TooShort { needed: usize, found: usize },
    #[error("the schedule is for {found} robots on {cells} cells, the run has {robots} robots on {expected_cells}")]
    WrongShape {
        found: usize,
        cells: usize,
        robots: usize,
        expected_cells: usize,
    },
}

/// A received schedule sample, read in place.
#[derive(Debug, Clone, Copy)]
pub struct ScheduleView<'a> {
    header: ScheduleHeader,
    table: TableView<'a>,
    directory: &'a [DirectoryEntry],
    path_cells: &'a [u32],
}

impl<'a> ScheduleView<'a> {
    /// The schedule of `header` and `blocks`, for a run of `robots` robots on `cells` cells.
    pub fn new(
        header: &ScheduleHeader,
        blocks: &'a [ScheduleBlock],
        robots: usize,
        cells: usize,
    ) -> Result<Self, LayoutError> {
        let layout = header.layout();
        if layout.robots != robots || layout.cells != cells {
            return Err(LayoutError::WrongShape {
                found: layout.robots,
                cells: layout.cells,
                robots,
                expected_cells: cells,
            });
        }
        let [_, meta, slots, intervals, departures, directory, path_cells] =
            layout.split(blocks).ok_or(LayoutError::TooShort {
                needed: layout.blocks(),
                found: blocks.len(),
            })?;
        let meta: TableMeta = bytemuck::cast_slice::<_, TableMeta>(meta)[0];
        let intervals = bytemuck::cast_slice::<_, Interval>(intervals);
        let departures = bytemuck::cast_slice::<_, u32>(departures);
        let directory = bytemuck::cast_slice::<_, DirectoryEntry>(directory);
        let path_cells = bytemuck::cast_slice::<_, u32>(path_cells);
        Ok(Self {
            header: *header,
            table: TableView::from_parts(
                meta,
                bytemuck::cast_slice::<_, CellSlot>(slots),
                &intervals[..layout.intervals.min(intervals.len())],
                &departures[..layout.departures.min(departures.len())],
            ),
            directory: &directory[..layout.robots.min(directory.len())],
            path_cells: &path_cells[..layout.path_cells.min(path_cells.len())],
        })
    }

    pub fn header(&self) -> &ScheduleHeader {
        &self.header
    }

    /// The table of every outcome so far (the robot whose turn it is plans against it).
    pub fn table(&self) -> TableView<'a> {
        self.table
    }

    pub fn entry(&self, robot: usize) -> Option<&'a DirectoryEntry> {
        self.directory.get(robot)
    }

    pub fn entries(&self) -> &'a [DirectoryEntry] {
        self.directory
    }

    /// Robot `robot`'s path in this stamp: its cells (grid indices), when its outcome is in
    /// and is a path. `None` for a no-path record, an outcome not in yet, or cells that lie
    /// outside the region.
    pub fn path(&self, robot: usize) -> Option<&'a [u32]> {
        let e = self.entry(robot)?;
        let flags = e.flags();
        if !flags.intersects(EntryFlags::DONE | EntryFlags::KEPT)
            || flags.contains(EntryFlags::NO_PATH)
        {
            return None;
        }
        let at = e.cells_at as usize;
        self.path_cells.get(at..at + e.cells_len as usize)
    }
}

/// A schedule sample being written (the simulator's side).
pub struct ScheduleWriter<'a> {
    pub mark: &'a mut SampleMark,
    meta: &'a mut TableMeta,
    slots: &'a mut [CellSlot],
    intervals: &'a mut [Interval],
    departures: &'a mut [u32],
    pub directory: &'a mut [DirectoryEntry],
    pub path_cells: &'a mut [u32],
}

impl<'a> ScheduleWriter<'a> {
    /// Lays `layout` over `blocks` (a loaned sample, with whatever it held before), or `None`
    /// when `blocks` is too short.
    pub fn new(layout: &ScheduleLayout, blocks: &'a mut [ScheduleBlock]) -> Option<Self> {
        let [mark, meta, slots, intervals, departures, directory, path_cells] =
            layout.split_mut(blocks)?;
        let intervals = bytemuck::cast_slice_mut::<_, Interval>(intervals);
        let departures = bytemuck::cast_slice_mut::<_, u32>(departures);
        let directory = bytemuck::cast_slice_mut::<_, DirectoryEntry>(directory);
        let path_cells = bytemuck::cast_slice_mut::<_, u32>(path_cells);
        Some(Self {
            mark: &mut bytemuck::cast_slice_mut::<_, SampleMark>(mark)[0],
            meta: &mut bytemuck::cast_slice_mut::<_, TableMeta>(meta)[0],
            slots: bytemuck::cast_slice_mut::<_, CellSlot>(slots),
            intervals: &mut intervals[..layout.intervals],
            departures: &mut departures[..layout.departures],
            directory: &mut directory[..layout.robots],
            path_cells: &mut path_cells[..layout.path_cells],
        })
    }

    /// The table as written so far.
    pub fn table(&self) -> TableView<'_> {
        TableView::from_parts(*self.meta, self.slots, self.intervals, self.departures)
    }

    /// Appends `cells` to the paths region as robot `robot`'s path; false when it is full.
    pub fn append_path(&mut self, robot: usize, cells: &[CellIndex]) -> bool {
        let at = self.mark.path_cells_used as usize;
        let Some(run) = self.path_cells.get_mut(at..at + cells.len()) else {
            return false;
        };
        run.copy_from_slice(cells);
        self.mark.path_cells_used += cells.len() as u64;
        if let Some(e) = self.directory.get_mut(robot) {
            e.cells_at = at as u32;
            e.cells_len = cells.len() as u32;
        }
        true
    }
}

impl TableStore for ScheduleWriter<'_> {
    fn parts(&mut self) -> TableParts<'_> {
        TableParts {
            meta: self.meta,
            slots: self.slots,
            intervals: self.intervals,
            departures: self.departures,
        }
    }

    fn make_room(&mut self, intervals: usize, departures: usize) -> bool {
        intervals <= self.intervals.len() && departures <= self.departures.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::Grid;
    use crate::plan::{clear_table, reserve_path_in, ReservationTable};

    #[test]
    fn a_schedule_written_into_blocks_reads_back_as_the_heap_table_and_the_paths() {
        let grid = Grid::from_free(4, 3, vec![true; 12]);
        let layout = ScheduleLayout::initial(grid.len(), 3, 4);
        let mut blocks = vec![ScheduleBlock::zeroed(); layout.blocks()];
        let paths: [&[CellIndex]; 2] = [&[0, 1, 2, 3], &[8, 4, 5, 6, 7]];
        let free = vec![true; 12];
        let mut heap = ReservationTable::new(&grid, Separation::VertexEdge);
        {
            let mut w = ScheduleWriter::new(&layout, &mut blocks).unwrap();
            clear_table(&mut w, TableMeta::new(&grid, Separation::VertexEdge));
            for (r, p) in paths.iter().enumerate() {
                reserve_path_in(&mut w, &free, p).unwrap();
                heap.reserve_path(p);
                w.directory[r].flags = EntryFlags::DONE.bits();
                assert!(w.append_path(r, p));
            }
            w.directory[2].flags = (EntryFlags::DONE | EntryFlags::NO_PATH).bits();
        }
        let mut header = ScheduleHeader::default();
        layout.describe(&mut header);
        let view = ScheduleView::new(&header, &blocks, 3, 12).unwrap();
        for c in 0..12 {
            assert_eq!(view.table().intervals(c), heap.intervals(c), "cell {c}");
        }
        assert!(view.table().is_swap_blocked(1, 0, 0));
        assert_eq!(view.path(0), Some(paths[0]));
        assert_eq!(view.path(1), Some(paths[1]));
        assert_eq!(view.path(2), None, "a no-path record has no cells");
        assert_eq!(view.path(3), None);
        // A sample shorter than its header says, or of another run's shape, is refused.
        assert!(matches!(
            ScheduleView::new(&header, &blocks[..blocks.len() - 1], 3, 12),
            Err(LayoutError::TooShort { .. })
        ));
        assert!(matches!(
            ScheduleView::new(&header, &blocks, 4, 12),
            Err(LayoutError::WrongShape { .. })
        ));
    }

    #[test]
    fn header_and_blocks_have_the_sizes_the_layout_assumes() {
        assert_eq!(std::mem::size_of::<ScheduleBlock>(), 64);
        assert_eq!(std::mem::size_of::<DirectoryEntry>(), 32);
        assert_eq!(std::mem::size_of::<SampleMark>(), 64);
        assert_eq!(std::mem::size_of::<ScheduleHeader>(), 80);
        let s = PlanSettings {
            planner: Planner::Astar,
            separation: Separation::Seed,
            rpp: true,
            promotions: 5,
            ..PlanSettings::default()
        };
        assert_eq!(WireSettings::from_settings(&s).settings(), s);
    }
}
