//! What a run reads of the simulator's truth, and how every output names it: the
//! privileged settings of an agent, its name in tables (`pose-memory [oracle target]`), and
//! the settings an agent cannot honour.

use anyhow::{bail, Result};

use super::AgentKind;
use crate::{MemoryOptions, Settings};

/// What reads the simulator's truth when `kind` is played with the memory options `m`
/// (`settings.memory`): one short label per privileged setting (`"oracle target"`), empty
/// for an honest run. Every output of a run names them ([`played_name`], the JSON's
/// `"privileged"` list).
pub fn privileged_labels(m: &MemoryOptions, kind: AgentKind) -> Vec<&'static str> {
    match kind {
        AgentKind::Oracle => vec!["true map"],
        AgentKind::Memory | AgentKind::Planner | AgentKind::PoseMemory => {
            navmem_mapnav::privileged_diagnostics(m.relocalize, m.target_node, m.exploration)
                .into_iter()
                .map(|(_, label)| label)
                .collect()
        }
        AgentKind::Random | AgentKind::Baseline | AgentKind::Control => Vec::new(),
    }
}

/// The agent's name in every table and report of a run with the memory options `m`: its
/// name, followed by what it reads of the truth where it does (`pose-memory [oracle
/// target]`).
pub fn played_name(m: &MemoryOptions, kind: AgentKind) -> String {
    let labels = privileged_labels(m, kind);
    if labels.is_empty() {
        kind.name().to_string()
    } else {
        format!("{} [{}]", kind.name(), labels.join(", "))
    }
}

/// Refuse settings that make no sense for `kind`, with the flag named: those the
/// pose-aware agent cannot honour (the memory options only change the memory agents, so
/// the agents compared beside them keep their meaning).
pub fn check_settings(settings: &Settings, kind: AgentKind) -> Result<()> {
    use crate::settings::{ExplorationStart, Relocalization};
    let m = &settings.memory;
    if kind == AgentKind::PoseMemory {
        if m.explore_from != ExplorationStart::EpisodeStart {
            bail!(
                "--agent pose-memory with --explore-from random: its odometry places every \
                 node relative to where the exploration began, so it explores from the \
                 episode's start (--explore-from start)"
            );
        }
        if m.relocalize != Relocalization::Sf {
            bail!(
                "--agent pose-memory with --relocalize: it locates itself by odometry and \
                 never relocalises with S_f (--relocalize applies to --agent memory and planner)"
            );
        }
    }
    Ok(())
}
