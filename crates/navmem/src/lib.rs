//! # navmem
//!
//! Target-driven visual navigation with an environment map memory, as a library: the
//! agents of Table 1 (random, oracle, the no-memory baseline, the memory agent of the
//! paper and the graph planner) built from trained weights, the whole memory pipeline
//! (explore the room, build the map memory graph, navigate with its hints) played on the
//! built-in rooms, and their evaluation (Success and SPL, all episodes and L >= 5). The
//! `navmem` command and the Python package are thin layers over it.
//!
//! Everything it reads from outside is in one [`Settings`] value, found at run time
//! (`$NAVMEM_HOME`, beside the program, or the source checkout).
//!
//! The memory agent plays shipped test episode 753 (a bathroom it never saw in training):
//! it explores the room for 200 steps, builds its map memory from what it saw, then
//! navigates to the SoapBottle.
//!
//! ```
//! use navmem::{AgentKind, Settings, Split, World};
//!
//! let mut settings = Settings::new()?;
//! settings.cache_dir = std::env::temp_dir().join("navmem-doctest-cache");
//! let episodes = navmem::load_episodes(&settings, Split::Test, None)?;
//! let episode = &episodes.episodes[753];
//! let room = World::builtin().nav_scene(episode.scene.parse().map_err(anyhow::Error::msg)?);
//! let (record, agent) = navmem::play(&settings, &room, episode, AgentKind::Memory, 0)?;
//! let memory = agent.memory_agent().and_then(|m| m.memory()).expect("it explored");
//! assert_eq!(memory.len(), 201);
//! assert_eq!(record.exploration.as_ref().map(|e| e.states.len()), Some(201));
//! println!("{} after {} actions", if record.success { "success" } else { "failure" }, record.path_length());
//! # Ok::<(), anyhow::Error>(())
//! ```
//!
//! Table 1's figures of an agent (here the random one, on 40 test episodes):
//!
//! ```
//! use navmem::{AgentKind, Evaluation, Settings, Split};
//!
//! let settings = Settings::new()?;
//! let mut run = Evaluation::new(Split::Test, 2);
//! run.sample = Some(40);
//! let rows = navmem::evaluate(&settings, &[AgentKind::Random], &run)?;
//! assert_eq!(rows[0].mean.overall.episodes, 40);
//! print!("{}", navmem::table1(&rows));
//! # Ok::<(), anyhow::Error>(())
//! ```

#![warn(missing_docs)]

pub mod agents;
pub mod data;
pub mod depth;
pub mod detector;
pub mod env;
pub mod evaluate;
pub mod features;
pub mod memory;
pub mod pictures;
pub mod settings;
pub mod task;
pub mod train;
pub mod world;

pub use agents::{make_agent, AgentKind, AnyAgent};
pub use evaluate::{
    check_episodes, evaluate, evaluate_agents, load_episodes, play, Evaluation, LearnedOpts,
};
pub use navmem_agent::{
    run_episode, Agent, AgentError, AsPlayer, EpisodeContext, EpisodeRecord, EpisodeSpec,
    GroundTruth, Observation, Player, Privileged, PrivilegedAgent, Sensor, View, Viewpoint,
};
pub use navmem_eval::{table1, Metrics, Report, SeedSummary};
pub use navmem_sim::{NavScene, SceneId};
pub use navmem_task::{Episode, Split};
pub use settings::{FeatureOrigin, MemoryOptions, PoseExplorer, PoseRule, PoseScorer, Settings};
pub use world::World;
