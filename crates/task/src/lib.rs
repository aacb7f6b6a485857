//! # navmem-task
//!
//! The navigation task over the world of `navmem-sim`: what is looked for in each room
//! type and for how long ([`targets`]), which rooms are for training and testing
//! ([`splits`]), the rewards ([`rewards`]: SAVN's
//! navigation reward with its Done rule, the exploration reward of the paper's Eq. 1) and
//! the fixed evaluation episodes ([`episodes`]: generation, the shipped sets, the check
//! that an episode is playable as written). The world knows nothing of them.

#![warn(missing_docs)]

pub mod episodes;
pub mod rewards;
pub mod splits;
pub mod targets;

pub use episodes::{generate_episodes, Episode, EpisodeDraw, EpisodeError, EpisodeSet};
pub use rewards::{ExplorationReward, NavigationOutcome, NavigationReward, TRAIN_STEP_LIMIT};
pub use splits::{generated_training_rooms, Split, SplitScheme, MAX_TRAINING_ROOMS};
pub use targets::{eval_step_limit, reachable_targets, targets};
