//! Evaluation: episode files checked and loaded, and the Table 1 figures (Success, SPL,
//! over all episodes and L >= 5, mean and std over seeds) of the agents on them.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{bail, Context, Result};

use navmem_agent::{AsPlayer, PhaseTimes};

// The evaluators under the Table 1 figures, for the front ends: `evaluate_player` plays a
// prototype agent on every episode in parallel, `evaluate_exploration` an explorer.
pub use navmem_agent::par_map_cloned;
pub use navmem_eval::{
    episode_seed, evaluate as evaluate_player, evaluate_exploration, exploration_starts, table1,
    EpisodeOutcome, EvalOptions, ExploreReport, Metrics, Report, SeedSummary,
};
use navmem_sim::{NavScene, SceneId};
use navmem_task::Split;
use navmem_task::{Episode, EpisodeSet};

use crate::agents::{self, AgentKind};
use crate::world;
use crate::Settings;

/// The episodes of `file`, else the shipped file of `split`; an empty or malformed file is
/// an error naming it.
pub fn load_episodes(settings: &Settings, split: Split, file: Option<&Path>) -> Result<EpisodeSet> {
    let path = episodes_path(settings, split, file);
    let set = EpisodeSet::load(&path).map_err(anyhow::Error::new)?;
    if set.episodes.is_empty() {
        bail!("episode file {} holds no episodes", path.display());
    }
    Ok(set)
}

/// The episode file of `split` (the shipped one unless `file` is given).
pub fn episodes_path(settings: &Settings, split: Split, file: Option<&Path>) -> PathBuf {
    file.map_or_else(|| settings.episodes(split), Path::to_path_buf)
}

/// Every episode of `episodes` (read from `path`) is playable in its scene as written
/// (see [`navmem_task::Episode::check`]); the error names the file, the episode and the value.
pub fn check_episodes(
    path: &Path,
    episodes: &[Episode],
    scenes: &BTreeMap<String, NavScene>,
) -> Result<()> {
    for ep in episodes {
        let scene = scenes.get(&ep.scene).with_context(|| {
            format!(
                "{}: episode {} names scene {}, which is not loaded",
                path.display(),
                ep.id,
                ep.scene
            )
        })?;
        ep.check(scene)
            .map_err(|e| anyhow::anyhow!("{}: episode {}: {e}", path.display(), ep.id))?;
    }
    Ok(())
}

/// Options of the learned agents.
#[derive(Clone, Debug, Default)]
pub struct LearnedOpts {
    /// The first agent's checkpoint instead of the settings' default.
    pub checkpoint: Option<PathBuf>,
    /// Argmax actions instead of sampling (SAVN samples).
    pub greedy: bool,
}

/// The scene ids named by episodes.
pub fn episode_scene_ids(eps: &[Episode]) -> Result<Vec<SceneId>> {
    let mut ids: Vec<SceneId> = eps
        .iter()
        .map(|e| e.scene.parse().map_err(anyhow::Error::msg))
        .collect::<Result<_>>()?;
    ids.sort();
    ids.dedup();
    Ok(ids)
}

/// Success / SPL of each agent on `episodes` over `seeds` (mean and std). `learned`
/// (checkpoint, greedy) applies to the first agent only; learned agents read the built-in
/// feature cache.
pub fn evaluate_agents(
    settings: &Settings,
    kinds: &[AgentKind],
    scenes: &BTreeMap<String, NavScene>,
    episodes: &[Episode],
    seeds: std::ops::Range<u64>,
    learned: &LearnedOpts,
    progress: bool,
) -> Result<Vec<SeedSummary>> {
    let bank = if kinds.iter().any(|k| k.learned()) {
        Some(agents::feature_bank_for(
            settings,
            &episode_scene_ids(episodes)?,
            kinds,
            progress,
        )?)
    } else {
        None
    };
    let mut summaries = Vec::new();
    for (i, &kind) in kinds.iter().enumerate() {
        let (ck, greedy) = if i == 0 {
            (learned.checkpoint.as_deref(), learned.greedy)
        } else {
            (None, false)
        };
        let agent = agents::make_agent(settings, kind, bank.as_ref(), ck, greedy)?;
        // The name every table gives the agent: with what it reads of the truth, if any.
        let name = agents::played_name(&settings.memory, kind);
        debug_assert_eq!(agent.is_privileged(), name != kind.name());
        let sensor: &dyn navmem_agent::Sensor = match &bank {
            Some(b) => b,
            None => &navmem_agent::Blind,
        };
        let mut reports = Vec::new();
        for seed in seeds.clone() {
            let t0 = std::time::Instant::now();
            let bar = world::Progress::new(
                episodes.len() as u64,
                &format!("{name} seed {seed}"),
                progress,
            );
            let outcomes = play_seed(settings, &agent, sensor, scenes, episodes, seed, &|| {
                bar.inc()
            })?;
            bar.finish();
            if progress {
                eprintln!(
                    "{name} seed {seed}: {} episodes in {:.0} s",
                    outcomes.len(),
                    t0.elapsed().as_secs_f64()
                );
            }
            reports.push(Report::new(&name, &outcomes));
        }
        let labels = agents::privileged_labels(&settings.memory, kind);
        summaries.push(SeedSummary::new(seeds.clone().collect(), reports).with_privileged(&labels));
    }
    Ok(summaries)
}

/// Every episode played once by `agent` with evaluation seed `seed`, in episode order,
/// in lock-step batches of [`Settings::eval_batch`] where the agent can act so: a policy
/// without memory for the whole episode, the memory and pose-memory agents for their
/// exploration and their navigation, the planner for its exploration.
pub fn play_seed(
    settings: &Settings,
    agent: &agents::AnyAgent,
    sensor: &dyn navmem_agent::Sensor,
    scenes: &BTreeMap<String, NavScene>,
    episodes: &[Episode],
    seed: u64,
    done: &(dyn Fn() + Sync),
) -> Result<Vec<EpisodeOutcome>> {
    play_seed_timed(settings, agent, sensor, scenes, episodes, seed, None, done)
}

/// [`play_seed`], adding the time of each phase of the lock-step memory agents to
/// `times` (their exploration, memory building, relocalisation and policy; nothing for
/// the agents played otherwise).
#[allow(clippy::too_many_arguments)]
pub fn play_seed_timed(
    settings: &Settings,
    agent: &agents::AnyAgent,
    sensor: &dyn navmem_agent::Sensor,
    scenes: &BTreeMap<String, NavScene>,
    episodes: &[Episode],
    seed: u64,
    times: Option<&Arc<PhaseTimes>>,
    done: &(dyn Fn() + Sync),
) -> Result<Vec<EpisodeOutcome>> {
    let opts = navmem_eval::EvalOptions {
        seed,
        explore_from: settings.memory.explore_from,
        motion_noise: settings.motion_noise,
    };
    let w = settings.eval_batch;
    let t = times.map(Arc::as_ref);
    let played = match (agent, agent.exploration_policy()) {
        (agents::AnyAgent::Policy(p), _) if w > 1 => {
            navmem_eval::evaluate_lockstep(scenes, episodes, &p.batch(w), sensor, &opts, w, done)
        }
        // Explored and navigated in lock-step, each slot with its own memory.
        (_, Some(ex)) if w > 1 && agent.navigates_in_batches() => {
            let batch = || {
                agent
                    .memory_batch(w, times.cloned())
                    .expect("an agent that navigates in batches")
            };
            navmem_eval::evaluate_explored_batched(
                scenes,
                episodes,
                &batch,
                &ex.batch(w),
                agent.exploration_steps(),
                sensor,
                &opts,
                w,
                t,
                done,
            )
        }
        // The planner explores a batch of rooms at once, then navigates one by one.
        (_, Some(ex)) if w > 1 => navmem_eval::evaluate_explored_lockstep(
            scenes,
            episodes,
            agent,
            &ex.batch(w),
            sensor,
            &opts,
            w,
            done,
        ),
        _ => navmem_eval::evaluate(scenes, episodes, agent, sensor, &opts, done),
    };
    Ok(played
        .map_err(anyhow::Error::msg)?
        .into_iter()
        .map(|(o, _)| o)
        .collect())
}

/// The outcomes of `kind` on some episodes of `split` (ids into the shipped set, or into
/// `e.episodes`) with evaluation seed `seed`, in the order of `ids`: one piece of an
/// evaluation spread over workers ([`summary_json`] of the pieces, concatenated in
/// episode order, gives the figures of [`evaluate`]).
pub fn evaluate_piece(
    settings: &Settings,
    kind: AgentKind,
    e: &Evaluation,
    ids: &[usize],
    seed: u64,
) -> Result<Vec<EpisodeOutcome>> {
    let (all, scenes) = episodes_and_scenes(
        settings,
        e.split,
        e.episodes.as_deref(),
        e.sample,
        settings.dataset(),
        false,
    )?;
    let picked: Vec<Episode> = ids
        .iter()
        .map(|&i| {
            all.iter()
                .find(|ep| ep.id == i)
                .cloned()
                .with_context(|| format!("episode {i} is not in the {} episodes", e.split))
        })
        .collect::<Result<_>>()?;
    let bank = if kind.learned() {
        Some(agents::feature_bank_for(
            settings,
            &episode_scene_ids(&picked)?,
            &[kind],
            false,
        )?)
    } else {
        None
    };
    let agent = agents::make_agent(
        settings,
        kind,
        bank.as_ref(),
        e.learned.checkpoint.as_deref(),
        e.learned.greedy,
    )?;
    let sensor: &dyn navmem_agent::Sensor = match &bank {
        Some(b) => b,
        None => &navmem_agent::Blind,
    };
    play_seed(settings, &agent, sensor, &scenes, &picked, seed, &|| {})
}

/// The figures of `summaries` (the first agent, the others under `"compared"`) as
/// `navmem eval --json` prints them: Table 1's columns overall and per room type, the
/// std over seeds and each seed's report.
pub fn summary_json(
    summaries: &[SeedSummary],
    split: Split,
    first_seed: u64,
) -> Result<serde_json::Value> {
    let per_agent = |summary: &SeedSummary| -> Result<serde_json::Value> {
        let mut v = serde_json::to_value(&summary.mean)?;
        v["split"] = serde_json::json!(split.name());
        v["seed"] = serde_json::json!(first_seed);
        v["seeds"] = serde_json::json!(summary.seeds);
        v["std"] = serde_json::to_value(&summary.std)?;
        v["per_seed"] = serde_json::to_value(&summary.per_seed)?;
        // Always present, so a reader can tell an honest run (empty) from a diagnostic.
        v["privileged"] = serde_json::to_value(&summary.privileged)?;
        Ok(v)
    };
    let first = summaries.first().context("no agent was evaluated")?;
    let mut v = per_agent(first)?;
    if summaries.len() > 1 {
        let mut others = serde_json::Map::new();
        for s in &summaries[1..] {
            others.insert(s.agent.clone(), per_agent(s)?);
        }
        v["compared"] = serde_json::Value::Object(others);
    }
    Ok(v)
}

/// An even sample of `n` episodes (all when n >= len).
pub fn sample_episodes(eps: &[Episode], n: usize) -> Vec<Episode> {
    if n >= eps.len() {
        return eps.to_vec();
    }
    (0..n).map(|i| eps[i * eps.len() / n].clone()).collect()
}

/// What [`evaluate`] plays.
#[derive(Clone, Debug)]
pub struct Evaluation {
    /// The split whose shipped episodes are played (unless `episodes` is given).
    pub split: Split,
    /// An episode file instead of the shipped one.
    pub episodes: Option<PathBuf>,
    /// An even sample of this many episodes instead of all.
    pub sample: Option<usize>,
    /// The evaluation seeds.
    pub seeds: std::ops::Range<u64>,
    /// Options of the first agent.
    pub learned: LearnedOpts,
    /// Progress on stderr.
    pub progress: bool,
}

impl Evaluation {
    /// Every shipped episode of `split`, seeds `0..seeds`.
    pub fn new(split: Split, seeds: u64) -> Self {
        Evaluation {
            split,
            episodes: None,
            sample: None,
            seeds: 0..seeds.max(1),
            learned: LearnedOpts::default(),
            progress: false,
        }
    }
}

/// The episodes to play (`file`, else the shipped set of `split`, or with a `dataset`
/// and no file the split's episodes drawn from the dataset's scenes by the shipped sets'
/// rules and seed; an even `sample` of them where given) with their rooms (built-in, or
/// from the SAVN-format `dataset` folder), every episode checked to be playable as
/// written (errors name the file).
pub fn episodes_and_scenes(
    settings: &Settings,
    split: Split,
    file: Option<&Path>,
    sample: Option<usize>,
    dataset: Option<&Path>,
    progress: bool,
) -> Result<(Vec<Episode>, BTreeMap<String, NavScene>)> {
    // A dataset without an episode file: the split's episodes drawn from its own scenes
    // (the shipped files name states of the built-in rooms).
    let mut set = match (dataset, file) {
        (Some(root), None) => {
            let (set, missing) =
                world::dataset_episode_set(root, split, navmem_task::SplitScheme::Paper, progress)?;
            if let Some(note) = world::missing_scenes_note(root, split, &missing) {
                tracing::warn!("{note}");
            }
            set
        }
        _ => load_episodes(settings, split, file)?,
    };
    if let Some(n) = sample {
        if n == 0 {
            bail!("a sample of 0 episodes (--sample 0): choose at least one episode");
        }
        set.episodes = sample_episodes(&set.episodes, n);
    }
    let (path, what) = match (dataset, file) {
        (Some(root), None) => (root.to_path_buf(), "the episodes drawn from dataset"),
        _ => (episodes_path(settings, split, file), "episode file"),
    };
    let scenes = match dataset {
        Some(root) => world::dataset_scenes_for(root, &set.episodes, progress),
        None => world::World::builtin().nav_scenes_for(&set.episodes, progress),
    }
    .with_context(|| format!("{what} {}", path.display()))?;
    check_episodes(&path, &set.episodes, &scenes)?;
    Ok((set.episodes, scenes))
}

/// The Table 1 figures of each agent of `kinds` (mean and std over the seeds), every
/// agent on the same episodes, in the built-in rooms or, with
/// [`crate::FeatureOrigin::Dataset`], in the dataset's scenes with its features.
pub fn evaluate(
    settings: &Settings,
    kinds: &[AgentKind],
    e: &Evaluation,
) -> Result<Vec<SeedSummary>> {
    let dataset = match &settings.features {
        crate::FeatureOrigin::Dataset { root, .. } => Some(root.as_path()),
        crate::FeatureOrigin::Cache => None,
    };
    let (episodes, scenes) = episodes_and_scenes(
        settings,
        e.split,
        e.episodes.as_deref(),
        e.sample,
        dataset,
        e.progress,
    )?;
    evaluate_agents(
        settings,
        kinds,
        &scenes,
        &episodes,
        e.seeds.clone(),
        &e.learned,
        e.progress,
    )
}

/// Play episode `ep` in its room `nav` with the agent `agent` built from the settings
/// (seeded by `seed`): the record (with the exploration stage for the memory agents) and
/// the agent after it (its memory, for pictures).
pub fn play(
    settings: &Settings,
    nav: &NavScene,
    ep: &Episode,
    agent: AgentKind,
    seed: u64,
) -> Result<(navmem_agent::EpisodeRecord, agents::AnyAgent)> {
    let start = nav.state_id(&ep.start).with_context(|| {
        format!(
            "episode {}: start {} is not a state of {}",
            ep.id, ep.start, ep.scene
        )
    })?;
    let mut spec = navmem_agent::EpisodeSpec::new(
        nav,
        start,
        &ep.target,
        navmem_task::eval_step_limit(ep.room_type),
        seed,
    );
    spec.explore_from = settings.memory.explore_from;
    spec.motion_noise = settings.motion_noise;
    let bank = if agent.learned() {
        let id: SceneId = ep.scene.parse().map_err(anyhow::Error::msg)?;
        Some(agents::feature_bank_for(settings, &[id], &[agent], false)?)
    } else {
        None
    };
    let mut a = agents::make_agent(settings, agent, bank.as_ref(), None, false)?;
    let sensor: &dyn navmem_agent::Sensor = match &bank {
        Some(b) => b,
        None => &navmem_agent::Blind,
    };
    let rec = navmem_agent::run_episode(a.as_player_mut(), &spec, sensor)
        .with_context(|| format!("episode {} ({}, {})", ep.id, ep.scene, ep.target))?;
    Ok((rec, a))
}
