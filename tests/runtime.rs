//! The decentralized runtime end to end: `fleet up` starts the real `fleet-sim` and
//! `fleet-robot` binaries. Every test runs in its own run namespace (its own run directory,
//! iceoryx2 prefix and root path), so the tests run in parallel; a guard kills what a test
//! started and removes the run's shared memory, also when the test fails.

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;

use common::{
    contacts, planned_paths, published_paths, repo, run_config_as, same_paths, signal, Run, FLEET,
};

const FLEET_ROBOT: &str = env!("CARGO_BIN_EXE_fleet-robot");
const FLEET_SIM: &str = env!("CARGO_BIN_EXE_fleet-sim");

/// Asserts that a process failed with exit 2 and one line on stderr, which contains `what`.
fn assert_one_line_exit_2(code: Option<i32>, stderr: &str, what: &str) {
    assert_eq!(code, Some(2), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(stderr.contains(what), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

/// [`assert_one_line_exit_2`] for a finished command.
fn one_line_exit_2(out: &std::process::Output, what: &str) {
    assert_one_line_exit_2(
        out.status.code(),
        &String::from_utf8_lossy(&out.stderr),
        what,
    );
}

/// Runs `config` at a high speed; returns the exit code and the summary.
fn run_config(test: &str, config: &str, extra: &[&str]) -> (i32, serde_json::Value, Run) {
    run_config_as(Run::new(test), &repo(config), extra)
}

#[test]
fn maze1_every_robot_arrives_and_the_paths_are_fleet_plans() {
    let (code, s, run) = run_config("maze1", "configs/maze1.toml", &[]);
    assert_eq!(code, 0, "{s}");
    assert_eq!(s["robots"], 3);
    assert_eq!(s["reached"], 3);
    assert_eq!(s["collisions"], 0);
    assert!(s["min_clearance_m"].as_f64().unwrap() > 0.0);
    for key in ["restarts", "replans", "unreachable", "sim_time_s", "wall_s"] {
        assert!(s.get(key).is_some(), "summary lacks {key}");
    }
    let planned = planned_paths(&[repo("configs/maze1.toml").to_str().unwrap()]);
    same_paths(&published_paths(&run, 3), &planned);
}

#[test]
fn render_dir_gets_the_figures_and_replay_of_the_run() {
    let figures = std::env::temp_dir().join(format!("fleet-render-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&figures);
    let dir = figures.to_str().unwrap();
    let (code, s, _run) = run_config("render", "configs/maze1.toml", &["--render", dir]);
    assert_eq!(code, 0, "{s}");
    let map = std::fs::read_to_string(figures.join("map.svg")).unwrap();
    // From a trace: each robot's plan and the path its body drove, one legend entry each.
    assert_eq!(map.matches(r#"class="plan""#).count(), 3);
    assert_eq!(map.matches(r#"class="driven""#).count(), 3);
    assert_eq!(map.matches(r#"class="legend-entry""#).count(), 3);
    let space_time = std::fs::read_to_string(figures.join("space-time.svg")).unwrap();
    assert!(space_time.contains("<svg"));
    let replay = std::fs::read_to_string(figures.join("replay.html")).unwrap();
    assert!(
        replay.contains("<script") && !replay.contains("http://") && !replay.contains("https://")
    );
    let _ = std::fs::remove_dir_all(&figures);
}

#[test]
fn maze2_robot_2_waits_and_follows_robot_1() {
    let (code, s, run) = run_config("maze2", "configs/maze2.toml", &[]);
    assert_eq!(code, 0, "{s}");
    assert_eq!(s["reached"], 2);
    assert_eq!(s["collisions"], 0);
    let paths = published_paths(&run, 2);
    // Robot 2 waits at its start, then enters the corridor cells after robot 1 has passed.
    assert_eq!(
        paths[1][0], paths[1][1],
        "robot 2 does not wait: {:?}",
        paths[1]
    );
    let corridor = |c: &[u32; 2]| c[1] == 2 && (3..=8).contains(&c[0]);
    for cell in paths[0].iter().filter(|c| corridor(c)) {
        let t1 = paths[0].iter().position(|c| c == cell).unwrap();
        let t2 = paths[1].iter().position(|c| c == cell).unwrap();
        assert!(
            t2 > t1,
            "robot 2 is in {cell:?} at {t2}, before robot 1 at {t1}"
        );
    }
}

#[test]
fn blocked_reports_the_unreachable_robot_and_exits_3() {
    let (code, s, _run) = run_config("blocked", "configs/blocked.toml", &[]);
    assert_eq!(code, 3, "{s}");
    assert_eq!(s["unreachable"], serde_json::json!([1]));
    assert_eq!(s["reached"], 2);
    assert_eq!(s["collisions"], 0);
}

#[test]
fn random_32_robots_arrive_with_fleet_plans_paths() {
    let (code, s, run) = run_config("random32", "configs/random-32-32-10-32.toml", &[]);
    assert_eq!(s["collisions"], 0, "{}", contacts(&run));
    assert_eq!(code, 0, "{s}");
    assert_eq!(s["reached"], 32);
    let map = repo("../shared/benchmarks/maps/random-32-32-10.map");
    let scen = repo("../shared/benchmarks/scen/random-32-32-10-random-1.scen");
    let planned = planned_paths(&[
        "--map",
        map.to_str().unwrap(),
        "--scen",
        scen.to_str().unwrap(),
        "--agents",
        "32",
    ]);
    same_paths(&published_paths(&run, 32), &planned);
}

/// `config` with only its first `robots` robots, written into `run`'s folder.
fn first_robots_of(run: &Run, config: &str, robots: usize) -> PathBuf {
    let text = std::fs::read_to_string(repo(config)).unwrap();
    let mut blocks = text.split("[[robots]]");
    let mut out = blocks.next().unwrap().to_string();
    for block in blocks.take(robots) {
        out.push_str("[[robots]]");
        out.push_str(block);
    }
    let path = run.file(&format!("first-{robots}.toml"));
    std::fs::write(&path, out).unwrap();
    path
}

/// Runs `config` with `--timings` as `run`; returns the summary and the timings.
fn timed_run(run: Run, config: &Path) -> (serde_json::Value, serde_json::Value, Run) {
    let timings = run.file("timings.json");
    let (code, s, run) = run_config_as(run, config, &["--timings", timings.to_str().unwrap()]);
    assert_eq!(s["collisions"], 0, "{}", contacts(&run));
    assert_eq!(code, 0, "{s}");
    let text = std::fs::read_to_string(&timings)
        .unwrap_or_else(|e| panic!("no timings ({e}); log:\n{}", run.log()));
    let t: serde_json::Value = serde_json::from_str(&text).unwrap();
    // At the run's end every process leaves by itself, within the supervisor's grace.
    assert_eq!(t["killed_at_end"], 0, "{t}\n{}", run.log());
    assert!(
        t["run_over_to_all_exited_ms"]
            .as_f64()
            .is_some_and(|ms| ms > 0.0),
        "{t}"
    );
    (s, t, run)
}

/// DESIGN.md (bus): a robot process's ports and connections do not grow with the fleet.
/// The files it holds open are counted once every robot holds its plan, at 16 robots and
/// at 64 on the same map; under the first runtime's every-robot-to-every-robot bus they
/// were 8.6 per robot more (336 at 32 robots, 1,104 at 128).
#[test]
fn warehouse_64_robots_arrive_and_a_robot_holds_as_many_fds_as_at_16() {
    let run16 = Run::new("warehouse16");
    let sixteen = first_robots_of(&run16, "configs/warehouse-64.toml", 16);
    let (s16, t16, _run16) = timed_run(run16, &sixteen);
    assert_eq!(s16["reached"], 16, "{s16}");
    let (s64, t64, _run64) = timed_run(Run::new("warehouse64"), &repo("configs/warehouse-64.toml"));
    assert_eq!(s64["reached"], 64, "{s64}");
    let fds = |t: &serde_json::Value| t["fds_max"].as_u64().unwrap();
    let (at16, at64) = (fds(&t16), fds(&t64));
    assert!(at16 > 0 && t16["fds_mean"].as_f64().unwrap() > 0.0, "{t16}");
    assert!(
        at64 <= at16 + 4,
        "a robot process holds {at64} fds at 64 robots and {at16} at 16: the bus is not bounded"
    );
    // The whole run's files grow as N, not N²: the first runtime had 2,479 at 32 robots.
    let files = |t: &serde_json::Value| t["shm_files"].as_u64().unwrap();
    assert!(files(&t64) <= 40 * 64, "{t64}");
}

#[test]
fn ring_robots_rotate_together_and_keep_apart() {
    // Four robots rotating round a 2 x 2 block in one step: each enters the cell of the one
    // ahead as it leaves. They arrive, touch nobody, and keep more than a tick's lag of
    // clearance (0.107 m at best; 0.3 mm when one went while the one ahead still turned).
    let (code, s, run) = run_config("ring", "configs/ring.toml", &[]);
    assert_eq!(code, 0, "{s}");
    assert_eq!(s["reached"], 4);
    assert_eq!(s["collisions"], 0);
    let clearance = s["min_clearance_m"].as_f64().unwrap();
    assert!(clearance > 0.02, "{clearance} m; log:\n{}", run.log());
    assert!(!run.log().contains("touch if the plan rotates"));
}

#[test]
fn bodies_too_wide_for_a_rotation_are_warned_of() {
    // 0.4 m bodies on 1 m cells: two robots of a rotation overlap halfway (1/sqrt(2) - 0.8 <
    // 0), which vertex-edge separation allows. `fleet up` says so before it starts.
    let mut run = common::Run::new("wide-ring");
    let text = std::fs::read_to_string(repo("configs/ring.toml"))
        .unwrap()
        .replace("cell_m = 1.0\n", "cell_m = 1.0\n\n[body]\nradius_m = 0.4\n");
    let config = run.file("wide-ring.toml");
    std::fs::write(&config, text).unwrap();
    run.start(&[config.to_str().unwrap(), "--speed", "25"], &[]);
    run.wait();
    let log = run.log();
    assert!(
        log.lines().any(|l| l.starts_with(
            "fleet up: warning: bodies of radius 0.40 m on 1.00 m cells touch if the plan rotates"
        )),
        "{log}"
    );
    assert_eq!(run.shm_files(), 0);
}

#[test]
fn bad_input_is_one_line_and_exit_2() {
    let mut run = Run::new("bad");
    let missing = run.file("missing.toml");
    run.start(&[missing.to_str().unwrap()], &[]);
    let status = run.wait();
    assert_one_line_exit_2(status.code(), &run.log(), "missing.toml");

    let out = Command::new(FLEET_ROBOT)
        .args(["--run", "bad/name", "--id", "1"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let out = Command::new(FLEET_ROBOT)
        .args(["--run", &run.name, "--id", "9"])
        .env("FLEET_RUN_DIR", &run.base)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("robot id 9"), "{stderr}");

    // Argument mistakes are one line too, not clap's usage block.
    let out = Command::new(FLEET_ROBOT)
        .args(["--id", "1"])
        .output()
        .unwrap();
    one_line_exit_2(&out, "--run <RUN>");
    let out = Command::new(FLEET_SIM).output().unwrap();
    one_line_exit_2(&out, "--run <RUN>");
    let out = Command::new(FLEET)
        .args(["up", "--bogus"])
        .output()
        .unwrap();
    one_line_exit_2(&out, "'--bogus'");
    let out = Command::new(FLEET)
        .args(["up", "--speed", "-1"])
        .output()
        .unwrap();
    one_line_exit_2(&out, "--speed must be a positive number");
    let out = Command::new(FLEET_SIM)
        .args(["--run", &run.name, "--failure-timeout", "0"])
        .output()
        .unwrap();
    one_line_exit_2(&out, "--failure-timeout must be a positive number");
    // An output that cannot be written is found before the run, not after it.
    let nowhere = run.file("no/such/folder/run.trace");
    let run_folder = fleet::bus::RunNamespace::in_base(&run.base, &run.name)
        .unwrap()
        .dir;
    for flag in ["--trace", "--summary", "--timings"] {
        let out = Command::new(FLEET)
            .args(["up", flag, nowhere.to_str().unwrap(), "--run", &run.name])
            .env("FLEET_RUN_DIR", &run.base)
            .output()
            .unwrap();
        one_line_exit_2(&out, "there is no folder");
        assert!(
            !run_folder.exists(),
            "{flag}: a refused output runs nothing (no run folder)"
        );
    }
    assert_eq!(run.shm_files(), 0);
}

#[test]
fn ctrl_c_ends_the_run_cleanly_with_exit_1() {
    // SIGINT to the supervisor alone, as `kill -INT` or a service manager would send it
    // (Ctrl-C on a terminal reaches the robots too): it passes the word on, every process
    // leaves by itself, and nothing of the run is left.
    let mut run = Run::new("interrupt");
    let summary = run.file("summary.json");
    run.start(
        &[
            repo("configs/maze1.toml").to_str().unwrap(),
            "--speed",
            "1",
            "--summary",
            summary.to_str().unwrap(),
        ],
        &[],
    );
    run.wait_until_moving();
    signal(run.child.as_ref().unwrap().id(), libc::SIGINT);
    let code = run.wait().code();
    let log = run.log();
    assert_eq!(code, Some(1), "log:\n{log}");
    assert!(log.contains("fleet up: interrupted"), "log:\n{log}");
    assert!(
        !log.contains("WARN"),
        "an interruption is no failure; log:\n{log}"
    );
    assert_eq!(run.summary()["robots"], 3);
    assert!(
        run.wait_for_no_processes(std::time::Duration::from_secs(10)),
        "log:\n{log}"
    );
    assert_eq!(run.shm_files(), 0, "the run's shared memory is removed");
}

#[test]
fn a_run_cut_short_by_its_timeout_leaves_no_process_and_no_shared_memory() {
    // 64 robots in real time need minutes; after 4 s the supervisor stops them all (asked to
    // stop, each leaves by itself; a hung one would be killed), and whatever the run leaves
    // must go with it. The summary keeps what the simulator saw so far.
    let mut run = Run::new("timeout");
    let summary = run.file("summary.json");
    let config = repo("configs/warehouse-64.toml");
    run.start(
        &[
            config.to_str().unwrap(),
            "--speed",
            "1",
            "--timeout",
            "4",
            "--summary",
            summary.to_str().unwrap(),
        ],
        &[],
    );
    let code = run.wait().code().unwrap_or(-1);
    let log = run.log();
    assert_eq!(code, 1, "log:\n{log}");
    assert!(log.contains("fleet up: timed out after 4 s"), "log:\n{log}");
    let summary = run.summary();
    assert!(summary["reached"].as_u64().unwrap() < 64);
    assert_eq!(summary["collisions"], 0);
    assert!(
        summary["min_clearance_m"].as_f64().is_some_and(|c| c > 0.0),
        "the clearance seen so far is kept: {summary}"
    );
    assert!(
        run.wait_for_no_processes(std::time::Duration::from_secs(10)),
        "log:\n{log}"
    );
    assert_eq!(run.shm_files(), 0, "the run's shared memory is removed");
}

#[test]
fn the_by_hand_script_starts_every_process_itself_and_exits_as_fleet_up_does() {
    // scripts/run-by-hand.sh: the simulator and each robot started one by one, no
    // supervisor, as a deployment would. It ends with fleet up's verdict and leaves none of
    // the run's processes or shared memory.
    let bin_dir = std::path::Path::new(FLEET).parent().unwrap();
    for (config, expected) in [("configs/maze1.toml", 0), ("configs/blocked.toml", 3)] {
        let run = Run::new("by-hand");
        let out = Command::new("bash")
            .arg(repo("scripts/run-by-hand.sh"))
            .arg(repo(config))
            .arg("20")
            .env("FLEET_BIN", bin_dir)
            .env("FLEET_RUN_DIR", &run.base)
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        let stderr = String::from_utf8_lossy(&out.stderr);
        // "run by-hand-PID: CONFIG, N robots, speed S"
        let name = stdout
            .split_whitespace()
            .nth(1)
            .map(|n| n.trim_end_matches(':').to_string())
            .unwrap_or_default();
        let _ = std::fs::remove_file(format!("/tmp/{name}.trace"));
        assert_eq!(
            out.status.code(),
            Some(expected),
            "{config}\nstdout:\n{stdout}\nstderr:\n{stderr}"
        );
        assert!(name.starts_with("by-hand-"), "{stdout}");
        assert!(
            common::processes_of(&name, &[]).is_empty(),
            "{config}: processes left"
        );
        let ns = fleet::bus::RunNamespace::in_base(&run.base, &name).unwrap();
        assert!(ns.shm_files().is_empty(), "{config}: shared memory left");
        assert!(
            !run.base.join(&name).exists(),
            "{config}: the run's folder is left"
        );
    }
}
