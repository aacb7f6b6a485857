//! Pictures of a scene for the demo and `explore`: its map and first-person views, from
//! the built-in room's geometry and renderer, or from a dataset folder's files (its
//! state graph and objectIds, its stored images when it has them).

use image::RgbImage;

use navmem::pictures::{birdview, BirdviewOverlay, MapTransform};
use navmem::world::render::{Camera, Outputs, RenderScene, Renderer};
use navmem::world::{Layout, NavScene, SceneId, StateKey};
use navmem::Settings;

/// How a scene's map is drawn.
pub(crate) enum SceneMap {
    /// The built-in room: floor, walls and furniture.
    Room(Box<Layout>),
    /// A dataset scene (no geometry in its files): its reachable positions and its objects
    /// placed from their AI2-THOR objectIds (Type|x|y|z).
    Positions,
}

impl SceneMap {
    /// The map of `scene` in the settings' world.
    pub(crate) fn of(settings: &Settings, scene: SceneId) -> Self {
        match settings.dataset() {
            Some(_) => SceneMap::Positions,
            None => SceneMap::Room(Box::new(navmem::World::builtin().layout(scene))),
        }
    }

    /// The map of `nav` with `route` drawn and the objects of `highlight` in red, and the
    /// transform to draw more on it.
    pub(crate) fn draw(
        &self,
        nav: &NavScene,
        route: &[StateKey],
        highlight: &[&str],
        title: &str,
    ) -> (RgbImage, MapTransform) {
        match self {
            SceneMap::Room(layout) => birdview(
                layout,
                &BirdviewOverlay {
                    positions: nav.graph.positions(),
                    path: route,
                    highlight,
                    title: Some(title.to_string()),
                },
            ),
            SceneMap::Positions => {
                let objects: Vec<(String, f32, f32)> = nav
                    .objects
                    .iter()
                    .filter_map(|o| {
                        let f: Vec<&str> = o.object_id.split('|').collect();
                        Some((
                            o.category.clone(),
                            f.get(1)?.parse().ok()?,
                            f.get(3)?.parse().ok()?,
                        ))
                    })
                    .collect();
                navmem::pictures::positions_birdview(
                    nav.graph.positions(),
                    &objects,
                    route,
                    highlight,
                    title,
                )
            }
        }
    }
}

/// Where a scene's first-person views come from.
pub(crate) enum SceneViews {
    /// Rendered from the built-in room (300 x 300).
    Render(Box<(RenderScene, Renderer)>),
    /// A dataset folder's images.hdf5: height, width, H x W x 3 bytes per state.
    #[cfg_attr(not(feature = "hdf5"), allow(dead_code))]
    Stored(usize, usize, Vec<u8>),
    /// A dataset folder without images.hdf5.
    None,
}

impl SceneViews {
    /// The views of `scene` in the settings' world.
    pub(crate) fn of(settings: &Settings, scene: SceneId) -> anyhow::Result<Self> {
        let Some(root) = settings.dataset() else {
            let layout = navmem::World::builtin().layout(scene);
            return Ok(SceneViews::Render(Box::new((
                RenderScene::new(&layout),
                Renderer::new(300, 300),
            ))));
        };
        let dir = navmem::data::find_scene_dir(root, scene)?;
        if !dir.join(navmem::data::IMAGES_FILE).exists() {
            return Ok(SceneViews::None);
        }
        stored_images(&dir)
    }

    /// The view from state `key` of `nav` (None without images).
    pub(crate) fn view(&mut self, nav: &NavScene, key: StateKey) -> Option<RgbImage> {
        match self {
            SceneViews::Render(r) => {
                let (scene, renderer) = r.as_mut();
                let f = renderer.render(
                    scene,
                    &Camera::at_state(key, navmem::world::DEFAULT_FOV),
                    Outputs::RGB,
                );
                Some(navmem::pictures::frame_rgb(&f))
            }
            SceneViews::Stored(h, w, data) => {
                let n = *h * *w * 3;
                let s = nav.state_id(&key)? as usize;
                let bytes = data.get(s * n..(s + 1) * n)?;
                RgbImage::from_raw(*w as u32, *h as u32, bytes.to_vec())
            }
            SceneViews::None => None,
        }
    }
}

#[cfg(feature = "hdf5")]
fn stored_images(dir: &std::path::Path) -> anyhow::Result<SceneViews> {
    let folder = navmem::data::load_scene(dir)?;
    let images = folder.read_images()?;
    match images.shape[..] {
        [h, w, 3] => Ok(SceneViews::Stored(h, w, images.data)),
        _ => anyhow::bail!(
            "{}: images of shape {:?}, expected (H, W, 3)",
            dir.join(navmem::data::IMAGES_FILE).display(),
            images.shape
        ),
    }
}

#[cfg(not(feature = "hdf5"))]
fn stored_images(dir: &std::path::Path) -> anyhow::Result<SceneViews> {
    anyhow::bail!(
        "{}: reading images needs navmem's hdf5 feature",
        dir.join(navmem::data::IMAGES_FILE).display()
    )
}
