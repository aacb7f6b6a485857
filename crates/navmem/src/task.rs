//! The task: episodes, splits of the rooms and each room type's targets (SAVN's rules).

pub use navmem_task::{
    eval_step_limit, reachable_targets, targets, Episode, EpisodeSet, Split, SplitScheme,
};
