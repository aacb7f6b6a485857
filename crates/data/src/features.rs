//! The feature cache: the frozen encoder's output for every state of a scene, computed
//! once and stored compactly (f16) with the encoder's identity, so training and
//! evaluation read features instead of rendering and encoding images.
//!
//! One file per (encoder, scene): `NVFC` magic, a format version, the header's length, a
//! CRC-32C of everything after it, a JSON header (encoder id, scene, per-state shape,
//! state keys) and the f16 values of all states in the header's key order. Files are
//! written atomically. Every read verifies the checksum and that every value is finite,
//! so a file changed on disk (bit rot, an overwrite of the same size) is refused with its
//! path, never used; a file whose encoder id or state keys do not match what is asked for
//! is stale. The cache rebuilds both.

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use navmem_sim::StateKey;

const MAGIC: &[u8; 4] = b"NVFC";
const VERSION: u32 = 2;
/// Magic, version, header length, checksum.
const PREFIX: usize = 20;

/// Why a feature file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum FeatureCacheError {
    /// Reading or writing the file failed (`error` says how; not a `source`, so a
    /// printed error chain names it once).
    #[error("feature cache {path}: {error}")]
    Io {
        /// The file.
        path: String,
        /// The I/O error.
        error: std::io::Error,
    },
    /// The file is not a readable feature file of this format version.
    #[error("feature cache {path} is corrupt: {reason}")]
    Corrupt {
        /// The file.
        path: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The file was written in another format version (an older navmem).
    #[error("feature cache {path} has format version {found}, this navmem reads {VERSION}")]
    Version {
        /// The file.
        path: String,
        /// Its format version.
        found: u32,
    },
    /// An encoder gave a value that is NaN or infinite, or too large for f16.
    #[error("features of {scene} state {key}: {value} is not a finite f16 value")]
    NonFinite {
        /// The scene.
        scene: String,
        /// The state's key.
        key: String,
        /// The offending value.
        value: f32,
    },
}

/// The index of the first value that is not finite.
fn first_non_finite(values: &[half::f16]) -> Option<usize> {
    values.iter().position(|v| !v.is_finite())
}

/// What a feature file holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FeatureHeader {
    /// Identity of the encoder that made the features (its `ImageEncoder::id` in
    /// navmem-nn, weights hash included).
    pub encoder: String,
    /// The scene's name.
    pub scene: String,
    /// Shape of one state's features, e.g. [64, 7, 7].
    pub shape: Vec<usize>,
    /// Every state's key in SAVN's format, in the order of the values.
    pub keys: Vec<String>,
}

/// Features of every state of one scene, f16 in memory too (half the RAM of f32).
#[derive(Debug, Clone, PartialEq)]
pub struct SceneFeatures {
    /// Encoder, scene, shape and state keys.
    pub header: FeatureHeader,
    values: Vec<half::f16>,
}

impl SceneFeatures {
    /// From f32 values of all states, `keys.len() * prod(shape)` of them, in key order; an
    /// error naming the scene and state if a value is NaN, infinite or beyond f16's range.
    pub fn from_f32(
        encoder: &str,
        scene: &str,
        shape: &[usize],
        keys: &[StateKey],
        values: &[f32],
    ) -> Result<Self, FeatureCacheError> {
        let per: usize = shape.iter().product();
        assert_eq!(
            values.len(),
            per * keys.len(),
            "feature count does not match states x shape"
        );
        let halves: Vec<half::f16> = values.iter().map(|&v| half::f16::from_f32(v)).collect();
        if let Some(i) = first_non_finite(&halves) {
            return Err(FeatureCacheError::NonFinite {
                scene: scene.to_string(),
                key: keys[i / per.max(1)].to_string(),
                value: values[i],
            });
        }
        Ok(SceneFeatures {
            header: FeatureHeader {
                encoder: encoder.to_string(),
                scene: scene.to_string(),
                shape: shape.to_vec(),
                keys: keys.iter().map(|k| k.to_string()).collect(),
            },
            values: halves,
        })
    }

    /// Values per state (the product of the shape).
    pub fn per_state(&self) -> usize {
        self.header.shape.iter().product()
    }
    /// Number of states.
    pub fn len(&self) -> usize {
        self.header.keys.len()
    }
    /// Whether there are no states.
    pub fn is_empty(&self) -> bool {
        self.header.keys.is_empty()
    }

    /// One state's features as f32 (by its index in the header's key order).
    pub fn state_f32(&self, i: usize, out: &mut Vec<f32>) {
        let n = self.per_state();
        out.clear();
        out.extend(self.values[i * n..(i + 1) * n].iter().map(|v| v.to_f32()));
    }

    /// All values as stored, state after state in key order.
    pub fn raw(&self) -> &[half::f16] {
        &self.values
    }

    /// Bytes one state takes on disk and in memory.
    pub fn bytes_per_state(&self) -> usize {
        self.per_state() * 2
    }

    /// Whether this file is what is asked for: same encoder and exactly these states.
    pub fn matches(&self, encoder: &str, keys: &[StateKey]) -> bool {
        self.header.encoder == encoder
            && self.header.keys.len() == keys.len()
            && self
                .header
                .keys
                .iter()
                .zip(keys)
                .all(|(a, b)| *a == b.to_string())
    }

    /// Write the file atomically (a temporary file renamed), creating its folder.
    pub fn write(&self, path: &Path) -> Result<(), FeatureCacheError> {
        let io = |error| FeatureCacheError::Io {
            path: path.display().to_string(),
            error,
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let header = serde_json::to_vec(&self.header).expect("header serialises");
        // A temporary name of this process: two processes building the same cache (two
        // trainings started together) must not rename each other's half-written file.
        let tmp = crate::temp_path(path);
        {
            let mut f = std::io::BufWriter::new(std::fs::File::create(&tmp).map_err(io)?);
            let mut bytes = Vec::with_capacity(self.values.len() * 2);
            for v in &self.values {
                bytes.extend_from_slice(&v.to_le_bytes());
            }
            let crc = crc32c::crc32c_append(crc32c::crc32c(&header), &bytes);
            f.write_all(MAGIC).map_err(io)?;
            f.write_all(&VERSION.to_le_bytes()).map_err(io)?;
            f.write_all(&(header.len() as u64).to_le_bytes())
                .map_err(io)?;
            f.write_all(&crc.to_le_bytes()).map_err(io)?;
            f.write_all(&header).map_err(io)?;
            f.write_all(&bytes).map_err(io)?;
            f.into_inner()
                .map_err(|e| io(e.into_error()))?
                .sync_all()
                .map_err(io)?;
        }
        std::fs::rename(&tmp, path).map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            io(e)
        })
    }

    /// Read a feature file; an error if it is missing, of another format version,
    /// truncated, fails its checksum or holds a value that is not finite.
    pub fn read(path: &Path) -> Result<Self, FeatureCacheError> {
        let p = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|error| FeatureCacheError::Io {
            path: p.clone(),
            error,
        })?;
        let corrupt = |reason: &str| FeatureCacheError::Corrupt {
            path: p.clone(),
            reason: reason.to_string(),
        };
        if bytes.len() < 8 || &bytes[..4] != MAGIC {
            return Err(corrupt("not a navmem feature file (bad magic)"));
        }
        let version = u32::from_le_bytes(bytes[4..8].try_into().expect("4 bytes"));
        if version != VERSION {
            return Err(FeatureCacheError::Version {
                path: p.clone(),
                found: version,
            });
        }
        if bytes.len() < PREFIX {
            return Err(corrupt("truncated header"));
        }
        let hlen = u64::from_le_bytes(bytes[8..16].try_into().expect("8 bytes")) as usize;
        let body = bytes
            .get(PREFIX..PREFIX.saturating_add(hlen))
            .ok_or_else(|| corrupt("truncated header"))?;
        let header: FeatureHeader =
            serde_json::from_slice(body).map_err(|e| corrupt(&format!("bad header: {e}")))?;
        let data = &bytes[PREFIX + hlen..];
        let per: usize = header.shape.iter().product();
        let expected = per * header.keys.len() * 2;
        if data.len() != expected {
            return Err(corrupt(&format!(
                "{} bytes of features, expected {expected} ({} states x {:?} x 2)",
                data.len(),
                header.keys.len(),
                header.shape
            )));
        }
        let stored = u32::from_le_bytes(bytes[16..20].try_into().expect("4 bytes"));
        let computed = crc32c::crc32c(&bytes[PREFIX..]);
        if stored != computed {
            return Err(corrupt(&format!(
                "checksum mismatch (stored crc32c {stored:08x}, contents {computed:08x})"
            )));
        }
        let values: Vec<half::f16> = data
            .chunks_exact(2)
            .map(|c| half::f16::from_le_bytes([c[0], c[1]]))
            .collect();
        if let Some(i) = first_non_finite(&values) {
            return Err(corrupt(&format!(
                "state {} holds {}",
                header.keys.get(i / per.max(1)).map_or("?", String::as_str),
                values[i]
            )));
        }
        Ok(SceneFeatures { header, values })
    }
}

/// Where the cache keeps a scene's features for an encoder: `<root>/<encoder>/<scene>.nvfc`.
pub fn cache_path(root: &Path, encoder: &str, scene: &str) -> PathBuf {
    let safe: String = encoder
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect();
    root.join(safe).join(format!("{scene}.nvfc"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use navmem_sim::GridPos;

    fn keys(n: i32) -> Vec<StateKey> {
        (0..n)
            .map(|i| StateKey::new(GridPos::new(i, -i), 45, 0))
            .collect()
    }

    #[test]
    fn concurrent_writers_of_one_file_do_not_break_each_other() {
        // Two trainings started together once built the same scene's cache with one shared
        // temporary name: one renamed the other's file away and failed.
        let k = keys(50);
        let vals: Vec<f32> = (0..50 * 64).map(|i| i as f32 * 0.01).collect();
        let f = SceneFeatures::from_f32("enc-1", "FloorPlan2", &[4, 4, 4], &k, &vals).unwrap();
        let dir = std::env::temp_dir().join(format!("nvfc-race-{}", std::process::id()));
        let p = cache_path(&dir, "enc-1", "FloorPlan2");
        std::thread::scope(|s| {
            let hs: Vec<_> = (0..4)
                .map(|_| s.spawn(|| (0..20).try_for_each(|_| f.write(&p))))
                .collect();
            for h in hs {
                h.join().unwrap().unwrap();
            }
        });
        assert_eq!(SceneFeatures::read(&p).unwrap(), f);
        let left: Vec<_> = std::fs::read_dir(p.parent().unwrap()).unwrap().collect();
        assert_eq!(left.len(), 1, "no temporary files left");
        std::fs::remove_dir_all(dir).ok();
    }

    #[test]
    fn round_trip_keeps_values_to_f16_precision() {
        let k = keys(3);
        let vals: Vec<f32> = (0..3 * 8).map(|i| i as f32 * 0.37 - 2.0).collect();
        let f = SceneFeatures::from_f32("enc-1", "FloorPlan1", &[2, 2, 2], &k, &vals).unwrap();
        let dir = std::env::temp_dir().join(format!("nvfc-{}", std::process::id()));
        let p = cache_path(&dir, "enc-1", "FloorPlan1");
        f.write(&p).unwrap();
        let g = SceneFeatures::read(&p).unwrap();
        assert_eq!(f, g);
        let mut out = Vec::new();
        g.state_f32(2, &mut out);
        for (a, b) in out.iter().zip(&vals[16..24]) {
            assert!((a - b).abs() < 2e-3 * b.abs().max(1.0));
        }
        assert!(g.matches("enc-1", &k));
        assert!(
            !g.matches("enc-2", &k),
            "another encoder invalidates the file"
        );
        assert!(!g.matches("enc-1", &k[..2]));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn truncated_or_foreign_files_are_refused_with_their_path() {
        let dir = std::env::temp_dir().join(format!("nvfc-bad-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("x.nvfc");
        std::fs::write(&p, b"hello world, not features").unwrap();
        let e = SceneFeatures::read(&p).unwrap_err().to_string();
        assert!(e.contains("x.nvfc") && e.contains("magic"), "{e}");
        let f = SceneFeatures::from_f32("e", "s", &[4], &keys(2), &[0.0; 8]).unwrap();
        f.write(&p).unwrap();
        let mut b = std::fs::read(&p).unwrap();
        b.truncate(b.len() - 3);
        std::fs::write(&p, b).unwrap();
        let e = SceneFeatures::read(&p).unwrap_err().to_string();
        assert!(e.contains("bytes of features"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// The payload overwritten with f16 NaN, same size and header: refused by the checksum
    /// with the path; the same file with its checksum recomputed (NaN written by the
    /// encoder itself) is refused by the finite check, naming the state.
    #[test]
    fn a_payload_overwritten_with_nan_is_refused() {
        let dir = std::env::temp_dir().join(format!("nvfc-nan-{}", std::process::id()));
        let p = cache_path(&dir, "enc", "FloorPlan26");
        let vals: Vec<f32> = (0..3 * 8).map(|i| i as f32 * 0.1).collect();
        let f = SceneFeatures::from_f32("enc", "FloorPlan26", &[8], &keys(3), &vals).unwrap();
        f.write(&p).unwrap();
        let mut b = std::fs::read(&p).unwrap();
        let payload = b.len() - vals.len() * 2;
        for c in b[payload..].chunks_exact_mut(2) {
            c.copy_from_slice(&half::f16::NAN.to_le_bytes());
        }
        std::fs::write(&p, &b).unwrap();
        let e = SceneFeatures::read(&p).unwrap_err().to_string();
        assert!(
            e.contains("FloorPlan26.nvfc") && e.contains("checksum"),
            "{e}"
        );
        let crc = crc32c::crc32c(&b[PREFIX..]);
        b[16..20].copy_from_slice(&crc.to_le_bytes());
        std::fs::write(&p, &b).unwrap();
        let e = SceneFeatures::read(&p).unwrap_err().to_string();
        assert!(
            e.contains("state 0.00|0.00|45|0") && e.contains("NaN"),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// An encoder output that is NaN, infinite or beyond f16 (which would store as inf)
    /// is refused with the scene and the state.
    #[test]
    fn non_finite_encoder_output_is_refused_naming_the_state() {
        for bad in [f32::NAN, f32::INFINITY, 1.0e6] {
            let mut vals = vec![0.5f32; 3 * 4];
            vals[9] = bad;
            let e = SceneFeatures::from_f32("enc", "FloorPlan1", &[4], &keys(3), &vals)
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("FloorPlan1") && e.contains("state 0.50|-0.50|45|0"),
                "{e}"
            );
        }
    }
}
