//! The observation boundary end to end, with the shipped weights: a learned agent played
//! by the runner (which holds the simulator's truth) acts exactly as when a driver that
//! has no truth at all steps it on observations alone; a learned agent cannot be built
//! with a setting that reads the truth; every privileged run is labelled as such; and
//! settings the pose-aware agent cannot honour are refused by name.

use std::path::PathBuf;

use navmem::agents::{make_agent, played_name, privileged_labels};
use navmem::settings::{ExplorationStart, Relocalization, TargetChoice};
use navmem::{AgentKind, EpisodeRecord, NavScene, Sensor, Settings, Split};
use navmem_agent::{Action, EpisodeContext, Experience, Observation, View, Viewpoint};

fn settings() -> Settings {
    let home = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut s = Settings::from_home(home).unwrap();
    // The test run's shared feature cache (tools/test.sh), else one of this test's own.
    s.cache_dir = std::env::var_os("NAVMEM_TEST_CACHE")
        .map(PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join("navmem-boundary-test-cache"));
    s
}

/// What a driver without the truth records: the actions, whether each succeeded, and the
/// exploration's actions. It sees the room only through `sensor` at the camera's place;
/// moving the camera is the world's business (the state graph), as for a robot.
fn drive(
    agent: &mut dyn navmem::Agent,
    scene: &NavScene,
    sensor: &dyn Sensor,
    start: u32,
    target: &str,
    max_steps: usize,
    seed: u64,
) -> (Vec<Action>, Vec<Action>, Vec<bool>) {
    let look = |s: u32| {
        let mut v = View::default();
        sensor.observe(
            Viewpoint {
                room: &scene.name,
                state: s,
            },
            &mut v,
        );
        v
    };
    let mut experience = None;
    if agent.exploration_steps() > 0 {
        agent.begin_exploration(seed).unwrap();
        let (mut s, mut ok) = (start, true);
        let mut exp = Experience::default();
        for step in 0..agent.exploration_steps() {
            let view = look(s);
            let a = agent.explore(&Observation {
                view: &view,
                step,
                last_action_success: ok,
            });
            let st = scene.graph.step(s, a);
            ok = st.success && a != Action::Done;
            exp.views.push(view);
            exp.actions.push(a);
            exp.success.push(ok);
            s = st.state;
        }
        exp.views.push(look(s));
        experience = Some(exp);
    }
    agent
        .begin(&EpisodeContext {
            target,
            seed,
            experience: experience.as_ref(),
        })
        .unwrap();
    let (mut s, mut actions, mut success) = (start, Vec::new(), Vec::<bool>::new());
    for step in 0..max_steps {
        let view = look(s);
        let a = agent.act(&Observation {
            view: &view,
            step,
            last_action_success: success.last().copied().unwrap_or(true),
        });
        let st = scene.graph.step(s, a);
        actions.push(a);
        success.push(st.success);
        s = st.state;
        if a == Action::Done {
            break;
        }
    }
    let explored = experience.map(|e| e.actions).unwrap_or_default();
    (actions, explored, success)
}

#[test]
fn learned_agents_act_the_same_with_and_without_a_ground_truth_at_hand() {
    let settings = settings();
    let set = navmem::load_episodes(&settings, Split::Test, None).unwrap();
    let episodes: Vec<_> = set
        .episodes
        .iter()
        .filter(|e| e.scene == "FloorPlan426")
        .take(3)
        .cloned()
        .collect();
    let room = navmem::World::builtin().nav_scene("FloorPlan426".parse().unwrap());
    let id: navmem::SceneId = "FloorPlan426".parse().unwrap();
    let bank = navmem::agents::feature_bank(&settings, &[id], false).unwrap();
    for kind in [AgentKind::PoseMemory, AgentKind::Memory, AgentKind::Control] {
        for ep in &episodes {
            let seed = 7 + ep.id as u64;
            // Played by the runner, which holds the truth and hands the agent observations.
            let (rec, _): (EpisodeRecord, _) = navmem::play(&settings, &room, ep, kind, seed)
                .unwrap_or_else(|e| panic!("{}: {e:#}", kind.name()));
            // Stepped by a driver that never has a ground truth (none can be made here).
            let mut agent = make_agent(&settings, kind, Some(&bank), None, false).unwrap();
            let plain = agent
                .plain_agent()
                .expect("a learned agent sees observations only");
            let start = room.state_id(&ep.start).unwrap();
            let limit = navmem_task::eval_step_limit(ep.room_type);
            let (actions, explored, success) =
                drive(plain, &room, &bank, start, &ep.target, limit, seed);
            let what = format!("{} on episode {}", kind.name(), ep.id);
            assert_eq!(rec.actions, actions, "{what}: actions");
            assert_eq!(rec.action_success, success, "{what}: successes");
            let runner_explored = rec.exploration.map(|x| x.actions).unwrap_or_default();
            assert_eq!(runner_explored, explored, "{what}: exploration");
            assert_eq!(
                explored.len(),
                if kind == AgentKind::Control { 0 } else { 200 },
                "{what}"
            );
        }
    }
}

#[test]
fn a_learned_agent_cannot_be_built_with_the_truth_and_diagnostics_say_they_are_privileged() {
    let id: navmem::SceneId = "FloorPlan426".parse().unwrap();
    let mut oracle_target = settings();
    oracle_target.memory.target_node = TargetChoice::Oracle;
    let bank = navmem::agents::feature_bank(&oracle_target, &[id], false).unwrap();
    for kind in [AgentKind::PoseMemory, AgentKind::Memory, AgentKind::Planner] {
        let mut agent = make_agent(&oracle_target, kind, Some(&bank), None, false).unwrap();
        assert!(agent.is_privileged(), "{}", kind.name());
        assert!(
            agent.plain_agent().is_none(),
            "{}: not an Agent",
            kind.name()
        );
        assert_eq!(
            privileged_labels(&oracle_target.memory, kind),
            ["oracle target"]
        );
        assert_eq!(
            played_name(&oracle_target.memory, kind),
            format!("{} [oracle target]", kind.name())
        );
    }
    // The agents without a memory are not changed by the memory's settings.
    for kind in [AgentKind::Baseline, AgentKind::Control, AgentKind::Random] {
        assert!(privileged_labels(&oracle_target.memory, kind).is_empty());
        assert_eq!(played_name(&oracle_target.memory, kind), kind.name());
    }
    assert_eq!(
        played_name(&settings().memory, AgentKind::Oracle),
        "oracle [true map]"
    );
    // The plain memory agents refuse a stage whose tools read the truth.
    let tools = std::sync::Arc::new(
        navmem::agents::memory_tools(
            &oracle_target,
            &bank.scenes,
            navmem::memory::TargetScorer::So,
        )
        .unwrap(),
    );
    let explorer = navmem::agents::load_policy(&oracle_target, "explorer", None).unwrap();
    let stage = navmem::agents::memory_stage(explorer, tools);
    let err = navmem_mapnav::PlannerAgent::new(stage.clone())
        .err()
        .unwrap();
    assert!(err.to_string().contains("--target-node oracle"), "{err}");
    assert!(navmem_mapnav::PlannerAgent::diagnostic(stage).is_ok());

    // An evaluation's JSON says what it read; an honest one says it read nothing.
    let mut e = navmem::Evaluation::new(Split::Test, 1);
    e.sample = Some(2);
    let kinds = [AgentKind::PoseMemory];
    let diag = navmem::evaluate(&oracle_target, &kinds, &e).unwrap();
    let v = navmem::evaluate::summary_json(&diag, Split::Test, 0).unwrap();
    assert_eq!(v["agent"], "pose-memory [oracle target]", "{v}");
    assert_eq!(v["privileged"], serde_json::json!(["oracle target"]), "{v}");
    let honest = navmem::evaluate(&settings(), &kinds, &e).unwrap();
    let v = navmem::evaluate::summary_json(&honest, Split::Test, 0).unwrap();
    assert_eq!(v["agent"], "pose-memory", "{v}");
    assert_eq!(v["privileged"], serde_json::json!([]), "{v}");
}

#[test]
fn settings_the_pose_aware_agent_cannot_honour_are_refused_by_name() {
    let id: navmem::SceneId = "FloorPlan426".parse().unwrap();
    let mut random_start = settings();
    random_start.memory.explore_from = ExplorationStart::Random;
    let bank = navmem::agents::feature_bank(&random_start, &[id], false).unwrap();
    let err = make_agent(
        &random_start,
        AgentKind::PoseMemory,
        Some(&bank),
        None,
        false,
    )
    .err()
    .expect("refused");
    assert!(err.to_string().contains("--explore-from random"), "{err}");
    // The paper's agent honours it (the ablation).
    assert!(make_agent(&random_start, AgentKind::Memory, Some(&bank), None, false).is_ok());
    let mut reloc = settings();
    reloc.memory.relocalize = Relocalization::Oracle;
    let err = make_agent(&reloc, AgentKind::PoseMemory, Some(&bank), None, false)
        .err()
        .expect("refused");
    assert!(err.to_string().contains("--relocalize"), "{err}");
}
