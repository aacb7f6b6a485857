//! [`SceneBank`]: scenes with their cached features, found by name. It is the agents'
//! [`Sensor`] (the view of a state is its feature map), the data of S_f and S_o
//! ([`FeatureSource`](navmem_nn::similarity::FeatureSource)) and what the evaluators play
//! policies over.

use std::collections::HashMap;
use std::sync::Arc;

use navmem_agent::{AgentError, AsExplorationPlayer, AsPlayer, Sensor, View, Viewpoint};
use navmem_data::embeddings::TargetEmbeddings;
use navmem_rl::{ActionChoice, Policy, PolicyAgent};
use navmem_sim::{NavScene, StateId};

use crate::env::EnvScene;

/// Scenes with their cached features, found by scene name.
#[derive(Clone)]
pub struct SceneBank {
    /// The scenes, shared with the environments built over them.
    pub scenes: Arc<Vec<EnvScene>>,
    index: HashMap<String, usize>,
}

impl SceneBank {
    /// A bank over these scenes, indexed by scene name.
    pub fn new(scenes: Arc<Vec<EnvScene>>) -> Self {
        let index = scenes
            .iter()
            .enumerate()
            .map(|(i, s)| (s.scene.name.clone(), i))
            .collect();
        SceneBank { scenes, index }
    }
    /// Position of the scene named `name` in [`SceneBank::scenes`], if it is there.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.index.get(name).copied()
    }
    /// The scene named `name` with its features, if it is there.
    pub fn get(&self, name: &str) -> Option<&EnvScene> {
        self.index.get(name).map(|&i| &self.scenes[i])
    }
    /// The scene's features, or an error naming the scene.
    pub fn scene(&self, name: &str) -> Result<&EnvScene, AgentError> {
        self.get(name).ok_or_else(|| {
            AgentError::new(format!(
                "no cached features for scene {name} (load its features first)"
            ))
        })
    }
    /// The scenes as the evaluators take them.
    pub fn nav_scenes(&self) -> std::collections::BTreeMap<String, NavScene> {
        self.scenes
            .iter()
            .map(|s| (s.scene.name.clone(), s.scene.clone()))
            .collect()
    }
}

/// The cached features as the agents' sensor: the view of a state is its feature map
/// (channels-last), with the place features where the scene has them.
impl Sensor for SceneBank {
    fn check(&self, room: &str) -> Result<(), AgentError> {
        self.scene(room).map(|_| ())
    }
    fn observe(&self, at: Viewpoint, view: &mut View) {
        self.scenes[self.index[at.room]].observe(at, view);
    }
}

/// One scene's cached features as a sensor (of that scene only).
impl Sensor for EnvScene {
    fn check(&self, room: &str) -> Result<(), AgentError> {
        if room == self.scene.name {
            Ok(())
        } else {
            Err(AgentError::new(format!(
                "the features of {} cannot show {room}",
                self.scene.name
            )))
        }
    }
    fn observe(&self, at: Viewpoint, view: &mut View) {
        let state = at.state;
        view.features.clear();
        self.features_hwc(state, &mut view.features);
        view.place.clear();
        if self.has_place_features() {
            self.place_features_hwc(state, &mut view.place);
        }
        self.detection(state, &mut view.detection);
        self.depth(state, &mut view.depth);
    }
}

/// Navigation figures of a policy on fixed episodes (validation and evaluation):
/// the per-episode outcomes, played in parallel, deterministic for a seed.
pub fn evaluate_policy(
    name: &str,
    policy: &Policy,
    bank: &SceneBank,
    embeddings: &TargetEmbeddings,
    episodes: &[navmem_task::Episode],
    choice: ActionChoice,
    seed: u64,
) -> Result<Vec<navmem_eval::EpisodeOutcome>, String> {
    let agent = PolicyAgent::new(name, policy.clone(), Some(embeddings.clone()), choice);
    evaluate_outcomes(&agent, bank, episodes, seed)
}

/// The per-episode outcomes of `agent` on `episodes` over `bank`'s scenes.
pub fn evaluate_outcomes<A: AsPlayer + Clone + Send>(
    agent: &A,
    bank: &SceneBank,
    episodes: &[navmem_task::Episode],
    seed: u64,
) -> Result<Vec<navmem_eval::EpisodeOutcome>, String> {
    let opts = navmem_eval::EvalOptions {
        seed,
        ..Default::default()
    };
    let scenes = bank.nav_scenes();
    Ok(
        navmem_eval::evaluate(&scenes, episodes, agent, bank, &opts, &|| {})?
            .into_iter()
            .map(|(o, _)| o)
            .collect(),
    )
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
) -> Result<navmem_eval::ExploreReport, String> {
    let explorer = PolicyAgent::new(name, policy.clone(), None, choice);
    evaluate_exploration_of(&explorer, bank, per_scene, steps, seed)
}

/// Exploration figures of any explorer over `bank`'s scenes.
pub fn evaluate_exploration_of<E: AsExplorationPlayer + Clone + Send>(
    explorer: &E,
    bank: &SceneBank,
    per_scene: usize,
    steps: usize,
    seed: u64,
) -> Result<navmem_eval::ExploreReport, String> {
    let scenes = bank.nav_scenes();
    let recs = navmem_eval::evaluate_exploration(&scenes, per_scene, steps, explorer, bank, seed)?;
    Ok(navmem_eval::ExploreReport::new(&recs))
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
