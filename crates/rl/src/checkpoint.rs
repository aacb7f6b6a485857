//! Checkpoints: the policy's weights (f32 safetensors, burn layout `[in, out]`) with the
//! architecture and the optimiser-free training state in the safetensors metadata,
//! written atomically (temporary file, then rename). An f16 export is for shipping.

use std::collections::BTreeMap;
use std::path::Path;

use burn::tensor::Device;
use navmem_nn::weights::{safetensors_bytes, write_atomic, NamedTensor, StoreDtype, WeightMap};
use serde::{Deserialize, Serialize};

use crate::policy::{Policy, PolicyConfig};
use crate::TrainError;

/// Format tag in the metadata.
pub const FORMAT: &str = "navmem savn-baseline policy v1";

/// Training progress kept across restarts (no optimiser moments: Adam restarts on resume).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TrainState {
    /// Environment frames (agent steps over all slots) trained on so far.
    pub frames: u64,
    /// Updates of the policy so far.
    pub updates: u64,
    /// Episodes finished so far.
    pub episodes: u64,
    /// Of those, episodes that succeeded.
    pub successes: u64,
    /// Best validation success so far (`None` before the first validation).
    pub best_val_success: Option<f64>,
    /// The run's seed (the sampling RNG is re-derived from it and `updates`).
    pub seed: u64,
}

/// Weights + architecture + state, on the host.
#[derive(Debug, Clone, PartialEq)]
pub struct Checkpoint {
    /// The policy's architecture.
    pub config: PolicyConfig,
    /// Training progress at the time of the checkpoint.
    pub state: TrainState,
    /// The policy's weights by name, `[in, out]` layout.
    pub tensors: BTreeMap<String, NamedTensor>,
}

impl Checkpoint {
    /// A host copy of `policy`'s weights and architecture with these counters.
    pub fn from_policy(policy: &Policy, state: TrainState) -> Self {
        Checkpoint {
            config: policy.config.clone(),
            state,
            tensors: policy.named_tensors(),
        }
    }

    /// The name of the first tensor holding NaN or inf.
    pub fn first_non_finite(&self) -> Option<&str> {
        self.tensors
            .iter()
            .find(|(_, t)| t.data.iter().any(|v| !v.is_finite()))
            .map(|(k, _)| k.as_str())
    }

    fn bytes(&self, dtype: StoreDtype) -> Vec<u8> {
        let mut meta = BTreeMap::new();
        meta.insert("format".to_string(), FORMAT.to_string());
        meta.insert(
            "policy_config".to_string(),
            serde_json::to_string(&self.config).expect("json"),
        );
        meta.insert(
            "train_state".to_string(),
            serde_json::to_string(&self.state).expect("json"),
        );
        safetensors_bytes(&self.tensors, dtype, &meta)
    }

    /// Write f32 safetensors atomically. Refuses (and writes nothing) when a weight is not
    /// finite, so the last good checkpoint stays.
    pub fn save(&self, path: &Path) -> Result<(), TrainError> {
        if let Some(k) = self.first_non_finite() {
            return Err(TrainError::NonFinite {
                what: format!("weight tensor {k} has NaN/inf; checkpoint not written"),
                update: self.state.updates,
                frames: self.state.frames,
            });
        }
        write_atomic(path, &self.bytes(StoreDtype::F32))?;
        Ok(())
    }

    /// The f16 export (half the size; loads with [`Checkpoint::load`] too).
    pub fn save_f16(&self, path: &Path) -> Result<(), TrainError> {
        write_atomic(path, &self.bytes(StoreDtype::F16))?;
        Ok(())
    }

    /// Read a checkpoint (f32 or f16); an error if the file is not a navmem policy checkpoint.
    pub fn load(path: &Path) -> Result<Self, TrainError> {
        let wm = WeightMap::load(path)?;
        let bad = |m: String| TrainError::Data(format!("{}: {m}", path.display()));
        match wm.metadata.get("format") {
            Some(f) if f == FORMAT => {}
            other => {
                return Err(bad(format!(
                    "not a navmem policy checkpoint (format {other:?})"
                )))
            }
        }
        let config: PolicyConfig = serde_json::from_str(
            wm.metadata
                .get("policy_config")
                .ok_or_else(|| bad("no policy_config".into()))?,
        )
        .map_err(|e| bad(format!("bad policy_config: {e}")))?;
        let state: TrainState = serde_json::from_str(
            wm.metadata
                .get("train_state")
                .ok_or_else(|| bad("no train_state".into()))?,
        )
        .map_err(|e| bad(format!("bad train_state: {e}")))?;
        let tensors = wm.tensors.into_iter().collect();
        Ok(Checkpoint {
            config,
            state,
            tensors,
        })
    }

    /// The policy on `device` (shapes checked against the stored architecture).
    pub fn policy(&self, device: &Device) -> Result<Policy, TrainError> {
        let wm = WeightMap {
            path: "checkpoint".into(),
            tensors: self.tensors.clone().into_iter().collect(),
            metadata: Default::default(),
            hash: 0,
        };
        Ok(Policy::from_weights(&wm, &self.config, device)?)
    }

    /// The policy on the plain CPU device (acting and evaluation).
    pub fn inference_policy(&self) -> Result<Policy, TrainError> {
        self.policy(&Device::flex())
    }
}
