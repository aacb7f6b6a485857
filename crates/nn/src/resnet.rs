//! The torchvision ResNet-18 trunk (up to layer4), eval-mode BatchNorm, loading a
//! torchvision state dict by key name.
//!
//! conv1 7x7/2 (no bias), bn1, ReLU, max-pool 3x3/2 (padding 1), then layer1-4 of two
//! BasicBlocks each (3x3 conv, bn, ReLU, 3x3 conv, bn, + identity or the 1x1/2 conv + bn
//! `downsample` of the first block of layers 2-4, ReLU). The base width is read from
//! `conv1.weight` (64 in torchvision; tests use smaller widths to stay fast), so a
//! 224x224 image gives 512x7x7 with torchvision weights.

use burn::module::{Param, RunningState};
use burn::nn::conv::Conv2d;
use burn::nn::pool::{MaxPool2d, MaxPool2dConfig};
use burn::nn::{BatchNorm, PaddingConfig2d};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor, TensorData};

use crate::weights::WeightMap;
use crate::NnError;

/// ImageNet channel means and standard deviations (torchvision's).
pub const IMAGENET_MEAN: [f32; 3] = [0.485, 0.456, 0.406];
/// ImageNet channel standard deviations (torchvision's), R, G, B.
pub const IMAGENET_STD: [f32; 3] = [0.229, 0.224, 0.225];

/// uint8 RGB images (n x H x W x 3, interleaved, as rendered) to a normalised NCHW tensor.
pub fn images_to_tensor(rgb: &[u8], n: usize, h: usize, w: usize, device: &Device) -> Tensor<4> {
    assert_eq!(
        rgb.len(),
        n * h * w * 3,
        "expected {n} images of {w}x{h}x3 bytes"
    );
    let plane = h * w;
    let mut out = vec![0.0f32; n * 3 * plane];
    let scale: [f32; 3] = std::array::from_fn(|c| 1.0 / (255.0 * IMAGENET_STD[c]));
    let shift: [f32; 3] = std::array::from_fn(|c| IMAGENET_MEAN[c] / IMAGENET_STD[c]);
    for i in 0..n {
        let src = &rgb[i * plane * 3..(i + 1) * plane * 3];
        let dst = &mut out[i * 3 * plane..(i + 1) * 3 * plane];
        for (p, px) in src.chunks_exact(3).enumerate() {
            for c in 0..3 {
                dst[c * plane + p] = px[c] as f32 * scale[c] - shift[c];
            }
        }
    }
    Tensor::from_data(TensorData::new(out, [n, 3, h, w]), device)
}

/// A conv layer without bias from `{key}.weight` of shape [cout, cin, k, k].
#[allow(clippy::too_many_arguments)]
pub(crate) fn load_conv(
    wm: &WeightMap,
    key: &str,
    cin: usize,
    cout: usize,
    k: usize,
    stride: usize,
    pad: usize,
    device: &Device,
) -> Result<Conv2d, NnError> {
    let shape = [cout, cin, k, k];
    let w = wm.get(&format!("{key}.weight"), &shape)?;
    Ok(Conv2d {
        weight: Param::from_data(TensorData::new(w.to_vec(), shape), device),
        bias: None,
        stride: [stride, stride],
        kernel_size: [k, k],
        dilation: [1, 1],
        groups: 1,
        padding: PaddingConfig2d::Explicit(pad, pad, pad, pad),
    })
}

/// An eval-mode BatchNorm from `{key}.weight/bias/running_mean/running_var`.
pub(crate) fn load_bn(
    wm: &WeightMap,
    key: &str,
    c: usize,
    device: &Device,
) -> Result<BatchNorm, NnError> {
    let t = |name: &str| -> Result<Tensor<1>, NnError> {
        let v = wm.get(&format!("{key}.{name}"), &[c])?;
        Ok(Tensor::from_data(TensorData::new(v.to_vec(), [c]), device))
    };
    Ok(BatchNorm {
        gamma: Param::from_tensor(t("weight")?),
        beta: Param::from_tensor(t("bias")?),
        training: Param::from_bool(false),
        running_mean: RunningState::new(t("running_mean")?),
        running_var: RunningState::new(t("running_var")?),
        momentum: 0.1,
        epsilon: 1e-5,
    })
}

struct BasicBlock {
    conv1: Conv2d,
    bn1: BatchNorm,
    conv2: Conv2d,
    bn2: BatchNorm,
    downsample: Option<(Conv2d, BatchNorm)>,
}

impl BasicBlock {
    fn load(
        wm: &WeightMap,
        key: &str,
        cin: usize,
        cout: usize,
        stride: usize,
        device: &Device,
    ) -> Result<Self, NnError> {
        let downsample = if stride != 1 || cin != cout {
            Some((
                load_conv(
                    wm,
                    &format!("{key}.downsample.0"),
                    cin,
                    cout,
                    1,
                    stride,
                    0,
                    device,
                )?,
                load_bn(wm, &format!("{key}.downsample.1"), cout, device)?,
            ))
        } else {
            None
        };
        Ok(BasicBlock {
            conv1: load_conv(wm, &format!("{key}.conv1"), cin, cout, 3, stride, 1, device)?,
            bn1: load_bn(wm, &format!("{key}.bn1"), cout, device)?,
            conv2: load_conv(wm, &format!("{key}.conv2"), cout, cout, 3, 1, 1, device)?,
            bn2: load_bn(wm, &format!("{key}.bn2"), cout, device)?,
            downsample,
        })
    }

    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let identity = match &self.downsample {
            Some((conv, bn)) => bn.forward(conv.forward(x.clone())),
            None => x.clone(),
        };
        let y = relu(self.bn1.forward(self.conv1.forward(x)));
        let y = self.bn2.forward(self.conv2.forward(y));
        relu(y + identity)
    }
}

/// ResNet-18 up to layer4 with weights from a torchvision state dict.
pub struct ResNet18 {
    conv1: Conv2d,
    bn1: BatchNorm,
    maxpool: MaxPool2d,
    layers: Vec<Vec<BasicBlock>>,
    /// Base width (64 for torchvision's ResNet-18); layer4 has 8x as many channels.
    pub width: usize,
    device: Device,
}

impl ResNet18 {
    /// Build from torchvision keys (`conv1.weight`, `bn1.running_mean`,
    /// `layer1.0.conv1.weight`, `layer2.0.downsample.0.weight`, ...). The `fc.*` keys, if
    /// present, are ignored; every key the trunk needs must be there with its shape.
    pub fn from_weights(wm: &WeightMap, device: &Device) -> Result<Self, NnError> {
        let s = wm.shape("conv1.weight")?;
        if s.len() != 4 || s[1] != 3 || s[2] != 7 || s[3] != 7 || s[0] == 0 {
            return Err(NnError::BadShape {
                file: wm.path.clone(),
                key: "conv1.weight".into(),
                expected: vec![64, 3, 7, 7],
                found: s.to_vec(),
            });
        }
        let width = s[0];
        let conv1 = load_conv(wm, "conv1", 3, width, 7, 2, 3, device)?;
        let bn1 = load_bn(wm, "bn1", width, device)?;
        let maxpool = MaxPool2dConfig::new([3, 3])
            .with_strides([2, 2])
            .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
            .init();
        let mut layers = Vec::new();
        let mut cin = width;
        for l in 0..4 {
            let cout = width << l;
            let stride = if l == 0 { 1 } else { 2 };
            let b0 = BasicBlock::load(wm, &format!("layer{}.0", l + 1), cin, cout, stride, device)?;
            let b1 = BasicBlock::load(wm, &format!("layer{}.1", l + 1), cout, cout, 1, device)?;
            layers.push(vec![b0, b1]);
            cin = cout;
        }
        Ok(ResNet18 {
            conv1,
            bn1,
            maxpool,
            layers,
            width,
            device: device.clone(),
        })
    }

    /// Normalised NCHW input to the layer4 feature map.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let mut x = relu(self.bn1.forward(self.conv1.forward(x)));
        x = self.maxpool.forward(x);
        for layer in &self.layers {
            for b in layer {
                x = b.forward(x);
            }
        }
        x
    }

    /// uint8 RGB images (n x H x W x 3) to layer4 features, flattened n x C x h x w.
    pub fn encode(&self, rgb: &[u8], n: usize, h: usize, w: usize) -> Vec<f32> {
        let x = images_to_tensor(rgb, n, h, w, &self.device);
        self.forward(x)
            .into_data()
            .try_into_vec::<f32>()
            .expect("f32 features")
    }

    /// Channels and spatial size of layer4 for an H x W input.
    pub fn output_shape(&self, h: usize, w: usize) -> [usize; 3] {
        let down = |x: usize, k: usize, s: usize, p: usize| (x + 2 * p - k) / s + 1;
        let f = |x: usize| {
            let mut x = down(x, 7, 2, 3);
            x = down(x, 3, 2, 1);
            for _ in 0..3 {
                x = down(x, 3, 2, 1);
            }
            x
        };
        [self.width * 8, f(h), f(w)]
    }
}

/// torchvision key names of the ResNet-18 trunk with their shapes, in state-dict order
/// (for base width `width`; 64 in torchvision). `fc` is not included.
pub fn resnet18_keys(width: usize) -> Vec<(String, Vec<usize>)> {
    let mut keys = Vec::new();
    let bn = |keys: &mut Vec<(String, Vec<usize>)>, k: &str, c: usize| {
        for n in ["weight", "bias", "running_mean", "running_var"] {
            keys.push((format!("{k}.{n}"), vec![c]));
        }
    };
    keys.push(("conv1.weight".into(), vec![width, 3, 7, 7]));
    bn(&mut keys, "bn1", width);
    let mut cin = width;
    for l in 0..4 {
        let cout = width << l;
        for b in 0..2 {
            let k = format!("layer{}.{b}", l + 1);
            let c_in = if b == 0 { cin } else { cout };
            keys.push((format!("{k}.conv1.weight"), vec![cout, c_in, 3, 3]));
            bn(&mut keys, &format!("{k}.bn1"), cout);
            keys.push((format!("{k}.conv2.weight"), vec![cout, cout, 3, 3]));
            bn(&mut keys, &format!("{k}.bn2"), cout);
            if b == 0 && l > 0 {
                keys.push((format!("{k}.downsample.0.weight"), vec![cout, cin, 1, 1]));
                bn(&mut keys, &format!("{k}.downsample.1"), cout);
            }
        }
        cin = cout;
    }
    keys
}

/// Deterministic test weights in torchvision layout, from a formula shared with the numpy
/// fixture generator (`tests/fixtures/make_resnet_reference.py`): tensor number `k` (in
/// [`resnet18_keys`] order), element `i`:
/// - conv weights: `sin(0.37 i + 1.3 k) * 1.6 / sqrt(fan_in)`
/// - bn weight `1 + 0.2 sin(0.71 i + k)`, bias `0.1 sin(0.53 i + 2k)`,
///   running_mean `0.1 sin(0.29 i + 3k)`, running_var `1 + 0.5 (1 + sin(0.61 i + k))`.
pub fn formula_weights(width: usize) -> Vec<(String, Vec<usize>, Vec<f32>)> {
    resnet18_keys(width)
        .into_iter()
        .enumerate()
        .map(|(k, (name, shape))| {
            let n: usize = shape.iter().product();
            let kf = k as f64;
            let f: Box<dyn Fn(f64) -> f64> = if name.ends_with("running_mean") {
                Box::new(move |i| 0.1 * (0.29 * i + 3.0 * kf).sin())
            } else if name.ends_with("running_var") {
                Box::new(move |i| 1.0 + 0.5 * (1.0 + (0.61 * i + kf).sin()))
            } else if shape.len() == 1 && name.ends_with("weight") {
                Box::new(move |i| 1.0 + 0.2 * (0.71 * i + kf).sin())
            } else if shape.len() == 1 {
                Box::new(move |i| 0.1 * (0.53 * i + 2.0 * kf).sin())
            } else {
                let fan_in = (shape[1] * shape[2] * shape[3]) as f64;
                let s = 1.6 / fan_in.sqrt();
                Box::new(move |i| (0.37 * i + 1.3 * kf).sin() * s)
            };
            let data = (0..n).map(|i| f(i as f64) as f32).collect();
            (name, shape, data)
        })
        .collect()
}
