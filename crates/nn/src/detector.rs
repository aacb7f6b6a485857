//! The target detector: a small fully convolutional network on the camera's RGB image and
//! its range image (metres from the camera to each pixel's surface, from the depth image
//! and the camera's intrinsics) that says, per target category and per cell of a coarse
//! grid over the view, whether that category is in that cell within reach (AI2-THOR's
//! visibility rule: closer than 1.5 m). A view's score for a category is its best cell's.
//!
//! It is trained on rendered views of training rooms with the renderer's instance ids and
//! depth as labels ([`DetectorData`], filled by the caller: this crate knows no simulator)
//! and at test time reads only the image, as a robot's detector would. Dense per-cell
//! labels teach it where the object is, which a per-view label alone (S_o's) leaves to
//! be guessed from a 7 x 7 feature map.

use std::collections::BTreeMap;
use std::path::Path;

use burn::module::{Module, Param};
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::optim::{AdamConfig, GradientsParams};
use burn::tensor::activation::{relu, sigmoid};
use burn::tensor::{Device, Tensor, TensorData};
use half::f16;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::compact::{to_named, CompactCnn, CompactConfig};
use crate::metrics::roc_auc;
use crate::weights::{safetensors_bytes, write_atomic, NamedTensor, StoreDtype, WeightMap};
use crate::NnError;

/// The detector's file format (metadata `format`).
pub const DETECTOR_FORMAT: &str = "navmem target detector v1 (RGB + range, per cell)";

/// Range values are clipped here (metres) before scaling: farther is "far".
const RANGE_CLIP: f32 = 5.0;

/// The detector's architecture and categories.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DetectorConfig {
    /// The trunk (square input size and conv layers), on 4-channel images.
    pub trunk: CompactConfig,
    /// The categories it detects, in output order.
    pub categories: Vec<String>,
}

impl DetectorConfig {
    /// 128 x 128 RGB + range -> 32 (4 x 4 patches) -> 16 -> 16 -> an 8 x 8 grid of cells
    /// with one logit per category each.
    pub fn new(categories: Vec<String>) -> Self {
        DetectorConfig {
            trunk: CompactConfig {
                input: 128,
                layers: vec![[32, 4, 4, 0], [64, 3, 2, 1], [64, 3, 1, 1], [96, 3, 2, 1]],
            },
            categories,
        }
    }
    /// Side of the output grid (cells per row).
    pub fn grid(&self) -> usize {
        self.trunk.output_shape()[1]
    }
}

/// The network: the trunk and a 1 x 1 conv head, one logit per category and cell.
#[derive(Module, Debug)]
pub struct DetectorNet {
    /// Conv + BatchNorm + ReLU blocks on the RGB + range image.
    pub trunk: CompactCnn,
    /// 1 x 1 conv: trunk channels -> one logit per category, per cell.
    pub head: Conv2d,
}

impl DetectorNet {
    fn init(cfg: &DetectorConfig, device: &Device) -> Self {
        let c = cfg.trunk.output_shape()[0];
        let mut head = Conv2dConfig::new([c, cfg.categories.len()], [1, 1]).init(device);
        // Objects are in few cells: start from a low prior instead of 50%.
        head.bias = Some(Param::from_tensor(
            Tensor::<1>::ones([cfg.categories.len()], device).mul_scalar(-4.0),
        ));
        DetectorNet {
            trunk: CompactCnn::init_with_inputs(&cfg.trunk, 4, device),
            head,
        }
    }
    /// Cell logits `[B, K, G, G]` of normalised images `[B, 4, S, S]`.
    pub fn cells(&self, x: Tensor<4>) -> Tensor<4> {
        self.head.forward(self.trunk.forward(x))
    }
}

/// A trained detector, for inference.
#[derive(Debug)]
pub struct Detector {
    net: DetectorNet,
    cfg: DetectorConfig,
    id: String,
    device: Device,
}

/// Images as the detector reads them: `n` views of `size x size` pixels, RGB bytes
/// (interleaved) and range in metres (0 where nothing is hit, read as far).
pub fn detector_input(rgb: &[u8], range: &[f32], n: usize, size: usize, dev: &Device) -> Tensor<4> {
    let plane = size * size;
    assert_eq!(rgb.len(), n * plane * 3, "{n} RGB images of {size}x{size}");
    assert_eq!(range.len(), n * plane, "{n} range images of {size}x{size}");
    let mut x = vec![0.0f32; n * 4 * plane];
    for i in 0..n {
        let dst = &mut x[i * 4 * plane..(i + 1) * 4 * plane];
        for p in 0..plane {
            for c in 0..3 {
                dst[c * plane + p] = rgb[(i * plane + p) * 3 + c] as f32 / 255.0 - 0.5;
            }
            let r = range[i * plane + p];
            let r = if r <= 0.0 {
                RANGE_CLIP
            } else {
                r.min(RANGE_CLIP)
            };
            // Unit steps of 1 m around the 1.5 m that matters.
            dst[3 * plane + p] = r - 1.5;
        }
    }
    Tensor::from_data(TensorData::new(x, [n, 4, size, size]), dev)
}

impl Detector {
    /// Load a detector written by [`train_detector`]; an error naming the file otherwise.
    pub fn load(path: &Path, device: &Device) -> Result<Self, NnError> {
        let wm = WeightMap::load(path)?;
        match wm.metadata.get("format") {
            Some(f) if f == DETECTOR_FORMAT => {}
            other => {
                return Err(NnError::Format(
                    path.to_path_buf(),
                    format!("expected a {DETECTOR_FORMAT} file, found format {other:?}"),
                ))
            }
        }
        let cfg: DetectorConfig = wm
            .metadata
            .get("config")
            .and_then(|s| serde_json::from_str(s).ok())
            .ok_or_else(|| NnError::Format(path.to_path_buf(), "no detector config".into()))?;
        cfg.trunk
            .check()
            .map_err(|e| NnError::Format(path.to_path_buf(), e))?;
        let trunk = CompactCnn::from_weights_with_inputs(&wm, &cfg.trunk, 4, device)?;
        let (c, k) = (cfg.trunk.output_shape()[0], cfg.categories.len());
        let w = wm.get("head.weight", &[k, c, 1, 1])?.to_vec();
        let b = wm.get("head.bias", &[k])?.to_vec();
        let mut head = Conv2dConfig::new([c, k], [1, 1]).init(device);
        head.weight =
            Param::from_tensor(Tensor::from_data(TensorData::new(w, [k, c, 1, 1]), device));
        head.bias = Some(Param::from_tensor(Tensor::from_data(
            TensorData::new(b, [k]),
            device,
        )));
        let id = format!("detector-{k}-in{}-{:016x}", cfg.trunk.input, wm.hash);
        Ok(Detector {
            net: DetectorNet { trunk, head },
            cfg,
            id,
            device: device.clone(),
        })
    }
    /// Identity of the weights (keys the detection cache).
    pub fn id(&self) -> &str {
        &self.id
    }
    /// The categories, in the order of [`Detector::detect`]'s scores.
    pub fn categories(&self) -> &[String] {
        &self.cfg.categories
    }
    /// Square input size in pixels.
    pub fn input_size(&self) -> usize {
        self.cfg.trunk.input
    }
    /// Per view and category, the probability that the category is within reach in view
    /// (the best cell's): `n x K` values, view-major.
    pub fn detect(&self, rgb: &[u8], range: &[f32], n: usize) -> Vec<f32> {
        let s = self.input_size();
        let k = self.cfg.categories.len();
        let mut out = Vec::with_capacity(n * k);
        for start in (0..n).step_by(256) {
            let m = (n - start).min(256);
            let x = detector_input(
                &rgb[start * s * s * 3..(start + m) * s * s * 3],
                &range[start * s * s..(start + m) * s * s],
                m,
                s,
                &self.device,
            );
            let p = sigmoid(self.net.cells(x).max_dims(&[2, 3]).reshape([m, k]));
            out.extend(p.into_data().try_into_vec::<f32>().expect("f32"));
        }
        out
    }
}

/// Labelled views for training or validating the detector.
#[derive(Debug, Clone, Default)]
pub struct DetectorData {
    /// Square image side in pixels.
    pub size: usize,
    /// Side of the label grid (the detector's output grid).
    pub grid: usize,
    /// Categories of the labels, in order.
    pub categories: Vec<String>,
    /// RGB bytes, `len x size x size x 3`.
    pub rgb: Vec<u8>,
    /// Range in metres (f16), `len x size x size`.
    pub range: Vec<f16>,
    /// 1 where the category is within reach in the cell: `len x K x grid x grid`.
    pub cells: Vec<u8>,
    /// The room of each view (validation groups its views by room).
    pub room: Vec<u32>,
    /// Views held.
    pub len: usize,
}

impl DetectorData {
    /// Empty data for views of `size` pixels labelled on a `grid` x `grid` grid.
    pub fn new(size: usize, grid: usize, categories: Vec<String>) -> Self {
        DetectorData {
            size,
            grid,
            categories,
            ..Default::default()
        }
    }
    /// Append another set with the same layout.
    pub fn extend(&mut self, o: DetectorData) {
        assert_eq!((o.size, o.grid), (self.size, self.grid), "same layout");
        self.rgb.extend(o.rgb);
        self.range.extend(o.range);
        self.cells.extend(o.cells);
        self.room.extend(o.room);
        self.len += o.len;
    }
    /// Whether view `i` sees category `k` within reach (any cell).
    pub fn sees(&self, i: usize, k: usize) -> bool {
        let g2 = self.grid * self.grid;
        let base = (i * self.categories.len() + k) * g2;
        self.cells[base..base + g2].iter().any(|&c| c != 0)
    }
    fn range_f32(&self, i: usize, out: &mut Vec<f32>) {
        let p = self.size * self.size;
        out.extend(self.range[i * p..(i + 1) * p].iter().map(|v| v.to_f32()));
    }
}

/// Training settings of the detector.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DetectorTrainConfig {
    /// Passes over the training views.
    pub epochs: usize,
    /// Views per optimiser step.
    pub batch: usize,
    /// Adam learning rate (cosine decay to 5% of it).
    pub lr: f64,
    /// Seed of the order and the initial weights.
    pub seed: u64,
    /// Show a progress bar.
    pub progress: bool,
}

impl Default for DetectorTrainConfig {
    fn default() -> Self {
        DetectorTrainConfig {
            epochs: 3,
            batch: 64,
            lr: 2e-3,
            seed: 2026,
            progress: true,
        }
    }
}

/// The detector's validation figures.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DetectorReport {
    /// Training views.
    pub train_views: usize,
    /// Validation views.
    pub val_views: usize,
    /// Trainable parameters.
    pub parameters: usize,
    /// Wall-clock seconds of training and validation.
    pub seconds: f64,
    /// Mean training loss per epoch (binary cross-entropy per cell and category).
    pub epoch_loss: Vec<f64>,
    /// ROC AUC of the view-level scores per category (categories with positives).
    pub per_category_auc: BTreeMap<String, f64>,
    /// Mean of the per-category AUCs.
    pub mean_auc: f64,
    /// Per category: precision and recall of the view-level score at 0.5.
    pub per_category_precision_recall: BTreeMap<String, (f64, f64)>,
    /// Per (val room, category present in it): does the room's top-scoring view see the
    /// category? The target-node choice over a whole room.
    pub top1_sees_target: f64,
    /// Where the weights were written.
    pub weights_file: String,
}

/// A trained network with its training record.
pub struct TrainedDetector {
    /// The detector, for inference.
    pub detector: Detector,
    /// Mean training loss per epoch.
    pub epoch_loss: Vec<f64>,
    /// Trainable parameters.
    pub parameters: usize,
}

/// Train the detector on `train` (validate it with [`DetectorFigures`] and write it
/// with [`Detector::save`]).
pub fn train_detector(
    train: &DetectorData,
    cfg: &DetectorTrainConfig,
) -> Result<TrainedDetector, NnError> {
    let dcfg = DetectorConfig::new(train.categories.clone());
    if train.len == 0 || train.size != dcfg.trunk.input || train.grid != dcfg.grid() {
        return Err(NnError::Other(format!(
            "detector training data: {} views of {} px on a {} grid (need > 0 views of {} px on a {} grid)",
            train.len,
            train.size,
            train.grid,
            dcfg.trunk.input,
            dcfg.grid()
        )));
    }
    let infer = crate::cpu_device();
    let device = infer.clone().autodiff();
    device.seed(cfg.seed);
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let mut net = DetectorNet::init(&dcfg, &device);
    let parameters = net.num_params();
    let mut optim = AdamConfig::new().init();
    let (s, g, k) = (train.size, train.grid, train.categories.len());
    let mut order: Vec<usize> = (0..train.len).collect();
    let total = (train.len.div_ceil(cfg.batch) * cfg.epochs).max(1);
    let mut step = 0;
    let mut epoch_loss = Vec::new();
    for epoch in 0..cfg.epochs {
        order.shuffle(&mut rng);
        let bar = crate::train::bar(
            cfg.progress,
            order.len().div_ceil(cfg.batch) as u64,
            &format!("detector {}/{}", epoch + 1, cfg.epochs),
        );
        let (mut sum, mut seen) = (0.0f64, 0usize);
        for batch in order.chunks(cfg.batch) {
            let b = batch.len();
            let (mut rgb, mut range, mut y) = (Vec::new(), Vec::new(), Vec::new());
            for &i in batch {
                rgb.extend_from_slice(&train.rgb[i * s * s * 3..(i + 1) * s * s * 3]);
                train.range_f32(i, &mut range);
                y.extend(
                    train.cells[i * k * g * g..(i + 1) * k * g * g]
                        .iter()
                        .map(|&c| c as f32),
                );
            }
            let logits = net.cells(detector_input(&rgb, &range, b, s, &device));
            let y = Tensor::<4>::from_data(TensorData::new(y, [b, k, g, g]), &device);
            // Per cell, plus per view (its best cell), so a view with the object in a
            // cell the labels round away still scores.
            let cell = bce(logits.clone(), y.clone());
            let view = bce(logits.max_dims(&[2, 3]), y.max_dims(&[2, 3]));
            let loss = cell.clone() + view;
            let grads = GradientsParams::from_grads(loss.backward(), &net);
            let frac = step as f64 / total as f64;
            let lr = cfg.lr * (0.05 + 0.95 * 0.5 * (1.0 + (std::f64::consts::PI * frac).cos()));
            net = optim.step(lr, net, grads);
            step += 1;
            sum += cell.into_scalar::<f32>() as f64 * b as f64;
            seen += b;
            bar.set_prefix(format!("bce {:.4}", sum / seen as f64));
            bar.inc(1);
        }
        bar.finish_and_clear();
        epoch_loss.push(sum / seen.max(1) as f64);
    }
    Ok(TrainedDetector {
        detector: Detector {
            net: net.valid(),
            cfg: dcfg,
            id: "detector-unsaved".into(),
            device: infer,
        },
        epoch_loss,
        parameters,
    })
}

/// Binary cross-entropy with logits (stable form), mean over every element.
fn bce<const D: usize>(logits: Tensor<D>, y: Tensor<D>) -> Tensor<1> {
    (relu(logits.clone()) - logits.clone() * y + logits.abs().neg().exp().log1p())
        .mean()
        .reshape([1])
}

/// Validation scores and labels, gathered room by room (a room's views need not be
/// kept): view-level scores `views x K` and whether each view sees each category.
#[derive(Debug, Clone, Default)]
pub struct DetectorFigures {
    scores: Vec<f32>,
    sees: Vec<bool>,
    room: Vec<u32>,
    categories: Vec<String>,
}

impl DetectorFigures {
    /// Figures over these categories (the detector's order).
    pub fn new(categories: Vec<String>) -> Self {
        DetectorFigures {
            categories,
            ..Default::default()
        }
    }
    /// Score `data`'s views with `det` and keep the scores and labels.
    pub fn add(&mut self, det: &Detector, data: &DetectorData) {
        assert_eq!(data.categories, self.categories, "same categories");
        let (s, k) = (data.size, data.categories.len());
        for start in (0..data.len).step_by(512) {
            let m = (data.len - start).min(512);
            let mut range = Vec::with_capacity(m * s * s);
            for i in start..start + m {
                data.range_f32(i, &mut range);
            }
            self.scores.extend(det.detect(
                &data.rgb[start * s * s * 3..(start + m) * s * s * 3],
                &range,
                m,
            ));
        }
        for i in 0..data.len {
            self.sees.extend((0..k).map(|c| data.sees(i, c)));
        }
        self.room.extend(&data.room);
    }
    /// Views gathered.
    pub fn len(&self) -> usize {
        self.room.len()
    }
    /// Whether no view was gathered.
    pub fn is_empty(&self) -> bool {
        self.room.is_empty()
    }
    /// The report of the gathered views (training fields left for the caller).
    pub fn report(&self) -> DetectorReport {
        let k = self.categories.len();
        let n = self.len();
        let (scores, sees) = (&self.scores, &self.sees);
        let mut per_category_auc = BTreeMap::new();
        let mut per_category_precision_recall = BTreeMap::new();
        for (c, name) in self.categories.iter().enumerate() {
            let sc: Vec<f32> = (0..n).map(|i| scores[i * k + c]).collect();
            let y: Vec<bool> = (0..n).map(|i| sees[i * k + c]).collect();
            if let Some(a) = roc_auc(&sc, &y) {
                per_category_auc.insert(name.clone(), a);
                let tp = sc.iter().zip(&y).filter(|(s, y)| **s >= 0.5 && **y).count();
                let pp = sc.iter().filter(|s| **s >= 0.5).count();
                let p = y.iter().filter(|y| **y).count();
                per_category_precision_recall.insert(
                    name.clone(),
                    (tp as f64 / pp.max(1) as f64, tp as f64 / p.max(1) as f64),
                );
            }
        }
        // Top-1 over each room's views, for each category the room shows somewhere.
        let mut rooms: BTreeMap<u32, Vec<usize>> = BTreeMap::new();
        for (i, &r) in self.room.iter().enumerate() {
            rooms.entry(r).or_default().push(i);
        }
        let (mut ok, mut cases) = (0usize, 0usize);
        for views in rooms.values() {
            for c in 0..k {
                if !views.iter().any(|&i| sees[i * k + c]) {
                    continue;
                }
                let best = views
                    .iter()
                    .copied()
                    .max_by(|&a, &b| scores[a * k + c].total_cmp(&scores[b * k + c]))
                    .expect("views");
                ok += sees[best * k + c] as usize;
                cases += 1;
            }
        }
        let mean_auc =
            per_category_auc.values().sum::<f64>() / per_category_auc.len().max(1) as f64;
        DetectorReport {
            train_views: 0,
            val_views: n,
            parameters: 0,
            seconds: 0.0,
            epoch_loss: Vec::new(),
            per_category_auc,
            mean_auc,
            per_category_precision_recall,
            top1_sees_target: ok as f64 / cases.max(1) as f64,
            weights_file: String::new(),
        }
    }
}

impl Detector {
    /// Write the weights (f16) with `report` in the metadata; returns the bytes written.
    pub fn save(&self, report: &DetectorReport, out: &Path) -> Result<usize, NnError> {
        save(self, report, out)
    }
}

fn save(det: &Detector, report: &DetectorReport, out: &Path) -> Result<usize, NnError> {
    let mut tensors: BTreeMap<String, NamedTensor> = BTreeMap::new();
    det.net.trunk.named_tensors("", &mut tensors);
    tensors.insert("head.weight".into(), to_named(det.net.head.weight.val()));
    if let Some(b) = &det.net.head.bias {
        tensors.insert("head.bias".into(), to_named(b.val()));
    }
    let mut meta = BTreeMap::new();
    meta.insert("format".to_string(), DETECTOR_FORMAT.to_string());
    meta.insert(
        "config".to_string(),
        serde_json::to_string(&det.cfg).expect("json"),
    );
    meta.insert(
        "report".to_string(),
        serde_json::to_string(report).expect("json"),
    );
    let bytes = safetensors_bytes(&tensors, StoreDtype::F16, &meta);
    write_atomic(out, &bytes)?;
    Ok(bytes.len())
}
