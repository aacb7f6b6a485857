//! SAVN's offline format (scene folders of `graph.json`, `visible_object_map.json`,
//! `images.hdf5`, feature files), the target-word embeddings and atomic file writing.

pub use navmem_data::embeddings::{self, TargetEmbeddings};
/// HDF5 files as SAVN's tools write them (feature files, images, word tables), and the
/// `hdf5` crate itself for callers that write their own.
#[cfg(feature = "hdf5")]
pub use navmem_data::h5;
pub use navmem_data::{
    export_scene, find_scene_dir, list_scene_dirs, load_scene, scene_folder_name, write_atomic,
    SceneFolder, IMAGES_FILE, RESNET18_FEATURES_FILE,
};
