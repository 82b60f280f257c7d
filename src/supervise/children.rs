//! The supervisor's child processes.

use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus};
use std::time::{Duration, Instant};

use crate::runtime::RuntimeError;

/// Finds `name` next to the running executable (cargo puts all of a package's binaries in one
/// directory; an installation does the same). Test binaries live one level down, in deps/.
pub fn sibling_binary(name: &str) -> Result<PathBuf, RuntimeError> {
    let missing = |beside: PathBuf| RuntimeError::MissingBinary {
        name: name.to_string(),
        beside,
    };
    let exe = std::env::current_exe().map_err(|_| missing(PathBuf::from("this program")))?;
    let dir = exe.parent().map(PathBuf::from).unwrap_or_default();
    let candidates = [dir.join(name), dir.join("..").join(name)];
    candidates
        .iter()
        .find(|p| p.is_file())
        .cloned()
        .ok_or_else(|| missing(exe.clone()))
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
        let child = command.spawn().map_err(|source| RuntimeError::Spawn {
            name: name.to_string(),
            program: PathBuf::from(command.get_program()),
            source,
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

    /// How many children are still running (as last reaped).
    pub fn running_count(&self) -> usize {
        self.running.len()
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

    /// Sends SIGINT to every running child, as Ctrl-C on the terminal would: it reaches a
    /// child in a session of its own (see `own_session`), which the terminal's signal
    /// misses, and every child when the supervisor alone was signalled.
    pub fn interrupt_all(&self) {
        for (_, child) in &self.running {
            send_sigint(child);
        }
    }

    /// SIGKILLs and reaps every child still running; `expected` when the run was
    /// interrupted, which makes it news rather than a warning.
    pub fn kill_all(&mut self, expected: bool) {
        for (name, child) in &mut self.running {
            if expected {
                tracing::info!(process = %name, "still running at the end of the run; killing it");
            } else {
                tracing::warn!(process = %name, "still running at the end of the run; killing it");
            }
            let _ = child.kill();
            if let Ok(status) = child.wait() {
                self.exited.push((name.clone(), status));
            }
        }
        self.running.clear();
    }

    /// The memory of every running robot process, from /proc.
    pub fn robot_memory(&self) -> Vec<ProcessMemory> {
        self.running
            .iter()
            .filter(|(name, _)| name.starts_with("fleet-robot"))
            .filter_map(|(_, child)| ProcessMemory::of(child.id()))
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

/// The child is not reaped yet (it is among the running), so its pid names it and no other
/// process.
fn send_sigint(child: &std::process::Child) {
    use rustix::process::{kill_process, Pid, Signal};
    let _ = kill_process(Pid::from_child(child), Signal::INT);
}

impl Drop for Children {
    fn drop(&mut self) {
        for (_, child) in &mut self.running {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// Starts `command` in a session of its own. Linux's autogroup scheduler shares the CPU
/// fairly between sessions first, and between the processes of a session after that: the
/// simulator alone in its session gets up to half of a loaded machine against every robot
/// process together, instead of one share in N + 1. With 256 robots on two cores it had
/// 1 % of the CPU, went unheard for longer than robots wait for a live simulator, and the
/// run fell apart. (Without autogroup, or under a cgroup manager, nothing changes.)
pub(crate) fn own_session(command: &mut Command) -> &mut Command {
    use std::os::unix::process::CommandExt;
    // std has no safe way to start a child in a new session (`process_group` makes a new
    // group, which autogroup does not tell apart).
    // SAFETY: the hook runs in the forked child before exec and makes only the setsid(2)
    // system call, which is async-signal-safe, allocates nothing and takes no lock; it
    // cannot fail in a fresh child (not a group leader), and if it did the child would
    // merely stay in this session.
    unsafe {
        command.pre_exec(|| {
            let _ = rustix::process::setsid();
            Ok(())
        })
    }
}

/// How much memory one process holds, KiB. Resident pages of shared memory and of the
/// executable are counted in full by every process that maps them (RSS); the proportional
/// set size divides each shared page among the processes that map it, and private pages are
/// those no other process maps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ProcessMemory {
    pub rss_kib: u64,
    pub pss_kib: u64,
    pub private_kib: u64,
    /// Open file descriptors.
    pub fds: u64,
}

impl ProcessMemory {
    /// From /proc/PID/smaps_rollup; `None` if the process is gone or the kernel has no such
    /// file (before Linux 4.14).
    pub fn of(pid: u32) -> Option<Self> {
        let text = std::fs::read_to_string(format!("/proc/{pid}/smaps_rollup")).ok()?;
        let fds = std::fs::read_dir(format!("/proc/{pid}/fd")).map_or(0, |d| d.count() as u64);
        Self::parse_smaps_rollup(&text).map(|m| Self { fds, ..m })
    }

    /// The totals of an smaps_rollup text; `None` without an `Rss:` line.
    pub fn parse_smaps_rollup(text: &str) -> Option<Self> {
        let mut memory = Self::default();
        let mut saw_rss = false;
        for line in text.lines() {
            let mut words = line.split_whitespace();
            let (Some(key), Some(Ok(kib))) = (words.next(), words.next().map(str::parse::<u64>))
            else {
                continue;
            };
            match key {
                "Rss:" => {
                    memory.rss_kib = kib;
                    saw_rss = true;
                }
                "Pss:" => memory.pss_kib = kib,
                "Private_Clean:" | "Private_Dirty:" => memory.private_kib += kib,
                _ => {}
            }
        }
        saw_rss.then_some(memory)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smaps_rollup_totals_are_read_and_private_pages_are_clean_plus_dirty() {
        let text = "55d0c0000000-7ffd00000000 ---p 00000000 00:00 0    [rollup]\n\
                    Rss:               12980 kB\n\
                    Pss:                4566 kB\n\
                    Pss_Dirty:          4500 kB\n\
                    Shared_Clean:       7000 kB\n\
                    Private_Clean:       100 kB\n\
                    Private_Dirty:      3400 kB\n";
        let m = ProcessMemory::parse_smaps_rollup(text).unwrap();
        assert_eq!(
            m,
            ProcessMemory {
                rss_kib: 12980,
                pss_kib: 4566,
                private_kib: 3500,
                fds: 0
            }
        );
        assert_eq!(ProcessMemory::parse_smaps_rollup("Pss: 10 kB\n"), None);
    }

    #[test]
    fn this_process_has_resident_memory_and_no_more_pss_than_rss() {
        let m = ProcessMemory::of(std::process::id()).expect("smaps_rollup of this process");
        assert!(m.rss_kib > 0);
        assert!(
            m.pss_kib <= m.rss_kib && m.private_kib <= m.rss_kib,
            "{m:?}"
        );
    }
}
