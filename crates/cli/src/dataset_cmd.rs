//! `scenes`, `render` and `birdview` on a SAVN-format dataset folder (`--dataset DIR`).

use std::path::Path;

use anyhow::{bail, Context, Result};
use serde_json::json;

use navmem::task::{Split, SplitScheme};
use navmem::world::{RoomType, SceneId, StateKey};

use crate::pictures::{route_overlay, RouteOverlay};
use navmem::world::SceneSummary;
use navmem::{AgentKind, Settings};

pub fn scenes(
    dir: &Path,
    split: Option<Split>,
    room_type: Option<RoomType>,
    scheme: SplitScheme,
    json_out: bool,
) -> Result<()> {
    let mut rows = Vec::new();
    for (id, folder) in navmem::data::list_scene_dirs(dir)? {
        if split.is_some_and(|s| scheme.split_of(id) != s)
            || room_type.is_some_and(|t| id.room_type() != t)
        {
            continue;
        }
        let nav = navmem::data::load_scene(&folder)?.nav;
        let targets = navmem::task::targets(id.room_type())
            .iter()
            .filter(|t| nav.objects.iter().any(|o| o.category == **t))
            .map(|t| t.to_string())
            .collect();
        rows.push(SceneSummary {
            name: nav.name.clone(),
            room_type: id.room_type().to_string(),
            split: scheme.split_of(id).to_string(),
            positions: nav.graph.positions().len(),
            states: nav.graph.len(),
            objects: nav.objects.len(),
            targets_present: targets,
        });
    }
    crate::scenes_cmd::print_scene_rows(&rows, json_out)
}

fn scene_folder(dir: &Path, scene: SceneId) -> Result<navmem::data::SceneFolder> {
    let folder = navmem::data::find_scene_dir(dir, scene)?;
    Ok(navmem::data::load_scene(&folder)?)
}

pub fn render(
    dir: &Path,
    scene: SceneId,
    state: Option<StateKey>,
    rgb_view: bool,
    out: &Path,
    json_out: bool,
) -> Result<()> {
    if !rgb_view {
        bail!("a dataset folder stores RGB images only: use --view rgb with --dataset");
    }
    let sf = scene_folder(dir, scene)?;
    let key = state.unwrap_or_else(|| sf.nav.graph.key(0));
    let s = sf.nav.state_id(&key).with_context(|| {
        format!(
            "state {key} is not a node of {}",
            sf.dir.join("graph.json").display()
        )
    })?;
    let images = sf.read_images()?;
    let shape = &images.shape;
    if shape.len() != 3 || shape[2] != 3 {
        bail!(
            "{}: images have shape {shape:?}, expected HxWx3",
            sf.dir.join(navmem::data::IMAGES_FILE).display()
        );
    }
    let img = image::RgbImage::from_raw(shape[1] as u32, shape[0] as u32, images.get(s).to_vec())
        .context("image size")?;
    navmem::pictures::save_png(&img, out).map_err(anyhow::Error::msg)?;
    if json_out {
        println!(
            "{}",
            serde_json::to_string_pretty(
                &json!({"scene": sf.nav.name, "state": key.to_string(), "width": shape[1], "height": shape[0], "file": out.display().to_string()})
            )?
        );
    } else {
        println!("{} {key} (stored image) -> {}", sf.nav.name, out.display());
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
pub fn birdview(
    settings: &Settings,
    dir: &Path,
    scene: SceneId,
    out: &Path,
    path: Option<&Path>,
    episode: Option<usize>,
    agent: AgentKind,
    split: Split,
    json_out: bool,
) -> Result<()> {
    let sf = scene_folder(dir, scene)?;
    let nav = &sf.nav;
    let RouteOverlay {
        route,
        highlight,
        title,
    } = route_overlay(settings, nav, scene, path, episode, agent, split)?;
    let title = title.unwrap_or_else(|| format!("{} ({}, dataset)", nav.name, scene.room_type()));
    let hl: Vec<&str> = highlight.iter().map(String::as_str).collect();
    let (img, _) = crate::pictures::SceneMap::Positions.draw(nav, &route, &hl, &title);
    navmem::pictures::save_png(&img, out).map_err(anyhow::Error::msg)?;
    if json_out {
        println!(
            "{}",
            serde_json::to_string_pretty(
                &json!({"scene": nav.name, "positions": nav.graph.positions().len(), "path_states": route.len(), "file": out.display().to_string()})
            )?
        );
    } else {
        println!(
            "{}: {} reachable positions -> {}",
            nav.name,
            nav.graph.positions().len(),
            out.display()
        );
    }
    Ok(())
}
