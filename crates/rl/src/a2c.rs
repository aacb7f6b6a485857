//! Synchronous batched advantage actor-critic (A2C) for the SAVN baseline policy, to read
//! top to bottom: hyperparameters, the pure return / loss functions, gradient clipping,
//! then the trainer (rollout -> returns -> one fused forward/backward -> Adam).
//!
//! Differences from SAVN's asynchronous A3C, on purpose:
//! - B episodes step in lock-step and one update covers a T x B unroll (A2C), so the LSTM
//!   input projection is one matmul over all T x B frames.
//! - Actions are sampled in an inference pass (no autodiff) and the training pass replays
//!   the same inputs and dropout masks from the unroll's first hidden state: the gradient is
//!   the one SAVN's graph would give, except that the previous-action input is a constant
//!   (SAVN back-propagates through the previous step's softmax; that link is tiny and would
//!   forbid the fused input projection). With 2 to 32 episodes (the rollout's packed
//!   acting path) the LSTM's forward (its input product and the recurrence) is not
//!   computed twice: the training pass takes it from the acting steps
//!   ([`crate::lstm::LstmTrace`]), as SAVN's single pass would have it, and computes only
//!   the convolutions and heads again to build the graph. A3C's batch-1 workers and more
//!   than 32 episodes compute it again.
//! - Episodes longer than T are cut into truncated-BPTT pieces (the hidden state carries
//!   over, detached); SAVN's 50-step unroll covers a whole 30-step episode. Set `unroll =
//!   30` for the same.
//! - The loss is SAVN's per-worker sum over time steps, averaged over the B episodes.
//! - Hitting the step limit ends the episode without bootstrap (as SAVN's done flag).

use std::time::Instant;

use burn::module::{Module, ModuleVisitor, Param, ParamId};
use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::tensor::activation::{log_softmax, softmax};
use burn::tensor::{DType, Device, Int, Tensor, TensorData};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::checkpoint::{Checkpoint, TrainState};
use crate::env::TrainEnv;
use crate::lstm::LstmTrace;
use crate::policy::{tensor2, HostMasks, Policy, PolicyConfig, PolicyInput, NUM_ACTIONS};
use crate::resume::ResumeState;
use crate::TrainError;

// ---------------------------------------------------------------------------------------
// Hyperparameters (SAVN's defaults), TOML-loadable.
// ---------------------------------------------------------------------------------------

/// Everything the trainer needs to know; every field has SAVN's default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct A2cConfig {
    /// Parallel episodes B.
    pub num_envs: usize,
    /// Steps per update T.
    pub unroll: usize,
    /// Discount factor of the returns.
    pub gamma: f32,
    /// GAE lambda (SAVN's tau).
    pub gae_tau: f32,
    /// Weight of the entropy bonus.
    pub entropy_coef: f32,
    /// Weight of the value loss (the value loss itself is 0.5 (R - V)^2, as SAVN).
    pub value_coef: f32,
    /// Global gradient-norm clip.
    pub max_grad_norm: f32,
    /// Adam learning rate.
    pub lr: f64,
    /// Adam beta 1.
    pub beta1: f32,
    /// Adam beta 2.
    pub beta2: f32,
    /// Adam epsilon.
    pub adam_eps: f32,
    /// Whether Adam uses AMSGrad (SAVN: yes).
    pub amsgrad: bool,
    /// Training step limit per episode.
    pub step_limit: usize,
    /// Stop after this many environment frames.
    pub total_frames: u64,
    /// Seed of the initial weights and of the trainer's random draws.
    pub seed: u64,
    /// Write a checkpoint every this many frames (0: only at the end).
    pub checkpoint_every_frames: u64,
    /// Print a progress line every this many updates (0: never).
    pub log_every_updates: u64,
    /// Explorer runs only: the extra reward for entering every position of a room once,
    /// split evenly over its positions (0: the paper's Eq. 1; see `ExplorationReward`).
    pub exploration_position_bonus: f32,
    /// The policy's architecture.
    pub policy: PolicyConfig,
}

impl Default for A2cConfig {
    fn default() -> Self {
        A2cConfig {
            num_envs: 16,
            unroll: 20,
            gamma: 0.99,
            gae_tau: 1.0,
            entropy_coef: 0.01,
            value_coef: 0.5,
            max_grad_norm: 100.0,
            lr: 1e-4,
            beta1: 0.9,
            beta2: 0.999,
            adam_eps: 1e-3,
            amsgrad: true,
            step_limit: navmem_task::TRAIN_STEP_LIMIT,
            total_frames: 5_000_000,
            seed: 1,
            checkpoint_every_frames: 200_000,
            log_every_updates: 0,
            exploration_position_bonus: 0.0,
            policy: PolicyConfig::default(),
        }
    }
}

impl A2cConfig {
    /// Parse a TOML config; fields left out keep their defaults, unknown fields and values
    /// that cannot train ([`A2cConfig::validate`]) are errors.
    pub fn from_toml(text: &str) -> Result<Self, TrainError> {
        let cfg: Self = toml::from_str(text).map_err(|e| TrainError::Config(e.to_string()))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// An error naming the first value that cannot train: zero slots, unroll or step
    /// limit; a discount, GAE lambda or Adam beta outside its range; a learning rate,
    /// epsilon, clip or coefficient that is not a finite positive (or non-negative) number;
    /// an impossible policy.
    pub fn validate(&self) -> Result<(), TrainError> {
        let bad = |m: String| Err(TrainError::Config(m));
        for (name, v) in [
            ("num_envs", self.num_envs),
            ("unroll", self.unroll),
            ("step_limit", self.step_limit),
        ] {
            if v == 0 || v > 1 << 20 {
                return bad(format!("{name} = {v} (must be 1..=1048576)"));
            }
        }
        for (name, v, lo, hi) in [
            ("gamma", self.gamma, 0.0, 1.0),
            ("gae_tau", self.gae_tau, 0.0, 1.0),
            ("beta1", self.beta1, 0.0, 0.999_999),
            ("beta2", self.beta2, 0.0, 0.999_999_9),
        ] {
            if !(lo..=hi).contains(&v) {
                return bad(format!("{name} = {v} (must be in [{lo}, {hi}])"));
            }
        }
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return bad(format!("lr = {} (must be a finite number > 0)", self.lr));
        }
        for (name, v, strictly) in [
            ("adam_eps", self.adam_eps, true),
            ("max_grad_norm", self.max_grad_norm, true),
            ("entropy_coef", self.entropy_coef, false),
            ("value_coef", self.value_coef, false),
            (
                "exploration_position_bonus",
                self.exploration_position_bonus,
                false,
            ),
        ] {
            if !v.is_finite() || v < 0.0 || (strictly && v == 0.0) {
                let need = if strictly { "> 0" } else { ">= 0" };
                return bad(format!("{name} = {v} (must be a finite number {need})"));
            }
        }
        self.policy.validate().map_err(TrainError::Config)
    }
    /// Read and parse a TOML config file (see [`A2cConfig::from_toml`]).
    pub fn load(path: &std::path::Path) -> Result<Self, TrainError> {
        let text =
            std::fs::read_to_string(path).map_err(|e| TrainError::Io(path.to_path_buf(), e))?;
        Self::from_toml(&text)
    }
    /// This config as TOML (every field written).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("config serialises")
    }
    /// Adam (AMSGrad by default) with this config's hyperparameters: burn's formula and
    /// state, computed in one pass per parameter ([`crate::optim::FusedAdam`]).
    pub fn optimizer(&self) -> ModuleOptimizer {
        ModuleOptimizer::from(crate::optim::FusedAdam::new(
            self.beta1,
            self.beta2,
            self.adam_eps,
            self.amsgrad,
        ))
    }
}

// ---------------------------------------------------------------------------------------
// Returns and advantages.
// ---------------------------------------------------------------------------------------

/// One episode piece of length T: advantages by GAE and n-step discounted returns (SAVN's
/// `R`, the value target). `dones[t]`: the episode ended with step t (no bootstrap past
/// it). `values[t]` = V(s_t); `bootstrap` = V(s_T).
pub fn gae(
    rewards: &[f32],
    values: &[f32],
    bootstrap: f32,
    dones: &[bool],
    gamma: f32,
    tau: f32,
) -> (Vec<f32>, Vec<f32>) {
    let n = rewards.len();
    assert!(values.len() == n && dones.len() == n);
    let mut adv = vec![0.0; n];
    let mut ret = vec![0.0; n];
    let (mut r, mut g) = (bootstrap, 0.0f32);
    for t in (0..n).rev() {
        let next_v = if t + 1 < n { values[t + 1] } else { bootstrap };
        let live = if dones[t] { 0.0 } else { 1.0 };
        r = rewards[t] + gamma * live * r;
        let delta = rewards[t] + gamma * live * next_v - values[t];
        g = delta + gamma * tau * live * g;
        adv[t] = g;
        ret[t] = r;
    }
    (adv, ret)
}

/// [`gae`] over a time-major T x B batch.
#[allow(clippy::too_many_arguments)]
pub fn gae_batch(
    rewards: &[f32],
    values: &[f32],
    bootstrap: &[f32],
    dones: &[bool],
    t_len: usize,
    b: usize,
    gamma: f32,
    tau: f32,
) -> (Vec<f32>, Vec<f32>) {
    let mut adv = vec![0.0; t_len * b];
    let mut ret = vec![0.0; t_len * b];
    for e in 0..b {
        let col = |v: &[f32]| (0..t_len).map(|t| v[t * b + e]).collect::<Vec<f32>>();
        let d: Vec<bool> = (0..t_len).map(|t| dones[t * b + e]).collect();
        let (a, r) = gae(&col(rewards), &col(values), bootstrap[e], &d, gamma, tau);
        for t in 0..t_len {
            adv[t * b + e] = a[t];
            ret[t * b + e] = r[t];
        }
    }
    (adv, ret)
}

// ---------------------------------------------------------------------------------------
// Loss pieces.
// ---------------------------------------------------------------------------------------

/// The loss terms, each summed over the frames and divided by `per` (the number of
/// episodes B): policy = -sum(log pi(a) A), value = sum 0.5 (R - V)^2, entropy = sum H.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct LossParts {
    /// The policy-gradient term, -sum(log pi(a) A) / B.
    pub policy: f32,
    /// The value term, sum 0.5 (R - V)^2 / B (before `value_coef`).
    pub value: f32,
    /// The entropy, sum H / B (before `entropy_coef`).
    pub entropy: f32,
    /// The loss minimised: policy + value_coef * value - entropy_coef * entropy.
    pub total: f32,
}

/// Host reference of [`loss_tensor`] (tests, and the definition).
#[allow(clippy::too_many_arguments)]
pub fn loss_host(
    logits: &[f32],
    actions: &[usize],
    adv: &[f32],
    ret: &[f32],
    values: &[f32],
    per: usize,
    value_coef: f32,
    entropy_coef: f32,
) -> LossParts {
    let mut lp = LossParts::default();
    for (i, row) in logits.chunks(NUM_ACTIONS).enumerate() {
        let m = row.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
        let lse = m + row.iter().map(|v| (v - m).exp()).sum::<f32>().ln();
        let logp: Vec<f32> = row.iter().map(|v| v - lse).collect();
        lp.policy -= logp[actions[i]] * adv[i];
        lp.entropy -= logp.iter().map(|l| l.exp() * l).sum::<f32>();
        lp.value += 0.5 * (ret[i] - values[i]).powi(2);
    }
    let d = per as f32;
    lp.policy /= d;
    lp.value /= d;
    lp.entropy /= d;
    lp.total = lp.policy + value_coef * lp.value - entropy_coef * lp.entropy;
    lp
}

/// The A2C loss as a tensor (scalar) plus its parts: policy + value_coef * value -
/// entropy_coef * entropy, as [`loss_host`].
#[allow(clippy::too_many_arguments)]
pub fn loss_tensor(
    logits: Tensor<2>,
    values: Tensor<1>,
    actions: &[usize],
    adv: &[f32],
    ret: &[f32],
    per: usize,
    value_coef: f32,
    entropy_coef: f32,
) -> (Tensor<1>, [Tensor<1>; 3]) {
    let device = logits.device();
    let n = actions.len();
    let logp = log_softmax(logits, 1);
    let idx = Tensor::<2, Int>::from_data(
        TensorData::new(
            actions.iter().map(|&a| a as i64).collect::<Vec<_>>(),
            [n, 1],
        ),
        &device,
    );
    let chosen: Tensor<1> = logp.clone().gather(1, idx).reshape([n]);
    let adv_t = Tensor::<1>::from_data(TensorData::new(adv.to_vec(), [n]), &device);
    let ret_t = Tensor::<1>::from_data(TensorData::new(ret.to_vec(), [n]), &device);
    let d = 1.0 / per as f32;
    let policy = (chosen * adv_t).sum().mul_scalar(-d);
    let entropy = (logp.clone().exp() * logp).sum().mul_scalar(-d);
    let value = (ret_t - values).powi_scalar(2).sum().mul_scalar(0.5 * d);
    let total = policy.clone() + value.clone().mul_scalar(value_coef)
        - entropy.clone().mul_scalar(entropy_coef);
    (total, [policy, value, entropy])
}

// ---------------------------------------------------------------------------------------
// Global gradient-norm clipping (burn's built-in clipping is per tensor).
// ---------------------------------------------------------------------------------------

/// Elements per rayon task of the passes over the gradients.
const GRAD_CHUNK: usize = 1 << 15;

/// Runs `f` on the host buffer of each f32 gradient of the visited module. A gradient is
/// taken out of the map and put back, so burn flex hands its buffer over without a copy
/// (a backward's gradients are held uniquely); one pass over each instead of the
/// tensor operations' temporaries (a squared copy for the norm, a scaled one for the
/// clipping: ~20 ms of an update of SAVN's 7.5M parameters on 2 cores).
struct HostGrads<'a, F: FnMut(&mut [f32])> {
    grads: &'a mut GradientsParams,
    f: F,
}

impl<F: FnMut(&mut [f32])> ModuleVisitor for HostGrads<'_, F> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let Some(g) = self.grads.remove::<D>(param.id) else {
            return;
        };
        let (dev, dtype) = (g.device(), g.dtype());
        // Non-f32 gradients go through f32 values and back to their own type.
        let mut data = g.into_data().convert_dtype(DType::F32);
        (self.f)(data.as_mut_slice::<f32>().expect("converted to f32"));
        let data = data.convert_dtype(dtype);
        self.grads
            .register(param.id, Tensor::<D>::from_data(data, (&dev, dtype)));
    }
}

/// The global L2 norm of all gradients of `module`. Summed in f64 over fixed chunks in
/// order, so it does not depend on the number of threads.
pub fn grad_norm<M: Module>(module: &M, grads: &mut GradientsParams) -> f32 {
    use rayon::prelude::*;
    let mut sq = 0f64;
    module.visit(&mut HostGrads {
        grads,
        f: |g: &mut [f32]| {
            let parts: Vec<f64> = g
                .par_chunks(GRAD_CHUNK)
                .map(|c| c.iter().map(|&v| f64::from(v) * f64::from(v)).sum::<f64>())
                .collect();
            sq += parts.iter().sum::<f64>();
        },
    });
    sq.sqrt() as f32
}

/// Scale all gradients so that their global norm is at most `max_norm` (torch's
/// `clip_grad_norm_`); returns the norm before clipping.
pub fn clip_grad_norm<M: Module>(module: &M, grads: &mut GradientsParams, max_norm: f32) -> f32 {
    use rayon::prelude::*;
    let norm = grad_norm(module, grads);
    let coef = max_norm / (norm + 1e-6);
    if norm.is_finite() && coef < 1.0 {
        module.visit(&mut HostGrads {
            grads,
            f: |g: &mut [f32]| {
                g.par_chunks_mut(GRAD_CHUNK)
                    .for_each(|c| c.iter_mut().for_each(|v| *v *= coef))
            },
        });
    }
    norm
}

// ---------------------------------------------------------------------------------------
// The trainer.
// ---------------------------------------------------------------------------------------

/// Figures of one update.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct UpdateStats {
    /// The loss terms of the update.
    pub loss: LossParts,
    /// Global gradient norm before clipping.
    pub grad_norm: f32,
    /// Episodes finished in this update, their successes and summed returns.
    pub episodes: u64,
    /// Of those episodes, the successful ones.
    pub successes: u64,
    /// Summed returns of those episodes.
    pub reward_sum: f64,
    /// Exploration: summed fraction of objects found over the finished runs.
    pub found_sum: f64,
    /// Seconds: rollout (acting + env), training forward, backward, optimiser.
    pub t_rollout: f64,
    /// Seconds of the rollout spent packing the acting copies of the weights.
    pub t_rollout_pack: f64,
    /// Seconds of the rollout spent in the environment: observations and steps.
    pub t_rollout_env: f64,
    /// Seconds of the training forward pass.
    pub t_forward: f64,
    /// Seconds of the backward pass.
    pub t_backward: f64,
    /// Seconds of the optimiser step.
    pub t_optim: f64,
}

/// Frames of an unroll as host buffers (time-major).
#[derive(Default)]
struct Rollout {
    feats: Vec<f32>,
    /// One buffer per hint map, laid out like `feats`.
    hints: Vec<Vec<f32>>,
    target: Vec<f32>,
    prev: Vec<f32>,
    keep: Vec<f32>,
    masks: HostMasks,
    actions: Vec<usize>,
    rewards: Vec<f32>,
    dones: Vec<bool>,
    values: Vec<f32>,
    /// The acting steps' LSTM forward, if every step kept it.
    lstm: Option<LstmTrace>,
}

/// Test hook, not an API: what [`A2cTrainer::replay_probe`] records of the last update,
/// time-major `T x B` rows (logits `[T * B * 6]`, values `[T * B]`).
#[doc(hidden)]
#[derive(Debug, Clone, Default)]
pub struct ReplayProbe {
    pub acting_logits: Vec<f32>,
    pub acting_values: Vec<f32>,
    pub train_logits: Vec<f32>,
    pub train_values: Vec<f32>,
}

/// The batched A2C trainer: policy on the autodiff device, B episodes, hidden states.
/// Generic over the environment (navigation, exploration, the memory environment).
/// Making one sets the process's allocator to keep freed blocks ([`crate::heap`]).
pub struct A2cTrainer<E: TrainEnv> {
    /// The training settings.
    pub cfg: A2cConfig,
    /// The policy being trained (on the autodiff device).
    pub policy: Policy,
    /// The B parallel environments.
    pub env: E,
    /// Training counters (frames, updates, episodes, best validation).
    pub state: TrainState,
    optim: ModuleOptimizer,
    device: Device,
    rng: ChaCha8Rng,
    /// Hidden / cell state of each slot, `[B * hidden]` host copies.
    h: Vec<f32>,
    c: Vec<f32>,
    /// Whether each slot's next frame starts a new episode.
    starts: Vec<bool>,
    /// Test hook: when `Some`, each update records the acting pass's and the training
    /// pass's logits and values here (tests check that the training pass replays the
    /// rollout).
    #[doc(hidden)]
    pub replay_probe: Option<ReplayProbe>,
    /// The rollout's packed LSTM weights, kept to reuse their buffers next update.
    few_rows: Option<crate::policy::FewRowLstm>,
    /// Whether the training pass takes the LSTM's forward from the rollout (the default;
    /// same gradients) or computes it again, as an update without a rollout must (set off
    /// to time the whole forward, `bench_train`'s "update alone").
    pub reuse_rollout_lstm: bool,
}

/// Softmax probabilities to a sampled action index.
fn sample(probs: &[f32], rng: &mut ChaCha8Rng) -> usize {
    let u: f32 = rng.random();
    let mut acc = 0.0;
    for (i, p) in probs.iter().enumerate() {
        acc += p;
        if u < acc {
            return i;
        }
    }
    probs.len() - 1
}

impl<E: TrainEnv> A2cTrainer<E> {
    /// A fresh policy (seeded) on the CPU autodiff device.
    pub fn new(cfg: A2cConfig, env: E) -> Result<Self, TrainError> {
        let device = Device::flex().autodiff();
        let policy = Policy::init(&cfg.policy, cfg.seed, &device);
        let state = TrainState {
            seed: cfg.seed,
            ..Default::default()
        };
        Self::with_policy(cfg, env, policy, state, device)
    }

    /// Start from given weights with fresh counters (e.g. the memory policy warm-started
    /// from the baseline by [`Policy::with_hint_branch`]). The policy must live on the
    /// autodiff device (`Device::flex().autodiff()`); its architecture replaces `cfg.policy`.
    pub fn warm_start(cfg: A2cConfig, env: E, policy: Policy) -> Result<Self, TrainError> {
        let device = Device::flex().autodiff();
        let state = TrainState {
            seed: cfg.seed,
            ..Default::default()
        };
        Self::with_policy(cfg, env, policy, state, device)
    }

    /// Continue from a checkpoint (weights and counters; the optimiser restarts).
    pub fn resume(cfg: A2cConfig, env: E, ck: &Checkpoint) -> Result<Self, TrainError> {
        let device = Device::flex().autodiff();
        let policy = ck.policy(&device)?;
        Self::with_policy(cfg, env, policy, ck.state.clone(), device)
    }

    pub(crate) fn with_policy(
        mut cfg: A2cConfig,
        mut env: E,
        policy: Policy,
        state: TrainState,
        device: Device,
    ) -> Result<Self, TrainError> {
        cfg.policy = policy.config.clone();
        cfg.validate()?;
        if env.feature_shape() != cfg.policy.feature_shape
            || env.embed_dim() != cfg.policy.embed_dim
        {
            return Err(TrainError::Config(format!(
                "environment gives {:?} features and {}-d embeddings, the policy wants {:?} and {}",
                env.feature_shape(),
                env.embed_dim(),
                cfg.policy.feature_shape,
                cfg.policy.embed_dim
            )));
        }
        if env.num_hints() != cfg.policy.num_hints() {
            return Err(TrainError::Config(format!(
                "environment gives {} hint maps per step, the policy wants {}",
                env.num_hints(),
                cfg.policy.num_hints()
            )));
        }
        if env.num_envs() != cfg.num_envs {
            return Err(TrainError::Config(format!(
                "environment has {} slots, config num_envs = {}",
                env.num_envs(),
                cfg.num_envs
            )));
        }
        env.set_step_limit(cfg.step_limit);
        crate::heap::reuse_freed_blocks();
        let optim = cfg.optimizer();
        let b = cfg.num_envs;
        let hd = cfg.policy.hidden;
        // The RNG stream depends on the seed and how far training got (resume-safe).
        let rng = ChaCha8Rng::seed_from_u64(state.seed ^ state.updates.wrapping_mul(0x9e37_79b9));
        Ok(A2cTrainer {
            cfg,
            policy,
            env,
            state,
            optim,
            device,
            rng,
            h: vec![0.0; b * hd],
            c: vec![0.0; b * hd],
            starts: vec![true; b],
            replay_probe: None,
            few_rows: None,
            reuse_rollout_lstm: true,
        })
    }

    /// One update: T steps of B episodes, then one gradient step.
    pub fn update(&mut self) -> Result<UpdateStats, TrainError> {
        let (grads, mut st) = self.gradients()?;
        let t3 = Instant::now();
        let policy = std::mem::replace(&mut self.policy, Policy::placeholder());
        self.policy = self.optim.step(self.cfg.lr, policy, grads);
        st.t_optim += t3.elapsed().as_secs_f64();
        self.count(&st);
        Ok(st)
    }

    /// Add one update's frames and episodes to the counters.
    pub(crate) fn count(&mut self, st: &UpdateStats) {
        self.state.frames += (self.cfg.unroll * self.cfg.num_envs) as u64;
        self.state.updates += 1;
        self.state.episodes += st.episodes;
        self.state.successes += st.successes;
    }

    /// T steps of B episodes with the current policy, then the clipped gradients of the
    /// loss over the unroll (keyed by this policy's parameter ids; the A3C workers apply
    /// them to the shared copy). Counters are not touched.
    pub fn gradients(&mut self) -> Result<(GradientsParams, UpdateStats), TrainError> {
        let (t_len, b) = (self.cfg.unroll, self.cfg.num_envs);
        let pc = self.cfg.policy.clone();
        let hd = pc.hidden;
        let mut st = UpdateStats::default();

        // 1. Rollout with the inference copy of the policy (no autodiff).
        let t0 = Instant::now();
        let actor = self.policy.valid();
        let t_pack = Instant::now();
        // With few episodes packed copies of the LSTM's weights multiply faster than gemm
        // does in place (docs/performance.md, "Rollout products").
        let mut actor = if crate::packed::is_few_rows(b) {
            actor.with_few_row_acting(self.few_rows.take())
        } else {
            actor
        };
        st.t_rollout_pack = t_pack.elapsed().as_secs_f64();
        let idev = Device::flex();
        let h0 = self.h.clone();
        let c0 = self.c.clone();
        let kh = pc.num_hints();
        let rows = b * pc.positions();
        // The features of the T observations trained on are written once, straight into
        // the rollout's buffers (sized up front, so they are not copied as they grow), the
        // bootstrap observation into its own; each step's input tensor copies its slice.
        let step_len = rows * pc.channels();
        let mut ro = Rollout {
            // Only the packed acting path keeps a trace.
            lstm: crate::packed::is_few_rows(b).then(|| LstmTrace::with_capacity(t_len * b, hd)),
            feats: Vec::with_capacity(t_len * step_len),
            hints: (0..kh)
                .map(|_| Vec::with_capacity(t_len * step_len))
                .collect(),
            ..Default::default()
        };
        let (mut boot_feats, mut boot_hints) = (Vec::new(), vec![Vec::new(); kh]);
        let (mut h, mut c) = (
            tensor2(h0.clone(), [b, hd], &idev),
            tensor2(c0.clone(), [b, hd], &idev),
        );
        let mut bootstrap = vec![0.0; b];
        if let Some(p) = &mut self.replay_probe {
            *p = ReplayProbe::default();
        }
        for t in 0..=t_len {
            let (feats, hints) = if t < t_len {
                (&mut ro.feats, &mut ro.hints)
            } else {
                (&mut boot_feats, &mut boot_hints)
            };
            let start = feats.len();
            let (mut tg, mut pv) = (Vec::new(), Vec::new());
            let t_env = Instant::now();
            self.env.observe(feats, &mut tg, &mut pv);
            self.env.observe_hints(hints);
            st.t_rollout_env += t_env.elapsed().as_secs_f64();
            let keep: Vec<f32> = self
                .starts
                .iter()
                .map(|&s| if s { 0.0 } else { 1.0 })
                .collect();
            let masks = (t < t_len).then(|| HostMasks::draw(&pc, b, &mut self.rng));
            let step = |v: &[f32]| tensor2(v[start..].to_vec(), [rows, pc.channels()], &idev);
            let input = PolicyInput {
                features: step(feats),
                hints: hints.iter().map(|v| step(v)).collect(),
                target: pc
                    .has_target()
                    .then(|| tensor2(tg.clone(), [b, pc.embed_dim], &idev)),
                prev_action: tensor2(pv.clone(), [b, NUM_ACTIONS], &idev),
                keep: Some(tensor2(keep.clone(), [b, 1], &idev)),
                masks: masks.as_ref().map(|m| m.to_device(&pc, b, &idev)),
            };
            let (out, trace) = if t < t_len {
                actor.forward_traced(input, h.clone(), c.clone())
            } else {
                (actor.forward(input, h.clone(), c.clone()), None)
            };
            let values: Vec<f32> = out.values.into_data().try_to_vec::<f32>().expect("f32");
            if t == t_len {
                // The bootstrap observation is not trained on.
                bootstrap = values;
                break;
            }
            h = out.h;
            c = out.c;
            // The training pass replays the LSTM's forward if every step kept it.
            ro.lstm = match (ro.lstm.take(), trace) {
                (Some(mut all), Some(step)) => {
                    all.extend(&step);
                    Some(all)
                }
                _ => None,
            };
            if let Some(p) = &mut self.replay_probe {
                p.acting_logits.extend(
                    out.logits
                        .clone()
                        .into_data()
                        .try_to_vec::<f32>()
                        .expect("f32"),
                );
            }
            let probs: Vec<f32> = softmax(out.logits, 1)
                .into_data()
                .try_to_vec::<f32>()
                .expect("f32");
            let actions: Vec<usize> = probs
                .chunks(NUM_ACTIONS)
                .map(|p| sample(p, &mut self.rng))
                .collect();
            let t_env = Instant::now();
            let res = self.env.step(&actions, &probs);
            st.t_rollout_env += t_env.elapsed().as_secs_f64();
            ro.target.extend(tg);
            ro.prev.extend(pv);
            ro.keep.extend(keep);
            ro.masks.extend(masks.as_ref().expect("drawn for t < T"));
            ro.values.extend(values);
            ro.actions.extend(&actions);
            for (i, r) in res.iter().enumerate() {
                ro.rewards.push(r.reward);
                ro.dones.push(r.done);
                self.starts[i] = r.done;
                if let Some(e) = r.end {
                    st.episodes += 1;
                    st.successes += e.success as u64;
                    st.reward_sum += e.reward as f64;
                    st.found_sum += e.objects_found as f64;
                }
            }
        }
        self.few_rows = actor.take_few_row_acting();
        // Hidden state for the next unroll (zeroed later through `keep` where a new
        // episode starts).
        self.h = h.into_data().try_to_vec::<f32>().expect("f32");
        self.c = c.into_data().try_to_vec::<f32>().expect("f32");
        st.t_rollout = t0.elapsed().as_secs_f64();

        // 2. Advantages and returns.
        let (adv, ret) = gae_batch(
            &ro.rewards,
            &ro.values,
            &bootstrap,
            &ro.dones,
            t_len,
            b,
            self.cfg.gamma,
            self.cfg.gae_tau,
        );

        // 3. Training pass over the whole unroll, replaying inputs and dropout masks.
        let t1 = Instant::now();
        let dev = &self.device;
        let n = t_len * b;
        let input = PolicyInput {
            features: tensor2(ro.feats, [n * pc.positions(), pc.channels()], dev),
            hints: ro
                .hints
                .into_iter()
                .map(|v| tensor2(v, [n * pc.positions(), pc.channels()], dev))
                .collect(),
            target: pc
                .has_target()
                .then(|| tensor2(ro.target, [n, pc.embed_dim], dev)),
            prev_action: tensor2(ro.prev, [n, NUM_ACTIONS], dev),
            keep: Some(tensor2(ro.keep, [n, 1], dev)),
            masks: Some(ro.masks.to_device(&pc, n, dev)),
        };
        let (h0, c0) = (tensor2(h0, [b, hd], dev), tensor2(c0, [b, hd], dev));
        let out = match &ro.lstm {
            Some(trace) if self.reuse_rollout_lstm => {
                self.policy.forward_replaying(input, h0, c0, trace)
            }
            _ => self.policy.forward(input, h0, c0),
        };
        if let Some(p) = &mut self.replay_probe {
            let host = |t: Tensor<2>| t.into_data().try_to_vec::<f32>().expect("f32");
            p.acting_values = ro.values.clone();
            p.train_logits = host(out.logits.clone());
            p.train_values = host(out.values.clone().unsqueeze_dim(1));
        }
        let (loss, [lp, lv, le]) = loss_tensor(
            out.logits,
            out.values,
            &ro.actions,
            &adv,
            &ret,
            b,
            self.cfg.value_coef,
            self.cfg.entropy_coef,
        );
        st.t_forward = t1.elapsed().as_secs_f64();
        let t2 = Instant::now();
        let raw = loss.backward();
        let total: f32 = loss.into_scalar();
        st.loss = LossParts {
            policy: lp.into_scalar(),
            value: lv.into_scalar(),
            entropy: le.into_scalar(),
            total,
        };
        let mut grads = GradientsParams::from_grads(raw, &self.policy);
        st.t_backward = t2.elapsed().as_secs_f64();
        if !total.is_finite() {
            return Err(self.non_finite(format!("loss is {total}")));
        }

        // 4. Global-norm clipping (Adam is the caller's).
        let t3 = Instant::now();
        st.grad_norm = clip_grad_norm(&self.policy, &mut grads, self.cfg.max_grad_norm);
        if !st.grad_norm.is_finite() {
            return Err(self.non_finite(format!("gradient norm is {}", st.grad_norm)));
        }
        st.t_optim = t3.elapsed().as_secs_f64();
        Ok((grads, st))
    }

    pub(crate) fn non_finite(&self, what: String) -> TrainError {
        TrainError::NonFinite {
            what,
            update: self.state.updates,
            frames: self.state.frames,
        }
    }

    /// The current weights and counters (refuses non-finite weights).
    pub fn checkpoint(&self) -> Result<Checkpoint, TrainError> {
        let ck = Checkpoint::from_policy(&self.policy, self.state.clone());
        if let Some(k) = ck.first_non_finite() {
            return Err(self.non_finite(format!("weight tensor {k} has NaN/inf")));
        }
        Ok(ck)
    }

    /// What an exact resume needs beyond [`A2cTrainer::checkpoint`]: Adam's moments, the
    /// random stream, the slots' LSTM states and the environment's episodes (`None` when
    /// the environment cannot save its episodes).
    pub fn resume_state(&self) -> Result<Option<ResumeState>, TrainError> {
        let Some(env) = self.env.save_state() else {
            return Ok(None);
        };
        let optimizer = self
            .optim
            .into_bytes()
            .map_err(|e| TrainError::Data(format!("optimiser state: {e}")))?
            .to_vec();
        let mut policy = self.policy.clone();
        let param_ids = policy
            .param_ids_mut()
            .into_iter()
            .map(|(k, id)| (k, id.val()))
            .collect();
        Ok(Some(ResumeState {
            updates: self.state.updates,
            optimizer,
            param_ids,
            rng: self.rng.clone(),
            h: self.h.clone(),
            c: self.c.clone(),
            starts: self.starts.clone(),
            env,
        }))
    }

    /// Continue exactly where [`A2cTrainer::resume_state`] was taken: on a trainer resumed
    /// from the checkpoint of the same update, the next updates are those the uninterrupted
    /// run would have made (at one thread, bit for bit).
    pub fn restore(&mut self, st: ResumeState) -> Result<(), TrainError> {
        let bad = |m: String| TrainError::Data(format!("trainer state: {m}"));
        if st.updates != self.state.updates {
            return Err(bad(format!(
                "taken at update {}, the checkpoint is at update {}",
                st.updates, self.state.updates
            )));
        }
        let (b, hd) = (self.cfg.num_envs, self.cfg.policy.hidden);
        if st.h.len() != b * hd || st.c.len() != b * hd || st.starts.len() != b {
            return Err(bad(format!(
                "{} slots x {} hidden units saved, the run has {b} x {hd}",
                st.starts.len(),
                st.h.len() / st.starts.len().max(1)
            )));
        }
        let mut ids = self.policy.param_ids_mut();
        if ids.len() != st.param_ids.len() {
            return Err(bad(format!(
                "{} parameters saved, the policy has {}",
                st.param_ids.len(),
                ids.len()
            )));
        }
        for (name, id) in ids.iter_mut() {
            let saved = st
                .param_ids
                .get(name.as_str())
                .ok_or_else(|| bad(format!("no optimiser state for parameter {name}")))?;
            **id = ParamId::from(*saved);
        }
        self.env
            .load_state(&st.env)
            .map_err(|e| bad(format!("environment: {e}")))?;
        self.optim = self
            .cfg
            .optimizer()
            .from_bytes(burn::tensor::Bytes::from_bytes_vec(st.optimizer))
            .map_err(|e| bad(format!("optimiser: {e}")))?;
        self.rng = st.rng;
        self.h = st.h;
        self.c = st.c;
        self.starts = st.starts;
        Ok(())
    }

    /// Inference-mode copy of the policy (batch-1 acting, evaluation).
    pub fn actor(&self) -> Policy {
        self.policy.valid()
    }

    /// Per-step sampling RNG draw for tests.
    pub fn rng_u64(&mut self) -> u64 {
        self.rng.random()
    }
}

#[cfg(test)]
mod tests;
