//! `navmem demo`: one shipped test episode played, with its pictures (map with the path,
//! first-person start and end); for a memory agent also the map memory drawn on the
//! bird's-eye map (the paper's Fig. 2) and the whole episode as an animated GIF
//! (first-person view beside the map with that step's relocalisation candidates and hints).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde_json::json;

use navmem::memory::MemoryAgent;
use navmem::pictures::{draw_graph, GraphOverlay};
use navmem::task::Split;
use navmem::world::{NavScene, SceneId, StateKey};

use navmem::evaluate::episodes_and_scenes;
use navmem::{play, AgentKind, Settings};

use crate::pictures::{SceneMap, SceneViews};

use crate::output::{print_json, privileged_line};
use crate::pictures::episode_title;

/// The shipped test episode the demo plays by default: a bathroom (FloorPlan426), the
/// target a SoapBottle, 6 actions from the start.
const SHIPPED_DEMO_EPISODE: usize = 753;

/// Play one test episode (shipped, or drawn from a dataset's test scenes) and write its
/// pictures (first-person views where the scene has them); prints unless `quiet`;
/// returns the result as JSON.
pub(crate) fn cmd_demo(
    settings: &Settings,
    agent: AgentKind,
    episode: Option<usize>,
    out: &Path,
    json: bool,
    quiet: bool,
) -> Result<serde_json::Value> {
    // The shipped test episodes, or a dataset's drawn from its test scenes.
    let (episodes, scenes) =
        episodes_and_scenes(settings, Split::Test, None, None, settings.dataset(), false)?;
    let episode = episode.unwrap_or(if settings.dataset().is_some() {
        0
    } else {
        SHIPPED_DEMO_EPISODE
    });
    let ep = episodes
        .get(episode)
        .with_context(|| format!("no test episode {episode} ({} episodes)", episodes.len()))?;
    let scene: SceneId = ep.scene.parse().map_err(anyhow::Error::msg)?;
    let nav = &scenes[&ep.scene];
    let (rec, played) = play(settings, nav, ep, agent, 0)?;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let route: Vec<StateKey> = rec.states.iter().map(|&s| nav.graph.key(s)).collect();
    // The agent as every output names it: with what it reads of the truth, if anything.
    let name = navmem::agents::played_name(&settings.memory, agent);
    let privileged = navmem::agents::privileged_labels(&settings.memory, agent);
    let title = episode_title(&scene.name(), &name, ep, &rec);
    let hl = [ep.target.as_str()];
    let scene_map = SceneMap::of(settings, scene);
    let mut views = SceneViews::of(settings, scene)?;
    let (map, _) = scene_map.draw(nav, &route, &hl, &title);
    let map_file = out.join("birdview.png");
    navmem::pictures::save_png(&map, &map_file).map_err(anyhow::Error::msg)?;
    let mut pictures = vec![map_file.display().to_string()];
    let start_end = (
        views.view(nav, route[0]),
        views.view(nav, *route.last().expect("path has a start")),
    );
    let views_file = out.join("start_and_end.png");
    if let (Some(first), Some(last)) = start_end {
        // Captions say which is which (a start facing a wall reads as a blank picture).
        let last_action = rec.actions.last().map_or("no action", |a| a.name());
        let first = navmem::pictures::caption(&first, &[format!("start: {}", route[0])]);
        let last = navmem::pictures::caption(
            &last,
            &[format!(
                "end after {} actions ({last_action}): {}",
                rec.path_length(),
                if rec.success { "success" } else { "failure" }
            )],
        );
        navmem::pictures::save_png(&navmem::pictures::hstack(&[first, last]), &views_file)
            .map_err(anyhow::Error::msg)?;
        pictures.push(views_file.display().to_string());
    }
    let path_file = out.join("path.json");
    navmem::data::write_atomic(&path_file, serde_json::to_string_pretty(&route)?.as_bytes())?;
    let mut memory = serde_json::Value::Null;
    if let (Some(m), Some(explored)) = (played.memory_agent(), &rec.exploration) {
        let mp = memory_pictures(
            &scene_map,
            &mut views,
            nav,
            m,
            &explored.states,
            &route,
            &rec.actions,
            &ep.target,
            &title,
            out,
        )?;
        pictures.extend(mp.files.iter().map(|f| f.display().to_string()));
        memory = json!({"exploration_steps": navmem::agents::EXPLORATION_STEPS, "nodes": mp.nodes,
                        "shortcuts": mp.shortcuts, "target_node_sees_target": mp.target_node_sees_target});
    }
    if let (Some(p), Some(explored)) = (played.pose_agent(), &rec.exploration) {
        let map = p
            .pose_map()
            .expect("the pose-aware agent played an episode");
        let seen = nav.distances_to_category(&ep.target);
        let goal_sees = p
            .goal_node()
            .map(|n| seen[explored.states[n] as usize] == 0);
        let followed = p.trace.iter().filter(|s| s.following).count();
        let tools = p.stage().tools();
        let scorer = match tools.scorer {
            navmem::memory::TargetScorer::So => "S_o",
            navmem::memory::TargetScorer::Detector(_) => "the detector",
        };
        memory = json!({"exploration_steps": navmem::agents::EXPLORATION_STEPS,
                        "explorer": tools.exploration.describe(), "scorer": scorer,
                        "nodes": map.poses().len(), "cells": map.cell_count(),
                        "grid_frame": format!("{:?}", map.frame()).to_lowercase(),
                        "goal_node": p.goal_node(), "goal_node_sees_target": goal_sees,
                        "route_actions": followed, "search_actions": p.trace.len() - followed});
    }
    let result = json!({
        "episode": episode,
        "scene": scene.name(),
        "target": ep.target,
        "agent": name,
        "privileged": privileged,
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
        if !privileged.is_empty() {
            println!("{}", privileged_line(&name, &privileged));
        }
        println!(
            "{scene} ({}): the {name} agent looks for a {} from {}",
            scene.room_type(),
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
        if let Some(cells) = memory["cells"].as_u64() {
            println!(
                "memory: {} explored {} steps first from {} (not counted in the path); odometry (its actions and their success) placed the {} views in {cells} cells ({} grid frame); {}",
                memory["explorer"].as_str().unwrap_or("?"),
                memory["exploration_steps"],
                settings.memory.explore_from.describe(),
                memory["nodes"],
                memory["grid_frame"].as_str().unwrap_or("?"),
                match memory["goal_node_sees_target"].as_bool() {
                    Some(sees) => format!(
                        "the agent walked the shortest route through them to the node {}'s evidence ranks first (node {}, which {} the {}): {} route actions, {} by the search policy",
                        memory["scorer"].as_str().unwrap_or("?"),
                        memory["goal_node"],
                        if sees { "sees" } else { "does not see" },
                        ep.target,
                        memory["route_actions"],
                        memory["search_actions"]
                    ),
                    None => format!("{}'s evidence was too weak to trust: the search policy (the no-memory control) played the episode", memory["scorer"].as_str().unwrap_or("?")),
                }
            );
        } else if !memory.is_null() {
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
        let what = [
            "map with path",
            "first-person start | end",
            "memory graph, Fig. 2",
            "episode",
        ];
        let mut named: Vec<String> = Vec::new();
        for p in &pictures {
            let w = if p.ends_with("birdview.png") {
                what[0]
            } else if p.ends_with("start_and_end.png") {
                what[1]
            } else if p.ends_with("memory_graph.png") {
                what[2]
            } else {
                what[3]
            };
            named.push(format!("{p} ({w})"));
        }
        println!("pictures: {}", named.join(", "));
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
    scene_map: &SceneMap,
    views: &mut SceneViews,
    nav: &NavScene,
    agent: &MemoryAgent,
    explored: &[navmem::world::StateId],
    route: &[StateKey],
    actions: &[navmem::world::Action],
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
        .map(|(a, b, k)| (a, b, k == navmem::memory::EdgeKind::Shortcut))
        .collect();
    let hl = [target];
    let frame_at = |t: usize, path: &[StateKey], title: String, at: StateKey| {
        let (mut img, tr) = scene_map.draw(nav, path, &hl, &title);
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
    let still = navmem::pictures::caption(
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
    navmem::pictures::save_png(&still, &graph_file).map_err(anyhow::Error::msg)?;

    let mut frames = Vec::with_capacity(route.len());
    for t in 0..route.len() {
        let m = frame_at(t, &route[..=t], short.clone(), route[t]);
        // The first-person view beside the map where the scene has views.
        let picture = match views.view(nav, route[t]) {
            Some(view) => navmem::pictures::hstack(&[view, m]),
            None => m,
        };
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
        frames.push(navmem::pictures::caption(
            &picture,
            &[title.to_string(), what],
        ));
    }
    let gif_file = out.join("episode.gif");
    navmem::pictures::save_gif(&frames, 600, &gif_file).map_err(anyhow::Error::msg)?;
    let dist_t = nav.distances_to_category(target);
    Ok(MemoryPictures {
        files: vec![graph_file, gif_file],
        nodes: nodes.len(),
        shortcuts: map.graph.shortcut_count(),
        target_node_sees_target: dist_t[explored[target_node] as usize] == 0,
    })
}
