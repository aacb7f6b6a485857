//! The simulator's side of a map memory: the walk of one exploration with its true
//! states, for the training environments ([`crate::MemoryEnv`]) and the diagnostics,
//! which may read the truth. Agents build their own memory from what they observed
//! ([`crate::EpisodeMemory`]).

use navmem_agent::{run_exploration, AgentError, Explorer, FrontierExplorer, Privileged};
use navmem_envs::EnvScene;
use navmem_memory::{MemoryGraph, ShortcutRule};
use navmem_nn::similarity::ObjectNet;
use navmem_sim::{Action, StateId};

use crate::episode_memory::target_scores;
use crate::place::PlaceSimilarity;
use crate::tools::{ExplorationPolicy, MemoryTruth};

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
    /// The grid frame the occupancy-map explorer measured from its depth images (None
    /// with the other explorers).
    pub measured_frame: Option<crate::pose::GridFrame>,
}

impl ExplorationMap {
    /// Run the explorer `who` names (`learned`, a fresh occupancy-map explorer, or for the
    /// diagnostic a fresh frontier planner) for `steps` steps from `start` and build the graph with S_f.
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
            ExplorationPolicy::Map => {
                let mut map = navmem_agent::MapExplorer::default();
                let run = run_exploration(&mut map, &es.scene, es, start, steps, seed)?;
                let frame = map
                    .start_is_diagonal()
                    .map(crate::pose::GridFrame::of_start);
                let mut m = Self::from_walk(es, run.0.states, run.0.actions, sf, rule);
                m.measured_frame = frame;
                return Ok(m);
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
            measured_frame: None,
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
