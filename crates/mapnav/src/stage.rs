//! The navigation stage's memory ([`MemoryStage`]), shared by the memory agents: the
//! exploration, the memory built from it, and the diagnostics' record of true states.

use std::sync::Arc;

use navmem_agent::{
    AgentError, EpisodeContext, Experience, Explorer, FrontierExplorer, GroundTruth, MapExplorer,
    Observation, PrivilegedExplorer, View,
};
use navmem_data::embeddings::TargetEmbeddings;
use navmem_memory::Hint;
use navmem_rl::PolicyAgent;
use navmem_sim::{Action, StateId};

use crate::episode_memory::EpisodeMemory;
use crate::tools::{ExplorationPolicy, MemoryTools, MemoryTruth};

/// The navigation stage's memory, shared by the memory agents: the explorer explores the
/// episode's room for `steps` steps (the runner drives it through the agent), the graph is
/// built with S_f over the views it saw and the target node chosen by S_o; afterwards
/// views are relocalised against the graph. Played as privileged, it also records the
/// true states of the nodes for the diagnostics of [`MemoryTools`].
pub struct MemoryStage {
    explorer: PolicyAgent,
    frontier: FrontierExplorer,
    map: MapExplorer,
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
            map: MapExplorer::default(),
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
            (ExplorationPolicy::Map, _) => Explorer::begin(&mut self.map, seed),
            _ => Explorer::begin(&mut self.explorer, seed),
        }
    }

    pub(crate) fn explore(&mut self, obs: &Observation, truth: Option<&GroundTruth>) -> Action {
        let a = match (self.tools.exploration, truth) {
            (ExplorationPolicy::Frontier, Some(t)) => self.frontier.act(obs, t),
            (ExplorationPolicy::Map, _) => Explorer::act(&mut self.map, obs),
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

    /// The probability that `view` sees `target` (word `word`) by the tools' scorer.
    pub(crate) fn view_target_score(
        &self,
        view: &View,
        target: &str,
        word: &[f32],
    ) -> Result<f32, AgentError> {
        Ok(self.tools.score_views(&[view], &[target], &[word])?[0])
    }

    /// The probability that each view sees its own episode's target (`targets[i]` with
    /// word `words[i]` for `views[i]`), in one pass.
    pub(crate) fn view_target_scores(
        &self,
        views: &[&View],
        targets: &[&str],
        words: &[&[f32]],
    ) -> Result<Vec<f32>, AgentError> {
        self.tools.score_views(views, targets, words)
    }

    /// The top-k relocalisation candidates of `view`, each with the next node of its
    /// route to the target.
    pub(crate) fn hints(&self, view: &View, k: usize, truth: Option<&GroundTruth>) -> Vec<Hint> {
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

    /// The grid frame the occupancy-map explorer found from its depth images in this
    /// episode's exploration (None with the other explorers, or before it could tell).
    pub fn explored_frame(&self) -> Option<crate::pose::GridFrame> {
        (self.tools.exploration == ExplorationPolicy::Map)
            .then(|| self.map.start_is_diagonal())
            .flatten()
            .map(crate::pose::GridFrame::of_start)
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
