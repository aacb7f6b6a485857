//! Tests of the runner: the rules of an episode, the exploration stage, lock-step play.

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
    let spec = EpisodeSpec::new(&scene, start, "Fridge", 100, 0);
    let rec = run_episode(&mut Privileged(OracleAgent::default()), &spec, &Blind).unwrap();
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
        fn begin(&mut self, _: &EpisodeContext) -> Result<(), AgentError> {
            Ok(())
        }
        fn act(&mut self, _: &Observation) -> Action {
            Action::RotateLeft
        }
    }
    let spec = EpisodeSpec::new(&scene, 0, "Fridge", 30, 0);
    let rec = run_episode(&mut Spinner, &spec, &Blind).unwrap();
    assert!(!rec.success);
    assert_eq!(rec.path_length(), 30);
    assert!(rec.exploration.is_none());
}

#[test]
fn random_agent_is_deterministic_per_seed() {
    let scene = corridor();
    let spec = EpisodeSpec::new(&scene, 3, "Fridge", 50, 7);
    let a = run_episode(&mut RandomAgent::default(), &spec, &Blind).unwrap();
    let b = run_episode(&mut RandomAgent::default(), &spec, &Blind).unwrap();
    assert_eq!(a, b);
}

/// Records what it is given: the views of its exploration and its navigation.
#[derive(Default)]
struct Recorder {
    explored: Vec<Vec<f32>>,
    experience_views: usize,
    seen: Vec<Vec<f32>>,
}
impl Agent for Recorder {
    fn name(&self) -> &str {
        "recorder"
    }
    fn exploration_steps(&self) -> usize {
        4
    }
    fn explore(&mut self, obs: &Observation) -> Action {
        self.explored.push(obs.view.features.clone());
        Action::MoveAhead
    }
    fn begin(&mut self, ctx: &EpisodeContext) -> Result<(), AgentError> {
        let exp = ctx
            .experience
            .expect("an exploring agent gets its experience");
        self.experience_views = exp.views.len();
        assert_eq!(exp.actions.len() + 1, exp.views.len());
        assert_eq!(exp.success.len(), exp.actions.len());
        Ok(())
    }
    fn act(&mut self, obs: &Observation) -> Action {
        self.seen.push(obs.view.features.clone());
        Action::Done
    }
}

/// A sensor whose view is the state id (to check which states were observed).
struct StateSensor;
impl Sensor for StateSensor {
    fn check(&self, _: &str) -> Result<(), AgentError> {
        Ok(())
    }
    fn observe(&self, at: Viewpoint, view: &mut View) {
        view.features = vec![at.state as f32];
    }
}

#[test]
fn an_exploring_agent_explores_then_navigates_from_the_episode_start() {
    let scene = corridor();
    let mut spec = EpisodeSpec::new(&scene, 5, "Fridge", 10, 2);
    spec.explore_from = ExplorationStart::EpisodeStart;
    let mut agent = Recorder::default();
    let rec = run_episode(&mut agent, &spec, &StateSensor).unwrap();
    let ex = rec.exploration.expect("explored");
    assert_eq!(ex.states.len(), 5);
    assert_eq!(ex.states[0], 5);
    assert_eq!(agent.explored.len(), 4);
    assert_eq!(agent.explored[0], vec![5.0]);
    assert_eq!(agent.experience_views, 5);
    // Navigation starts at the episode's start again, wherever the exploration ended.
    assert_eq!(agent.seen, vec![vec![5.0]]);
    assert_eq!(rec.states[0], 5);
}

/// Random agents in slots: each episode's actions from its own seeded stream.
#[derive(Default)]
struct RandomBatch(Vec<RandomAgent>);
impl BatchAgent for RandomBatch {
    fn name(&self) -> &str {
        "random batch"
    }
    fn begin(&mut self, slot: usize, ctx: &EpisodeContext) -> Result<(), AgentError> {
        if self.0.len() <= slot {
            self.0.resize_with(slot + 1, RandomAgent::default);
        }
        Agent::begin(&mut self.0[slot], ctx)
    }
    fn act(&mut self, slots: &[usize], obs: &[Observation]) -> Vec<Action> {
        slots
            .iter()
            .zip(obs)
            .map(|(&k, o)| Agent::act(&mut self.0[k], o))
            .collect()
    }
}

#[test]
fn lockstep_episodes_equal_the_episodes_played_one_by_one() {
    let scene = corridor();
    let specs: Vec<EpisodeSpec> = (0..23)
        .map(|i| {
            EpisodeSpec::new(
                &scene,
                (i % 20) as StateId,
                "Fridge",
                [0, 1, 7, 40][i % 4],
                i as u64,
            )
        })
        .collect();
    let alone: Vec<EpisodeRecord> = specs
        .iter()
        .map(|s| run_episode(&mut RandomAgent::default(), s, &Blind).unwrap())
        .collect();
    for width in [1, 4, 64] {
        let mut ended = Vec::new();
        let recs = run_lockstep(
            &mut RandomBatch::default(),
            &specs,
            &Blind,
            width,
            &mut |i| ended.push(i),
        )
        .unwrap();
        assert_eq!(recs, alone, "width {width}");
        ended.sort_unstable();
        assert_eq!(ended, (0..specs.len()).collect::<Vec<_>>());
    }
}

#[test]
fn a_sensor_that_cannot_see_the_scene_is_an_error_not_a_panic() {
    struct NoFeatures;
    impl Sensor for NoFeatures {
        fn check(&self, room: &str) -> Result<(), AgentError> {
            Err(AgentError::new(format!("no features for {room}")))
        }
        fn observe(&self, _: Viewpoint, _: &mut View) {
            unreachable!("checked first")
        }
    }
    let scene = corridor();
    let spec = EpisodeSpec::new(&scene, 0, "Fridge", 10, 0);
    let err = run_episode(&mut RandomAgent::default(), &spec, &NoFeatures).unwrap_err();
    assert_eq!(err.to_string(), "no features for corridor");
}
