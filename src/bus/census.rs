//! Finding the run's dead processes: iceoryx2 keeps a node's files until someone removes
//! them, and lists the nodes whose process is gone as dead.

use iceoryx2::node::{NodeState, NodeView};
use iceoryx2::prelude::*;

use super::Config;

/// What [`super::Bus::node_census`] found.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct NodeCensus {
    pub alive: Vec<String>,
    /// Dead nodes whose leftovers were removed.
    pub dead: Vec<String>,
}

/// Lists the nodes of the run of `config`, removing what dead ones left behind (which gives
/// back the samples they held and the port slots they took).
pub(super) fn take<S: iceoryx2::service::Service>(config: &Config) -> NodeCensus {
    let mut census = NodeCensus::default();
    let _ = Node::<S>::list(config, |state| {
        match state {
            NodeState::Alive(view) => {
                if let Some(d) = view.details() {
                    census.alive.push(d.name().to_string());
                }
            }
            NodeState::Dead(view) => {
                let name = view
                    .details()
                    .as_ref()
                    .map(|d| d.name().to_string())
                    .unwrap_or_default();
                if view.try_remove_stale_resources().is_ok() {
                    census.dead.push(name);
                }
            }
            _ => {}
        }
        CallbackProgression::Continue
    });
    census
}

/// Whether the process `pid` runs: it has a `/proc` entry and is not a zombie. Cheap (one
/// small read), so the simulator checks every driver's process several times a second: a
/// killed robot is found within that, with 1000 robots as with 10, where listing iceoryx2's
/// nodes costs about 0.12 ms a node.
pub fn process_alive(pid: u32) -> bool {
    process_state(pid).is_some_and(state_is_alive)
}

/// Whether a process in the /proc state `state` runs (it is neither a zombie nor dead).
pub fn state_is_alive(state: char) -> bool {
    state != 'Z' && state != 'X'
}

/// The state letter of process `pid` in /proc (`R` running or waiting for a CPU, `S`
/// asleep, `D` in the kernel, `T` stopped, `Z` dead, ...); `None` when there is no such
/// process.
pub fn process_state(pid: u32) -> Option<char> {
    if pid == 0 {
        return None;
    }
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The state follows the command name, which is in parentheses and may hold spaces.
    let (_, rest) = stat.rsplit_once(')')?;
    rest.split_whitespace().next()?.chars().next()
}
