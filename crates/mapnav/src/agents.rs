//! The agents over the map memory: the paper's memory-guided policy ([`MemoryAgent`]),
//! the SPTM-style planner ([`PlannerAgent`]), and their privileged [`Diagnostic`] type.

use navmem_agent::{
    Action, Agent, AgentError, EpisodeContext, GroundTruth, Observation, PrivilegedAgent,
};
use navmem_memory::Routes;
use navmem_rl::PolicyAgent;

use crate::episode_memory::{hint_nodes, EpisodeMemory, MemoryStep};
use crate::stage::MemoryStage;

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
        planner_action(&m.actions, &m.action_success, &m.routes, c).unwrap_or(Action::Done)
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
