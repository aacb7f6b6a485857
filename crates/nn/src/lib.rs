//! # navmem-nn
//!
//! Image encoders for navmem on [burn](https://burn.dev) 0.22 (CPU `flex` backend by
//! default, CUDA behind the `cuda` feature; the backend is chosen at run time by the
//! [`Device`]):
//! - [`resnet`]: the exact torchvision ResNet-18 trunk (layer4 output, 512 x 7 x 7 at
//!   224 x 224), ImageNet normalisation, weights loaded by torchvision key name from
//!   `.safetensors` or `.pth` ([`weights`]).
//! - [`compact`]: the compact default CNN (128 x 128 RGB to 32 x 7 x 7), trained in-project
//!   on rendered images of training rooms ([`train`]), weights shipped in `weights/`.
//! - [`encoder`]: the [`ImageEncoder`] trait both implement.

#![warn(missing_docs)]

pub mod compact;
pub mod detector;
pub mod encoder;
pub mod metrics;
pub mod resnet;
pub mod similarity;
pub mod train;
pub mod weights;

use std::path::PathBuf;

pub use burn::tensor::Device;
pub use compact::{CompactCnn, CompactConfig};
pub use detector::{
    train_detector, Detector, DetectorData, DetectorFigures, DetectorReport, DetectorTrainConfig,
};
pub use encoder::{default_weights_path, CompactEncoder, ImageEncoder, ResNetEncoder};
pub use resnet::ResNet18;
pub use train::{train_encoder, EncoderReport, TrainConfig};
pub use weights::WeightMap;

/// Errors of weight loading and training.
#[derive(Debug, thiserror::Error)]
pub enum NnError {
    /// A file could not be read (or written).
    #[error("{0}: {1}")]
    Io(PathBuf, std::io::Error),
    /// A file's contents are not in the expected format.
    #[error("{0}: {1}")]
    Format(PathBuf, String),
    /// A weights file lacks a tensor the network needs.
    #[error("{file}: missing tensor {key:?}")]
    MissingKey {
        /// The weights file.
        file: PathBuf,
        /// The missing tensor's key.
        key: String,
    },
    /// A tensor of a weights file has the wrong shape.
    #[error("{file}: tensor {key:?} has shape {found:?}, expected {expected:?}")]
    BadShape {
        /// The weights file.
        file: PathBuf,
        /// The tensor's key.
        key: String,
        /// The shape the network needs.
        expected: Vec<usize>,
        /// The shape in the file.
        found: Vec<usize>,
    },
    /// A tensor of a weights file holds NaN or infinite values.
    #[error("{file}: tensor {key:?} holds {count} NaN/inf values; refusing these weights")]
    NonFinite {
        /// The weights file.
        file: PathBuf,
        /// The tensor's key.
        key: String,
        /// How many of its values are not finite.
        count: usize,
    },
    /// A shipped file does not match the folder's checksum manifest.
    #[error(
        "{file}: sha256 {found} does not match {expected} in {manifest}; the file was changed"
    )]
    Checksum {
        /// The weights file.
        file: PathBuf,
        /// The manifest that lists it.
        manifest: PathBuf,
        /// The digest the manifest gives.
        expected: String,
        /// The file's digest.
        found: String,
    },
    /// Any other failure, in words.
    #[error("{0}")]
    Other(String),
}

/// The CPU device (burn's `flex` backend), inference mode.
pub fn cpu_device() -> Device {
    Device::flex()
}

/// The device named by `NAVMEM_DEVICE` (`cpu` default; `cuda` / `cuda:N` with the `cuda`
/// feature).
pub fn device_from_env() -> Result<Device, NnError> {
    let name = std::env::var("NAVMEM_DEVICE").unwrap_or_else(|_| "cpu".into());
    parse_device(&name)
}

/// `cpu` / `flex`, or `cuda` / `cuda:N` (needs the `cuda` feature).
pub fn parse_device(name: &str) -> Result<Device, NnError> {
    match name {
        "cpu" | "flex" => Ok(Device::flex()),
        #[cfg(feature = "cuda")]
        s if s == "cuda" || s.starts_with("cuda:") => {
            let i: usize = s
                .strip_prefix("cuda:")
                .map(|n| {
                    n.parse()
                        .map_err(|_| NnError::Other(format!("bad device {s:?}")))
                })
                .transpose()?
                .unwrap_or(0);
            Ok(Device::cuda(i))
        }
        s => Err(NnError::Other(format!(
            "unknown device {s:?} (expected cpu{})",
            if cfg!(feature = "cuda") {
                ", cuda or cuda:N"
            } else {
                "; build with --features cuda for cuda"
            }
        ))),
    }
}
