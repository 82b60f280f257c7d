//! What a run needs of the machine, checked before it starts: open files (the simulator holds
//! a few for every robot) and room in /dev/shm. A run that would hit a limit half-way is
//! refused with the limit and the fix, instead of dying in a restart loop.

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

/// Raises this process's soft limit of open files to its hard limit (the run's processes
/// inherit it), and refuses a run that needs more than that.
pub fn raise_file_limit(robots: usize) -> Result<(), RuntimeError> {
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
    let needed = files_needed(robots);
    let shown = |l: Option<u64>| l.map_or("unlimited".to_string(), |v| v.to_string());
    if limit.current.is_some_and(|c| c < needed) {
        return Err(RuntimeError::Limit(format!(
            "{robots} robots need about {needed} open files in the simulator, and the limit \
             is {} (hard limit {}): raise it, e.g. `ulimit -Hn {needed}` as root or in \
             /etc/security/limits.conf, then `ulimit -n {needed}`",
            shown(limit.current),
            shown(limit.maximum)
        )));
    }
    Ok(())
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
    fn a_run_larger_than_dev_shm_is_refused() {
        assert!(check_shm_space(8, 1024).is_ok());
        let e = check_shm_space(100_000_000, 1024).unwrap_err().to_string();
        assert!(e.contains("/dev/shm"), "{e}");
    }
}
