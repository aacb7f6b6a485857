//! SAVN's HDF5 files: one dataset per state key at the file's root, as h5py's
//! `f.create_dataset(key, data=array)` writes them (contiguous, uncompressed).
//! `images.hdf5` holds uint8 H x W x 3 RGB images, feature files (e.g.
//! `resnet18_featuremap.hdf5`) float32 arrays of one shape, e.g. (1, 512, 7, 7).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use hdf5::types::{IntSize, TypeDescriptor};
use hdf5::H5Type;
/// The HDF5 crate in use (hdf5-metno), for callers that write their own files.
pub use hdf5_metno as hdf5;

use navmem_sim::{StateGraph, StateId, StateKey};

use crate::error::{DataError, Result};
use crate::savn_json::parse_state_key;

/// One array per state of a graph, all of the same shape, stored state after state.
#[derive(Debug, Clone, PartialEq)]
pub struct StateArrays<T> {
    /// The shape of one state's array (e.g. `[1, 512, 7, 7]` or `[300, 300, 3]`).
    pub shape: Vec<usize>,
    /// `len() * shape.iter().product()` values, in state order.
    pub data: Vec<T>,
}

impl<T> StateArrays<T> {
    /// Values per state.
    pub fn per_state(&self) -> usize {
        self.shape.iter().product()
    }
    /// Number of states.
    pub fn len(&self) -> usize {
        self.data.len().checked_div(self.per_state()).unwrap_or(0)
    }
    /// Whether there are no values.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }
    /// The array of state `s` (row-major).
    pub fn get(&self, s: StateId) -> &[T] {
        let n = self.per_state();
        &self.data[s as usize * n..(s as usize + 1) * n]
    }
}

/// Feature maps, one per state.
pub type Features = StateArrays<f32>;
/// RGB images, one per state, shape `[height, width, 3]`.
pub type Images = StateArrays<u8>;

fn h5err(path: &Path, key: Option<&str>, e: hdf5::Error) -> DataError {
    DataError::Hdf5 {
        path: path.to_path_buf(),
        key: key.map(str::to_string),
        message: e.to_string(),
    }
}

fn open(path: &Path) -> Result<hdf5::File> {
    if !path.is_file() {
        return Err(DataError::Missing {
            path: path.to_path_buf(),
            hint: String::new(),
        });
    }
    hdf5::File::open(path).map_err(|e| h5err(path, None, e))
}

/// Read one dataset per graph state (looked up by key; names written as `90.0` etc.
/// also match). Names that are not state keys, and states the graph lacks, are ignored.
fn read_per_state<T: H5Type + Copy>(
    path: &Path,
    graph: &StateGraph,
    dtype_ok: fn(&TypeDescriptor) -> bool,
    expected_type: &str,
    shape_ok: &dyn Fn(&[usize]) -> bool,
    expected_shape: &dyn Fn(Option<&[usize]>) -> String,
) -> Result<StateArrays<T>> {
    let file = open(path)?;
    let names = file.member_names().map_err(|e| h5err(path, None, e))?;
    let mut by_key: HashMap<StateKey, String> = HashMap::with_capacity(names.len());
    for n in names {
        if let Ok(k) = parse_state_key(&n) {
            by_key.insert(k, n);
        }
    }
    let mut shape: Option<Vec<usize>> = None;
    let mut data: Vec<T> = Vec::new();
    for key in graph.keys() {
        let key_text = key.to_string();
        let name = by_key.get(key).ok_or_else(|| DataError::MissingState {
            path: path.to_path_buf(),
            key: key_text.clone(),
        })?;
        let ds = file.dataset(name).map_err(|e| h5err(path, Some(name), e))?;
        let desc = ds
            .dtype()
            .and_then(|t| t.to_descriptor())
            .map_err(|e| h5err(path, Some(name), e))?;
        if !dtype_ok(&desc) {
            return Err(DataError::BadType {
                path: path.to_path_buf(),
                key: name.clone(),
                found: desc.to_string(),
                expected: expected_type.to_string(),
            });
        }
        let s = ds.shape();
        match &shape {
            None => {
                if !shape_ok(&s) {
                    return Err(DataError::BadShape {
                        path: path.to_path_buf(),
                        key: name.clone(),
                        shape: s,
                        expected: expected_shape(None),
                    });
                }
                let n: usize = s.iter().product();
                data.reserve_exact(n.saturating_mul(graph.len()));
                shape = Some(s);
            }
            Some(first) if *first != s => {
                return Err(DataError::BadShape {
                    path: path.to_path_buf(),
                    key: name.clone(),
                    shape: s,
                    expected: expected_shape(Some(first)),
                });
            }
            Some(_) => {}
        }
        let values = ds.read_raw::<T>().map_err(|e| h5err(path, Some(name), e))?;
        data.extend_from_slice(&values);
    }
    Ok(StateArrays {
        shape: shape.unwrap_or_default(),
        data,
    })
}

/// Read a feature file: a float dataset (float32, or float64 converted) of one shape for
/// every state of the graph. `expected_shape`, if given, must match (e.g. `[1, 512, 7, 7]`).
pub fn read_features(
    path: &Path,
    graph: &StateGraph,
    expected_shape: Option<&[usize]>,
) -> Result<Features> {
    let features = read_per_state::<f32>(
        path,
        graph,
        |d| matches!(d, TypeDescriptor::Float(_)),
        "float32",
        &|s| expected_shape.is_none_or(|e| e == s),
        &|first| match (expected_shape, first) {
            (Some(e), _) => format!("{e:?}"),
            (None, Some(f)) => format!("{f:?} like the first state's"),
            (None, None) => "any".into(),
        },
    )?;
    let per: usize = features.shape.iter().product();
    if let Some(i) = features.data.iter().position(|v| !v.is_finite()) {
        return Err(DataError::NonFinite {
            path: path.to_path_buf(),
            key: graph
                .key((i / per.max(1)) as navmem_sim::StateId)
                .to_string(),
            value: features.data[i],
        });
    }
    Ok(features)
}

/// Read `images.hdf5`: a uint8 `[height, width, 3]` image for every state of the graph.
pub fn read_images(path: &Path, graph: &StateGraph) -> Result<Images> {
    read_per_state::<u8>(
        path,
        graph,
        |d| matches!(d, TypeDescriptor::Unsigned(IntSize::U1)),
        "uint8",
        &|s| s.len() == 3 && s[2] == 3,
        &|first| match first {
            Some(f) => format!("{f:?} like the first state's"),
            None => "[height, width, 3]".into(),
        },
    )
}

/// Write one dataset per state at the root, as h5py does, atomically (temp file, rename).
/// `arrays(i)` gives state `i`'s values (`shape` product of them).
pub fn write_per_state<T: H5Type>(
    path: &Path,
    keys: &[StateKey],
    shape: &[usize],
    mut arrays: impl FnMut(usize) -> Result<Vec<T>>,
) -> Result<()> {
    let tmp = crate::temp_path(path);
    let result = (|| {
        let file = hdf5::File::create(&tmp).map_err(|e| h5err(&tmp, None, e))?;
        let n: usize = shape.iter().product();
        for (i, k) in keys.iter().enumerate() {
            let name = k.to_string();
            let values = arrays(i)?;
            if values.len() != n {
                return Err(DataError::BadShape {
                    path: path.to_path_buf(),
                    key: name,
                    shape: vec![values.len()],
                    expected: format!("{shape:?} ({n} values)"),
                });
            }
            file.new_dataset::<T>()
                .shape(shape.to_vec())
                .create(name.as_str())
                .and_then(|ds| ds.write_raw(&values[..]))
                .map_err(|e| h5err(path, Some(&name), e))?;
        }
        file.close().map_err(|e| h5err(&tmp, None, e))
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    std::fs::rename(&tmp, path).map_err(|source| DataError::Write {
        path: path.to_path_buf(),
        cause: source,
    })
}

/// Write a float32 feature file for the given states (`data` state after state).
pub fn write_features(path: &Path, keys: &[StateKey], shape: &[usize], data: &[f32]) -> Result<()> {
    let n: usize = shape.iter().product();
    if data.len() != n * keys.len() {
        return Err(DataError::Unsupported {
            what: format!(
                "{}: {} feature values for {} states of shape {shape:?}",
                path.display(),
                data.len(),
                keys.len()
            ),
        });
    }
    write_per_state::<f32>(path, keys, shape, |i| Ok(data[i * n..(i + 1) * n].to_vec()))
}

/// Write an images file for the given states (`data` state after state, H x W x 3).
pub fn write_images(
    path: &Path,
    keys: &[StateKey],
    height: usize,
    width: usize,
    data: &[u8],
) -> Result<()> {
    let n = height * width * 3;
    if data.len() != n * keys.len() {
        return Err(DataError::Unsupported {
            what: format!(
                "{}: {} image bytes for {} states of {height}x{width}x3",
                path.display(),
                data.len(),
                keys.len()
            ),
        });
    }
    write_per_state::<u8>(path, keys, &[height, width, 3], |i| {
        Ok(data[i * n..(i + 1) * n].to_vec())
    })
}

/// `images.hdf5` of a scene folder.
pub fn images_path(dir: &Path) -> PathBuf {
    dir.join(crate::IMAGES_FILE)
}

/// Read SAVN's `glove_map<D>d.hdf5`: one float vector dataset per object type name at the
/// root (float32, or float64 converted), all of one length.
pub fn read_named_vectors(path: &Path) -> Result<std::collections::BTreeMap<String, Vec<f32>>> {
    let file = open(path)?;
    let names = file.member_names().map_err(|e| h5err(path, None, e))?;
    let mut out = std::collections::BTreeMap::new();
    let mut len: Option<usize> = None;
    for name in names {
        let ds = file
            .dataset(&name)
            .map_err(|e| h5err(path, Some(&name), e))?;
        let values: Vec<f32> = match ds.read_raw::<f32>() {
            Ok(v) => v,
            Err(_) => ds
                .read_raw::<f64>()
                .map_err(|e| h5err(path, Some(&name), e))?
                .into_iter()
                .map(|x| x as f32)
                .collect(),
        };
        if values.is_empty()
            || len.is_some_and(|l| l != values.len())
            || values.iter().any(|v| !v.is_finite())
        {
            return Err(DataError::BadShape {
                path: path.to_path_buf(),
                key: name.clone(),
                shape: ds.shape(),
                expected: format!(
                    "a finite vector of {} values",
                    len.map_or("the same number of".to_string(), |l| l.to_string())
                ),
            });
        }
        len = Some(values.len());
        out.insert(name, values);
    }
    Ok(out)
}

#[cfg(test)]
mod glove_map_tests {
    use super::*;

    #[test]
    fn savn_glove_map_loads_as_target_embeddings() {
        let dir = std::env::temp_dir().join(format!("navmem-glove-map-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("glove_map300d.hdf5");
        {
            // Written the way h5py writes SAVN's file: one root dataset per type name.
            let f = hdf5::File::create(&path).unwrap();
            for (i, name) in ["Fridge", "GarbageCan", "Toaster"].iter().enumerate() {
                let v: Vec<f32> = (0..300).map(|k| (i * 300 + k) as f32 * 1e-3).collect();
                f.new_dataset_builder().with_data(&v).create(*name).unwrap();
            }
        }
        let table = read_named_vectors(&path).unwrap();
        assert_eq!(table.len(), 3);
        let emb = crate::embeddings::TargetEmbeddings::from_table(table);
        assert_eq!(emb.dim(), 300);
        assert!((emb.get("garbage can").unwrap()[1] - 0.301).abs() < 1e-6);
        assert!(emb.get("Sofa").unwrap_err().to_string().contains("Fridge"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
