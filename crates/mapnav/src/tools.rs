//! The networks and rules of the navigation stage ([`MemoryTools`]) and its switches:
//! the paper's choices (S_f relocalisation, S_o's target node, the trained explorer) and
//! the diagnostics that replace one by the simulator's truth ([`privileged_diagnostics`]).

use burn::tensor::Device;
use navmem_agent::{AgentError, View};
use navmem_memory::{route_hints, Hint, MemoryGraph, Routes, ShortcutRule, Similarity};
use navmem_nn::similarity::ObjectNet;
use navmem_sim::{NavScene, StateId};
use serde::{Deserialize, Serialize};

use navmem_envs::EnvScene;

use crate::place::PlaceSimilarity;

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
    /// What scores a view for the target: S_o (the paper's), or the target detector.
    pub scorer: TargetScorer,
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
    /// The occupancy-map explorer ([`navmem_agent::MapExplorer`]): a map from its depth
    /// images and odometry, walking to the views that show the most unseen surfaces
    /// (observations only; the views must carry depth).
    Map,
}

impl ExplorationPolicy {
    /// Who explores, in words (for messages).
    pub fn describe(self) -> &'static str {
        match self {
            ExplorationPolicy::Learned => "the explorer",
            ExplorationPolicy::Frontier => "the frontier planner (privileged: true map)",
            ExplorationPolicy::Map => "the occupancy-map explorer",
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

/// What scores a view for the target (the target node's evidence, and for the pose-aware
/// agent its Done).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub enum TargetScorer {
    /// The paper's: S_o on the view's features and the target word.
    #[default]
    So,
    /// The target detector's score of the target's category, which the sensor delivers
    /// with each view ([`View::detection`]) in this order of categories. The detector
    /// reads the camera's RGB and depth images only.
    Detector(Vec<String>),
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
    /// Each view's probability that it sees its target (`targets[i]`, word `words[i]`,
    /// for `views[i]`) by the tools' [`TargetScorer`], in one pass; an error naming the
    /// target where the detector does not know it or a view carries no detection.
    pub fn score_views(
        &self,
        views: &[&View],
        targets: &[&str],
        words: &[&[f32]],
    ) -> Result<Vec<f32>, AgentError> {
        match &self.scorer {
            TargetScorer::So => {
                let Some(first) = views.first() else {
                    return Ok(Vec::new());
                };
                let d = first.features.len();
                let feats: Vec<f32> = views
                    .iter()
                    .flat_map(|v| v.features.iter().copied())
                    .collect();
                let words: Vec<f32> = words.iter().flat_map(|w| w.iter().copied()).collect();
                Ok(self.so.score_pairs(&feats, d, &words, &Device::flex()))
            }
            TargetScorer::Detector(categories) => views
                .iter()
                .zip(targets)
                .map(|(v, t)| {
                    let k = categories.iter().position(|c| c == t).ok_or_else(|| {
                        AgentError::new(format!(
                            "the target detector does not detect {t} (it detects {})",
                            categories.join(", ")
                        ))
                    })?;
                    if v.detection.len() != categories.len() {
                        return Err(AgentError::new(format!(
                            "a view carries {} detection scores, the detector gives {} \
                             (load the scenes with the detector's scores)",
                            v.detection.len(),
                            categories.len()
                        )));
                    }
                    Ok(v.detection[k])
                })
                .collect(),
        }
    }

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
