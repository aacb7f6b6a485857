//! The feature cache: every state of a scene rendered and encoded once (f16, keyed by the
//! encoder's identity), reused while the encoder and the states stay the same.

use std::path::Path;

use anyhow::{Context, Result};
use rayon::prelude::*;

use navmem_data::features::{cache_path, SceneFeatures};
use navmem_nn::{CompactEncoder, ImageEncoder, ResNetEncoder};
use navmem_sim::{Camera, Outputs, RenderScene, Renderer, SceneId, DEFAULT_FOV};

use crate::world::{self, World};
use crate::Settings;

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
                    .with_context(|| format!("the default encoder's weights {}", w.display()))?,
            )
        }
        EncoderKind::Resnet18 => {
            let w = weights.context("--encoder resnet18 needs --weights FILE (torchvision ResNet-18, .pth or .safetensors)")?;
            Box::new(ResNetEncoder::load(w, (224, 224), &device)?)
        }
    })
}

/// Features of one scene from the cache, built first if missing or stale.
/// Returns the features and whether they were reused.
pub fn scene_features(
    world: &World,
    enc: &dyn ImageEncoder,
    root: &Path,
    id: SceneId,
) -> Result<(SceneFeatures, bool)> {
    // The state graph alone gives the keys (no visibility needed to check the cache).
    let layout = world.layout(id);
    let graph = navmem_sim::StateGraph::from_positions(&world::reachable_positions(&layout));
    let path = cache_path(root, &enc.id(), &id.name());
    if path.exists() {
        match SceneFeatures::read(&path) {
            Ok(f) if f.matches(&enc.id(), graph.keys()) => return Ok((f, true)),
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
    let (w, h) = enc.input_size();
    let rs = RenderScene::new(&layout);
    let keys = graph.keys();
    // Render all states in parallel, then encode in one call (the encoder batches).
    let mut rgb = vec![0u8; keys.len() * w * h * 3];
    rgb.par_chunks_mut(w * h * 3)
        .zip(keys.par_iter())
        .for_each_init(
            || (Renderer::new(w, h), navmem_sim::Frame::default()),
            |(r, f), (out, key)| {
                r.render_into(&rs, &Camera::at_state(*key, DEFAULT_FOV), Outputs::RGB, f);
                out.copy_from_slice(&f.rgb);
            },
        );
    let values = enc.encode(&rgb, keys.len());
    let feats = SceneFeatures::from_f32(&enc.id(), &id.name(), &enc.output_shape(), keys, &values)?;
    feats.write(&path)?;
    Ok((feats, false))
}

/// Scenes with their default-encoder features from the cache (built where missing or
/// stale), for the trainers and the learned agents; with a place encoder
/// ([`Settings::place_encoder`]), also its features for S_f (cached the same way).
pub fn env_scenes(
    settings: &Settings,
    ids: &[SceneId],
    cache: Option<&Path>,
    progress: bool,
) -> Result<Vec<navmem_envs::EnvScene>> {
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
