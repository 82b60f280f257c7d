//! The supervisor's child processes.

use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus};
use std::time::{Duration, Instant};

use crate::runtime::RuntimeError;

/// Finds `name` next to the running executable (cargo puts all of a package's binaries in one
/// directory; an installation does the same). Test binaries live one level down, in deps/.
pub fn sibling_binary(name: &str) -> Result<PathBuf, RuntimeError> {
    let exe = std::env::current_exe()
        .map_err(|e| RuntimeError::Usage(format!("cannot find the running executable: {e}")))?;
    let dir = exe.parent().map(PathBuf::from).unwrap_or_default();
    let candidates = [dir.join(name), dir.join("..").join(name)];
    candidates
        .iter()
        .find(|p| p.is_file())
        .cloned()
        .ok_or_else(|| {
            RuntimeError::Usage(format!(
                "cannot find `{name}` next to {}; build all binaries (cargo build --bins)",
                exe.display()
            ))
        })
}

/// The processes a supervisor started, by name. Dropping it kills whatever still runs.
#[derive(Default)]
pub struct Children {
    running: Vec<(String, Child)>,
    exited: Vec<(String, ExitStatus)>,
    /// How many of `exited` [`Children::newly_exited`] has handed out.
    reported: usize,
}

impl Children {
    pub fn spawn(&mut self, name: &str, command: &mut Command) -> Result<(), RuntimeError> {
        let child = command.spawn().map_err(|e| {
            RuntimeError::Usage(format!(
                "cannot start {name} ({:?}): {e}",
                command.get_program()
            ))
        })?;
        self.running.push((name.to_string(), child));
        Ok(())
    }

    /// Reaps children that have exited; returns the exit status of `name` if it has.
    pub fn exited(&mut self, name: &str) -> Option<ExitStatus> {
        self.reap();
        self.exited
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, status)| *status)
    }

    /// Children that exited since the last call, with their exit status.
    pub fn newly_exited(&mut self) -> Vec<(String, ExitStatus)> {
        self.reap();
        let new = self.exited[self.reported..].to_vec();
        self.reported = self.exited.len();
        new
    }

    /// The process ids of the running children whose name starts with `prefix`.
    pub fn pids(&self, prefix: &str) -> Vec<(String, u32)> {
        self.running
            .iter()
            .filter(|(n, _)| n.starts_with(prefix))
            .map(|(n, c)| (n.clone(), c.id()))
            .collect()
    }

    fn reap(&mut self) {
        let mut i = 0;
        while i < self.running.len() {
            match self.running[i].1.try_wait() {
                Ok(Some(status)) => {
                    let (name, _) = self.running.swap_remove(i);
                    self.exited.push((name, status));
                }
                _ => i += 1,
            }
        }
    }

    /// Waits up to `grace` for every child to exit by itself.
    pub fn wait_all(&mut self, grace: Duration) {
        let deadline = Instant::now() + grace;
        loop {
            self.reap();
            if self.running.is_empty() || Instant::now() >= deadline {
                return;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// SIGKILLs and reaps every child still running.
    pub fn kill_all(&mut self) {
        for (name, child) in &mut self.running {
            tracing::warn!(process = %name, "still running at the end of the run; killing it");
            let _ = child.kill();
            if let Ok(status) = child.wait() {
                self.exited.push((name.clone(), status));
            }
        }
        self.running.clear();
    }

    /// The resident set size (KiB, from /proc) of every running robot process.
    pub fn robot_rss_kib(&self) -> Vec<u64> {
        self.running
            .iter()
            .filter(|(name, _)| name.starts_with("fleet-robot"))
            .filter_map(|(_, child)| {
                let status =
                    std::fs::read_to_string(format!("/proc/{}/status", child.id())).ok()?;
                let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
                line.split_whitespace().nth(1)?.parse().ok()
            })
            .collect()
    }

    /// Children that exited with a failure: name and exit code (`None` when killed).
    pub fn failures(&self) -> Vec<(String, Option<i32>)> {
        self.exited
            .iter()
            .filter(|(_, s)| !s.success())
            .map(|(n, s)| (n.clone(), s.code()))
            .collect()
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        for (_, child) in &mut self.running {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}
