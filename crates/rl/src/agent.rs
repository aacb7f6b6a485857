//! Trained policies as agents: [`PolicyAgent`] plays navigation episodes (the baseline,
//! a [`navmem_agent::Agent`]) or explorations (the explorer, a
//! [`navmem_agent::Explorer`]) from the views it observes, one batch-1 forward per step
//! with the LSTM state carried across steps. Actions are sampled from the policy's
//! softmax as SAVN evaluates, or taken greedily (argmax) on request.

use burn::tensor::activation::softmax;
use burn::tensor::{Device, Tensor};
use navmem_agent::{Agent, AgentError, EpisodeContext, Explorer, Observation};
use navmem_data::embeddings::TargetEmbeddings;
use navmem_sim::Action;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::policy::{tensor2, Policy, PolicyInput, NUM_ACTIONS};

/// How a policy picks its action from the softmax.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActionChoice {
    /// Sample (SAVN's evaluation).
    Sample,
    /// Argmax.
    Greedy,
}

/// A trained policy driving an agent or an explorer.
pub struct PolicyAgent {
    name: String,
    policy: Policy,
    embeddings: Option<TargetEmbeddings>,
    choice: ActionChoice,
    device: Device,
    rng: ChaCha8Rng,
    target: Vec<f32>,
    prev: [f32; NUM_ACTIONS],
    h: Tensor<2>,
    c: Tensor<2>,
}

impl Clone for PolicyAgent {
    fn clone(&self) -> Self {
        PolicyAgent::new(
            &self.name,
            self.policy.clone(),
            self.embeddings.clone(),
            self.choice,
        )
    }
}

impl PolicyAgent {
    /// `policy` should be an inference copy (`Policy::valid()` or loaded on a plain
    /// device); the agent freezes it for acting with f16 LSTM weights
    /// ([`Policy::with_f16_acting`]; `NAVMEM_F32_ACTING=1` keeps f32). Navigation needs
    /// `embeddings`; the explorer has no target.
    pub fn new(
        name: &str,
        policy: Policy,
        embeddings: Option<TargetEmbeddings>,
        choice: ActionChoice,
    ) -> Self {
        let device = Device::flex();
        let hd = policy.config.hidden;
        // Clones (one per episode) keep the packed copies: pack once.
        let f32_acting = || std::env::var_os("NAVMEM_F32_ACTING").is_some_and(|v| v == "1");
        let frozen = matches!(
            policy.acting.as_deref(),
            Some(crate::policy::ActingLstm::F16 { .. })
        );
        let policy = if !frozen && !f32_acting() {
            policy.with_f16_acting()
        } else {
            policy
        };
        PolicyAgent {
            name: name.to_string(),
            policy,
            embeddings,
            choice,
            rng: ChaCha8Rng::seed_from_u64(0),
            target: Vec::new(),
            prev: [0.0; NUM_ACTIONS],
            h: Tensor::zeros([1, hd], &device),
            c: Tensor::zeros([1, hd], &device),
            device,
        }
    }

    /// Start an episode: the LSTM state and the previous action cleared, the action
    /// sampling seeded.
    pub fn reset(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self.prev = [0.0; NUM_ACTIONS];
        let hd = self.policy.config.hidden;
        self.h = Tensor::zeros([1, hd], &self.device);
        self.c = Tensor::zeros([1, hd], &self.device);
    }

    /// Start a navigation episode to `target`: an error names a target word the
    /// embeddings do not have.
    pub fn begin_navigation(&mut self, target: &str, seed: u64) -> Result<(), AgentError> {
        self.reset(seed);
        self.target = target_vector(&self.name, self.embeddings.as_ref(), target)?;
        Ok(())
    }

    /// [C, H, W] of the feature map the policy reads.
    pub fn feature_shape(&self) -> [usize; 3] {
        self.policy.config.feature_shape
    }

    /// Hint maps the policy takes per step (0 for the baseline and the explorer).
    pub fn num_hints(&self) -> usize {
        self.policy.config.num_hints()
    }

    /// One forward step on the view `features` (channels-last): the action probabilities.
    pub fn probabilities(&mut self, features: &[f32]) -> Vec<f32> {
        self.probabilities_with_hints(features, &[])
    }

    /// One forward step on the view `features` with `hints` as the hint maps (the memory
    /// policy; as many as the policy has hint inputs, each shaped like the view).
    pub fn probabilities_with_hints(&mut self, features: &[f32], hints: &[&[f32]]) -> Vec<f32> {
        let cfg = &self.policy.config;
        assert_eq!(
            hints.len(),
            cfg.num_hints(),
            "{}: the policy takes {} hint maps",
            self.name,
            cfg.num_hints()
        );
        let dev = &self.device;
        let shape = [cfg.positions(), cfg.channels()];
        assert_eq!(
            features.len(),
            shape[0] * shape[1],
            "{}: the policy takes views of {} x {} values (the caller checks the feature shape)",
            self.name,
            shape[0],
            shape[1]
        );
        let hint_maps = hints
            .iter()
            .map(|h| tensor2(h.to_vec(), shape, dev))
            .collect();
        let input = PolicyInput {
            features: tensor2(features.to_vec(), shape, dev),
            hints: hint_maps,
            target: cfg
                .has_target()
                .then(|| tensor2(self.target.clone(), [1, cfg.embed_dim], dev)),
            prev_action: tensor2(self.prev.to_vec(), [1, NUM_ACTIONS], dev),
            keep: None,
            masks: None,
        };
        let out = self.policy.forward(input, self.h.clone(), self.c.clone());
        self.h = out.h;
        self.c = out.c;
        let probs: Vec<f32> = softmax(out.logits, 1)
            .into_data()
            .try_to_vec::<f32>()
            .expect("f32");
        self.prev.copy_from_slice(&probs);
        probs
    }

    /// The action from the probabilities: sampled with this episode's stream, or the argmax.
    pub fn choose(&mut self, probs: &[f32]) -> Action {
        choose(self.choice, &mut self.rng, probs)
    }

    /// The same policy acting in `width` episodes at once (one batched forward per step):
    /// see [`PolicyBatch`].
    pub fn batch(&self, width: usize) -> PolicyBatch {
        PolicyBatch::new(
            &self.name,
            self.policy.clone(),
            self.embeddings.clone(),
            self.choice,
            width,
        )
    }
}

/// The embedding of `target` for the navigation policy `name`: an error names a target
/// word the embeddings do not have, or a policy without embeddings.
fn target_vector(
    name: &str,
    embeddings: Option<&TargetEmbeddings>,
    target: &str,
) -> Result<Vec<f32>, AgentError> {
    let emb = embeddings.ok_or_else(|| {
        AgentError::new(format!(
            "{name}: a navigation policy needs target embeddings"
        ))
    })?;
    Ok(emb
        .get(target)
        .map_err(|e| AgentError::new(format!("{name}: {e}")))?
        .to_vec())
}

/// The action from `probs`: sampled with `rng`, or the argmax.
fn choose(choice: ActionChoice, rng: &mut ChaCha8Rng, probs: &[f32]) -> Action {
    let i = match choice {
        ActionChoice::Greedy => probs
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map(|(i, _)| i)
            .unwrap_or(0),
        ActionChoice::Sample => {
            let u: f32 = rng.random();
            let mut acc = 0.0;
            let mut pick = probs.len() - 1;
            for (i, p) in probs.iter().enumerate() {
                acc += p;
                if u < acc {
                    pick = i;
                    break;
                }
            }
            pick
        }
    };
    Action::from_index(i).expect("six actions")
}

/// A navigation policy acting in many episodes at once: each step one forward of the
/// running episodes as a batch, each episode (slot) with its own LSTM state, previous
/// action and random stream seeded as [`PolicyAgent`] seeds it, so an episode's actions
/// are [`PolicyAgent`]'s up to the rounding of the batched products.
pub struct PolicyBatch {
    name: String,
    policy: Policy,
    embeddings: Option<TargetEmbeddings>,
    choice: ActionChoice,
    device: Device,
    slots: Vec<Slot>,
}

/// A copy with the same policy and width, its slots cleared.
impl Clone for PolicyBatch {
    fn clone(&self) -> Self {
        PolicyBatch::new(
            &self.name,
            self.policy.clone(),
            self.embeddings.clone(),
            self.choice,
            self.slots.len(),
        )
    }
}

impl PolicyBatch {
    /// `policy` (as for [`PolicyAgent::new`]) acting in `width` episodes at once.
    pub fn new(
        name: &str,
        policy: Policy,
        embeddings: Option<TargetEmbeddings>,
        choice: ActionChoice,
        width: usize,
    ) -> Self {
        let hd = policy.config.hidden;
        PolicyBatch {
            name: name.to_string(),
            policy,
            embeddings,
            choice,
            device: Device::flex(),
            slots: (0..width.max(1)).map(|_| Slot::new(hd)).collect(),
        }
    }
}

/// One episode's state in a [`PolicyBatch`].
struct Slot {
    rng: ChaCha8Rng,
    target: Vec<f32>,
    prev: [f32; NUM_ACTIONS],
    h: Vec<f32>,
    c: Vec<f32>,
}

impl Slot {
    /// A new episode seeded by `seed`: the LSTM state and the previous action cleared.
    fn reset(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self.prev = [0.0; NUM_ACTIONS];
        self.h.fill(0.0);
        self.c.fill(0.0);
    }

    /// A slot before its first episode (`hd`: the LSTM's size).
    fn new(hd: usize) -> Self {
        Slot {
            rng: ChaCha8Rng::seed_from_u64(0),
            target: Vec::new(),
            prev: [0.0; NUM_ACTIONS],
            h: vec![0.0; hd],
            c: vec![0.0; hd],
        }
    }
}

impl navmem_agent::BatchAgent for PolicyBatch {
    fn name(&self) -> &str {
        &self.name
    }

    fn begin(&mut self, slot: usize, ctx: &EpisodeContext) -> Result<(), AgentError> {
        self.begin_navigation(slot, ctx.target, ctx.seed)
    }

    fn act(&mut self, slots: &[usize], obs: &[Observation]) -> Vec<Action> {
        self.step(slots, obs)
    }
}

/// The explorer (a policy without the target branch) in many explorations at once.
impl navmem_agent::BatchExplorer for PolicyBatch {
    fn name(&self) -> &str {
        &self.name
    }

    fn begin(&mut self, slot: usize, seed: u64) -> Result<(), AgentError> {
        let s = self.slot(slot)?;
        s.reset(seed);
        s.target.clear();
        Ok(())
    }

    fn act(&mut self, slots: &[usize], obs: &[Observation]) -> Vec<Action> {
        self.step(slots, obs)
    }
}

impl PolicyBatch {
    /// Slot `k`, or an error naming it.
    fn slot(&mut self, k: usize) -> Result<&mut Slot, AgentError> {
        let n = self.slots.len();
        self.slots
            .get_mut(k)
            .ok_or_else(|| AgentError::new(format!("{}: slot {k} of {n}", self.name)))
    }

    /// One batched forward for the episodes in `slots`: their actions.
    fn step(&mut self, slots: &[usize], obs: &[Observation]) -> Vec<Action> {
        let views: Vec<&[f32]> = obs.iter().map(|o| &o.view.features[..]).collect();
        let probs = self.probabilities(slots, &views, &[]);
        slots
            .iter()
            .zip(probs.chunks(NUM_ACTIONS))
            .map(|(&k, p)| self.choose(k, p))
            .collect()
    }

    /// Start a navigation episode to `target` in `slot`, seeded as [`PolicyAgent`] seeds
    /// it; an error names a target word the embeddings do not have or a slot out of range.
    pub fn begin_navigation(
        &mut self,
        slot: usize,
        target: &str,
        seed: u64,
    ) -> Result<(), AgentError> {
        let target = target_vector(&self.name, self.embeddings.as_ref(), target)?;
        let s = self.slot(slot)?;
        s.reset(seed);
        s.target = target;
        Ok(())
    }

    /// Hint maps the policy takes per step (0 for the baseline and the explorer).
    pub fn num_hints(&self) -> usize {
        self.policy.config.num_hints()
    }

    /// One batched forward step of the episodes in `slots` on their views `views[i]`
    /// (channels-last) with the hint maps `hints[i]` (as many as the policy has hint
    /// inputs; empty rows for a policy without them): the action probabilities, six per
    /// slot in the order of `slots`. Each slot's LSTM state and previous action advance as
    /// [`PolicyAgent::probabilities_with_hints`] advances its own.
    pub fn probabilities(
        &mut self,
        slots: &[usize],
        views: &[&[f32]],
        hints: &[Vec<&[f32]>],
    ) -> Vec<f32> {
        let cfg = &self.policy.config;
        let (b, hd, dev) = (slots.len(), cfg.hidden, &self.device);
        let kh = cfg.num_hints();
        let per = cfg.positions() * cfg.channels();
        let mut feats = Vec::with_capacity(b * per);
        let mut hint_rows = vec![Vec::with_capacity(b * per); kh];
        let (mut target, mut prev) = (Vec::new(), Vec::with_capacity(b * NUM_ACTIONS));
        let (mut h, mut c) = (Vec::with_capacity(b * hd), Vec::with_capacity(b * hd));
        for (j, (&k, v)) in slots.iter().zip(views).enumerate() {
            assert_eq!(
                v.len(),
                per,
                "{}: the policy takes views of {per} values (the caller checks the feature shape)",
                self.name
            );
            feats.extend_from_slice(v);
            if kh > 0 {
                let hs = &hints[j];
                assert_eq!(
                    hs.len(),
                    kh,
                    "{}: the policy takes {kh} hint maps",
                    self.name
                );
                for (rows, m) in hint_rows.iter_mut().zip(hs) {
                    assert_eq!(
                        m.len(),
                        per,
                        "{}: hint maps are shaped like views",
                        self.name
                    );
                    rows.extend_from_slice(m);
                }
            }
            let s = &self.slots[k];
            target.extend_from_slice(&s.target);
            prev.extend_from_slice(&s.prev);
            h.extend_from_slice(&s.h);
            c.extend_from_slice(&s.c);
        }
        let shape = [b * cfg.positions(), cfg.channels()];
        let input = PolicyInput {
            features: tensor2(feats, shape, dev),
            hints: hint_rows
                .into_iter()
                .map(|r| tensor2(r, shape, dev))
                .collect(),
            target: cfg
                .has_target()
                .then(|| tensor2(target, [b, cfg.embed_dim], dev)),
            prev_action: tensor2(prev, [b, NUM_ACTIONS], dev),
            keep: None,
            masks: None,
        };
        let out = self
            .policy
            .forward(input, tensor2(h, [b, hd], dev), tensor2(c, [b, hd], dev));
        let rows = |t: Tensor<2>| t.into_data().try_to_vec::<f32>().expect("f32");
        let (h, c) = (rows(out.h), rows(out.c));
        let probs = rows(softmax(out.logits, 1));
        for (j, &k) in slots.iter().enumerate() {
            let s = &mut self.slots[k];
            s.h.copy_from_slice(&h[j * hd..(j + 1) * hd]);
            s.c.copy_from_slice(&c[j * hd..(j + 1) * hd]);
            s.prev
                .copy_from_slice(&probs[j * NUM_ACTIONS..(j + 1) * NUM_ACTIONS]);
        }
        probs
    }

    /// The action of the episode in `slot` from its probabilities: sampled with its own
    /// stream, or the argmax.
    pub fn choose(&mut self, slot: usize, probs: &[f32]) -> Action {
        choose(self.choice, &mut self.slots[slot].rng, probs)
    }
}

impl Agent for PolicyAgent {
    fn name(&self) -> &str {
        &self.name
    }
    fn begin(&mut self, ctx: &EpisodeContext) -> Result<(), AgentError> {
        self.begin_navigation(ctx.target, ctx.seed)
    }
    fn act(&mut self, obs: &Observation) -> Action {
        let p = self.probabilities(&obs.view.features);
        self.choose(&p)
    }
}

impl Explorer for PolicyAgent {
    fn name(&self) -> &str {
        &self.name
    }
    fn begin(&mut self, seed: u64) -> Result<(), AgentError> {
        self.reset(seed);
        self.target.clear();
        Ok(())
    }
    fn act(&mut self, obs: &Observation) -> Action {
        let p = self.probabilities(&obs.view.features);
        self.choose(&p)
    }
}
