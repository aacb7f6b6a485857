//! `FeatureEnv`: B parallel navigation episodes over feature-cached scenes.
//!
//! Episodes as in SAVN's training: each slot cycles through the room types (in its own
//! shuffled order), picks a random scene of that type and a random target of the type
//! present (reachable) in it, starts at a random state at horizon 0 from which the target
//! can be seen, and runs up to the 30-step training limit. The observation is the current
//! state's features (channels-last f32, converted from the f16 cache once per frame), the
//! target embedding and the previous step's action probabilities (zeros at episode start).

use std::sync::Arc;

use navmem_data::embeddings::TargetEmbeddings;
use navmem_data::features::SceneFeatures;
use navmem_sim::{Action, NavScene, RoomType, StateId};
use navmem_task::{ExplorationReward, NavigationReward, TRAIN_STEP_LIMIT};
use rand::seq::SliceRandom;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use navmem_rl::env::{EpisodeEnd, StepResult, TrainEnv};
use navmem_rl::policy::{chw_to_hwc_into, NUM_ACTIONS};
use navmem_rl::TrainError;

/// One scene with its features and the distances to each of its reachable targets.
#[derive(Debug, Clone)]
pub struct EnvScene {
    /// The scene: state graph, objects and visibility.
    pub scene: NavScene,
    /// The scene's cached features, one row per state (C x H x W for the environments).
    pub features: SceneFeatures,
    /// Feature row of each state id.
    row: Vec<u32>,
    /// Features of another encoder for S_f and the map memory graph only (place
    /// recognition), with their rows; `None`: S_f sees `features` like everything else.
    place: Option<(SceneFeatures, Vec<u32>)>,
    /// The target detector's scores of every state (its RGB and depth images through the
    /// detector), with their rows; `None`: the views carry no detection.
    detections: Option<(SceneFeatures, Vec<u32>)>,
    /// The depth camera's image of every state, with their rows; `None`: the views
    /// carry no depth.
    depths: Option<(SceneFeatures, Vec<u32>)>,
    /// (target, BFS distance from every state, start states: horizon 0 and finite distance).
    targets: Vec<(String, Vec<u32>, Vec<StateId>)>,
}

impl EnvScene {
    /// Pair a scene with its features (matched by state key) and find its targets among
    /// the room type's target categories.
    pub fn new(scene: NavScene, features: SceneFeatures) -> Result<Self, TrainError> {
        let row = feature_rows(&scene, &features)?;
        let mut targets = Vec::new();
        for t in navmem_task::targets(scene.room_type()) {
            let dist = scene.distances_to_category(t);
            let starts: Vec<StateId> = (0..scene.graph.len() as StateId)
                .filter(|&s| scene.graph.key(s).horizon == 0 && dist[s as usize] != u32::MAX)
                .collect();
            if !starts.is_empty() {
                targets.push((t.to_string(), dist, starts));
            }
        }
        Ok(EnvScene {
            scene,
            features,
            row,
            place: None,
            detections: None,
            depths: None,
            targets,
        })
    }

    /// Give the views the target detector's scores of each state (`detections`, one row
    /// of per-category scores per state, matched by state key).
    pub fn with_detections(mut self, detections: SceneFeatures) -> Result<Self, TrainError> {
        let rows = feature_rows(&self.scene, &detections)?;
        self.detections = Some((detections, rows));
        Ok(self)
    }

    /// The detector's scores of state `s` into `out` (cleared; left empty without them).
    pub fn detection(&self, s: StateId, out: &mut Vec<f32>) {
        out.clear();
        if let Some((d, rows)) = &self.detections {
            d.state_f32(rows[s as usize] as usize, out);
        }
    }

    /// Give the views the depth camera's image of each state (`depths`, matched by state
    /// key).
    pub fn with_depths(mut self, depths: SceneFeatures) -> Result<Self, TrainError> {
        let rows = feature_rows(&self.scene, &depths)?;
        self.depths = Some((depths, rows));
        Ok(self)
    }

    /// The depth image of state `s` into `out` (cleared; left empty without them).
    pub fn depth(&self, s: StateId, out: &mut Vec<f32>) {
        out.clear();
        if let Some((d, rows)) = &self.depths {
            d.state_f32(rows[s as usize] as usize, out);
        }
    }

    /// Let S_f and the map memory graph see `place` (features of another encoder, e.g.
    /// one trained for place recognition) while the policies and S_o keep `features`.
    pub fn with_place_features(mut self, place: SceneFeatures) -> Result<Self, TrainError> {
        if place.header.shape.len() != 3 {
            return Err(TrainError::Data(format!(
                "{}: place features of shape {:?}, want C x H x W",
                self.scene.name, place.header.shape
            )));
        }
        let row = feature_rows(&self.scene, &place)?;
        self.place = Some((place, row));
        Ok(self)
    }

    /// Whether S_f sees other features than the policies (see [`Self::with_place_features`]).
    pub fn has_place_features(&self) -> bool {
        self.place.is_some()
    }

    /// [C, H, W] of the features S_f sees (the place features where given).
    pub fn place_shape(&self) -> &[usize] {
        match &self.place {
            Some((f, _)) => &f.header.shape,
            None => &self.features.header.shape,
        }
    }

    /// Same, with explicit targets (tests, custom tasks).
    pub fn with_targets(
        scene: NavScene,
        features: SceneFeatures,
        targets: &[&str],
    ) -> Result<Self, TrainError> {
        let mut s = Self::new(scene, features)?;
        s.targets.clear();
        for t in targets {
            let dist = s.scene.distances_to_category(t);
            let starts: Vec<StateId> = (0..s.scene.graph.len() as StateId)
                .filter(|&st| s.scene.graph.key(st).horizon == 0 && dist[st as usize] != u32::MAX)
                .collect();
            if !starts.is_empty() {
                s.targets.push((t.to_string(), dist, starts));
            }
        }
        Ok(s)
    }

    /// Number of the room type's target categories reachable in this scene (each has at
    /// least one horizon-0 start that reaches it).
    pub fn num_targets(&self) -> usize {
        self.targets.len()
    }
    /// Name of target `i` (the index the environments and memory pools use).
    pub fn target_name(&self, i: usize) -> &str {
        &self.targets[i].0
    }

    /// Append state `s`'s features as channels-last f32 rows `[H * W, C]`.
    pub fn features_hwc(&self, s: StateId, out: &mut Vec<f32>) {
        hwc_row(&self.features, self.row[s as usize], out);
    }

    /// [`Self::features_hwc`] into `dst` (overwritten; one state's values long).
    pub fn features_hwc_into(&self, s: StateId, dst: &mut [f32]) {
        assert_eq!(
            dst.len(),
            self.features.per_state(),
            "{}: one state's features are {} values",
            self.scene.name,
            self.features.per_state()
        );
        hwc_row_into(&self.features, self.row[s as usize], dst);
    }

    /// Append state `s`'s features as stored, C x H x W (f32).
    pub fn features_chw(&self, s: StateId, out: &mut Vec<f32>) {
        let n = self.features.per_state();
        let row = self.row[s as usize] as usize;
        out.extend(
            self.features.raw()[row * n..(row + 1) * n]
                .iter()
                .map(|v| v.to_f32()),
        );
    }

    /// Append the features S_f sees at state `s` (the place features where given, else
    /// the same as [`Self::features_hwc`]).
    pub fn place_features_hwc(&self, s: StateId, out: &mut Vec<f32>) {
        match &self.place {
            Some((f, row)) => hwc_row(f, row[s as usize], out),
            None => self.features_hwc(s, out),
        }
    }
}

/// The feature row of each of the scene's states, matched by state key.
fn feature_rows(scene: &NavScene, features: &SceneFeatures) -> Result<Vec<u32>, TrainError> {
    let index: std::collections::HashMap<&str, u32> = features
        .header
        .keys
        .iter()
        .enumerate()
        .map(|(i, k)| (k.as_str(), i as u32))
        .collect();
    let mut row = Vec::with_capacity(scene.graph.len());
    for k in scene.graph.keys() {
        let key = k.to_string();
        row.push(*index.get(key.as_str()).ok_or_else(|| {
            TrainError::Data(format!(
                "{}: state {key} has no cached features of {} ({} cached states)",
                scene.name,
                features.header.encoder,
                features.len()
            ))
        })?);
    }
    Ok(row)
}

/// Append feature row `r` as channels-last f32 `[H * W, C]`.
fn hwc_row(features: &SceneFeatures, r: u32, out: &mut Vec<f32>) {
    let start = out.len();
    out.resize(start + features.per_state(), 0.0);
    hwc_row_into(features, r, &mut out[start..]);
}

/// Feature row `r` as channels-last f32 into `dst` (one state's values long).
fn hwc_row_into(features: &SceneFeatures, r: u32, dst: &mut [f32]) {
    let [c, h, w]: [usize; 3] = features.header.shape[..]
        .try_into()
        .expect("C x H x W features (checked by the environments)");
    let per = c * h * w;
    let r = r as usize;
    chw_to_hwc_into(&features.raw()[r * per..(r + 1) * per], c, h * w, dst);
}

/// [`append_features_hwc`] for slots given as (scene index, state).
fn observe_slots(
    scenes: &[EnvScene],
    slots: impl Iterator<Item = (usize, StateId)>,
    out: &mut Vec<f32>,
) {
    let views: Vec<(&EnvScene, StateId)> = slots.map(|(sc, s)| (&scenes[sc], s)).collect();
    append_features_hwc(&views, out);
}

/// Append the channels-last features of each `(scene, state)` (all with features of one
/// shape), one state after the other, converted in parallel: one observation of a batch
/// of SAVN's 512 x 7 x 7 features is 16 transposes of 100 KB each.
pub fn append_features_hwc(views: &[(&EnvScene, StateId)], out: &mut Vec<f32>) {
    use rayon::prelude::*;
    let Some((first, _)) = views.first() else {
        return;
    };
    let per = first.features.per_state();
    let start = out.len();
    out.resize(start + views.len() * per, 0.0);
    out[start..]
        .par_chunks_mut(per)
        .zip(views.par_iter())
        .for_each(|(dst, (es, s))| es.features_hwc_into(*s, dst));
}

/// One running episode.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Slot {
    scene: usize,
    target: usize,
    state: StateId,
    steps: usize,
    ret: f32,
    prev: [f32; NUM_ACTIONS],
    /// Room-type cycle of this slot.
    cycle: Vec<usize>,
    cycle_pos: usize,
    optimal: u32,
}

/// B parallel episodes over feature-cached scenes.
pub struct FeatureEnv {
    scenes: Arc<Vec<EnvScene>>,
    /// Scene indices per room type that has scenes with targets (RoomType::ALL order).
    by_type: Vec<Vec<usize>>,
    embeddings: TargetEmbeddings,
    /// Rewards of the navigation task (SAVN's by default).
    pub reward: NavigationReward,
    /// Steps before an episode is cut off as a failure (30, SAVN's training limit, by default).
    pub step_limit: usize,
    slots: Vec<Slot>,
    rng: ChaCha8Rng,
    shape: [usize; 3],
}

impl FeatureEnv {
    /// `num_envs` parallel episodes over `scenes`, seeded; an error if the scenes' feature
    /// shapes differ, a target has no embedding, or no scene has a reachable target.
    pub fn new(
        scenes: Arc<Vec<EnvScene>>,
        embeddings: TargetEmbeddings,
        num_envs: usize,
        seed: u64,
    ) -> Result<Self, TrainError> {
        use rand::SeedableRng;
        let shape = common_shape(&scenes)?;
        for s in scenes.iter() {
            for (t, _, _) in &s.targets {
                embeddings
                    .get(t)
                    .map_err(|e| TrainError::Data(e.to_string()))?;
            }
        }
        let by_type = scenes_by_type(&scenes, |s| !s.targets.is_empty());
        if by_type.is_empty() {
            return Err(TrainError::Data("no scene has a reachable target".into()));
        }
        let mut env = FeatureEnv {
            scenes,
            by_type,
            embeddings,
            reward: NavigationReward::default(),
            step_limit: TRAIN_STEP_LIMIT,
            slots: Vec::new(),
            rng: ChaCha8Rng::seed_from_u64(seed),
            shape,
        };
        for _ in 0..num_envs {
            let mut cycle: Vec<usize> = (0..env.by_type.len()).collect();
            cycle.shuffle(&mut env.rng);
            let mut slot = Slot {
                scene: 0,
                target: 0,
                state: 0,
                steps: 0,
                ret: 0.0,
                prev: [0.0; NUM_ACTIONS],
                cycle,
                cycle_pos: 0,
                optimal: 0,
            };
            env.reset_slot(&mut slot);
            env.slots.push(slot);
        }
        Ok(env)
    }

    fn reset_slot(&mut self, slot: &mut Slot) {
        let rt = slot.cycle[slot.cycle_pos];
        slot.cycle_pos = (slot.cycle_pos + 1) % slot.cycle.len();
        let list = &self.by_type[rt];
        slot.scene = list[self.rng.random_range(0..list.len())];
        let sc = &self.scenes[slot.scene];
        slot.target = self.rng.random_range(0..sc.targets.len());
        let (_, dist, starts) = &sc.targets[slot.target];
        slot.state = starts[self.rng.random_range(0..starts.len())];
        slot.optimal = dist[slot.state as usize] + 1;
        slot.steps = 0;
        slot.ret = 0.0;
        slot.prev = [0.0; NUM_ACTIONS];
    }

    /// Restart slot `i`'s episode (same scene and target, fresh counters) at `state`, if
    /// the target is reachable from it; `false` (episode unchanged) if not.
    pub fn restart_at(&mut self, i: usize, state: StateId) -> bool {
        let slot = &mut self.slots[i];
        let (_, dist, _) = &self.scenes[slot.scene].targets[slot.target];
        match dist.get(state as usize) {
            Some(&d) if d != u32::MAX => {
                slot.state = state;
                slot.optimal = d + 1;
                slot.steps = 0;
                slot.ret = 0.0;
                slot.prev = [0.0; NUM_ACTIONS];
                true
            }
            _ => false,
        }
    }

    /// Slot `i`'s running episode: (scene index, target index, current state).
    pub fn slot(&self, i: usize) -> (usize, usize, StateId) {
        let s = &self.slots[i];
        (s.scene, s.target, s.state)
    }

    /// The scenes the episodes are drawn from.
    pub fn scenes(&self) -> &Arc<Vec<EnvScene>> {
        &self.scenes
    }

    /// Scenes per room type in use.
    pub fn room_types(&self) -> usize {
        self.by_type.len()
    }
}

/// The saved form of an environment's episodes in flight and random stream.
#[derive(Serialize, Deserialize)]
struct SavedSlots<S> {
    slots: Vec<S>,
    rng: ChaCha8Rng,
}

fn save_slots<S: Serialize>(slots: &[S], rng: &ChaCha8Rng) -> Option<serde_json::Value> {
    serde_json::to_value(SavedSlots {
        slots: slots.iter().collect(),
        rng: rng.clone(),
    })
    .ok()
}

/// Saved slots that fit: as many as the environment's, each one's scene, state (and
/// target) in range.
fn load_slots<S: serde::de::DeserializeOwned>(
    state: &serde_json::Value,
    num_envs: usize,
    fits: impl Fn(&S) -> Result<(), String>,
) -> Result<(Vec<S>, ChaCha8Rng), String> {
    let saved: SavedSlots<S> = serde_json::from_value(state.clone()).map_err(|e| e.to_string())?;
    if saved.slots.len() != num_envs {
        return Err(format!(
            "{} slots saved, the environment has {num_envs}",
            saved.slots.len()
        ));
    }
    for (i, s) in saved.slots.iter().enumerate() {
        fits(s).map_err(|e| format!("slot {i}: {e}"))?;
    }
    Ok((saved.slots, saved.rng))
}

fn check_cycle(cycle: &[usize], pos: usize, types: usize) -> Result<(), String> {
    if cycle.is_empty() || pos >= cycle.len() || cycle.iter().any(|&t| t >= types) {
        return Err(format!(
            "room-type cycle {cycle:?} at {pos} does not fit {types} room types"
        ));
    }
    Ok(())
}

impl TrainEnv for FeatureEnv {
    fn save_state(&self) -> Option<serde_json::Value> {
        save_slots(&self.slots, &self.rng)
    }
    fn load_state(&mut self, state: &serde_json::Value) -> Result<(), String> {
        let (slots, rng) = load_slots(state, self.slots.len(), |s: &Slot| {
            let sc = self
                .scenes
                .get(s.scene)
                .ok_or_else(|| format!("scene {} of {}", s.scene, self.scenes.len()))?;
            if s.target >= sc.targets.len() || s.state as usize >= sc.scene.graph.len() {
                return Err(format!(
                    "target {} / state {} out of range in {}",
                    s.target, s.state, sc.scene.name
                ));
            }
            check_cycle(&s.cycle, s.cycle_pos, self.by_type.len())
        })?;
        self.slots = slots;
        self.rng = rng;
        Ok(())
    }
    fn num_envs(&self) -> usize {
        self.slots.len()
    }
    fn feature_shape(&self) -> [usize; 3] {
        self.shape
    }
    fn embed_dim(&self) -> usize {
        self.embeddings.dim()
    }
    fn set_step_limit(&mut self, steps: usize) {
        self.step_limit = steps;
    }
    /// Append the current observation of every slot: features `[B * H * W, C]`
    /// channels-last, target embeddings `[B, E]`, previous action probabilities `[B, 6]`.
    fn observe(&self, feats: &mut Vec<f32>, target: &mut Vec<f32>, prev: &mut Vec<f32>) {
        observe_slots(
            &self.scenes,
            self.slots.iter().map(|s| (s.scene, s.state)),
            feats,
        );
        for s in &self.slots {
            let sc = &self.scenes[s.scene];
            target.extend_from_slice(
                self.embeddings
                    .get(&sc.targets[s.target].0)
                    .expect("checked at construction"),
            );
            prev.extend_from_slice(&s.prev);
        }
    }

    /// Apply one action per slot (with the probabilities it was drawn from, the next
    /// observation's previous-action input). Finished slots start a new episode at once.
    fn step(&mut self, actions: &[usize], probs: &[f32]) -> Vec<StepResult> {
        let mut out = Vec::with_capacity(self.slots.len());
        let mut slots = std::mem::take(&mut self.slots);
        for (i, slot) in slots.iter_mut().enumerate() {
            let action = Action::from_index(actions[i]).expect("action index");
            let sc = &self.scenes[slot.scene];
            let target = &sc.targets[slot.target].0;
            let o = self.reward.evaluate(&sc.scene, slot.state, action, target);
            slot.state = sc.scene.graph.step(slot.state, action).state;
            slot.steps += 1;
            slot.ret += o.reward;
            slot.prev
                .copy_from_slice(&probs[i * NUM_ACTIONS..(i + 1) * NUM_ACTIONS]);
            let done = o.done || slot.steps >= self.step_limit;
            let end = done.then_some(EpisodeEnd {
                success: o.success,
                reward: slot.ret,
                length: slot.steps,
                optimal: slot.optimal,
                objects_found: 0.0,
            });
            if done {
                self.reset_slot(slot);
            }
            out.push(StepResult {
                reward: o.reward,
                done,
                end,
            });
        }
        self.slots = slots;
        out
    }
}

/// Indices of the scenes passing `keep`, grouped by room type (RoomType::ALL order,
/// types without scenes left out): the room-type cycle of SAVN's training.
fn scenes_by_type(scenes: &[EnvScene], keep: impl Fn(&EnvScene) -> bool) -> Vec<Vec<usize>> {
    RoomType::ALL
        .iter()
        .map(|&rt| {
            (0..scenes.len())
                .filter(|&i| scenes[i].scene.room_type() == rt && keep(&scenes[i]))
                .collect::<Vec<_>>()
        })
        .filter(|v| !v.is_empty())
        .collect()
}

/// The feature shape shared by all scenes, or an error naming the odd one.
fn common_shape(scenes: &[EnvScene]) -> Result<[usize; 3], TrainError> {
    let first = scenes
        .first()
        .ok_or_else(|| TrainError::Data("no training scenes".into()))?;
    let shape: [usize; 3] = first.features.header.shape[..]
        .try_into()
        .map_err(|_| TrainError::Data("features are not C x H x W".into()))?;
    for s in scenes {
        if s.features.header.shape != shape {
            return Err(TrainError::Data(format!(
                "{}: feature shape {:?}, expected {shape:?}",
                s.scene.name, s.features.header.shape
            )));
        }
    }
    Ok(shape)
}

/// One running exploration.
#[derive(Serialize, Deserialize)]
struct ExploreSlot {
    scene: usize,
    state: StateId,
    steps: usize,
    ret: f32,
    prev: [f32; NUM_ACTIONS],
    reward: ExplorationReward,
    cycle: Vec<usize>,
    cycle_pos: usize,
}

/// B parallel exploration runs (paper Sec. 3.3.1): no target; the reward is
/// Eq. 1 (+10 / N_obj for each object seen for the first time in this run, else -0.01);
/// each run lasts `step_limit` steps (200). Done is a no-op that costs a step, as in
/// [`navmem_agent::run_exploration`]. Runs start at a random horizon-0 state of a random
/// room of the next type of the slot's cycle. Objects in view at the start count as seen.
/// With a position bonus B ([`ExploreFeatureEnv::with_position_bonus`]) each position entered
/// for the first time also earns B / N_pos (see [`ExplorationReward`]).
pub struct ExploreFeatureEnv {
    scenes: Arc<Vec<EnvScene>>,
    by_type: Vec<Vec<usize>>,
    /// Steps per exploration run ([`navmem_agent::EXPLORATION_STEPS`], 200, by default).
    pub step_limit: usize,
    slots: Vec<ExploreSlot>,
    rng: ChaCha8Rng,
    shape: [usize; 3],
    position_bonus: f32,
}

impl ExploreFeatureEnv {
    /// The paper's reward (Eq. 1).
    pub fn new(scenes: Arc<Vec<EnvScene>>, num_envs: usize, seed: u64) -> Result<Self, TrainError> {
        Self::with_position_bonus(scenes, num_envs, seed, 0.0)
    }

    /// Eq. 1 plus `position_bonus / N_pos` for each newly entered position.
    pub fn with_position_bonus(
        scenes: Arc<Vec<EnvScene>>,
        num_envs: usize,
        seed: u64,
        position_bonus: f32,
    ) -> Result<Self, TrainError> {
        use rand::SeedableRng;
        if !position_bonus.is_finite() || position_bonus < 0.0 {
            return Err(TrainError::Config(format!(
                "exploration position bonus {position_bonus}: must be finite and >= 0"
            )));
        }
        let shape = common_shape(&scenes)?;
        let by_type = scenes_by_type(&scenes, |_| true);
        let mut env = ExploreFeatureEnv {
            scenes,
            by_type,
            step_limit: navmem_agent::EXPLORATION_STEPS,
            slots: Vec::new(),
            rng: ChaCha8Rng::seed_from_u64(seed),
            shape,
            position_bonus,
        };
        for _ in 0..num_envs {
            let mut cycle: Vec<usize> = (0..env.by_type.len()).collect();
            cycle.shuffle(&mut env.rng);
            let slot = env.new_run(cycle, 0);
            env.slots.push(slot);
        }
        Ok(env)
    }

    fn new_run(&mut self, cycle: Vec<usize>, cycle_pos: usize) -> ExploreSlot {
        let list = &self.by_type[cycle[cycle_pos]];
        let scene = list[self.rng.random_range(0..list.len())];
        let sc = &self.scenes[scene].scene;
        let starts: Vec<StateId> = (0..sc.graph.len() as StateId)
            .filter(|&s| sc.graph.key(s).horizon == 0)
            .collect();
        let state = starts[self.rng.random_range(0..starts.len())];
        let mut reward = ExplorationReward::new(sc).with_position_bonus(sc, self.position_bonus);
        reward.observe(sc, state);
        ExploreSlot {
            scene,
            state,
            steps: 0,
            ret: 0.0,
            prev: [0.0; NUM_ACTIONS],
            reward,
            cycle_pos: (cycle_pos + 1) % cycle.len(),
            cycle,
        }
    }
}

impl TrainEnv for ExploreFeatureEnv {
    fn num_envs(&self) -> usize {
        self.slots.len()
    }
    fn feature_shape(&self) -> [usize; 3] {
        self.shape
    }
    fn embed_dim(&self) -> usize {
        0
    }
    fn set_step_limit(&mut self, steps: usize) {
        self.step_limit = steps;
    }
    fn save_state(&self) -> Option<serde_json::Value> {
        save_slots(&self.slots, &self.rng)
    }
    fn load_state(&mut self, state: &serde_json::Value) -> Result<(), String> {
        let (slots, rng) = load_slots(state, self.slots.len(), |s: &ExploreSlot| {
            let sc = self
                .scenes
                .get(s.scene)
                .ok_or_else(|| format!("scene {} of {}", s.scene, self.scenes.len()))?;
            if s.state as usize >= sc.scene.graph.len() {
                return Err(format!(
                    "state {} out of range in {}",
                    s.state, sc.scene.name
                ));
            }
            if !s.reward.fits(&sc.scene) {
                return Err(format!("exploration reward does not fit {}", sc.scene.name));
            }
            check_cycle(&s.cycle, s.cycle_pos, self.by_type.len())
        })?;
        self.slots = slots;
        self.rng = rng;
        Ok(())
    }
    fn observe(&self, feats: &mut Vec<f32>, _target: &mut Vec<f32>, prev: &mut Vec<f32>) {
        observe_slots(
            &self.scenes,
            self.slots.iter().map(|s| (s.scene, s.state)),
            feats,
        );
        for s in &self.slots {
            prev.extend_from_slice(&s.prev);
        }
    }
    fn step(&mut self, actions: &[usize], probs: &[f32]) -> Vec<StepResult> {
        let mut out = Vec::with_capacity(self.slots.len());
        for i in 0..self.slots.len() {
            let action = Action::from_index(actions[i]).expect("action index");
            let slot = &mut self.slots[i];
            let sc = &self.scenes[slot.scene].scene;
            slot.state = sc.graph.step(slot.state, action).state;
            let r = slot.reward.observe(sc, slot.state);
            slot.steps += 1;
            slot.ret += r;
            slot.prev
                .copy_from_slice(&probs[i * NUM_ACTIONS..(i + 1) * NUM_ACTIONS]);
            let done = slot.steps >= self.step_limit;
            let end = done.then(|| EpisodeEnd {
                success: false,
                reward: slot.ret,
                length: slot.steps,
                optimal: 0,
                objects_found: slot.reward.found() as f32 / sc.objects.len().max(1) as f32,
            });
            if done {
                let cycle = std::mem::take(&mut slot.cycle);
                let pos = slot.cycle_pos;
                self.slots[i] = self.new_run(cycle, pos);
            }
            out.push(StepResult {
                reward: r,
                done,
                end,
            });
        }
        out
    }
}
