//! `fleet plan` and `fleet validate` driven as a user drives them: the real binary, real
//! files, exit codes and the one-line errors. Every plan a test makes is checked with
//! `fleet validate`, the independent checker.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

mod deadline;

fn fleet() -> Command {
    Command::new(env!("CARGO_BIN_EXE_fleet"))
}

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

/// The MovingAI benchmark data beside the repository (../shared/benchmarks).
fn benchmarks() -> PathBuf {
    let dir = repo("../shared/benchmarks");
    assert!(
        dir.join("maps").is_dir(),
        "the benchmark data is expected in {}",
        dir.display()
    );
    dir
}

/// A fresh directory for one test's files, removed when the test ends (also on failure).
struct Scratch(PathBuf);

impl Scratch {
    fn join(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn scratch(name: &str) -> Scratch {
    let dir = std::env::temp_dir().join(format!("fleet-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    Scratch(dir)
}

/// `fleet plan` on random-32-32-10-random-1 with `agents` robots, writing to `out`.
fn plan_random(agents: usize, out: &Path, extra: &[&str]) -> Output {
    let b = benchmarks();
    run(fleet()
        .arg("plan")
        .arg("--map")
        .arg(b.join("maps/random-32-32-10.map"))
        .arg("--scen")
        .arg(b.join("scen/random-32-32-10-random-1.scen"))
        .args(["--agents", &agents.to_string()])
        .args(extra)
        .arg("--out")
        .arg(out))
}

/// Runs the binary to its end (a hang fails the test at the deadline, see tests/deadline).
fn run(cmd: &mut Command) -> Output {
    deadline::output(cmd)
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Runs `fleet validate` on a solution and asserts it is valid.
fn assert_valid(instance: &[&Path], solution: &Path, extra: &[&str]) {
    let out = run(fleet()
        .arg("validate")
        .args(instance)
        .arg(solution)
        .args(extra));
    assert_eq!(
        out.status.code(),
        Some(0),
        "fleet validate rejected {}: {}",
        solution.display(),
        text(&out.stdout)
    );
    assert!(text(&out.stdout).starts_with("valid:"));
}

/// Plans `configs/NAME.toml`, checks the exit code and the solution with `fleet validate`,
/// and returns the summary line and the solution.
fn plan_config(name: &str, expected_exit: i32) -> (String, serde_json::Value) {
    let dir = scratch(name);
    let out_file = dir.join(&format!("{name}.json"));
    let config = format!("configs/{name}.toml");
    let out = run(fleet()
        .args(["plan", &config, "--out"])
        .arg(&out_file)
        .current_dir(repo(".")));
    assert_eq!(
        out.status.code(),
        Some(expected_exit),
        "{}",
        text(&out.stderr)
    );
    assert_valid(&[&repo(&config)], &out_file, &[]);
    (text(&out.stdout), json(&out_file))
}

#[test]
fn no_scenario_plans_the_embedded_maze1() {
    let out = run(fleet().arg("plan").current_dir(std::env::temp_dir()));
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert!(text(&out.stdout).starts_with("solved 3/3"));
}

#[test]
fn maze1_needs_a_wait_or_a_detour_and_passes_the_checker() {
    let (summary, solution) = plan_config("maze1", 0);
    assert!(summary.starts_with("solved 3/3"), "{summary}");
    // Somebody's cost exceeds the lower bound: the routes cross.
    assert!(solution["soc"].as_u64().unwrap() > solution["soc_lb"].as_u64().unwrap());
}

#[test]
fn maze2_robot_two_waits_then_follows_robot_one() {
    let (_, solution) = plan_config("maze2", 0);
    let paths = solution["paths"].as_array().unwrap();
    let (one, two) = (paths[0].as_array().unwrap(), paths[1].as_array().unwrap());
    // Robot 2 waits on its start at step 1...
    assert_eq!(two[0], two[1], "robot 2 should wait first: {two:?}");
    // ...then, in the corridor (row 2, x 3..=8), is exactly where robot 1 was one step before.
    let in_corridor = |c: &serde_json::Value| {
        let x = c[0].as_u64().unwrap();
        c[1] == 2 && (3..=8).contains(&x)
    };
    let mut followed = 0;
    for (t, cell) in two.iter().enumerate().skip(1) {
        if in_corridor(cell) {
            assert_eq!(cell, &one[t - 1], "robot 2 follows robot 1 at step {t}");
            followed += 1;
        }
    }
    assert_eq!(followed, 6, "robot 2 goes through the whole corridor");
}

#[test]
fn blocked_goal_exits_3_and_reports_the_robot() {
    let (summary, solution) = plan_config("blocked", 3);
    assert!(summary.starts_with("solved 2/3"), "{summary}");
    assert_eq!(solution["unsolved"], serde_json::json!([1]));
    assert_eq!(solution["paths"][0], serde_json::json!([[1, 3]]));
}

#[test]
fn movingai_instance_in_json_and_lacam_formats() {
    let b = benchmarks();
    let map = b.join("maps/random-32-32-10.map");
    let scen = b.join("scen/random-32-32-10-random-1.scen");
    let dir = scratch("movingai");
    let out_json = dir.join("s.json");
    let out = plan_random(50, &out_json, &[]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let summary = text(&out.stdout);
    for field in ["solved 50/50", "soc ", "soc/lb ", "makespan ", "time "] {
        assert!(
            summary.contains(field),
            "summary lacks {field:?}: {summary}"
        );
    }
    let solution = json(&out_json);
    for key in [
        "map",
        "agents",
        "solved",
        "unsolved",
        "soc",
        "makespan",
        "soc_lb",
        "planning_ms",
        "planner",
        "paths",
    ] {
        assert!(solution.get(key).is_some(), "solution lacks {key}");
    }
    assert_eq!(solution["paths"].as_array().unwrap().len(), 50);
    assert_valid(&[&map, &scen, Path::new("50")], &out_json, &[]);

    let out_lacam = dir.join("result.txt");
    let out = plan_random(50, &out_lacam, &["--format", "lacam"]);
    assert_eq!(out.status.code(), Some(0));
    let lacam = std::fs::read_to_string(&out_lacam).unwrap();
    assert!(lacam.contains("agents=50\n"));
    assert!(
        lacam.contains("solution=\n0:(11,6),"),
        "{}",
        &lacam[..300.min(lacam.len())]
    );
    let steps = lacam.lines().skip_while(|l| *l != "solution=").count() - 1;
    assert_eq!(steps as u64, solution["makespan"].as_u64().unwrap() + 1);
}

#[test]
fn seed_separation_plans_pass_the_seed_checker() {
    let b = benchmarks();
    let map = b.join("maps/random-32-32-10.map");
    let scen = b.join("scen/random-32-32-10-random-1.scen");
    let dir = scratch("seed");
    let out_json = dir.join("seed.json");
    let out = plan_random(40, &out_json, &["--separation", "seed"]);
    assert!(
        matches!(out.status.code(), Some(0 | 3)),
        "{}",
        text(&out.stderr)
    );
    assert_valid(
        &[&map, &scen, Path::new("40")],
        &out_json,
        &["--separation", "seed"],
    );
    // The same plan is also valid under the weaker vertex-edge rule.
    assert_valid(
        &[&map, &scen, Path::new("40")],
        &out_json,
        &["--separation", "vertex-edge"],
    );
}

#[test]
fn same_input_same_output_byte_for_byte() {
    let dir = scratch("determinism");
    let mut outputs = Vec::new();
    for i in 0..2 {
        let file = dir.join(&format!("run{i}.json"));
        let out = plan_random(120, &file, &["--restarts", "3", "--seed", "5"]);
        assert!(matches!(out.status.code(), Some(0 | 3)));
        // Everything but the measured planning time is identical.
        let without_time: String = std::fs::read_to_string(&file)
            .unwrap()
            .lines()
            .filter(|l| !l.trim_start().starts_with("\"planning_ms\""))
            .collect::<Vec<_>>()
            .join("\n");
        outputs.push(without_time);
    }
    assert_eq!(outputs[0], outputs[1]);
}

#[test]
fn validate_rejects_a_collision_with_exit_1() {
    let dir = scratch("collide");
    let good = dir.join("good.json");
    let out = run(fleet()
        .args(["plan", "configs/maze2.toml", "--out"])
        .arg(&good)
        .current_dir(repo(".")));
    assert_eq!(out.status.code(), Some(0));
    // Make robot 2 skip its wait: it then runs into robot 1 at the corridor entrance.
    let mut solution = json(&good);
    let two = solution["paths"][1].as_array_mut().unwrap();
    two.remove(1);
    let soc = solution["soc"].as_u64().unwrap() - 1;
    solution["soc"] = soc.into();
    let bad = dir.join("bad.json");
    std::fs::write(&bad, serde_json::to_string(&solution).unwrap()).unwrap();
    let out = run(fleet()
        .arg("validate")
        .arg(repo("configs/maze2.toml"))
        .arg(&bad));
    assert_eq!(out.status.code(), Some(1), "{}", text(&out.stdout));
    let report = text(&out.stdout);
    assert!(
        report.contains("robots 1 and 2 are both on (2, 2) at step 1"),
        "{report}"
    );
}

#[test]
fn unsolvable_instance_ends_quickly_with_exit_3() {
    // The original scheme searched for ever when a goal was walled in; fleet's search is
    // finite (this test would hang, not fail, if it were not).
    let dir = scratch("walled");
    let scenario = dir.join("walled.toml");
    std::fs::write(
        &scenario,
        "[map]\nrows = \"\"\"\n.....@...\n.....@...\n.....@...\n\"\"\"\n\
         [[robots]]\nstart = [0, 0]\ngoal = [8, 2]\n[[robots]]\nstart = [1, 0]\ngoal = [4, 2]\n",
    )
    .unwrap();
    let out = run(fleet()
        .arg("plan")
        .arg(&scenario)
        .args(["--planner", "astar"]));
    assert_eq!(out.status.code(), Some(3), "{}", text(&out.stderr));
    assert!(text(&out.stdout).starts_with("solved 1/2"));
}

/// Every file in tests/bad-inputs is rejected with exit code 2 and one line that names the
/// file (and the line, where there is one), and no panic.
#[test]
fn bad_inputs_get_one_clear_line_and_exit_2() {
    let corpus = repo("tests/bad-inputs");
    let cases = std::fs::read_to_string(corpus.join("cases.txt")).unwrap();
    let mut count = 0;
    let mut failures = Vec::new();
    for line in cases
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
    {
        let fields: Vec<&str> = line.splitn(3, " | ").collect();
        let [file, kind, expected] = fields[..] else {
            panic!("bad line in cases.txt: {line}");
        };
        let mut cmd = fleet();
        cmd.arg("plan").current_dir(&corpus);
        match kind {
            "map" => {
                cmd.args(["--map", file, "--scen", "good.scen", "--agents", "1"]);
            }
            "toml" => {
                cmd.arg(file);
            }
            scen => {
                let agents = scen.strip_prefix("scen:").expect("map, toml or scen:K");
                cmd.args(["--map", "good.map", "--scen", file, "--agents", agents]);
            }
        }
        let out = run(&mut cmd);
        let stderr = text(&out.stderr);
        let problem = if out.status.code() != Some(2) {
            Some(format!("exit code {:?}", out.status.code()))
        } else if stderr.lines().count() != 1 {
            Some("not exactly one line".to_string())
        } else if stderr.contains("panicked") {
            Some("a panic".to_string())
        } else if !stderr.contains(file) {
            Some("the message does not name the file".to_string())
        } else if !stderr.contains(expected) {
            Some(format!("expected {expected:?}"))
        } else {
            None
        };
        if let Some(problem) = problem {
            failures.push(format!("{file}: {problem}: {stderr}"));
        }
        count += 1;
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert!(count >= 50, "the corpus has only {count} cases");
}

/// `fleet plan` under an address-space limit of 128 MiB (`ulimit -v`, in KiB).
fn plan_in_128_mib(args: &[&str]) -> Output {
    run(Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 131072 && exec \"$0\" plan \"$@\"")
        .arg(env!("CARGO_BIN_EXE_fleet"))
        .args(args)
        .current_dir(repo("tests/bad-inputs")))
}

/// A map header may claim 16384x16384 cells (256 MiB of flags) in a 40-byte file: the parser
/// must find the rows missing without reserving them first. 128 MiB is plenty for planning
/// the small map, and too little for that reservation.
#[test]
fn a_huge_map_header_reserves_nothing_before_its_rows() {
    let out = plan_in_128_mib(&["--map", "good.map", "--scen", "good.scen"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let out = plan_in_128_mib(&[
        "--map",
        "map-header-huge-no-rows.map",
        "--scen",
        "good.scen",
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    assert_eq!(
        text(&out.stderr).trim(),
        "fleet: map-header-huge-no-rows.map: the header says height 16384 but the map has only \
         0 rows"
    );
}

#[test]
fn without_agents_every_scen_line_is_planned() {
    let corpus = repo("tests/bad-inputs");
    let out = run(fleet()
        .args(["plan", "--map", "good.map", "--scen", "good.scen"])
        .current_dir(&corpus));
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert!(
        text(&out.stdout).starts_with("solved 2/2"),
        "{}",
        text(&out.stdout)
    );
    let out = run(fleet()
        .args([
            "plan",
            "--map",
            "good.map",
            "--scen",
            "scen-header-only.scen",
        ])
        .current_dir(&corpus));
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(
        text(&out.stderr).trim(),
        "fleet: scen-header-only.scen: the file holds no agents"
    );
}

#[test]
fn goal_traffic_order_and_promotions_plan_valid_solutions() {
    let dir = scratch("goal-traffic");
    let b = benchmarks();
    let map = b.join("maps/random-32-32-10.map");
    let scen = b.join("scen/random-32-32-10-random-1.scen");
    let mut solved = Vec::new();
    for extra in [
        &["--order", "goal-traffic", "--rpp"][..],
        &["--order", "goal-traffic", "--rpp", "--promotions", "0"][..],
        &["--promotions", "0"][..],
    ] {
        let out_file = dir.join("solution.json");
        let out = plan_random(200, &out_file, extra);
        assert!(
            matches!(out.status.code(), Some(0) | Some(3)),
            "{extra:?}: {}",
            text(&out.stderr)
        );
        assert_valid(&[&map, &scen, Path::new("200")], &out_file, &[]);
        let file = json(&out_file);
        let order: Vec<u64> = file["order"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap())
            .collect();
        let mut sorted = order.clone();
        sorted.sort();
        assert_eq!(sorted, (1..=200).collect::<Vec<u64>>(), "a permutation");
        solved.push((file["solved"].as_u64().unwrap(), order));
    }
    // The goal-traffic order is not the given one (robot 1 first).
    assert_ne!(solved[0].1, (1..=200).collect::<Vec<u64>>());
}

#[test]
fn bad_flags_exit_2() {
    for args in [
        vec!["plan", "--agents", "3"],
        vec!["plan", "--map", "x.map"],
        vec!["plan", "--planner", "dijkstra", "configs/maze1.toml"],
        vec!["plan", "configs/maze1.toml", "--time-limit", "-1"],
        vec!["plan", "configs/maze1.toml", "--agents", "3"],
        vec!["plan", "configs/maze1.toml", "--order", "shortest"],
        vec!["plan", "configs/maze1.toml", "--promotions", "-1"],
        vec!["plan", "configs/maze1.toml", "--promotions", "300"],
        vec!["plan", "configs/maze1.toml", "--method", "cbs"],
        vec!["plan", "configs/maze1.toml", "--neighbourhood", "0"],
        vec!["plan", "configs/maze1.toml", "--improve", "-3"],
        vec![
            "plan",
            "configs/maze1.toml",
            "--improve",
            "10",
            "--separation",
            "seed",
        ],
        vec![
            "plan",
            "configs/maze1.toml",
            "--method",
            "auto",
            "--separation",
            "seed",
        ],
        vec!["plan", "configs/maze1.toml", "--guide", "maybe"],
        vec!["validate", "configs/maze1.toml"],
        vec!["validate", "a.map", "b.scen", "many", "s.json"],
        vec!["plan", "configs/maze1.toml", "--format", "xml"],
        vec![
            "plan",
            "configs/maze1.toml",
            "--out",
            "no/such/folder/plan.json",
        ],
        vec!["plan", "configs/maze1.toml", "--out", "configs"],
        vec![
            "render",
            "configs/maze1.toml",
            "--out",
            "no/such/folder/maze1.svg",
        ],
    ] {
        let out = run(fleet().args(&args).current_dir(repo(".")));
        let stderr = text(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"));
        // One line, naming what is wrong: not clap's usage block.
        assert_eq!(stderr.trim().lines().count(), 1, "{args:?}: {stderr}");
    }
}

#[test]
fn lacam_solves_the_dense_warehouse_that_prioritized_planning_cannot() {
    let dir = scratch("lacam-warehouse");
    let b = benchmarks();
    let map = b.join("maps/warehouse-10-20-10-2-1.map");
    let scen = b.join("scen/warehouse-10-20-10-2-1-random-1.scen");
    let out_file = dir.join("solution.json");
    let out = run(fleet()
        .arg("plan")
        .arg("--map")
        .arg(&map)
        .arg("--scen")
        .arg(&scen)
        .args(["--agents", "1000", "--method", "lacam", "--out"])
        .arg(&out_file));
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert!(text(&out.stdout).contains("solved 1000/1000"));
    assert!(text(&out.stdout).contains("(lacam,"));
    assert_valid(&[&map, &scen, Path::new("1000")], &out_file, &[]);
    let file = json(&out_file);
    assert_eq!(file["planner"], "lacam");
    assert_eq!(file["unsolved"].as_array().unwrap().len(), 0);
}

#[test]
fn lacam_keeps_a_walled_in_robot_on_its_start_and_exits_3() {
    let dir = scratch("lacam-blocked");
    let out_file = dir.join("blocked.json");
    let out = run(fleet()
        .args(["plan", "configs/blocked.toml", "--method", "lacam", "--out"])
        .arg(&out_file)
        .current_dir(repo(".")));
    assert_eq!(out.status.code(), Some(3), "{}", text(&out.stderr));
    assert_valid(&[&repo("configs/blocked.toml")], &out_file, &[]);
    let file = json(&out_file);
    let prioritized = plan_config("blocked", 3).1;
    assert_eq!(file["unsolved"], prioritized["unsolved"]);
}

#[test]
fn lacam_refuses_what_it_cannot_plan_with_exit_2() {
    let dir = scratch("lacam-refuses");
    let with_obstacle = dir.join("with-obstacle.toml");
    std::fs::write(
        &with_obstacle,
        "[map]\nrows = \"\"\"\n....\n....\n\"\"\"\n[[robots]]\nstart = [0, 0]\ngoal = [3, 1]\n\
         [[obstacles]]\nwaypoints = [[2, 0, 0]]\n",
    )
    .unwrap();
    // The same file plans with the prioritized method.
    let out = run(fleet().arg("plan").arg(&with_obstacle));
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let cases: [(Vec<&std::ffi::OsStr>, &str); 2] = [
        (
            vec![
                "configs/maze1.toml".as_ref(),
                "--separation".as_ref(),
                "seed".as_ref(),
            ],
            "fleet: --method lacam plans with --separation vertex-edge only",
        ),
        (vec![with_obstacle.as_os_str()], "scripted obstacles"),
    ];
    for (args, expected) in cases {
        let out = run(fleet()
            .args(["plan", "--method", "lacam"])
            .args(&args)
            .current_dir(repo(".")));
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = text(&out.stderr);
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains(expected), "{err}");
    }
}

#[test]
fn lacam_without_a_solution_gives_up_at_the_time_limit_and_says_so() {
    // Robots 1 and 2 must swap in a dead-end corridor (no solution), beside a room of eight
    // robots that multiplies the configurations to search: no attempt can try them all, so
    // LaCAM restarts until the time limit, gives up, and the prioritized plan (8 of 10) is
    // what comes out, with the summary and the JSON saying so.
    let dir = scratch("lacam-unsolvable");
    let scenario = dir.join("unsolvable.toml");
    let mut text_toml = String::from(
        "[map]\nrows = \"\"\"\n......@....\n......@@@@@\n......@@@@@\n......@@@@@\n\
         ......@@@@@\n......@@@@@\n\"\"\"\n",
    );
    let mut robots = vec![((7, 0), (10, 0)), ((10, 0), (7, 0))];
    robots.extend((0..4).map(|x| ((x, 0), (5 - x, 5))));
    robots.extend((0..4).map(|x| ((x, 5), (3 - x, 0))));
    for ((sx, sy), (gx, gy)) in robots {
        text_toml.push_str(&format!(
            "[[robots]]\nstart = [{sx}, {sy}]\ngoal = [{gx}, {gy}]\n"
        ));
    }
    std::fs::write(&scenario, text_toml).unwrap();
    let out_file = dir.join("solution.json");
    let out = run(fleet()
        .arg("plan")
        .arg(&scenario)
        .args(["--method", "lacam", "--time-limit", "1", "--out"])
        .arg(&out_file));
    assert_eq!(out.status.code(), Some(3), "{}", text(&out.stderr));
    assert_valid(&[&scenario], &out_file, &[]);
    let summary = text(&out.stdout);
    assert!(summary.starts_with("solved 8/10"), "{summary}");
    assert!(
        summary.contains("lacam gave up after") && summary.contains("prioritized paths"),
        "{summary}"
    );
    let file = json(&out_file);
    assert_eq!(file["planner"], "sipp");
    assert_eq!(file["method"], "lacam");
    assert_eq!(file["lacam"]["end"], "gave-up");
    assert!(
        file["lacam"]["attempts"].as_u64().unwrap() > 1,
        "it restarted"
    );
    assert_eq!(file["solved"], 8);
}

/// `fleet plan --method lacam` on room-32-32-4-random-1 with all 341 robots and `seed`.
fn plan_room_341(seed: u64, out: &Path) -> Output {
    let b = benchmarks();
    run(fleet()
        .arg("plan")
        .arg("--map")
        .arg(b.join("maps/room-32-32-4.map"))
        .arg("--scen")
        .arg(b.join("scen/room-32-32-4-random-1.scen"))
        .args(["--method", "lacam", "--seed", &seed.to_string(), "--out"])
        .arg(out))
}

#[test]
fn lacam_solves_room_32_32_4_with_all_341_robots_for_seeds_0_to_9() {
    // Issue 22: seeds 0 and 2 gave up at the memory budget and returned 6 of 341.
    let dir = scratch("lacam-room");
    let b = benchmarks();
    let map = b.join("maps/room-32-32-4.map");
    let scen = b.join("scen/room-32-32-4-random-1.scen");
    for seed in 0..10 {
        let out_file = dir.join(&format!("seed{seed}.json"));
        let out = plan_room_341(seed, &out_file);
        assert_eq!(
            out.status.code(),
            Some(0),
            "seed {seed}: {}",
            text(&out.stderr)
        );
        assert!(
            text(&out.stdout).starts_with("solved 341/341"),
            "seed {seed}: {}",
            text(&out.stdout)
        );
        assert_valid(&[&map, &scen, Path::new("341")], &out_file, &[]);
        let file = json(&out_file);
        assert_eq!(file["planner"], "lacam", "seed {seed}");
        assert_eq!(file["lacam"]["end"], "solved", "seed {seed}");
    }
}

/// A solution file without its measured times, for comparing runs.
fn without_times(path: &Path) -> serde_json::Value {
    let mut file = json(path);
    let object = file.as_object_mut().unwrap();
    object.remove("planning_ms");
    if let Some(improvement) = object.get_mut("improvement") {
        improvement.as_object_mut().unwrap().remove("first_ms");
    }
    file
}

#[test]
fn improvement_lowers_the_sum_of_costs_and_is_deterministic() {
    let dir = scratch("improve");
    let first = dir.join("first.json");
    let out = plan_random(150, &first, &["--order", "shortest-first"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let first_soc = json(&first)["soc"].as_u64().unwrap();
    let b = benchmarks();
    let instance = [
        b.join("maps/random-32-32-10.map"),
        b.join("scen/random-32-32-10-random-1.scen"),
        PathBuf::from("150"),
    ];
    let instance: Vec<&Path> = instance.iter().map(PathBuf::as_path).collect();
    let mut runs = Vec::new();
    for i in 0..2 {
        let file = dir.join(&format!("improved{i}.json"));
        let out = plan_random(150, &file, &["--improve", "300", "--seed", "4"]);
        assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
        assert_valid(&instance, &file, &[]);
        let summary = text(&out.stdout);
        assert!(
            summary.contains(&format!("improved from soc {first_soc}")),
            "{summary}"
        );
        runs.push(without_times(&file));
    }
    assert_eq!(runs[0], runs[1], "the same seed gives the same plan");
    let improved = &runs[0];
    assert_eq!(
        improved["improvement"]["first_soc"].as_u64(),
        Some(first_soc)
    );
    assert_eq!(improved["improvement"]["iterations"].as_u64(), Some(300));
    assert!(improved["soc"].as_u64().unwrap() < first_soc);
    // Unasked, prioritized planning does not improve, and says nothing of it.
    assert!(json(&first).get("improvement").is_none());
    assert!(json(&first).get("method").is_none());
    // A time limit improves until it is up.
    let timed = dir.join("timed.json");
    let out = plan_random(150, &timed, &["--time-limit", "0.3"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert_valid(&instance, &timed, &[]);
    let timed = json(&timed);
    assert!(timed["improvement"]["iterations"].as_u64().unwrap() > 0);
    assert!(timed["soc"].as_u64().unwrap() <= first_soc);
}

#[test]
fn improvement_plans_the_robot_that_prioritized_planning_left_on_its_start() {
    // warehouse-10-20-10-2-1 with 400 robots: in the given order one robot finds no path.
    let dir = scratch("improve-unsolved");
    let b = benchmarks();
    let map = b.join("maps/warehouse-10-20-10-2-1.map");
    let scen = b.join("scen/warehouse-10-20-10-2-1-random-1.scen");
    let plan_with = |extra: &[&str], out_file: &Path| {
        run(fleet()
            .arg("plan")
            .arg("--map")
            .arg(&map)
            .arg("--scen")
            .arg(&scen)
            .args(["--agents", "400", "--order", "given"])
            .args(extra)
            .arg("--out")
            .arg(out_file))
    };
    let first = dir.join("first.json");
    assert_eq!(plan_with(&[], &first).status.code(), Some(3));
    assert_eq!(json(&first)["solved"], 399);
    let improved = dir.join("improved.json");
    let out = plan_with(&["--improve", "50"], &improved);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stdout));
    assert_valid(&[&map, &scen, Path::new("400")], &improved, &[]);
    let file = json(&improved);
    assert_eq!(file["solved"], 400);
    assert_eq!(file["improvement"]["first_solved"], 399);
}

#[test]
fn improvement_leaves_a_walled_in_robot_on_its_start() {
    // Robot 1's goal is walled off: no improvement can plan it, it stays where it stands.
    let dir = scratch("improve-blocked");
    let out_file = dir.join("blocked.json");
    let out = run(fleet()
        .args(["plan", "configs/blocked.toml", "--improve", "50", "--out"])
        .arg(&out_file)
        .current_dir(repo(".")));
    assert_eq!(out.status.code(), Some(3), "{}", text(&out.stderr));
    assert_valid(&[&repo("configs/blocked.toml")], &out_file, &[]);
    let file = json(&out_file);
    let prioritized = plan_config("blocked", 3).1;
    assert_eq!(file["unsolved"], prioritized["unsolved"]);
    assert!(file["soc"].as_u64() <= prioritized["soc"].as_u64());
}

#[test]
fn auto_takes_prioritized_planning_when_it_works_and_lacam_when_it_does_not() {
    let dir = scratch("auto");
    let b = benchmarks();
    for (map, agents, planner) in [
        ("random-32-32-10", "100", "sipp"),
        ("room-32-32-4", "200", "lacam"),
    ] {
        let map_file = b.join(format!("maps/{map}.map"));
        let scen = b.join(format!("scen/{map}-random-1.scen"));
        let out_file = dir.join(&format!("{map}.json"));
        let out = run(fleet()
            .arg("plan")
            .arg("--map")
            .arg(&map_file)
            .arg("--scen")
            .arg(&scen)
            .args(["--agents", agents, "--method", "auto", "--out"])
            .arg(&out_file));
        assert_eq!(out.status.code(), Some(0), "{map}: {}", text(&out.stderr));
        assert_valid(&[&map_file, &scen, Path::new(agents)], &out_file, &[]);
        let file = json(&out_file);
        assert_eq!(file["planner"], planner, "{map}");
        assert_eq!(file["method"], "auto");
        assert!(file["improvement"]["iterations"].as_u64().unwrap() > 0);
    }
}
