//! The SAVN baseline policy (the non-adaptive A3C model of conventions.md), written for
//! speed on CPU:
//!
//! - image branch: 1x1 conv C -> 64, ReLU, dropout 0.25;
//! - target branch: embedding (E) -> linear 64, ReLU, tiled over H x W;
//! - previous-action branch: previous step's action probabilities (6) -> linear 10, ReLU,
//!   tiled over H x W;
//! - concatenation (138 channels) -> 1x1 conv to 64, ReLU, dropout, flatten (64 H W);
//! - LSTMCell(64 H W, 512) -> actor linear(512, 6) and critic linear(512, 1).
//!
//! Optional hint branch (for the memory policy): K extra feature maps of the same
//! shape as the image, each through a 1x1 conv C -> 64 + ReLU + dropout (weights shared by
//! the K hints or one conv each), concatenated before the 1x1 fusion conv.
//!
//! Implementation notes (same function, cheaper arithmetic):
//! - Features are channels-last rows `[N * H * W, C]`, so every 1x1 conv is one matmul.
//! - The tiled target / action channels are constant over H x W, so their share of the
//!   fusion conv is computed once per sample (`[N, 64]`) and broadcast-added, instead of
//!   tiling 74 channels and convolving them 49 times.
//! - The flatten is position-major (`p * 64 + c`), torch's is channel-major (`c * 49 + p`):
//!   the LSTM input weights differ by a fixed row permutation only.
//! - The LSTM input projection of the whole unroll is ONE matmul (`x @ W_ih` for T x B
//!   rows); each step does one `h @ W_hh` with the four gates fused (torch order i, f, g, o).
//! - Dropout masks are inputs (drawn by the caller), so the training pass replays exactly
//!   the masks the acting pass used; no mask means evaluation mode.

use std::collections::BTreeMap;

use burn::module::{Module, Param, ParamId};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor, TensorData};
use navmem_nn::compact::to_named;
use navmem_nn::weights::{NamedTensor, WeightMap};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::lstm::LstmTrace;
use crate::packed::{PackedF16, PackedF32};

/// Number of actions (SAVN's order).
pub const NUM_ACTIONS: usize = 6;

/// How the K hint maps are processed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct HintConfig {
    /// Number of hint feature maps (the memory policy: 3).
    pub count: usize,
    /// One 1x1 conv shared by all hints (else one conv per hint).
    pub shared: bool,
}

/// Architecture of the policy.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PolicyConfig {
    /// [C, H, W] of one state's features (default encoder 32x7x7; SAVN ResNet-18 512x7x7).
    pub feature_shape: [usize; 3],
    /// Target embedding size (built-in GloVe 50; SAVN 300).
    pub embed_dim: usize,
    /// Channels of the image branch's 1x1 conv (SAVN: 64).
    pub image_channels: usize,
    /// Channels of the target-embedding branch (0: no target branch, as the explorer).
    pub target_channels: usize,
    /// Channels of the previous-action branch (SAVN: 10).
    pub action_channels: usize,
    /// Output channels of the fusion 1x1 conv (SAVN: 64).
    pub fused_channels: usize,
    /// Size of the LSTM's hidden and cell state (SAVN: 512).
    pub hidden: usize,
    /// Dropout probability after the image, hint and fusion convs in training (SAVN: 0.25).
    pub dropout: f32,
    /// Extra hint branch; `None` for the baseline.
    pub hints: Option<HintConfig>,
}

impl Default for PolicyConfig {
    fn default() -> Self {
        PolicyConfig {
            feature_shape: [32, 7, 7],
            embed_dim: 50,
            image_channels: 64,
            target_channels: 64,
            action_channels: 10,
            fused_channels: 64,
            hidden: 512,
            dropout: 0.25,
            hints: None,
        }
    }
}

impl PolicyConfig {
    /// The exact SAVN network: 512x7x7 ResNet-18 features, 300-d GloVe.
    pub fn savn() -> Self {
        PolicyConfig {
            feature_shape: [512, 7, 7],
            embed_dim: 300,
            ..Default::default()
        }
    }
    /// The exploration policy: the baseline without the target branch.
    pub fn explorer() -> Self {
        PolicyConfig {
            embed_dim: 0,
            target_channels: 0,
            ..Default::default()
        }
    }
    /// An error naming the first field that cannot make a network (a zero size, a
    /// dropout outside [0, 1), a target branch without embeddings, more than 16 hints).
    pub fn validate(&self) -> Result<(), String> {
        let sizes = [
            ("feature_shape[0]", self.feature_shape[0]),
            ("feature_shape[1]", self.feature_shape[1]),
            ("feature_shape[2]", self.feature_shape[2]),
            ("image_channels", self.image_channels),
            ("action_channels", self.action_channels),
            ("fused_channels", self.fused_channels),
            ("hidden", self.hidden),
        ];
        for (name, v) in sizes {
            if v == 0 || v > 1 << 16 {
                return Err(format!("policy.{name} = {v} (must be 1..=65536)"));
            }
        }
        if !(0.0..1.0).contains(&self.dropout) {
            return Err(format!(
                "policy.dropout = {} (must be in [0, 1))",
                self.dropout
            ));
        }
        if self.has_target() != (self.embed_dim > 0) || self.embed_dim > 1 << 16 {
            return Err(format!(
                "policy.embed_dim = {} with target_channels = {} (both zero, or both set)",
                self.embed_dim, self.target_channels
            ));
        }
        if let Some(h) = self.hints {
            if h.count == 0 || h.count > 16 {
                return Err(format!("policy.hints.count = {} (must be 1..=16)", h.count));
            }
        }
        Ok(())
    }

    /// Whether the network has the target-embedding branch.
    pub fn has_target(&self) -> bool {
        self.target_channels > 0
    }
    /// H * W.
    pub fn positions(&self) -> usize {
        self.feature_shape[1] * self.feature_shape[2]
    }
    /// Channels C of one state's features.
    pub fn channels(&self) -> usize {
        self.feature_shape[0]
    }
    /// Number of hint maps K (0 without the hint branch).
    pub fn num_hints(&self) -> usize {
        self.hints.map_or(0, |h| h.count)
    }
    /// Input channels of the fusion conv: image + hints + target + action.
    pub fn fusion_in(&self) -> usize {
        self.image_channels * (1 + self.num_hints()) + self.target_channels + self.action_channels
    }
    /// Input size of the LSTM: fused channels x H x W.
    pub fn lstm_in(&self) -> usize {
        self.fused_channels * self.positions()
    }
}

/// The policy's parameters. Weights are stored `[in, out]` (x @ W); biases 1-D.
#[derive(Module, Debug)]
pub struct Policy {
    /// Image 1x1 conv weights `[C, image_channels]`.
    pub conv1_w: Param<Tensor<2>>,
    /// Image 1x1 conv bias.
    pub conv1_b: Param<Tensor<1>>,
    /// Hint convs: none, one (shared) or K.
    pub hint_w: Vec<Param<Tensor<2>>>,
    /// Hint conv biases, one per hint conv.
    pub hint_b: Vec<Param<Tensor<1>>>,
    /// Target branch; `None` when `target_channels == 0` (the explorer has no target).
    pub glove_w: Option<Param<Tensor<2>>>,
    /// Target branch bias.
    pub glove_b: Option<Param<Tensor<1>>>,
    /// Previous-action branch weights `[6, action_channels]`.
    pub action_w: Param<Tensor<2>>,
    /// Previous-action branch bias.
    pub action_b: Param<Tensor<1>>,
    /// Rows: image channels, then each hint's channels, then target, then action.
    pub point_w: Param<Tensor<2>>,
    /// Fusion 1x1 conv bias.
    pub point_b: Param<Tensor<1>>,
    /// `[64 H W, 4 * hidden]`, gates i, f, g, o.
    pub w_ih: Param<Tensor<2>>,
    /// `[hidden, 4 * hidden]`, gates i, f, g, o.
    pub w_hh: Param<Tensor<2>>,
    /// b_ih + b_hh (one bias: they only ever appear summed).
    pub lstm_b: Param<Tensor<1>>,
    /// Actor head weights `[hidden, 6]`: the action logits.
    pub actor_w: Param<Tensor<2>>,
    /// Actor head bias.
    pub actor_b: Param<Tensor<1>>,
    /// Critic head weights `[hidden, 1]`: the state value.
    pub critic_w: Param<Tensor<2>>,
    /// Critic head bias.
    pub critic_b: Param<Tensor<1>>,
    /// The architecture (not a parameter).
    #[module(skip)]
    pub config: PolicyConfig,
    /// Packed copies of the LSTM weights for acting: f16 for the batch-1 steps of frozen
    /// policies (evaluated agents, [`Policy::with_f16_acting`]), f32 for a trainer's
    /// rollout ([`Policy::with_few_row_acting`]).
    #[module(skip)]
    pub acting: Option<std::sync::Arc<ActingLstm>>,
}

/// Packed copies of the LSTM weights for acting (see [`crate::packed`]).
#[derive(Debug)]
pub enum ActingLstm {
    /// f16 copies for the one-row steps of a frozen policy ([`Policy::with_f16_acting`]).
    F16 {
        /// Input-to-hidden weights.
        w_ih: PackedF16,
        /// Hidden-to-hidden weights.
        w_hh: PackedF16,
    },
    /// f32 copies for steps of a few rows, a trainer's rollout
    /// ([`Policy::with_few_row_acting`]).
    FewRows(FewRowLstm),
}

/// The LSTM weights packed for products of a few rows ([`Policy::with_few_row_acting`]).
#[derive(Debug)]
pub struct FewRowLstm {
    /// Input-to-hidden weights.
    pub w_ih: PackedF32,
    /// Hidden-to-hidden weights.
    pub w_hh: PackedF32,
}

/// How [`Policy::forward_lstm`] runs the LSTM.
#[derive(Clone, Copy)]
enum LstmRun<'a> {
    /// Compute it.
    Compute,
    /// Compute it and return its trace (few-row acting only).
    Trace,
    /// Take its forward from a trace.
    Replay(&'a LstmTrace),
}

/// One packed weight matrix a product can use.
#[derive(Clone, Copy)]
enum Packed<'a> {
    F16(&'a PackedF16),
    F32(&'a PackedF32),
}

/// Inputs of one forward pass over N = T x B frames, time-major (row `t * B + b`).
pub struct PolicyInput {
    /// `[N * H * W, C]` channels-last features.
    pub features: Tensor<2>,
    /// K tensors like `features`.
    pub hints: Vec<Tensor<2>>,
    /// `[N, E]`; `None` for a policy without the target branch.
    pub target: Option<Tensor<2>>,
    /// `[N, 6]` previous action probabilities.
    pub prev_action: Tensor<2>,
    /// `[N, 1]`: 0 where an episode starts at this frame (the hidden state is zeroed
    /// before the step), else 1. `None`: no resets inside the unroll.
    pub keep: Option<Tensor<2>>,
    /// Dropout masks (values 0 or 1 / keep-probability); `None` = evaluation mode.
    pub masks: Option<DropoutMasks>,
}

/// Dropout masks of one forward pass.
pub struct DropoutMasks {
    /// `[N * H * W, 64]` after the image conv.
    pub image: Tensor<2>,
    /// One per hint, like `image`.
    pub hints: Vec<Tensor<2>>,
    /// `[N * H * W, 64]` after the fusion conv.
    pub fused: Tensor<2>,
}

/// Host-side dropout masks for N frames, to replay in the training pass.
#[derive(Debug, Clone, Default)]
pub struct HostMasks {
    /// Masks after the image conv, `[N * H * W * image_channels]`.
    pub image: Vec<f32>,
    /// One per hint, like `image`.
    pub hints: Vec<Vec<f32>>,
    /// Masks after the fusion conv, `[N * H * W * fused_channels]`.
    pub fused: Vec<f32>,
}

impl HostMasks {
    /// Fresh Bernoulli masks for `n` frames.
    pub fn draw(cfg: &PolicyConfig, n: usize, rng: &mut ChaCha8Rng) -> Self {
        let keep = 1.0 - cfg.dropout;
        let scale = 1.0 / keep;
        // Each element keeps its unit when `rng.random::<f32>() < keep`; the f32 is the top
        // 24 bits of one u32 of the stream, so the u32s are drawn in one block (the same
        // stream, several times faster than one at a time) and compared without branches.
        let mut bits = Vec::new();
        let mut gen = |len: usize| -> Vec<f32> {
            bits.resize(len, 0u32);
            rng.fill(&mut bits[..]);
            bits.iter()
                .map(|&u| {
                    let uniform = (u >> 8) as f32 * (1.0 / (1u32 << 24) as f32);
                    f32::from(u8::from(uniform < keep)) * scale
                })
                .collect()
        };
        let p = cfg.positions();
        let image = gen(n * p * cfg.image_channels);
        let hints = (0..cfg.num_hints())
            .map(|_| gen(n * p * cfg.image_channels))
            .collect();
        let fused = gen(n * p * cfg.fused_channels);
        HostMasks {
            image,
            hints,
            fused,
        }
    }

    /// Append another set (the next time step).
    pub fn extend(&mut self, o: &HostMasks) {
        self.image.extend_from_slice(&o.image);
        if self.hints.is_empty() {
            self.hints = vec![Vec::new(); o.hints.len()];
        }
        for (a, b) in self.hints.iter_mut().zip(&o.hints) {
            a.extend_from_slice(b);
        }
        self.fused.extend_from_slice(&o.fused);
    }

    /// The masks as device tensors for `n` frames.
    pub fn to_device(&self, cfg: &PolicyConfig, n: usize, device: &Device) -> DropoutMasks {
        let rows = n * cfg.positions();
        DropoutMasks {
            image: tensor2(self.image.clone(), [rows, cfg.image_channels], device),
            hints: self
                .hints
                .iter()
                .map(|h| tensor2(h.clone(), [rows, cfg.image_channels], device))
                .collect(),
            fused: tensor2(self.fused.clone(), [rows, cfg.fused_channels], device),
        }
    }
}

/// Outputs of a forward pass.
pub struct PolicyOutput {
    /// `[N, 6]`.
    pub logits: Tensor<2>,
    /// `[N]`.
    pub values: Tensor<1>,
    /// Final hidden and cell state, `[B, hidden]`.
    pub h: Tensor<2>,
    /// Final cell state, `[B, hidden]`.
    pub c: Tensor<2>,
}

/// A 2-D tensor from host values.
pub fn tensor2(v: Vec<f32>, shape: [usize; 2], device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(v, shape), device)
}

fn tensor1(v: Vec<f32>, device: &Device) -> Tensor<1> {
    let n = v.len();
    Tensor::from_data(TensorData::new(v, [n]), device)
}

fn uniform(rng: &mut ChaCha8Rng, n: usize, bound: f32) -> Vec<f32> {
    (0..n)
        .map(|_| (rng.random::<f32>() * 2.0 - 1.0) * bound)
        .collect()
}

fn normal(rng: &mut ChaCha8Rng) -> f32 {
    // Box-Muller.
    let u1: f32 = rng.random::<f32>().max(1e-12);
    let u2: f32 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f32::consts::PI * u2).cos()
}

/// SAVN's `weights_init`: Xavier-uniform `[in, out]` weights, zero biases.
fn xavier(
    rng: &mut ChaCha8Rng,
    fan_in: usize,
    fan_out: usize,
    gain: f32,
    device: &Device,
) -> (Param<Tensor<2>>, Param<Tensor<1>>) {
    let bound = gain * (6.0 / (fan_in + fan_out) as f32).sqrt();
    (
        Param::from_tensor(tensor2(
            uniform(rng, fan_in * fan_out, bound),
            [fan_in, fan_out],
            device,
        )),
        Param::from_tensor(tensor1(vec![0.0; fan_out], device)),
    )
}

/// SAVN's `norm_col_init`: Gaussian weights, each output unit's weight vector scaled to
/// norm `std`; zero bias.
fn norm_col(
    rng: &mut ChaCha8Rng,
    fan_in: usize,
    fan_out: usize,
    std: f32,
    device: &Device,
) -> (Param<Tensor<2>>, Param<Tensor<1>>) {
    let mut w: Vec<f32> = (0..fan_in * fan_out).map(|_| normal(rng)).collect();
    for o in 0..fan_out {
        let n: f32 = (0..fan_in)
            .map(|i| w[i * fan_out + o].powi(2))
            .sum::<f32>()
            .sqrt();
        for i in 0..fan_in {
            w[i * fan_out + o] *= std / n.max(1e-12);
        }
    }
    (
        Param::from_tensor(tensor2(w, [fan_in, fan_out], device)),
        Param::from_tensor(tensor1(vec![0.0; fan_out], device)),
    )
}

impl Policy {
    /// SAVN's initialisation (Xavier-uniform convs / linears with zero biases, the image conv
    /// scaled by the ReLU gain, actor columns of norm 0.01, critic of norm 1, LSTM weights
    /// uniform +-1/sqrt(hidden) with zero biases), deterministic from `seed`.
    pub fn init(cfg: &PolicyConfig, seed: u64, device: &Device) -> Self {
        use rand::SeedableRng;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let c = cfg.channels();
        let (conv1_w, conv1_b) = xavier(&mut rng, c, cfg.image_channels, 2f32.sqrt(), device);
        let n_hint_convs = match cfg.hints {
            None => 0,
            Some(h) if h.shared => 1,
            Some(h) => h.count,
        };
        let (mut hint_w, mut hint_b) = (Vec::new(), Vec::new());
        for _ in 0..n_hint_convs {
            let (w, b) = xavier(&mut rng, c, cfg.image_channels, 2f32.sqrt(), device);
            hint_w.push(w);
            hint_b.push(b);
        }
        let (glove_w, glove_b) = if cfg.has_target() {
            let (w, b) = xavier(&mut rng, cfg.embed_dim, cfg.target_channels, 1.0, device);
            (Some(w), Some(b))
        } else {
            (None, None)
        };
        let (action_w, action_b) = xavier(&mut rng, NUM_ACTIONS, cfg.action_channels, 1.0, device);
        let (point_w, point_b) = xavier(&mut rng, cfg.fusion_in(), cfg.fused_channels, 1.0, device);
        let hd = cfg.hidden;
        let k = 1.0 / (hd as f32).sqrt();
        let w_ih = Param::from_tensor(tensor2(
            uniform(&mut rng, cfg.lstm_in() * 4 * hd, k),
            [cfg.lstm_in(), 4 * hd],
            device,
        ));
        let w_hh = Param::from_tensor(tensor2(
            uniform(&mut rng, hd * 4 * hd, k),
            [hd, 4 * hd],
            device,
        ));
        let lstm_b = Param::from_tensor(tensor1(vec![0.0; 4 * hd], device));
        let (actor_w, actor_b) = norm_col(&mut rng, hd, NUM_ACTIONS, 0.01, device);
        let (critic_w, critic_b) = norm_col(&mut rng, hd, 1, 1.0, device);
        Policy {
            conv1_w,
            conv1_b,
            hint_w,
            hint_b,
            glove_w,
            glove_b,
            action_w,
            action_b,
            point_w,
            point_b,
            w_ih,
            w_hh,
            lstm_b,
            actor_w,
            actor_b,
            critic_w,
            critic_b,
            config: cfg.clone(),
            acting: None,
        }
    }

    /// This policy (a baseline: no hints) with a hint branch added that changes nothing
    /// yet: the hint convs start as copies of the image conv ("processed like the current
    /// image") and the hints' rows of the fusion conv start at zero, so the new policy acts
    /// exactly like this one until training gives the hints weight. Every parameter gets a
    /// fresh id (a new module for the optimiser).
    pub fn with_hint_branch(&self, hints: HintConfig) -> Result<Policy, String> {
        if self.config.hints.is_some() {
            return Err("the policy already has a hint branch".into());
        }
        if hints.count == 0 {
            return Err("a hint branch needs at least one hint".into());
        }
        let cfg = PolicyConfig {
            hints: Some(hints),
            ..self.config.clone()
        };
        // Detached copies: new leaves for the autodiff graph.
        let fresh2 = |p: &Param<Tensor<2>>| Param::from_tensor(p.val().detach());
        let fresh1 = |p: &Param<Tensor<1>>| Param::from_tensor(p.val().detach());
        let convs = if hints.shared { 1 } else { hints.count };
        let ic = cfg.image_channels;
        let pw = self.point_w.val().detach();
        let [rows, fc] = pw.dims();
        let zeros = Tensor::<2>::zeros([ic * hints.count, fc], &pw.device());
        let point_w = Tensor::cat(
            vec![
                pw.clone().slice([0..ic, 0..fc]),
                zeros,
                pw.slice([ic..rows, 0..fc]),
            ],
            0,
        );
        Ok(Policy {
            conv1_w: fresh2(&self.conv1_w),
            conv1_b: fresh1(&self.conv1_b),
            hint_w: (0..convs).map(|_| fresh2(&self.conv1_w)).collect(),
            hint_b: (0..convs).map(|_| fresh1(&self.conv1_b)).collect(),
            glove_w: self.glove_w.as_ref().map(fresh2),
            glove_b: self.glove_b.as_ref().map(fresh1),
            action_w: fresh2(&self.action_w),
            action_b: fresh1(&self.action_b),
            point_w: Param::from_tensor(point_w.detach()),
            point_b: fresh1(&self.point_b),
            w_ih: fresh2(&self.w_ih),
            w_hh: fresh2(&self.w_hh),
            lstm_b: fresh1(&self.lstm_b),
            actor_w: fresh2(&self.actor_w),
            actor_b: fresh1(&self.actor_b),
            critic_w: fresh2(&self.critic_w),
            critic_b: fresh1(&self.critic_b),
            config: cfg,
            acting: None,
        })
    }

    /// This policy, frozen for acting: batch-1 forwards multiply by f16 copies of the LSTM
    /// weights (half the bytes to stream per step; exact for the f16 checkpoints, see
    /// [`crate::packed`]). Only for a policy whose weights no longer change: the copies are
    /// not updated by training.
    pub fn with_f16_acting(mut self) -> Self {
        let pack = |p: &Param<Tensor<2>>| {
            let t = p.val();
            let [k, n] = t.dims();
            PackedF16::pack(
                &t.into_data().try_to_vec::<f32>().expect("f32 weights"),
                k,
                n,
            )
        };
        self.acting = Some(std::sync::Arc::new(ActingLstm::F16 {
            w_ih: pack(&self.w_ih),
            w_hh: pack(&self.w_hh),
        }));
        self
    }

    /// This policy with packed f32 copies of the LSTM's weights for forwards of 2 to
    /// [`crate::packed::MAX_FEW_ROWS`] rows outside autodiff: a trainer's batched acting
    /// steps (its rollout). The input product multiplies by the packed `W_ih` and the
    /// steps run as [`crate::lstm::unroll_prepacked`] with the packed `W_hh`, whose
    /// products are those of the training pass's [`crate::lstm::unroll`]. The results
    /// equal the plain forward's up to the order of the sums (one FMA chain per output,
    /// [`PackedF32`]). The copies are not updated by training: pack fresh ones for each
    /// rollout. `reuse`: copies taken back from an earlier rollout
    /// ([`Policy::take_few_row_acting`]) whose buffers are written over.
    pub fn with_few_row_acting(mut self, reuse: Option<FewRowLstm>) -> Self {
        let (old_ih, old_hh) = match reuse {
            Some(FewRowLstm { w_ih, w_hh }) => (Some(w_ih), Some(w_hh)),
            None => (None, None),
        };
        let pack = |p: &Param<Tensor<2>>, old| {
            let t = p.val();
            let [k, n] = t.dims();
            let data = t.into_data();
            PackedF32::pack(data.as_slice::<f32>().expect("f32 weights"), k, n, old)
        };
        self.acting = Some(std::sync::Arc::new(ActingLstm::FewRows(FewRowLstm {
            w_ih: pack(&self.w_ih, old_ih),
            w_hh: pack(&self.w_hh, old_hh),
        })));
        self
    }

    /// The packed copies of [`Policy::with_few_row_acting`], if this policy holds the only
    /// reference to them.
    pub fn take_few_row_acting(&mut self) -> Option<FewRowLstm> {
        match std::sync::Arc::try_unwrap(self.acting.take()?) {
            Ok(ActingLstm::FewRows(w)) => Some(w),
            Ok(other) => {
                self.acting = Some(std::sync::Arc::new(other));
                None
            }
            Err(shared) => {
                self.acting = Some(shared);
                None
            }
        }
    }

    /// A tiny stand-in (to move the real policy through the optimiser by value).
    pub fn placeholder() -> Self {
        let cfg = PolicyConfig {
            feature_shape: [1, 1, 1],
            embed_dim: 1,
            image_channels: 1,
            target_channels: 1,
            action_channels: 1,
            fused_channels: 1,
            hidden: 1,
            ..Default::default()
        };
        Policy::init(&cfg, 0, &Device::flex())
    }

    /// Forward over N = T x B frames (time-major) from the state `(h0, c0)` of `[B, hidden]`.
    pub fn forward(&self, x: PolicyInput, h0: Tensor<2>, c0: Tensor<2>) -> PolicyOutput {
        self.forward_lstm(x, h0, c0, LstmRun::Compute).0
    }

    /// [`Policy::forward`], also returning what it computed of the LSTM when it ran on the
    /// packed copies of [`Policy::with_few_row_acting`] (2 to
    /// [`crate::packed::MAX_FEW_ROWS`] rows, no autodiff): a rollout's acting step keeps
    /// it for the training pass over the same frames ([`Policy::forward_replaying`]).
    pub fn forward_traced(
        &self,
        x: PolicyInput,
        h0: Tensor<2>,
        c0: Tensor<2>,
    ) -> (PolicyOutput, Option<LstmTrace>) {
        self.forward_lstm(x, h0, c0, LstmRun::Trace)
    }

    /// [`Policy::forward`] on frames whose LSTM forward `trace` already holds (acting
    /// steps of [`Policy::forward_traced`] with these weights, inputs, dropout masks and
    /// starting state, appended in time order): the image and fusion layers and the heads
    /// are computed, the LSTM's input product and recurrence are taken from the trace, and
    /// the gradients are those of [`Policy::forward`]. Debug builds check the trace
    /// against a fresh computation.
    pub fn forward_replaying(
        &self,
        x: PolicyInput,
        h0: Tensor<2>,
        c0: Tensor<2>,
        trace: &LstmTrace,
    ) -> PolicyOutput {
        self.forward_lstm(x, h0, c0, LstmRun::Replay(trace)).0
    }

    fn forward_lstm(
        &self,
        x: PolicyInput,
        h0: Tensor<2>,
        c0: Tensor<2>,
        run: LstmRun<'_>,
    ) -> (PolicyOutput, Option<LstmTrace>) {
        let cfg = &self.config;
        let [b, hd] = h0.dims();
        let n = x.prev_action.dims()[0];
        let t_len = n / b;
        assert_eq!(t_len * b, n, "frames are not a multiple of the batch");
        let p = cfg.positions();
        let ic = cfg.image_channels;
        let fc = cfg.fused_channels;
        let kh = cfg.num_hints();

        // Image branch: 1x1 conv as a matmul over channels-last rows.
        let mut img =
            relu(x.features.matmul(self.conv1_w.val()) + self.conv1_b.val().unsqueeze_dim(0));
        if let Some(m) = &x.masks {
            img = img * m.image.clone();
        }
        // The fusion conv's weight, sliced per branch (each slice keeps its gradient).
        let pw = self.point_w.val();
        let mut fused = img.matmul(pw.clone().slice([0..ic, 0..fc]));
        // Hint branch.
        for (i, hint) in x.hints.into_iter().enumerate() {
            let j = if self.hint_w.len() == 1 { 0 } else { i };
            let mut hv =
                relu(hint.matmul(self.hint_w[j].val()) + self.hint_b[j].val().unsqueeze_dim(0));
            if let Some(m) = &x.masks {
                hv = hv * m.hints[i].clone();
            }
            let r0 = ic * (1 + i);
            fused = fused + hv.matmul(pw.clone().slice([r0..r0 + ic, 0..fc]));
        }
        // Target and previous-action branches: constant over H x W, so their part of the
        // fusion conv is computed per frame and broadcast.
        let av =
            relu(x.prev_action.matmul(self.action_w.val()) + self.action_b.val().unsqueeze_dim(0));
        let r_t = ic * (1 + kh);
        let r_a = r_t + cfg.target_channels;
        let mut ctx = av.matmul(pw.clone().slice([r_a..r_a + cfg.action_channels, 0..fc]))
            + self.point_b.val().unsqueeze_dim(0);
        if let (Some(gw), Some(gb)) = (&self.glove_w, &self.glove_b) {
            let target = x
                .target
                .expect("a policy with a target branch needs the target input");
            let tv = relu(target.matmul(gw.val()) + gb.val().unsqueeze_dim(0));
            ctx = ctx + tv.matmul(pw.slice([r_t..r_a, 0..fc]));
        }
        let fused3: Tensor<3> = fused.reshape([n, p, fc]) + ctx.unsqueeze_dim::<3>(1);
        let mut fused = relu(fused3).reshape([n * p, fc]);
        if let Some(m) = &x.masks {
            fused = fused * m.fused.clone();
        }
        let xin = fused.reshape([n, p * fc]);

        // LSTM: one input projection for all T steps, one fused-gate matmul per step.
        let (p_ih, p_hh) = match self.acting.as_deref() {
            Some(ActingLstm::F16 { w_ih, w_hh }) => {
                (Some(Packed::F16(w_ih)), Some(Packed::F16(w_hh)))
            }
            Some(ActingLstm::FewRows(w)) => {
                (Some(Packed::F32(&w.w_ih)), Some(Packed::F32(&w.w_hh)))
            }
            None => (None, None),
        };
        let bias = self.lstm_b.val().unsqueeze_dim(0);
        let few_rows = crate::packed::is_few_rows(b) && !xin.is_autodiff();
        let mut trace = None;
        let (hall, h, c) = match (run, p_hh) {
            (LstmRun::Replay(tr), _) => {
                let known = tensor2(tr.input_products.clone(), [n, 4 * hd], &xin.device());
                let xp = crate::lstm::matmul_known(xin, self.w_ih.val(), known) + bias;
                let keep = x.keep.unwrap_or_else(|| Tensor::ones([n, 1], &xp.device()));
                crate::lstm::unroll_known(xp, self.w_hh.val(), h0, c0, keep, tr)
            }
            // Training: the T steps as one differentiable operation (crate::lstm).
            _ if xin.is_autodiff() => {
                let xp = product(xin, &self.w_ih, p_ih) + bias;
                let keep = x.keep.unwrap_or_else(|| Tensor::ones([n, 1], &xp.device()));
                crate::lstm::unroll(xp, self.w_hh.val(), h0, c0, keep)
            }
            (run, Some(Packed::F32(w_hh))) if few_rows => {
                let xprod = product(xin, &self.w_ih, p_ih);
                let keep = x
                    .keep
                    .map(|k| k.into_data().try_into_vec::<f32>().expect("f32"));
                trace = matches!(run, LstmRun::Trace).then(|| LstmTrace {
                    input_products: xprod
                        .clone()
                        .into_data()
                        .try_into_vec::<f32>()
                        .expect("f32"),
                    ..LstmTrace::with_capacity(n, hd)
                });
                let (xp, keep) = (xprod + bias, keep.as_deref());
                crate::lstm::unroll_prepacked(xp, w_hh, h0, c0, keep, trace.as_mut())
            }
            _ => {
                let xp = product(xin, &self.w_ih, p_ih) + bias;
                crate::lstm::steps(xp.reshape([t_len, b, 4 * hd]), x.keep, h0, c0, |h| {
                    product(h, &self.w_hh, p_hh)
                })
            }
        };
        let logits = hall.clone().matmul(self.actor_w.val()) + self.actor_b.val().unsqueeze_dim(0);
        let values: Tensor<1> =
            (hall.matmul(self.critic_w.val()) + self.critic_b.val().unsqueeze_dim(0)).reshape([n]);
        (
            PolicyOutput {
                logits,
                values,
                h,
                c,
            },
            trace,
        )
    }

    /// The parameters by name (burn layout `[in, out]`), for checkpoints.
    pub fn named_tensors(&self) -> BTreeMap<String, NamedTensor> {
        let mut m = BTreeMap::new();
        let mut put2 = |k: &str, p: &Param<Tensor<2>>| {
            m.insert(k.to_string(), to_named(p.val()));
        };
        put2("conv1.weight", &self.conv1_w);
        if let Some(w) = &self.glove_w {
            put2("glove.weight", w);
        }
        put2("action.weight", &self.action_w);
        put2("pointwise.weight", &self.point_w);
        put2("lstm.weight_ih", &self.w_ih);
        put2("lstm.weight_hh", &self.w_hh);
        put2("actor.weight", &self.actor_w);
        put2("critic.weight", &self.critic_w);
        for (i, w) in self.hint_w.iter().enumerate() {
            put2(&format!("hint.{i}.weight"), w);
        }
        let mut put1 = |k: &str, p: &Param<Tensor<1>>| {
            m.insert(k.to_string(), to_named(p.val()));
        };
        put1("conv1.bias", &self.conv1_b);
        if let Some(b) = &self.glove_b {
            put1("glove.bias", b);
        }
        put1("action.bias", &self.action_b);
        put1("pointwise.bias", &self.point_b);
        put1("lstm.bias", &self.lstm_b);
        put1("actor.bias", &self.actor_b);
        put1("critic.bias", &self.critic_b);
        for (i, b) in self.hint_b.iter().enumerate() {
            put1(&format!("hint.{i}.bias"), b);
        }
        m
    }

    /// Each parameter's id by its tensor name (the names of [`Policy::named_tensors`]).
    /// The optimiser keys its state by these ids, so a resumed trainer gives its policy the
    /// ids saved with the optimiser's state.
    pub fn param_ids_mut(&mut self) -> Vec<(String, &mut ParamId)> {
        let mut v: Vec<(String, &mut ParamId)> = vec![
            ("conv1.weight".into(), &mut self.conv1_w.id),
            ("conv1.bias".into(), &mut self.conv1_b.id),
            ("action.weight".into(), &mut self.action_w.id),
            ("action.bias".into(), &mut self.action_b.id),
            ("pointwise.weight".into(), &mut self.point_w.id),
            ("pointwise.bias".into(), &mut self.point_b.id),
            ("lstm.weight_ih".into(), &mut self.w_ih.id),
            ("lstm.weight_hh".into(), &mut self.w_hh.id),
            ("lstm.bias".into(), &mut self.lstm_b.id),
            ("actor.weight".into(), &mut self.actor_w.id),
            ("actor.bias".into(), &mut self.actor_b.id),
            ("critic.weight".into(), &mut self.critic_w.id),
            ("critic.bias".into(), &mut self.critic_b.id),
        ];
        if let Some(w) = &mut self.glove_w {
            v.push(("glove.weight".into(), &mut w.id));
        }
        if let Some(b) = &mut self.glove_b {
            v.push(("glove.bias".into(), &mut b.id));
        }
        for (i, w) in self.hint_w.iter_mut().enumerate() {
            v.push((format!("hint.{i}.weight"), &mut w.id));
        }
        for (i, b) in self.hint_b.iter_mut().enumerate() {
            v.push((format!("hint.{i}.bias"), &mut b.id));
        }
        v
    }

    /// The policy from named tensors (as [`Policy::named_tensors`] writes them).
    pub fn from_weights(
        wm: &WeightMap,
        cfg: &PolicyConfig,
        device: &Device,
    ) -> Result<Self, navmem_nn::NnError> {
        let w2 = |k: &str, s: [usize; 2]| -> Result<Param<Tensor<2>>, navmem_nn::NnError> {
            Ok(Param::from_tensor(tensor2(
                wm.get(k, &s)?.to_vec(),
                s,
                device,
            )))
        };
        let w1 = |k: &str, n: usize| -> Result<Param<Tensor<1>>, navmem_nn::NnError> {
            Ok(Param::from_tensor(tensor1(
                wm.get(k, &[n])?.to_vec(),
                device,
            )))
        };
        let (c, ic, hd) = (cfg.channels(), cfg.image_channels, cfg.hidden);
        let n_hint_convs = match cfg.hints {
            None => 0,
            Some(h) if h.shared => 1,
            Some(h) => h.count,
        };
        let mut hint_w = Vec::new();
        let mut hint_b = Vec::new();
        for i in 0..n_hint_convs {
            hint_w.push(w2(&format!("hint.{i}.weight"), [c, ic])?);
            hint_b.push(w1(&format!("hint.{i}.bias"), ic)?);
        }
        Ok(Policy {
            conv1_w: w2("conv1.weight", [c, ic])?,
            conv1_b: w1("conv1.bias", ic)?,
            hint_w,
            hint_b,
            glove_w: cfg
                .has_target()
                .then(|| w2("glove.weight", [cfg.embed_dim, cfg.target_channels]))
                .transpose()?,
            glove_b: cfg
                .has_target()
                .then(|| w1("glove.bias", cfg.target_channels))
                .transpose()?,
            action_w: w2("action.weight", [NUM_ACTIONS, cfg.action_channels])?,
            action_b: w1("action.bias", cfg.action_channels)?,
            point_w: w2("pointwise.weight", [cfg.fusion_in(), cfg.fused_channels])?,
            point_b: w1("pointwise.bias", cfg.fused_channels)?,
            w_ih: w2("lstm.weight_ih", [cfg.lstm_in(), 4 * hd])?,
            w_hh: w2("lstm.weight_hh", [hd, 4 * hd])?,
            lstm_b: w1("lstm.bias", 4 * hd)?,
            actor_w: w2("actor.weight", [hd, NUM_ACTIONS])?,
            actor_b: w1("actor.bias", NUM_ACTIONS)?,
            critic_w: w2("critic.weight", [hd, 1])?,
            critic_b: w1("critic.bias", 1)?,
            config: cfg.clone(),
            acting: None,
        })
    }
}

/// Convert one state's CHW features (f16 cache order) to channels-last rows, appending.
/// The f16 values are widened as one slice (F16C, eight at a time, where the CPU has it)
/// before the transpose: widening them one by one was most of a rollout step's
/// environment time with SAVN's 512 x 7 x 7 features.
pub fn chw_to_hwc(src: &[half::f16], c: usize, p: usize, out: &mut Vec<f32>) {
    let start = out.len();
    out.resize(start + c * p, 0.0);
    chw_to_hwc_into(src, c, p, &mut out[start..]);
}

/// [`chw_to_hwc`] into `dst` (`c * p` values, overwritten).
pub fn chw_to_hwc_into(src: &[half::f16], c: usize, p: usize, dst: &mut [f32]) {
    use half::slice::HalfFloatSliceExt;
    debug_assert_eq!(src.len(), c * p);
    let mut wide = vec![0f32; c * p];
    src.convert_to_f32_slice(&mut wide);
    transpose_into(&wide, c, p, dst);
}

/// Same for f32 sources.
pub fn chw_to_hwc_f32(src: &[f32], c: usize, p: usize, out: &mut Vec<f32>) {
    let start = out.len();
    out.resize(start + c * p, 0.0);
    transpose_into(src, c, p, &mut out[start..]);
}

/// Row-major `[c, p]` to row-major `[p, c]`, eight source rows at a time, so that each
/// position's eight values are written together.
fn transpose_into(src: &[f32], c: usize, p: usize, dst: &mut [f32]) {
    assert!(src.len() == c * p && dst.len() == c * p);
    for c0 in (0..c).step_by(8) {
        let width = 8.min(c - c0);
        let rows = &src[c0 * p..(c0 + width) * p];
        for pos in 0..p {
            let d = &mut dst[pos * c + c0..pos * c + c0 + width];
            for (j, v) in d.iter_mut().enumerate() {
                *v = rows[j * p + pos];
            }
        }
    }
}

/// The inverse: channels-last `src` (`p` positions of `c` values) appended channels-first
/// (the layout of views given to and taken from Python and SAVN's files).
pub fn hwc_to_chw(src: &[f32], c: usize, p: usize, out: &mut Vec<f32>) {
    debug_assert_eq!(src.len(), c * p);
    out.extend((0..c).flat_map(|ch| (0..p).map(move |i| src[i * c + ch])));
}

/// `x @ w`; for one row of `x` outside autodiff (a batch-1 acting step) the inner
/// dimension is cut in two halves, each a contiguous half of `w`, multiplied on two rayon
/// threads and summed. Why: such a step streams all of `w` (the LSTM's 3136 x 2048 input
/// weights are 25.7 MB, above a desktop CPU's last-level cache) and burn flex runs a product this
/// small on one thread, so one core's memory bandwidth bounds it (docs/performance.md).
/// The split is the same at any thread count (with one thread the halves run in turn),
/// so evaluation results do not depend on the number of threads.
fn matmul_rows(x: Tensor<2>, w: Tensor<2>) -> Tensor<2> {
    let [n, k] = x.dims();
    if n != 1 || k < 512 || x.is_autodiff() || w.is_autodiff() {
        return x.matmul(w);
    }
    let (half, d) = (k / 2, w.dims()[1]);
    let (xa, xb) = (x.clone().slice([0..1, 0..half]), x.slice([0..1, half..k]));
    let (wa, wb) = (w.clone().slice([0..half, 0..d]), w.slice([half..k, 0..d]));
    let (a, b) = rayon::join(|| xa.matmul(wa), || xb.matmul(wb));
    a + b
}

/// `x @ w`: outside autodiff with the packed copy of `w` where it is made for the number
/// of rows (the f16 one for one row: a frozen policy's acting step; the f32 one for 2 to
/// [`crate::packed::MAX_FEW_ROWS`] rows: a trainer's rollout), else [`matmul_rows`].
fn product(x: Tensor<2>, w: &Param<Tensor<2>>, packed: Option<Packed<'_>>) -> Tensor<2> {
    let m = x.dims()[0];
    let host = |x: Tensor<2>| x.into_data().try_to_vec::<f32>().expect("f32");
    match packed {
        Some(Packed::F16(pk)) if m == 1 && !x.is_autodiff() => {
            let dev = x.device();
            let mut y = vec![0.0; pk.cols()];
            pk.gemv(&host(x), &mut y);
            Tensor::from_data(TensorData::new(y, [1, pk.cols()]), &dev)
        }
        Some(Packed::F32(pk)) if crate::packed::is_few_rows(m) && !x.is_autodiff() => {
            let dev = x.device();
            let mut y = vec![0.0; m * pk.cols()];
            pk.matmul(&host(x), m, &mut y);
            Tensor::from_data(TensorData::new(y, [m, pk.cols()]), &dev)
        }
        _ => matmul_rows(x, w.val()),
    }
}

#[cfg(test)]
mod tests;
