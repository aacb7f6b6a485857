//! The pose-aware memory agent: it explores like the paper's agent ([`MemoryStage`]),
//! gives every node of its memory a pose by dead reckoning ([`PoseMap`]), and, when S_o
//! is confident that some explored view sees the target, walks the shortest route through
//! the explored cells to that view's pose and says Done there. When S_o is less sure it
//! walks there all the same and a learned policy without memory searches from there;
//! when the memory has no such view, or the route fails, that policy searches instead.
//! It sees observations only: its views, its own actions and whether each succeeded.

use std::collections::HashMap;

use navmem_agent::map_explorer::same_view;
use navmem_agent::{
    Action, Agent, AgentError, EpisodeContext, GroundTruth, Observation, PrivilegedAgent,
};
use navmem_memory::Similarity;
use navmem_rl::PolicyAgent;
use serde::{Deserialize, Serialize};

use crate::pose::{Pose, PoseMap};
use crate::{Diagnostic, EpisodeMemory, MemoryStage, TargetChoice};

/// When the pose-aware agent trusts its memory, and where it goes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseRule {
    /// Follow the memory when the best node's evidence ([`target_evidence`], 0 to 2) is
    /// at least this; below it the search policy plays the whole episode.
    pub trust: f32,
    /// Go to the nearest (in actions) of the nodes whose evidence is at least `near` x
    /// the best (1: the best node itself).
    pub near: f32,
    /// Say Done on the way as soon as the view's S_o score reaches this (above 1: never).
    pub see: f32,
    /// At the goal, say Done only when the search policy's probability of Done on the
    /// view is at least this, else let it search from there (0: always Done). S_o says
    /// whether the target is in view; the policy was trained on success, which also
    /// needs it near.
    #[serde(default)]
    pub confirm: f32,
    /// Where the best evidence is at least this but below `trust`, walk to the goal all
    /// the same and let the search policy search from there instead of from the start
    /// (S_o's goal is then a place to start searching, not an answer; `trust` or more:
    /// never).
    #[serde(default = "default_scout")]
    pub scout: f32,
}

fn default_scout() -> f32 {
    PoseRule::default().scout
}

impl PoseRule {
    /// The rule for the target detector's scores, chosen on the val episodes
    /// (docs/pose-memory.md): its scores are sharp enough to trust from a low bar, to go
    /// to the nearest of the nodes within 10% of the best evidence, and to say Done on
    /// the way at 0.85; no scouting band.
    pub const DETECTOR: PoseRule = PoseRule {
        trust: 0.4,
        near: 0.9,
        see: 0.85,
        confirm: 0.0,
        scout: 0.4,
    };
}

impl Default for PoseRule {
    fn default() -> Self {
        PoseRule {
            trust: 1.6,
            near: 0.98,
            see: 1.1,
            confirm: 0.0,
            scout: 1.2,
        }
    }
}

/// Each node's evidence that it sees the target: its S_o score plus the mean score of
/// the nodes at its neighbouring poses (a 45-degree turn either way, the other horizon,
/// the four neighbouring cells at the same heading), so that a view among views that
/// also score high counts more than a lone one. In [0, 2].
pub fn target_evidence(map: &PoseMap, scores: &[f32]) -> Vec<f32> {
    let at: HashMap<Pose, f32> = map
        .poses()
        .iter()
        .copied()
        .zip(scores.iter().copied())
        .collect();
    map.poses()
        .iter()
        .zip(scores)
        .map(|(&p, &s)| {
            let turn = |dh: u8| Pose {
                heading: (p.heading + dh) % 8,
                ..p
            };
            let near = [
                turn(1),
                turn(7),
                Pose {
                    horizon: p.horizon + 1,
                    ..p
                },
                Pose {
                    horizon: p.horizon - 1,
                    ..p
                },
                Pose { x: p.x + 1, ..p },
                Pose { x: p.x - 1, ..p },
                Pose { z: p.z + 1, ..p },
                Pose { z: p.z - 1, ..p },
            ];
            let seen: Vec<f32> = near.iter().filter_map(|q| at.get(q).copied()).collect();
            s + if seen.is_empty() {
                0.0
            } else {
                seen.iter().sum::<f32>() / seen.len() as f32
            }
        })
        .collect()
}

/// The node the pose-aware agent walks to, given S_o's `scores` of the nodes of `map`,
/// with the evidence bar it passed: of the nodes whose [`target_evidence`] is at least
/// `rule.near` x the best, the nearest in actions from the start; None when the best
/// evidence is below `rule.trust` (the memory is not trusted).
pub fn goal_node(map: &PoseMap, scores: &[f32], rule: &PoseRule) -> Option<(usize, f32)> {
    goal_with_evidence(map, scores, rule.near, rule.trust).map(|(n, s, _)| (n, s))
}

/// [`goal_node`] with the bar `least` on the best evidence: the node, its S_o score and
/// the best evidence.
fn goal_with_evidence(
    map: &PoseMap,
    scores: &[f32],
    near: f32,
    least: f32,
) -> Option<(usize, f32, f32)> {
    let evidence = target_evidence(map, scores);
    let best = evidence.iter().copied().fold(f32::MIN, f32::max);
    if evidence.is_empty() || best < least {
        return None;
    }
    let bar = near * best;
    let dist = map.distances(Pose::START);
    let d = |i: usize| dist.get(&map.pose(i)).copied().unwrap_or(u32::MAX);
    (0..evidence.len())
        .filter(|&i| evidence[i] >= bar)
        .min_by(|&a, &b| d(a).cmp(&d(b)).then(evidence[b].total_cmp(&evidence[a])))
        .map(|n| (n, scores[n], best))
}

/// The exploration's success flags as odometry takes them: a MoveAhead reported to succeed
/// whose depth image did not change did not move (wheels that slip; views without depth
/// leave the flags as reported).
fn visual_odometry(mem: &EpisodeMemory, ctx: &EpisodeContext) -> Vec<bool> {
    let Some(exp) = ctx.experience else {
        return mem.action_success.clone();
    };
    mem.action_success
        .iter()
        .enumerate()
        .map(|(i, &ok)| {
            ok && !(mem.actions[i] == Action::MoveAhead
                && exp
                    .views
                    .get(i + 1)
                    .is_some_and(|v| same_view(&exp.views[i].depth, &v.depth)))
        })
        .collect()
}

/// What the pose-aware agent did at one navigation step (for pictures and diagnostics).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseStep {
    /// Its pose by odometry, relative to the start.
    pub pose: Pose,
    /// S_o's score of its view for the target.
    pub target_score: f32,
    /// Whether it followed the memory's route (false: the search policy acted).
    pub following: bool,
}

/// One episode's state of the pose-aware agent.
#[derive(Debug, Clone)]
pub(crate) struct PoseEpisode {
    map: PoseMap,
    pub(crate) pose: Pose,
    /// The pose it walks to (None: searching with the policy).
    goal: Option<Pose>,
    /// The node it chose to walk to (None: the memory was not trusted).
    goal_node: Option<usize>,
    /// S_o's score of the goal node's view.
    goal_score: f32,
    /// Say Done at the goal (false: the search policy searches from there).
    done_at_goal: bool,
    /// Its last action, whose success the next observation reports.
    pub(crate) last: Option<Action>,
    /// The depth image of its last view (a MoveAhead that changes nothing did not move).
    last_depth: Vec<f32>,
    /// S_o's word for the target.
    pub(crate) word: Vec<f32>,
    pub(crate) target: String,
    pub(crate) seed: u64,
}

/// The map memory with poses: explore, dead-reckon, walk to S_o's node, Done; a learned
/// search policy where the memory is not confident (see the module documentation).
#[derive(Clone)]
pub struct PoseMemoryAgent {
    stage: MemoryStage,
    search: PolicyAgent,
    rule: PoseRule,
    episode: Option<PoseEpisode>,
    /// This episode's steps.
    pub trace: Vec<PoseStep>,
}

impl PoseMemoryAgent {
    /// `stage` explores and builds the memory, `search` (a policy without hint inputs)
    /// searches where the memory is not trusted; an error where `stage`'s tools read the
    /// truth.
    pub fn new(
        stage: MemoryStage,
        search: PolicyAgent,
        rule: PoseRule,
    ) -> Result<Self, AgentError> {
        stage.check_plain("PoseMemoryAgent")?;
        Ok(Self::over(stage, search, rule))
    }

    /// The agent's diagnostic (`stage`'s tools with a setting that reads the truth).
    pub fn diagnostic(
        stage: MemoryStage,
        search: PolicyAgent,
        rule: PoseRule,
    ) -> Result<Diagnostic<Self>, AgentError> {
        stage.check_diagnostic("PoseMemoryAgent")?;
        Ok(Diagnostic(Self::over(stage, search, rule)))
    }

    fn over(stage: MemoryStage, search: PolicyAgent, rule: PoseRule) -> Self {
        PoseMemoryAgent {
            stage,
            search,
            rule,
            episode: None,
            trace: Vec::new(),
        }
    }

    /// Its memory stage (the exploration and the graph).
    pub fn stage(&self) -> &MemoryStage {
        &self.stage
    }

    /// This episode's map of poses (after `begin`).
    pub fn pose_map(&self) -> Option<&PoseMap> {
        self.episode.as_ref().map(|e| &e.map)
    }

    /// The memory node it chose to walk to this episode (None: the memory was not
    /// trusted and the search policy played it).
    pub fn goal_node(&self) -> Option<usize> {
        self.episode.as_ref().and_then(|e| e.goal_node)
    }

    /// Its rule.
    pub fn rule(&self) -> PoseRule {
        self.rule
    }

    /// Its stage and its search policy (for its batch).
    pub(crate) fn parts(&self) -> (&MemoryStage, &PolicyAgent) {
        (&self.stage, &self.search)
    }

    fn start(
        &mut self,
        ctx: &EpisodeContext,
        truth: Option<&GroundTruth>,
    ) -> Result<(), AgentError> {
        self.stage.begin(ctx, truth)?;
        self.search.begin_navigation(ctx.target, ctx.seed)?;
        self.trace.clear();
        self.episode = Some(PoseEpisode::new(
            &self.stage,
            self.stage.current(),
            &self.rule,
            ctx,
        )?);
        Ok(())
    }

    fn step(&mut self, obs: &Observation, _truth: Option<&GroundTruth>) -> Action {
        let ep = self.episode.as_mut().expect("begin() was called");
        // Scored like the memory's views when the episode began, so it cannot fail here;
        // a view it could not score counts as not seeing the target.
        let score = self
            .stage
            .view_target_score(obs.view, &ep.target, &ep.word)
            .unwrap_or(0.0);
        let (a, following) = match ep.route(obs, score, &self.rule) {
            Routing::Act(a) => (a, true),
            Routing::Confirm => {
                // The search policy has not acted yet (it starts fresh on this view).
                let p = self.search.probabilities(&obs.view.features);
                ep.confirmed_or_search(&p, &self.rule)
                    .map_or_else(|| (self.search.choose(&p), false), |a| (a, true))
            }
            Routing::Search { restart } => {
                // The memory gave up here: search afresh from this view.
                if restart && self.search.begin_navigation(&ep.target, ep.seed).is_err() {
                    return Action::Done;
                }
                let p = self.search.probabilities(&obs.view.features);
                (self.search.choose(&p), false)
            }
        };
        self.trace.push(PoseStep {
            pose: ep.pose,
            target_score: score,
            following,
        });
        ep.last = Some(a);
        a
    }
}

/// What the pose-aware agent's memory says at one step.
pub(crate) enum Routing {
    /// Take this action (the route's next one, or Done).
    Act(Action),
    /// At the goal: the search policy's Done probability on this view decides
    /// ([`PoseEpisode::confirmed_or_search`]).
    Confirm,
    /// The search policy acts; `restart`: it starts afresh (its state cleared) because
    /// the memory has just given up.
    Search {
        /// Clear the search policy's state first.
        restart: bool,
    },
}

impl PoseEpisode {
    /// The episode's state after exploring: the pose map by odometry, the goal chosen from
    /// S_o's scores of the nodes of `mem` (built by `stage`) by `rule`.
    pub(crate) fn new(
        stage: &MemoryStage,
        mem: &EpisodeMemory,
        rule: &PoseRule,
        ctx: &EpisodeContext,
    ) -> Result<Self, AgentError> {
        let word = stage
            .target_word(ctx.target)
            .ok_or_else(|| AgentError::new(format!("S_o has no word for {}", ctx.target)))?
            .to_vec();
        let sf = &stage.tools().sf;
        let emb = mem.graph.embeddings();
        // The frame the map explorer measured from its depth images where it explored,
        // else the one under which S_f finds views that share a pose alike.
        let moved = visual_odometry(mem, ctx);
        let map = match stage.explored_frame() {
            Some(frame) => PoseMap::with_frame(&mem.actions, &moved, frame),
            None => PoseMap::build(&mem.actions, &moved, &|i, j| sf.score(&emb[i], &emb[j])),
        };
        let chosen = if stage.tools().target == TargetChoice::Oracle {
            // The diagnostic's target node (read from the truth), followed always.
            Some((mem.target, 0.0, f32::INFINITY))
        } else {
            let least = rule.trust.min(rule.scout);
            goal_with_evidence(&map, &mem.target_scores, rule.near, least)
        };
        Ok(PoseEpisode {
            goal: chosen.map(|(n, _, _)| map.pose(n)),
            map,
            pose: Pose::START,
            goal_node: chosen.map(|(n, _, _)| n),
            goal_score: chosen.map_or(0.0, |(_, s, _)| s),
            done_at_goal: chosen.is_some_and(|(_, _, best)| best >= rule.trust),
            last: None,
            last_depth: Vec::new(),
            word,
            target: ctx.target.to_string(),
            seed: ctx.seed,
        })
    }

    /// Odometry from the last action's success (`obs`), then what the memory says with
    /// S_o's `score` of this view for the target.
    pub(crate) fn route(&mut self, obs: &Observation, score: f32, rule: &PoseRule) -> Routing {
        if let Some(a) = self.last.take() {
            // A MoveAhead reported to succeed whose depth image did not change slipped:
            // no move, and the move is not blocked either.
            let slipped = a == Action::MoveAhead
                && obs.last_action_success
                && same_view(&self.last_depth, &obs.view.depth);
            if a == Action::MoveAhead && !slipped {
                self.map.record_move(self.pose, obs.last_action_success);
            }
            self.pose = self
                .map
                .next_pose(self.pose, a, obs.last_action_success && !slipped);
        }
        self.last_depth.clone_from(&obs.view.depth);
        let plan =
            |ep: &mut Self, goal: Pose| ep.map.plan(ep.pose, goal).and_then(|p| p.first().copied());
        match self.goal {
            None => Routing::Search { restart: false },
            Some(_) if score >= rule.see => Routing::Act(Action::Done),
            Some(goal) if self.pose == goal => {
                // Odometry says it is there: the view should look like the node's (half
                // its score leaves room for rounding; a wrong frame shows another view).
                // A scouted goal is where the search starts.
                if !self.done_at_goal || score < 0.5 * self.goal_score {
                    self.give_up()
                } else if rule.confirm <= 0.0 {
                    Routing::Act(Action::Done)
                } else {
                    Routing::Confirm
                }
            }
            Some(goal) => match plan(self, goal) {
                Some(a) => Routing::Act(a),
                None => self.give_up(),
            },
        }
    }

    /// The memory gives up: the search policy takes over, afresh.
    fn give_up(&mut self) -> Routing {
        self.goal = None;
        Routing::Search { restart: true }
    }

    /// At the goal with the search policy's probabilities `p` on this view: Done where it
    /// confirms, else None and the search goes on from here.
    pub(crate) fn confirmed_or_search(&mut self, p: &[f32], rule: &PoseRule) -> Option<Action> {
        if p[Action::Done.index()] >= rule.confirm {
            Some(Action::Done)
        } else {
            self.goal = None;
            None
        }
    }
}

memory_agent_impls!(PoseMemoryAgent, "pose-memory");
