//! What a checkpoint's weights and counters leave out and an exact resume needs: Adam's
//! moments, the parameter ids they are keyed by, the trainer's random stream, each slot's
//! LSTM state and episode start flag, and the environment's episodes in flight.
//!
//! One safetensors file beside the checkpoint (`OUT/resume.safetensors`): the optimiser's
//! burn record as a `u8` tensor, the hidden and cell states as `f32` tensors, the rest as
//! JSON in the metadata. It carries the update count it belongs to; a resume uses it only
//! when that count equals the checkpoint's, so a kill between the two writes falls back
//! to a resume from the weights and counters alone.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use rand_chacha::ChaCha8Rng;
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use serde_json::Value;

use crate::TrainError;

/// Format tag in the metadata.
pub const FORMAT: &str = "navmem trainer state v1";

/// The trainer's state outside the weights and counters, at one update.
#[derive(Debug, Clone)]
pub struct ResumeState {
    /// The update count it was taken at (must equal the checkpoint's).
    pub updates: u64,
    /// The optimiser's state as burn's record bytes (keyed by parameter id).
    pub optimizer: Vec<u8>,
    /// Each parameter's id by tensor name, as the optimiser's record knows them.
    pub param_ids: BTreeMap<String, u64>,
    /// The sampling and dropout random stream.
    pub rng: ChaCha8Rng,
    /// Hidden state per slot, `[B * hidden]`.
    pub h: Vec<f32>,
    /// Cell state per slot, `[B * hidden]`.
    pub c: Vec<f32>,
    /// Whether each slot's next frame starts an episode.
    pub starts: Vec<bool>,
    /// The environment's saved state ([`crate::TrainEnv::save_state`]).
    pub env: Value,
}

fn f32_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

impl ResumeState {
    /// The file's bytes.
    pub fn to_bytes(&self) -> Result<Vec<u8>, TrainError> {
        let mut meta = HashMap::new();
        meta.insert("format".to_string(), FORMAT.to_string());
        meta.insert("updates".to_string(), self.updates.to_string());
        meta.insert("param_ids".to_string(), json(&self.param_ids));
        meta.insert("rng".to_string(), json(&self.rng));
        meta.insert("starts".to_string(), json(&self.starts));
        meta.insert("env".to_string(), self.env.to_string());
        let (h, c) = (f32_bytes(&self.h), f32_bytes(&self.c));
        fn view(dtype: Dtype, data: &[u8]) -> Result<TensorView<'_>, TrainError> {
            let n = data.len() / (dtype.bitsize() / 8);
            TensorView::new(dtype, vec![n], data)
                .map_err(|e| TrainError::Data(format!("trainer state: {e}")))
        }
        let tensors = vec![
            ("c", view(Dtype::F32, &c)?),
            ("h", view(Dtype::F32, &h)?),
            ("optimizer", view(Dtype::U8, &self.optimizer)?),
        ];
        safetensors::tensor::serialize(tensors, Some(meta))
            .map_err(|e| TrainError::Data(format!("trainer state: {e}")))
    }

    /// Read the file at `path`; a named error if it is not a trainer state.
    pub fn load(path: &Path) -> Result<Self, TrainError> {
        let bytes = std::fs::read(path).map_err(|e| TrainError::Io(path.to_path_buf(), e))?;
        let bad = |m: String| TrainError::Data(format!("{}: {m}", path.display()));
        let st = SafeTensors::deserialize(&bytes)
            .map_err(|e| bad(format!("not a safetensors file: {e}")))?;
        let (_, header) = SafeTensors::read_metadata(&bytes)
            .map_err(|e| bad(format!("bad safetensors header: {e}")))?;
        let meta = header.metadata().clone().unwrap_or_default();
        let field = |k: &str| {
            meta.get(k)
                .ok_or_else(|| bad(format!("no {k} in the metadata")))
        };
        if field("format")? != FORMAT {
            return Err(bad(format!(
                "not a navmem trainer state (format {:?})",
                meta.get("format")
            )));
        }
        fn parse<T: serde::de::DeserializeOwned>(
            s: &str,
            k: &str,
            bad: &dyn Fn(String) -> TrainError,
        ) -> Result<T, TrainError> {
            serde_json::from_str(s).map_err(|e| bad(format!("bad {k}: {e}")))
        }
        let tensor = |k: &str, dtype: Dtype| -> Result<Vec<u8>, TrainError> {
            let t = st.tensor(k).map_err(|e| bad(format!("tensor {k}: {e}")))?;
            if t.dtype() != dtype {
                return Err(bad(format!("tensor {k} is {:?}, not {dtype:?}", t.dtype())));
            }
            Ok(t.data().to_vec())
        };
        let floats = |k: &str| -> Result<Vec<f32>, TrainError> {
            Ok(tensor(k, Dtype::F32)?
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect())
        };
        Ok(ResumeState {
            updates: parse(field("updates")?, "updates", &bad)?,
            optimizer: tensor("optimizer", Dtype::U8)?,
            param_ids: parse(field("param_ids")?, "param_ids", &bad)?,
            rng: parse(field("rng")?, "rng", &bad)?,
            h: floats("h")?,
            c: floats("c")?,
            starts: parse(field("starts")?, "starts", &bad)?,
            env: parse(field("env")?, "env", &bad)?,
        })
    }
}

/// JSON of a value that always serialises (maps with string keys, vectors, the RNG).
fn json<T: serde::Serialize>(v: &T) -> String {
    serde_json::to_string(v).expect("serialisable to JSON")
}
