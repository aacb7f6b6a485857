//! # navmem-memory
//!
//! The environment map memory of the paper (Sec. 3.3.2 and 3.4): every state of an
//! exploration run becomes a node holding its image embedding; *temporal* edges join
//! consecutive states, *shortcut* edges join non-consecutive states that a place-similarity
//! function S_f scores as the same place. In the navigation stage the graph is fixed: the
//! target node is the node an object scorer S_o likes best, the current view is
//! relocalised to the top-k nodes by S_f, and the next node on the shortest route from each
//! candidate to the target is the hint given to the policy.
//!
//! This crate sees embeddings and a [`Similarity`], never a network or a trainer.
//!
//! ```
//! use navmem_memory::{CosineSimilarity, MemoryGraph, ShortcutRule};
//!
//! // A walk that comes back to where it started: node 4 looks like node 0.
//! let emb = vec![vec![1.0, 0.0], vec![0.7, 0.7], vec![0.0, 1.0], vec![-0.7, 0.7], vec![0.99, 0.05]];
//! let g = MemoryGraph::build(emb, &CosineSimilarity, &ShortcutRule { threshold: 0.95, min_gap: 3, ..Default::default() });
//! assert_eq!(g.shortcut_count(), 1);
//! let routes = g.routes_to(1);
//! assert_eq!(routes.next_hop(4), 0); // 4 -> 0 -> 1 over the shortcut beats 4 -> 3 -> 2 -> 1
//! ```

#![warn(missing_docs)]

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use petgraph::graph::{NodeIndex, UnGraph};
use petgraph::visit::EdgeRef;
use serde::{Deserialize, Serialize};

/// A place-similarity function over node embeddings (S_f). Siamese: each state's embedding
/// is computed once, a pair costs only [`Similarity::score`].
///
/// ```
/// use navmem_memory::{MemoryGraph, ShortcutRule, Similarity};
///
/// /// Cosine similarity with negative values clipped to 0.
/// struct ClippedCosine;
/// impl Similarity for ClippedCosine {
///     fn score(&self, a: &[f32], b: &[f32]) -> f32 {
///         let dot: f32 = a.iter().zip(b).map(|(x, y)| x * y).sum();
///         let norm = |v: &[f32]| v.iter().map(|x| x * x).sum::<f32>().sqrt();
///         (dot / (norm(a) * norm(b)).max(1e-12)).clamp(0.0, 1.0)
///     }
/// }
/// // A walk that turns a full circle: node 4 looks like node 0.
/// let emb = vec![vec![1.0, 0.0], vec![0.0, 1.0], vec![-1.0, 0.0], vec![0.0, -1.0], vec![0.98, 0.1]];
/// let rule = ShortcutRule { threshold: 0.9, min_gap: 3, ..Default::default() };
/// let g = MemoryGraph::build(emb, &ClippedCosine, &rule);
/// assert_eq!(g.shortcut_count(), 1);
/// // A view close to node 1 is relocalised there first.
/// let best = g.relocalize(&ClippedCosine, &[0.1, 1.0], 2);
/// assert_eq!(best[0].0, 1);
/// ```
pub trait Similarity: Sync {
    /// Score in [0, 1]: how likely two embeddings show the same place.
    fn score(&self, a: &[f32], b: &[f32]) -> f32;

    /// Scores of one query against every node, in node order. Override to batch.
    fn score_all(&self, query: &[f32], nodes: &[Vec<f32>]) -> Vec<f32> {
        nodes.iter().map(|n| self.score(query, n)).collect()
    }

    /// Scores of every pair (i, j) of `nodes` with j >= i + gap, in the order of i, then
    /// of j (what [`MemoryGraph::build`] scores). Override to score them all in one pass.
    fn score_later(&self, nodes: &[Vec<f32>], gap: usize) -> Vec<f32> {
        (0..nodes.len())
            .flat_map(|i| self.score_all(&nodes[i], nodes.get(i + gap..).unwrap_or(&[])))
            .collect()
    }
}

/// Cosine similarity mapped to [0, 1]: (1 + cos) / 2. A baseline S_f without learning.
#[derive(Debug, Clone, Copy, Default)]
pub struct CosineSimilarity;

impl Similarity for CosineSimilarity {
    fn score(&self, a: &[f32], b: &[f32]) -> f32 {
        let (mut d, mut na, mut nb) = (0.0f32, 0.0f32, 0.0f32);
        for (x, y) in a.iter().zip(b) {
            d += x * y;
            na += x * x;
            nb += y * y;
        }
        let c = d / (na.sqrt() * nb.sqrt()).max(1e-12);
        (0.5 * (1.0 + c)).clamp(0.0, 1.0)
    }
}

/// Which edge joins two nodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum EdgeKind {
    /// Consecutive states of the exploration (gray in the paper's Fig. 2).
    Temporal,
    /// Same place by S_f (blue).
    Shortcut,
}

/// How shortcut edges are chosen (SPTM-style).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ShortcutRule {
    /// A pair scoring at least this becomes a shortcut candidate.
    pub threshold: f32,
    /// Pairs must be at least this many steps apart in the sequence (SPTM: 5).
    pub min_gap: usize,
    /// Keep at most this many shortcuts per node, the best-scoring ones (None: all).
    pub per_node: Option<usize>,
    /// Weight of a temporal edge in route lengths.
    pub temporal_weight: f32,
    /// Weight of a shortcut edge (above 1 makes routes prefer the walked path).
    pub shortcut_weight: f32,
}

impl Default for ShortcutRule {
    fn default() -> Self {
        ShortcutRule {
            threshold: 0.9,
            min_gap: 5,
            per_node: Some(3),
            temporal_weight: 1.0,
            shortcut_weight: 1.0,
        }
    }
}

/// The map memory graph of one exploration run.
#[derive(Debug, Clone)]
pub struct MemoryGraph {
    embeddings: Vec<Vec<f32>>,
    graph: UnGraph<usize, (EdgeKind, f32)>,
}

impl MemoryGraph {
    /// The exploration's path alone: node i is the i-th visited state, joined to the next
    /// by a temporal edge of weight `temporal_weight`, no shortcuts (no pair is scored).
    /// For agents that keep the nodes and their embeddings but plan elsewhere.
    pub fn path(embeddings: Vec<Vec<f32>>, temporal_weight: f32) -> Self {
        let n = embeddings.len();
        let mut graph = UnGraph::with_capacity(n, n * 2);
        for i in 0..n {
            graph.add_node(i);
        }
        for i in 1..n {
            graph.add_edge(
                NodeIndex::new(i - 1),
                NodeIndex::new(i),
                (EdgeKind::Temporal, temporal_weight),
            );
        }
        MemoryGraph { embeddings, graph }
    }

    /// Build the graph of an exploration sequence: node i is the i-th visited state.
    pub fn build(embeddings: Vec<Vec<f32>>, sim: &dyn Similarity, rule: &ShortcutRule) -> Self {
        let MemoryGraph {
            embeddings,
            mut graph,
        } = Self::path(embeddings, rule.temporal_weight);
        let n = embeddings.len();
        // Score every pair at least min_gap apart (n^2 / 2 head evaluations).
        let mut candidates: Vec<(f32, usize, usize)> = Vec::new();
        let gap = rule.min_gap.max(1);
        let scores = sim.score_later(&embeddings, gap);
        let pairs = (0..n).flat_map(|i| (i + gap..n).map(move |j| (i, j)));
        for ((i, j), s) in pairs.zip(scores) {
            if s >= rule.threshold {
                candidates.push((s, i, j));
            }
        }
        // Best first, so a per-node limit keeps each node's strongest matches.
        candidates.sort_by(|a, b| {
            b.0.partial_cmp(&a.0)
                .unwrap_or(Ordering::Equal)
                .then((a.1, a.2).cmp(&(b.1, b.2)))
        });
        let mut degree = vec![0usize; n];
        for (_, i, j) in candidates {
            if let Some(k) = rule.per_node {
                if degree[i] >= k || degree[j] >= k {
                    continue;
                }
            }
            degree[i] += 1;
            degree[j] += 1;
            graph.add_edge(
                NodeIndex::new(i),
                NodeIndex::new(j),
                (EdgeKind::Shortcut, rule.shortcut_weight),
            );
        }
        MemoryGraph { embeddings, graph }
    }

    /// Number of nodes (states of the exploration run).
    pub fn len(&self) -> usize {
        self.embeddings.len()
    }
    /// Whether the graph has no nodes.
    pub fn is_empty(&self) -> bool {
        self.embeddings.is_empty()
    }
    /// Node `node`'s embedding, as given to [`MemoryGraph::build`].
    pub fn embedding(&self, node: usize) -> &[f32] {
        &self.embeddings[node]
    }
    /// Every node's embedding, in node order.
    pub fn embeddings(&self) -> &[Vec<f32>] {
        &self.embeddings
    }

    /// Every edge as (a, b, kind), a < b.
    pub fn edges(&self) -> Vec<(usize, usize, EdgeKind)> {
        self.graph
            .edge_references()
            .map(|e| {
                let (a, b) = (e.source().index(), e.target().index());
                (a.min(b), a.max(b), e.weight().0)
            })
            .collect()
    }

    /// Number of shortcut edges (temporal edges not counted).
    pub fn shortcut_count(&self) -> usize {
        self.graph
            .edge_references()
            .filter(|e| e.weight().0 == EdgeKind::Shortcut)
            .count()
    }

    /// The node a target scorer likes best (S_o): `scores[i]` is node i's score.
    pub fn best_node(scores: &[f32]) -> Option<usize> {
        scores
            .iter()
            .enumerate()
            .max_by(|a, b| {
                a.1.partial_cmp(b.1)
                    .unwrap_or(Ordering::Equal)
                    .then(b.0.cmp(&a.0))
            })
            .map(|(i, _)| i)
    }

    /// Relocalisation: the `k` nodes that S_f scores highest against the current view's
    /// embedding, best first (ties broken by node order).
    pub fn relocalize(&self, sim: &dyn Similarity, query: &[f32], k: usize) -> Vec<(usize, f32)> {
        let scores = sim.score_all(query, &self.embeddings);
        top_k(&scores, k)
    }

    /// One reverse Dijkstra from the target gives every node's distance to it and its next
    /// node on a shortest route; the target is fixed in an episode, so this runs once.
    pub fn routes_to(&self, target: usize) -> Routes {
        let n = self.len();
        let mut dist = vec![f32::INFINITY; n];
        let mut next = vec![usize::MAX; n];
        let mut heap = BinaryHeap::new();
        dist[target] = 0.0;
        next[target] = target;
        heap.push(HeapItem(0.0, target));
        while let Some(HeapItem(d, u)) = heap.pop() {
            if d > dist[u] {
                continue;
            }
            for e in self.graph.edges(NodeIndex::new(u)) {
                let v = if e.source().index() == u {
                    e.target().index()
                } else {
                    e.source().index()
                };
                let nd = d + e.weight().1;
                // Equal lengths: prefer the lower-numbered next hop, for determinism.
                if nd < dist[v] || (nd == dist[v] && u < next[v]) {
                    dist[v] = nd;
                    next[v] = u;
                    heap.push(HeapItem(nd, v));
                }
            }
        }
        Routes { target, dist, next }
    }
}

/// Every node's shortest route length to one target and its next node on that route.
#[derive(Debug, Clone, PartialEq)]
pub struct Routes {
    /// The node the routes lead to.
    pub target: usize,
    dist: Vec<f32>,
    next: Vec<usize>,
}

impl Routes {
    /// The next node from `node` towards the target: the node itself when it is the
    /// target (the paper's r^1 of a route r^0 = c, ..., r^k = t), or when it cannot reach it.
    pub fn next_hop(&self, node: usize) -> usize {
        match self.next[node] {
            usize::MAX => node,
            n => n,
        }
    }
    /// Length of the shortest route from `node` to the target, in summed edge weights (0 at
    /// the target, infinite when it cannot reach it).
    pub fn distance(&self, node: usize) -> f32 {
        self.dist[node]
    }
}

#[derive(PartialEq)]
struct HeapItem(f32, usize);
impl Eq for HeapItem {}
impl Ord for HeapItem {
    fn cmp(&self, o: &Self) -> Ordering {
        // Min-heap on distance.
        o.0.partial_cmp(&self.0)
            .unwrap_or(Ordering::Equal)
            .then(o.1.cmp(&self.1))
    }
}
impl PartialOrd for HeapItem {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

/// Indices of the k largest scores, best first, ties by index.
pub fn top_k(scores: &[f32], k: usize) -> Vec<(usize, f32)> {
    let mut idx: Vec<usize> = (0..scores.len()).collect();
    let k = k.min(scores.len());
    let cmp = |a: &usize, b: &usize| {
        scores[*b]
            .partial_cmp(&scores[*a])
            .unwrap_or(Ordering::Equal)
            .then(a.cmp(b))
    };
    if k < idx.len() {
        idx.select_nth_unstable_by(k, cmp);
        idx.truncate(k);
    }
    idx.sort_by(cmp);
    idx.into_iter().map(|i| (i, scores[i])).collect()
}

/// The policy's extra input at one step: for each of the top-k candidates, the next node
/// towards the target (the features of these nodes feed the memory branch).
pub fn hints(
    graph: &MemoryGraph,
    routes: &Routes,
    sim: &dyn Similarity,
    query: &[f32],
    k: usize,
) -> Vec<Hint> {
    route_hints(routes, graph.relocalize(sim, query, k))
}

/// Hints of given relocalisation candidates `(node, score)`: where each one's route goes.
pub fn route_hints(routes: &Routes, candidates: Vec<(usize, f32)>) -> Vec<Hint> {
    candidates
        .into_iter()
        .map(|(c, score)| Hint {
            candidate: c,
            score,
            next: routes.next_hop(c),
            route_length: routes.distance(c),
        })
        .collect()
}

/// One relocalisation candidate and where the route from it goes next.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hint {
    /// The candidate node the current view was relocalised to.
    pub candidate: usize,
    /// Its S_f score against the current view, in [0, 1].
    pub score: f32,
    /// The next node from the candidate towards the target (the candidate itself at the target
    /// or when unreachable).
    pub next: usize,
    /// Length of the candidate's shortest route to the target, in summed edge weights
    /// (infinite when unreachable).
    pub route_length: f32,
}
