//! The map memory and its diagnostics: the graph over an exploration's views (temporal
//! edges and S_f's shortcuts, routes, relocalisation hints), one episode's memory as an
//! agent builds it, the memory agents, the training environment of the memory policy, and
//! the checks of a memory against the simulator's truth.

pub use navmem_mapnav::{
    check_episode, EpisodeMemory, MemoryAgent, MemoryCheck, MemoryDiagnostics, MemoryEnv,
    MemoryPool, MemoryTools, TargetScorer,
};
pub use navmem_memory::{hints, EdgeKind, MemoryGraph, ShortcutRule, Similarity};
