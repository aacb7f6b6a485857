//! One episode's map memory as the agent builds it from its own exploration
//! ([`EpisodeMemory`]): the graph over the views it saw, S_o's target node, the routes to
//! it, and the relocalisation and hints of a view.

use burn::tensor::Device;
use navmem_agent::{AgentError, Experience, View};
use navmem_data::embeddings::TargetEmbeddings;
use navmem_memory::{Hint, MemoryGraph, Routes};
use navmem_nn::similarity::ObjectNet;
use navmem_sim::Action;

use crate::tools::{MemoryTools, MemoryTruth, TargetScorer};

/// S_o's visibility probability of the target word for each of the feature rows
/// `features` (`d` values each, channels-last).
pub(crate) fn target_scores(so: &ObjectNet, features: &[f32], d: usize, word: &[f32]) -> Vec<f32> {
    so.score_states(features, d, word, &Device::flex())
}

/// The nodes of the `k` hints (the next node on the route from each of the top-k
/// relocalisation candidates), padded with the last one when the graph is smaller.
pub fn hint_nodes(hs: &[Hint], k: usize) -> Vec<usize> {
    let mut out: Vec<usize> = hs.iter().map(|h| h.next).collect();
    let last = *out.last().unwrap_or(&0);
    out.resize(k, last);
    out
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
    /// Whether each exploration action succeeded (AI2-THOR's lastActionSuccess: the agent
    /// moved or turned).
    pub action_success: Vec<bool>,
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
        let target_scores = match tools.scorer {
            TargetScorer::So => target_scores(&tools.so, &features, dim, word),
            TargetScorer::Detector(_) => {
                let views: Vec<&View> = exp.views.iter().collect();
                tools.score_views(&views, &vec![target; views.len()], &vec![word; views.len()])?
            }
        };
        let target_node = tools.target_node(&target_scores, target, truth);
        let routes = graph.routes_to(target_node);
        Ok(EpisodeMemory {
            graph,
            actions: exp.actions.clone(),
            action_success: exp.success.clone(),
            features,
            dim,
            target_scores,
            target: target_node,
            routes,
        })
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
