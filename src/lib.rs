//! fleet plans and runs collision-free paths for many mobile robots on a grid.
//!
//! Robots are planned in priority order, each around the space-time paths ("reservations") of
//! the robots above it. The planner is this library and the `fleet plan` command; the
//! decentralized runtime runs one OS process per robot over iceoryx2 shared memory.
//!
//! # Layout
//!
//! - [`map`]: grids, MovingAI `.map`/`.scen` files, fleet's TOML scenarios, BFS distances.
//! - [`plan`]: reservation table, SIPP, space-time A*, prioritized planning, LaCAM, the improvement step, the checker.
//! - [`control`]: differential-drive kinematics, the heading PID and the waypoint tracker.
//! - [`sim`]: the simulated world (bodies, walls, scripted obstacles), collisions, the trace.
//! - [`protocol`]: the bytes on the bus: message types, service names and settings, validation.
//! - [`bus`]: the iceoryx2 adapter (run namespace, ports, WaitSets, dead nodes); nothing else imports iceoryx2.
//! - [`robot`]: the robot agent's state machine: reservations, planning, execution.
//! - [`runtime`]: the `fleet-robot` and `fleet-sim` process loops (agent and world on the bus).
//! - [`supervise`]: `fleet up`'s supervisor: spawning, watching, the summary.
//! - [`solution_file`]: the solution file (JSON contract and Kei18's result.txt).
//! - [`trace`]: the run trace the simulator records and figures and replays read.
//! - [`render`]: map and space-time figures (SVG, PNG) and the self-contained HTML replay.
//! - [`cli`]: the `fleet` subcommands, each a function from parsed arguments to an exit code.
//!
//! Layers only import downward: `cli` → `solution_file` → `plan` → `map`.

pub mod bus;
pub mod cli;
pub mod control;
pub mod map;
pub mod plan;
pub mod protocol;
pub mod render;
pub mod robot;
pub mod runtime;
pub mod sim;
pub mod solution_file;
pub mod supervise;
pub mod trace;

/// Writes one line to standard error in a single write: `eprintln!` writes its pieces one
/// by one, and the lines of processes that share one stderr (a supervisor's children) then
/// interleave mid-line.
pub fn eprint_line(line: &str) {
    use std::io::Write;
    let mut text = String::with_capacity(line.len() + 1);
    text.push_str(line);
    text.push('\n');
    let _ = std::io::stderr().write_all(text.as_bytes());
}

/// Checks, before a long job, that its output file `path` can be written at its end: the
/// path is not a folder, its folder exists and takes a new file (a probe file, created and
/// removed: permissions, read-only file systems and full disks alike), and an existing file
/// opens for writing. `-` (standard output) always can. The error is one line naming the
/// path.
pub fn check_output_file(path: &std::path::Path) -> Result<(), String> {
    if path.as_os_str() == "-" {
        return Ok(());
    }
    let shown = path.display();
    if path.is_dir() {
        return Err(format!("{shown}: is a folder; the output must be a file"));
    }
    let folder = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => std::path::Path::new("."),
    };
    if !folder.is_dir() {
        return Err(format!("{shown}: there is no folder {}", folder.display()));
    }
    if path.exists() {
        return std::fs::OpenOptions::new()
            .append(true)
            .open(path)
            .map(drop)
            .map_err(|e| format!("{shown}: cannot write the file: {e}"));
    }
    let probe = folder.join(format!(".fleet-probe-{}", std::process::id()));
    match std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
    {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        Err(e) => Err(format!(
            "{shown}: cannot write in {}: {e}",
            folder.display()
        )),
    }
}

/// [`check_output_file`] for an output folder: creates it (and its parents) if need be and
/// checks that it takes a new file.
pub fn check_output_folder(dir: &std::path::Path) -> Result<(), String> {
    let shown = dir.display();
    std::fs::create_dir_all(dir).map_err(|e| format!("{shown}: cannot create the folder: {e}"))?;
    check_output_file(&dir.join("probe"))
        .map_err(|_| format!("{shown}: cannot write in the folder"))
}

#[cfg(test)]
mod output_checks {
    use super::*;

    #[test]
    fn an_output_path_that_cannot_be_written_is_named_before_the_work() {
        let base = std::env::temp_dir().join(format!("fleet-output-check-{}", std::process::id()));
        std::fs::create_dir_all(&base).unwrap();
        assert_eq!(check_output_file(std::path::Path::new("-")), Ok(()));
        assert_eq!(check_output_file(&base.join("new.json")), Ok(()));
        assert!(!base.join("new.json").exists(), "the check leaves no file");
        let missing = check_output_file(&base.join("no/such/dir/x.json")).unwrap_err();
        assert!(missing.contains("there is no folder"), "{missing}");
        let folder = check_output_file(&base).unwrap_err();
        assert!(folder.contains("is a folder"), "{folder}");
        assert_eq!(check_output_folder(&base.join("figs/a")), Ok(()));
        assert!(base.join("figs/a").is_dir());
        let under_a_file = base.join("file");
        std::fs::write(&under_a_file, "x").unwrap();
        assert_eq!(
            check_output_file(&under_a_file),
            Ok(()),
            "an existing file is rewritten"
        );
        assert!(check_output_folder(&under_a_file.join("figs")).is_err());
        assert!(check_output_file(&under_a_file.join("x.json")).is_err());
        assert_eq!(std::fs::read_to_string(&under_a_file).unwrap(), "x");
        std::fs::remove_dir_all(&base).unwrap();
    }
}
