//! Pictures of a memory-agent episode: the map memory drawn on the bird's-eye map (the
//! paper's Fig. 2) and the whole episode as an animated GIF (first-person view beside the
//! map with that step's relocalisation candidates and hints).

use std::path::{Path, PathBuf};

use anyhow::Result;
use navmem_mapnav::MemoryAgent;
use navmem_sim::render::{Camera, Outputs, RenderScene, Renderer};
use navmem_sim::{Layout, NavScene, StateKey};
use navmem_viz::{birdview, draw_graph, BirdviewOverlay, GraphOverlay};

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
