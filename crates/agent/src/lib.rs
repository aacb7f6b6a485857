//! # navmem-agent
//!
//! Navigation agents and the episode runner. An [`Agent`] sees an [`Observation`] each
//! step and answers an [`Action`]; [`run_episode`] plays one episode on a
//! [`NavScene`] with the SAVN rules (any Done ends it, success = target visible at Done,
//! the step limit is a failure) and records the path.
//!
//! ```
//! use navmem_agent::{run_episode, EpisodeSpec, OracleAgent};
//! use navmem_sim::{generate, NavScene, SceneId, VisibilityConfig};
//!
//! let scene = NavScene::from_layout(&generate(SceneId::new(426).unwrap()), &VisibilityConfig::default());
//! let spec = EpisodeSpec { scene: &scene, start: 0, target: "Sink", max_steps: 100, seed: 1 };
//! let rec = run_episode(&mut OracleAgent::default(), &spec);
//! assert!(rec.success);
//! ```

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub mod explore;
pub use explore::{
    run_exploration, ExplorationRecord, Explorer, FrontierExplorer, RandomExplorer,
    EXPLORATION_STEPS,
};

use navmem_sim::task::NavigationReward;
use navmem_sim::{Action, NavScene, StateId};

/// What an agent is told when an episode begins.
pub struct EpisodeContext<'a> {
    pub scene: &'a NavScene,
    pub target: &'a str,
    pub start: StateId,
    /// Seed for the agent's own randomness in this episode.
    pub seed: u64,
}

/// What an agent sees at each step. `state` is privileged (only the oracle and
/// feature-cache look-ups may use it); learned agents read their inputs through it.
pub struct Observation<'a> {
    pub scene: &'a NavScene,
    pub state: StateId,
    pub step: usize,
    pub last_action_success: bool,
}

pub trait Agent {
    fn name(&self) -> &str;
    fn begin(&mut self, ctx: &EpisodeContext);
    fn act(&mut self, obs: &Observation) -> Action;
}

/// Uniformly random actions, Done included (the usual lower bound).
#[derive(Debug, Clone)]
pub struct RandomAgent {
    rng: ChaCha8Rng,
}

impl Default for RandomAgent {
    fn default() -> Self {
        RandomAgent {
            rng: ChaCha8Rng::seed_from_u64(0),
        }
    }
}

impl Agent for RandomAgent {
    fn name(&self) -> &str {
        "random"
    }
    fn begin(&mut self, ctx: &EpisodeContext) {
        self.rng = ChaCha8Rng::seed_from_u64(ctx.seed);
    }
    fn act(&mut self, _obs: &Observation) -> Action {
        Action::ALL[self.rng.random_range(0..Action::COUNT)]
    }
}

/// Follows a shortest path to the nearest state that sees the target, then says Done.
#[derive(Debug, Clone, Default)]
pub struct OracleAgent {
    dist: Vec<u32>,
}

impl Agent for OracleAgent {
    fn name(&self) -> &str {
        "oracle"
    }
    fn begin(&mut self, ctx: &EpisodeContext) {
        self.dist = ctx.scene.distances_to_category(ctx.target);
    }
    fn act(&mut self, obs: &Observation) -> Action {
        let d = self.dist[obs.state as usize];
        if d == 0 || d == u32::MAX {
            return Action::Done;
        }
        obs.scene
            .graph
            .successors(obs.state)
            .find(|&(_, t)| self.dist[t as usize] + 1 == d)
            .map(|(a, _)| a)
            .expect("a finite distance has a decreasing successor")
    }
}

/// One episode to play.
pub struct EpisodeSpec<'a> {
    pub scene: &'a NavScene,
    pub start: StateId,
    pub target: &'a str,
    pub max_steps: usize,
    pub seed: u64,
}

/// What happened in an episode.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeRecord {
    /// Visited states, the start first; one entry per action after it.
    pub states: Vec<StateId>,
    pub actions: Vec<Action>,
    /// Whether each action succeeded (failed moves leave the state unchanged).
    pub action_success: Vec<bool>,
    pub success: bool,
    pub total_reward: f32,
}

impl EpisodeRecord {
    /// P of SPL: every action taken, failed moves and Done included.
    pub fn path_length(&self) -> usize {
        self.actions.len()
    }
}

/// Play one episode with the navigation reward.
pub fn run_episode(agent: &mut dyn Agent, spec: &EpisodeSpec) -> EpisodeRecord {
    let reward = NavigationReward::default();
    agent.begin(&EpisodeContext {
        scene: spec.scene,
        target: spec.target,
        start: spec.start,
        seed: spec.seed,
    });
    let mut s = spec.start;
    let mut rec = EpisodeRecord {
        states: vec![s],
        actions: Vec::new(),
        action_success: Vec::new(),
        success: false,
        total_reward: 0.0,
    };
    let mut last_ok = true;
    for step in 0..spec.max_steps {
        let a = agent.act(&Observation {
            scene: spec.scene,
            state: s,
            step,
            last_action_success: last_ok,
        });
        let out = reward.evaluate(spec.scene, s, a, spec.target);
        let st = spec.scene.graph.step(s, a);
        rec.actions.push(a);
        rec.action_success.push(st.success);
        rec.total_reward += out.reward;
        s = st.state;
        rec.states.push(s);
        last_ok = st.success;
        if out.done {
            rec.success = out.success;
            break;
        }
    }
    rec
}

#[cfg(test)]
mod tests {
    use super::*;
    use navmem_sim::scene::SceneObject;
    use navmem_sim::{GridPos, SceneId, StateGraph, StateKey, VisibilityMap};

    /// A corridor of 6 cells; the only object is seen from the east end looking east.
    fn corridor() -> NavScene {
        let cells: Vec<GridPos> = (0..6).map(|i| GridPos::new(i, 0)).collect();
        let graph = StateGraph::from_positions(&cells);
        let goal = graph.id(&StateKey::new(GridPos::new(5, 0), 90, 0)).unwrap();
        let per_state = (0..graph.len() as u32)
            .map(|s| if s == goal { vec![0] } else { vec![] })
            .collect();
        NavScene {
            id: SceneId::new(1).unwrap(),
            name: "corridor".into(),
            graph,
            objects: vec![SceneObject {
                object_id: "Fridge|+01.25|+00.90|+00.00".into(),
                category: "Fridge".into(),
            }],
            visibility: VisibilityMap::from_per_state(per_state),
        }
    }

    #[test]
    fn oracle_walks_the_shortest_path_and_succeeds() {
        let scene = corridor();
        let start = scene
            .graph
            .id(&StateKey::new(GridPos::new(0, 0), 0, 0))
            .unwrap();
        let spec = EpisodeSpec {
            scene: &scene,
            start,
            target: "Fridge",
            max_steps: 100,
            seed: 0,
        };
        let rec = run_episode(&mut OracleAgent::default(), &spec);
        assert!(rec.success);
        // Two right turns, five moves, Done.
        assert_eq!(rec.path_length(), 8);
        assert!((rec.total_reward - (5.0 - 0.07)).abs() < 1e-5);
    }

    #[test]
    fn step_limit_ends_an_episode_as_a_failure() {
        let scene = corridor();
        struct Spinner;
        impl Agent for Spinner {
            fn name(&self) -> &str {
                "spinner"
            }
            fn begin(&mut self, _: &EpisodeContext) {}
            fn act(&mut self, _: &Observation) -> Action {
                Action::RotateLeft
            }
        }
        let spec = EpisodeSpec {
            scene: &scene,
            start: 0,
            target: "Fridge",
            max_steps: 30,
            seed: 0,
        };
        let rec = run_episode(&mut Spinner, &spec);
        assert!(!rec.success);
        assert_eq!(rec.path_length(), 30);
    }

    #[test]
    fn random_agent_is_deterministic_per_seed() {
        let scene = corridor();
        let spec = EpisodeSpec {
            scene: &scene,
            start: 3,
            target: "Fridge",
            max_steps: 50,
            seed: 7,
        };
        let a = run_episode(&mut RandomAgent::default(), &spec);
        let b = run_episode(&mut RandomAgent::default(), &spec);
        assert_eq!(a, b);
    }
}
