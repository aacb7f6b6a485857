//! Training runs on disk (metrics, best / last checkpoints, resume), deterministic
//! evaluation of a policy agent, and the exploration environment's budget.

use std::sync::Arc;

use navmem_agent::run_exploration;
use navmem_data::embeddings::TargetEmbeddings;
use navmem_data::features::SceneFeatures;
use navmem_envs::{evaluate_policy, EnvScene, ExploreFeatureEnv, FeatureEnv, SceneBank};
use navmem_rl::run::{self, RunOptions, Validation};
use navmem_rl::{A2cConfig, A2cTrainer, ActionChoice, PolicyAgent, PolicyConfig, TrainEnv};
use navmem_sim::{GridPos, NavScene, SceneId, SceneObject, StateGraph, VisibilityMap};
use rand::{Rng, SeedableRng};

const FEAT: usize = 8;

/// A 3 x 3 room with one object per corner-facing view, random features per state.
fn room(n_objects: usize) -> NavScene {
    let positions: Vec<GridPos> = (0..3)
        .flat_map(|x| (0..3).map(move |z| GridPos::new(x, z)))
        .collect();
    let graph = StateGraph::from_positions(&positions);
    let per_state: Vec<Vec<u32>> = graph
        .keys()
        .iter()
        .map(|k| {
            (0..n_objects as u32)
                .filter(|&o| {
                    k.horizon == 0
                        && k.rotation as u32 == 90 * (o % 4)
                        && k.pos.ix == (o as i32 % 3)
                })
                .collect()
        })
        .collect();
    NavScene {
        id: SceneId::new(1).unwrap(),
        name: "FloorPlan1".into(),
        graph,
        objects: (0..n_objects)
            .map(|i| SceneObject {
                object_id: format!("Fridge|+0{i}.00|+00.00|+00.00"),
                category: "Fridge".into(),
            })
            .collect(),
        visibility: VisibilityMap::from_per_state(per_state),
    }
}

fn env_scene(n_objects: usize) -> EnvScene {
    let scene = room(n_objects);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let values: Vec<f32> = (0..scene.graph.len() * FEAT)
        .map(|_| rng.random())
        .collect();
    let f = SceneFeatures::from_f32(
        "random",
        "FloorPlan1",
        &[FEAT, 1, 1],
        scene.graph.keys(),
        &values,
    )
    .unwrap();
    EnvScene::with_targets(scene, f, &["Fridge"]).unwrap()
}

fn policy(target: bool) -> PolicyConfig {
    PolicyConfig {
        feature_shape: [FEAT, 1, 1],
        embed_dim: if target { 3 } else { 0 },
        image_channels: 8,
        target_channels: if target { 4 } else { 0 },
        action_channels: 4,
        fused_channels: 8,
        hidden: 16,
        dropout: 0.0,
        hints: None,
    }
}

fn embeddings() -> TargetEmbeddings {
    TargetEmbeddings::from_table([("Fridge".to_string(), vec![1.0, -1.0, 0.5])].into())
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("navmem-runs-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn nav_trainer(frames: u64, seed: u64) -> A2cTrainer<FeatureEnv> {
    let cfg = A2cConfig {
        num_envs: 4,
        unroll: 5,
        total_frames: frames,
        checkpoint_every_frames: 100,
        seed,
        policy: policy(true),
        ..Default::default()
    };
    let env = FeatureEnv::new(Arc::new(vec![env_scene(2)]), embeddings(), 4, seed).unwrap();
    A2cTrainer::new(cfg, env).unwrap()
}

fn opts(out: &std::path::Path) -> RunOptions {
    RunOptions {
        out: out.to_path_buf(),
        label: "test".into(),
        log_every_updates: 2,
        score_name: "score".into(),
        train_figure: "success",
        progress: false,
        curve: Some(|rows, o| {
            navmem_viz::plot::learning_curve(
                rows,
                &o.label,
                &o.score_name,
                o.train_figure,
                &o.out.join(run::CURVE),
            )
        }),
    }
}

#[test]
fn a_run_writes_metrics_checkpoints_and_curve_and_resumes() {
    let out = tmp("resume");
    let mut tr = nav_trainer(300, 1);
    // A validation whose score rises then falls: best must stay at the peak.
    let scores = [10.0, 30.0, 20.0];
    let mut k = 0;
    let mut validate = |_: &navmem_rl::Policy| {
        let s = scores[k.min(2)];
        k += 1;
        Ok(Validation {
            score: s,
            figures: serde_json::json!({"k": k}),
        })
    };
    let summary = run::run(&mut tr, &opts(&out), &mut validate).unwrap();
    assert_eq!(summary.frames, 300);
    assert_eq!(summary.best_score, Some(30.0));
    for f in [
        run::LAST,
        run::BEST,
        run::CURVE,
        run::METRICS_FILE,
        run::CONFIG,
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let best = navmem_rl::Checkpoint::load(&out.join(run::BEST)).unwrap();
    assert_eq!(
        best.state.frames, 200,
        "best is the checkpoint of the peak score"
    );
    let rows = run::read_metrics(&out).unwrap();
    assert_eq!(rows.iter().filter(|r| r["kind"] == "val").count(), 3);
    assert!(rows.iter().filter(|r| r["kind"] == "train").count() >= 5);

    // A "killed" run: rows written after the last checkpoint are dropped on resume, and
    // the run continues from the checkpoint's counters up to the new budget.
    let extra = serde_json::json!({"kind": "train", "frames": 999, "success": 0.5});
    let mut text = std::fs::read_to_string(out.join(run::METRICS_FILE)).unwrap();
    text.push_str(&format!("{extra}\n{{\"kind\": \"tr"));
    std::fs::write(out.join(run::METRICS_FILE), text).unwrap();
    let ck = run::prepare_resume(&out).unwrap();
    assert_eq!(ck.state.frames, 300);
    assert_eq!(ck.state.best_val_success, Some(30.0));
    let rows = run::read_metrics(&out).unwrap();
    assert!(rows.iter().all(|r| r["frames"].as_u64().unwrap() <= 300));
    let cfg = A2cConfig {
        total_frames: 400,
        ..tr.cfg.clone()
    };
    let env = FeatureEnv::new(Arc::new(vec![env_scene(2)]), embeddings(), 4, 9).unwrap();
    let mut tr2 = A2cTrainer::resume(cfg, env, &ck).unwrap();
    let mut low = |_: &navmem_rl::Policy| {
        Ok(Validation {
            score: 5.0,
            figures: serde_json::json!({}),
        })
    };
    let s2 = run::run(&mut tr2, &opts(&out), &mut low).unwrap();
    assert_eq!(s2.frames, 400);
    assert_eq!(
        s2.best_score,
        Some(30.0),
        "a worse score keeps the old best"
    );
    assert_eq!(
        navmem_rl::Checkpoint::load(&out.join(run::LAST))
            .unwrap()
            .state
            .frames,
        400
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_non_finite_loss_stops_the_run_and_keeps_the_last_good_checkpoint() {
    let out = tmp("nan");
    let mut tr = nav_trainer(200, 2);
    let mut ok = |_: &navmem_rl::Policy| {
        Ok(Validation {
            score: 1.0,
            figures: serde_json::json!({}),
        })
    };
    run::run(&mut tr, &opts(&out), &mut ok).unwrap();
    let good = std::fs::read(out.join(run::LAST)).unwrap();
    // An infinite learning rate makes the next weights non-finite.
    tr.cfg.total_frames = 400;
    tr.cfg.lr = f64::INFINITY;
    let err = run::run(&mut tr, &opts(&out), &mut ok).unwrap_err();
    assert!(
        err.to_string().contains("NaN") || err.to_string().contains("inf"),
        "{err}"
    );
    assert_eq!(std::fs::read(out.join(run::LAST)).unwrap(), good);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn policy_evaluation_is_deterministic_for_a_seed() {
    let tr = nav_trainer(100, 3);
    let bank = SceneBank::new(Arc::new(vec![env_scene(2)]));
    let scene = &bank.scenes[0].scene;
    let episodes: Vec<navmem_task::Episode> = (0..12u32)
        .map(|i| navmem_task::Episode {
            id: i as usize,
            scene: scene.name.clone(),
            room_type: navmem_sim::RoomType::Kitchen,
            target: "Fridge".into(),
            start: scene.graph.key(i * 3 % scene.graph.len() as u32),
            optimal_length: 3,
        })
        .collect();
    let run = |seed| {
        evaluate_policy(
            "t",
            &tr.actor(),
            &bank,
            &embeddings(),
            &episodes,
            ActionChoice::Sample,
            seed,
        )
        .unwrap()
    };
    assert_eq!(run(4), run(4));
    let g = |seed| {
        evaluate_policy(
            "t",
            &tr.actor(),
            &bank,
            &embeddings(),
            &episodes,
            ActionChoice::Greedy,
            seed,
        )
        .unwrap()
    };
    assert_eq!(g(1), g(2), "greedy does not depend on the seed");
}

#[test]
fn exploration_runs_last_exactly_the_budget_and_score_found_objects() {
    let scenes = Arc::new(vec![env_scene(4)]);
    let mut env = ExploreFeatureEnv::new(scenes.clone(), 3, 5).unwrap();
    env.set_step_limit(7);
    assert_eq!(env.embed_dim(), 0);
    let probs = vec![1.0 / 6.0; 18];
    let mut ends = Vec::new();
    for t in 1..=21 {
        let res = env.step(&[0, 1, 5], &probs);
        for r in &res {
            assert_eq!(
                r.done,
                t % 7 == 0,
                "runs end at the budget, Done is a no-op"
            );
            if let Some(e) = r.end {
                assert_eq!(e.length, 7);
                assert!((0.0..=1.0).contains(&e.objects_found));
                ends.push(e);
            }
        }
    }
    assert_eq!(ends.len(), 9);

    // The learned explorer as an Explorer: the rollout has exactly `steps` actions.
    let cfg = A2cConfig {
        num_envs: 3,
        unroll: 5,
        step_limit: 7,
        total_frames: 30,
        policy: policy(false),
        ..Default::default()
    };
    let tr = A2cTrainer::new(cfg, ExploreFeatureEnv::new(scenes.clone(), 3, 1).unwrap()).unwrap();
    let bank = SceneBank::new(scenes);
    let mut agent = PolicyAgent::new("explorer", tr.actor(), None, ActionChoice::Sample);
    let scene = &bank.scenes[0].scene;
    let (rec, _) = run_exploration(&mut agent, scene, &bank, 0, 13, 1).unwrap();
    assert_eq!(rec.actions.len(), 13);
    assert_eq!(rec.states.len(), 14);
}

fn constant(
    score: f64,
) -> impl FnMut(&navmem_rl::Policy) -> Result<Validation, navmem_rl::TrainError> {
    move |_| {
        Ok(Validation {
            score,
            figures: serde_json::json!({}),
        })
    }
}

/// Two trainings cannot write one run folder at once: the second is refused with the
/// folder named. A killed run leaves the lock file but not the lock (an OS advisory lock
/// goes with its process), so the folder is usable again.
#[test]
fn a_run_folder_takes_one_training_at_a_time() {
    let out = tmp("lock");
    let held = run::RunLock::acquire(&out).unwrap();
    let err = run::run(&mut nav_trainer(100, 1), &opts(&out), &mut constant(1.0))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("another training") && err.contains(out.to_str().unwrap()),
        "{err}"
    );
    let err = run::prepare_resume(&out).unwrap_err().to_string();
    assert!(err.contains("another training"), "{err}");
    drop(held);
    // What a killed run leaves: the lock file, unlocked.
    assert!(out.join(run::LOCK).exists());
    run::run(&mut nav_trainer(100, 1), &opts(&out), &mut constant(1.0)).unwrap();
    std::fs::remove_dir_all(&out).ok();
}

/// A checkpoint that cannot be written (here its temporary file's name is taken by a
/// folder; a full disk or a read-only folder fail the same way) stops the run with an
/// error naming the file, and the last good checkpoint stays loadable; the trainer state
/// written just before it belongs to another update, so a resume does not use it.
#[test]
fn a_failed_checkpoint_write_names_the_file_and_keeps_the_last_good_one() {
    let out = tmp("full");
    run::run(&mut nav_trainer(100, 1), &opts(&out), &mut constant(1.0)).unwrap();
    let good = navmem_rl::Checkpoint::load(&out.join(run::LAST)).unwrap();
    assert_eq!(good.state.frames, 100);
    let blocked = out.join(format!("{}.tmp{}", run::LAST, std::process::id()));
    std::fs::create_dir_all(&blocked).unwrap();
    let ck = run::prepare_resume(&out).unwrap();
    let cfg = A2cConfig {
        total_frames: 200,
        ..nav_trainer(100, 1).cfg
    };
    let env = FeatureEnv::new(Arc::new(vec![env_scene(2)]), embeddings(), 4, 1).unwrap();
    let mut tr = A2cTrainer::resume(cfg, env, &ck).unwrap();
    tr.restore(
        run::resume_state(&out, &ck)
            .unwrap()
            .expect("the state of update 5"),
    )
    .unwrap();
    let err = run::run(&mut tr, &opts(&out), &mut constant(1.0))
        .unwrap_err()
        .to_string();
    assert!(err.contains("last.safetensors"), "{err}");
    let kept = navmem_rl::Checkpoint::load(&out.join(run::LAST)).unwrap();
    assert_eq!(kept, good, "the last good checkpoint is untouched");
    assert!(
        run::resume_state(&out, &kept).unwrap().is_none(),
        "the trainer state of update 10 is not used with the checkpoint of update 5"
    );
    std::fs::remove_dir_all(&out).ok();
}
