//! # navmem-train
//!
//! The no-memory baseline of issue 5: SAVN's non-adaptive A3C navigation policy
//! ([`policy`]), a synchronous batched advantage actor-critic trainer over feature-cached
//! scenes ([`a2c`], stepping [`env::FeatureEnv`]) and atomic safetensors checkpoints
//! ([`checkpoint`]). burn 0.22 on the CPU `flex` backend. The same trainer drives the
//! exploration policy of issue 6 ([`env::ExploreEnv`]); [`run`] is the on-disk training
//! run (metrics, validation, best / last checkpoints, resume, learning curve) and
//! [`agent`] turns a trained policy into an agent or explorer.

pub mod a2c;
pub mod a3c;
pub mod agent;
pub mod checkpoint;
pub mod env;
pub mod memory_env;
pub mod memory_nav;
pub mod optim;
pub mod packed;
pub mod policy;
pub mod run;

use std::path::PathBuf;

pub use a2c::{gae, A2cConfig, A2cTrainer, LossParts, UpdateStats};
pub use a3c::A3cTrainer;
pub use agent::{
    evaluate_explorer, evaluate_policy, ActionChoice, PlaceFeatures, PolicyAgent, SceneBank,
};
pub use checkpoint::{Checkpoint, TrainState};
pub use env::{EnvScene, ExploreEnv, FeatureEnv, TrainEnv};
pub use memory_env::{MemoryEnv, MemoryPool};
pub use memory_nav::{MemoryAgent, MemoryStage, MemoryTools, PlannerAgent};
pub use policy::{HintConfig, Policy, PolicyConfig, PolicyInput};

/// Errors of training.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error("{0}: {1}")]
    Io(PathBuf, #[source] std::io::Error),
    #[error("bad training config: {0}")]
    Config(String),
    #[error("training data: {0}")]
    Data(String),
    #[error("training stopped: {what} at update {update} ({frames} frames); the last good checkpoint is kept")]
    NonFinite {
        what: String,
        update: u64,
        frames: u64,
    },
    #[error(transparent)]
    Nn(#[from] navmem_nn::NnError),
}
