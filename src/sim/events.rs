//! What the world reports while it steps.

use nalgebra::Point2;

use crate::trace::TraceEvent;

use super::collision::Contact;

/// A body of the world. Indices are 0-based: a robot's index is its scenario id − 1, an
/// obstacle's is its position in the scenario's `[[obstacles]]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum BodyId {
    Robot(usize),
    Obstacle(usize),
}

impl BodyId {
    /// The robot's 1-based id, `None` for an obstacle.
    pub fn robot_id(self) -> Option<usize> {
        match self {
            BodyId::Robot(index) => Some(index + 1),
            BodyId::Obstacle(_) => None,
        }
    }
}

impl std::fmt::Display for BodyId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BodyId::Robot(index) => write!(f, "robot {}", index + 1),
            BodyId::Obstacle(index) => write!(f, "obstacle {}", index + 1),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SimEventKind {
    /// Two bodies came closer than the sum of their radii.
    BodiesCollided {
        first: BodyId,
        second: BodyId,
        /// Midway between the two centres.
        point_m: Point2<f64>,
    },
    /// A body overlapped a wall cell or the map's edge.
    HitWall {
        body: BodyId,
        contact: Contact,
        /// The wall's point closest to the body's centre.
        point_m: Point2<f64>,
    },
    /// The robot's last wheel command grew older than the watchdog timeout: its wheels
    /// were stopped.
    WatchdogStop { robot: usize },
    /// A fresh command arrived for a robot the watchdog had stopped.
    WatchdogRelease { robot: usize },
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimEvent {
    pub time_s: f64,
    pub kind: SimEventKind,
}

impl SimEvent {
    pub fn is_collision(&self) -> bool {
        matches!(
            self.kind,
            SimEventKind::BodiesCollided { .. } | SimEventKind::HitWall { .. }
        )
    }

    /// The event as the trace records it (kinds "collision", "watchdog-stop",
    /// "watchdog-release"; robot ids 1-based).
    pub fn to_trace_event(&self) -> TraceEvent {
        let at = |p: Point2<f64>| format!("({:.3}, {:.3}) m", p.x, p.y);
        let (robot, kind, detail) = match self.kind {
            SimEventKind::BodiesCollided {
                first,
                second,
                point_m,
            } => (
                first.robot_id().or(second.robot_id()),
                "collision",
                format!("{first} and {second} collided at {}", at(point_m)),
            ),
            SimEventKind::HitWall {
                body,
                contact,
                point_m,
            } => {
                let what = match contact {
                    Contact::Wall(cell) => format!("the wall cell {cell}"),
                    Contact::MapEdge => "the edge of the map".to_string(),
                };
                (
                    body.robot_id(),
                    "collision",
                    format!("{body} hit {what} at {}", at(point_m)),
                )
            }
            SimEventKind::WatchdogStop { robot } => (
                Some(robot + 1),
                "watchdog-stop",
                format!("robot {}'s wheel commands stopped arriving", robot + 1),
            ),
            SimEventKind::WatchdogRelease { robot } => (
                Some(robot + 1),
                "watchdog-release",
                format!("robot {}'s wheel commands resumed", robot + 1),
            ),
        };
        TraceEvent {
            t_s: self.time_s,
            robot,
            kind: kind.to_string(),
            detail,
        }
    }
}
