//! `navmem explore` and `navmem eval-explore`: the exploration stage on its own.

use std::path::Path;

use anyhow::{bail, Context, Result};
use clap::ValueEnum;
use serde_json::json;

use navmem_agent::{run_exploration, Explorer, FrontierExplorer, RandomExplorer};
use navmem_eval::{evaluate_exploration, ExploreReport};
use navmem_sim::{SceneId, Split, SplitScheme, StateKey};
use navmem_viz::{birdview, BirdviewOverlay};

use crate::world::{self, World};

#[derive(Clone, Copy, ValueEnum, PartialEq, Debug)]
pub enum ExplorerKind {
    /// The trained exploration policy (weights/explorer.safetensors unless --checkpoint).
    Explorer,
    Random,
    /// Privileged: walks to the nearest state that shows an unseen object (true map).
    Frontier,
}

impl ExplorerKind {
    pub fn name(self) -> &'static str {
        match self {
            ExplorerKind::Explorer => "explorer",
            ExplorerKind::Random => "random",
            ExplorerKind::Frontier => "frontier",
        }
    }
}

/// Builds explorers; the learned one carries its policy and the scenes' features.
#[derive(Clone)]
pub enum ExplorerMaker {
    Random,
    Frontier,
    Learned(navmem_train::PolicyAgent),
}

impl ExplorerMaker {
    /// `ids`: the scenes the learned explorer will see (their features are loaded).
    pub fn new(
        kind: ExplorerKind,
        checkpoint: Option<&Path>,
        ids: &[SceneId],
        greedy: bool,
        progress: bool,
    ) -> Result<Self> {
        Ok(match kind {
            ExplorerKind::Random => ExplorerMaker::Random,
            ExplorerKind::Frontier => ExplorerMaker::Frontier,
            ExplorerKind::Explorer => {
                let (a, _) =
                    crate::train::policy_agent("explorer", checkpoint, ids, greedy, progress)?;
                ExplorerMaker::Learned(a)
            }
        })
    }
    fn make(&self) -> Box<dyn Explorer + Send> {
        match self {
            ExplorerMaker::Random => Box::new(RandomExplorer::default()),
            ExplorerMaker::Frontier => Box::new(FrontierExplorer::default()),
            ExplorerMaker::Learned(a) => Box::new(a.clone()),
        }
    }
}

struct Boxed(Box<dyn Explorer + Send>);
impl Explorer for Boxed {
    fn name(&self) -> &str {
        self.0.name()
    }
    fn begin(&mut self, s: &navmem_sim::NavScene, st: navmem_sim::StateId, seed: u64) {
        self.0.begin(s, st, seed)
    }
    fn act(
        &mut self,
        s: &navmem_sim::NavScene,
        st: navmem_sim::StateId,
        step: usize,
        ok: bool,
    ) -> navmem_sim::Action {
        self.0.act(s, st, step, ok)
    }
}

#[allow(clippy::too_many_arguments)]
pub fn explore(
    scene: SceneId,
    agent: ExplorerKind,
    checkpoint: Option<&Path>,
    steps: usize,
    start: Option<StateKey>,
    seed: u64,
    out: &Path,
    json_out: bool,
) -> Result<()> {
    let world = World::builtin();
    let layout = world.layout(scene);
    let nav = world.nav_scene(scene);
    let start_id = match start {
        Some(k) => nav
            .state_id(&k)
            .with_context(|| format!("start {k} is not a state of {scene}"))?,
        None => navmem_eval::exploration_starts(&nav, 1, seed)[0],
    };
    let maker = ExplorerMaker::new(agent, checkpoint, &[scene], false, false)?;
    let rec = run_exploration(&mut Boxed(maker.make()), &nav, start_id, steps, seed);
    let keys: Vec<StateKey> = rec.states.iter().map(|&s| nav.graph.key(s)).collect();
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let seq = out.join("states.json");
    navmem_data::write_atomic(&seq, serde_json::to_string_pretty(&keys)?.as_bytes())?;
    let label = match agent {
        ExplorerKind::Explorer => "learned",
        ExplorerKind::Random => "random",
        ExplorerKind::Frontier => "frontier",
    };
    let title = format!(
        "{scene} {label} explorer: {}/{} objects, {} cells",
        rec.objects_found, rec.objects_total, rec.positions_visited
    );
    let positions = nav.graph.positions().to_vec();
    let (img, _) = birdview(
        &layout,
        &BirdviewOverlay {
            positions: &positions,
            path: &keys,
            highlight: &[],
            title: Some(title),
        },
    );
    let map = out.join("birdview.png");
    navmem_viz::save_png(&img, &map).map_err(anyhow::Error::msg)?;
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

pub fn eval_explore(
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
    let ids: Vec<SceneId> = SceneId::all()
        .filter(|s| s.split(SplitScheme::Paper) == split)
        .collect();
    let world = World::builtin();
    let bar = world::progress_bar(ids.len() as u64, "building scenes", !json_out);
    let scenes: std::collections::BTreeMap<String, navmem_sim::NavScene> = ids
        .iter()
        .map(|&id| {
            let s = world.nav_scene(id);
            bar.inc(1);
            (id.name(), s)
        })
        .collect();
    bar.finish_and_clear();
    let mut reports = serde_json::Map::new();
    let mut table = String::from("| explorer | room type | runs | objects found % (std) | positions |\n|---|---|---|---|---|\n");
    for &a in agents {
        let maker =
            std::sync::Mutex::new(ExplorerMaker::new(a, checkpoint, &ids, false, !json_out)?);
        let make = || Boxed(maker.lock().expect("explorer maker").make());
        let recs = evaluate_exploration(&scenes, runs_per_scene, steps, make, seed);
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
        let mut v = serde_json::to_value(&r.overall)?;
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
