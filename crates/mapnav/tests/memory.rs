//! The memory pipeline on a toy room: the graph pool, the hint maps of `MemoryEnv` against
//! a direct computation, A2C training with hints and its checkpoint, the memory agent's
//! determinism, and the SPTM-style planner's actions on a hand-made walk.

use std::sync::Arc;

use navmem_agent::{run_episode, EpisodeSpec};
use navmem_data::embeddings::TargetEmbeddings;
use navmem_data::features::SceneFeatures;
use navmem_envs::{EnvScene, FeatureEnv, SceneBank};
use navmem_mapnav::{planner_action, view_embedding, ExplorationMap, PlaceSimilarity};
use navmem_mapnav::{MemoryAgent, MemoryEnv, MemoryPool, MemoryStage, MemoryTools};
use navmem_memory::{hints, ShortcutRule, Similarity};
use navmem_nn::similarity::{ObjectNet, PlaceNet};
use navmem_nn::Device;
use navmem_rl::{
    A2cConfig, A2cTrainer, ActionChoice, Checkpoint, HintConfig, Policy, PolicyAgent, PolicyConfig,
    TrainEnv,
};
use navmem_sim::{Action, GridPos, NavScene, SceneId, SceneObject, StateGraph, VisibilityMap};
use rand::{Rng, SeedableRng};

const FEAT: usize = 8;

fn env_scene() -> EnvScene {
    let positions: Vec<GridPos> = (0..4)
        .flat_map(|x| (0..3).map(move |z| GridPos::new(x, z)))
        .collect();
    let graph = StateGraph::from_positions(&positions);
    let per_state: Vec<Vec<u32>> = graph
        .keys()
        .iter()
        .map(|k| {
            if k.horizon == 0 && k.rotation == 90 && k.pos.ix == 3 {
                vec![0]
            } else {
                vec![]
            }
        })
        .collect();
    let scene = NavScene {
        id: SceneId::new(1).unwrap(),
        name: "FloorPlan1".into(),
        graph,
        objects: vec![SceneObject {
            object_id: "Fridge|+03.00|+00.00|+00.00".into(),
            category: "Fridge".into(),
        }],
        visibility: VisibilityMap::from_per_state(per_state),
    };
    let f = random_features(&scene, "random", FEAT, 3);
    EnvScene::with_targets(scene, f, &["Fridge"]).unwrap()
}

/// Seeded random `channels x 1 x 1` features of every state of `scene`.
fn random_features(scene: &NavScene, encoder: &str, channels: usize, seed: u64) -> SceneFeatures {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let values: Vec<f32> = (0..scene.graph.len() * channels)
        .map(|_| rng.random())
        .collect();
    SceneFeatures::from_f32(
        encoder,
        &scene.name,
        &[channels, 1, 1],
        scene.graph.keys(),
        &values,
    )
    .unwrap()
}

/// The state at (0, 0) facing +x (rotation 90), level: the walks below start there.
fn corner_east(g: &StateGraph) -> u32 {
    (0..g.len() as u32)
        .find(|&s| {
            g.key(s).horizon == 0 && g.key(s).rotation == 90 && g.key(s).pos == GridPos::new(0, 0)
        })
        .unwrap()
}

/// The four states from `corner_east` along +x (the last one sees the Fridge).
fn east_walk(g: &StateGraph) -> [u32; 4] {
    let s0 = corner_east(g);
    let s1 = g.step(s0, Action::MoveAhead).state;
    let s2 = g.step(s1, Action::MoveAhead).state;
    [s0, s1, s2, g.step(s2, Action::MoveAhead).state]
}

fn embeddings() -> TargetEmbeddings {
    TargetEmbeddings::from_table([("Fridge".to_string(), vec![1.0, -1.0, 0.5])].into())
}

fn policy(target: bool, hints: usize) -> PolicyConfig {
    PolicyConfig {
        feature_shape: [FEAT, 1, 1],
        embed_dim: if target { 3 } else { 0 },
        image_channels: 8,
        target_channels: if target { 4 } else { 0 },
        action_channels: 4,
        fused_channels: 8,
        hidden: 16,
        dropout: 0.0,
        hints: (hints > 0).then_some(HintConfig {
            count: hints,
            shared: true,
        }),
    }
}

fn tools(steps: usize) -> MemoryTools {
    let dev = Device::flex();
    MemoryTools {
        sf: PlaceSimilarity::new(PlaceNet::init(FEAT, &dev)),
        so: ObjectNet::init(FEAT, 3, navmem_nn::similarity::OBJECT_HIDDEN, &dev),
        scorer: Default::default(),
        rule: ShortcutRule::default(),
        steps,
        reloc: Default::default(),
        target: Default::default(),
        explore_from: Default::default(),
        exploration: Default::default(),
    }
}

fn explorer(bank: &SceneBank) -> PolicyAgent {
    let p = Policy::init(&policy(false, 0), 4, &Device::flex());
    let _ = bank;
    PolicyAgent::new("explorer", p, None, ActionChoice::Sample)
}

fn setup(
    steps: usize,
) -> (
    Arc<Vec<EnvScene>>,
    SceneBank,
    Arc<MemoryTools>,
    Arc<MemoryPool>,
) {
    let scenes = Arc::new(vec![env_scene()]);
    let bank = SceneBank::new(scenes.clone());
    let tools = Arc::new(tools(steps));
    let pool = Arc::new(
        MemoryPool::build(&scenes, &explorer(&bank), &tools, &embeddings(), 3, 7, None).unwrap(),
    );
    (scenes, bank, tools, pool)
}

#[test]
fn pool_holds_the_explorations_and_hint_maps_are_the_next_nodes_features() {
    let (scenes, _, tools, pool) = setup(20);
    assert_eq!(pool.maps.len(), 1);
    assert_eq!(pool.maps[0].len(), 3);
    for pm in &pool.maps[0] {
        assert_eq!(
            pm.map.nodes.len(),
            21,
            "start + one node per exploration step"
        );
        assert_eq!(pm.map.actions.len(), 20);
        assert_eq!(pm.routes.len(), 1, "one route table per target");
    }
    let nav = FeatureEnv::new(scenes.clone(), embeddings(), 4, 11).unwrap();
    let mut env = MemoryEnv::new(nav, pool.clone(), tools.clone(), 3, 11).unwrap();
    assert_eq!(env.num_hints(), 3);
    for _ in 0..15 {
        let mut out = vec![Vec::new(); 3];
        env.observe_hints(&mut out);
        for o in &out {
            assert_eq!(o.len(), 4 * FEAT, "B x H x W rows of C channels");
        }
        for i in 0..4 {
            // Direct computation: relocalise with S_f, then the reverse-Dijkstra next hop.
            let ((scene, target, state), m) = env.slot(i);
            let pm = &pool.maps[scene][m];
            let es = &scenes[scene];
            let q = view_embedding(es, &tools.sf, state);
            let hs = hints(&pm.map.graph, &pm.routes[target], &tools.sf, &q, 3);
            for (k, h) in hs.iter().enumerate() {
                let mut want = Vec::new();
                es.features_hwc(pm.map.nodes[h.next], &mut want);
                assert_eq!(&out[k][i * FEAT..(i + 1) * FEAT], &want[..]);
            }
        }
        let actions: Vec<usize> = (0..4).map(|i| i % 5).collect();
        env.step(&actions, &[1.0 / 6.0; 24]);
    }
}

#[test]
fn a2c_trains_a_memory_policy_and_its_checkpoint_keeps_the_hint_branch() {
    let (scenes, bank, tools, pool) = setup(12);
    let cfg = A2cConfig {
        num_envs: 4,
        unroll: 5,
        total_frames: 60,
        policy: policy(true, 3),
        ..Default::default()
    };
    let nav = FeatureEnv::new(scenes.clone(), embeddings(), 4, 1).unwrap();
    let env = MemoryEnv::new(nav, pool.clone(), tools.clone(), 3, 1).unwrap();
    let mut tr = A2cTrainer::new(cfg.clone(), env).unwrap();
    for _ in 0..3 {
        let st = tr.update().unwrap();
        assert!(st.loss.total.is_finite() && st.grad_norm.is_finite());
    }
    // A policy without hints is refused by an environment that gives them.
    let nav = FeatureEnv::new(scenes.clone(), embeddings(), 4, 1).unwrap();
    let env = MemoryEnv::new(nav, pool.clone(), tools.clone(), 3, 1).unwrap();
    let bad = A2cConfig {
        policy: policy(true, 0),
        ..cfg
    };
    assert!(A2cTrainer::new(bad, env).is_err());

    let dir = std::env::temp_dir().join(format!("navmem-memory-ck-{}", std::process::id()));
    let path = dir.join("m.safetensors");
    tr.checkpoint().unwrap().save(&path).unwrap();
    let p = Checkpoint::load(&path).unwrap().inference_policy().unwrap();
    assert_eq!(p.config.num_hints(), 3);
    let _ = std::fs::remove_dir_all(&dir);

    // The whole pipeline as an agent: explore, build, navigate; same seed, same episode.
    let nav = PolicyAgent::new("memory", p, Some(embeddings()), ActionChoice::Sample);
    let stage = MemoryStage::new(explorer(&bank), tools.clone(), embeddings());
    let mut agent = MemoryAgent::new(nav, stage).unwrap();
    let scene = &scenes[0].scene;
    let spec = EpisodeSpec::new(scene, 0, "Fridge", 25, 5);
    let a = run_episode(&mut agent, &spec, &bank).unwrap();
    let memory = agent.memory().expect("explored");
    assert_eq!(memory.len(), 13);
    assert_eq!(a.exploration.as_ref().expect("explored").states.len(), 13);
    assert_eq!(
        agent.trace.len(),
        a.actions.len(),
        "one memory step per action"
    );
    let b = run_episode(&mut agent.clone(), &spec, &bank).unwrap();
    assert_eq!(a.actions, b.actions);

    // The agent's own memory equals the simulator-side map of the same walk: the same
    // graph over the views it saw, the same target node, each node's view its state's.
    let walk = a.exploration.unwrap();
    let map = ExplorationMap::from_walk(
        &scenes[0],
        walk.states.clone(),
        walk.actions.clone(),
        &tools.sf,
        &tools.rule,
    );
    let memory = agent.memory().unwrap();
    assert_eq!(memory.graph.edges(), map.graph.edges());
    assert_eq!(memory.action_success, map.moved());
    let word = embeddings().get("Fridge").unwrap().to_vec();
    assert_eq!(memory.target, map.target_node(&scenes[0], &tools.so, &word));
    for (i, &s) in walk.states.iter().enumerate() {
        let mut want = Vec::new();
        scenes[0].features_hwc(s, &mut want);
        assert_eq!(memory.node_features(i), &want[..]);
    }

    // A plain agent cannot be built with a diagnostic that reads the truth (a named
    // error); the diagnostic is a type of its own, played as privileged; and a diagnostic
    // without such a setting is refused too.
    let oracle = Arc::new(MemoryTools {
        sf: PlaceSimilarity::new(tools.sf.net.clone()),
        so: tools.so.clone(),
        reloc: navmem_mapnav::Relocalization::Oracle,
        ..self::tools(12)
    });
    let nav = PolicyAgent::new(
        "memory",
        tr.actor(),
        Some(embeddings()),
        ActionChoice::Sample,
    );
    let oracle_stage = MemoryStage::new(explorer(&bank), oracle, embeddings());
    let err = MemoryAgent::new(nav.clone(), oracle_stage.clone())
        .err()
        .expect("refused")
        .to_string();
    assert!(
        err.contains("--relocalize oracle") && err.contains("Privileged"),
        "{err}"
    );
    let plain_stage = MemoryStage::new(explorer(&bank), tools.clone(), embeddings());
    let err = MemoryAgent::diagnostic(nav.clone(), plain_stage)
        .err()
        .expect("refused")
        .to_string();
    assert!(err.contains("no setting"), "{err}");
    let diag = MemoryAgent::diagnostic(nav, oracle_stage).unwrap();
    let rec = run_episode(&mut navmem_agent::Privileged(diag), &spec, &bank).unwrap();
    assert_eq!(rec.exploration.unwrap().states.len(), 13);
}

#[test]
fn planner_replays_the_walk_forwards_and_inverts_it_backwards() {
    let es = env_scene();
    let g = &es.scene.graph;
    let s0 = corner_east(g);
    let s1 = g.step(s0, Action::MoveAhead).state;
    let s2 = g.step(s1, Action::RotateRight).state;
    let s3 = g.step(s2, Action::LookDown).state;
    assert!(s1 != s0 && s2 != s1 && s3 != s2);
    let tools = tools(3);
    // No shortcuts: routes follow the walk.
    let rule = ShortcutRule {
        threshold: 2.0,
        ..Default::default()
    };
    let map = ExplorationMap::from_walk(
        &es,
        vec![s0, s1, s2, s3],
        vec![Action::MoveAhead, Action::RotateRight, Action::LookDown],
        &tools.sf,
        &rule,
    );
    assert_eq!(map.graph.shortcut_count(), 0);
    let to_end = map.graph.routes_to(3);
    assert_eq!(
        planner_action(&map.actions, &map.moved(), &to_end, 0),
        Some(Action::MoveAhead)
    );
    assert_eq!(
        planner_action(&map.actions, &map.moved(), &to_end, 1),
        Some(Action::RotateRight)
    );
    assert_eq!(
        planner_action(&map.actions, &map.moved(), &to_end, 2),
        Some(Action::LookDown)
    );
    assert_eq!(
        planner_action(&map.actions, &map.moved(), &to_end, 3),
        None,
        "at the target: Done"
    );
    let to_start = map.graph.routes_to(0);
    assert_eq!(
        planner_action(&map.actions, &map.moved(), &to_start, 3),
        Some(Action::LookUp)
    );
    assert_eq!(
        planner_action(&map.actions, &map.moved(), &to_start, 2),
        Some(Action::RotateLeft)
    );
    // MoveAhead cannot be undone in one action: start turning round.
    assert_eq!(
        planner_action(&map.actions, &map.moved(), &to_start, 1),
        Some(Action::RotateRight)
    );
}

#[test]
fn a_hint_branch_added_to_a_baseline_changes_nothing_until_trained() {
    use navmem_rl::policy::tensor2;
    let dev = Device::flex();
    let base = Policy::init(&policy(true, 0), 9, &dev);
    let mem = base
        .with_hint_branch(HintConfig {
            count: 3,
            shared: true,
        })
        .unwrap();
    assert_eq!(mem.config.num_hints(), 3);
    assert!(mem
        .with_hint_branch(HintConfig {
            count: 3,
            shared: true
        })
        .is_err());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mut v = |n: usize| -> Vec<f32> { (0..n).map(|_| rng.random::<f32>()).collect() };
    let (n, hd) = (2, 16);
    let feats = v(n * FEAT);
    let target = v(n * 3);
    let prev = v(n * 6);
    let input = |hints: Vec<Vec<f32>>| navmem_rl::PolicyInput {
        features: tensor2(feats.clone(), [n, FEAT], &dev),
        hints: hints
            .into_iter()
            .map(|h| tensor2(h, [n, FEAT], &dev))
            .collect(),
        target: Some(tensor2(target.clone(), [n, 3], &dev)),
        prev_action: tensor2(prev.clone(), [n, 6], &dev),
        keep: None,
        masks: None,
    };
    let zeros = || burn::tensor::Tensor::<2>::zeros([n, hd], &dev);
    let a = base.forward(input(vec![]), zeros(), zeros());
    let b = mem.forward(
        input(vec![v(n * FEAT), v(n * FEAT), v(n * FEAT)]),
        zeros(),
        zeros(),
    );
    let (la, lb): (Vec<f32>, Vec<f32>) = (
        a.logits.into_data().try_to_vec::<f32>().unwrap(),
        b.logits.into_data().try_to_vec::<f32>().unwrap(),
    );
    for (x, y) in la.iter().zip(&lb) {
        assert!((x - y).abs() < 1e-5, "{x} vs {y}");
    }

    // Warm-started training on the autodiff device (the policy's tensors become leaves).
    let (scenes, _, tools, pool) = setup(12);
    let ad = Device::flex().autodiff();
    let warm = Policy::init(&policy(true, 0), 9, &ad)
        .with_hint_branch(HintConfig {
            count: 3,
            shared: true,
        })
        .unwrap();
    let cfg = A2cConfig {
        num_envs: 4,
        unroll: 5,
        ..Default::default()
    };
    let nav = FeatureEnv::new(scenes, embeddings(), 4, 1).unwrap();
    let env = MemoryEnv::new(nav, pool, tools, 3, 1).unwrap();
    let before = warm.named_tensors();
    let mut tr = A2cTrainer::warm_start(cfg, env, warm).unwrap();
    for _ in 0..3 {
        assert!(tr.update().unwrap().loss.total.is_finite());
    }
    assert_eq!(tr.state.frames, 60);
    // Every parameter trains, the hint branch included: its rows of the fusion conv start
    // at zero and must move (a detached fusion weight once froze them, and with them the
    // hint conv, for a whole training run); the hint conv follows from the second update.
    let after = tr.policy.named_tensors();
    for (k, t) in &before {
        let moved = t.data.iter().zip(&after[k].data).any(|(a, b)| a != b);
        assert!(moved, "{k} did not change in training");
    }
    let pw = &after["pointwise.weight"];
    let fc = pw.shape[1];
    let ic = 8; // policy(..)'s image channels
    let hint_rows = &pw.data[ic * fc..4 * ic * fc];
    assert!(
        hint_rows.iter().any(|v| v.abs() > 1e-7),
        "hint rows stayed zero"
    );
}

#[test]
fn oracle_relocalisation_returns_the_truly_nearest_nodes() {
    use navmem_mapnav::Relocalization;
    let es = env_scene();
    let g = &es.scene.graph;
    let [s0, s1, s2, s3] = east_walk(g);
    let tools = MemoryTools {
        reloc: Relocalization::Oracle,
        ..tools(3)
    };
    let map = ExplorationMap::from_walk(
        &es,
        vec![s0, s1, s2, s3],
        vec![Action::MoveAhead; 3],
        &tools.sf,
        &ShortcutRule::default(),
    );
    // A visited state: itself first, then its neighbours along the walk.
    let q = view_embedding(&es, &tools.sf, s2);
    let c = tools.relocalize(&map.graph, &q, 3, Some(&map.truth(&es, s2)));
    assert_eq!(c[0].0, 2);
    let mut rest: Vec<usize> = c[1..].iter().map(|x| x.0).collect();
    rest.sort();
    assert_eq!(rest, vec![1, 3]);
    // An unvisited state one RotateRight from s3: node 3 is the only one within 1 step.
    let off = g.step(s3, Action::RotateRight).state;
    let q = view_embedding(&es, &tools.sf, off);
    assert_eq!(
        tools.relocalize(&map.graph, &q, 1, Some(&map.truth(&es, off)))[0].0,
        3
    );
    // S_f mode ranks by score instead (the same scores the oracle breaks ties with).
    let sf = MemoryTools {
        reloc: Relocalization::Sf,
        ..tools
    };
    let by_score = sf.relocalize(&map.graph, &q, 4, None);
    let scores = sf.sf.score_all(&q, map.graph.embeddings());
    assert!(by_score.windows(2).all(|w| w[0].1 >= w[1].1));
    assert_eq!(
        by_score[0].1,
        scores.iter().cloned().fold(f32::MIN, f32::max)
    );
}

#[test]
fn oracle_target_node_is_the_explored_node_nearest_to_a_view_of_the_target() {
    use navmem_mapnav::TargetChoice;
    let es = env_scene();
    let g = &es.scene.graph;
    let [s0, s1, s2, s3] = east_walk(g);
    let tools = MemoryTools {
        target: TargetChoice::Oracle,
        ..tools(3)
    };
    let word = [1.0, -1.0, 0.5];
    let walk = |states: Vec<u32>| {
        let n = states.len() - 1;
        ExplorationMap::from_walk(
            &es,
            states,
            vec![Action::MoveAhead; n],
            &tools.sf,
            &ShortcutRule::default(),
        )
    };
    // s3 looks at the Fridge: node 3, whatever the (untrained) S_o says.
    let map = walk(vec![s0, s1, s2, s3]);
    let target = |tools: &MemoryTools, map: &ExplorationMap| {
        let scores = map.target_scores(&es, &tools.so, &word);
        tools.target_node(&scores, "Fridge", Some(&map.truth(&es, map.nodes[0])))
    };
    assert_eq!(target(&tools, &map), 3);
    // The Fridge never seen: the node one MoveAhead from seeing it.
    let map = walk(vec![s0, s1, s2]);
    assert_eq!(target(&tools, &map), 2);
    // S_o mode takes S_o's best node, here an untrained net's.
    let so = MemoryTools {
        target: TargetChoice::So,
        ..tools
    };
    assert_eq!(target(&so, &map), map.target_node(&es, &so.so, &word));
}

#[test]
fn episodes_start_where_their_graph_was_explored_when_asked() {
    use navmem_agent::ExplorationStart;
    let (scenes, _, tools, pool) = setup(20);
    let tools = Arc::new(MemoryTools {
        sf: PlaceSimilarity::new(tools.sf.net.clone()),
        so: tools.so.clone(),
        explore_from: ExplorationStart::EpisodeStart,
        ..self::tools(20)
    });
    let nav = FeatureEnv::new(scenes.clone(), embeddings(), 4, 11).unwrap();
    let mut env = MemoryEnv::new(nav, pool.clone(), tools, 3, 11).unwrap();
    let mut restarts = 0;
    for step in 0..60 {
        for i in 0..4 {
            let ((scene, _, state), m) = env.slot(i);
            if step == 0 {
                assert_eq!(state, pool.maps[scene][m].map.nodes[0], "slot {i}");
            }
        }
        // Done at once: every slot starts a new episode on its new graph's start.
        let res = env.step(&[5; 4], &[1.0 / 6.0; 24]);
        for (i, r) in res.iter().enumerate() {
            assert!(r.done);
            let ((scene, _, state), m) = env.slot(i);
            assert_eq!(state, pool.maps[scene][m].map.nodes[0]);
            restarts += 1;
        }
    }
    assert_eq!(restarts, 240);
    // The random-start ablation keeps the navigation env's own random starts.
    let nav = FeatureEnv::new(scenes.clone(), embeddings(), 4, 11).unwrap();
    let before: Vec<u32> = (0..4).map(|i| nav.slot(i).2).collect();
    let random = MemoryTools {
        explore_from: ExplorationStart::Random,
        ..self::tools(20)
    };
    let env = MemoryEnv::new(nav, pool.clone(), Arc::new(random), 3, 11).unwrap();
    let after: Vec<u32> = (0..4).map(|i| env.slot(i).0 .2).collect();
    assert_eq!(before, after);
}

#[test]
fn place_features_feed_s_f_and_the_graph_while_s_o_keeps_the_features() {
    const PLACE: usize = 5;
    let es = env_scene();
    let place = random_features(&es.scene, "place", PLACE, 9);
    let es = es.with_place_features(place).unwrap();
    assert_eq!(es.place_shape(), &[PLACE, 1, 1]);
    let g = &es.scene.graph;
    let walk = east_walk(g);

    // S_f on the default features does not fit, and the error says what it sees.
    let err = tools(3)
        .check_scenes(std::slice::from_ref(&es))
        .unwrap_err()
        .to_string();
    assert!(err.contains("[5, 1, 1]"), "{err}");
    let dev = Device::flex();
    let tools = MemoryTools {
        sf: PlaceSimilarity::new(PlaceNet::init(PLACE, &dev)),
        ..tools(3)
    };
    tools.check_scenes(std::slice::from_ref(&es)).unwrap();

    // Node and view embeddings come from the place rows.
    let map = ExplorationMap::from_walk(
        &es,
        walk.to_vec(),
        vec![Action::MoveAhead; 3],
        &tools.sf,
        &ShortcutRule::default(),
    );
    for (i, &s) in walk.iter().enumerate() {
        let (mut row, mut default_row) = (Vec::new(), Vec::new());
        es.place_features_hwc(s, &mut row);
        es.features_hwc(s, &mut default_row);
        assert_eq!(row.len(), PLACE);
        assert_eq!(default_row.len(), FEAT);
        let want = tools.sf.embed(&row).pop().unwrap();
        assert_eq!(map.graph.embedding(i), &want[..]);
        assert_eq!(view_embedding(&es, &tools.sf, s), want);
    }
    // S_o still scores the default features (FEAT channels).
    let word = embeddings().get("Fridge").unwrap().to_vec();
    assert_eq!(map.target_scores(&es, &tools.so, &word).len(), walk.len());
}

#[test]
fn random_relocalisation_draws_distinct_nodes_fixed_per_state_and_blind_to_the_view() {
    use navmem_mapnav::Relocalization;
    let es = env_scene();
    let g = &es.scene.graph;
    let walk = east_walk(g);
    let tools = MemoryTools {
        reloc: Relocalization::Random,
        ..tools(3)
    };
    let map = ExplorationMap::from_walk(
        &es,
        walk.to_vec(),
        vec![Action::MoveAhead; 3],
        &tools.sf,
        &ShortcutRule::default(),
    );
    let q0 = view_embedding(&es, &tools.sf, walk[0]);
    let q3 = view_embedding(&es, &tools.sf, walk[3]);
    let pick = |s, q: &[f32]| -> Vec<usize> {
        tools
            .relocalize(&map.graph, q, 3, Some(&map.truth(&es, s)))
            .iter()
            .map(|c| c.0)
            .collect()
    };
    let a = pick(walk[1], &q0);
    let mut d = a.clone();
    d.sort();
    d.dedup();
    assert_eq!(d.len(), 3, "distinct nodes: {a:?}");
    assert!(a.iter().all(|&n| n < 4));
    // The same state gets the same nodes whatever the view; k above the graph size gives all.
    assert_eq!(pick(walk[1], &q3), a);
    let all = tools.relocalize(&map.graph, &q0, 9, Some(&map.truth(&es, walk[1])));
    assert_eq!(all.len(), 4);
    // Other states draw independently: over all states not every draw is the same.
    let draws: std::collections::BTreeSet<Vec<usize>> =
        (0..g.len() as u32).map(|s| pick(s, &q0)).collect();
    assert!(draws.len() > 1);
}

/// The memory agents' lock-step batches (each slot with the memory of its own
/// exploration) play every episode as the agents play it alone: the same actions, so the
/// same records. Three rules of the pose-aware agent reach its three branches (walk and
/// Done, the search policy's confirmation at the goal, scouting then searching afresh).
#[test]
fn memory_batches_play_each_episode_as_the_agent_alone() {
    use navmem_agent::{
        exploration_of, navigate_lockstep, run_explorations_lockstep, BatchAgent, EpisodeRecord,
    };
    use navmem_mapnav::{PoseMemoryAgent, PoseRule};
    let (scenes, bank, tools, _) = setup(12);
    let scene = &scenes[0].scene;
    let words = embeddings();
    let stage = MemoryStage::new(explorer(&bank), tools.clone(), words.clone());
    let specs: Vec<EpisodeSpec> = (0..9u64)
        .map(|i| {
            let start = (i as u32 * 7) % scene.graph.len() as u32;
            EpisodeSpec::new(scene, start, "Fridge", 10 + 3 * i as usize, 100 + i)
        })
        .collect();
    // Per episode with `alone`, then 4 at a time with `batch`.
    let check = |name: &str,
                 alone: &mut dyn FnMut(&EpisodeSpec) -> EpisodeRecord,
                 batch: &mut dyn BatchAgent| {
        let want: Vec<EpisodeRecord> = specs.iter().map(&mut *alone).collect();
        let mut ex = explorer(&bank).batch(4);
        let runs: Vec<_> = specs.iter().map(exploration_of).collect();
        let explored = run_explorations_lockstep(&mut ex, &runs, &bank, 12, 4).unwrap();
        let explored = explored.into_iter().map(Some).collect();
        let got = navigate_lockstep(batch, &specs, explored, &bank, 4, &mut |_| {}).unwrap();
        for (i, (w, g)) in want.iter().zip(&got).enumerate() {
            assert_eq!(w.actions, g.actions, "{name}: episode {i}'s actions");
            assert_eq!(w, g, "{name}: episode {i}");
        }
        want.iter().map(|r| r.actions.len()).sum::<usize>()
    };
    // Greedy: a fresh policy's near-uniform actor turns every change of its hints into
    // another argmax (sampled, few draws would notice).
    let memory = MemoryAgent::new(
        PolicyAgent::new(
            "memory",
            Policy::init(&policy(true, 3), 4, &Device::flex()),
            Some(words.clone()),
            ActionChoice::Greedy,
        ),
        stage.clone(),
    )
    .unwrap();
    let mut m = memory.clone();
    check(
        "memory",
        &mut |s| run_episode(&mut m, s, &bank).unwrap(),
        &mut memory.batch(4),
    );
    let search = PolicyAgent::new(
        "search",
        Policy::init(&policy(true, 0), 4, &Device::flex()),
        Some(words.clone()),
        ActionChoice::Sample,
    );
    let rules = [
        PoseRule {
            trust: 0.0,
            scout: 0.0,
            near: 1.0,
            ..PoseRule::default()
        },
        PoseRule {
            trust: 0.0,
            scout: 0.0,
            near: 1.0,
            see: 2.0,
            confirm: 0.3,
        },
        PoseRule {
            trust: 3.0,
            scout: 0.0,
            near: 1.0,
            see: 2.0,
            ..PoseRule::default()
        },
    ];
    let (mut followed, mut searched) = (0, 0);
    for rule in rules {
        let pose = PoseMemoryAgent::new(stage.clone(), search.clone(), rule).unwrap();
        let mut p = pose.clone();
        let mut alone = |s: &EpisodeSpec| {
            let r = run_episode(&mut p, s, &bank).unwrap();
            followed += p.trace.iter().filter(|t| t.following).count();
            searched += p.trace.iter().filter(|t| !t.following).count();
            r
        };
        check(
            &format!("pose-memory {rule:?}"),
            &mut alone,
            &mut pose.batch(4),
        );
    }
    // Both the memory's routes and the search policy acted.
    assert!(
        followed > 0 && searched > 0,
        "{followed} routed, {searched} searched"
    );
}

/// S_f's batched pair scores of a graph's later pairs are its row-by-row scores, in the
/// same order (the graph's shortcuts depend on it).
#[test]
fn s_f_scores_all_later_pairs_at_once_as_row_by_row() {
    let sf = tools(1).sf;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let feats: Vec<f32> = (0..40 * FEAT).map(|_| rng.random()).collect();
    let nodes = sf.embed(&feats);
    for gap in [1, 3, 39, 40] {
        let rows: Vec<f32> = (0..nodes.len())
            .flat_map(|i| sf.score_all(&nodes[i], nodes.get(i + gap..).unwrap_or(&[])))
            .collect();
        let all = sf.score_later(&nodes, gap);
        assert_eq!(all.len(), rows.len(), "gap {gap}");
        for (k, (a, b)) in all.iter().zip(&rows).enumerate() {
            assert!((a - b).abs() < 1e-5, "gap {gap}, pair {k}: {a} vs {b}");
        }
    }
}
