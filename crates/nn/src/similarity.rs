//! The paper's two similarity networks over cached image features (Sec. 3.3.2):
//!
//! - **S_f** ([`PlaceNet`]), place similarity: siamese. Each state's feature map is
//!   embedded once (`embed`: D -> 512 -> 128); a pair costs only the small head on
//!   `[|e1 - e2|, e1 * e2]` (256 -> 64 -> 1, sigmoid). Trained self-supervised on random
//!   walks in the training rooms: two states of one walk less than 2 steps apart are the
//!   same place, states at least [`NEGATIVE_GAP`] steps apart are not (SPTM's rule). No map
//!   is needed; `LabelRule::TrueDistance` uses the simulator's shortest-path distance instead.
//! - **S_o** ([`ObjectNet`]), object-to-image: the probability that an object of the target
//!   word is visible in a state, from the feature map and the word embedding (per image
//!   position: C -> 64 plus the word's 64, ReLU, 64 -> 32 -> 1; max over positions).
//!   Trained on the visible-object map of the training rooms.
//!
//! Both read features through [`FeatureSource`], so this module knows no file format.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use burn::module::{Module, Param};
use burn::nn::{Linear, LinearConfig};
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::activation::{relu, sigmoid};
use burn::tensor::{Device, Tensor, TensorData};
use navmem_sim::{Action, NavScene, StateId};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::compact::to_named;
use crate::metrics::roc_auc;
use crate::weights::{safetensors_bytes, write_atomic, NamedTensor, StoreDtype, WeightMap};
use crate::NnError;

/// Scenes with per-state features: flattened channels-last maps of `dim` values
/// (`dim / channels` positions of `channels` values each).
pub trait FeatureSource: Sync {
    /// Values per state: the length of one state's flattened feature map.
    fn dim(&self) -> usize;
    /// Values per image position (S_o reads each position); `dim()` for a plain vector.
    fn channels(&self) -> usize {
        self.dim()
    }
    /// Number of scenes.
    fn num_scenes(&self) -> usize;
    /// Scene `i` (its state graph and visibility give the training labels).
    fn scene(&self, i: usize) -> &NavScene;
    /// Append state `s`'s features of scene `i`.
    fn features(&self, i: usize, s: StateId, out: &mut Vec<f32>);
}

/// Negatives of the sequence rule are at least this many steps apart along the walk.
pub const NEGATIVE_GAP: usize = 10;
/// Embedding size of S_f.
pub const PLACE_EMBED: usize = 128;

/// How S_f's training pairs are labelled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LabelRule {
    /// Step distance along the sampled walk (< 2 same place, >= NEGATIVE_GAP not): no map.
    Sequence,
    /// The simulator's shortest-path distance between the two states (< 2 in either
    /// direction: same place).
    TrueDistance,
}

fn linear_from(
    wm: &WeightMap,
    key: &str,
    i: usize,
    o: usize,
    dev: &Device,
) -> Result<Linear, NnError> {
    let w = wm.get(&format!("{key}.weight"), &[i, o])?.to_vec();
    let b = wm.get(&format!("{key}.bias"), &[o])?.to_vec();
    Ok(Linear {
        weight: Param::from_tensor(Tensor::from_data(TensorData::new(w, [i, o]), dev)),
        bias: Some(Param::from_tensor(Tensor::from_data(
            TensorData::new(b, [o]),
            dev,
        ))),
    })
}

/// `key.weight` / `key.bias` of each linear layer.
fn named_linears(layers: &[(&str, &Linear)]) -> BTreeMap<String, NamedTensor> {
    let mut m = BTreeMap::new();
    for (key, l) in layers {
        m.insert(format!("{key}.weight"), to_named(l.weight.val()));
        if let Some(b) = &l.bias {
            m.insert(format!("{key}.bias"), to_named(b.val()));
        }
    }
    m
}

fn rows(v: Vec<f32>, n: usize, d: usize, dev: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(v, [n, d]), dev)
}

/// Binary cross-entropy with logits (stable form), mean over the batch.
fn bce(logits: Tensor<1>, y: Tensor<1>) -> Tensor<1> {
    (relu(logits.clone()) - logits.clone() * y + logits.abs().neg().exp().log1p()).mean()
}

// ---------------------------------------------------------------------------------------
// S_f
// ---------------------------------------------------------------------------------------

/// S_f: siamese place-similarity network.
#[derive(Module, Debug)]
pub struct PlaceNet {
    /// Embedding layer 1: D features -> 512 (ReLU after it).
    pub embed1: Linear,
    /// Embedding layer 2: 512 -> 128 ([`PLACE_EMBED`]).
    pub embed2: Linear,
    /// Head layer 1: the pair's [abs(a - b), a * b] (256) -> 64 (ReLU after it).
    pub head1: Linear,
    /// Head layer 2: 64 -> the pair's logit.
    pub head2: Linear,
}

impl PlaceNet {
    /// A freshly initialised S_f for `dim` features per state.
    pub fn init(dim: usize, device: &Device) -> Self {
        PlaceNet {
            embed1: LinearConfig::new(dim, 512).init(device),
            embed2: LinearConfig::new(512, PLACE_EMBED).init(device),
            head1: LinearConfig::new(2 * PLACE_EMBED, 64).init(device),
            head2: LinearConfig::new(64, 1).init(device),
        }
    }
    /// Features per state the network takes (D).
    pub fn input_dim(&self) -> usize {
        self.embed1.weight.dims()[0]
    }
    /// `[N, D]` features -> `[N, 128]` embeddings (computed once per state).
    pub fn embed(&self, x: Tensor<2>) -> Tensor<2> {
        self.embed2.forward(relu(self.embed1.forward(x)))
    }
    /// Pair logits `[N]` of embeddings `[N, 128]` x `[N, 128]`.
    pub fn pair_logits(&self, a: Tensor<2>, b: Tensor<2>) -> Tensor<1> {
        let n = a.dims()[0];
        let x = Tensor::cat(vec![(a.clone() - b.clone()).abs(), a * b], 1);
        self.head2.forward(relu(self.head1.forward(x))).reshape([n])
    }
    fn named(&self) -> BTreeMap<String, NamedTensor> {
        named_linears(&[
            ("embed1", &self.embed1),
            ("embed2", &self.embed2),
            ("head1", &self.head1),
            ("head2", &self.head2),
        ])
    }
    /// Load S_f weights written by [`train_place`]; an error if the file is not an S_f file.
    pub fn load(path: &Path, device: &Device) -> Result<Self, NnError> {
        let wm = WeightMap::load(path)?;
        check_format(&wm, path, PLACE_FORMAT)?;
        let d = wm.shape("embed1.weight")?[0];
        Ok(PlaceNet {
            embed1: linear_from(&wm, "embed1", d, 512, device)?,
            embed2: linear_from(&wm, "embed2", 512, PLACE_EMBED, device)?,
            head1: linear_from(&wm, "head1", 2 * PLACE_EMBED, 64, device)?,
            head2: linear_from(&wm, "head2", 64, 1, device)?,
        })
    }
    /// Embeddings of many states, in batches of 512 (inference).
    pub fn embed_all(&self, feats: &[f32], device: &Device) -> Vec<f32> {
        let d = self.input_dim();
        let mut out = Vec::with_capacity(feats.len() / d * PLACE_EMBED);
        for chunk in feats.chunks(512 * d) {
            let n = chunk.len() / d;
            let e = self.embed(rows(chunk.to_vec(), n, d, device));
            out.extend(e.into_data().try_to_vec::<f32>().expect("f32"));
        }
        out
    }
    /// Scores in [0, 1] of one embedding against many (one batched head pass).
    pub fn score_one_to_many(&self, q: &[f32], many: &[f32], device: &Device) -> Vec<f32> {
        let n = many.len() / PLACE_EMBED;
        if n == 0 {
            return Vec::new();
        }
        let a = rows(q.repeat(n), n, PLACE_EMBED, device);
        let b = rows(many.to_vec(), n, PLACE_EMBED, device);
        sigmoid(self.pair_logits(a, b))
            .into_data()
            .try_to_vec::<f32>()
            .expect("f32")
    }
}

const PLACE_FORMAT: &str = "navmem S_f place similarity v1";
const OBJECT_FORMAT: &str = "navmem S_o object similarity v2 (per position, max-pooled)";

fn check_format(wm: &WeightMap, path: &Path, want: &str) -> Result<(), NnError> {
    match wm.metadata.get("format") {
        Some(f) if f == want => Ok(()),
        other => Err(NnError::Format(
            path.to_path_buf(),
            format!("expected a {want} file, found format {other:?}"),
        )),
    }
}

fn save_named(
    path: &Path,
    tensors: &BTreeMap<String, NamedTensor>,
    format: &str,
    report: &impl Serialize,
) -> Result<usize, NnError> {
    let mut meta = BTreeMap::new();
    meta.insert("format".to_string(), format.to_string());
    meta.insert(
        "report".to_string(),
        serde_json::to_string(report).expect("json"),
    );
    let bytes = safetensors_bytes(tensors, StoreDtype::F16, &meta);
    write_atomic(path, &bytes)?;
    Ok(bytes.len())
}

/// Random walks (no Done) of `len` steps from random horizon-0 states: the sequences S_f
/// learns from, like an exploration run that knows nothing.
pub fn random_walks(
    scene: &NavScene,
    walks: usize,
    len: usize,
    rng: &mut ChaCha8Rng,
) -> Vec<Vec<StateId>> {
    let level: Vec<StateId> = (0..scene.graph.len() as StateId)
        .filter(|&s| scene.graph.key(s).horizon == 0)
        .collect();
    (0..walks)
        .map(|_| {
            let mut s = level[rng.random_range(0..level.len())];
            let mut w = vec![s];
            for _ in 0..len {
                let a = Action::ALL[rng.random_range(0..Action::COUNT - 1)];
                s = scene.graph.step(s, a).state;
                w.push(s);
            }
            w
        })
        .collect()
}

/// One labelled pair: (scene, state a, state b, same place).
type Pair = (usize, StateId, StateId, bool);

/// Pairs from walks: half positives (1 step apart along the walk, or the same index
/// pair's neighbour), half negatives (>= NEGATIVE_GAP apart), labelled by `rule`.
fn sample_pairs(
    src: &dyn FeatureSource,
    walks: &[(usize, Vec<StateId>)],
    n: usize,
    rule: LabelRule,
    rng: &mut ChaCha8Rng,
) -> Vec<Pair> {
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let (si, w) = &walks[rng.random_range(0..walks.len())];
        let i = rng.random_range(0..w.len());
        let positive = out.len() % 2 == 0;
        let j = if positive {
            if i + 1 < w.len() && (i == 0 || rng.random::<bool>()) {
                i + 1
            } else {
                i - 1
            }
        } else {
            let far: Vec<usize> = (0..w.len())
                .filter(|&j| j.abs_diff(i) >= NEGATIVE_GAP)
                .collect();
            if far.is_empty() {
                continue;
            }
            far[rng.random_range(0..far.len())]
        };
        let label = match rule {
            LabelRule::Sequence => positive,
            LabelRule::TrueDistance => true_distance(src.scene(*si), w[i], w[j]) < 2,
        };
        out.push((*si, w[i], w[j], label));
    }
    out
}

/// Shortest-path steps between two states, the shorter direction.
pub fn true_distance(scene: &NavScene, a: StateId, b: StateId) -> u32 {
    let from_a = scene.graph.distances_from(a);
    let from_b = scene.graph.distances_from(b);
    from_a[b as usize].min(from_b[a as usize])
}

/// Training settings of S_f and S_o.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SimilarityConfig {
    /// Training steps (one batch each).
    pub steps: usize,
    /// Pairs (S_f) or (state, word) samples (S_o) per step.
    pub batch: usize,
    /// Peak learning rate (cosine decay to 2% of it over `steps`).
    pub lr: f64,
    /// Seed of the sampling and of the initial weights.
    pub seed: u64,
    /// S_f: walks per training room and their length.
    pub walks_per_scene: usize,
    /// Steps per walk.
    pub walk_len: usize,
    /// S_f: how training pairs are labelled.
    pub rule: LabelRule,
    /// Validation pairs / queries.
    pub val_pairs: usize,
    /// S_o: width of the per-position MLP.
    pub object_width: usize,
    /// Whether to show a progress bar.
    pub progress: bool,
}

impl SimilarityConfig {
    /// Cosine decay from `lr` over `steps`, floored at 2% of it.
    fn cosine_lr(&self, step: usize) -> f64 {
        let frac = step as f64 / self.steps as f64;
        (self.lr * 0.5 * (1.0 + (std::f64::consts::PI * frac).cos())).max(self.lr * 0.02)
    }
}

impl Default for SimilarityConfig {
    fn default() -> Self {
        SimilarityConfig {
            steps: 3000,
            batch: 256,
            lr: 1e-3,
            seed: 1,
            walks_per_scene: 8,
            walk_len: 200,
            rule: LabelRule::Sequence,
            val_pairs: 20_000,
            object_width: OBJECT_HIDDEN,
            progress: true,
        }
    }
}

/// S_f's validation figures.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PlaceReport {
    /// How the training pairs were labelled.
    pub rule: LabelRule,
    /// Training pairs seen (steps x batch).
    pub train_pairs: usize,
    /// Wall-clock seconds of training and validation.
    pub seconds: f64,
    /// Trainable parameters of the network.
    pub parameters: usize,
    /// Val rooms, pairs labelled like training (sequence rule unless TrueDistance).
    pub val_pairs: usize,
    /// ROC AUC of the validation pairs (0.5 = chance).
    pub auc: f64,
    /// At score 0.5.
    pub precision: f64,
    /// Fraction of the same-place validation pairs scored at least 0.5.
    pub recall: f64,
    /// Same pairs labelled by the true shortest-path distance (< 2 = same place).
    pub auc_true_distance: f64,
    /// Place retrieval: the top-scoring other state of the room is within 1 / 2 steps.
    pub retrieval_queries: usize,
    /// Fraction of retrieval queries whose best match is within 1 step.
    pub retrieval_within1: f64,
    /// Fraction of retrieval queries whose best match is within 2 steps.
    pub retrieval_within2: f64,
    /// Where the weights were written.
    pub weights_file: String,
}

fn gather(
    src: &dyn FeatureSource,
    items: impl Iterator<Item = (usize, StateId)>,
    out: &mut Vec<f32>,
) {
    for (i, s) in items {
        src.features(i, s, out);
    }
}

/// Train S_f on `train`, validate on `val`, write f16 weights to `out`.
pub fn train_place(
    train: &dyn FeatureSource,
    val: &dyn FeatureSource,
    cfg: &SimilarityConfig,
    out: &Path,
) -> Result<PlaceReport, NnError> {
    let t0 = Instant::now();
    let infer = crate::cpu_device();
    let device = infer.clone().autodiff();
    device.seed(cfg.seed);
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let walks: Vec<(usize, Vec<StateId>)> = (0..train.num_scenes())
        .flat_map(|i| {
            random_walks(train.scene(i), cfg.walks_per_scene, cfg.walk_len, &mut rng)
                .into_iter()
                .map(move |w| (i, w))
                .collect::<Vec<_>>()
        })
        .collect();
    let d = train.dim();
    let mut net = PlaceNet::init(d, &device);
    let mut optim = AdamConfig::new().init();
    let bar = crate::train::bar(cfg.progress, cfg.steps as u64, "train S_f");
    let mut ema = 0.69f64;
    for step in 0..cfg.steps {
        let pairs = sample_pairs(train, &walks, cfg.batch, cfg.rule, &mut rng);
        let (mut fa, mut fb) = (Vec::new(), Vec::new());
        gather(train, pairs.iter().map(|p| (p.0, p.1)), &mut fa);
        gather(train, pairs.iter().map(|p| (p.0, p.2)), &mut fb);
        let y: Vec<f32> = pairs.iter().map(|p| p.3 as u8 as f32).collect();
        let n = pairs.len();
        let logits = net.pair_logits(
            net.embed(rows(fa, n, d, &device)),
            net.embed(rows(fb, n, d, &device)),
        );
        let loss = bce(logits, Tensor::from_data(TensorData::new(y, [n]), &device));
        let grads = GradientsParams::from_grads(loss.backward(), &net);
        ema = 0.98 * ema + 0.02 * loss.into_scalar::<f32>() as f64;
        net = optim.step(cfg.cosine_lr(step), net, grads);
        bar.set_prefix(format!("bce {ema:.3}"));
        bar.inc(1);
    }
    bar.finish_and_clear();
    let valid = net.valid();

    // Validation pairs on the val rooms (always from walks; labelled both ways).
    let vwalks: Vec<(usize, Vec<StateId>)> = (0..val.num_scenes())
        .flat_map(|i| {
            random_walks(val.scene(i), 4, cfg.walk_len, &mut rng)
                .into_iter()
                .map(move |w| (i, w))
                .collect::<Vec<_>>()
        })
        .collect();
    let pairs = sample_pairs(val, &vwalks, cfg.val_pairs, LabelRule::Sequence, &mut rng);
    let mut scores = Vec::with_capacity(pairs.len());
    for chunk in pairs.chunks(1024) {
        let (mut fa, mut fb) = (Vec::new(), Vec::new());
        gather(val, chunk.iter().map(|p| (p.0, p.1)), &mut fa);
        gather(val, chunk.iter().map(|p| (p.0, p.2)), &mut fb);
        let n = chunk.len();
        let s = sigmoid(valid.pair_logits(
            valid.embed(rows(fa, n, d, &infer)),
            valid.embed(rows(fb, n, d, &infer)),
        ));
        scores.extend(s.into_data().try_to_vec::<f32>().expect("f32"));
    }
    let seq: Vec<bool> = pairs.iter().map(|p| p.3).collect();
    let truth: Vec<bool> = pairs
        .iter()
        .map(|p| true_distance(val.scene(p.0), p.1, p.2) < 2)
        .collect();
    let (labels, auc_other) = match cfg.rule {
        LabelRule::Sequence => (&seq, roc_auc(&scores, &truth)),
        LabelRule::TrueDistance => (&truth, roc_auc(&scores, &truth)),
    };
    let auc = roc_auc(&scores, labels).unwrap_or(0.5);
    let tp = scores
        .iter()
        .zip(labels)
        .filter(|(s, l)| **s >= 0.5 && **l)
        .count();
    let pp = scores.iter().filter(|s| **s >= 0.5).count();
    let ap = labels.iter().filter(|l| **l).count();

    // Retrieval: 20 queries per val room against all of the room's states.
    let (mut q, mut w1, mut w2) = (0usize, 0usize, 0usize);
    for i in 0..val.num_scenes() {
        let sc = val.scene(i);
        let n = sc.graph.len();
        let mut f = Vec::with_capacity(n * d);
        gather(val, (0..n as StateId).map(|s| (i, s)), &mut f);
        let emb = valid.embed_all(&f, &infer);
        let mut states: Vec<StateId> = (0..n as StateId).collect();
        states.shuffle(&mut rng);
        for &s in states.iter().take(20) {
            let e = &emb[s as usize * PLACE_EMBED..(s as usize + 1) * PLACE_EMBED];
            let sc_all = valid.score_one_to_many(e, &emb, &infer);
            let best = (0..n)
                .filter(|&j| j != s as usize)
                .max_by(|&a, &b| sc_all[a].total_cmp(&sc_all[b]))
                .expect("two states");
            let dd = true_distance(sc, s, best as StateId);
            q += 1;
            w1 += (dd <= 1) as usize;
            w2 += (dd <= 2) as usize;
        }
    }
    let mut report = PlaceReport {
        rule: cfg.rule,
        train_pairs: cfg.steps * cfg.batch,
        seconds: t0.elapsed().as_secs_f64(),
        parameters: valid.num_params(),
        val_pairs: pairs.len(),
        auc,
        precision: tp as f64 / pp.max(1) as f64,
        recall: tp as f64 / ap.max(1) as f64,
        auc_true_distance: auc_other.unwrap_or(0.5),
        retrieval_queries: q,
        retrieval_within1: w1 as f64 / q.max(1) as f64,
        retrieval_within2: w2 as f64 / q.max(1) as f64,
        weights_file: out.display().to_string(),
    };
    report.seconds = t0.elapsed().as_secs_f64();
    save_named(out, &valid.named(), PLACE_FORMAT, &report)?;
    Ok(report)
}

// ---------------------------------------------------------------------------------------
// S_o
// ---------------------------------------------------------------------------------------

/// S_o: object-to-image similarity, read per image position and pooled by max ("is the
/// object anywhere in view?"): each position's C channels go through a small MLP fused
/// with the word's projection, and the image's logit is the best position's. Shared over
/// positions, it has ~7k parameters where a dense head over the flattened map (v1: 1,568
/// -> 256, 431k) over-fitted the 80 training rooms (val AUC 0.80 at 3k steps, 0.78 at
/// 12k; this one 0.82 at 12k).
#[derive(Module, Debug)]
pub struct ObjectNet {
    /// Per position: C -> W (the width, 64 by default).
    pub image: Linear,
    /// Word embedding E -> W, added to every position.
    pub word: Linear,
    /// Per position: W -> W / 2 (ReLU before and after it).
    pub hidden: Linear,
    /// Per position: W / 2 -> the position's logit (the image's is their maximum).
    pub out: Linear,
}

/// S_o's default training steps (batches of 256): its val AUC still rises at 12k (0.808
/// at 3k, 0.822 at 12k), where v1's dense head fell.
pub const OBJECT_STEPS: usize = 12_000;

/// Default width of S_o's per-position MLP (its second layer is half as wide).
pub const OBJECT_HIDDEN: usize = 64;

impl ObjectNet {
    /// `channels` per position (features are channels-last, `positions x channels`),
    /// word embeddings of `embed` values, a per-position MLP `width` wide
    /// ([`OBJECT_HIDDEN`] by default).
    pub fn init(channels: usize, embed: usize, width: usize, device: &Device) -> Self {
        ObjectNet {
            image: LinearConfig::new(channels, width).init(device),
            word: LinearConfig::new(embed, width).init(device),
            hidden: LinearConfig::new(width, width / 2).init(device),
            out: LinearConfig::new(width / 2, 1).init(device),
        }
    }
    /// Width of the per-position MLP's first layer.
    pub fn width(&self) -> usize {
        self.image.weight.dims()[1]
    }
    /// (channels per position, word embedding size).
    pub fn input_dims(&self) -> (usize, usize) {
        (self.image.weight.dims()[0], self.word.weight.dims()[0])
    }
    /// Logits `[N]` of channels-last features `[N, P * C]` with word embeddings `[N, E]`.
    pub fn logits(&self, x: Tensor<2>, w: Tensor<2>) -> Tensor<1> {
        let [n, d] = x.dims();
        let c = self.input_dims().0;
        let p = d / c;
        let h = self.width();
        let img = self.image.forward(x.reshape([n * p, c])).reshape([n, p, h]);
        let word = self.word.forward(w).reshape([n, 1, h]);
        let z = relu(img + word).reshape([n * p, h]);
        let per_pos = self
            .out
            .forward(relu(self.hidden.forward(z)))
            .reshape([n, p]);
        per_pos.max_dim(1).reshape([n])
    }
    /// Visibility probability of one word in many states (batched inference): `feats`
    /// holds `feats.len() / d` states of `d` channels-last values each.
    pub fn score_states(&self, feats: &[f32], d: usize, word: &[f32], device: &Device) -> Vec<f32> {
        let e = self.input_dims().1;
        let mut out = Vec::with_capacity(feats.len() / d);
        for chunk in feats.chunks(512 * d) {
            let n = chunk.len() / d;
            let p = sigmoid(self.logits(
                rows(chunk.to_vec(), n, d, device),
                rows(word.repeat(n), n, e, device),
            ));
            out.extend(p.into_data().try_to_vec::<f32>().expect("f32"));
        }
        out
    }
    /// Visibility probability of each state's own word (batched inference): state i's
    /// `d` channels-last values `feats[i * d..]` with the word embedding `words[i * E..]`.
    pub fn score_pairs(&self, feats: &[f32], d: usize, words: &[f32], device: &Device) -> Vec<f32> {
        let e = self.input_dims().1;
        let n = feats.len() / d;
        assert_eq!(words.len(), n * e, "one word embedding per state");
        if n == 0 {
            return Vec::new();
        }
        sigmoid(self.logits(
            rows(feats.to_vec(), n, d, device),
            rows(words.to_vec(), n, e, device),
        ))
        .into_data()
        .try_to_vec::<f32>()
        .expect("f32")
    }
    fn named(&self) -> BTreeMap<String, NamedTensor> {
        named_linears(&[
            ("image", &self.image),
            ("word", &self.word),
            ("hidden", &self.hidden),
            ("out", &self.out),
        ])
    }
    /// Load S_o weights written by [`train_object`]; an error if the file is not an S_o file.
    pub fn load(path: &Path, device: &Device) -> Result<Self, NnError> {
        let wm = WeightMap::load(path)?;
        check_format(&wm, path, OBJECT_FORMAT)?;
        let &[c, h] = wm.shape("image.weight")? else {
            return Err(NnError::Format(
                path.to_path_buf(),
                "image.weight is not a matrix".into(),
            ));
        };
        let e = wm.shape("word.weight")?[0];
        Ok(ObjectNet {
            image: linear_from(&wm, "image", c, h, device)?,
            word: linear_from(&wm, "word", e, h, device)?,
            hidden: linear_from(&wm, "hidden", h, h / 2, device)?,
            out: linear_from(&wm, "out", h / 2, 1, device)?,
        })
    }
}

/// S_o's validation figures.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ObjectReport {
    /// Wall-clock seconds of training and validation.
    pub seconds: f64,
    /// Trainable parameters of the network.
    pub parameters: usize,
    /// Val rooms: every state x every target category of the room type present in the room.
    pub val_pairs: usize,
    /// ROC AUC over all validation pairs (0.5 = chance).
    pub auc: f64,
    /// Mean of the per-category AUCs (categories with positives).
    pub mean_category_auc: f64,
    /// ROC AUC per target category, keyed by category name.
    pub per_category_auc: BTreeMap<String, f64>,
    /// Does the top-scoring state of the room see the target? (the target-node choice)
    pub top1_sees_target: f64,
    /// Where the weights were written.
    pub weights_file: String,
}

/// States of scene `sc` that see `category`.
fn seeing(sc: &NavScene, category: &str) -> Vec<bool> {
    let d = sc.distances_to_category(category);
    d.iter().map(|&x| x == 0).collect()
}

/// Train S_o on `train` (targets of each room type that are in the room), validate on `val`.
pub fn train_object(
    train: &dyn FeatureSource,
    val: &dyn FeatureSource,
    words: &BTreeMap<String, Vec<f32>>,
    cfg: &SimilarityConfig,
    out: &Path,
) -> Result<ObjectReport, NnError> {
    let t0 = Instant::now();
    let infer = crate::cpu_device();
    let device = infer.clone().autodiff();
    device.seed(cfg.seed);
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let e = words.values().next().map_or(0, Vec::len);
    let word = |c: &str| {
        words
            .get(c)
            .cloned()
            .ok_or_else(|| NnError::Format(out.to_path_buf(), format!("no embedding for {c}")))
    };
    // (scene, category, states seeing it) for every target present in a training room.
    let mut tasks: Vec<(usize, String, Vec<StateId>, Vec<StateId>)> = Vec::new();
    for i in 0..train.num_scenes() {
        let sc = train.scene(i);
        for t in navmem_task::targets(sc.room_type()) {
            let see = seeing(sc, t);
            let (pos, neg): (Vec<StateId>, Vec<StateId>) =
                (0..sc.graph.len() as StateId).partition(|&s| see[s as usize]);
            if !pos.is_empty() && !neg.is_empty() {
                word(t)?;
                tasks.push((i, t.to_string(), pos, neg));
            }
        }
    }
    if tasks.is_empty() {
        return Err(NnError::Format(
            out.to_path_buf(),
            "no training room sees a target".into(),
        ));
    }
    let d = train.dim();
    let c = train.channels();
    if c == 0 || !d.is_multiple_of(c) {
        return Err(NnError::Format(
            out.to_path_buf(),
            format!("features of {d} values are not positions of {c} channels"),
        ));
    }
    let mut net = ObjectNet::init(c, e, cfg.object_width, &device);
    let mut optim = AdamConfig::new().init();
    let bar = crate::train::bar(cfg.progress, cfg.steps as u64, "train S_o");
    let mut ema = 0.69f64;
    for step in 0..cfg.steps {
        let (mut f, mut w, mut y) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..cfg.batch {
            let (i, t, pos, neg) = &tasks[rng.random_range(0..tasks.len())];
            let positive = k % 2 == 0;
            let list = if positive { pos } else { neg };
            train.features(*i, list[rng.random_range(0..list.len())], &mut f);
            w.extend(word(t)?);
            y.push(positive as u8 as f32);
        }
        let n = y.len();
        let logits = net.logits(rows(f, n, d, &device), rows(w, n, e, &device));
        let loss = bce(logits, Tensor::from_data(TensorData::new(y, [n]), &device));
        let grads = GradientsParams::from_grads(loss.backward(), &net);
        ema = 0.98 * ema + 0.02 * loss.into_scalar::<f32>() as f64;
        net = optim.step(cfg.cosine_lr(step), net, grads);
        bar.set_prefix(format!("bce {ema:.3}"));
        bar.inc(1);
    }
    bar.finish_and_clear();
    let valid = net.valid();

    let (mut all_s, mut all_y) = (Vec::new(), Vec::new());
    let mut per_cat: BTreeMap<String, (Vec<f32>, Vec<bool>)> = BTreeMap::new();
    let (mut top_ok, mut top_n) = (0usize, 0usize);
    for i in 0..val.num_scenes() {
        let sc = val.scene(i);
        let n = sc.graph.len();
        let mut f = Vec::with_capacity(n * d);
        gather(val, (0..n as StateId).map(|s| (i, s)), &mut f);
        for t in navmem_task::targets(sc.room_type()) {
            let see = seeing(sc, t);
            if !see.iter().any(|&x| x) {
                continue;
            }
            let s = valid.score_states(&f, d, &word(t)?, &infer);
            let best = (0..n)
                .max_by(|&a, &b| s[a].total_cmp(&s[b]))
                .expect("states");
            top_ok += see[best] as usize;
            top_n += 1;
            let entry = per_cat.entry(t.to_string()).or_default();
            entry.0.extend(&s);
            entry.1.extend(&see);
            all_s.extend(s);
            all_y.extend(see);
        }
    }
    let per_category_auc: BTreeMap<String, f64> = per_cat
        .iter()
        .filter_map(|(k, (s, y))| roc_auc(s, y).map(|a| (k.clone(), a)))
        .collect();
    let mut report = ObjectReport {
        seconds: 0.0,
        parameters: valid.num_params(),
        val_pairs: all_s.len(),
        auc: roc_auc(&all_s, &all_y).unwrap_or(0.5),
        mean_category_auc: per_category_auc.values().sum::<f64>()
            / per_category_auc.len().max(1) as f64,
        per_category_auc,
        top1_sees_target: top_ok as f64 / top_n.max(1) as f64,
        weights_file: out.display().to_string(),
    };
    report.seconds = t0.elapsed().as_secs_f64();
    save_named(out, &valid.named(), OBJECT_FORMAT, &report)?;
    Ok(report)
}

#[cfg(test)]
mod tests;
