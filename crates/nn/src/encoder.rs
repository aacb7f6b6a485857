//! The image-encoder interface the rest of navmem uses, implemented by ResNet-18 (user
//! weights) and by the compact default CNN (shipped weights).

use std::path::{Path, PathBuf};

use burn::tensor::Device;

use crate::compact::{CompactCnn, CompactConfig};
use crate::resnet::{images_to_tensor, ResNet18};
use crate::weights::WeightMap;
use crate::NnError;

/// Turns first-person RGB images into feature maps.
///
/// ```
/// use navmem_nn::ImageEncoder;
///
/// /// The mean colour of each 4 x 4 image, in [0, 1], as 3 x 1 x 1 features.
/// struct MeanColour;
/// impl ImageEncoder for MeanColour {
///     fn id(&self) -> String { "mean-colour-4x4".into() }
///     fn input_size(&self) -> (usize, usize) { (4, 4) }
///     fn output_shape(&self) -> [usize; 3] { [3, 1, 1] }
///     fn encode(&self, rgb: &[u8], n: usize) -> Vec<f32> {
///         let px = 4 * 4;
///         let mut out = Vec::with_capacity(n * 3);
///         for img in rgb.chunks(px * 3).take(n) {
///             for c in 0..3 {
///                 let sum: u32 = img.iter().skip(c).step_by(3).map(|&v| v as u32).sum();
///                 out.push(sum as f32 / (255.0 * px as f32));
///             }
///         }
///         out
///     }
/// }
/// // Two images: all red, then all mid-grey.
/// let mut rgb = [255u8, 0, 0].repeat(16);
/// rgb.extend([51u8; 48]);
/// let f = MeanColour.encode(&rgb, 2);
/// assert_eq!(f, vec![1.0, 0.0, 0.0, 0.2, 0.2, 0.2]);
/// ```
pub trait ImageEncoder {
    /// Identity of the encoder, including a hash of its weights file: feature caches built
    /// with a different id are stale.
    fn id(&self) -> String;
    /// (width, height) of the images [`encode`](ImageEncoder::encode) takes.
    fn input_size(&self) -> (usize, usize);
    /// [C, H, W] of one image's features.
    fn output_shape(&self) -> [usize; 3];
    /// `n` uint8 RGB images (n x H x W x 3, row-major, interleaved, as the renderer writes
    /// them) to n x C x H x W features.
    fn encode(&self, rgb: &[u8], n: usize) -> Vec<f32>;
}

/// Images per forward pass: bounds the memory of large encode calls.
const CHUNK: usize = 32;

fn encode_chunked(
    rgb: &[u8],
    n: usize,
    (w, h): (usize, usize),
    out_len: usize,
    f: impl Fn(&[u8], usize) -> Vec<f32>,
) -> Vec<f32> {
    assert_eq!(
        rgb.len(),
        n * w * h * 3,
        "expected {n} RGB images of {w}x{h}"
    );
    let mut out = Vec::with_capacity(n * out_len);
    for (i, chunk) in rgb.chunks(CHUNK * w * h * 3).enumerate() {
        let m = (n - i * CHUNK).min(CHUNK);
        out.extend(f(chunk, m));
    }
    out
}

/// torchvision ResNet-18 up to layer4 (512 x 7 x 7 at 224 x 224).
pub struct ResNetEncoder {
    net: ResNet18,
    size: (usize, usize),
    id: String,
}

impl ResNetEncoder {
    /// Load torchvision weights (`.safetensors` or `.pth`) for `size` = (width, height)
    /// input images (224 x 224 as in SAVN).
    pub fn load(path: &Path, size: (usize, usize), device: &Device) -> Result<Self, NnError> {
        let wm = WeightMap::load(path)?;
        let net = ResNet18::from_weights(&wm, device)?;
        let id = format!(
            "resnet18-w{}-{}x{}-{:016x}",
            net.width, size.0, size.1, wm.hash
        );
        Ok(ResNetEncoder { net, size, id })
    }
}

impl ImageEncoder for ResNetEncoder {
    fn id(&self) -> String {
        self.id.clone()
    }
    fn input_size(&self) -> (usize, usize) {
        self.size
    }
    fn output_shape(&self) -> [usize; 3] {
        self.net.output_shape(self.size.1, self.size.0)
    }
    fn encode(&self, rgb: &[u8], n: usize) -> Vec<f32> {
        let [c, h, w] = self.output_shape();
        let (iw, ih) = self.size;
        encode_chunked(rgb, n, self.size, c * h * w, |x, m| {
            self.net.encode(x, m, ih, iw)
        })
    }
}

/// The compact default CNN with trained weights.
pub struct CompactEncoder {
    net: CompactCnn,
    cfg: CompactConfig,
    id: String,
    device: Device,
}

/// The shipped weights of the default encoder (in the repository's `weights/` folder);
/// `NAVMEM_ENCODER_WEIGHTS` overrides the path.
pub fn default_weights_path() -> PathBuf {
    if let Some(p) = std::env::var_os("NAVMEM_ENCODER_WEIGHTS") {
        return PathBuf::from(p);
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../weights/encoder_default.safetensors")
}

impl CompactEncoder {
    /// Load a compact-CNN weights file written by [`crate::train::train_encoder`] (its
    /// architecture is in the file's metadata, key `config`).
    pub fn load(path: &Path, device: &Device) -> Result<Self, NnError> {
        let wm = WeightMap::load(path)?;
        let cfg: CompactConfig = match wm.metadata.get("config") {
            Some(s) => serde_json::from_str(s).map_err(|e| {
                NnError::Format(path.to_path_buf(), format!("bad config metadata: {e}"))
            })?,
            None => CompactConfig::default(),
        };
        let net = CompactCnn::from_weights(&wm, &cfg, device)?;
        let [c, h, w] = cfg.output_shape();
        let id = format!("compact-{}x{}x{}-in{}-{:016x}", c, h, w, cfg.input, wm.hash);
        Ok(CompactEncoder {
            net,
            cfg,
            id,
            device: device.clone(),
        })
    }

    /// The shipped default encoder ([`default_weights_path`]).
    pub fn load_default(device: &Device) -> Result<Self, NnError> {
        Self::load(&default_weights_path(), device)
    }

    /// An encoder around an in-memory network (e.g. random-init baselines, training).
    pub fn from_net(net: CompactCnn, cfg: CompactConfig, id: String, device: &Device) -> Self {
        CompactEncoder {
            net,
            cfg,
            id,
            device: device.clone(),
        }
    }

    /// The CNN's architecture.
    pub fn config(&self) -> &CompactConfig {
        &self.cfg
    }
}

impl ImageEncoder for CompactEncoder {
    fn id(&self) -> String {
        self.id.clone()
    }
    fn input_size(&self) -> (usize, usize) {
        (self.cfg.input, self.cfg.input)
    }
    fn output_shape(&self) -> [usize; 3] {
        self.cfg.output_shape()
    }
    fn encode(&self, rgb: &[u8], n: usize) -> Vec<f32> {
        let [c, h, w] = self.output_shape();
        let s = self.cfg.input;
        encode_chunked(rgb, n, (s, s), c * h * w, |x, m| {
            let t = images_to_tensor(x, m, s, s, &self.device);
            self.net
                .forward(t)
                .into_data()
                .try_into_vec::<f32>()
                .expect("f32 features")
        })
    }
}
