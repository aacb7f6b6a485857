//! # navmem-envs
//!
//! The training environments over feature-cached scenes, B episodes stepping in
//! lock-step for the trainers of `navmem-rl`: navigation ([`FeatureEnv`], SAVN's episodes)
//! and exploration ([`ExploreFeatureEnv`], the reward of the paper's Eq. 1); the scenes with their
//! features ([`EnvScene`]) and the [`SceneBank`] that is the agents' sensor and the
//! evaluators' world.

#![warn(missing_docs)]

pub mod bank;
pub mod env;

pub use bank::{
    evaluate_exploration_of, evaluate_explorer, evaluate_outcomes, evaluate_policy, PlaceFeatures,
    SceneBank,
};
pub use env::{EnvScene, ExploreFeatureEnv, FeatureEnv};
