//! The depth camera: every state's planar depth image at the explorer's resolution
//! ([`navmem_agent::DEPTH_SIDE`]), rendered once and cached beside the features, so the
//! views of the agents that map their room carry it.

use std::path::Path;

use anyhow::Result;
use rayon::prelude::*;

use navmem_agent::DEPTH_SIDE;
use navmem_data::features::SceneFeatures;
use navmem_sim::{Camera, Frame, Outputs, Renderer, SceneId, DEFAULT_FOV};

use crate::world::World;
use crate::Settings;

/// The cache's key of the depth images (side, field of view and the renderer's version:
/// a change to any of them is another cache).
pub fn depth_id() -> String {
    format!("depth-{DEPTH_SIDE}x{DEPTH_SIDE}-fov{DEFAULT_FOV}-v1")
}

/// Every state's depth image of room `id` from the cache, rendered first if missing or
/// stale. Returns the images and whether they were reused.
pub fn scene_depths(world: &World, root: &Path, id: SceneId) -> Result<(SceneFeatures, bool)> {
    let shape = [DEPTH_SIDE, DEPTH_SIDE];
    crate::features::cached_per_state(world, root, id, &depth_id(), &shape, |rs, keys| {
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
                r.render_into(rs, &Camera::at_state(*k, DEFAULT_FOV), what, f);
                out.copy_from_slice(&f.depth);
            },
        );
        depth
    })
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
    crate::features::attach_to_scenes(scenes, "loading depth images", progress, |es| {
        let (d, _) = scene_depths(&world, &settings.cache_dir, es.scene.id)?;
        Ok(es.with_depths(d)?)
    })
}
