//! Who is where when in the plan being improved: per cell the (step, robot) pairs of the
//! robots that pass through it and the robot parked on it, so that a neighbourhood can be
//! built from the robots in some robot's way. (The reservation table knows only *that* a cell
//! is taken, not by whom.)

use smallvec::SmallVec;

use crate::map::CellIndex;

/// No robot parks on the cell.
const NOBODY: u32 = u32::MAX;

pub(super) struct Occupancy {
    /// Per cell: (step, robot) for every step of a path before its last, in no order.
    visits: Vec<SmallVec<[(u32, u32); 2]>>,
    /// Per cell: (first step, robot) of the robot that stays on it for ever, if any.
    parked: Vec<(u32, u32)>,
}

impl Occupancy {
    pub(super) fn new(cells: usize) -> Self {
        Self {
            visits: vec![SmallVec::new(); cells],
            parked: vec![(0, NOBODY); cells],
        }
    }

    pub(super) fn add(&mut self, robot: usize, path: &[CellIndex]) {
        let Some((&last, before)) = path.split_last() else {
            return;
        };
        for (t, &cell) in before.iter().enumerate() {
            self.visits[cell as usize].push((t as u32, robot as u32));
        }
        self.parked[last as usize] = ((path.len() - 1) as u32, robot as u32);
    }

    /// Takes back what [`Occupancy::add`] added for the same robot and path.
    pub(super) fn remove(&mut self, robot: usize, path: &[CellIndex]) {
        let Some((&last, before)) = path.split_last() else {
            return;
        };
        for (t, &cell) in before.iter().enumerate() {
            let list = &mut self.visits[cell as usize];
            if let Some(i) = list.iter().position(|&v| v == (t as u32, robot as u32)) {
                list.swap_remove(i);
            }
        }
        if self.parked[last as usize].1 == robot as u32 {
            self.parked[last as usize] = (0, NOBODY);
        }
    }

    /// The robot on `cell` at step `t`, if any.
    pub(super) fn at(&self, cell: CellIndex, t: u32) -> Option<usize> {
        let (from, robot) = self.parked[cell as usize];
        if robot != NOBODY && from <= t {
            return Some(robot as usize);
        }
        self.visits[cell as usize]
            .iter()
            .find(|&&(step, _)| step == t)
            .map(|&(_, robot)| robot as usize)
    }

    /// The robot that ends its path on `cell` and stays there, if any.
    pub(super) fn parked_on(&self, cell: CellIndex) -> Option<usize> {
        let (_, robot) = self.parked[cell as usize];
        (robot != NOBODY).then_some(robot as usize)
    }

    /// Every robot that is on `cell` at some step (a robot may come more than once).
    pub(super) fn visitors(&self, cell: CellIndex) -> impl Iterator<Item = usize> + '_ {
        let (_, parked) = self.parked[cell as usize];
        self.visits[cell as usize]
            .iter()
            .map(|&(_, robot)| robot as usize)
            .chain((parked != NOBODY).then_some(parked as usize))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_passing_and_parked_robots_and_forgets_removed_ones() {
        let mut occupancy = Occupancy::new(6);
        occupancy.add(0, &[0, 1, 1, 2]);
        occupancy.add(1, &[5]);
        assert_eq!(occupancy.at(1, 1), Some(0));
        assert_eq!(occupancy.at(1, 2), Some(0));
        assert_eq!(occupancy.at(1, 3), None);
        assert_eq!(occupancy.at(2, 2), None);
        assert_eq!(occupancy.at(2, 3), Some(0));
        assert_eq!(occupancy.at(2, 1000), Some(0));
        assert_eq!(occupancy.at(5, 0), Some(1));
        assert_eq!(occupancy.visitors(1).collect::<Vec<_>>(), [0, 0]);
        occupancy.remove(0, &[0, 1, 1, 2]);
        assert_eq!(occupancy.at(1, 1), None);
        assert_eq!(occupancy.at(2, 5), None);
        assert_eq!(occupancy.visitors(1).count(), 0);
        assert_eq!(occupancy.at(5, 9), Some(1));
    }
}
