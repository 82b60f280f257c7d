//! What a run needs of the machine, checked before it starts: open files (the simulator holds
//! a few for every robot) and room in /dev/shm. A run that would hit a limit half-way is
//! refused with the limit and the fix, instead of dying in a restart loop. A process that
//! runs into one all the same (another program took the room) says which ([`exhausted`],
//! [`explain_bus_errors`]).

use super::RuntimeError;

/// Open files the simulator of a run of `robots` robots holds: measured 465 at 32 robots and
/// 881 at 64 (13 a robot: its report and path connections and its doorbell), with room.
pub fn files_needed(robots: usize) -> u64 {
    64 + 16 * robots as u64
}

/// Bytes of /dev/shm a run touches, at most: every schedule sample of the pool written with
/// a whole table (64 bytes a map cell), the world samples, and each robot's ports.
pub fn shm_needed(robots: usize, cells: usize) -> u64 {
    let schedule = crate::protocol::HUB_POOL_SAMPLES as u64 * cells as u64 * 64;
    let world = crate::protocol::HUB_POOL_SAMPLES as u64 * robots as u64 * 64;
    schedule + world + robots as u64 * 256 * 1024
}

/// Open files a robot process holds: 59 whatever the size of the fleet (its five ports'
/// files and connections; tests/runtime.rs checks the bound), with room.
pub const ROBOT_FILES_NEEDED: u64 = 96;

/// Raises this process's soft limit of open files to its hard limit (the run's processes
/// inherit it), and refuses a run whose simulator, with `robots` robots, needs more.
pub fn raise_file_limit(robots: usize) -> Result<(), RuntimeError> {
    let needed = files_needed(robots);
    raise_file_limit_for(
        needed,
        &format!("{robots} robots need about {needed} open files in the simulator"),
    )
}

/// The same for a robot process, which needs [`ROBOT_FILES_NEEDED`] files: one started by
/// hand under a low limit (a shell's `ulimit -n` of 64, say) raises it, or says at once that
/// it cannot, instead of failing on a port half-way in.
pub fn raise_robot_file_limit() -> Result<(), RuntimeError> {
    let needed = ROBOT_FILES_NEEDED;
    raise_file_limit_for(
        needed,
        &format!("a robot process needs about {needed} open files"),
    )
}

fn raise_file_limit_for(needed: u64, needs: &str) -> Result<(), RuntimeError> {
    use rustix::process::{getrlimit, setrlimit, Resource, Rlimit};
    let mut limit = getrlimit(Resource::Nofile);
    if limit.current < limit.maximum {
        let raised = Rlimit {
            current: limit.maximum,
            maximum: limit.maximum,
        };
        // Raising the soft limit up to the hard one is always allowed.
        if setrlimit(Resource::Nofile, raised).is_ok() {
            limit = raised;
        }
    }
    let shown = |l: Option<u64>| l.map_or("unlimited".to_string(), |v| v.to_string());
    if limit.current.is_some_and(|c| c < needed) {
        return Err(RuntimeError::Limit(format!(
            "{needs}, and the limit is {} (hard limit {}): raise it, e.g. `ulimit -Hn \
             {needed}` as root or in /etc/security/limits.conf, then `ulimit -n {needed}`",
            shown(limit.current),
            shown(limit.maximum)
        )));
    }
    Ok(())
}

/// Whether a CPU is free for one more busy process now, besides the caller and one other:
/// the processes running or waiting for a CPU (`procs_running` of /proc/stat, the caller
/// among them) are at most one more than the CPUs. `None` when /proc does not say.
pub fn cpu_to_spare() -> Option<bool> {
    let stat = std::fs::read_to_string("/proc/stat").ok()?;
    let running: usize = stat
        .lines()
        .find_map(|l| l.strip_prefix("procs_running "))?
        .trim()
        .parse()
        .ok()?;
    // Asked once: on Linux the answer reads the cgroup's files too.
    static CPUS: std::sync::OnceLock<Option<usize>> = std::sync::OnceLock::new();
    let cpus = (*CPUS.get_or_init(|| std::thread::available_parallelism().ok().map(|n| n.get())))?;
    Some(running <= cpus + 1)
}

/// Bytes free in /dev/shm for an unprivileged process (`None` if it cannot be read).
pub fn shm_free_bytes() -> Option<u64> {
    let stat = rustix::fs::statvfs("/dev/shm").ok()?;
    Some(stat.f_bavail * stat.f_frsize)
}

/// Refuses a run that would fill /dev/shm (a process whose shared memory cannot be backed
/// dies of SIGBUS when it touches it).
pub fn check_shm_space(robots: usize, cells: usize) -> Result<(), RuntimeError> {
    let Some(free) = shm_free_bytes() else {
        return Ok(());
    };
    let needed = shm_needed(robots, cells);
    if free < needed {
        return Err(RuntimeError::Limit(format!(
            "the run needs up to {} MB of shared memory and /dev/shm has {} MB free: free \
             some (old runs' files start with `fl`), or make it larger (mount -o \
             remount,size=... /dev/shm)",
            needed.div_ceil(1 << 20),
            free >> 20
        )));
    }
    Ok(())
}

/// A process within this many files of its limit has run out of file descriptors: iceoryx2
/// opens several files for one port, and a failed open leaves the others open.
const FILES_MARGIN: u64 = 16;

/// Below this much free space /dev/shm is full: no port's segment fits.
const SHM_MARGIN_BYTES: u64 = 1 << 20;

/// Which limit of the machine this process has run into, if any, as the end of its last
/// line: its open files (EMFILE) or /dev/shm's space (ENOSPC). iceoryx2's errors name neither
/// (a file limit comes out as, say, `UnableToCreatePortTag`), so a process whose bus failed
/// looks at both.
pub fn exhausted() -> Option<String> {
    let limit = rustix::process::getrlimit(rustix::process::Resource::Nofile).current;
    let open = std::fs::read_dir("/proc/self/fd").map(|d| d.count() as u64);
    if let (Some(limit), Ok(open)) = (limit, open) {
        if open + FILES_MARGIN >= limit {
            return Some(format!(
                "out of file descriptors (EMFILE: {open} open, the limit is {limit}): raise \
                 it with `ulimit -n` (fleet up raises it to the hard limit, `ulimit -Hn`)"
            ));
        }
    }
    match shm_free_bytes() {
        Some(free) if free < SHM_MARGIN_BYTES => Some(format!(
            "/dev/shm is full (ENOSPC: {} KB free): free it (old runs' files start with \
             `fl`) or make it larger (mount -o remount,size=... /dev/shm)",
            free >> 10
        )),
        _ => None,
    }
}

/// The last words of the process `name`, written by its SIGBUS handler.
static BUS_ERROR_NOTE: std::sync::OnceLock<Box<[u8]>> = std::sync::OnceLock::new();

/// Makes a SIGBUS of this process (shared memory the kernel could not back: /dev/shm full)
/// say so on standard error before the process dies of it, as it would have; `name` starts
/// the line. The exit status stays "killed by SIGBUS", which the supervisor explains too.
pub fn explain_bus_errors(name: &str) {
    let note = format!(
        "{name}: SIGBUS: shared memory could not be backed (/dev/shm is full or at its size \
         limit); free it or make it larger (mount -o remount,size=... /dev/shm)\n"
    );
    if BUS_ERROR_NOTE
        .set(note.into_bytes().into_boxed_slice())
        .is_err()
    {
        return;
    }
    // SAFETY: the handler only calls async-signal-safe functions (write, signal, raise) on
    // data set before it was installed.
    unsafe {
        let mut action: libc::sigaction = std::mem::zeroed();
        action.sa_sigaction = on_bus_error as *const () as libc::sighandler_t;
        action.sa_flags = libc::SA_RESETHAND;
        libc::sigemptyset(&mut action.sa_mask);
        libc::sigaction(libc::SIGBUS, &action, std::ptr::null_mut());
    }
}

extern "C" fn on_bus_error(signal: libc::c_int) {
    if let Some(note) = BUS_ERROR_NOTE.get() {
        // SAFETY: write(2) of a buffer that lives for the whole program.
        unsafe { libc::write(2, note.as_ptr().cast(), note.len()) };
    }
    // SA_RESETHAND has put the default action back: the signal kills the process now (a
    // fault would also come back when the instruction runs again).
    // SAFETY: raise is async-signal-safe.
    unsafe { libc::raise(signal) };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_file_limit_is_raised_to_the_hard_limit_and_a_fleet_beyond_it_is_refused() {
        raise_file_limit(8).unwrap();
        let limit = rustix::process::getrlimit(rustix::process::Resource::Nofile);
        assert_eq!(limit.current, limit.maximum);
        if let Some(hard) = limit.maximum {
            let e = raise_file_limit(hard as usize / 8).unwrap_err().to_string();
            assert!(e.contains("open files") && e.contains("ulimit"), "{e}");
        }
    }

    #[test]
    fn nothing_is_exhausted_here_and_a_process_at_its_file_limit_says_so() {
        assert_eq!(exhausted(), None);
        // Filling the file table is left to the integration test (a process of its own).
    }

    #[test]
    fn a_run_larger_than_dev_shm_is_refused() {
        assert!(check_shm_space(8, 1024).is_ok());
        let e = check_shm_space(100_000_000, 1024).unwrap_err().to_string();
        assert!(e.contains("/dev/shm"), "{e}");
    }
}
