//! Faults with real processes: robots killed (SIGKILL) while planning and while moving, two at
//! once, the same one twice, with and without restarts; robots paused (SIGSTOP/SIGCONT) for
//! less and for more than the failure timeout; the simulator killed; the supervisor killed; two
//! runs of one config at once (forged messages are tests/trust.rs'). Every test runs in its own run namespace
//! and waits for conditions (log lines, processes) with generous deadlines, never for a fixed
//! time; a guard kills every process of the run and removes its files, also on failure.

use std::time::Duration;

use fleet::bus::RunNamespace;

mod common;
use common::{assert_outcome, detail, signal, FaultRun, Run, CITY, DEADLINE};

#[test]
fn a_robot_killed_while_the_robots_below_it_wait_for_its_path_is_planned_around() {
    // Robot 5 is alive and heard, but holds off planning (fault injection), so robots 6 to
    // 32 wait for its path when it is killed; restarts are off.
    let mut run = Run::new("kill-planning");
    run.up(
        CITY,
        "10",
        &["--restart", "never"],
        &[("FLEET_FAULT_DELAY_PLANNING", "5:600")],
    );
    let pid = run.robot_pid(5);
    // Admitted: the simulator drives its body for it (else it is "never announced", not
    // "died").
    run.wait_for_robot_event("joined", 5);
    // The others below it are waiting now: robots 1-4 have sent their paths, and robot 5,
    // whose turn it is, holds off.
    run.wait_for_event("of robots 1-4 sending their paths", |_| {
        (1..=4).all(|r| run.robots_with("published").contains(&r))
    });
    assert!(!run.robots_with("published").contains(&5));
    assert!(
        run.robots_with("lost").is_empty(),
        "nobody is lost before the kill"
    );
    signal(pid, libc::SIGKILL);
    let code = run.wait().code().unwrap_or(-1);
    let summary = run.summary();
    assert_outcome(&run, &summary, &[5]);
    assert_eq!(code, 1, "a lost robot is a failure");
    assert_eq!(detail(&summary, 5, "times_lost"), 1);
    assert_eq!(summary["restarts"], 0);
    assert!(run.log().contains("robot lost (its process died)"));
}

#[test]
fn a_robot_killed_while_moving_is_restarted_and_rejoins() {
    let mut run = Run::new("kill-moving");
    run.up(CITY, "10", &[], &[]);
    run.wait_until_moving();
    signal(run.robot_pid(7), libc::SIGKILL);
    let code = run.wait().code().unwrap_or(-1);
    let summary = run.summary();
    assert_outcome(&run, &summary, &[]);
    assert_eq!(code, 0, "log:\n{}", run.log());
    assert_eq!(summary["restarts"], 1);
    assert_eq!(detail(&summary, 7, "restarts"), 1);
    assert_eq!(detail(&summary, 7, "times_lost"), 1);
    assert_eq!(detail(&summary, 7, "rejoins"), 1);
    assert!(summary["replans"].as_u64().unwrap() >= 1);
}

#[test]
fn two_robots_killed_at_once_are_both_restarted() {
    let mut run = Run::new("kill-two");
    run.up(CITY, "10", &[], &[]);
    run.wait_until_moving();
    let (a, b) = (run.robot_pid(3), run.robot_pid(12));
    signal(a, libc::SIGKILL);
    signal(b, libc::SIGKILL);
    let code = run.wait().code().unwrap_or(-1);
    let summary = run.summary();
    assert_outcome(&run, &summary, &[]);
    assert_eq!(code, 0, "log:\n{}", run.log());
    assert_eq!(summary["restarts"], 2);
    for id in [3, 12] {
        assert_eq!(detail(&summary, id, "times_lost"), 1);
        assert_eq!(detail(&summary, id, "rejoins"), 1);
    }
}

#[test]
fn the_same_robot_killed_twice_comes_back_twice() {
    let mut run = Run::new("kill-twice");
    run.up(CITY, "10", &[], &[]);
    run.wait_until_moving();
    let first = run.robot_pid(9);
    signal(first, libc::SIGKILL);
    run.wait_for_robot_event("rejoined", 9);
    let second = run.robot_pid(9);
    assert_ne!(first, second);
    signal(second, libc::SIGKILL);
    let code = run.wait().code().unwrap_or(-1);
    let summary = run.summary();
    assert_outcome(&run, &summary, &[]);
    assert_eq!(code, 0, "log:\n{}", run.log());
    assert_eq!(detail(&summary, 9, "restarts"), 2);
    assert_eq!(detail(&summary, 9, "times_lost"), 2);
    assert_eq!(detail(&summary, 9, "rejoins"), 2);
}

#[test]
fn a_robot_killed_with_restarts_disabled_stays_frozen_and_the_rest_arrive() {
    let mut run = Run::new("kill-no-restart");
    run.up(CITY, "10", &["--restart", "never"], &[]);
    run.wait_until_moving();
    signal(run.robot_pid(2), libc::SIGKILL);
    let code = run.wait().code().unwrap_or(-1);
    let summary = run.summary();
    assert_outcome(&run, &summary, &[2]);
    assert_eq!(code, 1);
    assert_eq!(summary["restarts"], 0);
    assert_eq!(detail(&summary, 2, "rejoins"), 0);
}

#[test]
fn a_short_pause_costs_time_and_a_long_one_is_handled_like_a_death() {
    // Short: 0.5 s against a 3 s failure timeout: the others wait, nobody is lost.
    let mut short = Run::new("pause-short");
    short.up(CITY, "10", &["--failure-timeout", "3"], &[]);
    short.wait_until_moving();
    let pid = short.robot_pid(4);
    signal(pid, libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(500));
    signal(pid, libc::SIGCONT);
    let code = short.wait().code().unwrap_or(-1);
    let summary = short.summary();
    assert_outcome(&short, &summary, &[]);
    assert_eq!(code, 0, "log:\n{}", short.log());
    assert_eq!(detail(&summary, 4, "times_lost"), 0);
    // The clock waited for it (the lockstep grace is the failure timeout): nobody drove on
    // while its body was held still.
    assert!(
        !short
            .log()
            .contains("no wheel command within the lockstep grace"),
        "log:\n{}",
        short.log()
    );

    // Long: paused until the simulator declares it lost; once woken it finds its body lost,
    // and rejoins from where the body stands.
    let mut long = Run::new("pause-long");
    long.up(CITY, "10", &["--failure-timeout", "1"], &[]);
    long.wait_until_moving();
    let pid = long.robot_pid(4);
    signal(pid, libc::SIGSTOP);
    long.wait_for_robot_event("lost", 4);
    signal(pid, libc::SIGCONT);
    let code = long.wait().code().unwrap_or(-1);
    let summary = long.summary();
    assert_outcome(&long, &summary, &[]);
    assert_eq!(code, 0, "log:\n{}", long.log());
    assert_eq!(detail(&summary, 4, "times_lost"), 1);
    assert_eq!(detail(&summary, 4, "rejoins"), 1);
    assert_eq!(
        detail(&summary, 4, "restarts"),
        0,
        "the same process came back; log:\n{}",
        long.log()
    );
}

#[test]
fn a_killed_simulator_stops_every_process_with_an_error() {
    let mut run = Run::new("kill-sim");
    run.up(CITY, "10", &[], &[]);
    run.wait_until_moving();
    signal(run.sim_pid(), libc::SIGKILL);
    let code = run.wait().code().unwrap_or(-1);
    assert_eq!(code, 1);
    let log = run.log();
    assert!(log.contains("the simulator failed"), "log:\n{log}");
    // The robots noticed by themselves (the supervisor waits for them before it kills).
    let noticed = log
        .lines()
        .filter(|l| l.contains("no world sample from the simulator"))
        .count();
    assert_eq!(noticed, 32, "every robot says why it stops; log:\n{log}");
    assert!(run.wait_for_no_processes(Duration::from_secs(10)));
    assert_eq!(run.shm_files(), 0, "the run's shared memory is removed");
}

#[test]
fn robots_and_simulator_finish_the_run_without_the_supervisor() {
    let mut run = Run::new("kill-supervisor");
    run.up(CITY, "10", &[], &[]);
    run.wait_until_moving();
    let supervisor = run.child.as_ref().unwrap().id();
    signal(supervisor, libc::SIGKILL);
    let _ = run.child.as_mut().unwrap().wait();
    assert!(
        run.wait_for_no_processes(DEADLINE),
        "the robots and the simulator end the run by themselves"
    );
    let ns = RunNamespace::in_base(&run.base, &run.name).unwrap();
    let result: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(ns.dir.join("sim-result.json")).unwrap())
            .unwrap();
    assert_eq!(result["collisions"], 0);
    assert_eq!(result["completed"], true);
    let arrived = result["phases"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|p| *p == "arrived")
        .count();
    assert_eq!(arrived, 32);
}

#[test]
fn two_runs_of_one_config_at_once_do_not_see_each_other() {
    let mut a = Run::new("twins-a");
    let mut b = Run::new("twins-b");
    a.up("configs/maze1.toml", "10", &[], &[]);
    b.up("configs/maze1.toml", "10", &[], &[]);
    for run in [&mut a, &mut b] {
        let code = run.wait().code().unwrap_or(-1);
        let summary = run.summary();
        assert_outcome(run, &summary, &[]);
        assert_eq!(code, 0, "log:\n{}", run.log());
        let log = run.log();
        assert!(!log.contains("dropped"), "no foreign message; log:\n{log}");
        assert!(
            !log.contains("a new process announced itself"),
            "log:\n{log}"
        );
    }
}
