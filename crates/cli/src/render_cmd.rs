//! `navmem render` (a first-person view of a state) and `navmem birdview` (a scene's
//! top-down map, optionally with a route: a path file or a shipped episode played).

use std::path::Path;

use anyhow::{bail, Context, Result};
use serde_json::json;

use navmem::pictures::{birdview, BirdviewOverlay};
use navmem::task::Split;
use navmem::world::render::Outputs;
use navmem::world::{Camera, RenderScene, Renderer, SceneId, StateKey};

use navmem::evaluate::load_episodes;
use navmem::world::{self, World};
use navmem::{play, AgentKind, Settings};

use crate::cli::View;
use crate::print_json;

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
        let name = navmem::agents::played_name(settings, agent);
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
