//! `navmem render` (a first-person view of a state) and `navmem birdview` (a scene's
//! top-down map, optionally with a route: a path file or a shipped episode played).

use std::path::Path;

use anyhow::{bail, Result};
use serde_json::json;

use navmem::pictures::{birdview, BirdviewOverlay};
use navmem::task::Split;
use navmem::world::render::Outputs;
use navmem::world::{Camera, RenderScene, Renderer, SceneId, StateKey};

use navmem::world::{self, World};
use navmem::{AgentKind, Settings};

use crate::cli::View;
use crate::output::print_json;
use crate::pictures::{parse_size, route_overlay, RouteOverlay};

pub(crate) fn cmd_render(
    scene: SceneId,
    state: Option<StateKey>,
    size: &str,
    fov: f32,
    view: View,
    out: &Path,
    json: bool,
) -> Result<()> {
    let (w, h) = parse_size(size)?;
    if !(10.0..=170.0).contains(&fov) {
        bail!("--fov {fov} is outside 10-170 degrees");
    }
    let world = World::builtin();
    let layout = world.layout(scene);
    let positions = world::reachable_positions(&layout);
    let key = match state {
        Some(k) => {
            if !positions.contains(&k.pos) {
                bail!("state {k} is not a reachable state of {scene} (see `navmem birdview {scene}` for its positions)");
            }
            k
        }
        None => world::central_state(&layout, &positions),
    };
    let rs = RenderScene::new(&layout);
    let frame = Renderer::new(w, h).render(&rs, &Camera::at_state(key, fov), Outputs::ALL);
    let img = match view {
        View::Rgb => navmem::pictures::frame_rgb(&frame),
        View::Depth => navmem::pictures::frame_depth(&frame, 6.0),
        View::Instance => navmem::pictures::frame_instance(&frame),
        View::All => navmem::pictures::hstack(&[
            navmem::pictures::frame_rgb(&frame),
            navmem::pictures::frame_depth(&frame, 6.0),
            navmem::pictures::frame_instance(&frame),
        ]),
    };
    navmem::pictures::save_png(&img, out).map_err(anyhow::Error::msg)?;
    if json {
        print_json(
            &json!({"scene": scene.name(), "state": key.to_string(), "width": w, "height": h, "file": out.display().to_string()}),
        );
    } else {
        println!("{scene} {key} -> {}", out.display());
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
/// The map of `scene` (a dataset's where the settings name one) with a route.
pub(crate) fn cmd_birdview(
    settings: &Settings,
    scene: SceneId,
    out: &Path,
    path: Option<&Path>,
    episode: Option<usize>,
    agent: AgentKind,
    split: Split,
    json: bool,
) -> Result<()> {
    if let Some(dir) = settings.dataset() {
        return crate::dataset_cmd::birdview(
            settings, dir, scene, out, path, episode, agent, split, json,
        );
    }
    let world = World::builtin();
    let layout = world.layout(scene);
    let positions = world::reachable_positions(&layout);
    let nav = world.nav_scene(scene);
    let RouteOverlay {
        route,
        highlight,
        title,
    } = route_overlay(settings, &nav, scene, path, episode, agent, split)?;
    let hl: Vec<&str> = highlight.iter().map(String::as_str).collect();
    let (img, _) = birdview(
        &layout,
        &BirdviewOverlay {
            positions: &positions,
            path: &route,
            highlight: &hl,
            title,
        },
    );
    navmem::pictures::save_png(&img, out).map_err(anyhow::Error::msg)?;
    if json {
        print_json(
            &json!({"scene": scene.name(), "positions": positions.len(), "path_states": route.len(), "file": out.display().to_string()}),
        );
    } else {
        println!(
            "{scene}: {} reachable positions -> {}",
            positions.len(),
            out.display()
        );
    }
    Ok(())
}
