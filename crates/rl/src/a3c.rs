//! Asynchronous advantage actor-critic as SAVN trains (the paper's A3C): W worker threads,
//! each with its own batch-1 environment and LSTM state, share one policy and one Adam.
//! A worker copies the shared weights, plays `unroll` steps, computes the loss gradients on
//! its copy and steps the shared Adam with them under a lock; workers do not wait for each
//! other otherwise (SAVN's Hogwild-style shared model, with the step serialised).
//!
//! Each worker is an [`A2cTrainer`] with one environment slot: the rollout, returns, loss
//! and clipping are the batched trainer's code; only the optimiser step differs. burn's
//! parameter ids survive `clone()`, so gradients of a worker's copy apply to the shared
//! model.

use std::sync::Mutex;
use std::time::Instant;

use burn::module::Module;
use burn::optim::ModuleOptimizer;
use burn::tensor::Device;

use crate::a2c::{A2cConfig, A2cTrainer, UpdateStats};
use crate::checkpoint::{Checkpoint, TrainState};
use crate::env::TrainEnv;
use crate::policy::Policy;
use crate::TrainError;

struct Shared {
    policy: Policy,
    optim: ModuleOptimizer,
    state: TrainState,
}

/// The asynchronous trainer. `cfg.num_envs` is the number of workers (one episode each).
pub struct A3cTrainer<E: TrainEnv + Send> {
    /// The training settings; `num_envs` is the number of workers.
    pub cfg: A2cConfig,
    workers: Vec<A2cTrainer<E>>,
    shared: Mutex<Shared>,
    /// Rollouts each worker plays per [`A3cTrainer::update`].
    pub rollouts_per_update: usize,
}

impl<E: TrainEnv + Send> A3cTrainer<E> {
    /// One worker per environment (each with `num_envs() == 1`).
    pub fn new(cfg: A2cConfig, envs: Vec<E>) -> Result<Self, TrainError> {
        let device = Device::flex().autodiff();
        let policy = Policy::init(&cfg.policy, cfg.seed, &device);
        let state = TrainState {
            seed: cfg.seed,
            ..Default::default()
        };
        Self::with_policy(cfg, envs, policy, state)
    }

    /// Continue from a checkpoint (weights and counters; the optimiser restarts).
    pub fn resume(cfg: A2cConfig, envs: Vec<E>, ck: &Checkpoint) -> Result<Self, TrainError> {
        let policy = ck.policy(&Device::flex().autodiff())?;
        Self::with_policy(cfg, envs, policy, ck.state.clone())
    }

    fn with_policy(
        mut cfg: A2cConfig,
        envs: Vec<E>,
        policy: Policy,
        state: TrainState,
    ) -> Result<Self, TrainError> {
        if envs.is_empty() || envs.len() != cfg.num_envs {
            return Err(TrainError::Config(format!(
                "A3C: {} worker environments for num_envs = {} workers",
                envs.len(),
                cfg.num_envs
            )));
        }
        cfg.policy = policy.config.clone();
        let mut workers = Vec::with_capacity(envs.len());
        for (i, env) in envs.into_iter().enumerate() {
            if env.num_envs() != 1 {
                return Err(TrainError::Config(format!(
                    "A3C worker {i}: its environment has {} slots, expected 1",
                    env.num_envs()
                )));
            }
            let wcfg = A2cConfig {
                num_envs: 1,
                // Each worker draws its own dropout masks and actions.
                seed: cfg.seed.wrapping_add(1 + i as u64),
                ..cfg.clone()
            };
            let ws = TrainState {
                seed: wcfg.seed,
                updates: state.updates,
                ..Default::default()
            };
            workers.push(A2cTrainer::with_policy(
                wcfg,
                env,
                policy.clone(),
                ws,
                Device::flex().autodiff(),
            )?);
        }
        let optim = cfg.optimizer();
        Ok(A3cTrainer {
            cfg,
            workers,
            shared: Mutex::new(Shared {
                policy,
                optim,
                state,
            }),
            rollouts_per_update: 4,
        })
    }

    /// Every worker plays `rollouts_per_update` unrolls in parallel, each followed by an
    /// asynchronous step of the shared Adam. Returns the figures summed over all of them
    /// (loss and gradient norm of the last).
    pub fn update(&mut self) -> Result<UpdateStats, TrainError> {
        let lr = self.cfg.lr;
        let k = self.rollouts_per_update.max(1);
        let shared = &self.shared;
        let results: Vec<Result<UpdateStats, TrainError>> = std::thread::scope(|scope| {
            let handles: Vec<_> = self
                .workers
                .iter_mut()
                .map(|w| {
                    scope.spawn(move || -> Result<UpdateStats, TrainError> {
                        let mut sum = UpdateStats::default();
                        for _ in 0..k {
                            // A copy with its own autodiff leaves (same parameter ids):
                            // workers sharing leaf tensors would consume each other's
                            // graph in backward.
                            let snapshot = shared.lock().expect("shared model").policy.valid();
                            w.policy = snapshot.train();
                            let (grads, st) = w.gradients()?;
                            let t = Instant::now();
                            {
                                let mut g = shared.lock().expect("shared model");
                                let p = std::mem::replace(&mut g.policy, Policy::placeholder());
                                g.policy = g.optim.step(lr, p, grads);
                                g.state.frames += w.cfg.unroll as u64;
                                g.state.updates += 1;
                                g.state.episodes += st.episodes;
                                g.state.successes += st.successes;
                            }
                            w.count(&st);
                            add(&mut sum, &st, t.elapsed().as_secs_f64());
                        }
                        Ok(sum)
                    })
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().expect("A3C worker panicked"))
                .collect()
        });
        let mut total = UpdateStats::default();
        for r in results {
            add(&mut total, &r?, 0.0);
        }
        Ok(total)
    }

    /// Counters of the shared model.
    pub fn state(&self) -> TrainState {
        self.shared.lock().expect("shared model").state.clone()
    }
    /// Record `score` as the best validation score so far (saved with the counters).
    pub fn set_best(&mut self, score: f64) {
        self.shared
            .lock()
            .expect("shared model")
            .state
            .best_val_success = Some(score);
    }

    /// The shared model's weights and counters (refuses non-finite weights).
    pub fn checkpoint(&self) -> Result<Checkpoint, TrainError> {
        let g = self.shared.lock().expect("shared model");
        let ck = Checkpoint::from_policy(&g.policy, g.state.clone());
        if let Some(name) = ck.first_non_finite() {
            return Err(TrainError::NonFinite {
                what: format!("weight tensor {name} has NaN/inf"),
                update: g.state.updates,
                frames: g.state.frames,
            });
        }
        Ok(ck)
    }

    /// Inference-mode copy of the shared policy.
    pub fn actor(&self) -> Policy {
        self.shared.lock().expect("shared model").policy.valid()
    }
}

fn add(sum: &mut UpdateStats, st: &UpdateStats, t_optim: f64) {
    sum.episodes += st.episodes;
    sum.successes += st.successes;
    sum.reward_sum += st.reward_sum;
    sum.found_sum += st.found_sum;
    sum.loss = st.loss;
    sum.grad_norm = st.grad_norm;
    sum.t_rollout += st.t_rollout;
    sum.t_rollout_pack += st.t_rollout_pack;
    sum.t_rollout_env += st.t_rollout_env;
    sum.t_forward += st.t_forward;
    sum.t_backward += st.t_backward;
    sum.t_optim += st.t_optim + t_optim;
}
