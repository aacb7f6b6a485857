//! Where scenes come from: the built-in generated rooms or a SAVN-format dataset folder.

use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use anyhow::Result;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use navmem_sim::layout::largest_connected_region;
use navmem_task::{generate_episodes, Episode, EpisodeSet, Split, SplitScheme};

// The world's types, for the front ends: rooms, states, actions, rendering.
pub use navmem_sim::render::{self, Camera, Outputs as RenderOutputs, RenderScene, Renderer};
pub use navmem_sim::{
    builtin_categories, generate, Action, Frame, GridPos, Layout, NavScene, RoomType, SceneId,
    StateId, StateKey, VisibilityConfig, DEFAULT_FOV,
};

/// The built-in rooms: generated layouts and their navigation scenes.
pub struct World {
    vis: VisibilityConfig,
}

impl World {
    /// The built-in rooms with the default visibility rule (1.5 m).
    pub fn builtin() -> Self {
        World {
            vis: VisibilityConfig::default(),
        }
    }

    /// The room's geometry.
    pub fn layout(&self, id: SceneId) -> Layout {
        generate(id)
    }

    /// The room's state graph, objects and visibility.
    pub fn nav_scene(&self, id: SceneId) -> NavScene {
        NavScene::from_layout(&generate(id), &self.vis)
    }

    /// The scenes the episodes use, keyed by name, built with a progress bar.
    pub fn nav_scenes_for(
        &self,
        episodes: &[Episode],
        progress: bool,
    ) -> Result<BTreeMap<String, NavScene>> {
        let ids: Vec<SceneId> = episode_scene_names(episodes)
            .iter()
            .map(|n| n.parse::<SceneId>().map_err(anyhow::Error::msg))
            .collect::<Result<_>>()?;
        let bar = progress_bar(ids.len() as u64, "building scenes", progress);
        let mut out = BTreeMap::new();
        for id in ids {
            bar.set_message(id.name());
            out.insert(id.name(), self.nav_scene(id));
            bar.inc(1);
        }
        bar.finish_and_clear();
        Ok(out)
    }
}

/// The distinct scene names of some episodes, sorted.
fn episode_scene_names(episodes: &[Episode]) -> Vec<&str> {
    let mut names: Vec<&str> = episodes.iter().map(|e| e.scene.as_str()).collect();
    names.sort();
    names.dedup();
    names
}

/// The scenes the episodes use, loaded from a SAVN-format dataset folder
/// (`<root>/FloorPlanN_physics` or `<root>/FloorPlanN`), keyed by the episodes' names.
pub fn dataset_scenes_for(
    root: &Path,
    episodes: &[Episode],
    progress: bool,
) -> Result<BTreeMap<String, NavScene>> {
    let names = episode_scene_names(episodes);
    let bar = progress_bar(names.len() as u64, "loading scenes", progress);
    let mut out = BTreeMap::new();
    for name in names {
        bar.set_message(name.to_string());
        let id: SceneId = name.parse().map_err(anyhow::Error::msg)?;
        let dir = navmem_data::find_scene_dir(root, id)?;
        out.insert(name.to_string(), dataset_scene(&dir, id)?);
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(out)
}

/// The scenes of `split` (paper scheme) in the settings' world: all of the built-in
/// rooms', or those the dataset holds ([`crate::Settings::dataset`]; a warning names the
/// ones it lacks, an error says when it holds none).
pub fn split_scenes(settings: &crate::Settings, split: Split) -> Result<Vec<SceneId>> {
    let ids = scheme_split_scenes(settings, split, SplitScheme::Paper)?;
    let Some(root) = settings.dataset() else {
        return Ok(ids);
    };
    let have: Vec<SceneId> = navmem_data::list_scene_dirs(root)?
        .into_iter()
        .map(|(id, _)| id)
        .collect();
    let (present, missing): (Vec<SceneId>, Vec<SceneId>) =
        ids.into_iter().partition(|id| have.contains(id));
    if present.is_empty() {
        anyhow::bail!(
            "dataset {} holds none of the {split} split's scenes",
            root.display()
        );
    }
    if let Some(note) = missing_scenes_note(root, split, &missing) {
        tracing::warn!("{note}");
    }
    Ok(present)
}

/// The rooms of `split` under `scheme` before any dataset is consulted: the named rooms,
/// or for the training split the generated rooms of [`crate::Settings::train_rooms`].
pub fn scheme_split_scenes(
    settings: &crate::Settings,
    split: Split,
    scheme: SplitScheme,
) -> Result<Vec<SceneId>> {
    match (split, settings.train_rooms) {
        (Split::Train, Some(n)) => {
            navmem_task::generated_training_rooms(n).map_err(anyhow::Error::msg)
        }
        _ => Ok(scheme.scenes(split)),
    }
}

/// The rooms of the settings' built-in world, of `split` if given (all splits' otherwise):
/// the floor plans by number, then the generated rooms by type and index.
pub fn builtin_scenes(
    settings: &crate::Settings,
    split: Option<Split>,
    scheme: SplitScheme,
) -> Result<Vec<SceneId>> {
    let mut ids = Vec::new();
    for s in [Split::Train, Split::Val, Split::Test] {
        if split.is_none_or(|sp| sp == s) {
            ids.extend(scheme_split_scenes(settings, s, scheme)?);
        }
    }
    ids.sort();
    Ok(ids)
}

/// The navigation scene `id` in the settings' world: the built-in room, or the dataset's
/// folder.
pub fn nav_scene(settings: &crate::Settings, id: SceneId) -> Result<NavScene> {
    let Some(root) = settings.dataset() else {
        return Ok(World::builtin().nav_scene(id));
    };
    dataset_scene(&navmem_data::find_scene_dir(root, id)?, id)
}

/// The navigation scene of dataset folder `dir`, named as AI2-THOR and the episodes name
/// it ("FloorPlan21"), whatever the folder's suffix ("_physics").
fn dataset_scene(dir: &Path, id: SceneId) -> Result<NavScene> {
    let mut nav = navmem_data::load_scene(dir)?.nav;
    nav.name = id.name();
    Ok(nav)
}

/// Progress of a long parallel loop: a bar on a terminal; when stderr is a file or pipe
/// (a run logged with `> log 2>&1`) a plain line at every tenth of the work, so logs show
/// how far a 15-minute evaluation or graph-pool build has got.
pub struct Progress {
    bar: ProgressBar,
    /// For logs: what, total, work done, start.
    log: Option<(String, u64, AtomicU64, Instant)>,
}

impl Progress {
    /// Progress over `len` items of `what`, shown when `visible`.
    pub fn new(len: u64, what: &str, visible: bool) -> Self {
        if visible && !std::io::stderr().is_terminal() {
            return Progress {
                bar: ProgressBar::hidden(),
                log: Some((what.to_string(), len, AtomicU64::new(0), Instant::now())),
            };
        }
        Progress {
            bar: progress_bar(len, what, visible),
            log: None,
        }
    }

    /// One item done (from any thread).
    pub fn inc(&self) {
        self.bar.inc(1);
        if let Some((what, len, done, t0)) = &self.log {
            let d = done.fetch_add(1, Ordering::Relaxed) + 1;
            let tenth = (*len / 10).max(1);
            if d % tenth == 0 || d == *len {
                eprintln!("{what}: {d}/{len} ({:.0} s)", t0.elapsed().as_secs_f64());
            }
        }
    }

    /// Clear the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

/// A progress bar over `len` items of `what` (hidden unless `visible`). When stderr is
/// not a terminal (a log file) the bar cannot draw; the phase's start is then logged at
/// info level (`NAVMEM_LOG=info`), so that errors stay one line by default.
pub fn progress_bar(len: u64, what: &str, visible: bool) -> ProgressBar {
    if !visible {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(len);
    if bar.is_hidden() && len > 0 {
        tracing::info!("{what}: {len} ...");
    }
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "{what} {{bar:30}} {{pos}}/{{len}} {{msg}} [{{elapsed}} / ~{{eta}}]"
        ))
        .expect("valid template"),
    );
    bar
}

/// Reachable positions of a built-in layout: the largest connected free region.
pub fn reachable_positions(layout: &Layout) -> Vec<GridPos> {
    largest_connected_region(&layout.free_positions())
}

/// The reachable position nearest the room's centre, heading 0, horizon 0.
pub fn central_state(layout: &Layout, positions: &[GridPos]) -> StateKey {
    let (cx, cz) = layout.footprint.bounds().centre();
    let p = positions
        .iter()
        .min_by(|a, b| {
            let da = (a.x() - cx).powi(2) + (a.z() - cz).powi(2);
            let db = (b.x() - cx).powi(2) + (b.z() - cz).powi(2);
            da.total_cmp(&db)
        })
        .copied()
        .unwrap_or(GridPos::new(0, 0));
    StateKey::new(p, 0, 0)
}

/// One room in a line (`navmem scenes`).
#[derive(Serialize)]
pub struct SceneSummary {
    /// The room's name (`FloorPlan28`).
    pub name: String,
    /// Kitchen, living room, bedroom or bathroom.
    pub room_type: String,
    /// Train, val or test.
    pub split: String,
    /// Reachable grid positions.
    pub positions: usize,
    /// States (16 per position).
    pub states: usize,
    /// Object instances.
    pub objects: usize,
    /// The room type's target categories present in the room.
    pub targets_present: Vec<String>,
}

/// A summary line of each room (in parallel).
pub fn scene_summaries(ids: &[SceneId], scheme: SplitScheme) -> Vec<SceneSummary> {
    use rayon::prelude::*;
    ids.par_iter()
        .map(|&id| {
            let layout = generate(id);
            let positions = reachable_positions(&layout).len();
            let targets = navmem_task::targets(id.room_type())
                .iter()
                .filter(|t| layout.objects.iter().any(|o| o.category == **t))
                .map(|t| t.to_string())
                .collect();
            SceneSummary {
                name: id.name(),
                room_type: id.room_type().to_string(),
                split: scheme.split_of(id).to_string(),
                positions,
                states: positions * 16,
                objects: layout.objects.len(),
                targets_present: targets,
            }
        })
        .collect()
}

/// Generate the shipped episode set of a split (paper split scheme).
pub fn generate_episode_set(split: Split, progress: bool) -> Result<EpisodeSet> {
    let scheme = SplitScheme::Paper;
    let ids: Vec<SceneId> = scheme.scenes(split);
    let world = World::builtin();
    let bar = progress_bar(ids.len() as u64, "building scenes", progress);
    let scenes: Vec<NavScene> = ids
        .iter()
        .map(|&id| {
            bar.set_message(id.name());
            let s = world.nav_scene(id);
            bar.inc(1);
            s
        })
        .collect();
    bar.finish_and_clear();
    Ok(episode_set_of(
        split,
        scheme,
        &scenes,
        world.vis.max_distance,
    ))
}

/// The episodes of `split` drawn from `scenes` by the shipped sets' rules and seed.
fn episode_set_of(
    split: Split,
    scheme: SplitScheme,
    scenes: &[NavScene],
    visibility_distance: f32,
) -> EpisodeSet {
    let refs: Vec<&NavScene> = scenes.iter().collect();
    EpisodeSet {
        split,
        scheme,
        seed: navmem_task::episodes::EPISODE_SEED,
        visibility_distance,
        episodes: generate_episodes(
            &refs,
            navmem_task::episodes::EPISODES_PER_ROOM_TYPE,
            navmem_task::episodes::EPISODE_SEED,
        ),
    }
}

/// What a dataset that lacks some of a split's scenes is told (None when it lacks none).
pub fn missing_scenes_note(root: &Path, split: Split, missing: &[SceneId]) -> Option<String> {
    if missing.is_empty() {
        return None;
    }
    // A dataset of a few scenes lacks most of a split: name the first ones only.
    const NAMED: usize = 8;
    let mut names: Vec<String> = missing.iter().take(NAMED).map(|id| id.name()).collect();
    if missing.len() > NAMED {
        names.push(format!("and {} more", missing.len() - NAMED));
    }
    Some(format!(
        "{} lacks {} of the {split} split's scenes (the others are used): {}",
        root.display(),
        missing.len(),
        names.join(", ")
    ))
}

/// Episodes of `split` (under `scheme`) drawn from the scenes of a SAVN-format dataset
/// by the shipped sets' rules and seed, with the split's scenes the dataset lacks. An
/// error if it holds none of them.
pub fn dataset_episode_set(
    root: &Path,
    split: Split,
    scheme: SplitScheme,
    progress: bool,
) -> Result<(EpisodeSet, Vec<SceneId>)> {
    let ids = scheme.scenes(split);
    let bar = progress_bar(ids.len() as u64, "loading scenes", progress);
    let (mut scenes, mut missing) = (Vec::new(), Vec::new());
    for id in ids {
        bar.set_message(id.name());
        match navmem_data::find_scene_dir(root, id) {
            Ok(dir) => scenes.push(dataset_scene(&dir, id)?),
            Err(navmem_data::DataError::Missing { .. }) => missing.push(id),
            Err(e) => return Err(e.into()),
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    if scenes.is_empty() {
        anyhow::bail!(
            "dataset {} holds none of the {split} split's scenes ({scheme:?} scheme)",
            root.display()
        );
    }
    let vis = VisibilityConfig::default().max_distance;
    Ok((episode_set_of(split, scheme, &scenes, vis), missing))
}
