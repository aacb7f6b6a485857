//! Training of the compact default encoder on rendered images of the *training* rooms,
//! supervised by the simulator (the in-project analogue of ImageNet pre-training):
//! - multi-label visible-object categories of the state (a linear head on the mean- and
//!   max-pooled map; binary cross-entropy), and
//! - a coarse depth map (a 1x1 conv head on the map, regressing the rendered depth averaged
//!   over each cell of the map's grid; squared error), so the map keeps spatial layout;
//! - optionally (`place_weight > 0`) a place term: InfoNCE between each image and one of
//!   its neighbour states (one action away), with the other images of the batch as
//!   negatives. Object and depth targets alone teach the features to ignore where the
//!   camera is (place retrieval below chance-level baselines); this term asks views one
//!   action apart to be closer, by cosine of the flattened map, than views of other places
//!   of the same room. Batches then hold groups of states of the same room, so most
//!   negatives are hard ones; pairs within one action are masked out as false negatives.
//!
//! Validation uses every state of the *val* rooms: per-category visibility ROC-AUC, depth
//! error, and nearest-neighbour place retrieval (is the most similar other state of the same
//! room within 1 / 2 actions?) against raw-pixel and random-network baselines.

use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;
use std::time::Instant;

use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{Linear, LinearConfig};
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::activation::{log_softmax, relu};
use burn::tensor::{Device, Tensor, TensorData};
use indicatif::{ProgressBar, ProgressStyle};
use navmem_sim::{
    generate, Camera, Frame, Layout, NavScene, Outputs, RenderScene, Renderer, SceneId, StateGraph,
    StateId, VisibilityConfig,
};
use navmem_task::{Split, SplitScheme};
use rand::seq::{IndexedRandom, SliceRandom};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::compact::{to_named, CompactCnn, CompactConfig};
use crate::metrics::{nearest_other, normalize_rows, roc_auc};
use crate::resnet::images_to_tensor;
use crate::weights::{safetensors_bytes, write_atomic, NamedTensor, StoreDtype};
use crate::NnError;

/// What to train and where to write it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TrainConfig {
    /// Training images, sampled evenly over the training rooms (random states).
    pub images: usize,
    /// Passes over the training images.
    pub epochs: usize,
    /// Images per optimiser step.
    pub batch: usize,
    /// Adam learning rate (cosine-decayed to 5% over the run).
    pub lr: f64,
    /// Weight of the depth loss (metres squared) against the visibility loss.
    pub depth_weight: f32,
    /// Weight of the place term (InfoNCE over neighbour views; 0: off).
    #[serde(default)]
    pub place_weight: f32,
    /// Temperature of the place term's cosine logits.
    #[serde(default = "default_place_temperature")]
    pub place_temperature: f32,
    /// States of one room per batch group when the place term is on (batch / group rooms).
    #[serde(default = "default_place_group")]
    pub place_group: usize,
    /// Seed of the image sampling, the batch order and the initial weights.
    pub seed: u64,
    /// Weights file (f16 safetensors); the report goes beside it as `.json`.
    pub out: PathBuf,
    /// The CNN's layers (and so its output shape).
    pub arch: CompactConfig,
    /// Val images scored after every epoch (a quick check; the final validation uses every
    /// state of the val rooms).
    pub monitor_images: usize,
    /// Place-retrieval queries per val room.
    pub retrieval_queries: usize,
    /// The training rooms (None: the 80 named ones; e.g. generated rooms,
    /// `navmem_task::generated_training_rooms`).
    pub train_rooms: Option<Vec<SceneId>>,
    /// Use only the first N training rooms (tests).
    pub max_train_scenes: Option<usize>,
    /// Use only the first N val rooms (tests).
    pub max_val_scenes: Option<usize>,
    /// Whether to show progress bars.
    pub progress: bool,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            images: 30_000,
            epochs: 4,
            batch: 64,
            lr: 2e-3,
            depth_weight: 1.0,
            place_weight: 0.0,
            place_temperature: default_place_temperature(),
            place_group: default_place_group(),
            seed: 2026,
            out: crate::default_weights_path(),
            arch: CompactConfig::default(),
            monitor_images: 1_000,
            retrieval_queries: 100,
            train_rooms: None,
            max_train_scenes: None,
            max_val_scenes: None,
            progress: true,
        }
    }
}

fn default_place_temperature() -> f32 {
    0.1
}
fn default_place_group() -> usize {
    16
}

/// Visibility AUC of one category on the val rooms.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CategoryAuc {
    /// The object category.
    pub category: String,
    /// Val states that see it.
    pub positives: usize,
    /// ROC AUC of the visibility logit (None without both positive and negative states).
    pub auc: Option<f64>,
}

/// Nearest-neighbour place retrieval on the val rooms.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Retrieval {
    /// Queries made (the states retrieved for).
    pub queries: usize,
    /// Fraction of queries whose nearest other state (cosine) is within 1 / 2 actions (BFS
    /// on the state graph, either direction).
    pub trained_within1: f64,
    /// As `trained_within1`, within 2 actions.
    pub trained_within2: f64,
    /// The same retrieval on the features of an untrained (randomly initialised) CNN, within 1.
    pub random_cnn_within1: f64,
    /// The same retrieval on the untrained CNN, within 2.
    pub random_cnn_within2: f64,
    /// 16x16 RGB thumbnails, mean-centred.
    pub pixels_within1: f64,
    /// As `pixels_within1`, within 2 actions.
    pub pixels_within2: f64,
    /// A random other state of the room.
    pub chance_within1: f64,
    /// As `chance_within1`, within 2 actions.
    pub chance_within2: f64,
}

/// Training and validation figures, also written next to the weights as JSON.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EncoderReport {
    /// The settings of the run.
    pub config: TrainConfig,
    /// [C, H, W] of one image's features.
    pub output_shape: [usize; 3],
    /// Parameters of the CNN (the heads not counted).
    pub parameters: usize,
    /// Bytes of one state's features cached as f16.
    pub bytes_per_state_f16: usize,
    /// The visibility head's categories, in logit order.
    pub categories: Vec<String>,
    /// Training rooms used.
    pub train_scenes: usize,
    /// Training images rendered.
    pub train_images: usize,
    /// Val rooms used.
    pub val_scenes: usize,
    /// Val states scored (every state of the val rooms).
    pub val_states: usize,
    /// Seconds spent preparing the data: rendering the training and monitor images, building
    /// the val rooms.
    pub seconds_data: f64,
    /// Seconds spent training.
    pub seconds_train: f64,
    /// Seconds spent on the final validation.
    pub seconds_validate: f64,
    /// Mean training loss of each epoch (visibility BCE, depth MSE).
    pub epoch_loss: Vec<(f64, f64)>,
    /// Per epoch with the place term: (InfoNCE loss, in-batch top-1 accuracy of the
    /// positive among the batch's views).
    #[serde(default)]
    pub epoch_place: Vec<(f64, f64)>,
    /// Mean AUC on the monitor images after each epoch.
    pub epoch_monitor_auc: Vec<f64>,
    /// Visibility AUC of every category on the val states.
    pub per_category_auc: Vec<CategoryAuc>,
    /// Mean over categories with at least 20 positive and 20 negative val states.
    pub mean_auc: f64,
    /// Number of categories in `mean_auc`.
    pub auc_categories: usize,
    /// Mean absolute error of the depth head per map cell, metres; and of predicting the
    /// training mean depth of each cell.
    pub depth_mae_m: f64,
    /// Mean absolute depth error per map cell in metres of the per-cell training mean
    /// (the baseline of `depth_mae_m`).
    pub depth_mae_baseline_m: f64,
    /// Place retrieval of the trained features against the baselines.
    pub retrieval: Retrieval,
    /// Single-thread encode speed at the input size (batches of 32).
    pub encode_images_per_s_1thread: f64,
    /// Where the weights were written.
    pub weights_file: PathBuf,
    /// Size of the weights file in bytes.
    pub weights_bytes: usize,
}

/// The encoder plus its training heads.
#[derive(Module, Debug)]
pub struct TrainNet {
    /// The encoder being trained.
    pub cnn: CompactCnn,
    /// Visibility head: mean- and max-pooled features (2C) -> one logit per category.
    pub cls: Linear,
    /// Depth head: a 1x1 conv, C -> 1 depth per map cell (metres).
    pub depth: Conv2d,
}

impl TrainNet {
    /// A freshly initialised encoder with heads for `categories` object categories.
    pub fn init(arch: &CompactConfig, categories: usize, device: &Device) -> Self {
        let c = arch.output_shape()[0];
        TrainNet {
            cnn: CompactCnn::init(arch, device),
            cls: LinearConfig::new(2 * c, categories).init(device),
            depth: Conv2dConfig::new([c, 1], [1, 1]).init(device),
        }
    }

    /// (features `[B, C, H, W]`, visibility logits `[B, K]`, depth `[B, 1, H, W]`).
    pub fn forward(&self, x: Tensor<4>) -> (Tensor<4>, Tensor<2>, Tensor<4>) {
        let f = self.cnn.forward(x);
        let [b, c, _, _] = f.dims();
        let mean = f.clone().mean_dims(&[2, 3]).reshape([b, c]);
        let max = f.clone().max_dims(&[2, 3]).reshape([b, c]);
        let logits = self.cls.forward(Tensor::cat(vec![mean, max], 1));
        let depth = self.depth.forward(f.clone());
        (f, logits, depth)
    }

    fn named_tensors(&self) -> BTreeMap<String, NamedTensor> {
        let mut m = BTreeMap::new();
        self.cnn.named_tensors("", &mut m);
        m.insert("heads.cls.weight".into(), to_named(self.cls.weight.val()));
        if let Some(b) = &self.cls.bias {
            m.insert("heads.cls.bias".into(), to_named(b.val()));
        }
        m.insert(
            "heads.depth.weight".into(),
            to_named(self.depth.weight.val()),
        );
        if let Some(b) = &self.depth.bias {
            m.insert("heads.depth.bias".into(), to_named(b.val()));
        }
        m
    }
}

/// Every object category of the 120 built-in rooms, sorted.
pub fn world_categories() -> Vec<String> {
    let mut cats: Vec<String> = SceneId::all()
        .collect::<Vec<_>>()
        .par_iter()
        .flat_map_iter(|&s| {
            generate(s)
                .objects
                .into_iter()
                .map(|o| o.category)
                .collect::<Vec<_>>()
        })
        .collect();
    cats.sort();
    cats.dedup();
    cats
}

/// Rendered images of a set of states with their targets.
#[derive(Default)]
struct ImageSet {
    rgb: Vec<u8>,
    /// Mean depth per cell of the map grid, metres.
    depth: Vec<f32>,
    /// 0/1 per category.
    labels: Vec<f32>,
    len: usize,
}

impl ImageSet {
    fn extend(&mut self, o: ImageSet) {
        self.rgb.extend(o.rgb);
        self.depth.extend(o.depth);
        self.labels.extend(o.labels);
        self.len += o.len;
    }
}

/// Per-cell mean depth (clipped at 10 m) on a g x g grid.
fn depth_grid(depth: &[f32], size: usize, g: usize, out: &mut Vec<f32>) {
    for gy in 0..g {
        let (y0, y1) = (gy * size / g, (gy + 1) * size / g);
        for gx in 0..g {
            let (x0, x1) = (gx * size / g, (gx + 1) * size / g);
            let mut s = 0.0;
            for y in y0..y1 {
                for x in x0..x1 {
                    s += depth[y * size + x].min(10.0);
                }
            }
            out.push(s / ((y1 - y0) * (x1 - x0)) as f32);
        }
    }
}

struct Context {
    categories: Vec<String>,
    cat_index: HashMap<String, usize>,
    size: usize,
    grid: usize,
}

fn build_scene(id: SceneId) -> (Layout, NavScene) {
    let layout = generate(id);
    let scene = NavScene::from_layout(&layout, &VisibilityConfig::default());
    (layout, scene)
}

fn render_states(ctx: &Context, layout: &Layout, scene: &NavScene, states: &[StateId]) -> ImageSet {
    let rs = RenderScene::new(layout);
    let k = ctx.categories.len();
    let parts: Vec<ImageSet> = states
        .par_chunks(64)
        .map_init(
            || (Renderer::new(ctx.size, ctx.size), Frame::default()),
            |(r, frame), chunk| {
                let mut set = ImageSet::default();
                for &s in chunk {
                    let cam = Camera::at_state(scene.graph.key(s), navmem_sim::DEFAULT_FOV);
                    r.render_into(
                        &rs,
                        &cam,
                        Outputs {
                            rgb: true,
                            depth: true,
                            instance: false,
                        },
                        frame,
                    );
                    set.rgb.extend_from_slice(&frame.rgb);
                    depth_grid(&frame.depth, ctx.size, ctx.grid, &mut set.depth);
                    let mut lab = vec![0.0f32; k];
                    for &o in scene.visibility.visible(s) {
                        let cat = &scene.objects[o as usize].category;
                        lab[ctx.cat_index[cat]] = 1.0;
                    }
                    set.labels.extend(lab);
                    set.len += 1;
                }
                set
            },
        )
        .collect();
    let mut all = ImageSet::default();
    for p in parts {
        all.extend(p);
    }
    all
}

fn scenes_of(split: Split, rooms: Option<&[SceneId]>, limit: Option<usize>) -> Vec<SceneId> {
    let v: Vec<SceneId> = rooms.map_or_else(|| SplitScheme::Paper.scenes(split), <[_]>::to_vec);
    match limit {
        Some(n) => {
            // Spread over room types: take every (len / n)-th scene.
            let step = (v.len() / n.max(1)).max(1);
            v.into_iter().step_by(step).take(n).collect()
        }
        None => v,
    }
}

pub(crate) fn bar(show: bool, len: u64, msg: &str) -> ProgressBar {
    if !show {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template(
            "{msg:>12} [{bar:30}] {pos}/{len} {per_sec} eta {eta} {prefix}",
        )
        .unwrap()
        .progress_chars("=> "),
    );
    pb.set_message(msg.to_string());
    pb
}

/// Run the inference network over images; returns (features, logits, depth) flattened.
fn run_net(
    net: &TrainNet,
    set_rgb: &[u8],
    n: usize,
    size: usize,
    device: &Device,
) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
    let (mut f, mut l, mut d) = (Vec::new(), Vec::new(), Vec::new());
    let img = size * size * 3;
    for (i, chunk) in set_rgb[..n * img].chunks(32 * img).enumerate() {
        let m = (n - i * 32).min(32);
        let x = images_to_tensor(chunk, m, size, size, device);
        let (ff, ll, dd) = net.forward(x);
        f.extend(ff.into_data().try_into_vec::<f32>().expect("f32"));
        l.extend(ll.into_data().try_into_vec::<f32>().expect("f32"));
        d.extend(dd.into_data().try_into_vec::<f32>().expect("f32"));
    }
    (f, l, d)
}

fn mean_auc(
    logits: &[f32],
    labels: &[f32],
    k: usize,
    min_count: usize,
) -> (Vec<CategoryAuc>, f64, usize) {
    let n = labels.len() / k;
    let mut per = Vec::new();
    let (mut sum, mut cnt) = (0.0, 0);
    for c in 0..k {
        let scores: Vec<f32> = (0..n).map(|i| logits[i * k + c]).collect();
        let lab: Vec<bool> = (0..n).map(|i| labels[i * k + c] > 0.5).collect();
        let pos = lab.iter().filter(|&&b| b).count();
        let auc = roc_auc(&scores, &lab);
        if let Some(a) = auc {
            if pos >= min_count && n - pos >= min_count {
                sum += a;
                cnt += 1;
            }
        }
        per.push(CategoryAuc {
            category: String::new(),
            positives: pos,
            auc,
        });
    }
    (per, if cnt > 0 { sum / cnt as f64 } else { f64::NAN }, cnt)
}

/// 16x16 RGB thumbnails, mean-centred per image.
fn thumbnails(rgb: &[u8], n: usize, size: usize) -> Vec<f32> {
    let t = 16;
    let b = size / t;
    let mut out = Vec::with_capacity(n * t * t * 3);
    for i in 0..n {
        let img = &rgb[i * size * size * 3..(i + 1) * size * size * 3];
        let start = out.len();
        for ty in 0..t {
            for tx in 0..t {
                for c in 0..3 {
                    let mut s = 0u32;
                    for y in ty * b..(ty + 1) * b {
                        for x in tx * b..(tx + 1) * b {
                            s += img[(y * size + x) * 3 + c] as u32;
                        }
                    }
                    out.push(s as f32 / (b * b) as f32);
                }
            }
        }
        let m = out[start..].iter().sum::<f32>() / (t * t * 3) as f32;
        out[start..].iter_mut().for_each(|v| *v -= m);
    }
    out
}

/// Train the compact encoder, validate it, write the weights (f16 safetensors, atomically,
/// after every epoch) and the JSON report beside them.
pub fn train_encoder(cfg: &TrainConfig) -> Result<EncoderReport, NnError> {
    cfg.arch
        .check()
        .map_err(|e| NnError::Other(format!("encoder architecture: {e}")))?;
    let t0 = Instant::now();
    let infer_device = crate::cpu_device();
    let device = infer_device.clone().autodiff();
    let categories = world_categories();
    let k = categories.len();
    let [c_out, grid, _] = cfg.arch.output_shape();
    let ctx = Context {
        cat_index: categories
            .iter()
            .enumerate()
            .map(|(i, c)| (c.clone(), i))
            .collect(),
        categories: categories.clone(),
        size: cfg.arch.input,
        grid,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);

    // Training images: an even share of random states from every training room.
    let train_ids = scenes_of(
        Split::Train,
        cfg.train_rooms.as_deref(),
        cfg.max_train_scenes,
    );
    let per_scene = cfg.images.div_ceil(train_ids.len().max(1));
    tracing::info!(
        scenes = train_ids.len(),
        per_scene,
        "rendering training images"
    );
    let pb = bar(cfg.progress, train_ids.len() as u64, "render train");
    let seeds: Vec<u64> = train_ids
        .iter()
        .map(|_| rand::Rng::random(&mut rng))
        .collect();
    let place = cfg.place_weight > 0.0;
    let parts: Vec<SceneImages> = train_ids
        .par_iter()
        .zip(seeds)
        .map(|(&id, seed)| {
            let (layout, scene) = build_scene(id);
            let mut srng = ChaCha8Rng::seed_from_u64(seed);
            let mut states: Vec<StateId> = (0..scene.graph.len() as StateId).collect();
            states.shuffle(&mut srng);
            states.truncate(per_scene);
            let set = render_states(&ctx, &layout, &scene, &states);
            // The place term's positive of each state: a random state one action away.
            let (positives, pos_set) = if place {
                let p: Vec<StateId> = states
                    .iter()
                    .map(|&s| {
                        let near: Vec<StateId> = scene
                            .graph
                            .successors(s)
                            .map(|(_, t)| t)
                            .filter(|&t| t != s)
                            .collect();
                        near.choose(&mut srng).copied().unwrap_or(s)
                    })
                    .collect();
                let ps = render_states(&ctx, &layout, &scene, &p);
                (p, Some(ps))
            } else {
                (Vec::new(), None)
            };
            pb.inc(1);
            SceneImages {
                set,
                pos_set,
                states,
                positives,
                graph: place.then_some(scene.graph),
            }
        })
        .collect();
    pb.finish_and_clear();
    let mut train = ImageSet::default();
    let mut pos = ImageSet::default();
    // Per training image: its room (index into `graphs`), state and positive's state.
    let mut scene_of = Vec::new();
    let mut state_of = Vec::new();
    let mut pos_state_of = Vec::new();
    let mut ranges = Vec::new();
    let mut graphs = Vec::new();
    for (si, p) in parts.into_iter().enumerate() {
        ranges.push(train.len..train.len + p.set.len);
        scene_of.extend(std::iter::repeat_n(si, p.set.len));
        state_of.extend(p.states);
        pos_state_of.extend(p.positives);
        train.extend(p.set);
        if let Some(ps) = p.pos_set {
            pos.extend(ps);
        }
        graphs.extend(p.graph);
    }
    // Per-cell mean depth of the training images: the depth baseline.
    let cells = grid * grid;
    let mut depth_mean = vec![0.0f64; cells];
    for i in 0..train.len {
        for (j, m) in depth_mean.iter_mut().enumerate() {
            *m += train.depth[i * cells + j] as f64 / train.len as f64;
        }
    }

    // Val rooms: built once, used for monitoring and the final validation.
    let val_ids = scenes_of(Split::Val, None, cfg.max_val_scenes);
    let val_scenes: Vec<(Layout, NavScene)> =
        val_ids.par_iter().map(|&id| build_scene(id)).collect();
    let mut monitor = ImageSet::default();
    let per_val = cfg.monitor_images.div_ceil(val_scenes.len().max(1));
    for (layout, scene) in &val_scenes {
        let mut states: Vec<StateId> = (0..scene.graph.len() as StateId).collect();
        states.shuffle(&mut rng);
        states.truncate(per_val);
        monitor.extend(render_states(&ctx, layout, scene, &states));
    }
    let seconds_data = t0.elapsed().as_secs_f64();
    tracing::info!(
        images = train.len,
        seconds = seconds_data,
        "training data ready"
    );

    // Training.
    let t1 = Instant::now();
    device.seed(cfg.seed);
    let mut net = TrainNet::init(&cfg.arch, k, &device);
    let random_net = net.valid();
    let parameters = net.cnn.num_params();
    let mut optim = AdamConfig::new().init();
    let img = ctx.size * ctx.size * 3;
    let steps_per_epoch = train.len.div_ceil(cfg.batch);
    let total_steps = (steps_per_epoch * cfg.epochs).max(1);
    let mut step = 0usize;
    let mut epoch_loss = Vec::new();
    let mut epoch_monitor_auc = Vec::new();
    let mut order: Vec<usize> = (0..train.len).collect();
    let mut epoch_place = Vec::new();
    for epoch in 0..cfg.epochs {
        let batches: Vec<Vec<usize>> = if place {
            grouped_batches(&ranges, cfg.batch, cfg.place_group, &mut rng)
        } else {
            order.shuffle(&mut rng);
            order.chunks(cfg.batch).map(<[usize]>::to_vec).collect()
        };
        let pb = bar(
            cfg.progress,
            batches.len() as u64,
            &format!("epoch {}/{}", epoch + 1, cfg.epochs),
        );
        let (mut sum_bce, mut sum_mse, mut seen) = (0.0f64, 0.0f64, 0usize);
        let (mut sum_place, mut sum_top1) = (0.0f64, 0.0f64);
        for batch in &batches {
            let b = batch.len();
            // Anchors, then (with the place term) their positives, mirrored alike.
            let n_img = if place { 2 * b } else { b };
            let mut rgb = Vec::with_capacity(n_img * img);
            let mut lab = Vec::with_capacity(n_img * k);
            let mut dep = Vec::with_capacity(n_img * cells);
            let mirror: Vec<bool> = batch
                .iter()
                .map(|_| rand::Rng::random::<bool>(&mut rng))
                .collect();
            let sets: &[&ImageSet] = if place { &[&train, &pos] } else { &[&train] };
            for set in sets {
                for (&i, &m) in batch.iter().zip(&mirror) {
                    push_image(set, i, m, ctx.size, grid, k, &mut rgb, &mut lab, &mut dep);
                }
            }
            let x = images_to_tensor(&rgb, n_img, ctx.size, ctx.size, &device);
            let y = Tensor::<2>::from_data(TensorData::new(lab, [n_img, k]), &device);
            let d = Tensor::<4>::from_data(TensorData::new(dep, [n_img, 1, grid, grid]), &device);
            let (feats, logits, dpred) = net.forward(x);
            // Binary cross-entropy with logits, stable form.
            // Summed over categories (most are rare): the visibility loss keeps its weight
            // against the depth loss. Reported per label.
            let bce = (relu(logits.clone()) - logits.clone() * y
                + logits.abs().neg().exp().log1p())
            .sum()
            .div_scalar(n_img as f32);
            let mse = (dpred - d).powi_scalar(2).mean();
            let mut loss = bce.clone() + mse.clone().mul_scalar(cfg.depth_weight);
            if place {
                let mask = false_negative_mask(batch, &scene_of, &state_of, &pos_state_of, &graphs);
                let (lp, top1) = place_loss(feats, b, cfg.place_temperature, mask, &device);
                sum_place += lp.clone().into_scalar::<f32>() as f64 * b as f64;
                sum_top1 += top1 * b as f64;
                loss = loss + lp.mul_scalar(cfg.place_weight);
            }
            let grads = GradientsParams::from_grads(loss.backward(), &net);
            let frac = (step as f64 / total_steps as f64).min(1.0);
            let lr = cfg.lr * (0.05 + 0.95 * 0.5 * (1.0 + (std::f64::consts::PI * frac).cos()));
            net = optim.step(lr, net, grads);
            step += 1;
            let (lb, lm) = (
                bce.into_scalar::<f32>() as f64 / k as f64,
                mse.into_scalar::<f32>() as f64,
            );
            sum_bce += lb * b as f64;
            sum_mse += lm * b as f64;
            seen += b;
            pb.set_prefix(format!(
                "bce {:.4} depth {:.3}{}",
                sum_bce / seen as f64,
                sum_mse / seen as f64,
                if place {
                    format!(
                        " place {:.3} (top-1 {:.0}%)",
                        sum_place / seen as f64,
                        100.0 * sum_top1 / seen as f64
                    )
                } else {
                    String::new()
                }
            ));
            pb.inc(1);
        }
        pb.finish_and_clear();
        let valid = net.valid();
        let (_, logits, _) = run_net(&valid, &monitor.rgb, monitor.len, ctx.size, &infer_device);
        let (_, auc, _) = mean_auc(&logits, &monitor.labels, k, 5);
        epoch_loss.push((sum_bce / seen.max(1) as f64, sum_mse / seen.max(1) as f64));
        if place {
            epoch_place.push((
                sum_place / seen.max(1) as f64,
                sum_top1 / seen.max(1) as f64,
            ));
        }
        epoch_monitor_auc.push(auc);
        let msg = format!(
            "epoch {}/{}: bce {:.4}, depth mse {:.3}{}, monitor mean AUC {:.3} ({:.0} s)",
            epoch + 1,
            cfg.epochs,
            sum_bce / seen.max(1) as f64,
            sum_mse / seen.max(1) as f64,
            epoch_place
                .last()
                .filter(|_| place)
                .map(|(l, t)| format!(", place {l:.3} (in-batch top-1 {:.1}%)", 100.0 * t))
                .unwrap_or_default(),
            auc,
            t1.elapsed().as_secs_f64()
        );
        if cfg.progress {
            eprintln!("{msg}");
        }
        tracing::info!("{msg}");
        save(&valid, cfg, &categories)?;
    }
    let seconds_train = t1.elapsed().as_secs_f64();
    let train_images = train.len;
    drop(train);
    drop(pos);
    let valid = net.valid();
    let weights_bytes = save(&valid, cfg, &categories)?;

    // Validation on every state of the val rooms.
    let t2 = Instant::now();
    let dim = c_out * cells;
    let mut all_logits = Vec::new();
    let mut all_labels = Vec::new();
    let (mut dep_err, mut dep_base, mut dep_n) = (0.0f64, 0.0f64, 0usize);
    let mut hits = [0usize; 8];
    let mut queries = 0usize;
    let mut val_states = 0usize;
    let pb = bar(cfg.progress, val_scenes.len() as u64, "validate");
    for (layout, scene) in &val_scenes {
        let states: Vec<StateId> = (0..scene.graph.len() as StateId).collect();
        let set = render_states(&ctx, layout, scene, &states);
        let (mut feats, logits, dpred) =
            run_net(&valid, &set.rgb, set.len, ctx.size, &infer_device);
        let (mut rfeats, _, _) = run_net(&random_net, &set.rgb, set.len, ctx.size, &infer_device);
        let mut thumbs = thumbnails(&set.rgb, set.len, ctx.size);
        for (i, (p, t)) in dpred.iter().zip(&set.depth).enumerate() {
            dep_err += (p - t).abs() as f64;
            dep_base += (depth_mean[i % cells] - *t as f64).abs();
            dep_n += 1;
        }
        all_logits.extend(logits);
        all_labels.extend(set.labels);
        val_states += set.len;
        normalize_rows(&mut feats, dim);
        normalize_rows(&mut rfeats, dim);
        normalize_rows(&mut thumbs, 16 * 16 * 3);
        let mut qs = states.clone();
        qs.shuffle(&mut rng);
        qs.truncate(cfg.retrieval_queries);
        let n = set.len;
        let res: Vec<[usize; 8]> = qs
            .par_iter()
            .map(|&q| {
                // Either direction counts: the state one step behind sees nearly the same view.
                let dist = scene.graph.distances_either_way(q);
                let qi = q as usize;
                let mut h = [0usize; 8];
                let mut add = |slot: usize, nn: usize| {
                    if dist[nn] <= 1 {
                        h[slot] += 1;
                    }
                    if dist[nn] <= 2 {
                        h[slot + 1] += 1;
                    }
                };
                add(0, nearest_other(&feats, dim, qi));
                add(2, nearest_other(&rfeats, dim, qi));
                add(4, nearest_other(&thumbs, 16 * 16 * 3, qi));
                // Chance: expected hits of a uniformly random other state, scaled by n - 1.
                let w1 = (0..n).filter(|&j| j != qi && dist[j] <= 1).count();
                let w2 = (0..n).filter(|&j| j != qi && dist[j] <= 2).count();
                h[6] = w1 * 1_000_000 / (n - 1).max(1);
                h[7] = w2 * 1_000_000 / (n - 1).max(1);
                h
            })
            .collect();
        for h in res {
            for j in 0..8 {
                hits[j] += h[j];
            }
            queries += 1;
        }
        pb.inc(1);
    }
    pb.finish_and_clear();
    let (mut per_category_auc, mean_auc_v, auc_categories) =
        mean_auc(&all_logits, &all_labels, k, 20);
    for (p, c) in per_category_auc.iter_mut().zip(&categories) {
        p.category = c.clone();
    }
    let qf = queries.max(1) as f64;
    let retrieval = Retrieval {
        queries,
        trained_within1: hits[0] as f64 / qf,
        trained_within2: hits[1] as f64 / qf,
        random_cnn_within1: hits[2] as f64 / qf,
        random_cnn_within2: hits[3] as f64 / qf,
        pixels_within1: hits[4] as f64 / qf,
        pixels_within2: hits[5] as f64 / qf,
        chance_within1: hits[6] as f64 / 1e6 / qf,
        chance_within2: hits[7] as f64 / 1e6 / qf,
    };
    let seconds_validate = t2.elapsed().as_secs_f64();

    // Encode speed on one thread.
    let encode_images_per_s_1thread = {
        let n = 128;
        let rgb: Vec<u8> = (0..n * img).map(|i| (i * 31 % 251) as u8).collect();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .map_err(|e| NnError::Other(e.to_string()))?;
        pool.install(|| {
            let _ = run_net(&valid, &rgb[..32 * img], 32, ctx.size, &infer_device);
            let t = Instant::now();
            let _ = run_net(&valid, &rgb, n, ctx.size, &infer_device);
            n as f64 / t.elapsed().as_secs_f64()
        })
    };

    let report = EncoderReport {
        config: cfg.clone(),
        output_shape: cfg.arch.output_shape(),
        parameters,
        bytes_per_state_f16: dim * 2,
        categories,
        train_scenes: train_ids.len(),
        train_images,
        val_scenes: val_scenes.len(),
        val_states,
        seconds_data,
        seconds_train,
        seconds_validate,
        epoch_loss,
        epoch_place,
        epoch_monitor_auc,
        per_category_auc,
        mean_auc: mean_auc_v,
        auc_categories,
        depth_mae_m: dep_err / dep_n.max(1) as f64,
        depth_mae_baseline_m: dep_base / dep_n.max(1) as f64,
        retrieval,
        encode_images_per_s_1thread,
        weights_file: cfg.out.clone(),
        weights_bytes,
    };
    let json = serde_json::to_vec_pretty(&report).expect("json");
    write_atomic(&cfg.out.with_extension("json"), &json)?;
    Ok(report)
}

/// One training room's images (and, with the place term, its states' positives).
struct SceneImages {
    set: ImageSet,
    pos_set: Option<ImageSet>,
    states: Vec<StateId>,
    positives: Vec<StateId>,
    graph: Option<StateGraph>,
}

/// Append image `i` of `set` (mirrored or not: labels do not change, the depth grid
/// mirrors) to a batch.
#[allow(clippy::too_many_arguments)]
fn push_image(
    set: &ImageSet,
    i: usize,
    mirror: bool,
    size: usize,
    grid: usize,
    k: usize,
    rgb: &mut Vec<u8>,
    lab: &mut Vec<f32>,
    dep: &mut Vec<f32>,
) {
    let img = size * size * 3;
    let cells = grid * grid;
    let (src, dsrc) = (
        &set.rgb[i * img..(i + 1) * img],
        &set.depth[i * cells..(i + 1) * cells],
    );
    lab.extend_from_slice(&set.labels[i * k..(i + 1) * k]);
    if mirror {
        for r in src.chunks_exact(size * 3) {
            for px in r.chunks_exact(3).rev() {
                rgb.extend_from_slice(px);
            }
        }
        for r in dsrc.chunks_exact(grid) {
            dep.extend(r.iter().rev());
        }
    } else {
        rgb.extend_from_slice(src);
        dep.extend_from_slice(dsrc);
    }
}

/// Batches for the place term: each room's images shuffled and cut into groups of
/// `group`, the groups shuffled and `batch / group` of them per batch, so a batch holds
/// several states of each of its rooms (hard negatives for the place term).
fn grouped_batches(
    ranges: &[std::ops::Range<usize>],
    batch: usize,
    group: usize,
    rng: &mut ChaCha8Rng,
) -> Vec<Vec<usize>> {
    let group = group.clamp(1, batch.max(1));
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for r in ranges {
        let mut idx: Vec<usize> = r.clone().collect();
        idx.shuffle(rng);
        groups.extend(idx.chunks(group).map(<[usize]>::to_vec));
    }
    groups.shuffle(rng);
    let per = (batch / group).max(1);
    groups.chunks(per).map(|g| g.concat()).collect()
}

/// Additive mask of the place term's logits [b, b]: anchor i against positive j (j != i)
/// of the same room within one action of each other is not a negative (-1e4).
fn false_negative_mask(
    batch: &[usize],
    scene_of: &[usize],
    state_of: &[StateId],
    pos_state_of: &[StateId],
    graphs: &[StateGraph],
) -> Vec<f32> {
    let b = batch.len();
    let mut m = vec![0.0f32; b * b];
    for (r, &i) in batch.iter().enumerate() {
        let g = &graphs[scene_of[i]];
        let a = state_of[i];
        for (c, &j) in batch.iter().enumerate() {
            if r == c || scene_of[j] != scene_of[i] {
                continue;
            }
            let p = pos_state_of[j];
            let near = p == a
                || g.successors(a).any(|(_, t)| t == p)
                || g.successors(p).any(|(_, t)| t == a);
            if near {
                m[r * b + c] = -1e4;
            }
        }
    }
    m
}

/// InfoNCE between the first `b` maps (anchors) and the next `b` (their positives), by
/// cosine of the flattened maps over `temperature`, both directions; returns the loss and
/// the in-batch top-1 accuracy of the anchor-to-positive direction.
// `slice([0..b])` is burn's one-range-per-dimension slice, not a vec of ranges.
#[allow(clippy::single_range_in_vec_init)]
fn place_loss(
    feats: Tensor<4>,
    b: usize,
    temperature: f32,
    mask: Vec<f32>,
    device: &Device,
) -> (Tensor<1>, f64) {
    let [n, c, h, w] = feats.dims();
    let z = feats.reshape([n, c * h * w]);
    let norm = z.clone().powi_scalar(2).sum_dim(1).sqrt().add_scalar(1e-6);
    let z = z / norm;
    let za = z.clone().slice([0..b]);
    let zp = z.slice([b..2 * b]);
    let mask = Tensor::<2>::from_data(TensorData::new(mask, [b, b]), device);
    let logits = za.matmul(zp.transpose()).div_scalar(temperature) + mask;
    let eye = Tensor::<2>::eye(b, device);
    let ce = |l: Tensor<2>| {
        (log_softmax(l, 1) * eye.clone())
            .sum()
            .neg()
            .div_scalar(b as f32)
    };
    let top1 = {
        let v: Vec<f32> = logits.clone().into_data().try_to_vec::<f32>().expect("f32");
        (0..b)
            .filter(|&r| {
                let row = &v[r * b..(r + 1) * b];
                (0..b).all(|c| c == r || row[c] < row[r])
            })
            .count() as f64
            / b.max(1) as f64
    };
    let loss = (ce(logits.clone()) + ce(logits.transpose())).div_scalar(2.0);
    (loss.reshape([1]), top1)
}

/// Write the weights (trunk + heads) as f16 safetensors with the architecture and the
/// category list in the metadata; returns the file size.
fn save(net: &TrainNet, cfg: &TrainConfig, categories: &[String]) -> Result<usize, NnError> {
    let mut meta = BTreeMap::new();
    meta.insert(
        "format".to_string(),
        "navmem compact encoder v1".to_string(),
    );
    meta.insert(
        "config".to_string(),
        serde_json::to_string(&cfg.arch).expect("json"),
    );
    meta.insert(
        "categories".to_string(),
        serde_json::to_string(categories).expect("json"),
    );
    meta.insert(
        "heads".to_string(),
        "heads.cls: linear on [mean-pool, max-pool] (burn layout [in, out]) -> visibility logits per category; heads.depth: 1x1 conv -> mean depth (m) per cell".to_string(),
    );
    let bytes = safetensors_bytes(&net.named_tensors(), StoreDtype::F16, &meta);
    write_atomic(&cfg.out, &bytes)?;
    Ok(bytes.len())
}

#[cfg(test)]
mod tests;
