//! The map memory in the navigation stage, wired to the learned networks: S_f as the
//! memory graph's [`Similarity`] and S_o as the target-node scorer; the memory agents
//! ([`MemoryAgent`], [`PlannerAgent`]), which build their memory from their own
//! observations; and the diagnostics the paper names as its weak point: how good the
//! shortcuts, the target node, the relocalisation and the route hints are, measured
//! against the simulator's ground truth.

use std::sync::Arc;

use burn::tensor::activation::sigmoid;
use burn::tensor::{Device, Tensor, TensorData};
use navmem_agent::{
    run_exploration, Agent, AgentError, EpisodeContext, Experience, Explorer, FrontierExplorer,
    GroundTruth, Observation, Privileged, PrivilegedAgent, PrivilegedExplorer, View,
};
use navmem_data::embeddings::TargetEmbeddings;
use navmem_memory::{hints, route_hints, Hint, MemoryGraph, Routes, ShortcutRule, Similarity};
use navmem_nn::similarity::{true_distance, ObjectNet, PlaceNet, PLACE_EMBED};
use navmem_sim::{Action, NavScene, StateId};
use navmem_task::Episode;
use serde::{Deserialize, Serialize};

use navmem_envs::{EnvScene, SceneBank};
use navmem_rl::PolicyAgent;

/// S_f over node embeddings (computed once per node by [`PlaceNet::embed_all`]).
pub struct PlaceSimilarity {
    /// The trained place network (its embedding and pair head).
    pub net: PlaceNet,
    device: Device,
}

impl PlaceSimilarity {
    /// S_f with this trained place network.
    pub fn new(net: PlaceNet) -> Self {
        PlaceSimilarity {
            net,
            device: Device::flex(),
        }
    }
    /// Embeddings of flattened feature rows.
    pub fn embed(&self, feats: &[f32]) -> Vec<Vec<f32>> {
        self.net
            .embed_all(feats, &self.device)
            .chunks(PLACE_EMBED)
            .map(<[f32]>::to_vec)
            .collect()
    }
    /// The embedding of one view's feature row (a relocalisation query).
    pub fn embed_one(&self, feats: &[f32]) -> Vec<f32> {
        self.embed(feats).pop().expect("one row, one embedding")
    }
}

impl Similarity for PlaceSimilarity {
    fn score(&self, a: &[f32], b: &[f32]) -> f32 {
        self.net.score_one_to_many(a, b, &self.device)[0]
    }
    /// One batched head pass over all nodes.
    fn score_all(&self, query: &[f32], nodes: &[Vec<f32>]) -> Vec<f32> {
        if nodes.is_empty() {
            return Vec::new();
        }
        let n = nodes.len();
        let d = PLACE_EMBED;
        let flat: Vec<f32> = nodes.iter().flatten().copied().collect();
        let a = Tensor::<2>::from_data(TensorData::new(query.repeat(n), [n, d]), &self.device);
        let b = Tensor::<2>::from_data(TensorData::new(flat, [n, d]), &self.device);
        sigmoid(self.net.pair_logits(a, b))
            .into_data()
            .try_to_vec::<f32>()
            .expect("f32")
    }
    /// The graph's n^2 / 2 pairs in a few batched head passes (one pass per row costs
    /// ~0.5 ms of tensor set-up each, most of a graph's building).
    fn score_later(&self, nodes: &[Vec<f32>], gap: usize) -> Vec<f32> {
        const PAIRS: usize = 8192;
        let (n, d) = (nodes.len(), PLACE_EMBED);
        let pairs: Vec<(usize, usize)> = (0..n)
            .flat_map(|i| (i + gap..n).map(move |j| (i, j)))
            .collect();
        let mut out = Vec::with_capacity(pairs.len());
        for chunk in pairs.chunks(PAIRS) {
            let m = chunk.len();
            let (mut a, mut b) = (Vec::with_capacity(m * d), Vec::with_capacity(m * d));
            for &(i, j) in chunk {
                a.extend_from_slice(&nodes[i]);
                b.extend_from_slice(&nodes[j]);
            }
            let a = Tensor::<2>::from_data(TensorData::new(a, [m, d]), &self.device);
            let b = Tensor::<2>::from_data(TensorData::new(b, [m, d]), &self.device);
            out.extend(
                sigmoid(self.net.pair_logits(a, b))
                    .into_data()
                    .try_to_vec::<f32>()
                    .expect("f32"),
            );
        }
        out
    }
}

/// The simulator's record of one exploration as a map memory, for the training
/// environments and the diagnostics (which may read the truth): node i is the i-th
/// visited state (the start first), `actions[i]` led from node i to node i + 1. Agents
/// build their own memory from what they observed ([`EpisodeMemory`]).
#[derive(Debug, Clone)]
pub struct ExplorationMap {
    /// The true state of each node, the start first.
    pub nodes: Vec<StateId>,
    /// The explorer's actions: `actions[i]` led from node i to node i + 1.
    pub actions: Vec<Action>,
    /// The memory graph over the nodes' S_f embeddings.
    pub graph: MemoryGraph,
}

impl ExplorationMap {
    /// Run the explorer `who` names (`learned`, or for the diagnostic a fresh frontier
    /// planner) for `steps` steps from `start` and build the graph with S_f.
    #[allow(clippy::too_many_arguments)]
    pub fn explore(
        es: &EnvScene,
        who: ExplorationPolicy,
        learned: &mut dyn Explorer,
        start: StateId,
        sf: &PlaceSimilarity,
        rule: &ShortcutRule,
        steps: usize,
        seed: u64,
    ) -> Result<Self, AgentError> {
        let (rec, _) = match who {
            ExplorationPolicy::Learned => {
                run_exploration(learned, &es.scene, es, start, steps, seed)?
            }
            ExplorationPolicy::Frontier => {
                let mut frontier = Privileged(FrontierExplorer::default());
                run_exploration(&mut frontier, &es.scene, es, start, steps, seed)?
            }
        };
        Ok(Self::from_walk(es, rec.states, rec.actions, sf, rule))
    }

    /// The map of a given walk (`actions.len() + 1 == states.len()`).
    pub fn from_walk(
        es: &EnvScene,
        states: Vec<StateId>,
        actions: Vec<Action>,
        sf: &PlaceSimilarity,
        rule: &ShortcutRule,
    ) -> Self {
        let emb = sf.embed(&place_features_of(es, &states));
        ExplorationMap {
            graph: MemoryGraph::build(emb, sf, rule),
            nodes: states,
            actions,
        }
    }

    /// Whether each action of the walk moved the agent (node i and i + 1 differ).
    pub fn moved(&self) -> Vec<bool> {
        self.nodes.windows(2).map(|w| w[0] != w[1]).collect()
    }

    /// The target node: the node S_o scores highest for the target word.
    pub fn target_node(&self, es: &EnvScene, so: &ObjectNet, word: &[f32]) -> usize {
        MemoryGraph::best_node(&self.target_scores(es, so, word))
            .expect("an exploration has at least its start")
    }

    /// S_o's visibility probability of the target word at every node.
    pub fn target_scores(&self, es: &EnvScene, so: &ObjectNet, word: &[f32]) -> Vec<f32> {
        let d = es.features.header.shape.iter().product();
        target_scores(so, &features_of(es, &self.nodes), d, word)
    }

    /// The truth about this map with the agent at `state` (for [`MemoryTools`]).
    pub fn truth<'a>(&'a self, es: &'a EnvScene, state: StateId) -> MemoryTruth<'a> {
        MemoryTruth {
            scene: &es.scene,
            nodes: &self.nodes,
            state,
        }
    }
}

/// S_o's visibility probability of the target word for each of the feature rows
/// `features` (`d` values each, channels-last).
fn target_scores(so: &ObjectNet, features: &[f32], d: usize, word: &[f32]) -> Vec<f32> {
    so.score_states(features, d, word, &Device::flex())
}

/// Flattened channels-last features of `states` (what the policies and S_o see).
fn features_of(es: &EnvScene, states: &[StateId]) -> Vec<f32> {
    let mut feats = Vec::new();
    states.iter().for_each(|&s| es.features_hwc(s, &mut feats));
    feats
}

/// The same as S_f sees them (the scene's place features where it has them).
fn place_features_of(es: &EnvScene, states: &[StateId]) -> Vec<f32> {
    let mut feats = Vec::new();
    states
        .iter()
        .for_each(|&s| es.place_features_hwc(s, &mut feats));
    feats
}

/// The S_f embedding of the view at state `s`.
pub fn view_embedding(es: &EnvScene, sf: &PlaceSimilarity, s: StateId) -> Vec<f32> {
    sf.embed_one(&place_features_of(es, &[s]))
}

/// The nodes of the `k` hints (the next node on the route from each of the top-k
/// relocalisation candidates), padded with the last one when the graph is smaller.
pub fn hint_nodes(hs: &[Hint], k: usize) -> Vec<usize> {
    let mut out: Vec<usize> = hs.iter().map(|h| h.next).collect();
    let last = *out.last().unwrap_or(&0);
    out.resize(k, last);
    out
}

/// The states of the `k` hint nodes of `map` (see [`hint_nodes`]).
pub fn hint_states(map: &ExplorationMap, hs: &[Hint], k: usize) -> Vec<StateId> {
    hint_nodes(hs, k)
        .into_iter()
        .map(|n| map.nodes[n])
        .collect()
}

/// The simulator's truth about one map memory, for the privileged diagnostics: the
/// scene, the true state of every node and the agent's state.
pub struct MemoryTruth<'a> {
    /// The room the memory was built in.
    pub scene: &'a NavScene,
    /// The true state of each node.
    pub nodes: &'a [StateId],
    /// The agent's true state now.
    pub state: StateId,
}

/// The networks and rules of the navigation stage, shared (read-only) by agents.
pub struct MemoryTools {
    /// S_f: the place similarity of the memory graph and the relocalisation.
    pub sf: PlaceSimilarity,
    /// S_o: scores each node's view for the target word (the target node).
    pub so: ObjectNet,
    /// How shortcut edges of the graph are chosen.
    pub rule: ShortcutRule,
    /// Exploration budget (200).
    pub steps: usize,
    /// How views are matched to nodes (S_f, or the simulator's truth for diagnostics).
    pub reloc: Relocalization,
    /// How the target node is chosen (S_o, or the simulator's truth for diagnostics).
    pub target: TargetChoice,
    /// Where the exploration of an episode starts (the training environment's episodes;
    /// evaluation passes it to the runner).
    pub explore_from: ExplorationStart,
    /// Who explores an evaluated episode's room (the trained explorer, or a privileged
    /// planner for diagnostics).
    pub exploration: ExplorationPolicy,
}

/// The diagnostics among these memory settings that read the simulator's truth, each as
/// its flag and as the short label every output of such a run carries
/// (`("--target-node oracle", "oracle target")`); empty for the paper's pipeline.
pub fn privileged_diagnostics(
    reloc: Relocalization,
    target: TargetChoice,
    exploration: ExplorationPolicy,
) -> Vec<(&'static str, &'static str)> {
    let mut out = Vec::new();
    match reloc {
        Relocalization::Sf => {}
        Relocalization::Oracle => out.push(("--relocalize oracle", "oracle relocalisation")),
        Relocalization::Random => out.push(("--relocalize random", "random relocalisation")),
    }
    if target == TargetChoice::Oracle {
        out.push(("--target-node oracle", "oracle target"));
    }
    if exploration == ExplorationPolicy::Frontier {
        out.push(("--exploration frontier", "frontier exploration"));
    }
    out
}

/// Who explores in the exploration stage of an evaluated episode.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum ExplorationPolicy {
    /// The paper's: the trained exploration policy.
    #[default]
    Learned,
    /// A diagnostic upper bound, not a navigation method: the frontier planner with the
    /// true map ([`FrontierExplorer`]), which visits about three times as many positions
    /// in 200 steps. It answers "would a better-covering exploration make the memory help?".
    Frontier,
}

impl ExplorationPolicy {
    /// Who explores, in words (for messages).
    pub fn describe(self) -> &'static str {
        match self {
            ExplorationPolicy::Learned => "the explorer",
            ExplorationPolicy::Frontier => "the frontier planner (privileged: true map)",
        }
    }
}

pub use navmem_agent::ExplorationStart;

/// How the target node of an episode's graph is chosen.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum TargetChoice {
    /// The paper's: the node S_o scores highest for the target word.
    #[default]
    So,
    /// A diagnostic upper bound, not a navigation method: the explored node truly nearest
    /// to a view of the target (one that sees it when the exploration saw it; ties by S_o
    /// score). With `Relocalization::Oracle` it gives the hints a perfect memory would.
    Oracle,
}

/// How the current view is matched to graph nodes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Relocalization {
    /// The paper's: the top-k nodes by S_f against the view.
    #[default]
    Sf,
    /// A diagnostic upper bound, not a navigation method: the k nodes truly nearest to the
    /// agent's state (simulator shortest-path steps, the shorter direction; ties by S_f
    /// score). It answers "would the policy use the hints if relocalisation were right?".
    Oracle,
    /// A control, not a navigation method: k distinct nodes drawn at random (seeded by the
    /// graph and the state, so a state always gets the same ones). The hints stay of the
    /// same kind (route next nodes, views of explored places) but no longer depend on the
    /// view: a gain that survives them is not the relocalisation's.
    Random,
}

impl MemoryTools {
    /// Whether S_f and S_o fit the scenes' features: S_f reads the place features (or
    /// the features where there are none), S_o the features' channels.
    pub fn check_scenes(&self, scenes: &[EnvScene]) -> Result<(), navmem_rl::TrainError> {
        let Some(es) = scenes.first() else {
            return Ok(());
        };
        let place: usize = es.place_shape().iter().product();
        if self.sf.net.input_dim() != place {
            return Err(navmem_rl::TrainError::Config(format!(
                "S_f takes {} values per state but the features it sees have shape {:?} \
                 ({place}); train S_f on these features (`navmem train similarity`, with \
                 the same --place-encoder) or pass the encoder it was trained on",
                self.sf.net.input_dim(),
                es.place_shape()
            )));
        }
        let c = es.features.header.shape[0];
        if self.so.input_dims().0 != c {
            return Err(navmem_rl::TrainError::Config(format!(
                "S_o takes {} channels but the features have shape {:?}",
                self.so.input_dims().0,
                es.features.header.shape
            )));
        }
        Ok(())
    }

    /// The diagnostics among these settings that read the simulator's truth (empty for
    /// the paper's pipeline), by flag: an agent with any of them must be played as
    /// privileged.
    pub fn privileged_settings(&self) -> Vec<&'static str> {
        privileged_diagnostics(self.reloc, self.target, self.exploration)
            .into_iter()
            .map(|(flag, _)| flag)
            .collect()
    }

    /// The top-k relocalisation candidates of the view with S_f embedding `query` among
    /// the nodes of `graph`, best first, with their scores. The diagnostics read `truth`
    /// (given wherever [`Self::privileged_settings`] is not empty).
    pub fn relocalize(
        &self,
        graph: &MemoryGraph,
        query: &[f32],
        k: usize,
        truth: Option<&MemoryTruth>,
    ) -> Vec<(usize, f32)> {
        let need = || truth.expect("a relocalisation diagnostic is played with the truth");
        match self.reloc {
            Relocalization::Sf => graph.relocalize(&self.sf, query, k),
            Relocalization::Oracle => {
                let t = need();
                let scores = self.sf.score_all(query, graph.embeddings());
                let dist = t.scene.graph.distances_either_way(t.state);
                let d = |n: usize| dist[t.nodes[n] as usize];
                let mut idx: Vec<usize> = (0..t.nodes.len()).collect();
                idx.sort_by(|&a, &b| {
                    d(a).cmp(&d(b))
                        .then(scores[b].total_cmp(&scores[a]))
                        .then(a.cmp(&b))
                });
                idx.truncate(k);
                idx.into_iter().map(|n| (n, scores[n])).collect()
            }
            Relocalization::Random => {
                use rand::SeedableRng;
                let t = need();
                let n = t.nodes.len();
                let seed = ((t.state as u64) << 32) ^ ((t.nodes[0] as u64) << 12) ^ n as u64;
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
                let scores = self.sf.score_all(query, graph.embeddings());
                rand::seq::index::sample(&mut rng, n, k.min(n))
                    .into_iter()
                    .map(|i| (i, scores[i]))
                    .collect()
            }
        }
    }

    /// The target node for category `category` given S_o's `scores` of every node (the
    /// oracle diagnostic reads `truth`).
    pub fn target_node(
        &self,
        scores: &[f32],
        category: &str,
        truth: Option<&MemoryTruth>,
    ) -> usize {
        match self.target {
            TargetChoice::So => {
                MemoryGraph::best_node(scores).expect("an exploration has at least its start")
            }
            TargetChoice::Oracle => {
                let t = truth.expect("the target-node diagnostic is played with the truth");
                let dist = t.scene.distances_to_category(category);
                (0..t.nodes.len())
                    .min_by(|&a, &b| {
                        dist[t.nodes[a] as usize]
                            .cmp(&dist[t.nodes[b] as usize])
                            .then(scores[b].total_cmp(&scores[a]))
                            .then(a.cmp(&b))
                    })
                    .expect("an exploration has at least its start")
            }
        }
    }

    /// Hints for the view with S_f embedding `query`: for each relocalisation candidate,
    /// the next node of its route.
    pub fn hints(
        &self,
        graph: &MemoryGraph,
        routes: &Routes,
        query: &[f32],
        k: usize,
        truth: Option<&MemoryTruth>,
    ) -> Vec<Hint> {
        route_hints(routes, self.relocalize(graph, query, k, truth))
    }
}

/// What the memory did at one navigation step (for pictures).
#[derive(Debug, Clone)]
pub struct MemoryStep {
    /// The hints given to the policy at that step, one per relocalisation candidate.
    pub hints: Vec<Hint>,
}

/// One episode's map memory as the agent built it from its own exploration: the graph
/// over the views it saw (node i = step i of its exploration), the actions it took and
/// whether each succeeded, each node's view, S_o's target node and the routes to it.
#[derive(Debug, Clone)]
pub struct EpisodeMemory {
    /// The graph over the views of the exploration.
    pub graph: MemoryGraph,
    /// The exploration's actions: `actions[i]` led from node i to node i + 1.
    pub actions: Vec<Action>,
    /// Whether each exploration action succeeded (the agent moved or turned).
    pub moved: Vec<bool>,
    /// Each node's view, channels-last, `dim` values each (the hint maps).
    features: Vec<f32>,
    dim: usize,
    /// S_o's probability that each node's view sees the target.
    pub target_scores: Vec<f32>,
    /// The target node (S_o's choice, or the truth's with [`TargetChoice::Oracle`]).
    pub target: usize,
    /// Every node's route to the target node.
    pub routes: Routes,
}

impl EpisodeMemory {
    /// The number of nodes.
    pub fn len(&self) -> usize {
        self.actions.len() + 1
    }
    /// Whether the memory is empty (never: an exploration has at least its start).
    pub fn is_empty(&self) -> bool {
        false
    }
    /// The view seen at node `i`.
    pub fn node_features(&self, i: usize) -> &[f32] {
        &self.features[i * self.dim..(i + 1) * self.dim]
    }

    /// The memory of an exploration (`experience`: its views, actions and their
    /// successes) for the target category `target`: the graph over the views' S_f
    /// embeddings, S_o's target node and every node's route to it. The diagnostics among
    /// `tools`' settings read `truth`.
    pub fn build(
        tools: &MemoryTools,
        words: &TargetEmbeddings,
        target: &str,
        experience: &Experience,
        truth: Option<&MemoryTruth>,
    ) -> Result<Self, AgentError> {
        Self::build_with(tools, words, target, experience, truth, true)
    }

    /// [`EpisodeMemory::build`], with the S_f shortcuts only when `shortcuts` (without,
    /// the graph is the exploration's path: no pair of nodes is scored, for agents that
    /// plan elsewhere).
    pub fn build_with(
        tools: &MemoryTools,
        words: &TargetEmbeddings,
        target: &str,
        experience: &Experience,
        truth: Option<&MemoryTruth>,
        shortcuts: bool,
    ) -> Result<Self, AgentError> {
        let exp = experience;
        if exp.views.len() != exp.actions.len() + 1 || exp.success.len() != exp.actions.len() {
            return Err(AgentError::new(format!(
                "an exploration of {} actions has {} views and {} successes (expected {} and {})",
                exp.actions.len(),
                exp.views.len(),
                exp.success.len(),
                exp.actions.len() + 1,
                exp.actions.len()
            )));
        }
        let dim = exp.views[0].features.len();
        let place_dim = exp.views[0].place_features().len();
        if let Some((i, v)) = exp
            .views
            .iter()
            .enumerate()
            .find(|(_, v)| v.features.len() != dim || v.place_features().len() != place_dim)
        {
            return Err(AgentError::new(format!(
                "view {i} of the exploration has {} feature values, view 0 has {dim}",
                v.features.len()
            )));
        }
        let (sf_in, so_c) = (tools.sf.net.input_dim(), tools.so.input_dims().0);
        if place_dim != sf_in || dim == 0 || !dim.is_multiple_of(so_c) {
            return Err(AgentError::new(format!(
                "views of {dim} feature values ({place_dim} for S_f): S_f takes {sf_in}, \
                 S_o {so_c} channels"
            )));
        }
        let word = words
            .get(target)
            .map_err(|e| AgentError::new(format!("memory: {e}")))?;
        let mut features = Vec::with_capacity(dim * exp.views.len());
        let mut place = Vec::new();
        for v in &exp.views {
            features.extend_from_slice(&v.features);
            place.extend_from_slice(v.place_features());
        }
        let embeddings = tools.sf.embed(&place);
        let graph = if shortcuts {
            MemoryGraph::build(embeddings, &tools.sf, &tools.rule)
        } else {
            MemoryGraph::path(embeddings, tools.rule.temporal_weight)
        };
        let target_scores = target_scores(&tools.so, &features, dim, word);
        let target_node = tools.target_node(&target_scores, target, truth);
        let routes = graph.routes_to(target_node);
        Ok(EpisodeMemory {
            graph,
            actions: exp.actions.clone(),
            moved: exp.success.clone(),
            features,
            dim,
            target_scores,
            target: target_node,
            routes,
        })
    }

    /// Values per view (C x H x W).
    pub fn view_dim(&self) -> usize {
        self.dim
    }

    /// The top-k relocalisation candidates of `view` among the nodes, best first, with
    /// their S_f scores (the paper's; `tools` without diagnostics).
    pub fn relocalize(
        &self,
        tools: &MemoryTools,
        view: &View,
        k: usize,
    ) -> Result<Vec<(usize, f32)>, AgentError> {
        let q = self.query(tools, view)?;
        Ok(tools.relocalize(&self.graph, &q, k, None))
    }

    /// The hints for `view`: for each of the top-k relocalisation candidates, the next
    /// node of its route to the target node (`tools` without diagnostics).
    pub fn hints(
        &self,
        tools: &MemoryTools,
        view: &View,
        k: usize,
    ) -> Result<Vec<Hint>, AgentError> {
        let q = self.query(tools, view)?;
        Ok(tools.hints(&self.graph, &self.routes, &q, k, None))
    }

    /// The S_f embedding of `view`, checked against the memory's views.
    fn query(&self, tools: &MemoryTools, view: &View) -> Result<Vec<f32>, AgentError> {
        let need = tools.privileged_settings();
        if !need.is_empty() {
            return Err(AgentError::new(format!(
                "{} read the simulator's truth: not for queries on observations",
                need.join(", ")
            )));
        }
        let (want, got) = (tools.sf.net.input_dim(), view.place_features().len());
        if want != got || view.features.len() != self.dim {
            return Err(AgentError::new(format!(
                "a view of {} feature values ({got} for S_f): the memory's views have {} \
                 ({want} for S_f)",
                view.features.len(),
                self.dim
            )));
        }
        Ok(tools.sf.embed_one(view.place_features()))
    }
}

/// The navigation stage's memory, shared by the memory agents: the explorer explores the
/// episode's room for `steps` steps (the runner drives it through the agent), the graph is
/// built with S_f over the views it saw and the target node chosen by S_o; afterwards
/// views are relocalised against the graph. Played as privileged, it also records the
/// true states of the nodes for the diagnostics of [`MemoryTools`].
pub struct MemoryStage {
    explorer: PolicyAgent,
    frontier: FrontierExplorer,
    tools: Arc<MemoryTools>,
    embeddings: TargetEmbeddings,
    /// True state of each node so far (privileged play only).
    node_states: Vec<StateId>,
    /// The last exploration action and the state it was taken in (privileged play only).
    last: Option<(StateId, Action)>,
    episode: Option<EpisodeMemory>,
    /// Whether the graph gets S_f's shortcuts (the agents that route through it).
    shortcuts: bool,
}

impl Clone for MemoryStage {
    /// A fresh stage (no episode yet) with the same networks.
    fn clone(&self) -> Self {
        let stage = MemoryStage::new(
            self.explorer.clone(),
            self.tools.clone(),
            self.embeddings.clone(),
        );
        if self.shortcuts {
            stage
        } else {
            stage.without_shortcuts()
        }
    }
}

impl MemoryStage {
    /// `explorer` is the exploration policy; `embeddings` give S_o the target words.
    pub fn new(
        explorer: PolicyAgent,
        tools: Arc<MemoryTools>,
        embeddings: TargetEmbeddings,
    ) -> Self {
        MemoryStage {
            explorer,
            frontier: FrontierExplorer::default(),
            tools,
            embeddings,
            node_states: Vec::new(),
            last: None,
            episode: None,
            shortcuts: true,
        }
    }

    /// The same stage building graphs without S_f's shortcuts (the exploration's path
    /// only), for an agent that does not route through the graph: it saves the n^2 / 2
    /// pair scores of every episode.
    pub fn without_shortcuts(mut self) -> Self {
        self.shortcuts = false;
        self
    }

    /// The exploration budget.
    pub fn steps(&self) -> usize {
        self.tools.steps
    }

    /// A plain agent over this stage sees observations only: refuse the diagnostics.
    pub(crate) fn check_plain(&self, agent: &str) -> Result<(), AgentError> {
        let need = self.tools.privileged_settings();
        if need.is_empty() {
            return Ok(());
        }
        Err(AgentError::new(format!(
            "{} read the simulator's truth: the {agent} agent sees observations only; \
             build its diagnostic (`{agent}::diagnostic`) and play it as \
             navmem_agent::Privileged",
            need.join(", ")
        )))
    }

    /// A diagnostic over this stage reads the truth: refuse one without a setting that does.
    pub(crate) fn check_diagnostic(&self, agent: &str) -> Result<(), AgentError> {
        if self.tools.privileged_settings().is_empty() {
            return Err(AgentError::new(format!(
                "no setting of the memory reads the simulator's truth: build the plain \
                 agent (`{agent}::new`), not its diagnostic"
            )));
        }
        Ok(())
    }

    /// The diagnostics need the truth: refuse to play them without it.
    fn check_truth(&self, truth: Option<&GroundTruth>) -> Result<(), AgentError> {
        let need = self.tools.privileged_settings();
        if truth.is_none() && !need.is_empty() {
            return Err(AgentError::new(format!(
                "{} read the simulator's truth: the memory agent must be played as \
                 privileged (navmem_agent::Privileged) for them",
                need.join(", ")
            )));
        }
        Ok(())
    }

    pub(crate) fn begin_exploration(
        &mut self,
        seed: u64,
        truth: Option<&GroundTruth>,
    ) -> Result<(), AgentError> {
        self.check_truth(truth)?;
        self.node_states.clear();
        self.last = None;
        self.episode = None;
        match (self.tools.exploration, truth) {
            (ExplorationPolicy::Frontier, Some(t)) => self.frontier.begin(seed, t),
            _ => Explorer::begin(&mut self.explorer, seed),
        }
    }

    pub(crate) fn explore(&mut self, obs: &Observation, truth: Option<&GroundTruth>) -> Action {
        let a = match (self.tools.exploration, truth) {
            (ExplorationPolicy::Frontier, Some(t)) => self.frontier.act(obs, t),
            _ => Explorer::act(&mut self.explorer, obs),
        };
        if let Some(t) = truth {
            self.node_states.push(t.state());
            self.last = Some((t.state(), a));
        }
        a
    }

    /// Build the episode's memory from what the exploration saw (`ctx.experience`).
    pub(crate) fn begin(
        &mut self,
        ctx: &EpisodeContext,
        truth: Option<&GroundTruth>,
    ) -> Result<(), AgentError> {
        self.check_truth(truth)?;
        let exp = ctx.experience.ok_or_else(|| {
            AgentError::new(
                "the memory agent explores first: play it with navmem_agent::run_episode",
            )
        })?;
        if let (Some(t), Some((s, a))) = (truth, self.last) {
            // The state the last exploration action led to.
            self.node_states.push(t.scene().graph.step(s, a).state);
        }
        let mt = truth.map(|t| MemoryTruth {
            scene: t.scene(),
            nodes: &self.node_states,
            state: t.state(),
        });
        let memory = EpisodeMemory::build_with(
            &self.tools,
            &self.embeddings,
            ctx.target,
            exp,
            mt.as_ref(),
            self.shortcuts,
        )?;
        self.episode = Some(memory);
        Ok(())
    }

    pub(crate) fn current(&self) -> &EpisodeMemory {
        self.episode.as_ref().expect("begin() was called")
    }

    /// The target word S_o scores views for (None: not a word it knows).
    pub(crate) fn target_word(&self, target: &str) -> Option<&[f32]> {
        self.embeddings.get(target).ok()
    }

    /// S_o's probability that `view` sees the target with word `word`.
    pub(crate) fn view_target_score(&self, view: &View, word: &[f32]) -> f32 {
        target_scores(&self.tools.so, &view.features, view.features.len(), word)[0]
    }

    /// S_o's probability that each view sees its own episode's target (`words[i]` for
    /// `views[i]`), in one pass.
    pub(crate) fn view_target_scores(&self, views: &[&View], words: &[&[f32]]) -> Vec<f32> {
        let Some(first) = views.first() else {
            return Vec::new();
        };
        let d = first.features.len();
        let feats: Vec<f32> = views
            .iter()
            .flat_map(|v| v.features.iter().copied())
            .collect();
        let words: Vec<f32> = words.iter().flat_map(|w| w.iter().copied()).collect();
        self.tools
            .so
            .score_pairs(&feats, d, &words, &Device::flex())
    }

    /// The top-k relocalisation candidates of `view`, each with the next node of its
    /// route to the target.
    fn hints(&self, view: &View, k: usize, truth: Option<&GroundTruth>) -> Vec<Hint> {
        let e = self.current();
        let q = self.tools.sf.embed_one(view.place_features());
        let mt = truth.map(|t| MemoryTruth {
            scene: t.scene(),
            nodes: &self.node_states,
            state: t.state(),
        });
        self.tools.hints(&e.graph, &e.routes, &q, k, mt.as_ref())
    }

    /// This episode's memory (after `begin`).
    pub fn memory(&self) -> Option<&EpisodeMemory> {
        self.episode.as_ref()
    }

    /// The trained exploration policy that explores the room (on observations alone;
    /// None with the frontier diagnostic, which reads the true map).
    pub fn explorer(&self) -> Option<&PolicyAgent> {
        (self.tools.exploration == ExplorationPolicy::Learned).then_some(&self.explorer)
    }

    /// The networks and rules it uses.
    pub fn tools(&self) -> &MemoryTools {
        &self.tools
    }

    /// The networks and rules, shared.
    pub fn shared_tools(&self) -> Arc<MemoryTools> {
        self.tools.clone()
    }

    /// Build this episode's memory for `target` from an exploration played on
    /// observations alone (the stage as the [`Explorer`] of
    /// [`navmem_agent::run_exploration`]): what the memory agents do when `run_episode`
    /// plays them. `seed` is the episode's seed.
    pub fn build(
        &mut self,
        target: &str,
        seed: u64,
        experience: &Experience,
    ) -> Result<&EpisodeMemory, AgentError> {
        self.node_states.clear();
        self.last = None;
        let ctx = EpisodeContext {
            target,
            seed,
            experience: Some(experience),
        };
        self.begin(&ctx, None)?;
        Ok(self.current())
    }
}

impl MemoryStage {
    /// The memory of an exploration played on observations alone (`experience`) for
    /// `target`, leaving this stage's own episode as it is: what a batch of episodes
    /// builds per slot. An error where the tools' diagnostics would read the truth.
    pub(crate) fn memory_for(
        &self,
        target: &str,
        experience: &Experience,
    ) -> Result<EpisodeMemory, AgentError> {
        self.check_truth(None)?;
        EpisodeMemory::build_with(
            &self.tools,
            &self.embeddings,
            target,
            experience,
            None,
            self.shortcuts,
        )
    }
}

/// Played on observations alone, the stage is an explorer: its trained exploration
/// policy (the frontier diagnostic reads the truth and is refused).
impl Explorer for MemoryStage {
    fn name(&self) -> &str {
        "explorer"
    }
    fn begin(&mut self, seed: u64) -> Result<(), AgentError> {
        self.begin_exploration(seed, None)
    }
    fn act(&mut self, obs: &Observation) -> Action {
        self.explore(obs, None)
    }
}

/// The memory-guided agent of the paper (Algorithm 0): it explores a new room first
/// ([`MemoryStage`]) and builds the graph from what it saw; at each step the view is
/// relocalised to the top-k nodes and the views of the next node on each route feed the
/// memory policy's hint branch. Exploration steps do not count in the navigation path.
/// It is an [`Agent`]: it sees observations only, and it cannot be built with a
/// setting of [`MemoryTools`] that reads the truth; those diagnostics are a separate type,
/// [`Diagnostic`]`<MemoryAgent>` ([`MemoryAgent::diagnostic`]), played as
/// [`navmem_agent::Privileged`].
#[derive(Clone)]
pub struct MemoryAgent {
    nav: PolicyAgent,
    stage: MemoryStage,
    k: usize,
    /// This episode's per-step hints.
    pub trace: Vec<MemoryStep>,
}

impl MemoryAgent {
    /// `nav` is a policy with hint inputs; an error where `stage`'s tools read the truth.
    pub fn new(nav: PolicyAgent, stage: MemoryStage) -> Result<Self, AgentError> {
        stage.check_plain("MemoryAgent")?;
        Ok(Self::over(nav, stage))
    }

    /// The diagnostic of the agent (`stage`'s tools with a setting that reads the truth).
    pub fn diagnostic(
        nav: PolicyAgent,
        stage: MemoryStage,
    ) -> Result<Diagnostic<Self>, AgentError> {
        stage.check_diagnostic("MemoryAgent")?;
        Ok(Diagnostic(Self::over(nav, stage)))
    }

    fn over(nav: PolicyAgent, stage: MemoryStage) -> Self {
        let k = nav.num_hints().max(1);
        MemoryAgent {
            nav,
            stage,
            k,
            trace: Vec::new(),
        }
    }

    /// This episode's memory (after `begin`).
    pub fn memory(&self) -> Option<&EpisodeMemory> {
        self.stage.memory()
    }

    /// Its memory stage (the exploration and the graph).
    pub fn stage(&self) -> &MemoryStage {
        &self.stage
    }

    /// Its navigation policy, its stage and the number of hints (for its batch).
    pub(crate) fn parts(&self) -> (&PolicyAgent, &MemoryStage, usize) {
        (&self.nav, &self.stage, self.k)
    }

    fn start(
        &mut self,
        ctx: &EpisodeContext,
        truth: Option<&GroundTruth>,
    ) -> Result<(), AgentError> {
        self.stage.begin(ctx, truth)?;
        self.trace.clear();
        self.nav.begin_navigation(ctx.target, ctx.seed)
    }

    fn step(&mut self, obs: &Observation, truth: Option<&GroundTruth>) -> Action {
        let hs = self.stage.hints(obs.view, self.k, truth);
        let mem = self.stage.current();
        let maps: Vec<&[f32]> = hint_nodes(&hs, self.k)
            .into_iter()
            .map(|n| mem.node_features(n))
            .collect();
        let p = self.nav.probabilities_with_hints(&obs.view.features, &maps);
        self.trace.push(MemoryStep { hints: hs });
        self.nav.choose(&p)
    }
}

/// The classical planner of SPTM, without a learned policy: relocalise the view to the
/// top-1 node, follow the graph's shortest route to the target node and replay the
/// exploration's action along the first temporal edge of the route that moves (a temporal
/// edge walked backwards takes the inverse action; a MoveAhead walked backwards starts
/// turning round). Done when the top-1 node is the target node.
#[derive(Clone)]
pub struct PlannerAgent {
    stage: MemoryStage,
}

impl PlannerAgent {
    /// Its memory stage (the exploration and the graph).
    pub fn stage(&self) -> &MemoryStage {
        &self.stage
    }

    /// A planner whose memory `stage` explores and builds the graph (an error where its
    /// tools read the truth).
    pub fn new(stage: MemoryStage) -> Result<Self, AgentError> {
        stage.check_plain("PlannerAgent")?;
        Ok(PlannerAgent { stage })
    }

    /// The planner's diagnostic (`stage`'s tools with a setting that reads the truth).
    pub fn diagnostic(stage: MemoryStage) -> Result<Diagnostic<Self>, AgentError> {
        stage.check_diagnostic("PlannerAgent")?;
        Ok(Diagnostic(PlannerAgent { stage }))
    }

    /// This episode's memory (after `begin`).
    pub fn memory(&self) -> Option<&EpisodeMemory> {
        self.stage.memory()
    }

    fn start(
        &mut self,
        ctx: &EpisodeContext,
        truth: Option<&GroundTruth>,
    ) -> Result<(), AgentError> {
        self.stage.begin(ctx, truth)
    }

    fn step(&mut self, obs: &Observation, truth: Option<&GroundTruth>) -> Action {
        let c = self.stage.hints(obs.view, 1, truth)[0].candidate;
        let m = self.stage.current();
        planner_action(&m.actions, &m.moved, &m.routes, c).unwrap_or(Action::Done)
    }
}

/// The action that undoes `a` (MoveAhead has none in one step: start turning round).
fn inverse(a: Action) -> Action {
    match a {
        Action::MoveAhead => Action::RotateRight,
        Action::RotateLeft => Action::RotateRight,
        Action::RotateRight => Action::RotateLeft,
        Action::LookUp => Action::LookDown,
        Action::LookDown => Action::LookUp,
        Action::Done => Action::Done,
    }
}

/// The planner's action from node `c` along `routes` (None: at the target), given the
/// exploration's `actions` and whether each `moved` the agent.
pub fn planner_action(
    actions: &[Action],
    moved: &[bool],
    routes: &Routes,
    c: usize,
) -> Option<Action> {
    let mut u = c;
    // A route visits each node at most once.
    for _ in 0..=actions.len() {
        if u == routes.target {
            return None;
        }
        let v = routes.next_hop(u);
        if v == u {
            // Unreachable from here: keep exploring.
            return Some(Action::RotateRight);
        }
        if v == u + 1 && moved[u] {
            return Some(actions[u]);
        }
        if v + 1 == u && moved[v] {
            return Some(inverse(actions[v]));
        }
        // A shortcut (same place) or a step that did not move: go on along the route.
        u = v;
    }
    None
}

/// A memory agent with a diagnostic setting of [`MemoryTools`] that reads the simulator's
/// truth (`--target-node oracle`, `--relocalize oracle|random`, `--exploration
/// frontier`): a [`PrivilegedAgent`] only, played as [`navmem_agent::Privileged`], made
/// only by the agents' `diagnostic` constructors. The agent itself is an [`Agent`] only,
/// so which of the two a value is is fixed by its type.
#[derive(Clone)]
pub struct Diagnostic<A>(pub(crate) A);

impl<A> Diagnostic<A> {
    /// The agent it runs (its memory, trace and stage, for pictures and checks).
    pub fn agent(&self) -> &A {
        &self.0
    }
}

/// The two types of a memory agent, running the same code: the agent is an [`Agent`]
/// that sees observations only (the truth is `None`); its [`Diagnostic`] is a
/// [`PrivilegedAgent`] whose diagnostics read the truth.
macro_rules! memory_agent_impls {
    ($agent:ty, $name:literal) => {
        impl Agent for $agent {
            fn name(&self) -> &str {
                $name
            }
            fn exploration_steps(&self) -> usize {
                self.stage.steps()
            }
            fn begin_exploration(&mut self, seed: u64) -> Result<(), AgentError> {
                self.stage.begin_exploration(seed, None)
            }
            fn explore(&mut self, obs: &Observation) -> Action {
                self.stage.explore(obs, None)
            }
            fn begin(&mut self, ctx: &EpisodeContext) -> Result<(), AgentError> {
                self.start(ctx, None)
            }
            fn act(&mut self, obs: &Observation) -> Action {
                self.step(obs, None)
            }
        }

        impl PrivilegedAgent for Diagnostic<$agent> {
            fn name(&self) -> &str {
                $name
            }
            fn exploration_steps(&self) -> usize {
                self.0.stage.steps()
            }
            fn begin_exploration(&mut self, seed: u64, t: &GroundTruth) -> Result<(), AgentError> {
                self.0.stage.begin_exploration(seed, Some(t))
            }
            fn explore(&mut self, obs: &Observation, t: &GroundTruth) -> Action {
                self.0.stage.explore(obs, Some(t))
            }
            fn begin(&mut self, ctx: &EpisodeContext, t: &GroundTruth) -> Result<(), AgentError> {
                self.0.start(ctx, Some(t))
            }
            fn act(&mut self, obs: &Observation, t: &GroundTruth) -> Action {
                self.0.step(obs, Some(t))
            }
        }
    };
}

memory_agent_impls!(MemoryAgent, "memory");
memory_agent_impls!(PlannerAgent, "planner");

/// Ground-truth checks of one episode's memory.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MemoryCheck {
    /// The episode's id.
    pub episode: usize,
    /// Nodes of the memory graph (explored states, the start included).
    pub nodes: usize,
    /// Shortcut edges in the graph.
    pub shortcuts: usize,
    /// Shortcuts joining states less than 2 steps apart.
    pub shortcuts_correct: usize,
    /// Some explored state sees the target (the best any target node can do).
    pub target_seen_in_exploration: bool,
    /// The S_o node sees the target.
    pub target_node_correct: bool,
    /// True steps from the start state to the top-1 / nearest of top-3 candidates.
    pub reloc_top1_distance: u32,
    /// True steps from the start state to the nearest of the top-3 candidates.
    pub reloc_top3_distance: u32,
    /// True steps from the start to the nearest explored state (the best relocalisation).
    pub nearest_node_distance: u32,
    /// The top-1 candidate's next hop is truly closer to the target than the start.
    pub hint_closer: bool,
    /// The same for a node drawn at random instead of the S_f candidate (the control:
    /// how often any route step lands closer than the start).
    pub random_hint_closer: bool,
    /// The pose map chose the grid frame of the true start heading.
    pub pose_frame_correct: bool,
    /// The pose-aware agent trusts the memory (S_o's best score passes the rule).
    pub pose_trusted: bool,
    /// It trusts the memory and its goal node sees the target.
    pub pose_goal_correct: bool,
    /// Each node's detail (`eval-memory --dump`).
    pub node_checks: Vec<NodeCheck>,
}

/// One node of a checked memory: what S_o said, where odometry put it, what was true.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct NodeCheck {
    /// S_o's score of its view for the target.
    pub score: f32,
    /// Its pose by odometry: x, z, heading, horizon.
    pub pose: [i32; 4],
    /// Actions from the start to its pose through the pose map.
    pub steps_from_start: Option<u32>,
    /// Its view truly sees the target.
    pub sees_target: bool,
}

/// Aggregates in percent.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct MemoryDiagnostics {
    /// Episodes checked.
    pub episodes: usize,
    /// Mean nodes per graph.
    pub mean_nodes: f64,
    /// Mean shortcut edges per graph.
    pub mean_shortcuts: f64,
    /// Percent of all shortcuts that join states less than 2 true steps apart.
    pub shortcut_precision: f64,
    /// Percent of episodes whose exploration saw the target.
    pub target_seen_in_exploration: f64,
    /// Percent of episodes whose target node sees the target.
    pub target_node_accuracy: f64,
    /// Percent of episodes whose top-1 candidate is within 1 true step of the start.
    pub reloc_top1_within1: f64,
    /// Percent of episodes whose top-1 candidate is within 2 true steps of the start.
    pub reloc_top1_within2: f64,
    /// Percent of episodes with one of the top-3 candidates within 1 true step of the start.
    pub reloc_top3_within1: f64,
    /// Percent of episodes with one of the top-3 candidates within 2 true steps of the start.
    pub reloc_top3_within2: f64,
    /// Some explored state is within 1 / 2 steps of the start (the ceiling of the above).
    pub reloc_possible_within1: f64,
    /// Percent of episodes with an explored state within 2 true steps of the start.
    pub reloc_possible_within2: f64,
    /// Percent of episodes whose top-1 candidate's next hop is truly closer to the target
    /// than the start.
    pub hint_closer: f64,
    /// Percent of episodes whose random node's next hop is truly closer to the target than
    /// the start (the control).
    pub random_hint_closer: f64,
    /// Percent of episodes whose pose map chose the true grid frame.
    pub pose_frame_correct: f64,
    /// Percent of episodes where the pose-aware agent trusts the memory.
    pub pose_trusted: f64,
    /// Percent of the trusted episodes whose goal node sees the target.
    pub pose_goal_precision: f64,
    /// Percent of all episodes with a trusted goal node that sees the target.
    pub pose_goal_correct: f64,
}

impl MemoryDiagnostics {
    /// The aggregates of these checks (divided by at least 1, so all zero for none).
    pub fn of(checks: &[MemoryCheck]) -> Self {
        let n = checks.len().max(1) as f64;
        let pct = |f: &dyn Fn(&MemoryCheck) -> bool| {
            100.0 * checks.iter().filter(|c| f(c)).count() as f64 / n
        };
        let sc: usize = checks.iter().map(|c| c.shortcuts).sum();
        MemoryDiagnostics {
            episodes: checks.len(),
            mean_nodes: checks.iter().map(|c| c.nodes as f64).sum::<f64>() / n,
            mean_shortcuts: sc as f64 / n,
            shortcut_precision: 100.0
                * checks.iter().map(|c| c.shortcuts_correct).sum::<usize>() as f64
                / sc.max(1) as f64,
            target_seen_in_exploration: pct(&|c| c.target_seen_in_exploration),
            target_node_accuracy: pct(&|c| c.target_node_correct),
            reloc_top1_within1: pct(&|c| c.reloc_top1_distance <= 1),
            reloc_top1_within2: pct(&|c| c.reloc_top1_distance <= 2),
            reloc_top3_within1: pct(&|c| c.reloc_top3_distance <= 1),
            reloc_top3_within2: pct(&|c| c.reloc_top3_distance <= 2),
            reloc_possible_within1: pct(&|c| c.nearest_node_distance <= 1),
            reloc_possible_within2: pct(&|c| c.nearest_node_distance <= 2),
            hint_closer: pct(&|c| c.hint_closer),
            random_hint_closer: pct(&|c| c.random_hint_closer),
            pose_frame_correct: pct(&|c| c.pose_frame_correct),
            pose_trusted: pct(&|c| c.pose_trusted),
            pose_goal_precision: 100.0
                * checks.iter().filter(|c| c.pose_goal_correct).count() as f64
                / checks.iter().filter(|c| c.pose_trusted).count().max(1) as f64,
            pose_goal_correct: pct(&|c| c.pose_goal_correct),
        }
    }
}

/// Explore the episode's room, build the graph, pick the target node, relocalise the
/// start and check each step against the simulator.
#[allow(clippy::too_many_arguments)]
pub fn check_episode(
    ep: &Episode,
    bank: &SceneBank,
    explorer: &mut dyn Explorer,
    sf: &PlaceSimilarity,
    so: &ObjectNet,
    word: &[f32],
    rule: &ShortcutRule,
    steps: usize,
    seed: u64,
    explore_from: ExplorationStart,
    exploration: ExplorationPolicy,
    pose: &crate::PoseRule,
) -> Result<MemoryCheck, String> {
    let es = bank
        .get(&ep.scene)
        .ok_or_else(|| format!("episode {}: scene {} not loaded", ep.id, ep.scene))?;
    let sc = &es.scene;
    let start = sc
        .state_id(&ep.start)
        .ok_or_else(|| format!("episode {}: start {} not in {}", ep.id, ep.start, ep.scene))?;
    let xs = explore_from.state(sc, start, seed ^ ep.id as u64);
    let map = ExplorationMap::explore(
        es,
        exploration,
        explorer,
        xs,
        sf,
        rule,
        steps,
        seed ^ ep.id as u64,
    )
    .map_err(|e| format!("episode {}: {e}", ep.id))?;
    let (nodes, graph) = (&map.nodes, &map.graph);
    let shortcuts: Vec<(usize, usize)> = graph
        .edges()
        .into_iter()
        .filter(|e| e.2 == navmem_memory::EdgeKind::Shortcut)
        .map(|e| (e.0, e.1))
        .collect();
    let shortcuts_correct = shortcuts
        .iter()
        .filter(|&&(a, b)| true_distance(sc, nodes[a], nodes[b]) < 2)
        .count();
    let dist_t = sc.distances_to_category(&ep.target);
    let scores = map.target_scores(es, so, word);
    let target = MemoryGraph::best_node(&scores).expect("an exploration has at least its start");
    let routes = graph.routes_to(target);
    let emb = graph.embeddings();
    let poses = crate::pose::PoseMap::build(&map.actions, &map.moved(), &|i, j| {
        sf.score(&emb[i], &emb[j])
    });
    let true_frame = if sc.graph.key(xs).rotation.is_multiple_of(90) {
        crate::pose::GridFrame::Axial
    } else {
        crate::pose::GridFrame::Diagonal
    };
    let pose_goal = crate::pose_nav::goal_node(&poses, &scores, pose).map(|(n, _)| n);
    let qe = view_embedding(es, sf, start);
    let hs = hints(graph, &routes, sf, &qe, 3);
    // Steps between the start and any state, the shorter direction (two BFS per episode).
    let start_dist = sc.graph.distances_either_way(start);
    let from_start_to = |s: StateId| start_dist[s as usize];
    let top1 = from_start_to(nodes[hs[0].candidate]);
    let top3 = hs
        .iter()
        .map(|h| from_start_to(nodes[h.candidate]))
        .min()
        .unwrap_or(u32::MAX);
    Ok(MemoryCheck {
        episode: ep.id,
        nodes: nodes.len(),
        shortcuts: shortcuts.len(),
        shortcuts_correct,
        target_seen_in_exploration: nodes.iter().any(|&s| dist_t[s as usize] == 0),
        target_node_correct: dist_t[nodes[target] as usize] == 0,
        reloc_top1_distance: top1,
        reloc_top3_distance: top3,
        nearest_node_distance: nodes
            .iter()
            .map(|&s| from_start_to(s))
            .min()
            .unwrap_or(u32::MAX),
        hint_closer: dist_t[nodes[hs[0].next] as usize] < dist_t[start as usize],
        random_hint_closer: {
            let r =
                (seed ^ ep.id as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15) as usize % nodes.len();
            dist_t[nodes[routes.next_hop(r)] as usize] < dist_t[start as usize]
        },
        pose_frame_correct: poses.frame() == true_frame,
        pose_trusted: pose_goal.is_some(),
        pose_goal_correct: pose_goal.is_some_and(|n| dist_t[nodes[n] as usize] == 0),
        node_checks: {
            let from_start = poses.distances(crate::pose::Pose::START);
            (0..nodes.len())
                .map(|i| {
                    let p = poses.pose(i);
                    NodeCheck {
                        score: scores[i],
                        pose: [p.x, p.z, p.heading as i32, p.horizon as i32],
                        steps_from_start: from_start.get(&p).copied(),
                        sees_target: dist_t[nodes[i] as usize] == 0,
                    }
                })
                .collect()
        },
    })
}
