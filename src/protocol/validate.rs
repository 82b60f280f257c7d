//! Validation of every received message. A process never trusts the bus: a message from a
//! buggy, outdated or hostile process is rejected with a [`Rejected`] that says why, which the
//! receiver counts and logs at a bounded rate, and drops. Robots are numbered from 1 in every
//! message and every line.

use crate::map::{CellIndex, Grid};

use super::{
    PathFlags, PathHeader, Phase, ReportFlags, RobotReport, RobotState, Stamp, WireCell,
    WorldHeader,
};

/// Why a received message was dropped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Rejected {
    #[error("robot id {robot} is not one of the run's robots 1 to {robots}")]
    UnknownRobot { robot: u32, robots: usize },
    #[error("robot {robot}'s path header says {header} cells but {found} arrived")]
    LengthMismatch {
        robot: usize,
        header: u32,
        found: usize,
    },
    #[error("robot {robot}'s path is empty")]
    EmptyPath { robot: usize },
    #[error("robot {robot}'s path has {len} cells, more than the limit {limit}")]
    PathTooLong {
        robot: usize,
        len: usize,
        limit: usize,
    },
    #[error("robot {robot}'s path cell {step} ({x}, {y}) is off the map or on a wall")]
    BlockedCell {
        robot: usize,
        step: usize,
        x: u16,
        y: u16,
    },
    #[error("robot {robot}'s path jumps between steps {step} and {next}", next = step + 1)]
    NotAdjacent { robot: usize, step: usize },
    #[error("robot {robot}'s no-path record must hold exactly one cell, not {len}")]
    BadNoPath { robot: usize, len: usize },
    #[error("robot {robot}'s rejoin path is a no-path record")]
    RejoinWithoutPath { robot: usize },
    #[error("robot {robot}'s report names the cell ({x}, {y}), off the map or on a wall")]
    BadReportCell { robot: usize, x: u16, y: u16 },
    #[error("robot {robot}'s report has the unknown phase {phase}")]
    UnknownPhase { robot: usize, phase: u32 },
    #[error("{what} is not a finite number")]
    NotFinite { what: &'static str },
    #[error("the world sample lists {found} robots, the run has {robots}")]
    WrongRobotCount { found: usize, robots: usize },
}

impl Rejected {
    /// The rejection's kind, a name for counting and rate-limiting its log lines.
    pub fn kind(&self) -> &'static str {
        match self {
            Rejected::UnknownRobot { .. } => "unknown robot",
            Rejected::LengthMismatch { .. } => "length mismatch",
            Rejected::EmptyPath { .. } => "empty path",
            Rejected::PathTooLong { .. } => "path too long",
            Rejected::BlockedCell { .. } => "blocked cell",
            Rejected::NotAdjacent { .. } => "jump",
            Rejected::BadNoPath { .. } => "bad no-path record",
            Rejected::RejoinWithoutPath { .. } => "rejoin without path",
            Rejected::BadReportCell { .. } => "bad report cell",
            Rejected::UnknownPhase { .. } => "unknown phase",
            Rejected::NotFinite { .. } => "not finite",
            Rejected::WrongRobotCount { .. } => "wrong robot count",
        }
    }
}

/// What a path is checked against.
#[derive(Debug, Clone, Copy)]
pub struct PathContext<'a> {
    pub grid: &'a Grid,
    pub robots: usize,
    pub max_path_len: usize,
}

/// A path as received and validated: 0-based robot index and grid cell indices.
#[derive(Debug, Clone, PartialEq)]
pub struct ReceivedPath {
    pub robot: usize,
    pub stamp: Stamp,
    /// One cell per step; a no-path record has exactly one cell (where the robot stands).
    pub cells: Vec<CellIndex>,
    pub flags: PathFlags,
    pub rejoin_base: u32,
    /// The schedule version it was planned against.
    pub version: u64,
}

impl ReceivedPath {
    pub fn no_path(&self) -> bool {
        self.flags.contains(PathFlags::NO_PATH)
    }

    pub fn rejoin(&self) -> bool {
        self.flags.contains(PathFlags::REJOIN)
    }
}

/// A report as received and validated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Report {
    /// 0-based.
    pub robot: usize,
    pub phase: Phase,
    pub stamp: Stamp,
    pub step_reached: u32,
    pub waiting: bool,
    pub ready: bool,
    /// Where its current generation's plan starts.
    pub cell: CellIndex,
    pub heartbeat: u64,
    pub sim_time_s: f64,
    /// Wheel speeds (left, right, rad/s) for the world sample of `sim_time_s`.
    pub wheels: Option<(f64, f64)>,
    pub incarnation: u32,
    /// See [`RobotReport::proof`].
    pub proof: [u64; 2],
}

impl Report {
    /// The report as robot `self.robot` sends it.
    pub fn to_wire(&self, grid: &Grid) -> RobotReport {
        let mut flags = ReportFlags::empty();
        flags.set(ReportFlags::WAITING, self.waiting);
        flags.set(ReportFlags::READY, self.ready);
        flags.set(ReportFlags::WHEELS, self.wheels.is_some());
        let (left, right) = self.wheels.unwrap_or_default();
        RobotReport {
            robot: self.robot as u32 + 1,
            phase: self.phase as u32,
            generation: self.stamp.generation,
            epoch: self.stamp.epoch,
            step_reached: self.step_reached,
            flags: flags.bits(),
            cell: WireCell::from_index(grid, self.cell),
            incarnation: self.incarnation,
            heartbeat: self.heartbeat,
            sim_time_s: self.sim_time_s,
            left_rad_s: left,
            right_rad_s: right,
            proof: self.proof,
        }
    }
}

fn robot_index(robot: u32, robots: usize) -> Result<usize, Rejected> {
    match robot as usize {
        id @ 1.. if id <= robots => Ok(id - 1),
        _ => Err(Rejected::UnknownRobot { robot, robots }),
    }
}

/// Checks a `paths` sample: a known robot, as many cells as the header says, within the
/// length limit, every cell free and each next to the one before.
pub fn validate_path(
    header: &PathHeader,
    cells: &[WireCell],
    context: &PathContext,
) -> Result<ReceivedPath, Rejected> {
    let PathContext {
        grid,
        robots,
        max_path_len,
    } = *context;
    let robot = robot_index(header.robot, robots)?;
    let id = robot + 1;
    if header.len as usize != cells.len() {
        return Err(Rejected::LengthMismatch {
            robot: id,
            header: header.len,
            found: cells.len(),
        });
    }
    if cells.is_empty() {
        return Err(Rejected::EmptyPath { robot: id });
    }
    if cells.len() > max_path_len {
        return Err(Rejected::PathTooLong {
            robot: id,
            len: cells.len(),
            limit: max_path_len,
        });
    }
    let flags = header.flags();
    if flags.contains(PathFlags::NO_PATH | PathFlags::REJOIN) {
        return Err(Rejected::RejoinWithoutPath { robot: id });
    }
    if flags.contains(PathFlags::NO_PATH) && cells.len() != 1 {
        return Err(Rejected::BadNoPath {
            robot: id,
            len: cells.len(),
        });
    }
    let mut indices = Vec::with_capacity(cells.len());
    for (step, c) in cells.iter().enumerate() {
        let cell = c.cell();
        if !grid.is_free(cell) {
            return Err(Rejected::BlockedCell {
                robot: id,
                step,
                x: c.x,
                y: c.y,
            });
        }
        if step > 0 && cell.manhattan(cells[step - 1].cell()) > 1 {
            return Err(Rejected::NotAdjacent {
                robot: id,
                step: step - 1,
            });
        }
        indices.push(grid.index(cell));
    }
    Ok(ReceivedPath {
        robot,
        stamp: header.stamp(),
        cells: indices,
        flags,
        rejoin_base: header.rejoin_base,
        version: header.version,
    })
}

/// Checks a `reports` sample: a known robot and phase, finite numbers, a free cell.
pub fn validate_report(
    report: &RobotReport,
    grid: &Grid,
    robots: usize,
) -> Result<Report, Rejected> {
    let robot = robot_index(report.robot, robots)?;
    let phase = Phase::from_wire(report.phase).ok_or(Rejected::UnknownPhase {
        robot: robot + 1,
        phase: report.phase,
    })?;
    let finite = [report.sim_time_s, report.left_rad_s, report.right_rad_s]
        .iter()
        .all(|v| v.is_finite());
    if !finite {
        return Err(Rejected::NotFinite {
            what: "a report's sim time or wheel speeds",
        });
    }
    let cell = report.cell.cell();
    if !grid.is_free(cell) {
        return Err(Rejected::BadReportCell {
            robot: robot + 1,
            x: report.cell.x,
            y: report.cell.y,
        });
    }
    let flags = report.flags();
    Ok(Report {
        robot,
        phase,
        stamp: report.stamp(),
        step_reached: report.step_reached,
        waiting: flags.contains(ReportFlags::WAITING),
        ready: flags.contains(ReportFlags::READY),
        cell: grid.index(cell),
        heartbeat: report.heartbeat,
        sim_time_s: report.sim_time_s,
        wheels: flags
            .contains(ReportFlags::WHEELS)
            .then_some((report.left_rad_s, report.right_rad_s)),
        incarnation: report.incarnation,
        proof: report.proof,
    })
}

/// Checks a `world` sample: one finite pose per robot.
pub fn validate_world(
    header: &WorldHeader,
    robots: &[RobotState],
    expected: usize,
) -> Result<(), Rejected> {
    if robots.len() != expected || header.robots as usize != expected {
        return Err(Rejected::WrongRobotCount {
            found: robots.len(),
            robots: expected,
        });
    }
    if !header.sim_time_s.is_finite() || !header.generation_start_s.is_finite() {
        return Err(Rejected::NotFinite {
            what: "the world's sim time",
        });
    }
    let finite =
        |b: &RobotState| b.x_m.is_finite() && b.y_m.is_finite() && b.heading_rad.is_finite();
    if !robots.iter().all(finite) {
        return Err(Rejected::NotFinite {
            what: "a body's pose",
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::parse_map;

    fn grid() -> Grid {
        parse_map(
            "type octile\nheight 3\nwidth 5\nmap\n@@@@@\n@...@\n@@@@@\n",
            "t.map",
        )
        .unwrap()
    }

    fn header(robot: u32, epoch: u32, len: u32) -> PathHeader {
        PathHeader {
            robot,
            epoch,
            len,
            ..PathHeader::default()
        }
    }

    fn cells(xs: &[u16]) -> Vec<WireCell> {
        xs.iter().map(|&x| WireCell { x, y: 1 }).collect()
    }

    fn check(h: PathHeader, c: &[WireCell]) -> Result<ReceivedPath, Rejected> {
        let g = grid();
        let ctx = PathContext {
            grid: &g,
            robots: 2,
            max_path_len: 4,
        };
        validate_path(&h, c, &ctx)
    }

    #[test]
    fn accepts_a_path_with_waits_and_moves() {
        let p = check(header(1, 0, 4), &cells(&[1, 1, 2, 3])).unwrap();
        assert_eq!(p.cells, vec![6, 6, 7, 8]);
        assert_eq!(p.robot, 0);
    }

    #[test]
    fn rejects_what_a_broken_sender_could_send_naming_robots_from_1() {
        let e = |h, c: &[u16]| check(h, &cells(c)).unwrap_err();
        assert_eq!(
            e(header(3, 0, 1), &[1]),
            Rejected::UnknownRobot {
                robot: 3,
                robots: 2
            }
        );
        assert_eq!(
            e(header(0, 0, 1), &[1]),
            Rejected::UnknownRobot {
                robot: 0,
                robots: 2
            }
        );
        assert_eq!(
            e(header(1, 0, 2), &[1]),
            Rejected::LengthMismatch {
                robot: 1,
                header: 2,
                found: 1
            }
        );
        assert_eq!(
            e(header(2, 0, 2), &[1, 3]),
            Rejected::NotAdjacent { robot: 2, step: 0 }
        );
        assert_eq!(
            e(header(1, 0, 2), &[1, 0]),
            Rejected::BlockedCell {
                robot: 1,
                step: 1,
                x: 0,
                y: 1
            }
        );
        assert_eq!(
            e(header(1, 0, 5), &[1, 1, 1, 1, 1]),
            Rejected::PathTooLong {
                robot: 1,
                len: 5,
                limit: 4
            }
        );
        assert_eq!(e(header(1, 0, 0), &[]), Rejected::EmptyPath { robot: 1 });
        let mut no_path = header(1, 0, 2);
        no_path.flags = PathFlags::NO_PATH.bits();
        assert_eq!(
            e(no_path, &[1, 1]),
            Rejected::BadNoPath { robot: 1, len: 2 }
        );
        let mut rejoin = header(1, 0, 1);
        rejoin.flags = (PathFlags::REJOIN | PathFlags::NO_PATH).bits();
        assert_eq!(e(rejoin, &[1]), Rejected::RejoinWithoutPath { robot: 1 });
        let message = e(header(2, 0, 2), &[1, 3]).to_string();
        assert!(message.contains("robot 2's"), "{message}");
    }

    #[test]
    fn a_report_with_an_unknown_phase_a_wall_cell_or_nan_wheels_is_rejected() {
        let g = grid();
        let ok = RobotReport {
            robot: 1,
            phase: Phase::Executing as u32,
            cell: WireCell { x: 1, y: 1 },
            flags: ReportFlags::WHEELS.bits(),
            left_rad_s: 1.5,
            ..RobotReport::default()
        };
        let r = validate_report(&ok, &g, 1).unwrap();
        assert_eq!(r.wheels, Some((1.5, 0.0)));
        assert_eq!(r.to_wire(&g), ok);
        let phase = RobotReport { phase: 9, ..ok };
        assert_eq!(
            validate_report(&phase, &g, 1),
            Err(Rejected::UnknownPhase { robot: 1, phase: 9 })
        );
        let wall = RobotReport {
            cell: WireCell { x: 0, y: 0 },
            ..ok
        };
        assert_eq!(
            validate_report(&wall, &g, 1),
            Err(Rejected::BadReportCell {
                robot: 1,
                x: 0,
                y: 0
            })
        );
        let nan = RobotReport {
            right_rad_s: f64::NAN,
            ..ok
        };
        assert!(validate_report(&nan, &g, 1).is_err());
    }

    #[test]
    fn a_world_with_a_nan_pose_or_the_wrong_count_is_rejected() {
        let h = WorldHeader {
            robots: 1,
            ..WorldHeader::default()
        };
        let b = [RobotState {
            x_m: f64::NAN,
            ..RobotState::default()
        }];
        assert!(validate_world(&h, &b, 1).is_err());
        assert!(validate_world(&h, &[RobotState::default()], 1).is_ok());
        assert!(validate_world(&h, &[RobotState::default(); 2], 2).is_err());
    }
}
