//! `MemoryEnv`: the navigation episodes of [`FeatureEnv`] with the memory policy's hint
//! maps. The environment holds the simulator's truth (the pooled explorations' states);
//! the policy sees only the feature maps it hands out.
//!
//! Exploring a room and building its graph per training episode would cost more than the
//! episode itself (200 explorer steps and ~20,000 S_f pairs for a 30-step episode), so the
//! graphs come from a [`MemoryPool`] built once before training: `per_scene` explorations
//! of every training room by the trained explorer, from seeded random starts. Each episode
//! draws one of its room's graphs; exploring from the episode's start (the protocol), the
//! episode then starts where that graph's exploration began. Relocalisations (top-k nodes of a state against a graph)
//! are cached per (graph, state), so after the first visits a step costs a table look-up
//! plus copying k feature maps.

use std::sync::Arc;

use navmem_memory::Routes;
use navmem_sim::StateId;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use navmem_envs::{EnvScene, FeatureEnv};
use navmem_rl::{PolicyAgent, StepResult, TrainEnv, TrainError};

use crate::{view_embedding, ExplorationMap, MemoryTools};

/// One pooled exploration with the route of every target of its room.
pub struct PooledMap {
    /// The exploration and its memory graph.
    pub map: ExplorationMap,
    /// Target node per target index of the scene (`EnvScene::target_name`).
    pub target_nodes: Vec<usize>,
    /// Routes to each target node, in the order of `target_nodes`.
    pub routes: Vec<Routes>,
}

/// Several explorations per training room, built once.
pub struct MemoryPool {
    /// `maps[scene]`: that scene's explorations.
    pub maps: Vec<Vec<PooledMap>>,
}

impl MemoryPool {
    /// `per_scene` explorations of each scene (in parallel over scenes; deterministic for
    /// a seed), with S_o target nodes for every target word of the scene (`embeddings`:
    /// the words S_o was trained on).
    pub fn build(
        scenes: &[EnvScene],
        explorer: &PolicyAgent,
        tools: &MemoryTools,
        embeddings: &navmem_data::embeddings::TargetEmbeddings,
        per_scene: usize,
        seed: u64,
        progress: Option<&(dyn Fn() + Sync)>,
    ) -> Result<Self, TrainError> {
        let want = tools.so.input_dims().1;
        if embeddings.dim() != want {
            return Err(TrainError::Config(format!(
                "S_o takes {want}-d target words; the words given are {}-d",
                embeddings.dim()
            )));
        }
        let maps = navmem_agent::par_map_cloned(
            explorer,
            scenes,
            |ex, es| -> Result<Vec<PooledMap>, TrainError> {
                let starts = navmem_agent::exploration_starts(&es.scene, per_scene, seed);
                let out = starts
                    .iter()
                    .enumerate()
                    .map(|(r, &xs)| {
                        let map = ExplorationMap::explore(
                            es,
                            tools.exploration,
                            ex,
                            xs,
                            &tools.sf,
                            &tools.rule,
                            tools.steps,
                            seed ^ ((r as u64) << 32) ^ es.scene.id.seed_key(),
                        )
                        .map_err(|e| TrainError::Data(e.to_string()))?;
                        let mut target_nodes = Vec::new();
                        let mut routes = Vec::new();
                        for t in 0..es.num_targets() {
                            let word = embeddings
                                .get(es.target_name(t))
                                .map_err(|e| TrainError::Data(e.to_string()))?;
                            let scores = map.target_scores(es, &tools.so, word);
                            let truth = map.truth(es, map.nodes[0]);
                            let tn = tools.target_node(&scores, es.target_name(t), Some(&truth));
                            routes.push(map.graph.routes_to(tn));
                            target_nodes.push(tn);
                        }
                        Ok(PooledMap {
                            map,
                            target_nodes,
                            routes,
                        })
                    })
                    .collect::<Result<Vec<_>, TrainError>>()?;
                if let Some(p) = progress {
                    p();
                }
                Ok(out)
            },
        )
        .into_iter()
        .collect::<Result<Vec<_>, _>>()?;
        Ok(MemoryPool { maps })
    }
}

/// Navigation episodes with K hint maps per step from pooled memory graphs.
pub struct MemoryEnv {
    nav: FeatureEnv,
    pool: Arc<MemoryPool>,
    tools: Arc<MemoryTools>,
    k: usize,
    /// Pool entry of each slot's episode.
    slot_map: Vec<usize>,
    /// Relocalisation cache: `reloc[scene][map][state]` = top-k node ids (empty until the
    /// map is first used; `u16::MAX` = not yet computed).
    reloc: Vec<Vec<Vec<u16>>>,
    /// S_f embeddings of visited states per scene (computed on first use).
    emb: Vec<Vec<Option<Box<[f32]>>>>,
    rng: ChaCha8Rng,
}

impl MemoryEnv {
    /// Wrap the navigation episodes of `nav` with `k` hint maps per step (1..=16) from
    /// `pool`, which must hold at least one map for every scene of `nav`; seeded draws of the
    /// pool entry per episode.
    pub fn new(
        nav: FeatureEnv,
        pool: Arc<MemoryPool>,
        tools: Arc<MemoryTools>,
        k: usize,
        seed: u64,
    ) -> Result<Self, TrainError> {
        let scenes = nav.scenes().clone();
        if pool.maps.len() != scenes.len() {
            return Err(TrainError::Data(format!(
                "memory pool has maps for {} scenes, the environment {}",
                pool.maps.len(),
                scenes.len()
            )));
        }
        if let Some((i, _)) = pool.maps.iter().enumerate().find(|(_, m)| m.is_empty()) {
            return Err(TrainError::Data(format!(
                "memory pool has no map of {}",
                scenes[i].scene.name
            )));
        }
        if k == 0 || k > 16 {
            return Err(TrainError::Config(format!("hint count {k} (1..=16)")));
        }
        let reloc = pool
            .maps
            .iter()
            .map(|m| vec![Vec::new(); m.len()])
            .collect();
        let emb = scenes
            .iter()
            .map(|s| vec![None; s.scene.graph.len()])
            .collect();
        let mut env = MemoryEnv {
            slot_map: Vec::new(),
            nav,
            pool,
            tools,
            k,
            reloc,
            emb,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x6d65_6d6f),
        };
        env.slot_map = vec![0; env.nav.num_envs()];
        for i in 0..env.nav.num_envs() {
            env.new_episode(i);
        }
        Ok(env)
    }

    /// Slot `i`'s running episode: the inner navigation slot (scene, target, state) and
    /// the pool entry of its graph.
    pub fn slot(&self, i: usize) -> ((usize, usize, StateId), usize) {
        (self.nav.slot(i), self.slot_map[i])
    }

    /// The pooled explorations the episodes draw from.
    pub fn pool(&self) -> &MemoryPool {
        &self.pool
    }

    /// The states of slot `i`'s hint nodes now: the next node towards the target from each
    /// of the top-k relocalisation candidates of the current view.
    pub fn hint_states(&mut self, i: usize) -> Vec<StateId> {
        let (scene, target, state) = self.nav.slot(i);
        let m = self.slot_map[i];
        let cands = self.relocalize(scene, m, state);
        let pm = &self.pool.maps[scene][m];
        cands
            .iter()
            .map(|&c| pm.map.nodes[pm.routes[target].next_hop(c)])
            .collect()
    }

    /// Slot `i` began an episode: draw its graph from the pool; with
    /// `ExplorationStart::EpisodeStart` the episode starts where that exploration did (the
    /// agent explored from its own start).
    fn new_episode(&mut self, i: usize) {
        let scene = self.nav.slot(i).0;
        let m = self.rng.random_range(0..self.pool.maps[scene].len());
        self.slot_map[i] = m;
        if self.tools.explore_from == navmem_agent::ExplorationStart::EpisodeStart {
            let start = self.pool.maps[scene][m].map.nodes[0];
            self.nav.restart_at(i, start);
        }
    }

    /// The top-k nodes of `state` against map `m` of `scene` (cached).
    fn relocalize(&mut self, scene: usize, m: usize, state: StateId) -> Vec<usize> {
        let k = self.k;
        let es = &self.nav.scenes()[scene];
        let cache = &mut self.reloc[scene][m];
        if cache.is_empty() {
            *cache = vec![u16::MAX; es.scene.graph.len() * k];
        }
        let row = state as usize * k;
        if cache[row] == u16::MAX {
            let e = self.emb[scene][state as usize]
                .get_or_insert_with(|| view_embedding(es, &self.tools.sf, state).into())
                .clone();
            let map = &self.pool.maps[scene][m].map;
            let top = self
                .tools
                .relocalize(&map.graph, &e, k, Some(&map.truth(es, state)));
            for j in 0..k {
                // Fewer nodes than k: repeat the last candidate.
                let c = top[j.min(top.len() - 1)].0;
                cache[row + j] = c as u16;
            }
        }
        cache[row..row + k].iter().map(|&c| c as usize).collect()
    }
}

/// The memory environment's saved state: the navigation episodes, each slot's pool entry
/// and the stream that draws them (the relocalisation caches are recomputed).
#[derive(serde::Serialize, serde::Deserialize)]
struct SavedMemoryEnv {
    nav: serde_json::Value,
    slot_map: Vec<usize>,
    rng: ChaCha8Rng,
}

impl TrainEnv for MemoryEnv {
    fn save_state(&self) -> Option<serde_json::Value> {
        serde_json::to_value(SavedMemoryEnv {
            nav: self.nav.save_state()?,
            slot_map: self.slot_map.clone(),
            rng: self.rng.clone(),
        })
        .ok()
    }
    fn load_state(&mut self, state: &serde_json::Value) -> Result<(), String> {
        let saved: SavedMemoryEnv =
            serde_json::from_value(state.clone()).map_err(|e| e.to_string())?;
        if saved.slot_map.len() != self.slot_map.len() {
            return Err(format!(
                "{} slots saved, the environment has {}",
                saved.slot_map.len(),
                self.slot_map.len()
            ));
        }
        self.nav.load_state(&saved.nav)?;
        for (i, &m) in saved.slot_map.iter().enumerate() {
            let scene = self.nav.slot(i).0;
            if m >= self.pool.maps[scene].len() {
                return Err(format!(
                    "slot {i}: pool entry {m} of {} maps",
                    self.pool.maps[scene].len()
                ));
            }
        }
        self.slot_map = saved.slot_map;
        self.rng = saved.rng;
        Ok(())
    }
    fn num_envs(&self) -> usize {
        self.nav.num_envs()
    }
    fn feature_shape(&self) -> [usize; 3] {
        self.nav.feature_shape()
    }
    fn embed_dim(&self) -> usize {
        self.nav.embed_dim()
    }
    fn set_step_limit(&mut self, steps: usize) {
        self.nav.set_step_limit(steps);
    }
    fn observe(&self, feats: &mut Vec<f32>, target: &mut Vec<f32>, prev: &mut Vec<f32>) {
        self.nav.observe(feats, target, prev);
    }
    fn step(&mut self, actions: &[usize], probs: &[f32]) -> Vec<StepResult> {
        let res = self.nav.step(actions, probs);
        for (i, r) in res.iter().enumerate() {
            if r.done {
                self.new_episode(i);
            }
        }
        res
    }
    fn num_hints(&self) -> usize {
        self.k
    }
    fn observe_hints(&mut self, out: &mut [Vec<f32>]) {
        let states: Vec<_> = (0..self.nav.num_envs())
            .map(|i| self.hint_states(i))
            .collect();
        let scenes = self.nav.scenes();
        for (j, hint) in out.iter_mut().enumerate() {
            let views: Vec<_> = states
                .iter()
                .enumerate()
                .map(|(i, st)| (&scenes[self.nav.slot(i).0], st[j]))
                .collect();
            navmem_envs::env::append_features_hwc(&views, hint);
        }
    }
}
