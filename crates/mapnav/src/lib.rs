//! # navmem-mapnav
//!
//! The paper's map-memory navigation: S_f as the memory graph's similarity and S_o as the
//! target-node scorer ([`memory_nav`]), the memory agents built from their own exploration
//! (the memory-guided policy, [`MemoryAgent`], and the SPTM-style [`PlannerAgent`]), the
//! training environment that hands the memory policy its hint maps from a pool of explorer
//! graphs ([`memory_env`]), and the diagnostics that check each step against the
//! simulator.

#![warn(missing_docs)]

pub mod batch;
pub mod memory_env;
#[macro_use]
pub mod memory_nav;
pub mod pose;
pub mod pose_nav;

pub use batch::{MemoryBatch, PoseMemoryBatch};
pub use memory_env::{MemoryEnv, MemoryPool};
pub use memory_nav::{
    Diagnostic, EpisodeMemory, MemoryAgent, MemoryStage, MemoryTools, PlannerAgent,
};
pub use pose_nav::{PoseMemoryAgent, PoseRule};
