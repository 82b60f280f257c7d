//! The occupancy grid every other layer works on.

use std::sync::Arc;

use serde::{Deserialize, Serialize};

/// A grid coordinate: `x` is the column, `y` the row, (0, 0) is the top-left corner, as in
/// MovingAI files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Cell {
    pub x: u32,
    pub y: u32,
}

impl Cell {
    /// The cell in column `x`, row `y`.
    pub const fn new(x: u32, y: u32) -> Self {
        Self { x, y }
    }

    /// Manhattan distance between two cells.
    pub fn manhattan(self, other: Cell) -> u32 {
        self.x.abs_diff(other.x) + self.y.abs_diff(other.y)
    }
}

impl std::fmt::Display for Cell {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "({}, {})", self.x, self.y)
    }
}

/// A dense index into a [`Grid`]: `y * width + x`. The planners work on indices because they
/// are one machine word and index flat arrays directly.
pub type CellIndex = u32;

/// A rectangular 4-connected grid of free and blocked cells. Immutable once built, and its
/// cell arrays are shared: a clone (the scenario, the agent and the validator of a robot
/// process each hold one) costs a reference count, not 16 bytes per cell again.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Grid {
    width: u32,
    height: u32,
    free: Arc<[bool]>,
    /// Per cell its free 4-neighbours (up, down, left, right), [`NO_CELL`] where there is none:
    /// every search asks for them at every step, so they are computed once.
    adjacent: Arc<[[CellIndex; 4]]>,
    free_cells: usize,
}

/// Marks a missing neighbour in [`Grid::adjacency`].
pub const NO_CELL: CellIndex = CellIndex::MAX;

impl Grid {
    /// Builds a grid from row-major passability flags. The caller guarantees
    /// `free.len() == width * height`.
    pub fn from_free(width: u32, height: u32, free: Vec<bool>) -> Self {
        assert_eq!(free.len(), (width as usize) * (height as usize));
        let adjacent = (0..free.len() as CellIndex)
            .map(|index| {
                let (x, y) = (index % width, index / width);
                let mut around = [NO_CELL; 4];
                let candidates = [
                    (y > 0).then(|| index - width),
                    (y + 1 < height).then(|| index + width),
                    (x > 0).then(|| index - 1),
                    (x + 1 < width).then(|| index + 1),
                ];
                for (slot, c) in around.iter_mut().zip(candidates) {
                    if let Some(c) = c.filter(|&c| free[c as usize]) {
                        *slot = c;
                    }
                }
                around
            })
            .collect();
        let free_cells = free.iter().filter(|f| **f).count();
        Self {
            width,
            height,
            free: free.into(),
            adjacent,
            free_cells,
        }
    }

    /// Columns.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Rows.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Number of cells, free or not.
    pub fn len(&self) -> usize {
        self.free.len()
    }

    /// No cells at all (a 0-wide or 0-high map).
    pub fn is_empty(&self) -> bool {
        self.free.is_empty()
    }

    /// How many cells are free (not walls).
    pub fn free_cell_count(&self) -> usize {
        self.free_cells
    }

    /// Whether `cell` lies on the map (free or not).
    pub fn contains(&self, cell: Cell) -> bool {
        cell.x < self.width && cell.y < self.height
    }

    /// `false` for blocked cells and for cells off the map.
    pub fn is_free(&self, cell: Cell) -> bool {
        self.contains(cell) && self.free[self.index(cell) as usize]
    }

    /// Whether the cell of `index` is on the map and free; false for any index past the map.
    pub fn is_free_index(&self, index: CellIndex) -> bool {
        self.free[index as usize]
    }

    /// The caller guarantees `self.contains(cell)`.
    pub fn index(&self, cell: Cell) -> CellIndex {
        cell.y * self.width + cell.x
    }

    /// The cell of a row-major `index` (`y * width + x`).
    pub fn cell(&self, index: CellIndex) -> Cell {
        Cell::new(index % self.width, index / self.width)
    }

    /// The free 4-neighbours of a cell, in the fixed order up, down, left, right (the study's
    /// action order), so that every search that uses it is deterministic.
    #[inline]
    /// Per cell its four neighbour slots (up, down, left, right), [`NO_CELL`] where a wall or
    /// the edge is: for loops that must not branch on each neighbour.
    pub fn adjacency(&self) -> &[[CellIndex; 4]] {
        &self.adjacent
    }

    /// The free cells one step up, down, left or right of `index` (4-connected; no waiting).
    pub fn neighbours(&self, index: CellIndex) -> impl Iterator<Item = CellIndex> + '_ {
        self.adjacent[index as usize]
            .into_iter()
            .filter(|&n| n != NO_CELL)
    }

    /// The map as text rows, `.` for free and `@` for blocked, as MovingAI writes them.
    pub fn to_rows(&self) -> Vec<String> {
        (0..self.height)
            .map(|y| {
                (0..self.width)
                    .map(|x| {
                        if self.is_free(Cell::new(x, y)) {
                            '.'
                        } else {
                            '@'
                        }
                    })
                    .collect()
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn neighbours_skip_walls_and_edges_in_action_order() {
        // .@.
        // ...
        let grid = Grid::from_free(3, 2, vec![true, false, true, true, true, true]);
        let centre_bottom = grid.index(Cell::new(1, 1));
        let n: Vec<_> = grid
            .neighbours(centre_bottom)
            .map(|i| grid.cell(i))
            .collect();
        assert_eq!(n, vec![Cell::new(0, 1), Cell::new(2, 1)]);
        let corner = grid.index(Cell::new(0, 0));
        let n: Vec<_> = grid.neighbours(corner).map(|i| grid.cell(i)).collect();
        assert_eq!(n, vec![Cell::new(0, 1)]);
    }

    #[test]
    fn index_round_trips() {
        let grid = Grid::from_free(5, 4, vec![true; 20]);
        for y in 0..4 {
            for x in 0..5 {
                let c = Cell::new(x, y);
                assert_eq!(grid.cell(grid.index(c)), c);
            }
        }
        assert!(!grid.is_free(Cell::new(5, 0)));
    }
}
