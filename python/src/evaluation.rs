//! Evaluation from Python: Table 1's figures as `navmem eval --json` prints them, and
//! the pieces an evaluation spread over Ray workers is made of.

use super::*;

pub(crate) fn parse_agent(kind: &str) -> PyResult<AgentKind> {
    Ok(match kind {
        "random" => AgentKind::Random,
        "oracle" => AgentKind::Oracle,
        "baseline" => AgentKind::Baseline,
        "control" => AgentKind::Control,
        "memory" => AgentKind::Memory,
        "planner" => AgentKind::Planner,
        "pose-memory" => AgentKind::PoseMemory,
        _ => {
            return Err(PyValueError::new_err(format!(
                "agent {kind:?}: expected random, oracle, baseline, control, memory, planner or pose-memory"
            )))
        }
    })
}

#[allow(clippy::too_many_arguments)]
pub(crate) fn evaluation(
    split: &str,
    seed: u64,
    seeds: u64,
    sample: Option<usize>,
    episodes: Option<PathBuf>,
    checkpoint: Option<PathBuf>,
    greedy: bool,
) -> PyResult<Evaluation> {
    if seeds == 0 || seeds > 1000 {
        return Err(PyValueError::new_err(format!(
            "seeds {seeds}: must be 1 to 1000"
        )));
    }
    let mut e = Evaluation::new(parse_split(split)?, seeds);
    e.seeds = seed..seed + seeds;
    e.sample = sample;
    e.episodes = episodes;
    e.learned.checkpoint = checkpoint;
    e.learned.greedy = greedy;
    Ok(e)
}

pub(crate) fn explore_from(settings: &mut Settings, from: &str) -> PyResult<()> {
    settings.memory.explore_from = match from {
        "start" => navmem::agents::ExplorationStart::EpisodeStart,
        "random" => navmem::agents::ExplorationStart::Random,
        _ => {
            return Err(PyValueError::new_err(format!(
                "explore_from {from:?}: expected \"start\" or \"random\""
            )))
        }
    };
    Ok(())
}

/// Table 1's figures of `agent` on the split's shipped episodes, as the JSON of `navmem
/// eval --json` (a string; `navmem.evaluate` parses it).
#[pyfunction]
#[pyo3(signature = (agent, split="test", seeds=1, seed=0, sample=None, episodes=None, checkpoint=None, greedy=false, alone=false, explore_from="start", home=None, cache_dir=None, dataset=None, features=navmem::data::RESNET18_FEATURES_FILE))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn evaluate_json(
    py: Python<'_>,
    agent: &str,
    split: &str,
    seeds: u64,
    seed: u64,
    sample: Option<usize>,
    episodes: Option<PathBuf>,
    checkpoint: Option<PathBuf>,
    greedy: bool,
    alone: bool,
    explore_from: &str,
    home: Option<PathBuf>,
    cache_dir: Option<PathBuf>,
    dataset: Option<PathBuf>,
    features: &str,
) -> PyResult<String> {
    let kind = parse_agent(agent)?;
    let mut s = dataset_settings(settings(home, cache_dir)?, dataset, features)?;
    self::explore_from(&mut s, explore_from)?;
    let e = evaluation(split, seed, seeds, sample, episodes, checkpoint, greedy)?;
    let kinds = kind.with_companions(alone);
    run(py, || -> anyhow::Result<String> {
        let rows = navmem::evaluate(&s, &kinds, &e)?;
        Ok(navmem::evaluate::summary_json(&rows, e.split, e.seeds.start)?.to_string())
    })
    .map_err(err)
}

/// The outcomes of `agent` on the shipped episodes `ids` with evaluation seed `seed`:
/// a list of (room_type, success, optimal_length, path_length), in the order of `ids`
/// (one piece of an evaluation spread over workers; `summary_json` joins them).
#[pyfunction]
#[pyo3(signature = (agent, ids, seed, split="test", episodes=None, checkpoint=None, greedy=false, explore_from="start", home=None, cache_dir=None, dataset=None, features="resnet18_featuremap.hdf5"))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn evaluate_piece(
    py: Python<'_>,
    agent: &str,
    ids: Vec<usize>,
    seed: u64,
    split: &str,
    episodes: Option<PathBuf>,
    checkpoint: Option<PathBuf>,
    greedy: bool,
    explore_from: &str,
    home: Option<PathBuf>,
    cache_dir: Option<PathBuf>,
    dataset: Option<PathBuf>,
    features: &str,
) -> PyResult<Vec<(String, bool, u32, u32)>> {
    let kind = parse_agent(agent)?;
    let mut s = dataset_settings(settings(home, cache_dir)?, dataset, features)?;
    self::explore_from(&mut s, explore_from)?;
    let e = evaluation(split, seed, 1, None, episodes, checkpoint, greedy)?;
    let out = run(py, || {
        navmem::evaluate::evaluate_piece(&s, kind, &e, &ids, seed)
    })
    .map_err(err)?;
    Ok(out
        .into_iter()
        .map(|o| {
            (
                o.room_type.name().to_string(),
                o.success,
                o.optimal_length,
                o.path_length,
            )
        })
        .collect())
}

/// The JSON of `navmem eval --json` for one agent from its outcomes per seed (each a
/// list of (room_type, success, optimal_length, path_length) in episode order).
#[pyfunction]
pub(crate) fn summary_json(
    agent: &str,
    split: &str,
    seeds: Vec<u64>,
    outcomes: Vec<Vec<(String, bool, u32, u32)>>,
) -> PyResult<String> {
    let split = parse_split(split)?;
    // The pieces were played with the default memory options (evaluate_piece's settings).
    let options = navmem::MemoryOptions::default();
    let kind = parse_agent(agent)?;
    let (name, labels) = (
        navmem::agents::played_name(&options, kind),
        navmem::agents::privileged_labels(&options, kind),
    );
    if seeds.is_empty() || seeds.len() != outcomes.len() {
        return Err(PyValueError::new_err(format!(
            "{} seeds, {} outcome lists",
            seeds.len(),
            outcomes.len()
        )));
    }
    let mut reports = Vec::new();
    for per_seed in &outcomes {
        let os = per_seed
            .iter()
            .map(|(rt, success, l, p)| {
                let room_type = navmem::world::RoomType::ALL
                    .into_iter()
                    .find(|r| r.name() == rt)
                    .ok_or_else(|| PyValueError::new_err(format!("room type {rt:?}")))?;
                Ok(navmem::evaluate::EpisodeOutcome {
                    room_type,
                    success: *success,
                    optimal_length: *l,
                    path_length: *p,
                })
            })
            .collect::<PyResult<Vec<_>>>()?;
        reports.push(navmem::evaluate::Report::new(&name, &os));
    }
    let first = seeds[0];
    let summary = navmem::evaluate::SeedSummary::new(seeds, reports).with_privileged(&labels);
    navmem::evaluate::summary_json(&[summary], split, first)
        .map(|v| v.to_string())
        .map_err(err)
}

/// The agent's seed in episode `id` of an evaluation with seed `seed` (as `navmem eval`).
#[pyfunction]
pub(crate) fn episode_seed(seed: u64, id: usize) -> u64 {
    navmem::evaluate::episode_seed(seed, id)
}

/// The ids of the split's episodes (an even `sample` of them where given): the shipped
/// set, read without loading rooms, or with `dataset` the episodes drawn from its scenes
/// (as `navmem eval --dataset`).
#[pyfunction]
#[pyo3(signature = (split="test", sample=None, home=None, dataset=None))]
pub(crate) fn episode_ids(
    split: &str,
    sample: Option<usize>,
    home: Option<PathBuf>,
    dataset: Option<PathBuf>,
) -> PyResult<Vec<usize>> {
    let s = dataset_settings(
        settings(home, None)?,
        dataset,
        navmem::data::RESNET18_FEATURES_FILE,
    )?;
    let split = parse_split(split)?;
    let all = match s.dataset() {
        None => {
            navmem::load_episodes(&s, split, None)
                .map_err(err)?
                .episodes
        }
        Some(root) => {
            navmem::evaluate::episodes_and_scenes(&s, split, None, None, Some(root), false)
                .map_err(err)?
                .0
        }
    };
    let eps = match sample {
        Some(0) => return Err(PyValueError::new_err("a sample of 0 episodes")),
        Some(n) => navmem::evaluate::sample_episodes(&all, n),
        None => all,
    };
    Ok(eps.iter().map(|e| e.id).collect())
}
