//! The compact default CNN: a few strided conv + BatchNorm + ReLU layers from a 128x128
//! RGB image to a small C x 7 x 7 map, trained in-project (see [`crate::train`]).

use std::collections::BTreeMap;

use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, PaddingConfig2d};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor};
use serde::{Deserialize, Serialize};

use crate::resnet::{load_bn, load_conv};
use crate::weights::{NamedTensor, WeightMap};
use crate::NnError;

/// Architecture of the compact CNN.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct CompactConfig {
    /// Square input size in pixels.
    pub input: usize,
    /// One entry per conv layer: [out_channels, kernel, stride, padding]; each is followed
    /// by BatchNorm and ReLU.
    pub layers: Vec<[usize; 4]>,
}

impl Default for CompactConfig {
    /// 128 -> 32 (4x4 patches) -> 16 -> 16 -> 8 -> 7: a 32 x 7 x 7 map (1,568 values,
    /// 3,136 bytes in f16), ~21M multiply-adds per image.
    fn default() -> Self {
        CompactConfig {
            input: 128,
            layers: vec![
                [32, 4, 4, 0],
                [64, 3, 2, 1],
                [64, 3, 1, 1],
                [128, 3, 2, 1],
                [32, 2, 1, 0],
            ],
        }
    }
}

impl CompactConfig {
    /// This architecture with `c` channels in the output map (the last conv layer).
    pub fn with_output_channels(mut self, c: usize) -> Self {
        if let Some(last) = self.layers.last_mut() {
            last[0] = c;
        }
        self
    }

    /// Why this architecture cannot be built, if it cannot (no layers, a layer with no
    /// output channels, kernel or stride, or a map that shrinks below one pixel).
    pub fn check(&self) -> Result<(), String> {
        if self.layers.is_empty() {
            return Err("the compact CNN needs at least one layer".into());
        }
        let mut s = self.input;
        for (i, &[co, k, st, p]) in self.layers.iter().enumerate() {
            if co == 0 || k == 0 || st == 0 {
                return Err(format!(
                    "layer {i} [channels {co}, kernel {k}, stride {st}, padding {p}]: channels, kernel and stride must be at least 1"
                ));
            }
            if s + 2 * p < k {
                return Err(format!(
                    "layer {i}: kernel {k} is larger than its {s}-pixel input (padding {p})"
                ));
            }
            s = (s + 2 * p - k) / st + 1;
        }
        Ok(())
    }

    /// [C, H, W] of the output map.
    pub fn output_shape(&self) -> [usize; 3] {
        let mut s = self.input;
        let mut c = 3;
        for &[co, k, st, p] in &self.layers {
            s = (s + 2 * p - k) / st + 1;
            c = co;
        }
        [c, s, s]
    }
}

/// conv (no bias) + BatchNorm (+ ReLU in the forward pass).
#[derive(Module, Debug)]
pub struct ConvBn {
    /// The convolution (no bias).
    pub conv: Conv2d,
    /// The batch normalisation after it.
    pub bn: BatchNorm,
}

/// The compact CNN trunk.
#[derive(Module, Debug)]
pub struct CompactCnn {
    /// The conv + BatchNorm blocks, in order (see [`CompactConfig`]).
    pub layers: Vec<ConvBn>,
}

impl CompactCnn {
    /// Randomly initialised (Kaiming) on `device`; the seed is the device's.
    pub fn init(cfg: &CompactConfig, device: &Device) -> Self {
        Self::init_with_inputs(cfg, 3, device)
    }

    /// [`CompactCnn::init`] for images of `inputs` channels (4: RGB and range).
    pub fn init_with_inputs(cfg: &CompactConfig, inputs: usize, device: &Device) -> Self {
        let mut cin = inputs;
        let layers = cfg
            .layers
            .iter()
            .map(|&[co, k, s, p]| {
                let conv = Conv2dConfig::new([cin, co], [k, k])
                    .with_stride([s, s])
                    .with_padding(PaddingConfig2d::Explicit(p, p, p, p))
                    .with_bias(false)
                    .init(device);
                cin = co;
                ConvBn {
                    conv,
                    bn: BatchNormConfig::new(co).init(device),
                }
            })
            .collect();
        CompactCnn { layers }
    }

    /// Eval-mode network from `layers.{i}.conv.weight` and `layers.{i}.bn.*` tensors.
    pub fn from_weights(
        wm: &WeightMap,
        cfg: &CompactConfig,
        device: &Device,
    ) -> Result<Self, NnError> {
        Self::from_weights_with_inputs(wm, cfg, 3, device)
    }

    /// [`CompactCnn::from_weights`] for images of `inputs` channels.
    pub fn from_weights_with_inputs(
        wm: &WeightMap,
        cfg: &CompactConfig,
        inputs: usize,
        device: &Device,
    ) -> Result<Self, NnError> {
        let mut cin = inputs;
        let mut layers = Vec::new();
        for (i, &[co, k, s, p]) in cfg.layers.iter().enumerate() {
            layers.push(ConvBn {
                conv: load_conv(wm, &format!("layers.{i}.conv"), cin, co, k, s, p, device)?,
                bn: load_bn(wm, &format!("layers.{i}.bn"), co, device)?,
            });
            cin = co;
        }
        Ok(CompactCnn { layers })
    }

    /// Normalised NCHW input to the C x 7 x 7 map.
    pub fn forward(&self, mut x: Tensor<4>) -> Tensor<4> {
        for l in &self.layers {
            x = relu(l.bn.forward(l.conv.forward(x)));
        }
        x
    }

    /// The weights by name, as [`CompactCnn::from_weights`] reads them.
    pub fn named_tensors(&self, prefix: &str, out: &mut BTreeMap<String, NamedTensor>) {
        for (i, l) in self.layers.iter().enumerate() {
            let k = format!("{prefix}layers.{i}");
            out.insert(format!("{k}.conv.weight"), to_named(l.conv.weight.val()));
            out.insert(format!("{k}.bn.weight"), to_named(l.bn.gamma.val()));
            out.insert(format!("{k}.bn.bias"), to_named(l.bn.beta.val()));
            out.insert(
                format!("{k}.bn.running_mean"),
                to_named(l.bn.running_mean.value()),
            );
            out.insert(
                format!("{k}.bn.running_var"),
                to_named(l.bn.running_var.value()),
            );
        }
    }
}

/// A tensor's values and shape on the host.
pub fn to_named<const D: usize>(t: Tensor<D>) -> NamedTensor {
    let shape = t.dims().to_vec();
    let data = t.into_data().try_into_vec::<f32>().expect("f32 tensor");
    NamedTensor { shape, data }
}

#[cfg(test)]
mod tests {
    use super::CompactConfig;

    #[test]
    fn output_channels_and_architecture_check() {
        let wide = CompactConfig::default().with_output_channels(64);
        assert_eq!(wide.output_shape(), [64, 7, 7]);
        assert!(wide.check().is_ok());
        let err = CompactConfig::default()
            .with_output_channels(0)
            .check()
            .unwrap_err();
        assert!(
            err.contains("layer 4") && err.contains("channels 0"),
            "{err}"
        );
        let tiny = CompactConfig {
            input: 2,
            layers: vec![[8, 3, 1, 0]],
        };
        assert!(tiny.check().unwrap_err().contains("larger than"));
        let none = CompactConfig {
            input: 8,
            layers: vec![],
        };
        assert!(none.check().is_err());
    }
}
