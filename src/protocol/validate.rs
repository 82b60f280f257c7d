//! Validation of every received message. A process never trusts the bus: a message from a
//! buggy, outdated or hostile process is rejected with a [`Rejected`] that says why, which the
//! receiver logs and drops.

use crate::map::{CellIndex, Grid};

use super::{
    BodyPose, Phase, ReceivedPath, ReceivedStatus, Stamp, StatusMessage, WheelCommand, WireCell,
    WorldHeader, PATH_NO_PATH, PATH_REJOIN,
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
    #[error("robot {robot}'s epoch-0 path does not begin on its start cell")]
    WrongStart { robot: usize },
    #[error("robot {robot}'s no-path record must hold exactly one cell, not {len}")]
    BadNoPath { robot: usize, len: usize },
    #[error("robot {robot}'s message is from {stamp}, older than {current}")]
    EpochFromThePast {
        robot: usize,
        stamp: Stamp,
        current: Stamp,
    },
    #[error("robot {robot}'s rejoin path is a no-path record")]
    RejoinWithoutPath { robot: usize },
    #[error("robot {robot}'s status names the cell ({x}, {y}), off the map or on a wall")]
    BadStatusCell { robot: usize, x: u16, y: u16 },
    #[error("robot {robot}'s status has the unknown phase {phase}")]
    UnknownPhase { robot: usize, phase: u32 },
    #[error("{what} is not a finite number")]
    NotFinite { what: &'static str },
    #[error("the world sample lists {found} bodies, the run has {robots}")]
    WrongBodyCount { found: usize, robots: usize },
}

/// What a path is checked against.
#[derive(Debug, Clone, Copy)]
pub struct PathContext<'a> {
    pub grid: &'a Grid,
    /// Every robot's start cell (index = id - 1); epoch-0 paths must begin there.
    pub starts: &'a [CellIndex],
    pub max_path_len: usize,
}

fn robot_index(robot: u32, robots: usize) -> Result<usize, Rejected> {
    match robot as usize {
        id @ 1.. if id <= robots => Ok(id - 1),
        _ => Err(Rejected::UnknownRobot { robot, robots }),
    }
}

/// A message stamped older than the newest one accepted from the same robot is from the past.
fn not_older(robot: usize, stamp: Stamp, newest: Option<Stamp>) -> Result<(), Rejected> {
    match newest.filter(|&current| stamp < current) {
        Some(current) => Err(Rejected::EpochFromThePast {
            robot,
            stamp,
            current,
        }),
        None => Ok(()),
    }
}

/// Checks a `paths` sample. `newest` is the newest stamp already accepted from the same
/// robot, if any; an older one is from the past (a re-sent equal stamp is accepted).
pub fn validate_path(
    header: &super::PathHeader,
    cells: &[WireCell],
    context: &PathContext,
    newest: Option<Stamp>,
) -> Result<ReceivedPath, Rejected> {
    let PathContext {
        grid,
        starts,
        max_path_len,
    } = *context;
    let robot = robot_index(header.robot, starts.len())?;
    if header.len as usize != cells.len() {
        return Err(Rejected::LengthMismatch {
            robot,
            header: header.len,
            found: cells.len(),
        });
    }
    let stamp = Stamp::new(header.generation, header.epoch);
    not_older(robot, stamp, newest)?;
    if !header.t0_s.is_finite() {
        return Err(Rejected::NotFinite { what: "path t0" });
    }
    if cells.is_empty() {
        return Err(Rejected::EmptyPath { robot });
    }
    if cells.len() > max_path_len {
        return Err(Rejected::PathTooLong {
            robot,
            len: cells.len(),
            limit: max_path_len,
        });
    }
    let no_path = header.flags & PATH_NO_PATH != 0;
    let rejoin = header.flags & PATH_REJOIN != 0;
    if no_path && rejoin {
        return Err(Rejected::RejoinWithoutPath { robot });
    }
    if no_path && cells.len() != 1 {
        return Err(Rejected::BadNoPath {
            robot,
            len: cells.len(),
        });
    }
    let mut indices = Vec::with_capacity(cells.len());
    for (step, c) in cells.iter().enumerate() {
        let cell = c.cell();
        if !grid.is_free(cell) {
            return Err(Rejected::BlockedCell {
                robot,
                step,
                x: c.x,
                y: c.y,
            });
        }
        if step > 0 && cell.manhattan(cells[step - 1].cell()) > 1 {
            return Err(Rejected::NotAdjacent {
                robot,
                step: step - 1,
            });
        }
        indices.push(grid.index(cell));
    }
    if stamp == Stamp::default() && !rejoin && indices[0] != starts[robot] {
        return Err(Rejected::WrongStart { robot });
    }
    Ok(ReceivedPath {
        robot,
        stamp,
        t0_s: header.t0_s,
        cells: indices,
        no_path,
        rejoin,
        incarnation: header.incarnation,
        rejoin_base: header.rejoin_base,
    })
}

/// Checks a `status` sample. `newest` is the newest stamp already seen from that robot.
pub fn validate_status(
    status: &StatusMessage,
    grid: &Grid,
    robots: usize,
    newest: Option<Stamp>,
) -> Result<ReceivedStatus, Rejected> {
    let robot = robot_index(status.robot, robots)?;
    let phase = Phase::from_wire(status.phase).ok_or(Rejected::UnknownPhase {
        robot,
        phase: status.phase,
    })?;
    let stamp = Stamp::new(status.generation, status.epoch);
    not_older(robot, stamp, newest)?;
    if !status.sim_time_s.is_finite() {
        return Err(Rejected::NotFinite {
            what: "status sim time",
        });
    }
    let cell = status.cell.cell();
    if !grid.is_free(cell) {
        return Err(Rejected::BadStatusCell {
            robot,
            x: status.cell.x,
            y: status.cell.y,
        });
    }
    Ok(ReceivedStatus {
        robot,
        phase,
        stamp,
        step_reached: status.step_reached,
        heartbeat: status.heartbeat,
        sim_time_s: status.sim_time_s,
        waiting: status.flags & super::STATUS_WAITING != 0,
        ready: status.flags & super::STATUS_READY != 0,
        incarnation: status.incarnation,
        cell: grid.index(cell),
    })
}

/// Checks a `world` sample: one finite pose per robot.
pub fn validate_world(
    header: &WorldHeader,
    bodies: &[BodyPose],
    robots: usize,
) -> Result<(), Rejected> {
    if bodies.len() != robots || header.robots as usize != robots {
        return Err(Rejected::WrongBodyCount {
            found: bodies.len(),
            robots,
        });
    }
    if !header.sim_time_s.is_finite() {
        return Err(Rejected::NotFinite {
            what: "world sim time",
        });
    }
    let finite = |b: &BodyPose| b.x_m.is_finite() && b.y_m.is_finite() && b.heading_rad.is_finite();
    if !bodies.iter().all(finite) {
        return Err(Rejected::NotFinite {
            what: "a body pose",
        });
    }
    Ok(())
}

/// Checks a `wheels` sample and returns the robot's 0-based index.
pub fn validate_wheels(command: &WheelCommand, robots: usize) -> Result<usize, Rejected> {
    let robot = robot_index(command.robot, robots)?;
    let finite = [command.left_rad_s, command.right_rad_s, command.sim_time_s]
        .iter()
        .all(|v| v.is_finite());
    if !finite {
        return Err(Rejected::NotFinite {
            what: "a wheel command",
        });
    }
    Ok(robot)
}

#[cfg(test)]
mod tests {
    use super::super::PathHeader;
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

    fn check(h: PathHeader, c: &[WireCell], newest: Option<u32>) -> Result<ReceivedPath, Rejected> {
        let newest = newest.map(|e| Stamp::new(0, e));
        let g = grid();
        let starts = [g.index(crate::map::Cell::new(1, 1)), 8];
        let ctx = PathContext {
            grid: &g,
            starts: &starts,
            max_path_len: 4,
        };
        validate_path(&h, c, &ctx, newest)
    }

    #[test]
    fn accepts_a_path_with_waits_and_moves() {
        let p = check(header(1, 0, 4), &cells(&[1, 1, 2, 3]), None).unwrap();
        assert_eq!(p.cells, vec![6, 6, 7, 8]);
        assert_eq!(p.robot, 0);
    }

    #[test]
    fn rejects_what_a_broken_sender_could_send() {
        let e = |h, c: &[u16], n| check(h, &cells(c), n).unwrap_err();
        assert_eq!(
            e(header(3, 0, 1), &[1], None),
            Rejected::UnknownRobot {
                robot: 3,
                robots: 2
            }
        );
        assert_eq!(
            e(header(0, 0, 1), &[1], None),
            Rejected::UnknownRobot {
                robot: 0,
                robots: 2
            }
        );
        assert_eq!(
            e(header(1, 0, 2), &[1], None),
            Rejected::LengthMismatch {
                robot: 0,
                header: 2,
                found: 1
            }
        );
        assert_eq!(
            e(header(1, 0, 2), &[1, 3], None),
            Rejected::NotAdjacent { robot: 0, step: 0 }
        );
        assert_eq!(
            e(header(1, 0, 2), &[1, 0], None),
            Rejected::BlockedCell {
                robot: 0,
                step: 1,
                x: 0,
                y: 1
            }
        );
        assert_eq!(
            e(header(1, 0, 5), &[1, 1, 1, 1, 1], None),
            Rejected::PathTooLong {
                robot: 0,
                len: 5,
                limit: 4
            }
        );
        assert_eq!(
            e(header(1, 0, 1), &[2], None),
            Rejected::WrongStart { robot: 0 }
        );
        assert_eq!(
            e(header(1, 2, 1), &[2], Some(3)),
            Rejected::EpochFromThePast {
                robot: 0,
                stamp: Stamp::new(0, 2),
                current: Stamp::new(0, 3)
            }
        );
        assert_eq!(
            e(header(1, 0, 0), &[], None),
            Rejected::EmptyPath { robot: 0 }
        );
        let mut no_path = header(1, 0, 2);
        no_path.flags = PATH_NO_PATH;
        assert_eq!(
            e(no_path, &[1, 1], None),
            Rejected::BadNoPath { robot: 0, len: 2 }
        );
    }

    #[test]
    fn later_epochs_may_start_anywhere() {
        assert!(check(header(1, 1, 1), &cells(&[3]), Some(0)).is_ok());
        let mut later = header(1, 0, 1);
        later.generation = 1;
        assert!(check(later, &cells(&[3]), Some(4)).is_ok());
    }

    #[test]
    fn an_older_generation_is_from_the_past_whatever_its_epoch() {
        let g = grid();
        let starts = [g.index(crate::map::Cell::new(1, 1)), 8];
        let ctx = PathContext {
            grid: &g,
            starts: &starts,
            max_path_len: 4,
        };
        let h = header(1, 5, 1);
        let newest = Some(Stamp::new(1, 0));
        assert!(matches!(
            validate_path(&h, &cells(&[1]), &ctx, newest),
            Err(Rejected::EpochFromThePast { .. })
        ));
        let mut rejoin = header(1, 0, 1);
        rejoin.flags = PATH_REJOIN | PATH_NO_PATH;
        assert_eq!(
            validate_path(&rejoin, &cells(&[1]), &ctx, None),
            Err(Rejected::RejoinWithoutPath { robot: 0 })
        );
    }

    #[test]
    fn status_with_unknown_phase_is_rejected() {
        let s = StatusMessage {
            robot: 1,
            phase: 9,
            cell: WireCell { x: 1, y: 1 },
            ..StatusMessage::default()
        };
        assert_eq!(
            validate_status(&s, &grid(), 1, None),
            Err(Rejected::UnknownPhase { robot: 0, phase: 9 })
        );
        let on_wall = StatusMessage {
            robot: 1,
            ..StatusMessage::default()
        };
        assert_eq!(
            validate_status(&on_wall, &grid(), 1, None),
            Err(Rejected::BadStatusCell {
                robot: 0,
                x: 0,
                y: 0
            })
        );
    }

    #[test]
    fn world_with_nan_pose_is_rejected() {
        let h = WorldHeader {
            robots: 1,
            ..WorldHeader::default()
        };
        let b = [BodyPose {
            x_m: f64::NAN,
            ..BodyPose::default()
        }];
        assert!(validate_world(&h, &b, 1).is_err());
        assert!(validate_world(&h, &[BodyPose::default()], 1).is_ok());
    }
}
