//! # navmem-mapnav
//!
//! The paper's map-memory navigation, one concern a module: S_f as the memory graph's
//! similarity ([`place`]); the stage's networks, rules and diagnostic switches
//! ([`tools`]); one episode's memory built from the agent's own exploration
//! ([`episode_memory`]) by the shared exploration stage ([`stage`]); the memory agents
//! ([`agents`]: the memory-guided policy [`MemoryAgent`], the SPTM-style [`PlannerAgent`]
//! and their privileged [`Diagnostic`]); the pose-aware agent ([`pose`], [`pose_nav`]);
//! both in many episodes at once ([`batch`]); the simulator's record of an exploration
//! ([`exploration_map`]) and the training environment that hands the memory policy its
//! hint maps from a pool of explorer graphs ([`memory_env`]); and the diagnostics that
//! check each step against the simulator ([`diagnostics`]).

#![warn(missing_docs)]

pub mod episode_memory;
pub mod place;
pub mod stage;
pub mod tools;
#[macro_use]
pub mod agents;
pub mod batch;
pub mod diagnostics;
pub mod exploration_map;
pub mod memory_env;
pub mod pose;
pub mod pose_nav;

pub use agents::{planner_action, Diagnostic, MemoryAgent, PlannerAgent};
pub use batch::{MemoryBatch, PoseMemoryBatch};
pub use diagnostics::{check_episode, MemoryCheck, MemoryDiagnostics, NodeCheck};
pub use episode_memory::{hint_nodes, EpisodeMemory, MemoryStep};
pub use exploration_map::{view_embedding, ExplorationMap};
pub use memory_env::{MemoryEnv, MemoryPool};
pub use place::PlaceSimilarity;
pub use pose_nav::{PoseMemoryAgent, PoseRule};
pub use stage::MemoryStage;
pub use tools::{
    privileged_diagnostics, ExplorationPolicy, MemoryTools, MemoryTruth, Relocalization,
    TargetChoice, TargetScorer,
};
