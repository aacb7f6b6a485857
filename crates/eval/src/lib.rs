//! # navmem-eval
//!
//! Success rate and SPL over fixed episode sets, as SAVN computes them: SPL =
//! (1/N) sum S_i L_i / max(L_i, P_i), with L the optimal number of actions including Done
//! and P every action taken; the "L>=5" subset is averaged over itself. Figures are in
//! percent, overall and per room type.

#![warn(missing_docs)]

use std::collections::BTreeMap;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use navmem_agent::{
    exploration_of, navigate, navigate_lockstep, par_map_cloned, run_episode,
    run_explorations_lockstep, run_lockstep, AsExplorationPlayer, AsPlayer, BatchAgent,
    BatchExplorer, EpisodeRecord, EpisodeSpec, ExplorationStart, Phase, PhaseTimes, Sensor,
};
use navmem_sim::{NavScene, RoomType};
use navmem_task::Episode;

/// The result of one episode that the metrics need.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EpisodeOutcome {
    /// The room type of the episode's scene.
    pub room_type: RoomType,
    /// Whether the agent said Done with the target visible (S).
    pub success: bool,
    /// L: the optimal number of actions from the start, the Done included.
    pub optimal_length: u32,
    /// P: every action the agent took, failed moves and the Done included.
    pub path_length: u32,
}

impl EpisodeOutcome {
    /// This episode's SPL term S * L / max(L, P).
    pub fn spl(&self) -> f64 {
        if self.success {
            self.optimal_length as f64 / self.optimal_length.max(self.path_length) as f64
        } else {
            0.0
        }
    }
}

/// Success and SPL (percent) over all episodes and over those with L >= 5.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Metrics {
    /// Number of episodes.
    pub episodes: usize,
    /// Success rate over all episodes, in percent.
    pub success: f64,
    /// SPL over all episodes, in percent.
    pub spl: f64,
    /// Number of episodes with L >= 5.
    pub episodes_l5: usize,
    /// Success rate over the episodes with L >= 5, in percent (0 when there are none).
    pub success_l5: f64,
    /// SPL over the episodes with L >= 5, in percent (0 when there are none).
    pub spl_l5: f64,
}

impl Metrics {
    /// The metrics of these outcomes (all zero for none).
    pub fn of<'a>(outcomes: impl IntoIterator<Item = &'a EpisodeOutcome>) -> Self {
        let (mut n, mut s, mut spl, mut n5, mut s5, mut spl5) =
            (0usize, 0.0, 0.0, 0usize, 0.0, 0.0);
        for o in outcomes {
            n += 1;
            s += o.success as u8 as f64;
            spl += o.spl();
            if o.optimal_length >= 5 {
                n5 += 1;
                s5 += o.success as u8 as f64;
                spl5 += o.spl();
            }
        }
        let pct = |x: f64, k: usize| if k == 0 { 0.0 } else { 100.0 * x / k as f64 };
        Metrics {
            episodes: n,
            success: pct(s, n),
            spl: pct(spl, n),
            episodes_l5: n5,
            success_l5: pct(s5, n5),
            spl_l5: pct(spl5, n5),
        }
    }
}

/// Metrics overall and per room type.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// The agent's name.
    pub agent: String,
    /// Metrics over all episodes.
    pub overall: Metrics,
    /// Metrics per room type with episodes, keyed by the room type's name.
    pub by_room_type: BTreeMap<String, Metrics>,
}

impl Report {
    /// The report of `agent`'s outcomes: overall and per room type that has episodes.
    pub fn new(agent: &str, outcomes: &[EpisodeOutcome]) -> Self {
        let mut by_room_type = BTreeMap::new();
        for rt in RoomType::ALL {
            let of: Vec<&EpisodeOutcome> = outcomes.iter().filter(|o| o.room_type == rt).collect();
            if !of.is_empty() {
                by_room_type.insert(rt.name().to_string(), Metrics::of(of));
            }
        }
        Report {
            agent: agent.to_string(),
            overall: Metrics::of(outcomes),
            by_room_type,
        }
    }

    /// A markdown table: one row per room type and the overall row.
    pub fn table(&self) -> String {
        let mut s = String::from(
            "| room type | episodes | Success | SPL | episodes L>=5 | Success L>=5 | SPL L>=5 |\n|---|---|---|---|---|---|---|\n",
        );
        let row = |name: &str, m: &Metrics| {
            format!(
                "| {name} | {} | {:.2} | {:.2} | {} | {:.2} | {:.2} |\n",
                m.episodes, m.success, m.spl, m.episodes_l5, m.success_l5, m.spl_l5
            )
        };
        for (k, m) in &self.by_room_type {
            s.push_str(&row(k, m));
        }
        s.push_str(&row("**all**", &self.overall));
        s
    }
}

/// Mean and standard deviation of the same agent's reports over several seeds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeedSummary {
    /// The agent's name (from the first seed's report).
    pub agent: String,
    /// The seeds, in the order of `per_seed`.
    pub seeds: Vec<u64>,
    /// Mean over the seeds of every rate (episode counts are the first seed's).
    pub mean: Report,
    /// Population standard deviation over the seeds (0 for one seed).
    pub std: Report,
    /// Each seed's own report.
    pub per_seed: Vec<Report>,
    /// What of the simulator's truth the agent read (`"oracle target"`, `"true map"`):
    /// empty for an honest run, which sees observations only. A run with any is a
    /// diagnostic, not a navigation result.
    #[serde(default)]
    pub privileged: Vec<String>,
}

impl SeedSummary {
    /// The summary of one report per seed, in the order of `seeds`; panics when the lengths
    /// differ or there are no seeds. Room types are those of the first seed's report.
    pub fn new(seeds: Vec<u64>, per_seed: Vec<Report>) -> Self {
        assert_eq!(seeds.len(), per_seed.len(), "one report per seed");
        assert!(!per_seed.is_empty(), "at least one seed");
        let n = per_seed.len() as f64;
        let stat = |get: &dyn Fn(&Report) -> Option<Metrics>| -> (Metrics, Metrics) {
            let ms: Vec<Metrics> = per_seed.iter().filter_map(get).collect();
            let f = |pick: fn(&Metrics) -> f64| {
                let mean = ms.iter().map(pick).sum::<f64>() / n;
                let var = ms.iter().map(|m| (pick(m) - mean).powi(2)).sum::<f64>() / n;
                (mean, var.sqrt())
            };
            let (s, ss) = f(|m| m.success);
            let (p, ps) = f(|m| m.spl);
            let (s5, ss5) = f(|m| m.success_l5);
            let (p5, ps5) = f(|m| m.spl_l5);
            let base = ms[0];
            (
                Metrics {
                    success: s,
                    spl: p,
                    success_l5: s5,
                    spl_l5: p5,
                    ..base
                },
                Metrics {
                    success: ss,
                    spl: ps,
                    success_l5: ss5,
                    spl_l5: ps5,
                    ..base
                },
            )
        };
        let (mo, so) = stat(&|r| Some(r.overall));
        let (mut mb, mut sb) = (BTreeMap::new(), BTreeMap::new());
        for k in per_seed[0].by_room_type.keys() {
            let (m, s) = stat(&|r| r.by_room_type.get(k).copied());
            mb.insert(k.clone(), m);
            sb.insert(k.clone(), s);
        }
        let agent = per_seed[0].agent.clone();
        SeedSummary {
            mean: Report {
                agent: agent.clone(),
                overall: mo,
                by_room_type: mb,
            },
            std: Report {
                agent: agent.clone(),
                overall: so,
                by_room_type: sb,
            },
            agent,
            seeds,
            per_seed,
            privileged: Vec::new(),
        }
    }

    /// The same summary of a run that read the simulator's truth through `labels`.
    pub fn with_privileged(mut self, labels: &[&str]) -> Self {
        self.privileged = labels.iter().map(|l| l.to_string()).collect();
        self
    }

    /// Whether the run read the simulator's truth.
    pub fn is_privileged(&self) -> bool {
        !self.privileged.is_empty()
    }

    /// Markdown table of mean ± std per room type and overall.
    pub fn table(&self) -> String {
        let mut s = String::from(
            "| room type | episodes | Success | SPL | episodes L>=5 | Success L>=5 | SPL L>=5 |\n|---|---|---|---|---|---|---|\n",
        );
        let row = |name: &str, m: &Metrics, d: &Metrics| {
            format!(
                "| {name} | {} | {:.2} ± {:.2} | {:.2} ± {:.2} | {} | {:.2} ± {:.2} | {:.2} ± {:.2} |\n",
                m.episodes, m.success, d.success, m.spl, d.spl, m.episodes_l5, m.success_l5,
                d.success_l5, m.spl_l5, d.spl_l5
            )
        };
        for (k, m) in &self.mean.by_room_type {
            s.push_str(&row(k, m, &self.std.by_room_type[k]));
        }
        s.push_str(&row("**all**", &self.mean.overall, &self.std.overall));
        s
    }
}

/// The paper's Table 1: one row per agent, SPL and Success over all episodes and over
/// those with L >= 5, mean ± std over seeds.
pub fn table1(summaries: &[SeedSummary]) -> String {
    let mut s = String::from(
        "| method | SPL (all) | Success (all) | SPL (L>=5) | Success (L>=5) |\n|---|---|---|---|---|\n",
    );
    for r in summaries {
        let (m, d) = (&r.mean.overall, &r.std.overall);
        s.push_str(&format!(
            "| {} | {:.2} ± {:.2} | {:.2} ± {:.2} | {:.2} ± {:.2} | {:.2} ± {:.2} |\n",
            r.agent,
            m.spl,
            d.spl,
            m.success,
            d.success,
            m.spl_l5,
            d.spl_l5,
            m.success_l5,
            d.success_l5
        ));
    }
    s
}

/// How [`evaluate`] plays the episodes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct EvalOptions {
    /// The evaluation seed: the agent's randomness in episode i is seeded by (seed, i).
    pub seed: u64,
    /// Where agents with an exploration stage start exploring.
    pub explore_from: ExplorationStart,
}

/// Play every episode with a fresh copy of `agent`, in parallel, the views rendered by
/// `sensor`; `done` is called after each episode (from the worker threads). The agent's
/// randomness in episode i is seeded by (seed, i), so results do not depend on threads.
/// A privileged agent is passed as [`navmem_agent::Privileged`].
pub fn evaluate<A>(
    scenes: &BTreeMap<String, NavScene>,
    episodes: &[Episode],
    agent: &A,
    sensor: &dyn Sensor,
    opts: &EvalOptions,
    done: &(dyn Fn() + Sync),
) -> Result<Vec<(EpisodeOutcome, EpisodeRecord)>, String>
where
    A: AsPlayer + Clone + Send,
{
    par_map_cloned(agent, episodes, |agent, ep| {
        let spec = episode_spec(scenes, ep, opts)?;
        let rec = run_episode(agent.as_player_mut(), &spec, sensor)
            .map_err(|e| format!("episode {} ({}, {}): {e}", ep.id, ep.scene, ep.target))?;
        done();
        Ok((outcome(ep, &rec), rec))
    })
    .into_iter()
    .collect()
}

/// [`evaluate`] for an agent that acts in many episodes at once: the episodes split into
/// one contiguous group per worker thread, each group played by its own copy of `agent`
/// `width` episodes in lock-step, one batched step for all of them ([`run_lockstep`]).
/// Each episode is seeded as in [`evaluate`], so the figures are [`evaluate`]'s up to the
/// rounding of the batched products. For agents without an exploration stage.
pub fn evaluate_lockstep<A>(
    scenes: &BTreeMap<String, NavScene>,
    episodes: &[Episode],
    agent: &A,
    sensor: &dyn Sensor,
    opts: &EvalOptions,
    width: usize,
    done: &(dyn Fn() + Sync),
) -> Result<Vec<(EpisodeOutcome, EpisodeRecord)>, String>
where
    A: BatchAgent + Clone + Send + Sync,
{
    // Why groups: one batched product of this size runs on one core about as fast as on
    // two, so two groups side by side use both.
    par_groups(scenes, episodes, opts, |part| {
        let mut a = agent.clone();
        run_lockstep(&mut a, part, sensor, width, &mut |_| done())
            .map_err(|e| format!("{}: {e}", agent.name()))
    })
}

/// `play` on one contiguous group of the episodes per worker thread (in parallel), the
/// records joined in episode order with their outcomes.
fn par_groups(
    scenes: &BTreeMap<String, NavScene>,
    episodes: &[Episode],
    opts: &EvalOptions,
    play: impl Fn(&[EpisodeSpec]) -> Result<Vec<EpisodeRecord>, String> + Sync,
) -> Result<Vec<(EpisodeOutcome, EpisodeRecord)>, String> {
    let specs = episodes
        .iter()
        .map(|ep| episode_spec(scenes, ep, opts))
        .collect::<Result<Vec<_>, _>>()?;
    let groups = rayon::current_num_threads().clamp(1, specs.len().max(1));
    let size = specs.len().div_ceil(groups).max(1);
    let parts: Vec<Result<Vec<EpisodeRecord>, String>> =
        specs.par_chunks(size).map(&play).collect();
    let mut out = Vec::with_capacity(episodes.len());
    let mut eps = episodes.iter();
    for part in parts {
        for rec in part? {
            let ep = eps.next().expect("one record per episode");
            out.push((outcome(ep, &rec), rec));
        }
    }
    Ok(out)
}

/// [`evaluate`] for an agent with an exploration stage whose explorer acts in many
/// explorations at once (`explorer`: the agent's own exploration policy): per worker
/// thread a contiguous group of the episodes, explored `width` at a time in lock-step
/// ([`run_explorations_lockstep`]), then each navigated by the agent from what it saw
/// ([`navigate`]). Each episode is seeded as in [`evaluate`], so the figures are
/// [`evaluate`]'s up to the rounding of the batched products. For agents that explore on
/// observations alone.
#[allow(clippy::too_many_arguments)]
pub fn evaluate_explored_lockstep<A, X>(
    scenes: &BTreeMap<String, NavScene>,
    episodes: &[Episode],
    agent: &A,
    explorer: &X,
    sensor: &dyn Sensor,
    opts: &EvalOptions,
    width: usize,
    done: &(dyn Fn() + Sync),
) -> Result<Vec<(EpisodeOutcome, EpisodeRecord)>, String>
where
    A: AsPlayer + Clone + Send + Sync,
    X: BatchExplorer + Clone + Send + Sync,
{
    let steps = agent.as_player().exploration_steps();
    let err = |e: navmem_agent::AgentError| format!("{}: {e}", agent.as_player().name());
    let explore = Chunks {
        explorer,
        sensor,
        steps,
        width,
        times: None,
    };
    par_groups(scenes, episodes, opts, |part| {
        let mut a = agent.clone();
        explore.play(part, &mut |chunk, explored| {
            let mut recs = Vec::with_capacity(chunk.len());
            for (spec, e) in chunk.iter().zip(explored) {
                recs.push(navigate(a.as_player_mut(), spec, sensor, Some(e)).map_err(err)?);
                done();
            }
            Ok(recs)
        })
    })
}

/// One exploration's record and what the explorer saw.
type Explored = (navmem_agent::ExplorationRecord, navmem_agent::Experience);

/// The navigation of a chunk of episodes after their explorations: their records.
type NavigateChunk<'n> =
    dyn FnMut(&[EpisodeSpec], Vec<Explored>) -> Result<Vec<EpisodeRecord>, String> + 'n;

/// A group's episodes explored `width` at a time in lock-step, each chunk then navigated
/// by `navigate(chunk, explorations)` (the views are held until then).
struct Chunks<'a, X> {
    explorer: &'a X,
    sensor: &'a dyn Sensor,
    steps: usize,
    width: usize,
    times: Option<&'a PhaseTimes>,
}

impl<X: BatchExplorer + Clone> Chunks<'_, X> {
    fn play(
        &self,
        part: &[EpisodeSpec],
        navigate: &mut NavigateChunk,
    ) -> Result<Vec<EpisodeRecord>, String> {
        let mut x = self.explorer.clone();
        let mut recs = Vec::with_capacity(part.len());
        for chunk in part.chunks(self.width.max(1)) {
            let runs: Vec<_> = chunk.iter().map(exploration_of).collect();
            let explored = PhaseTimes::timed(self.times, Phase::Explore, || {
                run_explorations_lockstep(&mut x, &runs, self.sensor, self.steps, self.width)
            })
            .map_err(|e| format!("{}: {e}", x.name()))?;
            recs.extend(navigate(chunk, explored)?);
        }
        Ok(recs)
    }
}

/// [`evaluate_explored_lockstep`] for an agent that also navigates many episodes at once
/// (`batch()` makes one such agent per worker thread, e.g. a
/// `navmem_mapnav::MemoryBatch`; `steps`: its exploration budget): per worker thread a
/// contiguous group of the episodes, `width` at a time explored in lock-step and then
/// navigated in lock-step ([`navigate_lockstep`]), each with the memory it built from its
/// own exploration. The exploration's time is added to `times` ([`Phase::Explore`]; the
/// agent adds its own phases). Each episode is seeded as in [`evaluate`], so the figures
/// are [`evaluate`]'s up to the rounding of the batched products.
#[allow(clippy::too_many_arguments)]
pub fn evaluate_explored_batched<X>(
    scenes: &BTreeMap<String, NavScene>,
    episodes: &[Episode],
    batch: &(dyn Fn() -> Box<dyn BatchAgent + Send> + Sync),
    explorer: &X,
    steps: usize,
    sensor: &dyn Sensor,
    opts: &EvalOptions,
    width: usize,
    times: Option<&PhaseTimes>,
    done: &(dyn Fn() + Sync),
) -> Result<Vec<(EpisodeOutcome, EpisodeRecord)>, String>
where
    X: BatchExplorer + Clone + Send + Sync,
{
    let explore = Chunks {
        explorer,
        sensor,
        steps,
        width,
        times,
    };
    par_groups(scenes, episodes, opts, |part| {
        let mut a = batch();
        explore.play(part, &mut |chunk, explored| {
            let explored = explored.into_iter().map(Some).collect();
            navigate_lockstep(a.as_mut(), chunk, explored, sensor, width, &mut |_| done())
                .map_err(|e| format!("{}: {e}", a.name()))
        })
    })
}

/// The episode `ep` to play: its room, start, target, step limit and seed.
fn episode_spec<'a>(
    scenes: &'a BTreeMap<String, NavScene>,
    ep: &'a Episode,
    opts: &EvalOptions,
) -> Result<EpisodeSpec<'a>, String> {
    let scene = scenes.get(&ep.scene).ok_or_else(|| {
        format!(
            "episode {} names scene {} which is not loaded",
            ep.id, ep.scene
        )
    })?;
    let start = scene.state_id(&ep.start).ok_or_else(|| {
        format!(
            "episode {}: start state {} is not a state of {}",
            ep.id, ep.start, ep.scene
        )
    })?;
    let mut spec = EpisodeSpec::new(
        scene,
        start,
        &ep.target,
        navmem_task::eval_step_limit(ep.room_type),
        episode_seed(opts.seed, ep.id),
    );
    spec.explore_from = opts.explore_from;
    Ok(spec)
}

/// What SPL and Success count of an episode played.
fn outcome(ep: &Episode, rec: &EpisodeRecord) -> EpisodeOutcome {
    EpisodeOutcome {
        room_type: ep.room_type,
        success: rec.success,
        optimal_length: ep.optimal_length,
        path_length: rec.path_length() as u32,
    }
}

/// The agent's seed in episode `id` of an evaluation with seed `seed` (every front end
/// that plays an evaluation's episodes one by one seeds them so, and gets its figures).
pub fn episode_seed(seed: u64, id: usize) -> u64 {
    seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ id as u64
}

#[cfg(test)]
mod tests {
    use super::*;

    fn o(success: bool, l: u32, p: u32) -> EpisodeOutcome {
        EpisodeOutcome {
            room_type: RoomType::Kitchen,
            success,
            optimal_length: l,
            path_length: p,
        }
    }

    #[test]
    fn spl_matches_hand_computation() {
        // (1) success, L=4, P=8 -> 0.5; (2) failure; (3) success L=6 P=6 -> 1; (4) success L=10 P=20 -> 0.5
        let outs = [
            o(true, 4, 8),
            o(false, 5, 100),
            o(true, 6, 6),
            o(true, 10, 20),
        ];
        let m = Metrics::of(&outs);
        assert_eq!(m.episodes, 4);
        assert!((m.success - 75.0).abs() < 1e-9);
        assert!((m.spl - 100.0 * 2.0 / 4.0).abs() < 1e-9);
        // L>=5 subset: episodes 2, 3, 4.
        assert_eq!(m.episodes_l5, 3);
        assert!((m.success_l5 - 200.0 / 3.0).abs() < 1e-9);
        assert!((m.spl_l5 - 100.0 * 1.5 / 3.0).abs() < 1e-9);
    }

    #[test]
    fn seed_summary_has_mean_and_population_std() {
        let a = Report::new("x", &[o(true, 4, 4), o(false, 6, 9)]); // 50 % success
        let b = Report::new("x", &[o(true, 4, 4), o(true, 6, 12)]); // 100 %
        let s = SeedSummary::new(vec![0, 1], vec![a, b]);
        assert!((s.mean.overall.success - 75.0).abs() < 1e-9);
        assert!((s.std.overall.success - 25.0).abs() < 1e-9);
        // SPL: seed 0 = (1 + 0) / 2 = 50; seed 1 = (1 + 0.5) / 2 = 75.
        assert!((s.mean.overall.spl - 62.5).abs() < 1e-9);
        assert!(s.table().contains("75.00 ± 25.00"));
    }

    #[test]
    fn spl_is_one_for_the_oracle_path() {
        let m = Metrics::of(&[o(true, 7, 7), o(true, 2, 2)]);
        assert_eq!((m.success, m.spl), (100.0, 100.0));
    }
}

// ----------------------------------------------------------------------------------------
// Exploration: objects found within the budget, distinct positions visited.

/// Mean exploration figures of one explorer over some runs.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ExploreMetrics {
    /// Number of runs.
    pub runs: usize,
    /// Percent of the room's objects seen, mean over runs.
    pub objects_found: f64,
    /// Standard deviation of `objects_found` over runs.
    pub objects_found_std: f64,
    /// Distinct grid positions visited, mean over runs.
    pub positions: f64,
}

impl ExploreMetrics {
    /// The mean figures of these runs, each with its room type (all zero for none).
    pub fn of(records: &[(RoomType, navmem_agent::ExplorationRecord)]) -> Self {
        let n = records.len();
        if n == 0 {
            return ExploreMetrics::default();
        }
        let found: Vec<f64> = records
            .iter()
            .map(|(_, r)| 100.0 * r.fraction_found())
            .collect();
        let mean = found.iter().sum::<f64>() / n as f64;
        let var = found.iter().map(|f| (f - mean).powi(2)).sum::<f64>() / n as f64;
        ExploreMetrics {
            runs: n,
            objects_found: mean,
            objects_found_std: var.sqrt(),
            positions: records
                .iter()
                .map(|(_, r)| r.positions_visited as f64)
                .sum::<f64>()
                / n as f64,
        }
    }
}

/// Exploration figures overall and per room type.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExploreReport {
    /// Figures over all runs.
    pub overall: ExploreMetrics,
    /// Figures per room type with runs, keyed by the room type's name.
    pub by_room_type: BTreeMap<String, ExploreMetrics>,
}

impl ExploreReport {
    /// The report of these runs: overall and per room type that has runs.
    pub fn new(records: &[(RoomType, navmem_agent::ExplorationRecord)]) -> Self {
        let mut by_room_type = BTreeMap::new();
        for rt in RoomType::ALL {
            let of: Vec<_> = records.iter().filter(|(t, _)| *t == rt).cloned().collect();
            if !of.is_empty() {
                by_room_type.insert(rt.name().to_string(), ExploreMetrics::of(&of));
            }
        }
        ExploreReport {
            overall: ExploreMetrics::of(records),
            by_room_type,
        }
    }
}

pub use navmem_agent::exploration_starts;

/// Run a fresh copy of `explorer` from every start of every scene (in parallel;
/// deterministic per run), the views rendered by `sensor`. A privileged explorer is passed
/// as [`navmem_agent::Privileged`].
pub fn evaluate_exploration<E>(
    scenes: &BTreeMap<String, NavScene>,
    per_scene: usize,
    steps: usize,
    explorer: &E,
    sensor: &dyn Sensor,
    seed: u64,
) -> Result<Vec<(RoomType, navmem_agent::ExplorationRecord)>, String>
where
    E: AsExplorationPlayer + Clone + Send,
{
    let runs: Vec<(&NavScene, navmem_sim::StateId, u64)> = scenes
        .values()
        .flat_map(|s| {
            exploration_starts(s, per_scene, seed)
                .into_iter()
                .enumerate()
                .map(move |(k, st)| (s, st, seed ^ (k as u64) << 8 ^ s.id.seed_key()))
        })
        .collect();
    par_map_cloned(explorer, &runs, |e, &(s, st, run_seed)| {
        let (rec, _) = navmem_agent::run_exploration(
            e.as_exploration_player(),
            s,
            sensor,
            st,
            steps,
            run_seed,
        )
        .map_err(|err| format!("{}: {err}", s.name))?;
        Ok((s.room_type(), rec))
    })
    .into_iter()
    .collect()
}
