//! The run namespace: every run has its own iceoryx2 prefix and root path, written into a
//! config file under the run directory, which every process of the run loads first. Runs (and
//! parallel tests) therefore never see each other's services, and a run's shared-memory files
//! can be found and removed by their prefix.
//!
//! The run folder is its user's alone (mode 0700); in it lie the run's secret (see
//! [`crate::protocol::admission`]) and the hub file, which names the process that speaks to
//! the robots as the simulator of the run (robots trust no other world publisher).

use std::path::{Path, PathBuf};

use std::io::{Read, Write};
use std::os::unix::fs::{DirBuilderExt, OpenOptionsExt};

use iceoryx2::config::Config;
use iceoryx2::prelude::{FilePath, SemanticString};

use crate::protocol::RunSecret;

use super::{cause_of, BusError};

/// Where the run directories live unless `FLEET_RUN_DIR` says otherwise.
pub const DEFAULT_RUN_BASE: &str = "/tmp/fleet-runs";

/// Where POSIX shared memory appears as files on Linux.
const SHM_DIR: &str = "/dev/shm";

/// One run's namespace on this host.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunNamespace {
    /// The run's name, as given to `--run`.
    pub name: String,
    /// `<base>/<name>/`: the config file, the iceoryx2 root path, and whatever the run writes.
    pub dir: PathBuf,
    /// Every shared-memory file of the run starts with it.
    pub prefix: String,
}

impl RunNamespace {
    /// The namespace of the run called `name`, under `base` (or [`DEFAULT_RUN_BASE`]). Every
    /// process started with the same name and base computes the same namespace, so no process
    /// has to be first. Names are 1 to 64 of `A-Z a-z 0-9 _ -`.
    pub fn for_run(name: &str, base: Option<&Path>) -> Result<Self, BusError> {
        let base = base.map_or_else(|| PathBuf::from(DEFAULT_RUN_BASE), Path::to_path_buf);
        Self::in_base(&base, name)
    }

    pub fn in_base(base: &Path, name: &str) -> Result<Self, BusError> {
        let valid = !name.is_empty()
            && name.len() <= 64
            && name
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
        if !valid {
            return Err(BusError::BadRunName {
                name: name.to_string(),
            });
        }
        let dir = base.join(name);
        // The prefix is short (iceoryx2 file names are limited) and depends on the directory,
        // so that two bases with the same run name do not share memory either.
        let prefix = format!("fl{:012x}_", fnv1a(dir.to_string_lossy().as_bytes()) >> 16);
        Ok(Self {
            name: name.to_string(),
            dir,
            prefix,
        })
    }

    pub fn config_file(&self) -> PathBuf {
        self.dir.join("iceoryx2.toml")
    }

    fn root_path(&self) -> PathBuf {
        self.dir.join("iox2")
    }

    /// Writes the run's iceoryx2 config file (if it is not there yet) and makes it this
    /// process's global iceoryx2 config. Must run before any node is created: iceoryx2 reads
    /// its global config once, and an internal cleanup path uses only that one.
    pub fn enter(&self) -> Result<Config, BusError> {
        let file = self.config_file();
        if !file.exists() {
            self.write_config()?;
        }
        let path =
            FilePath::new(file.to_string_lossy().as_bytes()).map_err(|e| BusError::Config {
                path: file.clone(),
                source: cause_of(e),
            })?;
        let config =
            Config::setup_global_config_from_file(&path).map_err(|e| BusError::Config {
                path: file.clone(),
                source: cause_of(e),
            })?;
        if config.global.prefix.as_bytes() != self.prefix.as_bytes() {
            return Err(BusError::ConfigInUse { path: file });
        }
        Ok(config.clone())
    }

    /// A config for this namespace without touching the process's global config (for
    /// in-process tests that open several namespaces).
    pub fn config(&self) -> Result<Config, BusError> {
        let mut config = Config::default();
        config.global.prefix =
            iceoryx2::prelude::FileName::new(self.prefix.as_bytes()).map_err(|e| {
                BusError::Config {
                    path: self.config_file(),
                    source: cause_of(e),
                }
            })?;
        let root = self.root_dir_string();
        let root = iceoryx2::prelude::Path::new(root.as_bytes()).map_err(|e| BusError::Config {
            path: self.config_file(),
            source: cause_of(e),
        })?;
        config.global.set_root_path(&root);
        Ok(config)
    }

    fn root_dir_string(&self) -> String {
        format!("{}/", self.root_path().display())
    }

    fn io(&self) -> impl Fn(std::io::Error) -> BusError + '_ {
        |source| BusError::RunDir {
            path: self.dir.clone(),
            source,
        }
    }

    /// Makes the run folder (the user's alone) and its secret, if they are not there yet.
    fn prepare(&self) -> Result<(), BusError> {
        let io = self.io();
        if let Some(base) = self.dir.parent() {
            std::fs::create_dir_all(base).map_err(&io)?;
        }
        match std::fs::DirBuilder::new().mode(0o700).create(&self.dir) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
            Err(e) => return Err(io(e)),
        }
        std::fs::DirBuilder::new()
            .recursive(true)
            .mode(0o700)
            .create(self.root_path())
            .map_err(&io)?;
        if !self.secret_file().exists() {
            let mut bytes = [0u8; 16];
            std::fs::File::open("/dev/urandom")
                .and_then(|mut f| f.read_exact(&mut bytes))
                .map_err(&io)?;
            // Created whole under a private name and linked in: the first process's secret
            // stands, and nobody reads half of one.
            let tmp = self.dir.join(format!(".secret.{}", std::process::id()));
            std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .mode(0o600)
                .open(&tmp)
                .and_then(|mut f| f.write_all(&bytes))
                .map_err(&io)?;
            let linked = std::fs::hard_link(&tmp, self.secret_file());
            let _ = std::fs::remove_file(&tmp);
            match linked {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
                Err(e) => return Err(io(e)),
            }
        }
        Ok(())
    }

    fn secret_file(&self) -> PathBuf {
        self.dir.join("secret")
    }

    /// The run's secret (see [`crate::protocol::admission`]).
    pub fn secret(&self) -> Result<RunSecret, BusError> {
        let mut bytes = [0u8; 16];
        std::fs::File::open(self.secret_file())
            .and_then(|mut f| f.read_exact(&mut bytes))
            .map_err(self.io())?;
        Ok(RunSecret(bytes))
    }

    fn hub_file(&self) -> PathBuf {
        self.dir.join("hub.pid")
    }

    /// Names this process as the run's hub (the simulator, or a host's bridge): the process
    /// whose world and schedule the robots of this folder trust. Refused when another live
    /// process is the hub already.
    pub fn become_hub(&self) -> Result<(), BusError> {
        if let Some(pid) = self.hub() {
            if pid != std::process::id() && super::process_alive(pid) {
                return Err(BusError::HubTaken { pid });
            }
        }
        let tmp = self.dir.join(format!(".hub.pid.{}", std::process::id()));
        std::fs::write(&tmp, std::process::id().to_string()).map_err(self.io())?;
        std::fs::rename(&tmp, self.hub_file()).map_err(self.io())
    }

    /// The run's hub, if one has named itself.
    pub fn hub(&self) -> Option<u32> {
        std::fs::read_to_string(self.hub_file())
            .ok()
            .and_then(|t| t.trim().parse().ok())
    }

    /// Claims the run's name for a new run (`fleet up`): refused when a process of the run
    /// still lives (its name is in use), and a folder a dead run left is cleared first.
    pub fn claim(&self) -> Result<(), BusError> {
        if self.dir.exists() {
            let live = self.live_nodes();
            let hub = self.hub().filter(|&pid| super::process_alive(pid));
            if live > 0 || hub.is_some() {
                return Err(BusError::RunInUse {
                    name: self.name.clone(),
                    processes: live.max(1),
                });
            }
            self.remove();
        }
        Ok(())
    }

    /// How many live iceoryx2 nodes the run has.
    fn live_nodes(&self) -> usize {
        let Ok(config) = self.config() else {
            return 0;
        };
        let mut live = 0;
        let _ = iceoryx2::node::Node::<iceoryx2::service::ipc::Service>::list(&config, |state| {
            if matches!(state, iceoryx2::node::NodeState::Alive(_)) {
                live += 1;
            }
            iceoryx2::prelude::CallbackProgression::Continue
        });
        live
    }

    fn write_config(&self) -> Result<(), BusError> {
        let io = self.io();
        self.prepare()?;
        let text = format!(
            "# iceoryx2 config of the fleet run `{}`, generated; every process of the run loads it.\n\
             [global]\nprefix = \"{}\"\nroot-path = \"{}\"\n",
            self.name,
            self.prefix,
            self.root_dir_string()
        );
        // Written to a private name and renamed, so that a process starting at the same moment
        // never reads half a file.
        let tmp = self
            .dir
            .join(format!(".iceoryx2.toml.{}", std::process::id()));
        std::fs::write(&tmp, text).map_err(&io)?;
        std::fs::rename(&tmp, self.config_file()).map_err(io)
    }

    /// The run's files in /dev/shm.
    pub fn shm_files(&self) -> Vec<PathBuf> {
        let Ok(entries) = std::fs::read_dir(SHM_DIR) else {
            return Vec::new();
        };
        entries
            .flatten()
            .filter(|e| {
                e.file_name()
                    .as_encoded_bytes()
                    .starts_with(self.prefix.as_bytes())
            })
            .map(|e| e.path())
            .collect()
    }

    /// Removes the run's shared-memory files and its directory. Call it only when no process
    /// of the run is left. Returns how many shared-memory files were removed.
    pub fn remove(&self) -> usize {
        let files = self.shm_files();
        let removed = files
            .iter()
            .filter(|f| std::fs::remove_file(f).is_ok())
            .count();
        let _ = std::fs::remove_dir_all(&self.dir);
        removed
    }
}

fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_checked_and_prefixes_differ() {
        let base = Path::new("/tmp/x");
        assert!(RunNamespace::in_base(base, "a/b").is_err());
        assert!(RunNamespace::in_base(base, "").is_err());
        let a = RunNamespace::in_base(base, "a").unwrap();
        let b = RunNamespace::in_base(base, "b").unwrap();
        assert_ne!(a.prefix, b.prefix);
        assert_eq!(a, RunNamespace::in_base(base, "a").unwrap());
        assert!(a.prefix.len() < 20);
    }
}
