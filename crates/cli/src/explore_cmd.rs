//! `navmem explore` and `navmem eval-explore`: the exploration stage on its own.

use std::path::Path;

use anyhow::{bail, Context, Result};
use clap::ValueEnum;
use serde_json::json;

use navmem::agents::{
    run_exploration, AsExplorationPlayer, Blind, ExplorationPlayer, FrontierExplorer, MapExplorer,
    Privileged, RandomExplorer, Sensor,
};
use navmem::evaluate::{evaluate_exploration, ExploreReport};
use navmem::task::Split;
use navmem::train::SceneBank;
use navmem::world::{SceneId, StateKey};

use navmem::world;
use navmem::Settings;

#[derive(Clone, Copy, ValueEnum, PartialEq, Debug)]
pub enum ExplorerKind {
    /// The trained exploration policy (weights/explorer.safetensors unless --checkpoint).
    Explorer,
    Random,
    /// Privileged: walks to the nearest state that shows an unseen object (true map).
    Frontier,
    /// An occupancy map from the depth camera and odometry; walks to the views that show
    /// the most unseen surfaces (observations only).
    Map,
}

impl ExplorerKind {
    pub fn name(self) -> &'static str {
        match self {
            ExplorerKind::Explorer => "explorer",
            ExplorerKind::Random => "random",
            ExplorerKind::Frontier => "frontier",
            ExplorerKind::Map => "map",
        }
    }
}

/// One of the CLI's explorers (the frontier planner is privileged), with the scenes'
/// features the learned one sees.
#[derive(Clone)]
pub enum AnyExplorer {
    Random(Box<RandomExplorer>),
    Frontier(Privileged<FrontierExplorer>),
    Learned(Box<navmem::train::PolicyAgent>, SceneBank),
    Map(Box<MapExplorer>, SceneBank),
}

impl AnyExplorer {
    /// `ids`: the scenes the learned explorer will see (their features are loaded).
    pub fn new(
        settings: &Settings,
        kind: ExplorerKind,
        checkpoint: Option<&Path>,
        ids: &[SceneId],
        greedy: bool,
        progress: bool,
    ) -> Result<Self> {
        Ok(match kind {
            ExplorerKind::Random => AnyExplorer::Random(Box::default()),
            ExplorerKind::Frontier => {
                AnyExplorer::Frontier(Privileged(FrontierExplorer::default()))
            }
            ExplorerKind::Map => {
                let scenes = navmem::features::env_scenes(settings, ids, None, progress)?;
                let scenes = navmem::depth::with_depths(settings, scenes, progress)?;
                let bank = SceneBank::new(std::sync::Arc::new(scenes));
                AnyExplorer::Map(Box::default(), bank)
            }
            ExplorerKind::Explorer => {
                let (a, bank) = navmem::agents::policy_agent(
                    settings, "explorer", checkpoint, ids, greedy, progress,
                )?;
                AnyExplorer::Learned(Box::new(a), bank)
            }
        })
    }

    fn player(&mut self) -> &mut dyn ExplorationPlayer {
        match self {
            AnyExplorer::Random(e) => e.as_mut(),
            AnyExplorer::Frontier(e) => e,
            AnyExplorer::Learned(e, _) => e.as_mut(),
            AnyExplorer::Map(e, _) => e.as_mut(),
        }
    }

    /// What renders the explorer's views (the learned one's features; the others look
    /// at nothing).
    pub fn sensor(&self) -> Box<dyn Sensor> {
        match self {
            AnyExplorer::Learned(_, bank) | AnyExplorer::Map(_, bank) => Box::new(bank.clone()),
            _ => Box::new(Blind),
        }
    }
}

/// The runner plays whichever explorer the value holds (only the frontier planner reads
/// the truth, as [`Privileged`]).
impl AsExplorationPlayer for AnyExplorer {
    fn as_exploration_player(&mut self) -> &mut dyn ExplorationPlayer {
        self.player()
    }
}

#[allow(clippy::too_many_arguments)]
pub fn explore(
    settings: &Settings,
    scene: SceneId,
    agent: ExplorerKind,
    checkpoint: Option<&Path>,
    steps: usize,
    start: Option<StateKey>,
    seed: u64,
    out: &Path,
    json_out: bool,
) -> Result<()> {
    let nav = world::nav_scene(settings, scene)?;
    let start_id = match start {
        Some(k) => nav
            .state_id(&k)
            .with_context(|| format!("start {k} is not a state of {scene}"))?,
        None => navmem::evaluate::exploration_starts(&nav, 1, seed)[0],
    };
    let mut explorer = AnyExplorer::new(settings, agent, checkpoint, &[scene], false, false)?;
    let sensor = explorer.sensor();
    let (rec, _) = run_exploration(
        explorer.as_exploration_player(),
        &nav,
        sensor.as_ref(),
        start_id,
        steps,
        seed,
    )
    .map_err(anyhow::Error::msg)?;
    let keys: Vec<StateKey> = rec.states.iter().map(|&s| nav.graph.key(s)).collect();
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let seq = out.join("states.json");
    navmem::data::write_atomic(&seq, serde_json::to_string_pretty(&keys)?.as_bytes())?;
    let label = match agent {
        ExplorerKind::Explorer => "learned",
        ExplorerKind::Random => "random",
        ExplorerKind::Frontier => "frontier",
        ExplorerKind::Map => "map",
    };
    let title = format!(
        "{scene} {label} explorer: {}/{} objects, {} cells",
        rec.objects_found, rec.objects_total, rec.positions_visited
    );
    let (img, _) = crate::pictures::SceneMap::of(settings, scene).draw(&nav, &keys, &[], &title);
    let map = out.join("birdview.png");
    navmem::pictures::save_png(&img, &map).map_err(anyhow::Error::msg)?;
    let v = json!({
        "scene": scene.name(), "agent": agent.name(), "steps": steps, "start": keys[0].to_string(),
        "objects_found": rec.objects_found, "objects_total": rec.objects_total,
        "objects_found_percent": 100.0 * rec.fraction_found(), "positions": rec.positions_visited,
        "reward": rec.total_reward, "states_file": seq.display().to_string(), "birdview": map.display().to_string(),
    });
    if json_out {
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "{scene}: the {label} explorer saw {}/{} objects ({:.1}%) and visited {} positions in {steps} steps -> {}, {}",
            rec.objects_found,
            rec.objects_total,
            100.0 * rec.fraction_found(),
            rec.positions_visited,
            seq.display(),
            map.display()
        );
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
pub fn eval_explore(
    settings: &Settings,
    split: Split,
    agents: &[ExplorerKind],
    checkpoint: Option<&Path>,
    runs_per_scene: usize,
    steps: usize,
    seed: u64,
    json_out: bool,
) -> Result<()> {
    if agents.is_empty() {
        bail!("no explorer given");
    }
    let ids: Vec<SceneId> = world::split_scenes(settings, split)?;
    let bar = world::progress_bar(ids.len() as u64, "building scenes", !json_out);
    let scenes: std::collections::BTreeMap<String, navmem::world::NavScene> = ids
        .iter()
        .map(|&id| {
            let s = world::nav_scene(settings, id)?;
            bar.inc(1);
            Ok((id.name(), s))
        })
        .collect::<Result<_>>()?;
    bar.finish_and_clear();
    let mut reports = serde_json::Map::new();
    let mut table = String::from("| explorer | room type | runs | objects found % (std) | positions |\n|---|---|---|---|---|\n");
    for &a in agents {
        let explorer = AnyExplorer::new(settings, a, checkpoint, &ids, false, !json_out)?;
        let sensor = explorer.sensor();
        let recs = evaluate_exploration(
            &scenes,
            runs_per_scene,
            steps,
            &explorer,
            sensor.as_ref(),
            seed,
        )
        .map_err(anyhow::Error::msg)?;
        let r = ExploreReport::new(&recs);
        for (k, m) in r
            .by_room_type
            .iter()
            .chain(std::iter::once((&"**all**".to_string(), &r.overall)))
        {
            table.push_str(&format!(
                "| {} | {k} | {} | {:.1} ({:.1}) | {:.1} |\n",
                a.name(),
                m.runs,
                m.objects_found,
                m.objects_found_std,
                m.positions
            ));
        }
        let mut v = serde_json::to_value(r.overall)?;
        v["by_room_type"] = serde_json::to_value(&r.by_room_type)?;
        if a == ExplorerKind::Frontier {
            v["privileged"] = json!(true);
        }
        reports.insert(a.name().to_string(), v);
    }
    if json_out {
        println!(
            "{}",
            serde_json::to_string_pretty(
                &json!({"split": split.name(), "steps": steps, "runs_per_scene": runs_per_scene, "seed": seed, "agents": reports})
            )?
        );
    } else {
        println!("exploration on the {split} rooms: {steps} steps, {runs_per_scene} seeded starts per room (frontier is privileged: it uses the true map)\n");
        print!("{table}");
    }
    Ok(())
}
