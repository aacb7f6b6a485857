//! Training: the SAVN policy and its trainers (batched A2C, asynchronous A3C), the one
//! on-disk training loop ([`run`]: metrics, validation, best / last, exact resume), the
//! training environments over cached features, and the encoder and S_f / S_o trainers.
//! [`policy`], [`lstm`] and [`packed`] are the policy's parts the benchmarks time.

pub use navmem_envs::{
    evaluate_explorer, evaluate_policy, EnvScene, ExploreFeatureEnv, FeatureEnv, PlaceFeatures,
    SceneBank,
};
pub use navmem_nn::similarity;
pub use navmem_nn::{
    train_encoder, CompactConfig, DetectorReport, DetectorTrainConfig, Device, TrainConfig,
};
pub use navmem_rl::{lstm, packed, policy, run};
pub use navmem_rl::{
    A2cConfig, A2cTrainer, A3cTrainer, ActionChoice, Checkpoint, HintConfig, Policy, PolicyAgent,
    PolicyConfig, TrainEnv, TrainError, NUM_ACTIONS,
};
