//! `navmem demo`: one shipped test episode played, with its pictures (map with the path,
//! first-person start and end); for a memory agent also the map memory drawn on the
//! bird's-eye map (the paper's Fig. 2) and the whole episode as an animated GIF
//! (first-person view beside the map with that step's relocalisation candidates and hints).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde_json::json;

use navmem_mapnav::MemoryAgent;
use navmem_sim::render::{Camera, Outputs, RenderScene, Renderer};
use navmem_sim::{Layout, NavScene, SceneId, StateKey};
use navmem_task::Split;
use navmem_viz::{birdview, draw_graph, BirdviewOverlay, GraphOverlay};

use navmem::evaluate::load_episodes;
use navmem::world::World;
use navmem::{play, AgentKind, Settings};

use crate::print_json;
use crate::render_cmd::episode_title;

/// Play one test episode and write its pictures; prints unless `quiet`; returns the
/// result as JSON.
pub(crate) fn cmd_demo(
    settings: &Settings,
    agent: AgentKind,
    episode: usize,
    out: &Path,
    json: bool,
    quiet: bool,
) -> Result<serde_json::Value> {
    let set = load_episodes(settings, Split::Test, None)?;
    let ep = set.episodes.get(episode).with_context(|| {
        format!(
            "no test episode {episode} ({} episodes)",
            set.episodes.len()
        )
    })?;
    let scene: SceneId = ep.scene.parse().map_err(anyhow::Error::msg)?;
    let world = World::builtin();
    let layout = world.layout(scene);
    let nav = world.nav_scene(scene);
    let (rec, played) = play(settings, &nav, ep, agent, 0)?;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let route: Vec<StateKey> = rec.states.iter().map(|&s| nav.graph.key(s)).collect();
    let positions = nav.graph.positions().to_vec();
    let title = episode_title(&scene.name(), agent, ep, &rec);
    let hl = [ep.target.as_str()];
    let (map, _) = birdview(
        &layout,
        &BirdviewOverlay {
            positions: &positions,
            path: &route,
            highlight: &hl,
            title: Some(title.clone()),
        },
    );
    let map_file = out.join("birdview.png");
    navmem_viz::save_png(&map, &map_file).map_err(anyhow::Error::msg)?;
    let rs = RenderScene::new(&layout);
    let mut r = Renderer::new(300, 300);
    let first = r.render(
        &rs,
        &Camera::at_state(route[0], navmem_sim::DEFAULT_FOV),
        Outputs::RGB,
    );
    let last = r.render(
        &rs,
        &Camera::at_state(
            *route.last().expect("path has a start"),
            navmem_sim::DEFAULT_FOV,
        ),
        Outputs::RGB,
    );
    let views_file = out.join("start_and_end.png");
    navmem_viz::save_png(
        &navmem_viz::hstack(&[navmem_viz::frame_rgb(&first), navmem_viz::frame_rgb(&last)]),
        &views_file,
    )
    .map_err(anyhow::Error::msg)?;
    let path_file = out.join("path.json");
    navmem_data::write_atomic(&path_file, serde_json::to_string_pretty(&route)?.as_bytes())?;
    let mut pictures = vec![
        map_file.display().to_string(),
        views_file.display().to_string(),
    ];
    let mut memory = serde_json::Value::Null;
    if let (Some(m), Some(explored)) = (played.memory_agent(), &rec.exploration) {
        let mp = memory_pictures(
            &layout,
            &nav,
            m,
            &explored.states,
            &route,
            &rec.actions,
            &ep.target,
            &title,
            out,
        )?;
        pictures.extend(mp.files.iter().map(|f| f.display().to_string()));
        memory = json!({"exploration_steps": navmem_agent::EXPLORATION_STEPS, "nodes": mp.nodes,
                        "shortcuts": mp.shortcuts, "target_node_sees_target": mp.target_node_sees_target});
    }
    let result = json!({
        "scene": scene.name(),
        "target": ep.target,
        "agent": agent.name(),
        "start": ep.start.to_string(),
        "success": rec.success,
        "path_length": rec.path_length(),
        "optimal_length": ep.optimal_length,
        "actions": rec.actions.iter().map(|a| a.name()).collect::<Vec<_>>(),
        "memory": memory,
        "pictures": pictures,
    });
    if quiet {
    } else if json {
        print_json(&result);
    } else {
        println!(
            "{scene} ({}): the {} agent looks for a {} from {}",
            scene.room_type(),
            agent.name(),
            ep.target,
            ep.start
        );
        println!(
            "{} after {} actions (optimal {}): {}",
            if rec.success { "SUCCESS" } else { "FAILURE" },
            rec.path_length(),
            ep.optimal_length,
            rec.actions
                .iter()
                .map(|a| a.name())
                .collect::<Vec<_>>()
                .join(" ")
        );
        if !memory.is_null() {
            println!(
                "memory: {} explored {} steps first from {} (not counted in the path); graph of {} nodes, {} shortcuts; the S_o target node {} the {}",
                settings.memory.exploration.describe(),
                memory["exploration_steps"],
                settings.memory.explore_from.describe(),
                memory["nodes"], memory["shortcuts"],
                if memory["target_node_sees_target"] == true { "sees" } else { "does not see" },
                ep.target
            );
        }
        println!(
            "pictures: {} (map with path), {} (first-person start | end){}",
            map_file.display(),
            views_file.display(),
            if pictures.len() > 2 {
                format!(
                    ", {} (memory graph, Fig. 2), {} (episode)",
                    pictures[2], pictures[3]
                )
            } else {
                String::new()
            }
        );
    }
    Ok(result)
}

/// What the memory looked like in the episode (for the demo's JSON).
pub(crate) struct MemoryPictures {
    pub files: Vec<PathBuf>,
    pub nodes: usize,
    pub shortcuts: usize,
    pub target_node_sees_target: bool,
}

/// Write `memory_graph.png` (graph, target node, start candidates and hints, path) and
/// `episode.gif` into `out`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn memory_pictures(
    layout: &Layout,
    nav: &NavScene,
    agent: &MemoryAgent,
    explored: &[navmem_sim::StateId],
    route: &[StateKey],
    actions: &[navmem_sim::Action],
    target: &str,
    title: &str,
    out: &Path,
) -> Result<MemoryPictures> {
    let map = agent.memory().expect("the memory agent played an episode");
    let target_node = map.target;
    // Node i of the agent's memory is step i of its exploration: the runner's record says
    // where that was.
    let nodes: Vec<StateKey> = explored.iter().map(|&s| nav.graph.key(s)).collect();
    let edges: Vec<(usize, usize, bool)> = map
        .graph
        .edges()
        .into_iter()
        .map(|(a, b, k)| (a, b, k == navmem_memory::EdgeKind::Shortcut))
        .collect();
    let positions = nav.graph.positions().to_vec();
    let hl = [target];
    let frame_at = |t: usize, path: &[StateKey], title: String, at: StateKey| {
        let (mut img, tr) = birdview(
            layout,
            &BirdviewOverlay {
                positions: &positions,
                path,
                highlight: &hl,
                title: Some(title),
            },
        );
        let step = agent.trace.get(t);
        let cands: Vec<usize> =
            step.map_or(vec![], |s| s.hints.iter().map(|h| h.candidate).collect());
        let hints: Vec<usize> = step.map_or(vec![], |s| s.hints.iter().map(|h| h.next).collect());
        draw_graph(
            &mut img,
            &tr,
            &GraphOverlay {
                nodes: &nodes,
                edges: &edges,
                target: Some(target_node),
                candidates: &cands,
                hints: &hints,
                agent: Some(at),
            },
        );
        img
    };
    std::fs::create_dir_all(out)?;
    let graph_file = out.join("memory_graph.png");
    let short = format!("{}: {target}", nav.name);
    let legend = "grey: temporal edges, blue lines: shortcuts, orange: target node (S_o), green: top-3 relocalisation candidates, blue dots: their next nodes (hints), black: agent at the start, red: path".to_string();
    let still = navmem_viz::caption(
        &frame_at(0, route, short.clone(), route[0]),
        &[
            title.to_string(),
            format!(
                "map memory after {} exploration steps: {} nodes, {} shortcuts",
                nodes.len() - 1,
                nodes.len(),
                edges.iter().filter(|e| e.2).count()
            ),
            legend,
        ],
    );
    navmem_viz::save_png(&still, &graph_file).map_err(anyhow::Error::msg)?;

    let rs = RenderScene::new(layout);
    let mut r = Renderer::new(300, 300);
    let mut frames = Vec::with_capacity(route.len());
    for t in 0..route.len() {
        let view = r.render(
            &rs,
            &Camera::at_state(route[t], navmem_sim::DEFAULT_FOV),
            Outputs::RGB,
        );
        let m = frame_at(t, &route[..=t], short.clone(), route[t]);
        let what = match (agent.trace.get(t), actions.get(t)) {
            (Some(s), Some(a)) => format!(
                "step {t}: hint route lengths {} -> {}",
                s.hints
                    .iter()
                    .map(|h| format!("{:.0}", h.route_length))
                    .collect::<Vec<_>>()
                    .join("/"),
                a.name()
            ),
            _ => format!("step {t}: end"),
        };
        frames.push(navmem_viz::caption(
            &navmem_viz::hstack(&[navmem_viz::frame_rgb(&view), m]),
            &[title.to_string(), what],
        ));
    }
    let gif_file = out.join("episode.gif");
    navmem_viz::save_gif(&frames, 600, &gif_file).map_err(anyhow::Error::msg)?;
    let dist_t = nav.distances_to_category(target);
    Ok(MemoryPictures {
        files: vec![graph_file, gif_file],
        nodes: nodes.len(),
        shortcuts: map.graph.shortcut_count(),
        target_node_sees_target: dist_t[explored[target_node] as usize] == 0,
    })
}
