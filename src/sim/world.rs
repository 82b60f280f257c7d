//! The world: robot bodies driven by wheel commands, scripted obstacles, walls, contacts,
//! clearance and the watchdog, advanced by the caller's clock.

use std::collections::HashSet;

use crate::control::{DiffDrive, Pose, WheelSpeeds};
use crate::map::{Grid, Scenario};

use super::collision::wall_contact;
use super::events::{BodyId, SimEvent, SimEventKind};
use super::obstacle::ObstacleTrack;
use super::SimError;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimSettings {
    /// A robot whose last wheel command is older than this (sim seconds) is stopped, as a
    /// real motor controller stops when its host goes quiet. Ten control periods at 20 Hz.
    pub watchdog_timeout_s: f64,
    /// [`World::step`] splits longer steps into sub-steps of at most this, so contacts and
    /// the minimum clearance are sampled every 2 cm at 2 m/s whatever tick the caller uses.
    pub max_substep_s: f64,
}

impl Default for SimSettings {
    fn default() -> Self {
        Self {
            watchdog_timeout_s: 0.5,
            max_substep_s: 0.01,
        }
    }
}

/// A body slower than this fraction of its top speed and top turn rate stands still
/// ([`World::is_at_rest`]): the tracker holding a body on its cell commands no more.
pub const AT_REST_FRACTION: f64 = 0.05;

#[derive(Debug, Clone)]
struct RobotBody {
    /// The wheel speeds in force (after the motor limit and the watchdog).
    wheels: WheelSpeeds,
    /// Sim time the last accepted command was computed for.
    last_command_s: Option<f64>,
    stopped_by_watchdog: bool,
    /// Declared lost: stopped where it stands, deaf to wheel commands until released.
    frozen: bool,
}

/// Who is touching whom (or what); the smaller body first, so each contact has one key.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum ContactKey {
    Bodies(BodyId, BodyId),
    /// Any wall or the map edge: a body sliding along a wall from one cell to the next is
    /// one contact, not one per cell.
    Wall(BodyId),
}

/// The simulated world of one run. Every body is a disc of the scenario's body radius:
/// robots at their start cell centres heading 0 (+x), obstacles on their scripted cells.
#[derive(Debug, Clone)]
pub struct World {
    grid: Grid,
    cell_m: f64,
    step_s: f64,
    radius_m: f64,
    drive: DiffDrive,
    settings: SimSettings,
    robot_poses: Vec<Pose>,
    robots: Vec<RobotBody>,
    obstacle_poses: Vec<Pose>,
    obstacles: Vec<ObstacleTrack>,
    time_s: f64,
    tick: u64,
    contacts: HashSet<ContactKey>,
    min_clearance_m: f64,
    collision_events: Vec<SimEvent>,
    /// Events raised between steps (watchdog releases by a command); `step` returns them.
    pending: Vec<SimEvent>,
}

impl World {
    pub fn new(scenario: &Scenario, settings: SimSettings) -> Result<Self, SimError> {
        for (name, value) in [
            ("watchdog_timeout_s", settings.watchdog_timeout_s),
            ("max_substep_s", settings.max_substep_s),
            ("cell_m", scenario.cell_m),
            ("step_s", scenario.step_s),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(SimError::BadSetting { name, value });
            }
        }
        scenario
            .body
            .check(scenario.cell_m)
            .map_err(|source| SimError::BadBody { source })?;
        let robot_poses = scenario
            .robots
            .iter()
            .map(|r| Pose::at_cell(r.start, scenario.cell_m))
            .collect();
        let robots = vec![
            RobotBody {
                wheels: WheelSpeeds::STOP,
                last_command_s: None,
                stopped_by_watchdog: false,
                frozen: false,
            };
            scenario.robots.len()
        ];
        let obstacles: Vec<ObstacleTrack> = scenario
            .obstacles
            .iter()
            .filter_map(ObstacleTrack::new)
            .collect();
        let mut world = Self {
            grid: scenario.grid.clone(),
            cell_m: scenario.cell_m,
            step_s: scenario.step_s,
            radius_m: scenario.body.radius_m,
            drive: DiffDrive::from(&scenario.body),
            settings,
            robot_poses,
            robots,
            obstacle_poses: Vec::new(),
            obstacles,
            time_s: 0.0,
            tick: 0,
            contacts: HashSet::new(),
            min_clearance_m: f64::INFINITY,
            collision_events: Vec::new(),
            pending: Vec::new(),
        };
        world.place_obstacles();
        // Contacts present from the start (a robot placed on an obstacle's cell) are
        // reported by the first step.
        let contacts = world.detect();
        world.pending.extend(contacts);
        Ok(world)
    }

    pub fn settings(&self) -> &SimSettings {
        &self.settings
    }

    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    pub fn cell_m(&self) -> f64 {
        self.cell_m
    }

    pub fn radius_m(&self) -> f64 {
        self.radius_m
    }

    /// Sim seconds since the start of the run.
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// How many times [`World::step`] has advanced the world.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// Every robot's pose, by robot index (id − 1).
    pub fn poses(&self) -> &[Pose] {
        &self.robot_poses
    }

    /// Every scripted obstacle's pose, in scenario order.
    pub fn obstacle_poses(&self) -> &[Pose] {
        &self.obstacle_poses
    }

    /// The wheel speeds in force for a robot (zero while the watchdog holds it).
    pub fn wheels(&self, robot: usize) -> Option<WheelSpeeds> {
        self.robots.get(robot).map(|r| r.wheels)
    }

    /// Whether a robot's body stands still: the wheels in force move it at most
    /// [`AT_REST_FRACTION`] of the top speed and turn it at most that fraction of the top
    /// turn rate. Part of what "reached" means: a body passing over its goal has not reached it.
    pub fn is_at_rest(&self, robot: usize) -> bool {
        self.robots.get(robot).is_some_and(|body| {
            let (v_m_s, omega_rad_s) = self.drive.body_velocity(body.wheels);
            v_m_s.abs() <= AT_REST_FRACTION * self.drive.top_speed_m_s()
                && omega_rad_s.abs() <= AT_REST_FRACTION * self.drive.top_turn_rate_rad_s()
        })
    }

    /// True while the watchdog holds the robot stopped.
    pub fn is_stopped_by_watchdog(&self, robot: usize) -> bool {
        self.robots
            .get(robot)
            .is_some_and(|r| r.stopped_by_watchdog)
    }

    /// The smallest surface-to-surface distance between any two bodies (robots and
    /// obstacles) at any sub-step so far; negative while they overlapped; infinite with
    /// fewer than two bodies.
    pub fn min_clearance_m(&self) -> f64 {
        self.min_clearance_m
    }

    /// How many contacts have begun so far (body–body and body–wall).
    pub fn collisions(&self) -> usize {
        self.collision_events.len()
    }

    /// Every contact onset so far, in order.
    pub fn collision_events(&self) -> &[SimEvent] {
        &self.collision_events
    }

    /// Sets a robot's wheel speeds from a command computed for sim time `sim_time_s`.
    /// Each wheel is cut to the motor limit on its own. Returns `Ok(false)` when the
    /// command was ignored: older than one already applied (messages can overtake each
    /// other), or already older than the watchdog timeout (a robot that lags that far
    /// must not drive on stale decisions). A command for a robot the watchdog stopped
    /// releases it.
    pub fn set_wheels(
        &mut self,
        robot: usize,
        wheels: WheelSpeeds,
        sim_time_s: f64,
    ) -> Result<bool, SimError> {
        let count = self.robots.len();
        let body = self
            .robots
            .get_mut(robot)
            .ok_or(SimError::UnknownRobot { robot, count })?;
        if !wheels.is_finite() {
            return Err(SimError::BadWheels {
                robot,
                left_rad_s: wheels.left_rad_s,
                right_rad_s: wheels.right_rad_s,
            });
        }
        if !sim_time_s.is_finite() {
            return Err(SimError::BadCommandTime {
                robot,
                time_s: sim_time_s,
            });
        }
        if body.frozen {
            return Ok(false);
        }
        // A command cannot claim to be from the future and so extend its own lease.
        let command_s = sim_time_s.min(self.time_s);
        let outdated = body.last_command_s.is_some_and(|last| command_s < last);
        if outdated || self.time_s - command_s > self.settings.watchdog_timeout_s {
            return Ok(false);
        }
        body.last_command_s = Some(command_s);
        body.wheels = self.drive.saturate(wheels);
        if body.stopped_by_watchdog {
            body.stopped_by_watchdog = false;
            self.pending.push(SimEvent {
                time_s: self.time_s,
                kind: SimEventKind::WatchdogRelease { robot },
            });
        }
        Ok(true)
    }

    /// Stops a robot's body at once and makes it deaf to wheel commands (its process was
    /// declared lost): it stays exactly where it is until [`World::release`].
    pub fn freeze(&mut self, robot: usize) {
        if let Some(body) = self.robots.get_mut(robot) {
            body.frozen = true;
            body.wheels = WheelSpeeds::STOP;
        }
    }

    /// Lets a frozen body obey wheel commands again (a process rejoined for it).
    pub fn release(&mut self, robot: usize) {
        if let Some(body) = self.robots.get_mut(robot) {
            body.frozen = false;
            body.last_command_s = None;
        }
    }

    /// Stops a robot's wheels now, as the watchdog would, without making it deaf: its next
    /// command drives it again. For a robot that missed a control cycle.
    pub fn stop(&mut self, robot: usize) {
        if let Some(body) = self.robots.get_mut(robot) {
            body.wheels = WheelSpeeds::STOP;
        }
    }

    pub fn is_frozen(&self, robot: usize) -> bool {
        self.robots.get(robot).is_some_and(|b| b.frozen)
    }

    /// Advances the world by `dt_s` sim seconds (in sub-steps of at most
    /// `max_substep_s`) and returns what happened, in time order: watchdog stops and
    /// releases and the onset of each contact. A `dt_s` that is not positive and finite
    /// changes nothing and returns only pending events.
    pub fn step(&mut self, dt_s: f64) -> Vec<SimEvent> {
        let mut events = std::mem::take(&mut self.pending);
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return events;
        }
        self.watchdog(&mut events);
        let substeps = (dt_s / self.settings.max_substep_s).ceil().max(1.0) as u64;
        let h_s = dt_s / substeps as f64;
        let start_s = self.time_s;
        for i in 1..=substeps {
            for (pose, body) in self.robot_poses.iter_mut().zip(&self.robots) {
                *pose = self.drive.integrate(*pose, body.wheels, h_s);
            }
            self.time_s = start_s + h_s * i as f64;
            self.place_obstacles();
            events.extend(self.detect());
        }
        self.time_s = start_s + dt_s;
        self.tick += 1;
        events
    }

    fn watchdog(&mut self, events: &mut Vec<SimEvent>) {
        for (robot, body) in self.robots.iter_mut().enumerate() {
            let stale = body
                .last_command_s
                .is_some_and(|last| self.time_s - last > self.settings.watchdog_timeout_s);
            if stale && !body.stopped_by_watchdog {
                body.stopped_by_watchdog = true;
                body.wheels = WheelSpeeds::STOP;
                events.push(SimEvent {
                    time_s: self.time_s,
                    kind: SimEventKind::WatchdogStop { robot },
                });
            }
        }
    }

    fn place_obstacles(&mut self) {
        self.obstacle_poses = self
            .obstacles
            .iter()
            .map(|o| o.pose_at(self.time_s, self.step_s, self.cell_m))
            .collect();
    }

    /// Updates the clearance and the set of current contacts; returns the contacts that
    /// began now (and records them).
    fn detect(&mut self) -> Vec<SimEvent> {
        let bodies: Vec<(BodyId, Pose)> = self
            .robot_poses
            .iter()
            .enumerate()
            .map(|(i, p)| (BodyId::Robot(i), *p))
            .chain(
                self.obstacle_poses
                    .iter()
                    .enumerate()
                    .map(|(i, p)| (BodyId::Obstacle(i), *p)),
            )
            .collect();
        let mut now: HashSet<ContactKey> = HashSet::new();
        let mut onsets = Vec::new();
        let reach_m = 2.0 * self.radius_m;
        // Sweep and prune along x: only pairs closer in x than both the contact distance and
        // the closest approach so far (which only shrinks) can touch or lower it, so after
        // the first tick each body meets only its few neighbours, where every pair was
        // 500,000 distances a tick at 1000 robots (a fifth of the simulator's time).
        let mut order: Vec<usize> = (0..bodies.len()).collect();
        order.sort_unstable_by(|&i, &j| bodies[i].1.x_m().total_cmp(&bodies[j].1.x_m()));
        let mut closest_m = self.min_clearance_m + reach_m;
        for (k, &i) in order.iter().enumerate() {
            let (a, pa) = bodies[i];
            for &j in &order[k + 1..] {
                let (b, pb) = bodies[j];
                if pb.x_m() - pa.x_m() >= closest_m.max(reach_m) {
                    break;
                }
                let centres_m = pa.distance_m(pb.position_m());
                closest_m = closest_m.min(centres_m);
                if centres_m < reach_m {
                    // Named in body order, as a contact is the same pair every tick.
                    let (first, second) = if i < j { (a, b) } else { (b, a) };
                    let key = ContactKey::Bodies(first, second);
                    now.insert(key);
                    if !self.contacts.contains(&key) {
                        onsets.push(SimEventKind::BodiesCollided {
                            first,
                            second,
                            point_m: nalgebra::center(&pa.position_m(), &pb.position_m()),
                        });
                    }
                }
            }
        }
        self.min_clearance_m = closest_m - reach_m;
        for &(a, pa) in &bodies {
            if let Some((contact, point_m)) =
                wall_contact(&self.grid, pa.position_m(), self.radius_m, self.cell_m)
            {
                let key = ContactKey::Wall(a);
                now.insert(key);
                if !self.contacts.contains(&key) {
                    onsets.push(SimEventKind::HitWall {
                        body: a,
                        contact,
                        point_m,
                    });
                }
            }
        }
        self.contacts = now;
        let events: Vec<SimEvent> = onsets
            .into_iter()
            .map(|kind| SimEvent {
                time_s: self.time_s,
                kind,
            })
            .collect();
        self.collision_events.extend(events.iter().copied());
        events
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use nalgebra::Point2;

    use super::*;
    use crate::map::{parse_scenario, Cell};
    use crate::sim::Contact;

    /// A corridor of five free cells, (1, 1) to (5, 1), with robots at the given columns.
    fn corridor(starts: &[u32], extra: &str) -> Scenario {
        let mut text = String::from("[map]\nrows = \"\"\"\n#######\n#.....#\n#######\n\"\"\"\n");
        for (i, x) in starts.iter().enumerate() {
            text.push_str(&format!(
                "[[robots]]\nstart = [{x}, 1]\ngoal = [{}, 1]\n",
                i + 1
            ));
        }
        text.push_str(extra);
        parse_scenario(&text, "corridor.toml", Path::new(".")).unwrap()
    }

    fn world(scenario: &Scenario) -> World {
        World::new(scenario, SimSettings::default()).unwrap()
    }

    /// Wheel speeds for a straight drive at `v_m_s` (negative backs up).
    fn straight(v_m_s: f64) -> WheelSpeeds {
        DiffDrive::from(&crate::control::BodyParams::default()).wheels_for(v_m_s, 0.0)
    }

    /// Runs `seconds` in 0.05 s ticks, commanding each robot its wheels every tick.
    fn run(w: &mut World, wheels: &[WheelSpeeds], seconds: f64) -> Vec<SimEvent> {
        let mut events = Vec::new();
        for _ in 0..(seconds / 0.05).round() as usize {
            for (robot, wh) in wheels.iter().enumerate() {
                w.set_wheels(robot, *wh, w.time_s()).unwrap();
            }
            events.extend(w.step(0.05));
        }
        events
    }

    #[test]
    fn starts_on_cell_centres_heading_plus_x() {
        let w = world(&corridor(&[1, 4], ""));
        assert_eq!(
            w.poses(),
            &[Pose::new(1.5, 1.5, 0.0), Pose::new(4.5, 1.5, 0.0)]
        );
        assert_eq!((w.time_s(), w.tick(), w.collisions()), (0.0, 0, 0));
        assert!((w.min_clearance_m() - (3.0 - 0.6)).abs() < 1e-12);
    }

    #[test]
    fn a_body_is_at_rest_only_while_its_wheels_barely_turn() {
        let mut w = world(&corridor(&[1, 4], ""));
        assert!(w.is_at_rest(0), "a body that was never driven");
        let drive = DiffDrive::from(&crate::control::BodyParams::default());
        let top = drive.top_speed_m_s();
        run(&mut w, &[straight(0.5 * top), straight(0.01 * top)], 0.1);
        assert!(!w.is_at_rest(0), "driving at half speed");
        assert!(w.is_at_rest(1), "creeping at 1 % of the top speed");
        let spin = drive.wheels_for(0.0, 0.5 * drive.top_turn_rate_rad_s());
        run(&mut w, &[spin, WheelSpeeds::STOP], 0.1);
        assert!(!w.is_at_rest(0), "turning in place");
        assert!(!w.is_at_rest(7), "no such robot");
    }

    #[test]
    fn two_bodies_driven_into_each_other_collide_exactly_once() {
        let mut w = world(&corridor(&[1, 5], ""));
        let wheels = [straight(1.0), straight(-1.0)];
        // They close at 2 m/s from 4 m apart: contact from 1.7 s to 2.3 s (they pass
        // through each other: the world is kinematic), then apart again.
        let events = run(&mut w, &wheels, 2.5);
        let collisions: Vec<_> = events.iter().filter(|e| e.is_collision()).collect();
        assert_eq!(collisions.len(), 1, "{events:?}");
        assert_eq!(w.collisions(), 1);
        let SimEventKind::BodiesCollided {
            first,
            second,
            point_m,
        } = collisions[0].kind
        else {
            panic!("{:?}", collisions[0]);
        };
        assert_eq!((first, second), (BodyId::Robot(0), BodyId::Robot(1)));
        assert!((point_m.x - 3.5).abs() < 0.02 && (point_m.y - 1.5).abs() < 1e-9);
        assert!((collisions[0].time_s - 1.7).abs() < 0.011);
        assert!(w.min_clearance_m() < -0.5, "they fully overlapped");
        let trace = collisions[0].to_trace_event();
        assert_eq!((trace.kind.as_str(), trace.robot), ("collision", Some(1)));
    }

    #[test]
    fn a_body_driven_into_a_wall_collides_once() {
        let mut w = world(&corridor(&[1], ""));
        // Backing up from x = 1.5: the disc reaches the wall at x = 1.3 after 0.2 s.
        let events = run(&mut w, &[straight(-1.0)], 0.6);
        assert_eq!(events.len(), 1, "{events:?}");
        assert!(matches!(
            events[0].kind,
            SimEventKind::HitWall {
                body: BodyId::Robot(0),
                contact: Contact::Wall(Cell { x: 0, y: 1 }),
                ..
            }
        ));
        assert!((events[0].time_s - 0.2).abs() < 0.011);
    }

    #[test]
    fn leaving_the_map_is_a_collision() {
        let scenario = parse_scenario(
            "[map]\nrows = \"...\"\n[[robots]]\nstart = [1, 0]\ngoal = [2, 0]\n",
            "open.toml",
            Path::new("."),
        )
        .unwrap();
        let mut w = world(&scenario);
        // Turn to face up (−y), then drive off the top edge.
        w.robot_poses[0] = Pose::new(1.5, 0.5, -std::f64::consts::FRAC_PI_2);
        let events = run(&mut w, &[straight(1.0)], 0.5);
        assert!(matches!(
            events[..],
            [SimEvent {
                kind: SimEventKind::HitWall {
                    contact: Contact::MapEdge,
                    ..
                },
                ..
            }]
        ));
    }

    #[test]
    fn a_body_whose_commands_stop_is_stopped_after_the_timeout_and_released_later() {
        let mut w = world(&corridor(&[1], ""));
        w.set_wheels(0, straight(1.0), 0.0).unwrap();
        let mut events = Vec::new();
        for _ in 0..20 {
            events.extend(w.step(0.05));
        }
        assert_eq!(
            events,
            vec![SimEvent {
                time_s: events[0].time_s,
                kind: SimEventKind::WatchdogStop { robot: 0 }
            }]
        );
        // Stopped at the first tick that began more than 0.5 s after the command.
        assert!((events[0].time_s - 0.55).abs() < 1e-9);
        assert!(w.is_stopped_by_watchdog(0));
        let stopped_x = w.poses()[0].x_m();
        assert!((stopped_x - 2.05).abs() < 1e-9, "{stopped_x}");
        assert_eq!(w.wheels(0), Some(WheelSpeeds::STOP));

        // A stale command does not release it; a fresh one does.
        assert!(!w.set_wheels(0, straight(1.0), 0.2).unwrap());
        assert!(w.set_wheels(0, straight(0.5), w.time_s()).unwrap());
        let events = w.step(0.1);
        assert_eq!(events[0].kind, SimEventKind::WatchdogRelease { robot: 0 });
        assert!((w.poses()[0].x_m() - (stopped_x + 0.05)).abs() < 1e-9);
    }

    #[test]
    fn bad_commands_are_errors_and_older_ones_are_ignored() {
        let mut w = world(&corridor(&[1], ""));
        assert!(matches!(
            w.set_wheels(3, WheelSpeeds::STOP, 0.0),
            Err(SimError::UnknownRobot { robot: 3, count: 1 })
        ));
        assert!(matches!(
            w.set_wheels(0, WheelSpeeds::new(f64::NAN, 0.0), 0.0),
            Err(SimError::BadWheels { robot: 0, .. })
        ));
        assert!(w
            .set_wheels(0, WheelSpeeds::new(f64::INFINITY, 0.0), 0.0)
            .is_err());
        w.step(0.3);
        assert!(w.set_wheels(0, straight(1.0), 0.3).unwrap());
        assert!(!w.set_wheels(0, straight(-1.0), 0.25).unwrap(), "overtaken");
        assert_eq!(w.wheels(0), Some(straight(1.0)));
        // The motor limit cuts each wheel.
        w.set_wheels(0, WheelSpeeds::new(100.0, -100.0), 0.3)
            .unwrap();
        assert_eq!(w.wheels(0), Some(WheelSpeeds::new(40.0, -40.0)));
        // A bad step changes nothing.
        assert!(w.step(f64::NAN).is_empty());
        assert_eq!((w.time_s(), w.tick()), (0.3, 1));
    }

    #[test]
    fn clearance_is_surface_to_surface_and_remembers_the_minimum() {
        let mut w = world(&corridor(&[1, 3], ""));
        run(&mut w, &[straight(1.0), WheelSpeeds::STOP], 0.5);
        // Centres 2 m apart, then 1.5 m: clearance 1.5 − 2·0.3.
        assert!((w.min_clearance_m() - 0.9).abs() < 1e-9);
        run(&mut w, &[straight(-1.0), WheelSpeeds::STOP], 0.5);
        assert!(
            (w.min_clearance_m() - 0.9).abs() < 1e-9,
            "the minimum stays"
        );
        assert_eq!(w.collisions(), 0);
    }

    #[test]
    fn obstacles_move_between_cell_centres_and_collide_with_robots() {
        // The obstacle waits on (3, 1) until step 1, moves to (2, 1) during step 1 → 2,
        // onto the robot standing on (1, 1)? No: it stops one cell short, at (2, 1).
        let scenario = corridor(&[1], "[[obstacles]]\nwaypoints = [[3, 1, 1], [2, 1, 2]]\n");
        let mut w = world(&scenario);
        assert_eq!(w.obstacle_poses()[0].position_m(), Point2::new(3.5, 1.5));
        let events = run(&mut w, &[WheelSpeeds::STOP], 1.5);
        assert!(events.is_empty(), "{events:?}");
        let mid = w.obstacle_poses()[0];
        assert!((mid.x_m() - 3.0).abs() < 1e-9 && mid.y_m() == 1.5);
        assert!((mid.heading_rad() - std::f64::consts::PI).abs() < 1e-9);
        run(&mut w, &[WheelSpeeds::STOP], 1.0);
        assert_eq!(w.obstacle_poses()[0].position_m(), Point2::new(2.5, 1.5));
        assert!((w.min_clearance_m() - 0.4).abs() < 1e-9);
        // Now the robot drives into it.
        let events = run(&mut w, &[straight(1.0)], 0.5);
        assert!(matches!(
            events[..],
            [SimEvent {
                kind: SimEventKind::BodiesCollided {
                    first: BodyId::Robot(0),
                    second: BodyId::Obstacle(0),
                    ..
                },
                ..
            }]
        ));
    }

    #[test]
    fn a_robot_that_starts_on_an_obstacle_is_reported_by_the_first_step() {
        let scenario = corridor(&[1], "[[obstacles]]\nwaypoints = [[1, 1, 0], [2, 1, 1]]\n");
        let mut w = world(&scenario);
        let events = w.step(0.01);
        assert_eq!(events.len(), 1);
        assert_eq!(events[0].time_s, 0.0);
        assert_eq!(w.collisions(), 1);
    }
}
