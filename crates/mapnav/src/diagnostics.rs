//! The diagnostics the paper names as its weak point, measured against the simulator's
//! ground truth: how good the shortcuts, the target node, the relocalisation, the route
//! hints and the pose map of one episode's memory are ([`check_episode`]).

use navmem_agent::Explorer;
use navmem_envs::SceneBank;
use navmem_memory::{hints, MemoryGraph, ShortcutRule, Similarity};
use navmem_nn::similarity::{true_distance, ObjectNet};
use navmem_sim::StateId;
use navmem_task::Episode;
use serde::{Deserialize, Serialize};

use crate::exploration_map::{view_embedding, ExplorationMap};
use crate::place::PlaceSimilarity;
use crate::tools::{ExplorationPolicy, ExplorationStart};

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
    scorer: &crate::TargetScorer,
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
    let scores = match scorer {
        crate::TargetScorer::So => map.target_scores(es, so, word),
        crate::TargetScorer::Detector(cats) => {
            let k = cats.iter().position(|c| *c == ep.target).ok_or_else(|| {
                format!(
                    "episode {}: the detector does not detect {}",
                    ep.id, ep.target
                )
            })?;
            let mut row = Vec::new();
            map.nodes
                .iter()
                .map(|&s| {
                    es.detection(s, &mut row);
                    row.get(k).copied().ok_or_else(|| {
                        format!("episode {}: {} has no detection scores", ep.id, ep.scene)
                    })
                })
                .collect::<Result<Vec<f32>, String>>()?
        }
    };
    let target = MemoryGraph::best_node(&scores).expect("an exploration has at least its start");
    let routes = graph.routes_to(target);
    let emb = graph.embeddings();
    // As the pose-aware agent builds it: the measured frame where there is one.
    let poses = match map.measured_frame {
        Some(frame) => crate::pose::PoseMap::with_frame(&map.actions, &map.moved(), frame),
        None => crate::pose::PoseMap::build(&map.actions, &map.moved(), &|i, j| {
            sf.score(&emb[i], &emb[j])
        }),
    };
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
