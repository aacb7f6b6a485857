//! Pictures of a scene for the demo and `explore`: its map and first-person views, from
//! the built-in room's geometry and renderer, or from a dataset folder's files (its
//! state graph and objectIds, its stored images when it has them).

use std::path::Path;

use anyhow::{bail, Context, Result};
use image::RgbImage;

use navmem::evaluate::load_episodes;
use navmem::task::Split;
use navmem::{play, AgentKind};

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

/// `WxH` (`--size`) as (width, height).
pub(crate) fn parse_size(s: &str) -> Result<(usize, usize)> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .with_context(|| format!("bad --size {s:?}: expected WxH, e.g. 128x128"))?;
    let w: usize = w
        .parse()
        .with_context(|| format!("bad width in --size {s:?}"))?;
    let h: usize = h
        .parse()
        .with_context(|| format!("bad height in --size {s:?}"))?;
    if w == 0 || h == 0 || w > 4096 || h > 4096 {
        bail!("--size {s:?}: width and height must be 1-4096");
    }
    Ok((w, h))
}

/// A route to draw on a map: from a file of state keys, or played from a shipped episode.
pub(crate) struct RouteOverlay {
    pub route: Vec<StateKey>,
    pub highlight: Vec<String>,
    pub title: Option<String>,
}

pub(crate) fn route_overlay(
    settings: &Settings,
    nav: &navmem::world::NavScene,
    scene: SceneId,
    path: Option<&Path>,
    episode: Option<usize>,
    agent: AgentKind,
    split: Split,
) -> Result<RouteOverlay> {
    let mut out = RouteOverlay {
        route: Vec::new(),
        highlight: Vec::new(),
        title: None,
    };
    if let Some(p) = path {
        let text = std::fs::read_to_string(p)
            .with_context(|| format!("cannot read path file {}", p.display()))?;
        out.route = serde_json::from_str(&text)
            .with_context(|| format!("{}: expected a JSON list of state keys", p.display()))?;
    }
    if let Some(id) = episode {
        let set = load_episodes(settings, split, None)?;
        let ep = set.episodes.get(id).with_context(|| {
            format!(
                "no episode {id} in the {split} set ({} episodes)",
                set.episodes.len()
            )
        })?;
        if ep.scene.parse::<SceneId>().ok() != Some(scene) {
            bail!(
                "episode {id} of the {split} set is in {}, not {scene}",
                ep.scene
            );
        }
        let (rec, _) = play(settings, nav, ep, agent, 0)?;
        out.route = rec.states.iter().map(|&s| nav.graph.key(s)).collect();
        out.highlight.push(ep.target.clone());
        let name = navmem::agents::played_name(&settings.memory, agent);
        out.title = Some(episode_title(&nav.name, &name, ep, &rec));
    }
    Ok(out)
}

/// "FloorPlan26: oracle -> Bowl (success, 10 steps, L=10)".
pub(crate) fn episode_title(
    scene: &str,
    agent: &str,
    ep: &navmem::task::Episode,
    rec: &navmem::agents::EpisodeRecord,
) -> String {
    format!(
        "{scene}: {agent} -> {} ({}, {} steps, L={})",
        ep.target,
        if rec.success { "success" } else { "failure" },
        rec.path_length(),
        ep.optimal_length
    )
}
