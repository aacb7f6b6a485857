//! Named weight tensors read from `.safetensors` or PyTorch `.pth` (zip) files, and written
//! back as compact safetensors, atomically.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use half::{bf16, f16};

use crate::NnError;

/// A tensor read from a weights file, converted to f32.
#[derive(Debug, Clone, PartialEq)]
pub struct NamedTensor {
    /// Tensor shape, outermost dimension first.
    pub shape: Vec<usize>,
    /// Values in row-major order.
    pub data: Vec<f32>,
}

/// All tensors of one weights file by key name (torchvision names for ResNet-18).
#[derive(Debug, Clone)]
pub struct WeightMap {
    /// The file read.
    pub path: PathBuf,
    /// Tensors by key name.
    pub tensors: HashMap<String, NamedTensor>,
    /// Free-form metadata (safetensors header `__metadata__`).
    pub metadata: HashMap<String, String>,
    /// FNV-1a 64 hash of the file bytes: the weights' identity in feature caches.
    pub hash: u64,
}

/// The checksum manifest of a weights folder (`sha256sum` format: `<hex digest>  <name>`
/// per line); the shipped `weights/` has one, and a file it lists is verified on load.
pub const MANIFEST: &str = "SHA256SUMS";

/// The hex sha256 of `bytes`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The digests a manifest lists, by file name; an error names a malformed line.
pub fn read_manifest(path: &Path) -> Result<BTreeMap<String, String>, NnError> {
    let text = std::fs::read_to_string(path).map_err(|e| NnError::Io(path.to_path_buf(), e))?;
    let mut out = BTreeMap::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let (digest, name) = line
            .split_once("  ")
            .filter(|(d, n)| {
                d.len() == 64 && d.bytes().all(|b| b.is_ascii_hexdigit()) && !n.is_empty()
            })
            .ok_or_else(|| {
                NnError::Format(
                    path.to_path_buf(),
                    format!("line {}: expected `<sha256 hex>  <file name>`", i + 1),
                )
            })?;
        out.insert(name.trim().to_string(), digest.to_ascii_lowercase());
    }
    Ok(out)
}

/// Verify `bytes` of `path` against the manifest beside it, if the manifest lists the file.
fn check_manifest(path: &Path, bytes: &[u8]) -> Result<(), NnError> {
    let Some(dir) = path.parent() else {
        return Ok(());
    };
    let manifest = dir.join(MANIFEST);
    if !manifest.exists() {
        return Ok(());
    }
    let name = path
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or_default();
    let Some(expected) = read_manifest(&manifest)?.remove(name) else {
        return Ok(());
    };
    let found = sha256_hex(bytes);
    if found != expected {
        return Err(NnError::Checksum {
            file: path.to_path_buf(),
            manifest,
            expected,
            found,
        });
    }
    Ok(())
}

impl WeightMap {
    /// Read `.safetensors`, or `.pth` / `.pt` / `.bin` (PyTorch zip or legacy format). A
    /// tensor with NaN or infinite values is refused with its name; a file listed in the
    /// folder's [`MANIFEST`] must match its digest.
    pub fn load(path: &Path) -> Result<Self, NnError> {
        let wm = Self::load_unchecked(path)?;
        let mut names: Vec<&String> = wm.tensors.keys().collect();
        names.sort();
        for k in names {
            let count = wm.tensors[k].data.iter().filter(|v| !v.is_finite()).count();
            if count > 0 {
                return Err(NnError::NonFinite {
                    file: path.to_path_buf(),
                    key: k.clone(),
                    count,
                });
            }
        }
        Ok(wm)
    }

    /// [`WeightMap::load`] without the finite-value check (to inspect a broken file).
    pub fn load_unchecked(path: &Path) -> Result<Self, NnError> {
        let bytes = std::fs::read(path).map_err(|e| NnError::Io(path.to_path_buf(), e))?;
        check_manifest(path, &bytes)?;
        let hash = fnv1a64(&bytes);
        let is_st = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("safetensors"));
        let (tensors, metadata) = if is_st {
            read_safetensors(path, &bytes)?
        } else {
            drop(bytes);
            (read_pytorch(path)?, HashMap::new())
        };
        Ok(WeightMap {
            path: path.to_path_buf(),
            tensors,
            metadata,
            hash,
        })
    }

    /// The tensor `key` with exactly `shape`, or an error naming the file and the key.
    pub fn get(&self, key: &str, shape: &[usize]) -> Result<&[f32], NnError> {
        let t = self.tensors.get(key).ok_or_else(|| NnError::MissingKey {
            file: self.path.clone(),
            key: key.to_string(),
        })?;
        if t.shape != shape {
            return Err(NnError::BadShape {
                file: self.path.clone(),
                key: key.to_string(),
                expected: shape.to_vec(),
                found: t.shape.clone(),
            });
        }
        Ok(&t.data)
    }

    /// The shape of `key`, or a missing-key error.
    pub fn shape(&self, key: &str) -> Result<&[usize], NnError> {
        self.tensors
            .get(key)
            .map(|t| t.shape.as_slice())
            .ok_or_else(|| NnError::MissingKey {
                file: self.path.clone(),
                key: key.to_string(),
            })
    }
}

/// Tensors by name and the file's metadata.
type TensorsAndMetadata = (HashMap<String, NamedTensor>, HashMap<String, String>);

fn read_safetensors(path: &Path, bytes: &[u8]) -> Result<TensorsAndMetadata, NnError> {
    use safetensors::{Dtype, SafeTensors};
    let bad = |msg: String| NnError::Format(path.to_path_buf(), msg);
    let st =
        SafeTensors::deserialize(bytes).map_err(|e| bad(format!("not a safetensors file: {e}")))?;
    let (_, meta) = SafeTensors::read_metadata(bytes)
        .map_err(|e| bad(format!("bad safetensors header: {e}")))?;
    let metadata = meta.metadata().clone().unwrap_or_default();
    let mut out = HashMap::new();
    for (name, view) in st.tensors() {
        let d = view.data();
        let data: Vec<f32> = match view.dtype() {
            Dtype::F32 => d
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect(),
            Dtype::F16 => d
                .chunks_exact(2)
                .map(|c| f16::from_le_bytes([c[0], c[1]]).to_f32())
                .collect(),
            Dtype::BF16 => d
                .chunks_exact(2)
                .map(|c| bf16::from_le_bytes([c[0], c[1]]).to_f32())
                .collect(),
            Dtype::F64 => d
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().unwrap()) as f32)
                .collect(),
            Dtype::I64 => d
                .chunks_exact(8)
                .map(|c| i64::from_le_bytes(c.try_into().unwrap()) as f32)
                .collect(),
            other => {
                return Err(bad(format!(
                    "tensor {name:?} has unsupported dtype {other:?}"
                )))
            }
        };
        out.insert(
            name,
            NamedTensor {
                shape: view.shape().to_vec(),
                data,
            },
        );
    }
    Ok((out, metadata))
}

fn read_pytorch(path: &Path) -> Result<HashMap<String, NamedTensor>, NnError> {
    use burn::store::pytorch_reader::{DType, PytorchReader};
    let bad = |msg: String| NnError::Format(path.to_path_buf(), msg);
    let reader = PytorchReader::new(path).map_err(|e| bad(format!("not a PyTorch file: {e}")))?;
    let mut out = HashMap::new();
    for (name, t) in reader.into_tensors() {
        let d = t
            .read()
            .map_err(|e| bad(format!("cannot read tensor {name:?}: {e}")))?;
        // Bytes are native-endian (little-endian on every supported target).
        let data: Vec<f32> = match t.dtype() {
            DType::F32 => d
                .chunks_exact(4)
                .map(|c| f32::from_ne_bytes([c[0], c[1], c[2], c[3]]))
                .collect(),
            DType::F16 => d
                .chunks_exact(2)
                .map(|c| f16::from_ne_bytes([c[0], c[1]]).to_f32())
                .collect(),
            DType::BF16 => d
                .chunks_exact(2)
                .map(|c| bf16::from_ne_bytes([c[0], c[1]]).to_f32())
                .collect(),
            DType::F64 => d
                .chunks_exact(8)
                .map(|c| f64::from_ne_bytes(c.try_into().unwrap()) as f32)
                .collect(),
            // num_batches_tracked and other integer buffers: kept as f32, never used.
            DType::I64 => d
                .chunks_exact(8)
                .map(|c| i64::from_ne_bytes(c.try_into().unwrap()) as f32)
                .collect(),
            _ => continue,
        };
        out.insert(
            name,
            NamedTensor {
                shape: t.shape().to_vec(),
                data,
            },
        );
    }
    Ok(out)
}

/// Element type used when writing a safetensors file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StoreDtype {
    /// 32-bit floats.
    F32,
    /// 16-bit (IEEE half) floats.
    F16,
}

/// Serialise named tensors as safetensors bytes (keys sorted, little-endian).
pub fn safetensors_bytes(
    tensors: &BTreeMap<String, NamedTensor>,
    dtype: StoreDtype,
    metadata: &BTreeMap<String, String>,
) -> Vec<u8> {
    // The format is small enough to write by hand: u64 header length, JSON header, data.
    let mut header = serde_json::Map::new();
    if !metadata.is_empty() {
        let m: serde_json::Map<String, serde_json::Value> = metadata
            .iter()
            .map(|(k, v)| (k.clone(), serde_json::Value::String(v.clone())))
            .collect();
        header.insert("__metadata__".into(), serde_json::Value::Object(m));
    }
    let mut data = Vec::new();
    for (name, t) in tensors {
        assert_eq!(
            t.shape.iter().product::<usize>(),
            t.data.len(),
            "tensor {name} has a shape that does not match its data"
        );
        let start = data.len();
        match dtype {
            StoreDtype::F32 => t.data.iter().for_each(|v| data.extend(v.to_le_bytes())),
            StoreDtype::F16 => t
                .data
                .iter()
                .for_each(|v| data.extend(f16::from_f32(*v).to_le_bytes())),
        }
        header.insert(
            name.clone(),
            serde_json::json!({
                "dtype": match dtype { StoreDtype::F32 => "F32", StoreDtype::F16 => "F16" },
                "shape": t.shape,
                "data_offsets": [start, data.len()],
            }),
        );
    }
    let mut h = serde_json::to_vec(&serde_json::Value::Object(header)).expect("json");
    while !h.len().is_multiple_of(8) {
        h.push(b' ');
    }
    let mut out = Vec::with_capacity(8 + h.len() + data.len());
    out.extend((h.len() as u64).to_le_bytes());
    out.extend(h);
    out.extend(data);
    out
}

/// Write bytes to `path` atomically: a temporary file in the same folder, then a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), NnError> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| NnError::Io(dir.to_path_buf(), e))?;
    }
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(format!(".tmp{}", std::process::id()));
    let tmp = PathBuf::from(tmp);
    // On failure (a full disk, a read-only folder) the partial temporary file goes and
    // the file at `path`, the last good one, stays as it was.
    let written = std::fs::File::create(&tmp).and_then(|mut f| {
        use std::io::Write;
        f.write_all(bytes)?;
        f.sync_all()
    });
    if let Err(e) = written {
        let _ = std::fs::remove_file(&tmp);
        return Err(NnError::Io(path.to_path_buf(), e));
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        NnError::Io(path.to_path_buf(), e)
    })
}

/// FNV-1a, 64 bit: a cheap, stable content hash.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}
