//! The map memory in the navigation stage, wired to the learned networks: S_f as the
//! memory graph's [`Similarity`] and S_o as the target-node scorer, plus the diagnostics
//! the paper names as its weak point (issue 7, item 6): how good the shortcuts, the target
//! node, the relocalisation and the route hints are, measured against the simulator's
//! ground truth.

use burn::tensor::activation::sigmoid;
use burn::tensor::{Device, Tensor, TensorData};
use navmem_agent::{run_exploration, Explorer};
use navmem_memory::{hints, MemoryGraph, ShortcutRule, Similarity};
use navmem_nn::similarity::{true_distance, ObjectNet, PlaceNet, PLACE_EMBED};
use navmem_sim::{Episode, StateId};
use serde::{Deserialize, Serialize};

use crate::agent::SceneBank;

/// S_f over node embeddings (computed once per node by [`PlaceNet::embed_all`]).
pub struct PlaceSimilarity {
    pub net: PlaceNet,
    device: Device,
}

impl PlaceSimilarity {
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
}

/// Ground-truth checks of one episode's memory.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MemoryCheck {
    pub episode: usize,
    pub nodes: usize,
    pub shortcuts: usize,
    /// Shortcuts joining states less than 2 steps apart.
    pub shortcuts_correct: usize,
    /// Some explored state sees the target (the best any target node can do).
    pub target_seen_in_exploration: bool,
    /// The S_o node sees the target.
    pub target_node_correct: bool,
    /// True steps from the start state to the top-1 / nearest of top-3 candidates.
    pub reloc_top1_distance: u32,
    pub reloc_top3_distance: u32,
    /// True steps from the start to the nearest explored state (the best relocalisation).
    pub nearest_node_distance: u32,
    /// The top-1 candidate's next hop is truly closer to the target than the start.
    pub hint_closer: bool,
}

/// Aggregates in percent.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct MemoryDiagnostics {
    pub episodes: usize,
    pub mean_nodes: f64,
    pub mean_shortcuts: f64,
    pub shortcut_precision: f64,
    pub target_seen_in_exploration: f64,
    pub target_node_accuracy: f64,
    pub reloc_top1_within1: f64,
    pub reloc_top1_within2: f64,
    pub reloc_top3_within1: f64,
    pub reloc_top3_within2: f64,
    /// Some explored state is within 1 / 2 steps of the start (the ceiling of the above).
    pub reloc_possible_within1: f64,
    pub reloc_possible_within2: f64,
    pub hint_closer: f64,
}

impl MemoryDiagnostics {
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
) -> Result<MemoryCheck, String> {
    let es = bank
        .get(&ep.scene)
        .ok_or_else(|| format!("episode {}: scene {} not loaded", ep.id, ep.scene))?;
    let sc = &es.scene;
    let start = sc
        .state_id(&ep.start)
        .ok_or_else(|| format!("episode {}: start {} not in {}", ep.id, ep.start, ep.scene))?;
    let xs = navmem_eval::exploration_starts(sc, 1, seed ^ ep.id as u64)[0];
    let rec = run_exploration(explorer, sc, xs, steps, seed ^ ep.id as u64);
    let nodes: Vec<StateId> = rec.states.clone();
    let mut feats = Vec::new();
    for &s in &nodes {
        es.features_hwc(s, &mut feats);
    }
    let emb = sf.embed(&feats);
    let graph = MemoryGraph::build(emb, sf, rule);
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
    let so_scores = so.score_states(&feats, word, &Device::flex());
    let target = MemoryGraph::best_node(&so_scores).ok_or("empty exploration")?;
    let routes = graph.routes_to(target);
    let mut q = Vec::new();
    es.features_hwc(start, &mut q);
    let qe = sf.embed(&q).pop().expect("one embedding");
    let hs = hints(&graph, &routes, sf, &qe, 3);
    // Steps between the start and any state, the shorter direction (two BFS per episode).
    let (to_start, from_start) = (
        sc.graph.distances_to(&[start]),
        sc.graph.distances_from(start),
    );
    let from_start_to = |s: StateId| to_start[s as usize].min(from_start[s as usize]);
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
    })
}
