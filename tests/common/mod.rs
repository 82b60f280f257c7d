//! What the tests that start `fleet up` share: a run with a unique name and directory, whose
//! guard kills every process of the run and removes its files when the test ends, passed or
//! failed, and the helpers that find a run's processes and wait for what its log says.

// Each test binary that includes this module uses part of it.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use fleet::bus::RunNamespace;

pub const FLEET: &str = env!("CARGO_BIN_EXE_fleet");

/// How long a test waits for anything of a run; generous, as the tests run in parallel on a
/// loaded 2-core machine.
pub const DEADLINE: Duration = Duration::from_secs(300);

pub fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

/// The processes (pids) started with `--run RUN` and, if `extra` is not empty, with the
/// arguments `extra` in a row (say `["--id", "4"]`); rogue publishers are left out.
pub fn processes_of(run: &str, extra: &[&str]) -> Vec<u32> {
    let mut pids = Vec::new();
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return pids;
    };
    for entry in dir.flatten() {
        let Some(pid) = entry
            .file_name()
            .to_str()
            .and_then(|s| s.parse::<u32>().ok())
        else {
            continue;
        };
        let Ok(raw) = std::fs::read(entry.path().join("cmdline")) else {
            continue;
        };
        let args: Vec<&[u8]> = raw.split(|&b| b == 0).collect();
        let has_run = args
            .windows(2)
            .any(|w| w[0] == b"--run" && w[1] == run.as_bytes());
        let has_extra = extra.is_empty()
            || args
                .windows(extra.len())
                .any(|w| w.iter().zip(extra).all(|(a, b)| *a == b.as_bytes()));
        let is_program = |name: &str| args.first().is_some_and(|a| a.ends_with(name.as_bytes()));
        if has_run && has_extra && !is_program("fleet-rogue") {
            pids.push(pid);
        }
    }
    pids
}

pub fn signal(pid: u32, sig: libc::c_int) {
    // SAFETY: kill(2) has no memory effects; a stale pid only makes it fail.
    unsafe {
        libc::kill(pid as libc::pid_t, sig);
    }
}

/// One test's run of `fleet up`: unique name and directory, stderr in `up.log`; on drop it
/// kills the supervisor and every process of the run and removes the run's files.
pub struct Run {
    pub name: String,
    pub base: PathBuf,
    pub child: Option<Child>,
}

impl Run {
    pub fn new(test: &str) -> Self {
        static COUNTER: AtomicUsize = AtomicUsize::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let pid = std::process::id();
        let name = format!("t-{test}-{pid}-{n}");
        let base = std::env::temp_dir().join(format!("fleet-test-{pid}-{n}"));
        std::fs::create_dir_all(&base).unwrap();
        Self {
            name,
            base,
            child: None,
        }
    }

    pub fn file(&self, name: &str) -> PathBuf {
        self.base.join(name)
    }

    /// Starts `fleet up ARGS --run NAME --events <run dir>/events.jsonl` in this run's
    /// directory, with `env`.
    pub fn start(&mut self, args: &[&str], env: &[(&str, &str)]) {
        self.start_under(&[], args, env);
    }

    /// [`Run::start`] with `fleet up` run by the command `wrapper` (say `unshare -m sh -c
    /// ...`), which must end by exec'ing its arguments.
    pub fn start_under(&mut self, wrapper: &[&str], args: &[&str], env: &[(&str, &str)]) {
        let log = std::fs::File::create(self.file("up.log")).unwrap();
        let mut cmd = match wrapper {
            [] => Command::new(FLEET),
            [program, rest @ ..] => {
                let mut cmd = Command::new(program);
                cmd.args(rest).arg(FLEET);
                cmd
            }
        };
        cmd.arg("up")
            .args(args)
            .args(["--run", &self.name])
            .arg("--events")
            .arg(self.file("events.jsonl"))
            .env("FLEET_RUN_DIR", &self.base)
            .stdout(Stdio::null())
            .stderr(log);
        for (k, v) in env {
            cmd.env(k, v);
        }
        self.child = Some(cmd.spawn().unwrap());
    }

    /// Everything `fleet up` and its children wrote to stderr so far.
    pub fn log(&self) -> String {
        std::fs::read_to_string(self.file("up.log")).unwrap_or_default()
    }

    /// Waits for `fleet up` to end, up to [`DEADLINE`].
    pub fn wait(&mut self) -> ExitStatus {
        let child = self.child.as_mut().unwrap();
        let started = Instant::now();
        loop {
            if let Some(status) = child.try_wait().unwrap() {
                return status;
            }
            assert!(
                started.elapsed() < DEADLINE,
                "the run did not end in time; log:\n{}",
                self.log()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// The summary `fleet up --summary <run dir>/summary.json` wrote.
    pub fn summary(&self) -> serde_json::Value {
        let text = std::fs::read_to_string(self.file("summary.json"))
            .unwrap_or_else(|e| panic!("no summary ({e}); log:\n{}", self.log()));
        serde_json::from_str(&text).unwrap()
    }

    /// The events `fleet up --events` wrote so far (a line still being written is left out).
    pub fn events(&self) -> Vec<serde_json::Value> {
        let text = std::fs::read_to_string(self.file("events.jsonl")).unwrap_or_default();
        text.lines()
            .filter_map(|l| serde_json::from_str(l).ok())
            .collect()
    }

    /// The robots (1-based) that have had an event of `kind` so far.
    pub fn robots_with(&self, kind: &str) -> std::collections::BTreeSet<u64> {
        self.events()
            .iter()
            .filter(|e| e["event"] == kind)
            .filter_map(|e| e["robot"].as_u64())
            .collect()
    }

    /// Whether `fleet up` has exited (it is a zombie until the test reaps it).
    pub fn supervisor_exited(&self) -> bool {
        let Some(child) = &self.child else {
            return false;
        };
        std::fs::read_to_string(format!("/proc/{}/stat", child.id())).map_or(true, |stat| {
            stat.rsplit(')')
                .next()
                .is_some_and(|rest| rest.trim_start().starts_with('Z'))
        })
    }

    /// Waits until the run has had an event for which `pred` holds (failing at once if the
    /// run ends without it).
    pub fn wait_for_event(&self, what: &str, pred: impl Fn(&serde_json::Value) -> bool) {
        let started = Instant::now();
        while !self.events().iter().any(&pred) {
            assert!(
                !self.supervisor_exited() || self.events().iter().any(&pred),
                "fleet up ended without an event {what}; events:\n{}\nlog:\n{}",
                std::fs::read_to_string(self.file("events.jsonl")).unwrap_or_default(),
                self.log()
            );
            assert!(
                started.elapsed() < DEADLINE,
                "no event {what} in time; events:\n{}\nlog:\n{}",
                std::fs::read_to_string(self.file("events.jsonl")).unwrap_or_default(),
                self.log()
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Waits until robot `robot` has had an event of `kind`.
    pub fn wait_for_robot_event(&self, kind: &str, robot: u64) {
        self.wait_for_event(&format!("{kind} of robot {robot}"), |e| {
            e["event"] == kind && e["robot"] == robot
        });
    }

    /// Waits until the log has a line for which `pred` holds.
    pub fn wait_for_line(&self, what: &str, pred: impl Fn(&str) -> bool) {
        let started = Instant::now();
        while !self.log().lines().any(&pred) {
            assert!(
                started.elapsed() < DEADLINE,
                "no log line {what} in time; log:\n{}",
                self.log()
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Waits until the clock runs and a robot follows its path.
    pub fn wait_until_moving(&self) {
        self.wait_for_event("of a robot moving", |e| e["event"] == "moving");
    }

    /// The live process of robot `id` (waits for it to exist).
    pub fn robot_pid(&self, id: usize) -> u32 {
        let id = id.to_string();
        let started = Instant::now();
        loop {
            if let Some(&pid) = processes_of(&self.name, &["--id", &id]).first() {
                return pid;
            }
            assert!(started.elapsed() < DEADLINE, "robot {id} never started");
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// The run's simulator process (waits for it to exist).
    pub fn sim_pid(&self) -> u32 {
        let started = Instant::now();
        loop {
            let sims: Vec<u32> = processes_of(&self.name, &[])
                .into_iter()
                .filter(|pid| {
                    std::fs::read(format!("/proc/{pid}/cmdline")).is_ok_and(|c| {
                        c.split(|&b| b == 0)
                            .next()
                            .is_some_and(|a| a.ends_with(b"fleet-sim"))
                    })
                })
                .collect();
            if let Some(&pid) = sims.first() {
                return pid;
            }
            assert!(started.elapsed() < DEADLINE, "the simulator never started");
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// Waits until no process of the run is left.
    pub fn wait_for_no_processes(&self, within: Duration) -> bool {
        let started = Instant::now();
        while !processes_of(&self.name, &[]).is_empty() {
            if started.elapsed() > within {
                return false;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        true
    }

    /// The run's files in /dev/shm.
    pub fn shm_files(&self) -> usize {
        RunNamespace::in_base(&self.base, &self.name)
            .unwrap()
            .shm_files()
            .len()
    }
}

// What the tests of whole runs share: starting one, and what its trace and `fleet plan` say.

/// Runs `config` (`fleet up`) at a high speed as `run`, with its summary and trace in the run's folder;
/// returns the exit code and the summary.
pub fn run_config_as(mut run: Run, config: &Path, extra: &[&str]) -> (i32, serde_json::Value, Run) {
    let summary = run.file("summary.json");
    let trace = run.file("run.trace");
    let mut args = vec![
        config.to_str().unwrap(),
        "--speed",
        "25",
        "--summary",
        summary.to_str().unwrap(),
        "--trace",
        trace.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    run.start(&args, &[]);
    let code = run.wait().code().unwrap_or(-1);
    let stderr = run.log();
    assert!(
        run.file("summary.json").exists(),
        "no summary; exit {code}; stderr:\n{stderr}"
    );
    assert_eq!(run.shm_files(), 0, "fleet up left shared memory behind");
    let summary = run.summary();
    (code, summary, run)
}

/// The log lines of a run that tell of contact, for a failing test to show.
pub fn contacts(run: &Run) -> String {
    let log = run.log();
    let lines: Vec<&str> = log.lines().filter(|l| l.contains("collision")).collect();
    lines.join("\n")
}

/// The final epoch's path of every robot, as the simulator received them.
pub fn published_paths(run: &Run, robots: usize) -> Vec<Vec<[u32; 2]>> {
    let trace = fleet::sim::read_trace(&run.file("run.trace")).unwrap();
    let mut paths = vec![(0u32, Vec::new()); robots];
    for p in &trace.plans {
        let slot = &mut paths[p.robot - 1];
        if p.epoch >= slot.0 {
            *slot = (p.epoch, p.cells.clone());
        }
    }
    paths.into_iter().map(|(_, c)| c).collect()
}

/// `fleet plan`'s paths for the same instance (an unsolved robot: its start cell).
pub fn planned_paths(args: &[&str]) -> Vec<Vec<[u32; 2]>> {
    let out = Command::new(FLEET)
        .arg("plan")
        .args(args)
        .args(["--out", "-"])
        .output()
        .unwrap();
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    serde_json::from_value(json["paths"].clone()).unwrap()
}

pub fn same_paths(published: &[Vec<[u32; 2]>], planned: &[Vec<[u32; 2]>]) {
    assert_eq!(published.len(), planned.len());
    for (r, (a, b)) in published.iter().zip(planned).enumerate() {
        // A no-path record has no cells in the trace; fleet plan writes the start cell.
        if a.is_empty() {
            assert_eq!(b.len(), 1, "robot {} has no path only on the bus", r + 1);
        } else {
            assert_eq!(
                a,
                b,
                "robot {}'s published path differs from fleet plan",
                r + 1
            );
        }
    }
}

/// The first `robots` agents of a MovingAI scenario as a fleet config in `run`'s folder.
pub fn movingai_config(run: &Run, map: &str, scen: &str, robots: usize) -> PathBuf {
    let map = repo(map);
    let text = std::fs::read_to_string(repo(scen)).unwrap();
    let mut out = format!("name = \"movingai-{robots}\"\n[map]\nfile = {:?}\n", map);
    for line in text.lines().skip(1).take(robots) {
        let f: Vec<&str> = line.split('\t').collect();
        out.push_str(&format!(
            "[[robots]]\nstart = [{}, {}]\ngoal = [{}, {}]\n",
            f[4], f[5], f[6], f[7]
        ));
    }
    let path = run.file(&format!("movingai-{robots}.toml"));
    std::fs::write(&path, out).unwrap();
    path
}

impl Drop for Run {
    fn drop(&mut self) {
        if let Some(child) = &mut self.child {
            let _ = child.kill();
            let _ = child.wait();
        }
        // A supervisor killed by the test (or above) leaves its children running.
        for pid in processes_of(&self.name, &[]) {
            signal(pid, libc::SIGCONT);
            signal(pid, libc::SIGKILL);
        }
        let _ = self.wait_for_no_processes(Duration::from_secs(10));
        if let Ok(ns) = RunNamespace::in_base(&self.base, &self.name) {
            ns.remove();
        }
        let _ = std::fs::remove_dir_all(&self.base);
    }
}

// What the fault and trust tests share: a run of a repository config, and its outcome.

/// 32 robots on random-32-32-10: enough traffic for a fault to meet.
pub const CITY: &str = "configs/random-32-32-10-32.toml";
/// The simulator's info lines say who was declared lost and why; the rest only warnings.
pub const LOG_FILTER: &str = "warn,fleet::runtime::sim=info";

/// How the fault tests start a run: a config of the repository at a speed, the summary in
/// the run's directory, the simulator's log lines, and `env`.
pub trait FaultRun {
    fn up(&mut self, config: &str, speed: &str, extra: &[&str], env: &[(&str, &str)]) {
        self.up_under(&[], config, speed, extra, env);
    }

    /// [`FaultRun::up`] with `fleet up` started by `wrapper` (see [`Run::start_under`]).
    fn up_under(
        &mut self,
        wrapper: &[&str],
        config: &str,
        speed: &str,
        extra: &[&str],
        env: &[(&str, &str)],
    );
}

impl FaultRun for Run {
    fn up_under(
        &mut self,
        wrapper: &[&str],
        config: &str,
        speed: &str,
        extra: &[&str],
        env: &[(&str, &str)],
    ) {
        let config = repo(config);
        let summary = self.file("summary.json");
        let mut args = vec![
            config.to_str().unwrap(),
            "--speed",
            speed,
            "--summary",
            summary.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let mut env = env.to_vec();
        env.push(("RUST_LOG", LOG_FILTER));
        self.start_under(wrapper, &args, &env);
    }
}

pub fn ids(value: &serde_json::Value) -> Vec<u64> {
    value
        .as_array()
        .map(|a| a.iter().filter_map(|v| v.as_u64()).collect())
        .unwrap_or_default()
}

pub fn detail(summary: &serde_json::Value, id: usize, key: &str) -> u64 {
    summary["details"][id - 1][key].as_u64().unwrap()
}

/// 0 collisions and the robots in `lost` lost, every other robot at its goal.
pub fn assert_outcome(run: &Run, summary: &serde_json::Value, lost: &[u64]) {
    let log = run.log();
    assert_eq!(summary["collisions"], 0, "collisions; log:\n{log}");
    let robots = summary["robots"].as_u64().unwrap();
    assert_eq!(ids(&summary["lost"]), lost, "lost robots; log:\n{log}");
    assert_eq!(
        summary["reached"].as_u64().unwrap(),
        robots - lost.len() as u64,
        "every robot that is not lost reaches its goal; log:\n{log}"
    );
    assert_eq!(ids(&summary["unreachable"]), Vec::<u64>::new());
}
