//! Guards of the RL core: the training pass replays the rollout, a hidden-state reset
//! inside an unroll is honoured, and a killed run resumes from its checkpoint.
//!
//! Everything is tiny (8-channel 2 x 2 features, 16 hidden units), seconds per test.

mod common;
use common::embeddings;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use burn::module::Param;
use burn::tensor::{Device, Tensor};
use navmem_envs::{EnvScene, FeatureEnv};
use navmem_nn::weights::NamedTensor;
use navmem_rl::a2c::ReplayProbe;
use navmem_rl::policy::{tensor2, HostMasks, PolicyInput, NUM_ACTIONS};
use navmem_rl::run::{self, RunOptions, Validation};
use navmem_rl::{A2cConfig, A2cTrainer, Policy, PolicyConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const FEAT: usize = 8;
/// 2 x 2 feature maps: several positions per frame, so the row layout of features and
/// dropout masks matters.
const SHAPE: [usize; 3] = [FEAT, 2, 2];
const EMBED: usize = 3;

fn corridor() -> EnvScene {
    common::corridor(SHAPE)
}

/// A small policy with dropout on (masks must be replayed, not redrawn).
fn policy_config() -> PolicyConfig {
    PolicyConfig {
        feature_shape: SHAPE,
        embed_dim: EMBED,
        image_channels: 8,
        target_channels: 4,
        action_channels: 4,
        fused_channels: 8,
        hidden: 16,
        dropout: 0.25,
        hints: None,
    }
}

fn env(cfg: &A2cConfig, seed: u64) -> FeatureEnv {
    FeatureEnv::new(Arc::new(vec![corridor()]), embeddings(), cfg.num_envs, seed).unwrap()
}

fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

fn host<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().unwrap()
}

// ---------------------------------------------------------------------------------------
// 1a. The training pass reproduces the rollout.
// ---------------------------------------------------------------------------------------

#[test]
fn the_training_pass_reproduces_the_rollouts_logits_and_values() {
    // Episodes of at most 4 steps in 6-step unrolls: every unroll has an episode start
    // (keep = 0) inside it, and from the second update on the unroll starts from a
    // carried-over, non-zero hidden state.
    let cfg = A2cConfig {
        num_envs: 3,
        unroll: 6,
        step_limit: 4,
        lr: 1e-3,
        total_frames: 1_000,
        seed: 4,
        checkpoint_every_frames: 0,
        policy: policy_config(),
        ..Default::default()
    };
    // SAVN's actor init gives logits of ~0.01; scaled x 100 they are O(1), so the 1e-4
    // tolerance means something for the logits as well as the values.
    let mut pol = Policy::init(&cfg.policy, cfg.seed, &Device::flex().autodiff());
    pol.actor_w = Param::from_tensor(pol.actor_w.val().mul_scalar(100.0).detach());
    let mut tr = A2cTrainer::warm_start(cfg.clone(), env(&cfg, 11), pol).unwrap();
    tr.replay_probe = Some(ReplayProbe::default());
    let n = cfg.unroll * cfg.num_envs;
    // Updates 0-2 take the LSTM's forward from the rollout (what is checked then is the
    // heads; in debug builds the known-value operations also recompute the product and
    // states and panic on a mismatch); updates 3-5 compute the whole forward again.
    for update in 0..6 {
        tr.reuse_rollout_lstm = update < 3;
        tr.update().unwrap();
        let p = tr.replay_probe.as_ref().unwrap();
        assert_eq!(p.acting_logits.len(), n * NUM_ACTIONS, "update {update}");
        assert_eq!(p.train_logits.len(), n * NUM_ACTIONS, "update {update}");
        assert_eq!((p.acting_values.len(), p.train_values.len()), (n, n));
        let spread = p.acting_logits.iter().fold(0f32, |m, v| m.max(v.abs()));
        assert!(
            spread > 0.1,
            "logits of size {spread}: the check would be vacuous"
        );
        let dl = max_abs_diff(&p.acting_logits, &p.train_logits);
        let dv = max_abs_diff(&p.acting_values, &p.train_values);
        assert!(
            dl <= 1e-4 && dv <= 1e-4,
            "update {update}: the training pass differs from the acting pass \
             (logits by {dl:e}, values by {dv:e})"
        );
    }
}

// ---------------------------------------------------------------------------------------
// 1b. A hidden-state reset inside an unroll (`keep`) is honoured.
// ---------------------------------------------------------------------------------------

/// Random inputs of `t_len x b` frames (time-major), with their dropout masks.
struct Frames {
    feats: Vec<f32>,
    target: Vec<f32>,
    prev: Vec<f32>,
    masks: HostMasks,
}

impl Frames {
    fn random(cfg: &PolicyConfig, frames: usize, rng: &mut ChaCha8Rng) -> Self {
        let mut gen = |len: usize| -> Vec<f32> { (0..len).map(|_| rng.random()).collect() };
        let feats = gen(frames * cfg.positions() * cfg.channels());
        let target = gen(frames * cfg.embed_dim);
        let prev = gen(frames * NUM_ACTIONS);
        let masks = HostMasks::draw(cfg, frames, rng);
        Frames {
            feats,
            target,
            prev,
            masks,
        }
    }

    /// The frames `idx` (in that order), as a new set.
    fn select(&self, cfg: &PolicyConfig, idx: &[usize]) -> Self {
        let p = cfg.positions();
        let pick = |v: &[f32], per: usize| -> Vec<f32> {
            idx.iter()
                .flat_map(|&i| v[i * per..(i + 1) * per].iter().copied())
                .collect()
        };
        Frames {
            feats: pick(&self.feats, p * cfg.channels()),
            target: pick(&self.target, cfg.embed_dim),
            prev: pick(&self.prev, NUM_ACTIONS),
            masks: HostMasks {
                image: pick(&self.masks.image, p * cfg.image_channels),
                hints: vec![],
                fused: pick(&self.masks.fused, p * cfg.fused_channels),
            },
        }
    }

    fn input(&self, cfg: &PolicyConfig, keep: Option<Vec<f32>>, dev: &Device) -> PolicyInput {
        let n = self.prev.len() / NUM_ACTIONS;
        PolicyInput {
            features: tensor2(
                self.feats.clone(),
                [n * cfg.positions(), cfg.channels()],
                dev,
            ),
            hints: vec![],
            target: Some(tensor2(self.target.clone(), [n, cfg.embed_dim], dev)),
            prev_action: tensor2(self.prev.clone(), [n, NUM_ACTIONS], dev),
            keep: keep.map(|k| tensor2(k, [n, 1], dev)),
            masks: Some(self.masks.to_device(cfg, n, dev)),
        }
    }
}

#[test]
fn a_hidden_state_reset_inside_an_unroll_starts_from_zero_state() {
    let cfg = policy_config();
    let dev = Device::flex();
    let mut pol = Policy::init(&cfg, 9, &dev);
    pol.actor_w = Param::from_tensor(pol.actor_w.val().mul_scalar(100.0));
    let (t_len, b, hd) = (6usize, 3usize, cfg.hidden);
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let frames = Frames::random(&cfg, t_len * b, &mut rng);
    // A carried-over, non-zero state at the start of the unroll.
    let h0: Vec<f32> = (0..b * hd).map(|_| rng.random::<f32>() - 0.5).collect();
    let c0: Vec<f32> = (0..b * hd)
        .map(|_| 2.0 * rng.random::<f32>() - 1.0)
        .collect();
    // Slot 0 runs through; slot 1's new episode starts at step 2, slot 2's at step 4.
    let reset_at = [None, Some(2usize), Some(4usize)];
    let keep: Vec<f32> = (0..t_len * b)
        .map(|i| {
            let (t, e) = (i / b, i % b);
            if reset_at[e] == Some(t) {
                0.0
            } else {
                1.0
            }
        })
        .collect();
    let state = |v: &[f32], rows: usize| tensor2(v.to_vec(), [rows, hd], &dev);
    let run = |keep: Option<Vec<f32>>| {
        let out = pol.forward(frames.input(&cfg, keep, &dev), state(&h0, b), state(&c0, b));
        (host(out.logits), host(out.values), host(out.h), host(out.c))
    };
    let (logits, values, h, c) = run(Some(keep));
    let (logits_nr, values_nr, _, _) = run(None);
    let row = |v: &[f32], i: usize, w: usize| v[i * w..(i + 1) * w].to_vec();
    let tol = 1e-4;
    for (e, r) in reset_at.iter().enumerate() {
        let start = r.unwrap_or(t_len);
        // Before the reset: the same as with no reset at all.
        for t in 0..start {
            let i = t * b + e;
            let d = max_abs_diff(&row(&logits, i, 6), &row(&logits_nr, i, 6))
                .max((values[i] - values_nr[i]).abs());
            assert!(
                d <= tol,
                "slot {e} step {t} (before its reset) differs by {d:e}"
            );
        }
        let Some(t0) = *r else { continue };
        // From the reset on: a fresh B = 1 unroll of this slot's frames t0.. from zero state.
        let idx: Vec<usize> = (t0..t_len).map(|t| t * b + e).collect();
        let fresh = frames.select(&cfg, &idx);
        let zeros = vec![0.0; hd];
        let out = pol.forward(
            fresh.input(&cfg, None, &dev),
            state(&zeros, 1),
            state(&zeros, 1),
        );
        let (fl, fv) = (host(out.logits), host(out.values));
        for (k, t) in (t0..t_len).enumerate() {
            let i = t * b + e;
            let d =
                max_abs_diff(&row(&logits, i, 6), &row(&fl, k, 6)).max((values[i] - fv[k]).abs());
            assert!(
                d <= tol,
                "slot {e} step {t}: reset at {t0}, but differs from a fresh unroll by {d:e}"
            );
        }
        // The final state is the fresh unroll's.
        let dh = max_abs_diff(&row(&h, e, hd), &host(out.h))
            .max(max_abs_diff(&row(&c, e, hd), &host(out.c)));
        assert!(
            dh <= tol,
            "slot {e}: final state differs from the fresh unroll's by {dh:e}"
        );
        // And the reset did something: without it the outputs at t0 are different.
        let i = t0 * b + e;
        let moved = max_abs_diff(&row(&logits, i, 6), &row(&logits_nr, i, 6))
            .max((values[i] - values_nr[i]).abs());
        assert!(
            moved > 1e-2,
            "slot {e}: the carried state changes step {t0} by only {moved:e}; vacuous check"
        );
    }
}

// ---------------------------------------------------------------------------------------
// 1c. A killed and resumed run.
// ---------------------------------------------------------------------------------------

const B: usize = 4;
const T: usize = 5;
/// Frames per update.
const FPU: u64 = (B * T) as u64;

fn run_config(updates: u64) -> A2cConfig {
    A2cConfig {
        num_envs: B,
        unroll: T,
        step_limit: 8,
        lr: 1e-3,
        total_frames: updates * FPU,
        // A checkpoint (and `last.safetensors`) after every 2 updates.
        checkpoint_every_frames: 2 * FPU,
        seed: 3,
        policy: policy_config(),
        ..Default::default()
    }
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("navmem-rl-core-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn opts(out: &Path) -> RunOptions {
    RunOptions {
        out: out.to_path_buf(),
        label: "rl-core".into(),
        log_every_updates: 1,
        score_name: "score".into(),
        train_figure: "success",
        progress: false,
        curve: None,
    }
}

/// Weights by name after each validation (= each checkpoint) of a run.
type Snapshots = Vec<BTreeMap<String, NamedTensor>>;

/// `run::run` on `tr` into `out`; returns the weights seen at each checkpoint.
fn drive(tr: &mut A2cTrainer<FeatureEnv>, out: &Path) -> Snapshots {
    let mut snaps = Snapshots::new();
    let mut validate = |p: &Policy| {
        snaps.push(p.named_tensors());
        Ok(Validation {
            score: snaps.len() as f64,
            figures: serde_json::json!({}),
        })
    };
    run::run(tr, &opts(out), &mut validate).unwrap();
    snaps
}

/// A fresh run, as `navmem train` starts one (the environment seeded with the run's seed).
fn fresh_run(updates: u64, out: &Path) -> Snapshots {
    let cfg = run_config(updates);
    let mut tr = A2cTrainer::new(cfg.clone(), env(&cfg, cfg.seed)).unwrap();
    drive(&mut tr, out)
}

/// `navmem train --resume`: the run folder's `last` checkpoint, the metrics cut back to
/// it, the environment re-seeded from the frame count and then, when the folder holds the
/// trainer state of that update, restored exactly (as the cli's `trainer` does).
fn resume_run(updates: u64, out: &Path) -> (navmem_rl::TrainState, Snapshots) {
    assert!(run::can_resume(out));
    let ck = run::prepare_resume(out).unwrap();
    let cfg = run_config(updates);
    let mut tr =
        A2cTrainer::resume(cfg.clone(), env(&cfg, cfg.seed ^ ck.state.frames), &ck).unwrap();
    if let Some(st) = run::resume_state(out, &ck).unwrap() {
        tr.restore(st).unwrap();
    }
    // The resumed trainer starts from the checkpoint's weights exactly.
    assert_bit_equal(
        &tr.policy.named_tensors(),
        &ck.tensors,
        "resumed start vs checkpoint",
    );
    (ck.state, drive(&mut tr, out))
}

fn last_weights(out: &Path) -> BTreeMap<String, NamedTensor> {
    navmem_rl::Checkpoint::load(&out.join(run::LAST))
        .unwrap()
        .tensors
}

/// Every tensor equal bit for bit (f32 bit patterns, so NaN and -0.0 count too).
fn assert_bit_equal(
    a: &BTreeMap<String, NamedTensor>,
    b: &BTreeMap<String, NamedTensor>,
    what: &str,
) {
    assert_eq!(
        a.keys().collect::<Vec<_>>(),
        b.keys().collect::<Vec<_>>(),
        "{what}: tensor names"
    );
    let mut differ = Vec::new();
    for (k, ta) in a {
        let tb = &b[k];
        assert_eq!(ta.shape, tb.shape, "{what}: shape of {k}");
        let n = ta
            .data
            .iter()
            .zip(&tb.data)
            .filter(|(x, y)| x.to_bits() != y.to_bits())
            .count();
        if n > 0 {
            let d = max_abs_diff(&ta.data, &tb.data);
            differ.push(format!(
                "{k}: {n}/{} values, max |diff| {d:e}",
                ta.data.len()
            ));
        }
    }
    assert!(
        differ.is_empty(),
        "{what}: weights differ:\n  {}",
        differ.join("\n  ")
    );
}

fn one_thread<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(f)
}

/// The killed run's checkpoint is the uninterrupted run's weights at that point, the
/// resumed trainer starts from it exactly, reaches the same counters, and resuming is
/// reproducible (two resumes of one checkpoint end on the same weights bit for bit).
#[test]
fn a_resumed_run_starts_from_the_checkpoint_and_is_reproducible() {
    one_thread(|| {
        let (n, k) = (4u64, 2u64);
        // The uninterrupted run: checkpoints after 2 and 4 updates.
        let full = tmp("full");
        let snaps = fresh_run(n, &full);
        assert_eq!(snaps.len(), 2);
        // The killed run: stopped right after the checkpoint of update k.
        let killed = tmp("killed");
        fresh_run(k, &killed);
        let at_k = last_weights(&killed);
        assert_bit_equal(
            &at_k,
            &snaps[0],
            "killed run's checkpoint vs uninterrupted at k",
        );
        // Two copies of the killed run folder, each resumed to n.
        let again = tmp("again");
        std::fs::create_dir_all(&again).unwrap();
        for f in [run::LAST, run::RESUME, run::METRICS_FILE, run::CONFIG] {
            std::fs::copy(killed.join(f), again.join(f)).unwrap();
        }
        let (st1, _) = resume_run(n, &killed);
        let (st2, _) = resume_run(n, &again);
        assert_eq!((st1.frames, st1.updates), (k * FPU, k));
        assert_eq!(st1, st2);
        let (w1, w2) = (last_weights(&killed), last_weights(&again));
        assert_bit_equal(&w1, &w2, "two resumes of one checkpoint");
        let ck = navmem_rl::Checkpoint::load(&killed.join(run::LAST)).unwrap();
        assert_eq!((ck.state.frames, ck.state.updates), (n * FPU, n));
        for d in [full, killed, again] {
            std::fs::remove_dir_all(d).ok();
        }
    });
}

/// Kill after k updates, resume, train to n: the same weights as the uninterrupted run,
/// bit for bit (one thread). The checkpoint holds the weights and counters, the trainer
/// state beside it Adam's moments, the random stream, the LSTM states and the episodes
/// in flight; dropping any of them makes this fail.
#[test]
fn a_killed_and_resumed_run_continues_exactly() {
    one_thread(|| {
        let (n, k) = (4u64, 2u64);
        let full = tmp("exact-full");
        fresh_run(n, &full);
        let killed = tmp("exact-killed");
        fresh_run(k, &killed);
        resume_run(n, &killed);
        let (a, b) = (last_weights(&full), last_weights(&killed));
        for d in [full, killed] {
            std::fs::remove_dir_all(d).ok();
        }
        assert_bit_equal(&b, &a, "resumed run vs uninterrupted run after n updates");
    });
}

/// Step `env` with seeded random actions; every step's results and observations.
fn trace<E: navmem_rl::TrainEnv>(env: &mut E, steps: usize, seed: u64) -> Vec<String> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let b = env.num_envs();
    let probs = vec![1.0 / NUM_ACTIONS as f32; b * NUM_ACTIONS];
    (0..steps)
        .map(|_| {
            let actions: Vec<usize> = (0..b).map(|_| rng.random_range(0..NUM_ACTIONS)).collect();
            let res = env.step(&actions, &probs);
            let (mut f, mut t, mut p) = (Vec::new(), Vec::new(), Vec::new());
            env.observe(&mut f, &mut t, &mut p);
            format!("{res:?} {f:?} {t:?} {p:?}")
        })
        .collect()
}

/// An environment rebuilt with another seed and given a saved state continues exactly as
/// the one it was saved from (the episodes in flight and the random stream); a state of
/// another slot count is refused by name.
#[test]
fn environments_continue_exactly_from_a_saved_state() {
    use navmem_envs::ExploreFeatureEnv;
    use navmem_rl::TrainEnv;
    let scenes = Arc::new(vec![corridor()]);
    let mut a = FeatureEnv::new(scenes.clone(), embeddings(), 3, 1).unwrap();
    a.set_step_limit(5);
    trace(&mut a, 7, 0);
    let saved = a
        .save_state()
        .expect("the navigation environment saves its state");
    let mut b = FeatureEnv::new(scenes.clone(), embeddings(), 3, 99).unwrap();
    b.set_step_limit(5);
    b.load_state(&saved).unwrap();
    assert_eq!(trace(&mut a, 20, 1), trace(&mut b, 20, 1));
    let mut two = FeatureEnv::new(scenes.clone(), embeddings(), 2, 99).unwrap();
    let err = two.load_state(&saved).unwrap_err();
    assert!(err.contains("3 slots saved"), "{err}");

    let mut a = ExploreFeatureEnv::new(scenes.clone(), 2, 1).unwrap();
    a.set_step_limit(6);
    trace(&mut a, 9, 0);
    let saved = a
        .save_state()
        .expect("the exploration environment saves its state");
    let mut b = ExploreFeatureEnv::new(scenes, 2, 42).unwrap();
    b.set_step_limit(6);
    b.load_state(&saved).unwrap();
    assert_eq!(trace(&mut a, 20, 1), trace(&mut b, 20, 1));
}
