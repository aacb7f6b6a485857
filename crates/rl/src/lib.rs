//! # navmem-rl
//!
//! SAVN's navigation policy and how it learns, readable top to bottom: the A3C LSTM
//! policy with optional target and hint branches ([`policy`], f16 acting in [`packed`],
//! the LSTM over an unroll as one differentiable operation in [`lstm`]),
//! the synchronous batched advantage actor-critic trainer ([`a2c`]) and SAVN's
//! asynchronous A3C ([`a3c`]) over any [`env::TrainEnv`], the fused Adam ([`optim`]),
//! atomic safetensors checkpoints ([`checkpoint`]), the one on-disk training loop
//! ([`run`]: metrics, validation, best / last checkpoints, resume) and a trained policy as
//! an agent or explorer ([`agent`]). burn 0.22 on the CPU `flex` backend.

#![warn(missing_docs)]

pub mod a2c;
pub mod a3c;
pub mod agent;
pub mod checkpoint;
pub mod env;
pub mod heap;
pub mod lstm;
pub mod optim;
pub mod packed;
pub mod policy;
pub mod resume;
pub mod run;

use std::path::PathBuf;

pub use a2c::{gae, A2cConfig, A2cTrainer, LossParts, UpdateStats};
pub use a3c::A3cTrainer;
pub use agent::{ActionChoice, PolicyAgent, PolicyBatch};
pub use checkpoint::{Checkpoint, TrainState};
pub use env::{EpisodeEnd, StepResult, TrainEnv};
pub use policy::{HintConfig, Policy, PolicyConfig, PolicyInput, NUM_ACTIONS};
pub use resume::ResumeState;

/// Errors of training.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// A file could not be read or written.
    #[error("{0}: {1}")]
    Io(PathBuf, std::io::Error),
    /// A training setting is invalid.
    #[error("bad training config: {0}")]
    Config(String),
    /// The training data (scenes, features, embeddings, checkpoints) does not fit.
    #[error("training data: {0}")]
    Data(String),
    /// A loss, gradient or weight became NaN or infinite.
    #[error("training stopped: {what} at update {update} ({frames} frames); the last good checkpoint is kept")]
    NonFinite {
        /// What became non-finite.
        what: String,
        /// The update at which it happened.
        update: u64,
        /// Frames trained by then.
        frames: u64,
    },
    /// An error of the networks crate (weights, devices).
    #[error(transparent)]
    Nn(#[from] navmem_nn::NnError),
}
