//! Wake-up latency of one planning hop between two robot processes: the sender publishes a
//! path and rings the receiver's doorbell; the receiver, asleep in a WaitSet, wakes, drains
//! the path and answers the same way. Half the round trip is one hop.
//!
//!     cargo bench --bench wakeup [-- ROUND_TRIPS]
//!
//! The bench starts a second copy of itself as the other process.

use std::process::Command;
use std::time::{Duration, Instant};

use fleet::bus::{run_loop, Bus, Flow, Ipc, RunNamespace};
use fleet::protocol::{expired_connections, PathHeader, RunShape, WireCell};

const PONG: &str = "--pong";

fn shape() -> RunShape {
    RunShape {
        robots: 2,
        max_path_len: 64,
    }
}

fn header(robot: u32, epoch: u32) -> PathHeader {
    PathHeader {
        robot,
        epoch,
        len: 16,
        ..PathHeader::default()
    }
}

/// The answering side: robot 2.
fn pong(run: &str, trips: usize) {
    let ns = RunNamespace::for_run(run).expect("run name");
    let config = ns.enter().expect("enter the run");
    let bus = Bus::<Ipc>::join(&config, "pong", shape(), expired_connections(true, shape()))
        .expect("join");
    let inlet = bus.path_inlet().expect("inlet");
    let outlet = bus.path_outlet().expect("outlet");
    let mine = bus.doorbell_listener(2).expect("doorbell");
    let bell = bus.doorbell(1).expect("bell").expect("robot 1 listens");
    let cells = [WireCell::default(); 16];
    let mut answered = 0;
    run_loop(&[&mine], None, Duration::from_secs(10), |_| {
        let _ = outlet.update_connections();
        let mut got = 0;
        let _ = inlet.drain(|h, _| {
            if h.robot == 1 {
                got += 1;
            }
        });
        for _ in 0..got {
            let _ = outlet.send_slice_quietly(header(2, answered as u32), &cells);
            let _ = bell.ring();
            answered += 1;
        }
        if answered >= trips {
            Flow::Stop
        } else {
            Flow::Continue
        }
    })
    .expect("pong loop");
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let trips: usize = args
        .iter()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(20_000);
    if let Some(i) = args.iter().position(|a| a == PONG) {
        pong(&args[i + 1], trips + 10);
        return;
    }
    let run = format!("wakeup-{}", std::process::id());
    let ns = RunNamespace::for_run(&run).expect("run name");
    let config = ns.enter().expect("enter the run");
    let bus = Bus::<Ipc>::join(&config, "ping", shape(), expired_connections(true, shape()))
        .expect("join");
    let inlet = bus.path_inlet().expect("inlet");
    let outlet = bus.path_outlet().expect("outlet");
    let mine = bus.doorbell_listener(1).expect("doorbell");
    let mut child = Command::new(std::env::current_exe().expect("exe"))
        .arg(PONG)
        .arg(&run)
        .arg(trips.to_string())
        .spawn()
        .expect("start the other process");
    // The child creates its doorbell once it runs.
    let bell = loop {
        if let Some(bell) = bus.doorbell(2).expect("bell") {
            break bell;
        }
        std::thread::sleep(std::time::Duration::from_millis(1));
    };
    let cells = [WireCell::default(); 16];
    let mut samples: Vec<Duration> = Vec::with_capacity(trips);
    let mut sent_at = Instant::now();
    let mut sent = 0u32;
    let mut warm = 10;
    let mut last_send = Instant::now() - Duration::from_secs(1);
    run_loop(&[&mine], None, Duration::from_millis(50), |_| {
        let _ = outlet.update_connections();
        let mut got = 0;
        let _ = inlet.drain(|h, _| {
            if h.robot == 2 {
                got += 1;
            }
        });
        if got > 0 {
            if warm > 0 {
                warm -= 1;
            } else {
                samples.push(sent_at.elapsed());
            }
        } else if sent > 0 && last_send.elapsed() < Duration::from_millis(200) {
            // Not answered yet. Only the first samples can be lost (sent before the other
            // side subscribed); those are sent again after 200 ms.
            return Flow::Continue;
        }
        if samples.len() >= trips {
            return Flow::Stop;
        }
        sent_at = Instant::now();
        last_send = sent_at;
        let _ = outlet.send_slice_quietly(header(1, sent), &cells);
        let _ = bell.ring();
        sent += 1;
        Flow::Continue
    })
    .expect("ping loop");
    let _ = child.kill();
    let _ = child.wait();
    ns.remove();
    samples.sort_unstable();
    let at = |q: f64| samples[((samples.len() - 1) as f64 * q) as usize].as_secs_f64() * 1e6;
    println!(
        "wakeup: {} round trips between two processes, each a path sample + doorbell and a \
         WaitSet wake-up each way",
        samples.len()
    );
    println!(
        "round trip  median {:.1} us  p90 {:.1} us  p99 {:.1} us",
        at(0.5),
        at(0.9),
        at(0.99)
    );
    println!(
        "one hop     median {:.1} us  p99 {:.1} us",
        at(0.5) / 2.0,
        at(0.99) / 2.0
    );
}
