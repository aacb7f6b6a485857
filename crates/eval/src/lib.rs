//! # navmem-eval
//!
//! Success rate and SPL over fixed episode sets, as SAVN computes them: SPL =
//! (1/N) sum S_i L_i / max(L_i, P_i), with L the optimal number of actions including Done
//! and P every action taken; the "L>=5" subset is averaged over itself. Figures are in
//! percent, overall and per room type.

#![warn(missing_docs)]

pub mod metrics;
pub use metrics::{
    table1, EpisodeOutcome, ExploreMetrics, ExploreReport, Metrics, Report, SeedSummary,
};
pub use navmem_agent::exploration_starts;

use std::collections::BTreeMap;

use rayon::prelude::*;

use navmem_agent::{
    exploration_of, navigate, navigate_lockstep, par_map_cloned, run_episode,
    run_explorations_lockstep, run_lockstep, AsExplorationPlayer, AsPlayer, BatchAgent,
    BatchExplorer, EpisodeRecord, EpisodeSpec, ExplorationStart, Phase, PhaseTimes, Sensor,
};
use navmem_sim::{NavScene, RoomType};
use navmem_task::Episode;

/// How [`evaluate`] plays the episodes.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EvalOptions {
    /// The evaluation seed: the agent's randomness in episode i is seeded by (seed, i).
    pub seed: u64,
    /// Where agents with an exploration stage start exploring.
    pub explore_from: ExplorationStart,
    /// Actuation noise of every episode ([`navmem_agent::EpisodeSpec::motion_noise`]).
    pub motion_noise: f32,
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
    spec.motion_noise = opts.motion_noise;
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
