//! The exploration stage: an agent walks a new room for a fixed budget of steps (200 in
//! the paper) to see as many objects as it can. Exploration has no target and no Done:
//! explorers choose among the five moving actions only, and a Done from a policy that has
//! one is treated as a no-op step (it still costs a step of the budget).
//!
//! An [`Explorer`] sees observations only; the frontier planner, which plans on the true
//! map, is a [`PrivilegedExplorer`] and is played as [`Privileged`]`(FrontierExplorer)`.

use std::collections::VecDeque;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use navmem_sim::{Action, NavScene, StateId};
use navmem_task::ExplorationReward;

use crate::{
    AgentError, GroundTruth, Observation, Player, Privileged, SealedExploration, Sensor, View,
    Viewpoint,
};

/// Default exploration budget (paper Sec. 3.1).
pub const EXPLORATION_STEPS: usize = 200;

/// An exploration policy that sees observations only.
///
/// ```
/// use navmem_agent::{run_exploration, Action, AgentError, Blind, Explorer, Observation};
/// use navmem_sim::{generate, NavScene, SceneId, VisibilityConfig};
///
/// /// Turns right on the spot at every step.
/// struct TurnRight;
/// impl Explorer for TurnRight {
///     fn name(&self) -> &str { "turn-right" }
///     fn begin(&mut self, _seed: u64) -> Result<(), AgentError> { Ok(()) }
///     fn act(&mut self, _obs: &Observation) -> Action { Action::RotateRight }
/// }
/// let scene = NavScene::from_layout(&generate(SceneId::new(426).unwrap()), &VisibilityConfig::default());
/// let (rec, exp) = run_exploration(&mut TurnRight, &scene, &Blind, 0, 8, 1).unwrap();
/// assert_eq!(rec.actions, vec![Action::RotateRight; 8]);
/// assert_eq!(rec.positions_visited, 1); // turning never leaves the start cell
/// assert_eq!(exp.views.len(), 9);
/// ```
pub trait Explorer {
    /// The explorer's name in reports.
    fn name(&self) -> &str;
    /// Start exploring a new room.
    fn begin(&mut self, seed: u64) -> Result<(), AgentError>;
    /// The next action.
    fn act(&mut self, obs: &Observation) -> Action;
}

/// An explorer that reads the simulator's truth (the frontier planner): played through
/// [`Privileged`].
pub trait PrivilegedExplorer {
    /// The explorer's name in reports.
    fn name(&self) -> &str;
    /// As [`Explorer::begin`], with the truth at the start.
    fn begin(&mut self, seed: u64, truth: &GroundTruth) -> Result<(), AgentError>;
    /// As [`Explorer::act`], with the truth.
    fn act(&mut self, obs: &Observation, truth: &GroundTruth) -> Action;
}

/// The runner's view of an explorer: every [`Explorer`], every [`Privileged`] explorer
/// and the exploration stage of an agent, nothing else (sealed, as [`Player`] is; a type
/// that holds explorers of both kinds hands its current one out through
/// [`AsExplorationPlayer`]).
pub trait ExplorationPlayer: SealedExploration {
    /// The explorer's name in reports.
    fn name(&self) -> &str;
    /// See [`Explorer::begin`].
    fn begin(&mut self, seed: u64, truth: &GroundTruth) -> Result<(), AgentError>;
    /// See [`Explorer::act`].
    fn act(&mut self, obs: &Observation, truth: &GroundTruth) -> Action;
}

impl<E: Explorer + ?Sized> SealedExploration for E {}
impl<P: PrivilegedExplorer> SealedExploration for Privileged<P> {}
impl<P: Player + ?Sized> SealedExploration for AgentExploring<'_, P> {}

/// A value that holds an [`ExplorationPlayer`] and hands it to the runner (see
/// [`crate::AsPlayer`]).
pub trait AsExplorationPlayer {
    /// The explorer, to play it.
    fn as_exploration_player(&mut self) -> &mut dyn ExplorationPlayer;
}

impl<E: ExplorationPlayer> AsExplorationPlayer for E {
    fn as_exploration_player(&mut self) -> &mut dyn ExplorationPlayer {
        self
    }
}

impl<E: Explorer + ?Sized> ExplorationPlayer for E {
    fn name(&self) -> &str {
        Explorer::name(self)
    }
    fn begin(&mut self, seed: u64, _: &GroundTruth) -> Result<(), AgentError> {
        Explorer::begin(self, seed)
    }
    fn act(&mut self, obs: &Observation, _: &GroundTruth) -> Action {
        Explorer::act(self, obs)
    }
}

impl<P: PrivilegedExplorer> ExplorationPlayer for Privileged<P> {
    fn name(&self) -> &str {
        self.0.name()
    }
    fn begin(&mut self, seed: u64, t: &GroundTruth) -> Result<(), AgentError> {
        self.0.begin(seed, t)
    }
    fn act(&mut self, obs: &Observation, t: &GroundTruth) -> Action {
        self.0.act(obs, t)
    }
}

/// An agent's exploration stage as an explorer (the runner's adapter).
pub(crate) struct AgentExploring<'a, P: Player + ?Sized>(pub(crate) &'a mut P);

impl<P: Player + ?Sized> ExplorationPlayer for AgentExploring<'_, P> {
    fn name(&self) -> &str {
        self.0.name()
    }
    fn begin(&mut self, seed: u64, t: &GroundTruth) -> Result<(), AgentError> {
        self.0.begin_exploration(seed, t)
    }
    fn act(&mut self, obs: &Observation, t: &GroundTruth) -> Action {
        self.0.explore(obs, t)
    }
}

/// Where the exploration stage of an episode starts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum ExplorationStart {
    /// A seeded random state of the room (an ablation): the navigation start is usually
    /// off the explored route.
    Random,
    /// The episode's own start, the protocol: the agent, placed in an unseen room,
    /// explores from where it stands, then is given the target and navigates from there
    /// again; this puts the start on the graph.
    #[default]
    EpisodeStart,
}

impl ExplorationStart {
    /// The state the exploration of an episode starting at `start` begins at.
    pub fn state(self, scene: &NavScene, start: StateId, seed: u64) -> StateId {
        match self {
            ExplorationStart::Random => exploration_starts(scene, 1, seed)[0],
            ExplorationStart::EpisodeStart => start,
        }
    }

    /// Where the exploration starts, in words (for messages).
    pub fn describe(self) -> &'static str {
        match self {
            ExplorationStart::Random => "a seeded random state",
            ExplorationStart::EpisodeStart => "the episode's start",
        }
    }
}

/// Seeded exploration starts: `per_scene` random states at horizon 0 in a scene.
pub fn exploration_starts(scene: &NavScene, per_scene: usize, seed: u64) -> Vec<StateId> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ (scene.id.seed_key() << 24));
    let level: Vec<u32> = (0..scene.graph.len() as u32)
        .filter(|&s| scene.graph.key(s).horizon == 0)
        .collect();
    (0..per_scene)
        .map(|_| level[rng.random_range(0..level.len())])
        .collect()
}

/// What one exploration run did, with the true states (the runner's record: for
/// figures, pictures and diagnostics).
#[derive(Debug, Clone, PartialEq)]
pub struct ExplorationRecord {
    /// Visited states, the start first, one per step after it (the memory graph's nodes).
    pub states: Vec<StateId>,
    /// The action taken at each step, one per step of the budget (Done included if chosen).
    pub actions: Vec<Action>,
    /// Distinct objects seen (with the scene's visibility map).
    pub objects_found: usize,
    /// The number of objects in the room (N_obj of Eq. 1).
    pub objects_total: usize,
    /// Distinct grid positions among the visited states (headings and horizons merged).
    pub positions_visited: usize,
    /// The summed exploration reward of Eq. 1, the start's view included (its negative step
    /// reward dropped).
    pub total_reward: f32,
}

impl ExplorationRecord {
    /// The fraction of the room's objects seen.
    pub fn fraction_found(&self) -> f64 {
        if self.objects_total == 0 {
            0.0
        } else {
            self.objects_found as f64 / self.objects_total as f64
        }
    }
}

/// What the explorer itself observed in one run: all a robot could record, nothing of
/// the simulator. `views[i]` was seen at step i (the start first), `actions[i]` was taken
/// there and `success[i]` says whether it succeeded.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Experience {
    /// The view at each step, the start first: one more than there are actions.
    pub views: Vec<View>,
    /// The action taken after each view (`actions[i]` after `views[i]`).
    pub actions: Vec<Action>,
    /// Whether each action succeeded (a blocked move or a Done reads false).
    pub success: Vec<bool>,
}

/// Run an explorer for `steps` steps from `start` with the exploration reward of Eq. 1;
/// `sensor` renders its views.
pub fn run_exploration(
    explorer: &mut (impl ExplorationPlayer + ?Sized),
    scene: &NavScene,
    sensor: &dyn Sensor,
    start: StateId,
    steps: usize,
    seed: u64,
) -> Result<(ExplorationRecord, Experience), AgentError> {
    let spec = ExplorationSpec {
        scene,
        start,
        seed,
        motion_noise: 0.0,
    };
    run_exploration_of(explorer, &spec, sensor, steps)
}

/// [`run_exploration`] of `spec`, with its actuation noise.
pub fn run_exploration_of(
    explorer: &mut (impl ExplorationPlayer + ?Sized),
    spec: &ExplorationSpec,
    sensor: &dyn Sensor,
    steps: usize,
) -> Result<(ExplorationRecord, Experience), AgentError> {
    let (scene, start, seed) = (spec.scene, spec.start, spec.seed);
    sensor.check(&scene.name)?;
    explorer.begin(seed, &GroundTruth::new(scene, start))?;
    let mut run = ExplorationRun::new(spec, sensor, steps);
    for _ in 0..steps {
        let a = explorer.act(&run.observation(), &run.truth());
        run.step(a, sensor);
    }
    Ok(run.finish())
}

/// One exploration in progress: the runner's record and the explorer's experience.
struct ExplorationRun<'a> {
    scene: &'a NavScene,
    reward: ExplorationReward,
    total: f32,
    states: Vec<StateId>,
    exp: Experience,
    /// The current view.
    view: View,
    ok: bool,
    /// Actuation noise and the episode's seed ([`crate::slips`]).
    noise: (f32, u64),
}

impl<'a> ExplorationRun<'a> {
    fn new(spec: &ExplorationSpec<'a>, sensor: &dyn Sensor, steps: usize) -> Self {
        let (scene, start) = (spec.scene, spec.start);
        let mut reward = ExplorationReward::new(scene);
        let total = reward.observe(scene, start).max(0.0);
        let mut view = View::default();
        sensor.observe(Viewpoint::of(scene, start), &mut view);
        ExplorationRun {
            scene,
            reward,
            total,
            states: vec![start],
            exp: Experience {
                views: Vec::with_capacity(steps + 1),
                actions: Vec::with_capacity(steps),
                success: Vec::with_capacity(steps),
            },
            view,
            ok: true,
            noise: (spec.motion_noise, spec.seed),
        }
    }

    fn state(&self) -> StateId {
        *self.states.last().expect("the start at least")
    }

    fn observation(&self) -> Observation<'_> {
        Observation {
            view: &self.view,
            step: self.exp.actions.len(),
            last_action_success: self.ok,
        }
    }

    fn truth(&self) -> GroundTruth<'a> {
        GroundTruth::new(self.scene, self.state())
    }

    /// Take action `a` (a Done, or a blocked move, reads as failed) and look again.
    fn step(&mut self, a: Action, sensor: &dyn Sensor) {
        self.exp.views.push(std::mem::take(&mut self.view));
        let from = self.state();
        let mut st = self.scene.graph.step(from, a);
        let (p, seed) = self.noise;
        if a == Action::MoveAhead
            && st.state != from
            && crate::slips(p, seed, crate::EXPLORATION_SALT, self.exp.actions.len())
        {
            // The wheels slipped: it reports success and has not moved.
            st.state = from;
        }
        self.ok = st.success && a != Action::Done;
        self.total += self.reward.observe(self.scene, st.state);
        self.states.push(st.state);
        self.exp.actions.push(a);
        self.exp.success.push(self.ok);
        sensor.observe(Viewpoint::of(self.scene, st.state), &mut self.view);
    }

    fn finish(mut self) -> (ExplorationRecord, Experience) {
        self.exp.views.push(self.view);
        let mut positions: Vec<_> = self
            .states
            .iter()
            .map(|&x| self.scene.graph.key(x).pos)
            .collect();
        positions.sort();
        positions.dedup();
        let rec = ExplorationRecord {
            actions: self.exp.actions.clone(),
            states: self.states,
            objects_found: self.reward.found(),
            objects_total: self.scene.objects.len(),
            positions_visited: positions.len(),
            total_reward: self.total,
        };
        (rec, self.exp)
    }
}

/// Explorers that act in many explorations at once (one batched forward per step), each
/// exploration in its `slot` with its own state and random stream seeded by its seed.
/// Observations only, as [`Explorer`].
pub trait BatchExplorer {
    /// Name for logs and tables.
    fn name(&self) -> &str;
    /// An exploration seeded by `seed` begins in `slot`.
    fn begin(&mut self, slot: usize, seed: u64) -> Result<(), AgentError>;
    /// The actions of the explorations in `slots`, `obs[i]` being the observation of
    /// `slots[i]`.
    fn act(&mut self, slots: &[usize], obs: &[Observation]) -> Vec<Action>;
}

/// One exploration to play: the room, the start and the explorer's seed.
#[derive(Clone, Copy)]
pub struct ExplorationSpec<'a> {
    /// The room.
    pub scene: &'a NavScene,
    /// Where the exploration starts.
    pub start: StateId,
    /// The explorer's seed.
    pub seed: u64,
    /// Actuation noise ([`crate::EpisodeSpec::motion_noise`]).
    pub motion_noise: f32,
}

/// [`run_exploration`] of each of `runs`, `width` of them in lock-step (all take the same
/// `steps`), one [`BatchExplorer::act`] per step for a whole group; in the order of
/// `runs`.
pub fn run_explorations_lockstep(
    explorer: &mut dyn BatchExplorer,
    runs: &[ExplorationSpec],
    sensor: &dyn Sensor,
    steps: usize,
    width: usize,
) -> Result<Vec<(ExplorationRecord, Experience)>, AgentError> {
    let mut out = Vec::with_capacity(runs.len());
    for group in runs.chunks(width.max(1)) {
        let mut live = Vec::with_capacity(group.len());
        for (k, r) in group.iter().enumerate() {
            sensor.check(&r.scene.name)?;
            explorer.begin(k, r.seed)?;
            live.push(ExplorationRun::new(r, sensor, steps));
        }
        let slots: Vec<usize> = (0..group.len()).collect();
        for _ in 0..steps {
            let obs: Vec<Observation> = live.iter().map(ExplorationRun::observation).collect();
            let actions = explorer.act(&slots, &obs);
            drop(obs);
            for (run, a) in live.iter_mut().zip(actions) {
                run.step(a, sensor);
            }
        }
        out.extend(live.into_iter().map(ExplorationRun::finish));
    }
    Ok(out)
}

/// Uniformly random moving actions.
#[derive(Debug, Clone)]
pub struct RandomExplorer {
    rng: ChaCha8Rng,
}

impl Default for RandomExplorer {
    fn default() -> Self {
        RandomExplorer {
            rng: ChaCha8Rng::seed_from_u64(0),
        }
    }
}

impl Explorer for RandomExplorer {
    fn name(&self) -> &str {
        "random"
    }
    fn begin(&mut self, seed: u64) -> Result<(), AgentError> {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        Ok(())
    }
    fn act(&mut self, _obs: &Observation) -> Action {
        Action::MOVES[self.rng.random_range(0..Action::MOVES.len())]
    }
}

/// A classical frontier explorer with the true map (privileged: an upper reference, not
/// a fair competitor). It keeps the set of objects already seen and walks a shortest
/// path to the nearest state that would show an unseen object; when none is left it
/// heads for the nearest unvisited position.
#[derive(Debug, Clone, Default)]
pub struct FrontierExplorer {
    seen: Vec<bool>,
    visited_pos: std::collections::HashSet<navmem_sim::GridPos>,
    plan: VecDeque<Action>,
}

impl FrontierExplorer {
    fn observe(&mut self, scene: &NavScene, s: StateId) {
        for &o in scene.visibility.visible(s) {
            self.seen[o as usize] = true;
        }
        self.visited_pos.insert(scene.graph.key(s).pos);
    }

    /// BFS from `s` to the nearest state satisfying `goal`; the actions to get there.
    fn plan_to(
        scene: &NavScene,
        s: StateId,
        goal: impl Fn(StateId) -> bool,
    ) -> Option<VecDeque<Action>> {
        let n = scene.graph.len();
        let mut prev: Vec<Option<(StateId, Action)>> = vec![None; n];
        let mut seen = vec![false; n];
        let mut q = VecDeque::from([s]);
        seen[s as usize] = true;
        while let Some(u) = q.pop_front() {
            if u != s && goal(u) {
                let mut path = VecDeque::new();
                let mut cur = u;
                while let Some((p, a)) = prev[cur as usize] {
                    path.push_front(a);
                    cur = p;
                }
                return Some(path);
            }
            for (a, v) in scene.graph.successors(u) {
                if !seen[v as usize] {
                    seen[v as usize] = true;
                    prev[v as usize] = Some((u, a));
                    q.push_back(v);
                }
            }
        }
        None
    }
}

impl PrivilegedExplorer for FrontierExplorer {
    fn name(&self) -> &str {
        "frontier"
    }
    fn begin(&mut self, _seed: u64, truth: &GroundTruth) -> Result<(), AgentError> {
        self.seen = vec![false; truth.scene().objects.len()];
        self.visited_pos.clear();
        self.plan.clear();
        self.observe(truth.scene(), truth.state());
        Ok(())
    }
    fn act(&mut self, _obs: &Observation, truth: &GroundTruth) -> Action {
        let (scene, s) = (truth.scene(), truth.state());
        self.observe(scene, s);
        if self.plan.is_empty() {
            let seen = &self.seen;
            let reveals = |u: StateId| {
                scene
                    .visibility
                    .visible(u)
                    .iter()
                    .any(|&o| !seen[o as usize])
            };
            self.plan = Self::plan_to(scene, s, reveals)
                .or_else(|| {
                    Self::plan_to(scene, s, |u| {
                        !self.visited_pos.contains(&scene.graph.key(u).pos)
                    })
                })
                .unwrap_or_else(|| VecDeque::from([Action::RotateRight]));
        }
        self.plan.pop_front().unwrap_or(Action::RotateRight)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Blind;
    use navmem_sim::{generate, SceneId, VisibilityConfig};

    fn scene() -> NavScene {
        NavScene::from_layout(
            &generate(SceneId::new(327).unwrap()),
            &VisibilityConfig::default(),
        )
    }

    #[test]
    fn a_run_respects_the_step_budget_and_counts_objects_once() {
        let s = scene();
        let (rec, exp) =
            run_exploration(&mut RandomExplorer::default(), &s, &Blind, 0, 50, 3).unwrap();
        assert_eq!(exp.views.len(), 51);
        assert_eq!(exp.success.len(), 50);
        assert_eq!(rec.actions.len(), 50);
        assert_eq!(rec.states.len(), 51);
        let mut seen: Vec<u32> = rec
            .states
            .iter()
            .flat_map(|&x| s.visibility.visible(x).to_vec())
            .collect();
        seen.sort();
        seen.dedup();
        assert_eq!(rec.objects_found, seen.len());
        assert_eq!(rec.objects_total, s.objects.len());
        assert!(rec.actions.iter().all(|&a| a != Action::Done));
    }

    #[test]
    fn the_privileged_frontier_explorer_beats_random() {
        let s = scene();
        let mut f = 0.0;
        let mut r = 0.0;
        for seed in 0..5u64 {
            let start = (seed as u32 * 131) % s.graph.len() as u32;
            let mut frontier = Privileged(FrontierExplorer::default());
            f += run_exploration(&mut frontier, &s, &Blind, start, EXPLORATION_STEPS, seed)
                .unwrap()
                .0
                .fraction_found();
            let mut random = RandomExplorer::default();
            r += run_exploration(&mut random, &s, &Blind, start, EXPLORATION_STEPS, seed)
                .unwrap()
                .0
                .fraction_found();
        }
        assert!(f > r + 0.5, "frontier {f} vs random {r} (sums over 5 runs)");
    }
}
