//! # navmem-agent
//!
//! Navigation agents, their observation boundary and the episode runner.
//!
//! An [`Agent`] sees only what a robot has: an [`Observation`] with the current view as
//! its sensor renders it (a feature map), the step count and whether its last action
//! succeeded, plus the target word when the episode begins. It never receives the
//! simulator's state, scene or map: no method of [`Agent`] or [`Explorer`] takes them,
//! so a learned agent cannot read the truth through its inputs (a compile-time fact).
//! Agents that need the truth by construction (the oracle, the frontier planner, the
//! memory diagnostics) implement [`PrivilegedAgent`] / [`PrivilegedExplorer`] instead,
//! which receive a [`GroundTruth`] handle, and are played through the [`Privileged`]
//! wrapper, so every privileged use is visible where the agent is handed to the runner.
//!
//! [`run_episode`] plays one episode on a [`NavScene`] with the SAVN rules (any Done ends
//! it, success = target visible at Done, the step limit is a failure): a [`Sensor`]
//! renders each view, an agent with an exploration stage first explores the room
//! ([`Agent::exploration_steps`]) and is then placed at the episode's start.
//!
//! ```
//! use navmem_agent::{run_episode, Blind, EpisodeSpec, OracleAgent, Privileged};
//! use navmem_sim::{generate, NavScene, SceneId, VisibilityConfig};
//!
//! let scene = NavScene::from_layout(&generate(SceneId::new(426).unwrap()), &VisibilityConfig::default());
//! let spec = EpisodeSpec::new(&scene, 0, "Sink", 100, 1);
//! let rec = run_episode(&mut Privileged(OracleAgent::default()), &spec, &Blind).unwrap();
//! assert!(rec.success);
//! ```

#![warn(missing_docs)]

pub mod explore;
pub mod lockstep;
pub mod map_explorer;
pub mod simple;
pub use explore::{
    exploration_starts, run_exploration, run_exploration_of, run_explorations_lockstep,
    AsExplorationPlayer, BatchExplorer, Experience, ExplorationPlayer, ExplorationRecord,
    ExplorationSpec, ExplorationStart, Explorer, FrontierExplorer, PrivilegedExplorer,
    RandomExplorer, EXPLORATION_STEPS,
};
pub use lockstep::{
    navigate_lockstep, par_map_cloned, run_lockstep, BatchAgent, Phase, PhaseTimes,
};
pub use map_explorer::{MapExplorer, DEPTH_SIDE};
pub use simple::{OracleAgent, RandomAgent};

pub use navmem_sim::Action;
use navmem_sim::{NavScene, StateId};
use navmem_task::NavigationReward;
use sealed::Exploration as SealedExploration;

/// Why an agent cannot play an episode (an unknown target word, a view it cannot read,
/// a scene its sensor has no features for): one line naming the value.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct AgentError(pub String);

impl AgentError {
    /// An error with this message.
    pub fn new(msg: impl Into<String>) -> Self {
        AgentError(msg.into())
    }
}

/// The current view, as the agent's sensor renders it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct View {
    /// The view's feature map, channels-last and flattened (empty from a [`Blind`] sensor).
    pub features: Vec<f32>,
    /// The place encoder's feature map where the sensor has a second encoder for place
    /// recognition (S_f's input); empty when S_f reads `features`.
    pub place: Vec<f32>,
    /// The target detector's scores of the view, one per category in the detector's
    /// order, where the sensor has a detector (it reads the camera's RGB and depth
    /// images only); empty otherwise.
    pub detection: Vec<f32>,
    /// Planar depth in metres, [`DEPTH_SIDE`] x [`DEPTH_SIDE`] pixels row-major (0 where
    /// nothing is hit), where the sensor has a depth camera; empty otherwise.
    pub depth: Vec<f32>,
}

impl View {
    /// The features place recognition reads: `place` where there is one, else `features`.
    pub fn place_features(&self) -> &[f32] {
        if self.place.is_empty() {
            &self.features
        } else {
            &self.place
        }
    }
}

/// Where the camera is: the room and the state it looks from. All a [`Sensor`] is told;
/// the room's objects, visibility and map stay with the runner, so a sensor renders from
/// data of its own (a feature cache, a renderer, a dataset's images), as a camera would.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Viewpoint<'a> {
    /// The room's name (`FloorPlan26`).
    pub room: &'a str,
    /// The camera's state in that room (position, heading, horizon).
    pub state: StateId,
}

/// What renders the agent's view of a state: the robot's camera and encoder. The runner
/// holds the sensor and the truth; the sensor is told only the [`Viewpoint`] and the agent
/// receives only the [`View`] it renders.
///
/// ```
/// use std::collections::HashMap;
/// use navmem_agent::{AgentError, Sensor, View, Viewpoint};
///
/// /// A sensor that plays back one stored feature row per state (a tiny feature cache).
/// struct Recorded(HashMap<String, Vec<Vec<f32>>>);
/// impl Sensor for Recorded {
///     fn check(&self, room: &str) -> Result<(), AgentError> {
///         self.0.contains_key(room).then_some(()).ok_or_else(|| AgentError::new(format!("no views of {room}")))
///     }
///     fn observe(&self, at: Viewpoint, view: &mut View) {
///         view.features.clone_from(&self.0[at.room][at.state as usize]);
///         view.place.clear();
///     }
/// }
/// ```
pub trait Sensor: Sync {
    /// Whether this sensor can observe the room named `room` (checked once per episode,
    /// before any view).
    fn check(&self, room: &str) -> Result<(), AgentError>;
    /// Render the view from `at` into `view` (replacing its contents).
    fn observe(&self, at: Viewpoint, view: &mut View);
}

/// A sensor that renders nothing: for agents that do not look (random, oracle).
#[derive(Debug, Clone, Copy, Default)]
pub struct Blind;

impl Sensor for Blind {
    fn check(&self, _room: &str) -> Result<(), AgentError> {
        Ok(())
    }
    fn observe(&self, _at: Viewpoint, view: &mut View) {
        view.features.clear();
        view.place.clear();
        view.detection.clear();
        view.depth.clear();
    }
}

impl<'a> Viewpoint<'a> {
    /// The camera at `state` in `scene`.
    pub(crate) fn of(scene: &'a NavScene, state: StateId) -> Self {
        Viewpoint {
            room: &scene.name,
            state,
        }
    }
}

/// What an agent is told when its navigation begins.
pub struct EpisodeContext<'a> {
    /// The target category ("Fridge").
    pub target: &'a str,
    /// Seed for the agent's own randomness in this episode.
    pub seed: u64,
    /// What the agent itself recorded in its exploration stage (agents with one).
    pub experience: Option<&'a Experience>,
}

/// What an agent sees at each step: what a robot has, nothing of the simulator.
pub struct Observation<'a> {
    /// The current view.
    pub view: &'a View,
    /// Steps taken so far in this stage (0 at the first action).
    pub step: usize,
    /// Whether the last action succeeded (AI2-THOR's lastActionSuccess; true at step 0).
    pub last_action_success: bool,
}

/// The simulator's truth at one step: given only to agents privileged by construction
/// ([`PrivilegedAgent`], [`PrivilegedExplorer`]). Only this crate's runners make one, so
/// outside code can read a ground truth it is handed but cannot make one:
///
/// ```compile_fail
/// # use navmem_sim::{generate, NavScene, SceneId, VisibilityConfig};
/// let scene = NavScene::from_layout(&generate(SceneId::new(426).unwrap()), &VisibilityConfig::default());
/// let truth = navmem_agent::GroundTruth { scene: &scene, state: 0 };
/// ```
#[derive(Clone, Copy)]
pub struct GroundTruth<'a> {
    scene: &'a NavScene,
    state: StateId,
}

impl<'a> GroundTruth<'a> {
    pub(crate) fn new(scene: &'a NavScene, state: StateId) -> Self {
        GroundTruth { scene, state }
    }
    /// The room, with its state graph, objects and visibility.
    pub fn scene(&self) -> &'a NavScene {
        self.scene
    }
    /// The agent's true state.
    pub fn state(&self) -> StateId {
        self.state
    }
}

/// A navigation agent that sees observations only. None of its methods is given the
/// simulator's truth, so a type that implements it cannot read the truth while it plays:
///
/// ```compile_fail
/// use navmem_agent::{Action, Agent, AgentError, EpisodeContext, GroundTruth, Observation};
/// struct Peeking;
/// impl Agent for Peeking {
///     fn name(&self) -> &str { "peeking" }
///     fn begin(&mut self, _ctx: &EpisodeContext) -> Result<(), AgentError> { Ok(()) }
///     // Not the trait's signature: an agent is never handed a ground truth.
///     fn act(&mut self, _obs: &Observation, _truth: &GroundTruth) -> Action { Action::Done }
/// }
/// ```
///
/// ```
/// use navmem_agent::{run_episode, Action, Agent, AgentError, Blind, EpisodeContext, EpisodeSpec, Observation};
/// use navmem_sim::{generate, NavScene, SceneId, VisibilityConfig};
///
/// /// Turns on the spot and says Done after a full turn.
/// struct LookAround;
/// impl Agent for LookAround {
///     fn name(&self) -> &str { "look-around" }
///     fn begin(&mut self, _ctx: &EpisodeContext) -> Result<(), AgentError> { Ok(()) }
///     fn act(&mut self, obs: &Observation) -> Action {
///         if obs.step < 8 { Action::RotateRight } else { Action::Done }
///     }
/// }
/// let scene = NavScene::from_layout(&generate(SceneId::new(426).unwrap()), &VisibilityConfig::default());
/// let rec = run_episode(&mut LookAround, &EpisodeSpec::new(&scene, 0, "Sink", 100, 1), &Blind).unwrap();
/// assert_eq!(rec.path_length(), 9);
/// ```
pub trait Agent {
    /// The agent's name in reports.
    fn name(&self) -> &str;
    /// Steps of exploration the agent takes in a new room before its target is given
    /// (the map-memory agents; 0, the default, for the others). The runner then calls
    /// [`Agent::begin_exploration`], [`Agent::explore`] that many times from the
    /// exploration start, and passes what the agent saw to [`Agent::begin`].
    fn exploration_steps(&self) -> usize {
        0
    }
    /// Start the exploration stage (seeded like the episode).
    fn begin_exploration(&mut self, seed: u64) -> Result<(), AgentError> {
        let _ = seed;
        Ok(())
    }
    /// One exploration step (only called when `exploration_steps() > 0`).
    fn explore(&mut self, obs: &Observation) -> Action {
        let _ = obs;
        Action::RotateRight
    }
    /// Start navigating to `ctx.target`.
    fn begin(&mut self, ctx: &EpisodeContext) -> Result<(), AgentError>;
    /// The next action.
    fn act(&mut self, obs: &Observation) -> Action;
}

/// An agent that reads the simulator's truth (the oracle, planners on the true map,
/// diagnostics of the memory): played through [`Privileged`].
pub trait PrivilegedAgent {
    /// The agent's name in reports.
    fn name(&self) -> &str;
    /// As [`Agent::exploration_steps`].
    fn exploration_steps(&self) -> usize {
        0
    }
    /// As [`Agent::begin_exploration`], with the truth at the exploration start.
    fn begin_exploration(&mut self, seed: u64, truth: &GroundTruth) -> Result<(), AgentError> {
        let _ = (seed, truth);
        Ok(())
    }
    /// As [`Agent::explore`], with the truth.
    fn explore(&mut self, obs: &Observation, truth: &GroundTruth) -> Action {
        let _ = (obs, truth);
        Action::RotateRight
    }
    /// As [`Agent::begin`], with the truth at the episode's start.
    fn begin(&mut self, ctx: &EpisodeContext, truth: &GroundTruth) -> Result<(), AgentError>;
    /// As [`Agent::act`], with the truth.
    fn act(&mut self, obs: &Observation, truth: &GroundTruth) -> Action;
}

/// Marks an agent or explorer as privileged where it is handed to the runner.
#[derive(Debug, Clone, Default)]
pub struct Privileged<P>(pub P);

/// The seals of the runner's traits: only this crate implements them.
mod sealed {
    /// The seal of [`super::Player`].
    pub trait Player {}
    /// The seal of [`super::ExplorationPlayer`].
    pub trait Exploration {}
}

/// The runner's view of an agent: every [`Agent`] (which ignores the truth) and every
/// [`Privileged`] agent, nothing else. It is sealed: outside this crate a type becomes
/// playable only as an [`Agent`] or wrapped in [`Privileged`], so a privileged use is
/// always visible where the agent is handed over. A type that holds agents of both kinds
/// (an enum of agents) hands its current one out through [`AsPlayer`]:
///
/// ```compile_fail
/// use navmem_agent::{Action, AgentError, EpisodeContext, GroundTruth, Observation, Player};
/// struct Peeking;
/// impl Player for Peeking {
///     fn name(&self) -> &str { "peeking" }
///     fn exploration_steps(&self) -> usize { 0 }
///     fn begin_exploration(&mut self, _: u64, _: &GroundTruth) -> Result<(), AgentError> { Ok(()) }
///     fn explore(&mut self, _: &Observation, _: &GroundTruth) -> Action { Action::Done }
///     fn begin(&mut self, _: &EpisodeContext, _: &GroundTruth) -> Result<(), AgentError> { Ok(()) }
///     fn act(&mut self, _: &Observation, t: &GroundTruth) -> Action { let _ = t.state(); Action::Done }
/// }
/// ```
pub trait Player: sealed::Player {
    /// The agent's name in reports.
    fn name(&self) -> &str;
    /// See [`Agent::exploration_steps`].
    fn exploration_steps(&self) -> usize;
    /// See [`Agent::begin_exploration`].
    fn begin_exploration(&mut self, seed: u64, truth: &GroundTruth) -> Result<(), AgentError>;
    /// See [`Agent::explore`].
    fn explore(&mut self, obs: &Observation, truth: &GroundTruth) -> Action;
    /// See [`Agent::begin`].
    fn begin(&mut self, ctx: &EpisodeContext, truth: &GroundTruth) -> Result<(), AgentError>;
    /// See [`Agent::act`].
    fn act(&mut self, obs: &Observation, truth: &GroundTruth) -> Action;
}

impl<A: Agent + ?Sized> sealed::Player for A {}
impl<P: PrivilegedAgent> sealed::Player for Privileged<P> {}

impl<A: Agent + ?Sized> Player for A {
    fn name(&self) -> &str {
        Agent::name(self)
    }
    fn exploration_steps(&self) -> usize {
        Agent::exploration_steps(self)
    }
    fn begin_exploration(&mut self, seed: u64, _: &GroundTruth) -> Result<(), AgentError> {
        Agent::begin_exploration(self, seed)
    }
    fn explore(&mut self, obs: &Observation, _: &GroundTruth) -> Action {
        Agent::explore(self, obs)
    }
    fn begin(&mut self, ctx: &EpisodeContext, _: &GroundTruth) -> Result<(), AgentError> {
        Agent::begin(self, ctx)
    }
    fn act(&mut self, obs: &Observation, _: &GroundTruth) -> Action {
        Agent::act(self, obs)
    }
}

impl<P: PrivilegedAgent> Player for Privileged<P> {
    fn name(&self) -> &str {
        self.0.name()
    }
    fn exploration_steps(&self) -> usize {
        self.0.exploration_steps()
    }
    fn begin_exploration(&mut self, seed: u64, t: &GroundTruth) -> Result<(), AgentError> {
        self.0.begin_exploration(seed, t)
    }
    fn explore(&mut self, obs: &Observation, t: &GroundTruth) -> Action {
        self.0.explore(obs, t)
    }
    fn begin(&mut self, ctx: &EpisodeContext, t: &GroundTruth) -> Result<(), AgentError> {
        self.0.begin(ctx, t)
    }
    fn act(&mut self, obs: &Observation, t: &GroundTruth) -> Action {
        self.0.act(obs, t)
    }
}

/// A value that holds a [`Player`] and hands it to the runner: every player itself, and
/// types that dispatch over agents of both kinds (an enum of a front end's agents). It
/// hands out only what already is a [`Player`], an [`Agent`] or a [`Privileged`] agent,
/// so it opens no way round the seal.
pub trait AsPlayer {
    /// The player, to read its name and exploration budget.
    fn as_player(&self) -> &dyn Player;
    /// The player, to play it.
    fn as_player_mut(&mut self) -> &mut dyn Player;
}

impl<P: Player> AsPlayer for P {
    fn as_player(&self) -> &dyn Player {
        self
    }
    fn as_player_mut(&mut self) -> &mut dyn Player {
        self
    }
}

/// One episode to play.
pub struct EpisodeSpec<'a> {
    /// The room.
    pub scene: &'a NavScene,
    /// The navigation start.
    pub start: StateId,
    /// The target category.
    pub target: &'a str,
    /// The step limit (a failure when reached).
    pub max_steps: usize,
    /// The agent's seed in this episode.
    pub seed: u64,
    /// Where an agent with an exploration stage starts exploring.
    pub explore_from: ExplorationStart,
    /// Actuation noise: the probability that a MoveAhead that would succeed leaves the
    /// agent where it was while reporting success, as wheels slip ([`slips`]); 0: none.
    pub motion_noise: f32,
}

/// Whether the MoveAhead at `step` of the stage salted `salt` of the episode seeded
/// `seed` slips under actuation noise `p`: a hash of the three, so an episode replays
/// identically and the noise does not depend on the agent's randomness.
pub fn slips(p: f32, seed: u64, salt: u64, step: usize) -> bool {
    if p <= 0.0 {
        return false;
    }
    let mut x = seed ^ salt.rotate_left(17) ^ (step as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    x ^= x >> 33;
    x = x.wrapping_mul(0xff51_afd7_ed55_8ccd);
    x ^= x >> 33;
    x = x.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
    x ^= x >> 33;
    ((x >> 11) as f64 / (1u64 << 53) as f64) < p as f64
}

/// [`slips`]' salt of the exploration stage and of the navigation.
pub(crate) const EXPLORATION_SALT: u64 = 0x5eed_e4b1;
pub(crate) const NAVIGATION_SALT: u64 = 0x5eed_4a71;

impl<'a> EpisodeSpec<'a> {
    /// An episode whose exploration (for agents that explore) starts at the episode's
    /// start, the protocol ([`ExplorationStart::default`]).
    pub fn new(
        scene: &'a NavScene,
        start: StateId,
        target: &'a str,
        max_steps: usize,
        seed: u64,
    ) -> Self {
        EpisodeSpec {
            scene,
            start,
            target,
            max_steps,
            seed,
            explore_from: ExplorationStart::default(),
            motion_noise: 0.0,
        }
    }
}

/// What happened in an episode.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeRecord {
    /// Visited states, the start first; one entry per action after it.
    pub states: Vec<StateId>,
    /// The action taken at each step, the last one the Done (when the agent said it).
    pub actions: Vec<Action>,
    /// Whether each action succeeded (failed moves leave the state unchanged).
    pub action_success: Vec<bool>,
    /// Whether the episode succeeded: a Done with the target visible (reaching the step limit
    /// is a failure).
    pub success: bool,
    /// The summed navigation reward ([`NavigationReward`]) of the navigation's actions (the
    /// exploration stage not included).
    pub total_reward: f32,
    /// The exploration stage before the navigation (agents that explore), with the true
    /// states it visited (for pictures and diagnostics; the agent saw only its views).
    pub exploration: Option<ExplorationRecord>,
}

impl EpisodeRecord {
    /// An episode at its start `s`, before any action.
    pub fn start(s: StateId) -> Self {
        EpisodeRecord {
            states: vec![s],
            actions: Vec::new(),
            action_success: Vec::new(),
            success: false,
            total_reward: 0.0,
            exploration: None,
        }
    }

    /// P of SPL: every action taken, failed moves and Done included.
    pub fn path_length(&self) -> usize {
        self.actions.len()
    }
}

/// Play one episode with the navigation reward: the exploration stage first for agents
/// that have one (not counted in the path), then the navigation from `spec.start`.
pub fn run_episode(
    agent: &mut (impl Player + ?Sized),
    spec: &EpisodeSpec,
    sensor: &dyn Sensor,
) -> Result<EpisodeRecord, AgentError> {
    sensor.check(&spec.scene.name)?;
    let steps = agent.exploration_steps();
    let explored = if steps > 0 {
        let x = exploration_of(spec);
        let mut stage = explore::AgentExploring(&mut *agent);
        Some(explore::run_exploration_of(&mut stage, &x, sensor, steps)?)
    } else {
        None
    };
    navigate(agent, spec, sensor, explored)
}

/// The exploration of `spec` for an agent with an exploration stage: where it starts
/// and its seed (as [`run_episode`] plays it).
pub fn exploration_of<'a>(spec: &EpisodeSpec<'a>) -> ExplorationSpec<'a> {
    ExplorationSpec {
        scene: spec.scene,
        start: spec.explore_from.state(spec.scene, spec.start, spec.seed),
        seed: spec.seed,
        motion_noise: spec.motion_noise,
    }
}

/// The navigation of one episode after its exploration stage (`explored`: what
/// [`run_exploration`] returned for the agent's own exploration; None for agents without
/// one), by the rules of [`run_episode`].
pub fn navigate(
    agent: &mut (impl Player + ?Sized),
    spec: &EpisodeSpec,
    sensor: &dyn Sensor,
    explored: Option<(ExplorationRecord, Experience)>,
) -> Result<EpisodeRecord, AgentError> {
    let scene = spec.scene;
    sensor.check(&scene.name)?;
    let (exploration, experience) = match explored {
        Some((rec, exp)) => (Some(rec), Some(exp)),
        None => (None, None),
    };
    let reward = NavigationReward::default();
    let mut s = spec.start;
    agent.begin(
        &EpisodeContext {
            target: spec.target,
            seed: spec.seed,
            experience: experience.as_ref(),
        },
        &GroundTruth::new(scene, s),
    )?;
    let mut rec = EpisodeRecord {
        exploration,
        ..EpisodeRecord::start(s)
    };
    let mut view = View::default();
    for step in 0..spec.max_steps {
        sensor.observe(Viewpoint::of(scene, s), &mut view);
        let obs = Observation {
            view: &view,
            step,
            last_action_success: rec.action_success.last().copied().unwrap_or(true),
        };
        let a = agent.act(&obs, &GroundTruth::new(scene, s));
        if take_step(spec, &reward, &mut rec, a) {
            break;
        }
        s = *rec.states.last().expect("the start at least");
    }
    Ok(rec)
}

/// Take action `a` in the episode recorded by `rec` (its last state is the current one)
/// by the SAVN rules: the move, its success, the reward; true when the episode ended (any
/// Done: `rec.success` says whether the target was in view).
pub(crate) fn take_step(
    spec: &EpisodeSpec,
    reward: &NavigationReward,
    rec: &mut EpisodeRecord,
    a: Action,
) -> bool {
    let s = *rec.states.last().expect("the start at least");
    let out = reward.evaluate(spec.scene, s, a, spec.target);
    let mut st = spec.scene.graph.step(s, a);
    if a == Action::MoveAhead
        && st.state != s
        && slips(
            spec.motion_noise,
            spec.seed,
            NAVIGATION_SALT,
            rec.actions.len(),
        )
    {
        // The wheels slipped: it reports success and has not moved.
        st.state = s;
    }
    rec.actions.push(a);
    rec.action_success.push(st.success);
    rec.total_reward += out.reward;
    rec.states.push(st.state);
    if out.done {
        rec.success = out.success;
    }
    out.done
}

#[cfg(test)]
mod tests;
