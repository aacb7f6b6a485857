//! # navmem-data
//!
//! Reads and writes SAVN's offline AI2-THOR data: one folder per scene
//! (`FloorPlan1_physics/`, `FloorPlan301/`, ...) holding
//!
//! * `graph.json`: NetworkX `node_link_data` of the state DiGraph (nodes are state keys
//!   `x|z|rotation|horizon`, links the actions that succeed);
//! * `grid.json`: the reachable `{"x", "y", "z"}` positions;
//! * `visible_object_map.json`: `{objectId: [state keys it is visible from]}`;
//! * optionally `images.hdf5` (uint8 H x W x 3 per state) and feature files such as
//!   `resnet18_featuremap.hdf5` (float32 per state), one dataset per state key.
//!
//! Loading gives a [`navmem_sim::NavScene`]; [`export_scene`] writes a scene (built-in or
//! loaded) in the same layout, every file atomically. Bad input gives a [`DataError`]
//! naming the file and the offending key; no input makes the parsers panic.
//!
//! ```no_run
//! use std::path::Path;
//! let scene = navmem_data::load_scene(Path::new("data/FloorPlan1_physics")).unwrap();
//! println!("{} states, {} objects", scene.nav.graph.len(), scene.nav.objects.len());
//! ```
//!
//! HDF5 support (the `hdf5` feature, on by default) links the system HDF5 library
//! (Debian: `libhdf5-dev`); without it the JSON part works alone.

#![warn(missing_docs)]

pub mod embeddings;
pub mod error;
pub mod features;
#[cfg(feature = "hdf5")]
pub mod h5;
pub mod savn_json;

use std::path::{Path, PathBuf};

use navmem_sim::{generate, Layout, NavScene, SceneId, VisibilityConfig};
#[cfg(feature = "hdf5")]
use navmem_sim::{Camera, Outputs, RenderScene, Renderer, DEFAULT_FOV};

pub use error::{DataError, Result};
pub use savn_json::{
    action_between, graph_json, grid_json, parse_graph, parse_grid, parse_object_id,
    parse_state_key, parse_visible_object_map, visible_object_map_json, GridPoint,
};

/// The state graph of a scene folder (required).
pub const GRAPH_FILE: &str = "graph.json";
/// The reachable grid points of a scene folder (optional).
pub const GRID_FILE: &str = "grid.json";
/// Which states see which objects (required).
pub const VISIBLE_OBJECT_MAP_FILE: &str = "visible_object_map.json";
/// SAVN's rendered images, uint8 H x W x 3 per state (optional).
pub const IMAGES_FILE: &str = "images.hdf5";
/// SAVN's ResNet-18 layer4 features, float32 (1, 512, 7, 7) per state.
pub const RESNET18_FEATURES_FILE: &str = "resnet18_featuremap.hdf5";
/// Image size of SAVN's `images.hdf5`.
pub const DEFAULT_IMAGE_SIZE: (usize, usize) = (300, 300);

/// A loaded scene folder.
#[derive(Debug, Clone)]
pub struct SceneFolder {
    /// The folder read.
    pub dir: PathBuf,
    /// The scene: state graph, objects and visibility.
    pub nav: NavScene,
    /// `grid.json`, when the folder has one.
    pub grid: Option<Vec<GridPoint>>,
}

impl SceneFolder {
    /// Read `images.hdf5` of this folder (one image per state of the graph).
    #[cfg(feature = "hdf5")]
    pub fn read_images(&self) -> Result<h5::Images> {
        h5::read_images(&self.dir.join(IMAGES_FILE), &self.nav.graph)
    }

    /// Read a feature file of this folder, e.g. [`RESNET18_FEATURES_FILE`], checking the
    /// shape of every state's array when `expected_shape` is given.
    #[cfg(feature = "hdf5")]
    pub fn read_features(
        &self,
        file_name: &str,
        expected_shape: Option<&[usize]>,
    ) -> Result<h5::Features> {
        h5::read_features(&self.dir.join(file_name), &self.nav.graph, expected_shape)
    }
}

fn read_text(path: &Path, hint: &str) -> Result<String> {
    std::fs::read_to_string(path).map_err(|source| {
        if source.kind() == std::io::ErrorKind::NotFound {
            DataError::Missing {
                path: path.to_path_buf(),
                hint: hint.to_string(),
            }
        } else {
            DataError::Read {
                path: path.to_path_buf(),
                cause: source,
            }
        }
    })
}

/// The scene a folder holds, from its name (`FloorPlan1_physics`, `FloorPlan301`).
pub fn scene_of_folder(dir: &Path) -> Result<(SceneId, String)> {
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .or_else(|| {
            std::fs::canonicalize(dir)
                .ok()
                .and_then(|d| d.file_name().map(|n| n.to_string_lossy().into_owned()))
        })
        .unwrap_or_default();
    let id = name
        .parse::<SceneId>()
        .map_err(|reason| DataError::BadSceneName {
            path: dir.to_path_buf(),
            name: name.clone(),
            reason,
        })?;
    Ok((id, name))
}

/// Load a SAVN scene folder: `graph.json` and `visible_object_map.json` are required,
/// `grid.json` is read when present. State ids follow the node order of `graph.json`,
/// object indices the key order of `visible_object_map.json`.
pub fn load_scene(dir: &Path) -> Result<SceneFolder> {
    let (id, name) = scene_of_folder(dir)?;
    let hint = "a SAVN scene folder holds graph.json and visible_object_map.json";
    let graph_path = dir.join(GRAPH_FILE);
    let graph = parse_graph(&graph_path, &read_text(&graph_path, hint)?)?;
    let vis_path = dir.join(VISIBLE_OBJECT_MAP_FILE);
    let (objects, visibility) =
        parse_visible_object_map(&vis_path, &read_text(&vis_path, hint)?, &graph)?;
    let grid_path = dir.join(GRID_FILE);
    let grid = if grid_path.exists() {
        Some(parse_grid(&grid_path, &read_text(&grid_path, "")?)?)
    } else {
        None
    };
    Ok(SceneFolder {
        dir: dir.to_path_buf(),
        nav: NavScene {
            id,
            name,
            graph,
            objects,
            visibility,
        },
        grid,
    })
}

/// SAVN's folder name of a scene: `FloorPlan26_physics`.
pub fn scene_folder_name(id: SceneId) -> String {
    format!("{}_physics", id.name())
}

/// The folder of a scene under a dataset root: `FloorPlanN_physics` or `FloorPlanN`.
pub fn find_scene_dir(root: &Path, id: SceneId) -> Result<PathBuf> {
    if !root.is_dir() {
        return Err(DataError::Missing {
            path: root.to_path_buf(),
            hint: "dataset folder".into(),
        });
    }
    for name in [scene_folder_name(id), id.name()] {
        let d = root.join(&name);
        if d.is_dir() {
            return Ok(d);
        }
    }
    Err(DataError::Missing {
        path: root.join(scene_folder_name(id)),
        hint: format!(
            "no folder {} or {} in the dataset",
            scene_folder_name(id),
            id.name()
        ),
    })
}

/// The scene folders under a dataset root (sub-folders named after a scene), sorted.
pub fn list_scene_dirs(root: &Path) -> Result<Vec<(SceneId, PathBuf)>> {
    let rd = std::fs::read_dir(root).map_err(|source| {
        if source.kind() == std::io::ErrorKind::NotFound {
            DataError::Missing {
                path: root.to_path_buf(),
                hint: "dataset folder".into(),
            }
        } else {
            DataError::Read {
                path: root.to_path_buf(),
                cause: source,
            }
        }
    })?;
    let mut out = Vec::new();
    for entry in rd.flatten() {
        let p = entry.path();
        if p.is_dir() {
            if let Ok((id, _)) = scene_of_folder(&p) {
                out.push((id, p));
            }
        }
    }
    out.sort();
    Ok(out)
}

/// A temporary file name beside `path` (same folder, so the rename is atomic).
pub(crate) fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    // Process id and a per-process counter: writers of the same file in two processes or
    // two threads never share a temporary file.
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    path.with_file_name(format!(".{name}.tmp{}-{n}", std::process::id()))
}

/// Write a file atomically: a temporary file beside it, then rename. The parent folder is
/// created if needed. On failure (a full disk, a read-only folder) the partial temporary
/// file goes and the file at `path` stays as it was.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = temp_path(path);
    let werr = |p: &Path, source| DataError::Write {
        path: p.to_path_buf(),
        cause: source,
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| werr(dir, e))?;
    }
    std::fs::write(&tmp, bytes).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        werr(path, e)
    })?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        werr(path, e)
    })
}

/// Write a scene in SAVN's layout into `dir` (created if needed): `graph.json`,
/// `grid.json`, `visible_object_map.json` and, when `images` gives a (width, height),
/// `images.hdf5` rendered from `layout` (which must then be the scene's layout).
pub fn export_scene(
    nav: &NavScene,
    layout: Option<&Layout>,
    dir: &Path,
    images: Option<(usize, usize)>,
) -> Result<()> {
    if images.is_some() {
        match layout {
            None => {
                return Err(DataError::Unsupported {
                    what: format!(
                        "{}: images need the scene's layout to render them",
                        nav.name
                    ),
                })
            }
            Some(l) if l.scene != nav.id => {
                return Err(DataError::Unsupported {
                    what: format!("layout of {} given for scene {}", l.scene, nav.name),
                })
            }
            Some(_) => {}
        }
        if let Some((w, h)) = images {
            if w == 0 || h == 0 || w > 4096 || h > 4096 {
                return Err(DataError::Unsupported {
                    what: format!("image size {w}x{h}: width and height must be 1-4096"),
                });
            }
        }
    }
    std::fs::create_dir_all(dir).map_err(|source| DataError::Write {
        path: dir.to_path_buf(),
        cause: source,
    })?;
    write_atomic(&dir.join(GRAPH_FILE), graph_json(&nav.graph).as_bytes())?;
    write_atomic(&dir.join(GRID_FILE), grid_json(&nav.graph).as_bytes())?;
    write_atomic(
        &dir.join(VISIBLE_OBJECT_MAP_FILE),
        visible_object_map_json(nav).as_bytes(),
    )?;
    if let (Some(size), Some(layout)) = (images, layout) {
        export_images(nav, layout, dir, size)?;
    }
    Ok(())
}

#[cfg(feature = "hdf5")]
fn export_images(
    nav: &NavScene,
    layout: &Layout,
    dir: &Path,
    (w, h): (usize, usize),
) -> Result<()> {
    use rayon::prelude::*;
    const CHUNK: usize = 256;
    let rs = RenderScene::new(layout);
    let keys = nav.graph.keys();
    let mut chunk: Vec<Vec<u8>> = Vec::new();
    h5::write_per_state::<u8>(&dir.join(IMAGES_FILE), keys, &[h, w, 3], |i| {
        if i % CHUNK == 0 {
            let end = (i + CHUNK).min(keys.len());
            chunk = keys[i..end]
                .par_iter()
                .map_init(
                    || Renderer::new(w, h),
                    |r, k| {
                        r.render(&rs, &Camera::at_state(*k, DEFAULT_FOV), Outputs::RGB)
                            .rgb
                    },
                )
                .collect();
        }
        Ok(std::mem::take(&mut chunk[i % CHUNK]))
    })
}

#[cfg(not(feature = "hdf5"))]
fn export_images(_: &NavScene, _: &Layout, _: &Path, _: (usize, usize)) -> Result<()> {
    Err(DataError::Unsupported {
        what: "images.hdf5 needs navmem-data's hdf5 feature (system HDF5 library)".into(),
    })
}

/// Build a built-in scene and export it to `root/FloorPlanN_physics`; returns the folder.
pub fn export_builtin(
    id: SceneId,
    root: &Path,
    vis: &VisibilityConfig,
    images: Option<(usize, usize)>,
) -> Result<PathBuf> {
    let layout = generate(id);
    let nav = NavScene::from_layout(&layout, vis);
    let dir = root.join(scene_folder_name(id));
    export_scene(&nav, Some(&layout), &dir, images)?;
    Ok(dir)
}
