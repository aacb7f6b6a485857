//! Many navigation episodes at once: agents that act for all their running episodes in
//! one call ([`BatchAgent`], one batched policy forward per step), the lock-step runners,
//! the time per phase of such an evaluation ([`PhaseTimes`]), and the parallel map over
//! cloned prototype agents the evaluators use ([`par_map_cloned`]).

use navmem_task::NavigationReward;

use crate::explore::{Experience, ExplorationRecord};
use crate::{
    take_step, Action, AgentError, EpisodeContext, EpisodeRecord, EpisodeSpec, Observation, Sensor,
    View, Viewpoint,
};

/// Agents that act in many navigation episodes at once: one call per step for all the
/// running episodes (one batched policy forward). Each episode, in its `slot`, keeps its
/// own state and random stream (seeded by its context), and an agent with an exploration
/// stage its own memory (built from `ctx.experience` in `begin`), so its actions do not
/// depend on which episodes share its batch. Observations only, as for [`Agent`].
pub trait BatchAgent {
    /// Name for logs and tables.
    fn name(&self) -> &str;
    /// A navigation episode begins in `slot` (replacing the one that ended there).
    fn begin(&mut self, slot: usize, ctx: &EpisodeContext) -> Result<(), AgentError>;
    /// The actions of the episodes in `slots`, `obs[i]` being the observation of
    /// `slots[i]`.
    fn act(&mut self, slots: &[usize], obs: &[Observation]) -> Vec<Action>;
}

/// Play the navigation episodes `specs` with `agent`, `width` of them in lock-step (a
/// finished one's slot takes the next episode), by the rules of [`run_episode`]; the
/// records in the order of `specs`. `done(i)` is called when episode `i` ends. For agents
/// without an exploration stage ([`navigate_lockstep`] for those with one).
pub fn run_lockstep(
    agent: &mut dyn BatchAgent,
    specs: &[EpisodeSpec],
    sensor: &dyn Sensor,
    width: usize,
    done: &mut dyn FnMut(usize),
) -> Result<Vec<EpisodeRecord>, AgentError> {
    let none = (0..specs.len()).map(|_| None).collect();
    navigate_lockstep(agent, specs, none, sensor, width, done)
}

/// The lock-step [`navigate`]: the navigations of `specs` after their exploration stages
/// (`explored[i]`: what [`run_exploration`] or [`run_explorations_lockstep`] returned for
/// episode `i`, None for agents without one), `width` of them at once, a finished one's
/// slot taking the next episode; the records in the order of `specs`. `done(i)` is called
/// when episode `i` ends.
pub fn navigate_lockstep(
    agent: &mut dyn BatchAgent,
    specs: &[EpisodeSpec],
    explored: Vec<Option<(ExplorationRecord, Experience)>>,
    sensor: &dyn Sensor,
    width: usize,
    done: &mut dyn FnMut(usize),
) -> Result<Vec<EpisodeRecord>, AgentError> {
    if explored.len() != specs.len() {
        return Err(AgentError::new(format!(
            "{} explorations for {} episodes",
            explored.len(),
            specs.len()
        )));
    }
    let reward = NavigationReward::default();
    let mut records: Vec<Option<EpisodeRecord>> = vec![None; specs.len()];
    let mut explored = explored.into_iter();
    // Slot k: the episode it plays and its record so far (None: free).
    let mut slots: Vec<Option<(usize, EpisodeRecord)>> = vec![None; width.max(1)];
    let mut views = vec![View::default(); slots.len()];
    let mut next = 0;
    loop {
        for (k, slot) in slots.iter_mut().enumerate() {
            while slot.is_none() && next < specs.len() {
                let spec = &specs[next];
                sensor.check(&spec.scene.name)?;
                let (exploration, experience) = match explored.next().flatten() {
                    Some((rec, exp)) => (Some(rec), Some(exp)),
                    None => (None, None),
                };
                let rec = EpisodeRecord {
                    exploration,
                    ..EpisodeRecord::start(spec.start)
                };
                if spec.max_steps == 0 {
                    records[next] = Some(rec);
                    done(next);
                } else {
                    // The agent keeps what it needs of the exploration (its memory).
                    agent.begin(
                        k,
                        &EpisodeContext {
                            target: spec.target,
                            seed: spec.seed,
                            experience: experience.as_ref(),
                        },
                    )?;
                    *slot = Some((next, rec));
                }
                next += 1;
            }
        }
        let active: Vec<usize> = (0..slots.len()).filter(|&k| slots[k].is_some()).collect();
        if active.is_empty() {
            break;
        }
        for &k in &active {
            let (i, rec) = slots[k].as_ref().expect("active");
            let s = *rec.states.last().expect("the start at least");
            sensor.observe(Viewpoint::of(specs[*i].scene, s), &mut views[k]);
        }
        let obs: Vec<Observation> = active
            .iter()
            .map(|&k| {
                let (_, rec) = slots[k].as_ref().expect("active");
                Observation {
                    view: &views[k],
                    step: rec.actions.len(),
                    last_action_success: rec.action_success.last().copied().unwrap_or(true),
                }
            })
            .collect();
        let actions = agent.act(&active, &obs);
        drop(obs);
        for (&k, &a) in active.iter().zip(&actions) {
            let (i, rec) = slots[k].as_mut().expect("active");
            let spec = &specs[*i];
            if take_step(spec, &reward, rec, a) || rec.actions.len() >= spec.max_steps {
                let (i, rec) = slots[k].take().expect("active");
                records[i] = Some(rec);
                done(i);
            }
        }
    }
    Ok(records
        .into_iter()
        .map(|r| r.expect("every episode ran"))
        .collect())
}

/// `f` over `items` in parallel, each worker thread with its own clone of `proto`. Agents
/// and explorers hold an LSTM state and a random stream, so they are `Send` but need not be
/// `Sync`; one clone per worker (not per item) keeps the weights' copies few.
pub fn par_map_cloned<A, T, R, F>(proto: &A, items: &[T], f: F) -> Vec<R>
where
    A: Clone + Send,
    T: Sync,
    R: Send,
    F: Fn(&mut A, &T) -> R + Sync + Send,
{
    let proto = std::sync::Mutex::new(proto.clone());
    let fresh = || {
        proto
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .clone()
    };
    use rayon::prelude::*;
    items.par_iter().map_init(fresh, f).collect()
}

/// A phase of an evaluation played in lock-step, for [`PhaseTimes`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// The exploration stage: the explorer's batched steps and the room's views.
    Explore,
    /// Building each episode's memory from its exploration (S_f embeddings and
    /// shortcuts, S_o's node scores, routes, poses).
    Memory,
    /// The per-step memory queries of the navigation: relocalisation and route hints,
    /// S_o's check of the view, odometry and route planning.
    Relocalise,
    /// The navigation policy's batched forwards and action choices.
    Policy,
}

impl Phase {
    /// Every phase, in the order above.
    pub const ALL: [Phase; 4] = [
        Phase::Explore,
        Phase::Memory,
        Phase::Relocalise,
        Phase::Policy,
    ];

    /// The phase's name in benchmarks.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Explore => "explore",
            Phase::Memory => "memory",
            Phase::Relocalise => "relocalise",
            Phase::Policy => "policy",
        }
    }
}

/// Time spent per [`Phase`], summed over the threads that add to it (one shared copy for
/// all the worker threads of an evaluation, so its sums are thread-seconds).
#[derive(Debug, Default)]
pub struct PhaseTimes {
    nanos: [std::sync::atomic::AtomicU64; 4],
}

impl PhaseTimes {
    /// Add `d` to `phase`.
    pub fn add(&self, phase: Phase, d: std::time::Duration) {
        let n = u64::try_from(d.as_nanos()).unwrap_or(u64::MAX);
        self.nanos[phase as usize].fetch_add(n, std::sync::atomic::Ordering::Relaxed);
    }

    /// The seconds added to `phase` so far.
    pub fn seconds(&self, phase: Phase) -> f64 {
        self.nanos[phase as usize].load(std::sync::atomic::Ordering::Relaxed) as f64 * 1e-9
    }

    /// `f()`, its time added to `phase` when there are `times`.
    pub fn timed<R>(times: Option<&PhaseTimes>, phase: Phase, f: impl FnOnce() -> R) -> R {
        match times {
            None => f(),
            Some(t) => {
                let t0 = std::time::Instant::now();
                let r = f();
                t.add(phase, t0.elapsed());
                r
            }
        }
    }
}
