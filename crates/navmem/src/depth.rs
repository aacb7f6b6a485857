//! The depth camera: every state's planar depth image at the explorer's resolution
//! ([`navmem_agent::DEPTH_SIDE`]), rendered once and cached beside the features, so the
//! views of the agents that map their room carry it.

use std::path::Path;

use anyhow::{Context, Result};
use rayon::prelude::*;

use navmem_agent::DEPTH_SIDE;
use navmem_data::features::{cache_path, SceneFeatures};
use navmem_sim::{Camera, Frame, Outputs, RenderScene, Renderer, SceneId, DEFAULT_FOV};

use crate::world::{self, World};
use crate::Settings;

/// The cache's key of the depth images (side, field of view and the renderer's version:
/// a change to any of them is another cache).
pub fn depth_id() -> String {
    format!("depth-{DEPTH_SIDE}x{DEPTH_SIDE}-fov{DEFAULT_FOV}-v1")
}

/// Every state's depth image of room `id` from the cache, rendered first if missing or
/// stale. Returns the images and whether they were reused.
pub fn scene_depths(world: &World, root: &Path, id: SceneId) -> Result<(SceneFeatures, bool)> {
    let layout = world.layout(id);
    let graph = navmem_sim::StateGraph::from_positions(&world::reachable_positions(&layout));
    let key = depth_id();
    let path = cache_path(root, &key, &id.name());
    if path.exists() {
        match SceneFeatures::read(&path) {
            Ok(f) if f.matches(&key, graph.keys()) => return Ok((f, true)),
            Ok(_) => tracing::info!("{}: stale, rebuilding", path.display()),
            Err(e) => tracing::warn!("{e}; rebuilding"),
        }
    }
    let rs = RenderScene::new(&layout);
    let keys = graph.keys();
    let px = DEPTH_SIDE * DEPTH_SIDE;
    let mut depth = vec![0f32; keys.len() * px];
    let what = Outputs {
        rgb: false,
        depth: true,
        instance: false,
    };
    depth.par_chunks_mut(px).zip(keys.par_iter()).for_each_init(
        || (Renderer::new(DEPTH_SIDE, DEPTH_SIDE), Frame::default()),
        |(r, f), (out, k)| {
            r.render_into(&rs, &Camera::at_state(*k, DEFAULT_FOV), what, f);
            out.copy_from_slice(&f.depth);
        },
    );
    let feats = SceneFeatures::from_f32(&key, &id.name(), &[DEPTH_SIDE, DEPTH_SIDE], keys, &depth)?;
    feats.write(&path)?;
    Ok((feats, false))
}

/// `scenes` with every state's depth image attached (from the cache, rendered where
/// missing), so the views carry it; an error for a dataset's rooms (no depth).
pub fn with_depths(
    settings: &Settings,
    scenes: Vec<navmem_envs::EnvScene>,
    progress: bool,
) -> Result<Vec<navmem_envs::EnvScene>> {
    if settings.dataset().is_some() {
        anyhow::bail!(
            "the depth camera renders the built-in rooms; a dataset's rooms have no depth images"
        );
    }
    let world = World::builtin();
    let bar = world::progress_bar(scenes.len() as u64, "loading depth images", progress);
    let out = scenes
        .into_iter()
        .map(|es| {
            let id = es.scene.id;
            let (d, _) = scene_depths(&world, &settings.cache_dir, id)?;
            bar.inc(1);
            es.with_depths(d).with_context(|| id.name())
        })
        .collect::<Result<Vec<_>>>();
    bar.finish_and_clear();
    out
}
