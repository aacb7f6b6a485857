//! Trained policies as agents: [`PolicyAgent`] plays navigation episodes (the baseline,
//! a [`navmem_agent::Agent`]) or explorations (the explorer, a
//! [`navmem_agent::Explorer`]) from cached features, one batch-1 forward per step with
//! the LSTM state carried across steps. Actions are sampled from the policy's softmax as
//! SAVN evaluates, or taken greedily (argmax) on request.

use std::collections::HashMap;
use std::sync::Arc;

use burn::tensor::activation::softmax;
use burn::tensor::{Device, Tensor};
use navmem_agent::{Agent, EpisodeContext, Explorer, Observation};
use navmem_data::embeddings::TargetEmbeddings;
use navmem_sim::{Action, NavScene, StateId};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::env::EnvScene;
use crate::policy::{tensor2, Policy, PolicyInput, NUM_ACTIONS};

/// Scenes with their cached features, found by scene name.
#[derive(Clone)]
pub struct SceneBank {
    pub scenes: Arc<Vec<EnvScene>>,
    index: HashMap<String, usize>,
}

impl SceneBank {
    pub fn new(scenes: Arc<Vec<EnvScene>>) -> Self {
        let index = scenes
            .iter()
            .enumerate()
            .map(|(i, s)| (s.scene.name.clone(), i))
            .collect();
        SceneBank { scenes, index }
    }
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.index.get(name).copied()
    }
    pub fn get(&self, name: &str) -> Option<&EnvScene> {
        self.index.get(name).map(|&i| &self.scenes[i])
    }
    /// The scenes as the evaluators take them.
    pub fn nav_scenes(&self) -> std::collections::BTreeMap<String, NavScene> {
        self.scenes
            .iter()
            .map(|s| (s.scene.name.clone(), s.scene.clone()))
            .collect()
    }
}

/// How a policy picks its action from the softmax.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActionChoice {
    /// Sample (SAVN's evaluation).
    Sample,
    /// Argmax.
    Greedy,
}

/// A trained policy driving an agent or an explorer.
pub struct PolicyAgent {
    name: String,
    policy: Policy,
    bank: SceneBank,
    embeddings: Option<TargetEmbeddings>,
    choice: ActionChoice,
    device: Device,
    rng: ChaCha8Rng,
    scene: Option<usize>,
    target: Vec<f32>,
    prev: [f32; NUM_ACTIONS],
    h: Tensor<2>,
    c: Tensor<2>,
    feats: Vec<f32>,
}

impl Clone for PolicyAgent {
    fn clone(&self) -> Self {
        PolicyAgent::new(
            &self.name,
            self.policy.clone(),
            self.bank.clone(),
            self.embeddings.clone(),
            self.choice,
        )
    }
}

impl PolicyAgent {
    /// `policy` should be an inference copy (`Policy::valid()` or loaded on a plain
    /// device); the agent freezes it for acting with f16 LSTM weights
    /// ([`Policy::with_f16_acting`]; `NAVMEM_F32_ACTING=1` keeps f32). Navigation needs
    /// `embeddings`; the explorer has no target.
    pub fn new(
        name: &str,
        policy: Policy,
        bank: SceneBank,
        embeddings: Option<TargetEmbeddings>,
        choice: ActionChoice,
    ) -> Self {
        let device = Device::flex();
        let hd = policy.config.hidden;
        // Clones (one per episode) keep the packed copies: pack once.
        let f32_acting = || std::env::var_os("NAVMEM_F32_ACTING").is_some_and(|v| v == "1");
        let policy = if policy.acting.is_none() && !f32_acting() {
            policy.with_f16_acting()
        } else {
            policy
        };
        PolicyAgent {
            name: name.to_string(),
            policy,
            bank,
            embeddings,
            choice,
            rng: ChaCha8Rng::seed_from_u64(0),
            scene: None,
            target: Vec::new(),
            prev: [0.0; NUM_ACTIONS],
            h: Tensor::zeros([1, hd], &device),
            c: Tensor::zeros([1, hd], &device),
            feats: Vec::new(),
            device,
        }
    }

    pub(crate) fn reset(&mut self, scene: &NavScene, seed: u64) {
        self.scene = self.bank.index.get(&scene.name).copied();
        assert!(
            self.scene.is_some(),
            "{}: no cached features for scene {} (load its features first)",
            self.name,
            scene.name
        );
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self.prev = [0.0; NUM_ACTIONS];
        let hd = self.policy.config.hidden;
        self.h = Tensor::zeros([1, hd], &self.device);
        self.c = Tensor::zeros([1, hd], &self.device);
    }

    /// Hint maps the policy takes per step (0 for the baseline and the explorer).
    pub fn num_hints(&self) -> usize {
        self.policy.config.num_hints()
    }

    /// One forward step from state `s`: the action probabilities.
    pub fn probabilities(&mut self, s: StateId) -> Vec<f32> {
        self.probabilities_with_hints(s, &[])
    }

    /// One forward step from state `s` with the features of the `hints` states as the
    /// hint maps (the memory policy; as many as the policy has hint inputs).
    pub fn probabilities_with_hints(&mut self, s: StateId, hints: &[StateId]) -> Vec<f32> {
        let cfg = &self.policy.config;
        assert_eq!(
            hints.len(),
            cfg.num_hints(),
            "{}: the policy takes {} hint maps",
            self.name,
            cfg.num_hints()
        );
        let es = &self.bank.scenes[self.scene.expect("begin() was called")];
        self.feats.clear();
        es.features_hwc(s, &mut self.feats);
        let dev = &self.device;
        let shape = [cfg.positions(), cfg.channels()];
        let hint_maps = hints
            .iter()
            .map(|&h| {
                let mut v = Vec::with_capacity(shape[0] * shape[1]);
                es.features_hwc(h, &mut v);
                tensor2(v, shape, dev)
            })
            .collect();
        let input = PolicyInput {
            features: tensor2(self.feats.clone(), shape, dev),
            hints: hint_maps,
            target: cfg
                .has_target()
                .then(|| tensor2(self.target.clone(), [1, cfg.embed_dim], dev)),
            prev_action: tensor2(self.prev.to_vec(), [1, NUM_ACTIONS], dev),
            keep: None,
            masks: None,
        };
        let out = self.policy.forward(input, self.h.clone(), self.c.clone());
        self.h = out.h;
        self.c = out.c;
        let probs: Vec<f32> = softmax(out.logits, 1)
            .into_data()
            .try_to_vec::<f32>()
            .expect("f32");
        self.prev.copy_from_slice(&probs);
        probs
    }

    pub(crate) fn choose(&mut self, probs: &[f32]) -> Action {
        let i = match self.choice {
            ActionChoice::Greedy => probs
                .iter()
                .enumerate()
                .max_by(|a, b| a.1.total_cmp(b.1))
                .map(|(i, _)| i)
                .unwrap_or(0),
            ActionChoice::Sample => {
                let u: f32 = self.rng.random();
                let mut acc = 0.0;
                let mut pick = probs.len() - 1;
                for (i, p) in probs.iter().enumerate() {
                    acc += p;
                    if u < acc {
                        pick = i;
                        break;
                    }
                }
                pick
            }
        };
        Action::from_index(i).expect("six actions")
    }
}

impl Agent for PolicyAgent {
    fn name(&self) -> &str {
        &self.name
    }
    fn begin(&mut self, ctx: &EpisodeContext) {
        self.reset(ctx.scene, ctx.seed);
        let emb = self
            .embeddings
            .as_ref()
            .expect("a navigation policy needs target embeddings");
        self.target = emb
            .get(ctx.target)
            .unwrap_or_else(|e| panic!("{}: {e}", self.name))
            .to_vec();
    }
    fn act(&mut self, obs: &Observation) -> Action {
        let p = self.probabilities(obs.state);
        self.choose(&p)
    }
}

impl Explorer for PolicyAgent {
    fn name(&self) -> &str {
        &self.name
    }
    fn begin(&mut self, scene: &NavScene, _start: StateId, seed: u64) {
        self.reset(scene, seed);
        self.target.clear();
    }
    fn act(&mut self, _scene: &NavScene, state: StateId, _step: usize, _ok: bool) -> Action {
        let p = self.probabilities(state);
        self.choose(&p)
    }
}

/// Navigation figures of a policy on fixed episodes (validation and evaluation):
/// the per-episode outcomes, played in parallel, deterministic for a seed.
pub fn evaluate_policy(
    name: &str,
    policy: &Policy,
    bank: &SceneBank,
    embeddings: &TargetEmbeddings,
    episodes: &[navmem_sim::Episode],
    choice: ActionChoice,
    seed: u64,
) -> Result<Vec<navmem_eval::EpisodeOutcome>, String> {
    let scenes = bank.nav_scenes();
    let proto = PolicyAgent::new(
        name,
        policy.clone(),
        bank.clone(),
        Some(embeddings.clone()),
        choice,
    );
    let proto = std::sync::Mutex::new(proto);
    let make = || proto.lock().expect("agent prototype").clone();
    Ok(navmem_eval::evaluate(&scenes, episodes, make, seed)?
        .into_iter()
        .map(|(o, _)| o)
        .collect())
}

/// Exploration figures of an explorer policy: `per_scene` seeded runs of `steps` steps in
/// every scene of the bank.
pub fn evaluate_explorer(
    name: &str,
    policy: &Policy,
    bank: &SceneBank,
    per_scene: usize,
    steps: usize,
    choice: ActionChoice,
    seed: u64,
) -> navmem_eval::ExploreReport {
    let scenes = bank.nav_scenes();
    let proto = std::sync::Mutex::new(PolicyAgent::new(
        name,
        policy.clone(),
        bank.clone(),
        None,
        choice,
    ));
    let make = || proto.lock().expect("agent prototype").clone();
    let recs = navmem_eval::evaluate_exploration(&scenes, per_scene, steps, make, seed);
    navmem_eval::ExploreReport::new(&recs)
}

/// The bank as S_f / S_o training data: flattened channels-last feature maps.
impl navmem_nn::similarity::FeatureSource for SceneBank {
    fn dim(&self) -> usize {
        self.scenes
            .first()
            .map_or(0, |s| s.features.header.shape.iter().product())
    }
    fn channels(&self) -> usize {
        self.scenes
            .first()
            .map_or(0, |s| s.features.header.shape[0])
    }
    fn num_scenes(&self) -> usize {
        self.scenes.len()
    }
    fn scene(&self, i: usize) -> &NavScene {
        &self.scenes[i].scene
    }
    fn features(&self, i: usize, s: StateId, out: &mut Vec<f32>) {
        self.scenes[i].features_hwc(s, out);
    }
}

/// The bank as S_f sees it: the scenes' place features where they have them (see
/// [`crate::EnvScene::with_place_features`]), so S_f trains on what it will score.
pub struct PlaceFeatures<'a>(pub &'a SceneBank);

impl navmem_nn::similarity::FeatureSource for PlaceFeatures<'_> {
    fn dim(&self) -> usize {
        self.0
            .scenes
            .first()
            .map_or(0, |s| s.place_shape().iter().product())
    }
    fn channels(&self) -> usize {
        self.0.scenes.first().map_or(0, |s| s.place_shape()[0])
    }
    fn num_scenes(&self) -> usize {
        self.0.scenes.len()
    }
    fn scene(&self, i: usize) -> &NavScene {
        &self.0.scenes[i].scene
    }
    fn features(&self, i: usize, s: StateId, out: &mut Vec<f32>) {
        self.0.scenes[i].place_features_hwc(s, out);
    }
}
