//! What the trainers need of an environment ([`TrainEnv`]): B slots that step in
//! lock-step and restart by themselves, with what one step returns. The environments
//! themselves (navigation, exploration, the memory's hint maps) live in `navmem-envs` and
//! `navmem-mapnav`.

/// A finished episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeEnd {
    /// Whether the episode succeeded (navigation: a Done with the target visible).
    pub success: bool,
    /// The episode's summed reward.
    pub reward: f32,
    /// Actions taken in the episode.
    pub length: usize,
    /// Optimal length L (actions including the Done); 0 for exploration runs.
    pub optimal: u32,
    /// Exploration runs: the fraction of the room's objects seen (0 for navigation).
    pub objects_found: f32,
}

/// What one batched step returns per slot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepResult {
    /// The reward of this step.
    pub reward: f32,
    /// The episode ended with this step (Done or the step limit); the slot has already
    /// started a new episode.
    pub done: bool,
    /// The finished episode, when `done`.
    pub end: Option<EpisodeEnd>,
}

/// What the trainer needs of an environment: B slots that step in lock-step, each
/// restarting a new episode by itself when one ends. Navigation, exploration and
/// the memory environment share the trainers through it.
pub trait TrainEnv {
    /// Number of slots B.
    fn num_envs(&self) -> usize;
    /// [C, H, W] of one observation's features.
    fn feature_shape(&self) -> [usize; 3];
    /// Target embedding size (0: no target input).
    fn embed_dim(&self) -> usize;
    /// Steps after which an episode ends (a failure for navigation).
    fn set_step_limit(&mut self, steps: usize);
    /// Append every slot's observation: features `[B * H * W, C]` channels-last, target
    /// embeddings `[B, E]` (nothing when E = 0), previous action probabilities `[B, 6]`.
    fn observe(&self, feats: &mut Vec<f32>, target: &mut Vec<f32>, prev: &mut Vec<f32>);
    /// Apply one action per slot (with the probabilities it was drawn from).
    fn step(&mut self, actions: &[usize], probs: &[f32]) -> Vec<StepResult>;
    /// Hint maps per observation (the memory policy's next-node features; 0 for others).
    fn num_hints(&self) -> usize {
        0
    }
    /// Append every slot's hint maps of the current observation: `out[k]` gets hint k of
    /// all slots, `[B * H * W, C]` channels-last like the features. `&mut` so an
    /// environment can cache relocalisations.
    fn observe_hints(&mut self, _out: &mut [Vec<f32>]) {}
    /// The episodes in flight and the environment's random stream, for an exact resume;
    /// `None` when this environment cannot save them (a resumed run then starts fresh
    /// episodes from a re-seeded stream).
    fn save_state(&self) -> Option<serde_json::Value> {
        None
    }
    /// Put back what [`TrainEnv::save_state`] gave, on an environment built over the same
    /// scenes with the same number of slots; an error names what does not fit.
    fn load_state(&mut self, _state: &serde_json::Value) -> Result<(), String> {
        Err("this environment cannot restore a saved state".into())
    }
}
