//! The world as a robot reads it: one sample of the simulator's, in place.

use crate::control::Pose;
use crate::protocol::{RobotFlags, RobotState, Stamp, WorldHeader};

use super::execute::Progress;

/// A world sample, borrowed from the bus for the moment a robot looks at it.
#[derive(Debug, Clone, Copy)]
pub struct WorldView<'a> {
    pub header: &'a WorldHeader,
    /// One per robot, index = id − 1.
    pub robots: &'a [RobotState],
}

impl<'a> WorldView<'a> {
    pub fn now_s(&self) -> f64 {
        self.header.sim_time_s
    }

    pub fn robot(&self, r: usize) -> Option<&'a RobotState> {
        self.robots.get(r)
    }

    /// Robot `r`'s body pose (the origin for a robot the sample does not list).
    pub fn pose(&self, r: usize) -> Pose {
        self.robot(r).map_or(Pose::new(0.0, 0.0, 0.0), |b| {
            Pose::new(b.x_m, b.y_m, b.heading_rad)
        })
    }

    /// What robot `r`'s driver last reported of its progress along the plan of `stamp`:
    /// nothing, if it reported on another plan.
    pub fn progress(&self, r: usize, stamp: Stamp) -> Progress {
        match self.robot(r) {
            Some(b) if b.stamp() == stamp => Progress {
                reached: b.step_reached,
                ready: b.flags().contains(RobotFlags::READY),
            },
            _ => Progress::default(),
        }
    }
}
