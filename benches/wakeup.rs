//! What one hop of the planning chain costs in transport, planning aside: a robot process
//! sends its report (as it does after its path) and sleeps; the simulator process, asleep in a
//! WaitSet, wakes, takes the report in, writes a schedule sample and rings the robot's
//! doorbell; the robot wakes and reads the schedule. One round trip is one hop: the robot
//! whose turn comes next is woken the same way.
//!
//!     cargo bench --bench wakeup [-- ROUND_TRIPS]
//!
//! The bench starts a second copy of itself as the simulator's side.

use std::process::Command;
use std::time::{Duration, Instant};

use fleet::bus::{run_loop, Bus, Flow, Ipc, Loaned, Role, RunNamespace};
use fleet::map::Grid;
use fleet::protocol::{RobotReport, RunShape, ScheduleLayout};

const HUB: &str = "--hub";

fn grid() -> Grid {
    Grid::from_free(32, 32, vec![true; 1024])
}

fn shape() -> RunShape {
    RunShape::new(2, &grid())
}

/// The simulator's side: every report is answered with a schedule sample and a ring.
fn hub(run: &str, trips: usize) {
    let ns = RunNamespace::for_run(run, None).expect("run name");
    let config = ns.enter().expect("enter the run");
    let bus = Bus::<Ipc>::join(&config, "hub", shape(), Role::Hub).expect("join");
    let reports = bus.report_inlet().expect("reports");
    let schedule = bus.schedule_outlet().expect("schedule");
    let layout = ScheduleLayout::initial(1024, 2, 32);
    let bell = loop {
        if let Some(bell) = bus.bell(1).expect("bell") {
            break bell;
        }
        std::thread::sleep(Duration::from_millis(1));
    };
    let mut answered = 0;
    run_loop(&[reports.listener()], None, Duration::from_secs(10), |_| {
        let _ = schedule.update_connections();
        let mut got = 0;
        let _ = reports.drain(|_, _| got += 1);
        for _ in 0..got {
            let sent = schedule.publish(layout.blocks(), |header, _| {
                layout.describe(header);
                header.seq = answered as u32;
                true
            });
            if sent.is_ok_and(|s| s == Loaned::Sent) {
                let _ = bell.ring();
            }
            answered += 1;
        }
        if answered >= trips {
            Flow::Stop
        } else {
            Flow::Continue
        }
    })
    .expect("hub loop");
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let trips: usize = args
        .iter()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(20_000);
    if let Some(i) = args.iter().position(|a| a == HUB) {
        hub(&args[i + 1], trips + 10);
        return;
    }
    let run = format!("wakeup-{}", std::process::id());
    let ns = RunNamespace::for_run(&run, None).expect("run name");
    let config = ns.enter().expect("enter the run");
    let bus = Bus::<Ipc>::join(&config, "robot-1", shape(), Role::Robot).expect("join");
    let doorbell = bus.doorbell(1).expect("doorbell");
    let schedule = bus.schedule_reader().expect("schedule");
    let reports = bus.report_outlet().expect("reports");
    let mut child = Command::new(std::env::current_exe().expect("exe"))
        .arg(HUB)
        .arg(&run)
        .arg(trips.to_string())
        .spawn()
        .expect("start the other process");
    let mut samples: Vec<Duration> = Vec::with_capacity(trips);
    let mut sent_at = Instant::now();
    let mut warm = 10;
    let mut last_send: Option<Instant> = None;
    run_loop(
        &[doorbell.listener()],
        None,
        Duration::from_millis(50),
        |wake| {
            let _ = reports.update_connections();
            let mut got = 0;
            let _ = schedule.drain(|_, _, _| got += 1);
            if wake.fired(0) && got > 0 {
                if warm > 0 {
                    warm -= 1;
                } else {
                    samples.push(sent_at.elapsed());
                }
            } else if last_send.is_some_and(|t| t.elapsed() < Duration::from_millis(200)) {
                // Not answered yet. Only the first reports can be lost (sent before the other
                // side subscribed); those are sent again after 200 ms.
                return Flow::Continue;
            }
            if samples.len() >= trips {
                return Flow::Stop;
            }
            sent_at = Instant::now();
            last_send = Some(sent_at);
            let _ = reports.send(RobotReport {
                robot: 1,
                ..RobotReport::default()
            });
            Flow::Continue
        },
    )
    .expect("robot loop");
    let _ = child.kill();
    let _ = child.wait();
    ns.remove();
    samples.sort_unstable();
    let at = |q: f64| samples[((samples.len() - 1) as f64 * q) as usize].as_secs_f64() * 1e6;
    println!(
        "wakeup: {} hops of the planning chain's transport between two processes: a report \
         and a wake-up to the simulator, a schedule sample and a doorbell back",
        samples.len()
    );
    println!(
        "one hop  median {:.1} us  p90 {:.1} us  p99 {:.1} us",
        at(0.5),
        at(0.9),
        at(0.99)
    );
}
