//! Trust with real processes: `fleet-rogue`, a process of the run's user without the run's
//! secret, carries out one attack of its catalogue into a live run, and the run must not
//! notice: 0 collisions, every robot reached by what the bodies show, nobody replanned
//! around, and the rejections logged at a bounded rate. Also: a run name squatted before the
//! run or taken by a live run is refused; a process of another Unix user cannot join.
//!
//! Each test checks the rogue's own account too (how many copied identities, current-epoch
//! messages and rejoin paths it sent), so that an attack that never got its material cannot
//! pass for one that was rejected.

use std::io::BufRead;
use std::process::{Child, Command, Stdio};

mod common;
use common::{
    assert_outcome, detail, planned_paths, published_paths, repo, same_paths, signal, FaultRun,
    Run, CITY, FLEET,
};

const FLEET_ROGUE: &str = env!("CARGO_BIN_EXE_fleet-rogue");

/// A `fleet-rogue` at work on a run.
struct Rogue {
    child: Child,
}

/// The rogue's account of its attack (its last line).
#[derive(Debug, Default)]
struct Account {
    sent: u64,
    copied: u64,
    current: u64,
    rejoins: u64,
}

impl Rogue {
    /// Starts `attack` on `run` (of `config`) for at most `seconds`; it ends by itself when
    /// the run is over.
    fn start(run: &Run, config: &str, attack: &str, seconds: &str) -> Self {
        let child = Command::new(FLEET_ROGUE)
            .args(["--run", &run.name, "--config"])
            .arg(repo(config))
            .args(["--attack", attack, "--seconds", seconds])
            .env("FLEET_RUN_DIR", &run.base)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        Self { child }
    }

    /// Waits for the rogue to end and reads its account.
    fn finish(self) -> Account {
        let out = self.child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "fleet-rogue failed: {stderr}");
        let line = stderr.lines().last().unwrap_or_default();
        let numbers: Vec<u64> = line
            .split(|c: char| !c.is_ascii_digit())
            .filter_map(|w| w.parse().ok())
            .collect();
        let [sent, copied, current, rejoins] = numbers[..] else {
            panic!("no account in `{line}`");
        };
        Account {
            sent,
            copied,
            current,
            rejoins,
        }
    }
}

/// Every robot of `run` reached its goal, none was lost or replanned around, and `fleet up`
/// exited 0; the log names the rejection `expected`.
fn assert_untouched(run: &mut Run, expected: &[&str]) -> serde_json::Value {
    let code = run.wait().code().unwrap_or(-1);
    let summary = run.summary();
    assert_outcome(run, &summary, &[]);
    assert_eq!(code, 0, "log:\n{}", run.log());
    assert_eq!(summary["replans"], 0, "nobody was fooled into a replan");
    let robots = summary["robots"].as_u64().unwrap() as usize;
    for id in 1..=robots {
        assert_eq!(detail(&summary, id, "times_lost"), 0, "robot {id}");
    }
    let log = run.log();
    for what in expected {
        assert!(log.contains(what), "no `{what}` in the log:\n{log}");
    }
    summary
}

/// `attack` on a run of [`CITY`] from the moment a robot moves to the run's end.
fn attack_while_moving(test: &str, attack: &str) -> (Run, Account) {
    let mut run = Run::new(test);
    run.up(CITY, "10", &[], &[]);
    run.wait_until_moving();
    let account = Rogue::start(&run, CITY, attack, "120").finish();
    (run, account)
}

/// `attack` on a run of [`CITY`] (with its trace) from the moment robot 4 has published its
/// path, while robot 5 holds its turn for 2 s, to the run's end.
fn attack_while_planning(test: &str, attack: &str) -> (Run, Account) {
    let mut run = Run::new(test);
    let trace = run.file("run.trace");
    run.up(
        CITY,
        "10",
        &["--trace", trace.to_str().unwrap()],
        &[("FLEET_FAULT_DELAY_PLANNING", "5:2")],
    );
    run.wait_for_robot_event("published", 4);
    let account = Rogue::start(&run, CITY, attack, "120").finish();
    (run, account)
}

fn city_paths() -> Vec<Vec<[u32; 2]>> {
    planned_paths(&[repo(CITY).to_str().unwrap()])
}

#[test]
fn malformed_messages_are_rejected_by_every_receiver() {
    let mut run = Run::new("rogue-malformed");
    run.up("configs/maze1.toml", "4", &[], &[]);
    // Every robot is known to the simulator by then (and drives its own body).
    run.wait_for_event("of every robot planned", |_| {
        run.robots_with("planned").len() == 3
    });
    let rogue = Rogue::start(&run, "configs/maze1.toml", "malformed", "4");
    let account = rogue.finish();
    assert!(account.sent > 100, "{account:?}");
    assert_untouched(
        &mut run,
        &[
            "dropped an invalid message",
            "is not one of the run's robots",
            "off the map or on a wall",
            "jumps between steps",
            "cells but",
            "unknown phase",
            "a world sample from a second world publisher",
        ],
    );
}

/// The first attack: statuses saying "arrived", far along, with each driver's own
/// process id and admission proof copied off the bus. The simulator ended such a run early
/// and `fleet up` said "reached 32/32" with one body on its goal.
#[test]
fn copied_identities_claiming_arrival_fake_no_success() {
    let (mut run, account) = attack_while_moving("rogue-copied", "copied-identity");
    assert!(account.copied > 100, "{account:?}");
    let summary = assert_untouched(&mut run, &["from a process that may not drive it"]);
    assert_eq!(summary["reached"], 32);
}

/// Wheel speeds under each driver's copied identity, full ahead or spinning: they would
/// throw the bodies at walls and at each other.
#[test]
fn forged_wheel_speeds_under_copied_identities_move_no_body() {
    let (mut run, account) = attack_while_moving("rogue-wheels", "forged-wheels");
    assert!(account.copied > 100, "{account:?}");
    assert_untouched(&mut run, &["from a process that may not drive it"]);
}

/// Well-formed paths and "no path" records of the current generation and epoch, for every
/// robot, while robot 5 holds its turn: had the simulator taken a phantom path for robot 5,
/// the robots below would have planned around it and robot 5 driven another.
#[test]
fn phantom_paths_of_the_current_epoch_change_no_plan() {
    let (mut run, account) = attack_while_planning("rogue-phantom", "current-epoch");
    assert!(account.current > 100, "{account:?}");
    assert_untouched(&mut run, &["from a process that does not drive it"]);
    same_paths(&published_paths(&run, 32), &city_paths());
}

/// Paths, reports and world samples of generations and epochs the run cannot have reached,
/// from before the plan to the end: received, they would make every real message "from the
/// past".
#[test]
fn impossible_epochs_lock_no_real_message_out() {
    let (mut run, account) = attack_while_planning("rogue-epochs", "impossible-epochs");
    assert!(account.copied > 10, "{account:?}");
    assert_untouched(
        &mut run,
        &[
            "from a process that does not drive it",
            "a world sample from a second world publisher",
        ],
    );
    same_paths(&published_paths(&run, 32), &city_paths());
}

/// With restarts off, robot 2 is killed while moving, and the rogue claims its body: rejoin
/// paths of the current generation and robot 2's last report under the rogue's name. The
/// body stays frozen; nobody else touches it.
#[test]
fn a_lost_robot_s_body_is_not_handed_to_another_process() {
    let mut run = Run::new("rogue-hijack");
    run.up(CITY, "10", &["--restart", "never"], &[]);
    run.wait_until_moving();
    let rogue = Rogue::start(&run, CITY, "rejoin-hijack", "120");
    signal(run.robot_pid(2), libc::SIGKILL);
    let account = rogue.finish();
    assert!(account.rejoins > 10, "{account:?}");
    let code = run.wait().code().unwrap_or(-1);
    let summary = run.summary();
    assert_outcome(&run, &summary, &[2]);
    assert_eq!(code, 1, "log:\n{}", run.log());
    assert_eq!(detail(&summary, 2, "rejoins"), 0);
    let log = run.log();
    assert!(!log.contains("robot rejoined"), "log:\n{log}");
    assert!(
        log.contains("from a process that does not drive it"),
        "log:\n{log}"
    );
}

/// Every attack at once, as fast as the bus takes them: the run is unaffected and the log
/// stays in proportion (a line a second per sender and kind), not a line a message.
#[test]
fn a_flood_of_every_attack_is_logged_at_a_bounded_rate() {
    let mut run = Run::new("rogue-flood");
    run.up("configs/maze1.toml", "2", &[], &[]);
    run.wait_until_moving();
    let rogue = Rogue::start(&run, "configs/maze1.toml", "flood", "4");
    let account = rogue.finish();
    assert_untouched(&mut run, &["dropped an invalid message"]);
    let lines = run.log().lines().count() as u64;
    assert!(account.sent > 20 * lines, "{account:?}, {lines} log lines");
    assert!(lines < 400, "{lines} log lines:\n{}", run.log());
}

/// A process that holds a run's name before the run (its namespace, a node and a world
/// publisher) makes `fleet up --run NAME` refuse in one line, exit 2; so does a live run of
/// that name, which goes on untouched.
#[test]
fn a_run_name_in_use_is_refused() {
    let squatted = Run::new("squatted");
    let mut rogue = Rogue::start(&squatted, "configs/maze1.toml", "squat", "120");
    let mut said = String::new();
    std::io::BufReader::new(rogue.child.stdout.take().unwrap())
        .read_line(&mut said)
        .unwrap();
    assert!(said.contains("squatting"), "{said}");
    let refused = |run: &Run| {
        let out = Command::new(FLEET)
            .arg("up")
            .arg(repo("configs/maze1.toml"))
            .args(["--run", &run.name])
            .env("FLEET_RUN_DIR", &run.base)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr).to_string();
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
        assert!(stderr.contains("is in use"), "{stderr}");
    };
    refused(&squatted);
    signal(rogue.child.id(), libc::SIGKILL);
    let _ = rogue.child.wait();

    let mut live = Run::new("live-name");
    live.up("configs/maze1.toml", "4", &[], &[]);
    live.wait_for_event("of a robot planned", |e| e["event"] == "planned");
    refused(&live);
    let code = live.wait().code().unwrap_or(-1);
    assert_outcome(&live, &live.summary(), &[]);
    assert_eq!(code, 0, "log:\n{}", live.log());
}

/// DESIGN.md (trust): a run's folder and shared memory are its user's alone. A robot process
/// of another Unix user (`nobody`) that names the run and the robot of a live driver cannot
/// join: it cannot read the run's secret nor open its iceoryx2 files, says so in one line and
/// exits, and the run goes on untouched. Running a process as another user takes root, which
/// CI has; without it there is no second user to try.
#[test]
fn a_process_of_another_user_cannot_join_a_run() {
    use std::os::unix::process::CommandExt;
    if !rustix::process::geteuid().is_root() {
        eprintln!("a_process_of_another_user_cannot_join_a_run: not root, no second user to run");
        return;
    }
    let mut run = Run::new("other-user");
    run.up("configs/maze1.toml", "2", &["--restart", "never"], &[]);
    run.wait_until_moving();
    let out = Command::new(env!("CARGO_BIN_EXE_fleet-robot"))
        .args(["--run", &run.name, "--config"])
        .arg(repo("configs/maze1.toml"))
        .args(["--id", "1"])
        .env("FLEET_RUN_DIR", &run.base)
        .uid(65534)
        .gid(65534)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "it joined: {stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains("Permission denied") || stderr.contains("not this user's"),
        "{stderr}"
    );
    let code = run.wait().code().unwrap_or(-1);
    let summary = run.summary();
    assert_outcome(&run, &summary, &[]);
    assert_eq!(code, 0, "log:\n{}", run.log());
    assert_eq!(detail(&summary, 1, "times_lost"), 0);
}

/// Limits say so: a robot process under a file limit it cannot raise refuses at once, in one
/// line naming the limit and the fix, and so does `fleet up` for a fleet whose simulator
/// would not fit under it.
#[test]
fn a_file_limit_too_low_for_the_run_is_named_with_its_fix() {
    let run = Run::new("file-limit");
    // `ulimit -n` in sh sets the soft and the hard limit: no raising past it.
    let under_limit = |limit: &str, args: &[&str]| {
        let out = Command::new("sh")
            .arg("-c")
            .arg(format!("ulimit -n {limit} && exec \"$0\" \"$@\""))
            .args(args)
            .env("FLEET_RUN_DIR", &run.base)
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).to_string(),
        )
    };
    let robot = env!("CARGO_BIN_EXE_fleet-robot");
    let (code, stderr) = under_limit("40", &[robot, "--run", &run.name, "--id", "1"]);
    assert_eq!(code, Some(1), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains("open files") && stderr.contains("the limit is 40"),
        "{stderr}"
    );
    assert!(stderr.contains("ulimit -n"), "{stderr}");
    let config = repo(CITY);
    let (code, stderr) = under_limit(
        "100",
        &[FLEET, "up", config.to_str().unwrap(), "--run", &run.name],
    );
    assert_eq!(code, Some(1), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains("32 robots need about") && stderr.contains("the limit is 100"),
        "{stderr}"
    );
}

/// Limits say so: /dev/shm filled up while the robots move (in a mount namespace of the
/// test's own, a 16 MB /dev/shm that the run fits in). The robot killed then, and any other
/// whose shared memory can no longer be backed, dies saying which limit (SIGBUS or ENOSPC);
/// the supervisor explains the SIGBUS once; the run ends by itself, without collisions.
/// Mounting takes root, which CI has.
#[test]
fn a_dev_shm_that_fills_up_mid_run_is_named() {
    if !rustix::process::geteuid().is_root() {
        eprintln!("a_dev_shm_that_fills_up_mid_run_is_named: not root, cannot mount a /dev/shm");
        return;
    }
    let mut run = Run::new("shm-full");
    run.up_under(
        &[
            "unshare",
            "-m",
            "sh",
            "-c",
            "mount -t tmpfs -o size=16M tmpfs /dev/shm && exec \"$0\" \"$@\"",
        ],
        CITY,
        "5",
        &[],
        &[],
    );
    run.wait_until_moving();
    let up = run.child.as_ref().unwrap().id().to_string();
    let fill = Command::new("nsenter")
        .args(["-t", &up, "-m", "sh", "-c"])
        .arg("dd if=/dev/zero of=/dev/shm/filler bs=64k 2>/dev/null; df -k /dev/shm")
        .output()
        .unwrap();
    let df = String::from_utf8_lossy(&fill.stdout);
    assert!(df.contains("100%"), "/dev/shm not full: {df}");
    signal(run.robot_pid(2), libc::SIGKILL);
    let code = run.wait().code().unwrap_or(-1);
    let log = run.log();
    assert_ne!(code, 0, "log:\n{log}");
    assert!(
        log.contains("fleet-robot 2: SIGBUS: shared memory could not be backed")
            || log.contains("fleet-robot 2: cannot") && log.contains("/dev/shm is full (ENOSPC"),
        "log:\n{log}"
    );
    let robot_bus_error = log
        .lines()
        .any(|l| l.starts_with("fleet-robot ") && l.contains(": SIGBUS: shared memory"));
    if robot_bus_error {
        assert!(
            log.contains("a robot process died of SIGBUS"),
            "log:\n{log}"
        );
    }
    let summary = run.summary();
    assert_eq!(summary["collisions"], 0, "log:\n{log}");
    assert!(run.wait_for_no_processes(std::time::Duration::from_secs(30)));
}
