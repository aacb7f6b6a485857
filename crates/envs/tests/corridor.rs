//! A tiny corridor world where training must learn, and checkpoint round trips.

mod common;
use common::embeddings;

use std::sync::{Arc, Mutex, MutexGuard};

use burn::tensor::{Device, Tensor};
use navmem_envs::{EnvScene, FeatureEnv};
use navmem_rl::policy::{tensor2, PolicyInput};
use navmem_rl::{A2cConfig, A2cTrainer, Checkpoint, PolicyConfig};

const FEAT: usize = 8;

/// Held by the two training tests so that they never run beside each other: the A3C
/// workers' interleaving depends on the machine's load, and with the A2C test's threads
/// on the same two cores all five A3C runs collapsed once (0.00, 0.33, 0.13, 0.00, 0.00)
/// where alone the first run passes.
static TRAINING: Mutex<()> = Mutex::new(());

fn training_alone() -> MutexGuard<'static, ()> {
    TRAINING.lock().unwrap_or_else(|e| e.into_inner())
}

fn corridor() -> EnvScene {
    common::corridor([FEAT, 1, 1])
}

fn config(frames: u64) -> A2cConfig {
    A2cConfig {
        num_envs: 16,
        unroll: 10,
        lr: 1e-3,
        total_frames: frames,
        seed: 5,
        checkpoint_every_frames: 0,
        policy: PolicyConfig {
            feature_shape: [FEAT, 1, 1],
            embed_dim: 3,
            image_channels: 16,
            target_channels: 8,
            action_channels: 4,
            fused_channels: 16,
            hidden: 32,
            dropout: 0.0,
            hints: None,
        },
        ..Default::default()
    }
}

fn trainer(frames: u64) -> A2cTrainer<FeatureEnv> {
    let cfg = config(frames);
    let env = FeatureEnv::new(Arc::new(vec![corridor()]), embeddings(), cfg.num_envs, 11).unwrap();
    A2cTrainer::new(cfg, env).unwrap()
}

#[test]
#[ignore = "slow (300k frames of A2C): tools/test.sh runs it (--include-ignored)"]
fn a2c_learns_the_corridor() {
    let _alone = training_alone();
    let mut tr = trainer(
        std::env::var("CORRIDOR_FRAMES")
            .map(|v| v.parse().unwrap())
            .unwrap_or(300_000),
    );
    tr.cfg.log_every_updates = std::env::var("CORRIDOR_LOG")
        .map(|v| v.parse().unwrap())
        .unwrap_or(0);
    let t = std::time::Instant::now();
    let mut log = Vec::new();
    while tr.state.frames < tr.cfg.total_frames {
        log.push(tr.update().unwrap());
    }
    let rate = |s: &[navmem_rl::UpdateStats]| {
        let e: u64 = s.iter().map(|u| u.episodes).sum();
        s.iter().map(|u| u.successes).sum::<u64>() as f64 / e.max(1) as f64
    };
    let first = rate(&log[..20]);
    let last = rate(&log[log.len() - 40..]);
    eprintln!(
        "corridor: success {first:.2} -> {last:.2} in {} frames, {:.1} s",
        tr.state.frames,
        t.elapsed().as_secs_f64()
    );
    assert!(last > 0.7, "success {first:.2} -> {last:.2}");
    assert!(last > first + 0.3);
}

#[test]
fn checkpoint_save_load_resume_round_trip() {
    let dir = std::env::temp_dir().join(format!("navmem-train-ck-{}", std::process::id()));
    let mut tr = trainer(1_000);
    for _ in 0..3 {
        tr.update().unwrap();
    }
    tr.state.best_val_success = Some(0.25);
    let ck = tr.checkpoint().unwrap();
    let path = dir.join("last.safetensors");
    ck.save(&path).unwrap();
    let back = Checkpoint::load(&path).unwrap();
    assert_eq!(back, ck);
    assert_eq!(back.state.frames, 3 * 160);
    assert_eq!(back.state.updates, 3);
    // f16 export loads too, values within f16 precision.
    let p16 = dir.join("ship.safetensors");
    ck.save_f16(&p16).unwrap();
    let half = Checkpoint::load(&p16).unwrap();
    for (k, t) in &ck.tensors {
        for (a, b) in t.data.iter().zip(&half.tensors[k].data) {
            assert!((a - b).abs() <= 1e-3 * a.abs().max(1.0), "{k}");
        }
    }
    assert!(std::fs::metadata(&p16).unwrap().len() < std::fs::metadata(&path).unwrap().len());

    // The loaded policy computes the same outputs.
    let dev = Device::flex();
    let (a, b) = (tr.actor(), back.policy(&dev).unwrap());
    let x = || PolicyInput {
        features: tensor2(
            (0..2 * FEAT).map(|i| i as f32 * 0.1).collect(),
            [2, FEAT],
            &dev,
        ),
        hints: vec![],
        target: Some(tensor2(vec![1.0, -1.0, 0.5, 1.0, -1.0, 0.5], [2, 3], &dev)),
        prev_action: tensor2(vec![1.0 / 6.0; 12], [2, 6], &dev),
        keep: None,
        masks: None,
    };
    let z = || Tensor::<2>::zeros([2, 32], &dev);
    let la: Vec<f32> = a
        .forward(x(), z(), z())
        .logits
        .into_data()
        .try_to_vec()
        .unwrap();
    let lb: Vec<f32> = b
        .forward(x(), z(), z())
        .logits
        .into_data()
        .try_to_vec()
        .unwrap();
    assert_eq!(la, lb);

    // Resume: counters continue from the checkpoint.
    let cfg = config(1_000);
    let env = FeatureEnv::new(Arc::new(vec![corridor()]), embeddings(), cfg.num_envs, 11).unwrap();
    let mut resumed = A2cTrainer::resume(cfg, env, &back).unwrap();
    assert_eq!(resumed.state, ck.state);
    resumed.update().unwrap();
    assert_eq!(resumed.state.frames, 4 * 160);
    assert_eq!(resumed.state.best_val_success, Some(0.25));

    // A non-finite weight: the checkpoint is refused and the last good file stays.
    let mut bad = ck.clone();
    bad.tensors.get_mut("actor.weight").unwrap().data[0] = f32::NAN;
    let err = bad.save(&path).unwrap_err().to_string();
    assert!(
        err.contains("NaN") && err.contains("last good checkpoint"),
        "{err}"
    );
    assert_eq!(Checkpoint::load(&path).unwrap(), ck);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
#[ignore = "slow (300k frames of A3C): tools/test.sh runs it (--include-ignored)"]
fn a3c_workers_learn_the_corridor() {
    let _alone = training_alone();
    // SAVN's asynchronous mode: 2 worker threads with one episode each, one shared Adam.
    // The interleaving of the workers' updates depends on the machine's load, so a run is
    // not reproducible; about 1 run in 10 on a loaded machine collapses onto a policy that
    // never says Done (success 0.03 -> 0.00), and a run on a loaded machine can stop just
    // short of the bar (0.06 -> 0.06, then 0.04 -> 0.69, seen once; with a release build
    // beside it, three runs gave 0.31, 0.00 and 0.42). Up to five runs with other episode
    // seeds make the test about A3C learning, not about unlucky interleavings; a broken
    // trainer stays at the ~0.05 of a policy that never learns.
    let frames = std::env::var("A3C_CORRIDOR_FRAMES")
        .map(|v| v.parse().unwrap())
        .unwrap_or(120_000u64);
    let attempt = |seed: u64| {
        let cfg = A2cConfig {
            num_envs: 2,
            lr: 1e-3,
            seed: 5 + seed,
            ..config(0)
        };
        let envs = (0..2)
            .map(|i| {
                FeatureEnv::new(
                    Arc::new(vec![corridor()]),
                    embeddings(),
                    1,
                    20 + 10 * seed + i,
                )
                .unwrap()
            })
            .collect();
        let mut tr = navmem_rl::A3cTrainer::new(cfg, envs).unwrap();
        tr.rollouts_per_update = 25;
        let mut log = Vec::new();
        while tr.state().frames < frames {
            log.push(tr.update().unwrap());
        }
        let rate = |s: &[navmem_rl::UpdateStats]| {
            let e: u64 = s.iter().map(|u| u.episodes).sum();
            s.iter().map(|u| u.successes).sum::<u64>() as f64 / e.max(1) as f64
        };
        let k = (log.len() / 6).max(1);
        let (first, last) = (rate(&log[..k]), rate(&log[log.len() - k..]));
        eprintln!(
            "a3c corridor (seed {seed}): success {first:.2} -> {last:.2} in {} frames",
            tr.state().frames
        );
        assert_eq!(
            tr.state().updates * 10,
            tr.state().frames,
            "one shared step per unroll"
        );
        (first, last, tr)
    };
    let (mut first, mut last, mut tr) = attempt(0);
    for seed in 1..5 {
        if last > 0.7 {
            break;
        }
        (first, last, tr) = attempt(seed);
    }
    assert!(last > 0.7, "success {first:.2} -> {last:.2}");
    assert!(last > first + 0.3);
    // The shared policy checkpoints like the batched trainer's.
    assert!(tr.checkpoint().is_ok());
}
