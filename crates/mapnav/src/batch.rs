//! The memory agents acting in many navigation episodes at once
//! ([`navmem_agent::BatchAgent`]): each slot keeps the memory its episode built from its
//! own exploration, the per-step memory queries run slot by slot (each against its own
//! graph, the S_f embeddings of all the views in one pass), and the navigation policy
//! takes one batched forward for every slot it acts in. Each slot is seeded as the
//! per-episode agent seeds its episode, so the actions are the per-episode agent's up to
//! the rounding of the batched products. Observations only (the diagnostics that read
//! the simulator's truth play per episode).

use std::sync::Arc;

use navmem_agent::{
    Action, AgentError, BatchAgent, EpisodeContext, Observation, Phase, PhaseTimes,
};
use navmem_rl::PolicyBatch;

use crate::pose_nav::{PoseEpisode, PoseMemoryAgent, PoseRule, Routing};
use crate::{hint_nodes, EpisodeMemory, MemoryAgent, MemoryStage};

/// The episode state of slot `k` (begun before it acts: the runner's rule).
fn begun<T>(slots: &[Option<T>], k: usize) -> &T {
    slots[k].as_ref().expect("begin() was called for this slot")
}

/// The exploration the agent recorded, or the error of an agent played without one.
fn experience<'a>(ctx: &EpisodeContext<'a>) -> Result<&'a navmem_agent::Experience, AgentError> {
    ctx.experience.ok_or_else(|| {
        AgentError::new(
            "the memory agents explore first: navigate their batch with the explorations \
             (navmem_agent::navigate_lockstep)",
        )
    })
}

/// [`MemoryAgent`] in `width` episodes at once (see the module documentation).
pub struct MemoryBatch {
    nav: PolicyBatch,
    stage: MemoryStage,
    k: usize,
    memories: Vec<Option<EpisodeMemory>>,
    times: Option<Arc<PhaseTimes>>,
}

impl Clone for MemoryBatch {
    /// A copy with the same networks and width, its slots cleared (the phase times shared).
    fn clone(&self) -> Self {
        MemoryBatch {
            nav: self.nav.clone(),
            stage: self.stage.clone(),
            k: self.k,
            memories: vec![None; self.memories.len()],
            times: self.times.clone(),
        }
    }
}

impl MemoryAgent {
    /// The same agent acting in `width` navigation episodes at once.
    pub fn batch(&self, width: usize) -> MemoryBatch {
        let (nav, stage, k) = self.parts();
        MemoryBatch {
            nav: nav.batch(width),
            stage: stage.clone(),
            k,
            memories: vec![None; width.max(1)],
            times: None,
        }
    }
}

impl MemoryBatch {
    /// The same batch adding its phases' times to `times`, where given (graph building, relocalisation
    /// and hints, the policy).
    pub fn timed(mut self, times: Option<Arc<PhaseTimes>>) -> Self {
        self.times = times;
        self
    }
}

impl BatchAgent for MemoryBatch {
    fn name(&self) -> &str {
        "memory"
    }

    fn begin(&mut self, slot: usize, ctx: &EpisodeContext) -> Result<(), AgentError> {
        let exp = experience(ctx)?;
        let n = self.memories.len();
        if slot >= n {
            return Err(AgentError::new(format!("memory: slot {slot} of {n}")));
        }
        let mem = PhaseTimes::timed(self.times.as_deref(), Phase::Memory, || {
            self.stage.memory_for(ctx.target, exp)
        })?;
        self.memories[slot] = Some(mem);
        self.nav.begin_navigation(slot, ctx.target, ctx.seed)
    }

    fn act(&mut self, slots: &[usize], obs: &[Observation]) -> Vec<Action> {
        let (tools, k) = (self.stage.tools(), self.k);
        let memories = &self.memories;
        // Each view's S_f embedding (one pass for all), its top-k nodes in its own graph
        // and the next node of each one's route.
        let hint_sets: Vec<Vec<usize>> =
            PhaseTimes::timed(self.times.as_deref(), Phase::Relocalise, || {
                let place: Vec<f32> = obs
                    .iter()
                    .flat_map(|o| o.view.place_features().iter().copied())
                    .collect();
                let queries = tools.sf.embed(&place);
                slots
                    .iter()
                    .zip(&queries)
                    .map(|(&s, q)| {
                        let m = begun(memories, s);
                        hint_nodes(&tools.hints(&m.graph, &m.routes, q, k, None), k)
                    })
                    .collect()
            });
        PhaseTimes::timed(self.times.as_deref(), Phase::Policy, || {
            let maps: Vec<Vec<&[f32]>> = slots
                .iter()
                .zip(&hint_sets)
                .map(|(&s, nodes)| {
                    let m = begun(memories, s);
                    nodes.iter().map(|&n| m.node_features(n)).collect()
                })
                .collect();
            let views: Vec<&[f32]> = obs.iter().map(|o| &o.view.features[..]).collect();
            let probs = self.nav.probabilities(slots, &views, &maps);
            slots
                .iter()
                .zip(probs.chunks(navmem_rl::NUM_ACTIONS))
                .map(|(&s, p)| self.nav.choose(s, p))
                .collect()
        })
    }
}

/// [`PoseMemoryAgent`] in `width` episodes at once (see the module documentation): the
/// search policy takes one batched forward for the slots where it acts this step.
pub struct PoseMemoryBatch {
    stage: MemoryStage,
    search: PolicyBatch,
    rule: PoseRule,
    episodes: Vec<Option<PoseEpisode>>,
    times: Option<Arc<PhaseTimes>>,
}

impl Clone for PoseMemoryBatch {
    /// A copy with the same networks and width, its slots cleared (the phase times shared).
    fn clone(&self) -> Self {
        PoseMemoryBatch {
            stage: self.stage.clone(),
            search: self.search.clone(),
            rule: self.rule,
            episodes: vec![None; self.episodes.len()],
            times: self.times.clone(),
        }
    }
}

impl PoseMemoryAgent {
    /// The same agent acting in `width` navigation episodes at once.
    pub fn batch(&self, width: usize) -> PoseMemoryBatch {
        let (stage, search) = self.parts();
        PoseMemoryBatch {
            stage: stage.clone(),
            search: search.batch(width),
            rule: self.rule(),
            episodes: vec![None; width.max(1)],
            times: None,
        }
    }
}

impl PoseMemoryBatch {
    /// The same batch adding its phases' times to `times`, where given (memory and pose map, the
    /// per-step S_o checks and route planning, the search policy).
    pub fn timed(mut self, times: Option<Arc<PhaseTimes>>) -> Self {
        self.times = times;
        self
    }
}

impl BatchAgent for PoseMemoryBatch {
    fn name(&self) -> &str {
        "pose-memory"
    }

    fn begin(&mut self, slot: usize, ctx: &EpisodeContext) -> Result<(), AgentError> {
        let exp = experience(ctx)?;
        let n = self.episodes.len();
        if slot >= n {
            return Err(AgentError::new(format!("pose-memory: slot {slot} of {n}")));
        }
        let (stage, rule) = (&self.stage, &self.rule);
        let ep = PhaseTimes::timed(self.times.as_deref(), Phase::Memory, || {
            let mem = stage.memory_for(ctx.target, exp)?;
            PoseEpisode::new(stage, &mem, rule, ctx)
        })?;
        // As the per-episode agent: the search policy begun with the episode.
        self.search.begin_navigation(slot, ctx.target, ctx.seed)?;
        self.episodes[slot] = Some(ep);
        Ok(())
    }

    fn act(&mut self, slots: &[usize], obs: &[Observation]) -> Vec<Action> {
        let (stage, rule, search) = (&self.stage, &self.rule, &mut self.search);
        let episodes = &mut self.episodes;
        // What each slot's memory says, the search policy restarted where it gives up.
        let routes: Vec<Routing> =
            PhaseTimes::timed(self.times.as_deref(), Phase::Relocalise, || {
                // The scorer's check of every view for its own target, in one pass.
                let views: Vec<&navmem_agent::View> = obs.iter().map(|o| o.view).collect();
                let words: Vec<&[f32]> = slots
                    .iter()
                    .map(|&s| &begun(episodes, s).word[..])
                    .collect();
                let targets: Vec<&str> = slots
                    .iter()
                    .map(|&s| &begun(episodes, s).target[..])
                    .collect();
                // The scorer read these targets on this sensor's views when each episode
                // began (its memory), so it cannot fail here; a view it could not score
                // counts as not seeing the target.
                let scores = stage
                    .view_target_scores(&views, &targets, &words)
                    .unwrap_or_else(|_| vec![0.0; views.len()]);
                slots
                    .iter()
                    .zip(obs)
                    .zip(scores)
                    .map(|((&s, o), score)| {
                        let ep = episodes[s]
                            .as_mut()
                            .expect("begin() was called for this slot");
                        match ep.route(o, score, rule) {
                            Routing::Search { restart: true }
                                if search.begin_navigation(s, &ep.target, ep.seed).is_err() =>
                            {
                                Routing::Act(Action::Done)
                            }
                            r => r,
                        }
                    })
                    .collect()
            });
        PhaseTimes::timed(self.times.as_deref(), Phase::Policy, || {
            let need: Vec<usize> = (0..slots.len())
                .filter(|&j| !matches!(routes[j], Routing::Act(_)))
                .collect();
            let need_slots: Vec<usize> = need.iter().map(|&j| slots[j]).collect();
            let views: Vec<&[f32]> = need.iter().map(|&j| &obs[j].view.features[..]).collect();
            let probs = if need.is_empty() {
                Vec::new()
            } else {
                search.probabilities(&need_slots, &views, &[])
            };
            let mut rows = probs.chunks(navmem_rl::NUM_ACTIONS);
            slots
                .iter()
                .zip(&routes)
                .map(|(&s, r)| {
                    let ep = episodes[s]
                        .as_mut()
                        .expect("begin() was called for this slot");
                    let a = match r {
                        Routing::Act(a) => *a,
                        Routing::Confirm => {
                            let p = rows.next().expect("one row per searching slot");
                            ep.confirmed_or_search(p, rule)
                                .unwrap_or_else(|| search.choose(s, p))
                        }
                        Routing::Search { .. } => {
                            let p = rows.next().expect("one row per searching slot");
                            search.choose(s, p)
                        }
                    };
                    ep.last = Some(a);
                    a
                })
                .collect()
        })
    }
}
