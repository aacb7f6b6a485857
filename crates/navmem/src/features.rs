//! The feature cache: every state of a scene rendered and encoded once (f16, keyed by the
//! encoder's identity), reused while the encoder and the states stay the same.

use std::path::Path;

use anyhow::{Context, Result};
use rayon::prelude::*;

use navmem_data::features::{cache_path, SceneFeatures};
use navmem_nn::{CompactEncoder, ImageEncoder, ResNetEncoder};
use navmem_sim::{Camera, Outputs, RenderScene, Renderer, SceneId, DEFAULT_FOV};

use crate::world::{self, World};
use crate::{FeatureOrigin, Settings};

/// Which image encoder makes the features.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum EncoderKind {
    /// The compact CNN trained in-project (weights/encoder_default.safetensors).
    Default,
    /// torchvision ResNet-18 layer4 from a user-given weights file (--weights), 224x224.
    Resnet18,
}

/// The encoder `kind` with `weights` (default: the settings' default encoder weights).
pub fn load_encoder(
    settings: &Settings,
    kind: EncoderKind,
    weights: Option<&Path>,
) -> Result<Box<dyn ImageEncoder + Send>> {
    let device = navmem_nn::device_from_env()?;
    Ok(match kind {
        EncoderKind::Default => {
            let w = weights.unwrap_or(&settings.encoder_weights);
            Box::new(
                CompactEncoder::load(w, &device)
                    // The error names the file already.
                    .context("the default encoder's weights")?,
            )
        }
        EncoderKind::Resnet18 => {
            let w = weights.context("--encoder resnet18 needs --weights FILE (torchvision ResNet-18, .pth or .safetensors)")?;
            Box::new(ResNetEncoder::load(w, (224, 224), &device).context("--weights")?)
        }
    })
}

/// Per-state values of room `id` cached under `key` (an encoder's, the detector's or the
/// depth camera's identity): read from the cache when it holds this key and these states,
/// else made by `make` (the room's render scene and its state keys -> values of `shape`
/// per state, state after state) and written. Returns them and whether they were reused.
pub fn cached_per_state(
    world: &World,
    root: &Path,
    id: SceneId,
    key: &str,
    shape: &[usize],
    make: impl FnOnce(&RenderScene, &[navmem_sim::StateKey]) -> Vec<f32>,
) -> Result<(SceneFeatures, bool)> {
    // The state graph alone gives the keys (no visibility needed to check the cache).
    let layout = world.layout(id);
    let graph = navmem_sim::StateGraph::from_positions(&world::reachable_positions(&layout));
    let path = cache_path(root, key, &id.name());
    if path.exists() {
        match SceneFeatures::read(&path) {
            Ok(f) if f.matches(key, graph.keys()) => return Ok((f, true)),
            Ok(_) => tracing::info!(
                "{}: stale (other encoder or states), rebuilding",
                path.display()
            ),
            Err(e @ navmem_data::features::FeatureCacheError::Version { .. }) => {
                tracing::info!("{e}; rebuilding")
            }
            Err(e) => tracing::warn!("{e}; rebuilding"),
        }
    }
    let keys = graph.keys();
    let values = make(&RenderScene::new(&layout), keys);
    let feats = SceneFeatures::from_f32(key, &id.name(), shape, keys, &values)?;
    feats.write(&path)?;
    Ok((feats, false))
}

/// Features of one scene from the cache, built first if missing or stale.
/// Returns the features and whether they were reused.
pub fn scene_features(
    world: &World,
    enc: &dyn ImageEncoder,
    root: &Path,
    id: SceneId,
) -> Result<(SceneFeatures, bool)> {
    cached_per_state(
        world,
        root,
        id,
        &enc.id(),
        &enc.output_shape(),
        |rs, keys| {
            let (w, h) = enc.input_size();
            // Render all states in parallel, then encode in one call (the encoder batches).
            let mut rgb = vec![0u8; keys.len() * w * h * 3];
            rgb.par_chunks_mut(w * h * 3)
                .zip(keys.par_iter())
                .for_each_init(
                    || (Renderer::new(w, h), navmem_sim::Frame::default()),
                    |(r, f), (out, key)| {
                        r.render_into(rs, &Camera::at_state(*key, DEFAULT_FOV), Outputs::RGB, f);
                        out.copy_from_slice(&f.rgb);
                    },
                );
            enc.encode(&rgb, keys.len())
        },
    )
}

/// `scenes` with per-state values of each scene attached by `attach` (`what` names them
/// in the progress bar): the views' depth images, detections.
pub(crate) fn attach_to_scenes(
    scenes: Vec<navmem_envs::EnvScene>,
    what: &str,
    progress: bool,
    attach: impl Fn(navmem_envs::EnvScene) -> Result<navmem_envs::EnvScene>,
) -> Result<Vec<navmem_envs::EnvScene>> {
    let bar = world::progress_bar(scenes.len() as u64, what, progress);
    let out = scenes
        .into_iter()
        .map(|es| {
            let name = es.scene.name.clone();
            let es = attach(es).with_context(|| name)?;
            bar.inc(1);
            Ok(es)
        })
        .collect::<Result<Vec<_>>>();
    bar.finish_and_clear();
    out
}

/// Scenes with their features, for the trainers and the learned agents: by default the
/// built-in rooms with the default encoder's features from the cache (built where missing
/// or stale) and, with a place encoder ([`Settings::place_encoder`]), its features for S_f
/// (cached the same way); with [`FeatureOrigin::Dataset`] the dataset's scene folders and
/// their feature files as stored.
pub fn env_scenes(
    settings: &Settings,
    ids: &[SceneId],
    cache: Option<&Path>,
    progress: bool,
) -> Result<Vec<navmem_envs::EnvScene>> {
    if let FeatureOrigin::Dataset { root, file } = &settings.features {
        if let Some(w) = &settings.place_encoder {
            anyhow::bail!(
                "the place encoder {} encodes the built-in rooms; with a dataset every network reads its {file}",
                w.display()
            );
        }
        return dataset_env_scenes(root, file, ids, progress);
    }
    let enc = load_encoder(settings, EncoderKind::Default, None)?;
    let place = match &settings.place_encoder {
        Some(w) => Some(
            load_encoder(settings, EncoderKind::Default, Some(w))
                .with_context(|| format!("place encoder {}", w.display()))?,
        ),
        None => None,
    };
    let root = cache.map_or_else(|| settings.cache_dir.clone(), Path::to_path_buf);
    let world = World::builtin();
    let bar = world::progress_bar(ids.len() as u64, "loading scenes + features", progress);
    let mut out = Vec::with_capacity(ids.len());
    for &id in ids {
        bar.set_message(id.name());
        let (f, _) = scene_features(&world, enc.as_ref(), &root, id)?;
        let nav = world.nav_scene(id);
        let mut es = navmem_envs::EnvScene::new(nav, f).with_context(|| id.name())?;
        if let Some(p) = &place {
            let (pf, _) = scene_features(&world, p.as_ref(), &root, id)?;
            es = es.with_place_features(pf).with_context(|| id.name())?;
        }
        out.push(es);
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(out)
}

/// The shape of one state's feature map in a dataset's feature file: SAVN stores
/// (1, C, H, W); (C, H, W) is taken as well.
#[cfg_attr(not(feature = "hdf5"), allow(dead_code))]
fn map_shape(stored: &[usize]) -> Option<[usize; 3]> {
    match *stored {
        [1, c, h, w] | [c, h, w] if c * h * w > 0 => Some([c, h, w]),
        _ => None,
    }
}

/// The dataset's scenes `ids` (`root/FloorPlanN[_physics]`) with the features of each
/// folder's `file`, kept as f16 like the cache (half of the stored f32; SAVN's
/// 512 x 7 x 7 maps take 50 KB a state).
#[cfg(feature = "hdf5")]
fn dataset_env_scenes(
    root: &Path,
    file: &str,
    ids: &[SceneId],
    progress: bool,
) -> Result<Vec<navmem_envs::EnvScene>> {
    let bar = world::progress_bar(
        ids.len() as u64,
        "loading dataset scenes + features",
        progress,
    );
    let mut out = Vec::with_capacity(ids.len());
    for &id in ids {
        bar.set_message(id.name());
        let dir = navmem_data::find_scene_dir(root, id)?;
        let mut folder = navmem_data::load_scene(&dir)?;
        // Named as AI2-THOR and the episodes name it, whatever the folder's suffix.
        folder.nav.name = id.name();
        let stored = folder.read_features(file, None)?;
        let path = dir.join(file);
        let shape = map_shape(&stored.shape).with_context(|| {
            format!(
                "{}: feature maps of shape {:?}, expected (1, C, H, W) or (C, H, W)",
                path.display(),
                stored.shape
            )
        })?;
        let keys = folder.nav.graph.keys();
        let f = SceneFeatures::from_f32(
            &format!("dataset:{file}"),
            &id.name(),
            &shape,
            keys,
            &stored.data,
        )
        .with_context(|| path.display().to_string())?;
        drop(stored);
        let es = navmem_envs::EnvScene::new(folder.nav, f)
            .with_context(|| path.display().to_string())?;
        out.push(es);
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(out)
}

#[cfg(not(feature = "hdf5"))]
fn dataset_env_scenes(
    _: &Path,
    file: &str,
    _: &[SceneId],
    _: bool,
) -> Result<Vec<navmem_envs::EnvScene>> {
    anyhow::bail!("reading {file} needs navmem's hdf5 feature (the system HDF5 library)")
}

/// Write the default encoder's features of every state of the built-in room `id` into
/// `dir/file` in SAVN's layout (one float32 (1, C, H, W) dataset per state key), from the
/// cache (built if missing), so that the built-in rooms run through the dataset path.
#[cfg(feature = "hdf5")]
pub fn export_features(settings: &Settings, id: SceneId, dir: &Path, file: &str) -> Result<()> {
    let enc = load_encoder(settings, EncoderKind::Default, None)?;
    let (f, _) = scene_features(&World::builtin(), enc.as_ref(), &settings.cache_dir, id)?;
    let keys: Vec<navmem_sim::StateKey> = f
        .header
        .keys
        .iter()
        .map(|k| navmem_data::savn_json::parse_state_key(k))
        .collect::<std::result::Result<_, _>>()
        .map_err(|e| anyhow::anyhow!("{}: {e}", id.name()))?;
    let mut values = Vec::with_capacity(f.len() * f.per_state());
    let mut one = Vec::new();
    for i in 0..f.len() {
        f.state_f32(i, &mut one);
        values.extend_from_slice(&one);
    }
    let mut shape = vec![1];
    shape.extend_from_slice(&f.header.shape);
    navmem_data::h5::write_features(&dir.join(file), &keys, &shape, &values)?;
    Ok(())
}

/// Encode the images of a dataset's scene folder `dir` (its `images.hdf5`, one H x W x 3
/// image per state) with `enc`, each image resized to the encoder's input where its size
/// differs, and write every state's features into `dir/file` in SAVN's layout (float32
/// (1, C, H, W) per state key, atomically). Returns the number of states encoded.
#[cfg(feature = "hdf5")]
pub fn encode_dataset_images(enc: &dyn ImageEncoder, dir: &Path, file: &str) -> Result<usize> {
    if file == navmem_data::IMAGES_FILE {
        anyhow::bail!("--features {file}: that is the images file; name another file to write");
    }
    let folder = navmem_data::load_scene(dir)?;
    let images = folder.read_images()?;
    let images_path = dir.join(navmem_data::IMAGES_FILE);
    let (h, w) = match images.shape[..] {
        [h, w, 3] if h * w > 0 => (h, w),
        _ => anyhow::bail!(
            "{}: images of shape {:?}, expected (H, W, 3)",
            images_path.display(),
            images.shape
        ),
    };
    let (iw, ih) = enc.input_size();
    let n = images.len();
    // Resize in parallel, then encode in one call (the encoder batches).
    let rgb: Vec<u8> = if (w, h) == (iw, ih) {
        images.data
    } else {
        let resized: Vec<Vec<u8>> = (0..n as navmem_sim::StateId)
            .into_par_iter()
            .map(|s| {
                let img = image::RgbImage::from_raw(w as u32, h as u32, images.get(s).to_vec())
                    .expect("H x W x 3 bytes checked above");
                image::imageops::resize(
                    &img,
                    iw as u32,
                    ih as u32,
                    image::imageops::FilterType::Triangle,
                )
                .into_raw()
            })
            .collect();
        resized.concat()
    };
    let values = enc.encode(&rgb, n);
    let mut shape = vec![1];
    shape.extend_from_slice(&enc.output_shape());
    navmem_data::h5::write_features(&dir.join(file), folder.nav.graph.keys(), &shape, &values)?;
    Ok(n)
}

/// Without HDF5 the images cannot be read: an error naming the folder.
#[cfg(not(feature = "hdf5"))]
pub fn encode_dataset_images(_: &dyn ImageEncoder, dir: &Path, _: &str) -> Result<usize> {
    anyhow::bail!(
        "reading {}: needs navmem's hdf5 feature (the system HDF5 library)",
        dir.display()
    )
}

/// Without HDF5 the features cannot be written: an error naming the file.
#[cfg(not(feature = "hdf5"))]
pub fn export_features(_: &Settings, _: SceneId, _: &Path, file: &str) -> Result<()> {
    anyhow::bail!("writing {file} needs navmem's hdf5 feature (the system HDF5 library)")
}

#[cfg(test)]
mod tests {
    use super::map_shape;

    #[test]
    fn dataset_map_shapes() {
        assert_eq!(map_shape(&[1, 512, 7, 7]), Some([512, 7, 7]));
        assert_eq!(map_shape(&[32, 7, 7]), Some([32, 7, 7]));
        assert_eq!(map_shape(&[2, 512, 7, 7]), None);
        assert_eq!(map_shape(&[512, 49]), None);
        assert_eq!(map_shape(&[0, 7, 7]), None);
    }
}
