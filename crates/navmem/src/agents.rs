//! The agents of Table 1 (random, oracle, baseline, control, memory, planner, pose-memory) built from the
//! settings' weights, behind one enum so every front end builds and plays them the same
//! way; and the pieces they are made of (policies, S_f / S_o, target words).

use std::path::Path;
use std::sync::Arc;

use anyhow::{bail, Result};
use navmem_agent::{BatchAgent, OracleAgent, RandomAgent};

// The observation boundary and the runner, for the front ends.
pub use navmem_agent::{
    run_exploration, Action, AsExplorationPlayer, AsPlayer, Blind, EpisodeContext, EpisodeRecord,
    Experience, ExplorationPlayer, ExplorationStart, Explorer, FrontierExplorer, MapExplorer,
    Observation, Phase, PhaseTimes, Player, Privileged, RandomExplorer, Sensor, View,
    EXPLORATION_STEPS,
};
use navmem_envs::SceneBank;
use navmem_mapnav::{
    Diagnostic, ExplorationPolicy, MemoryAgent, PlannerAgent, PoseMemoryAgent, TargetScorer,
};
use navmem_rl::{ActionChoice, PolicyAgent};

use crate::Settings;

mod parts;
mod privilege;
use parts::policy_words;
pub use parts::*;
pub use privilege::{check_settings, played_name, privileged_labels};

/// Which agent of Table 1.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum AgentKind {
    /// Uniformly random actions (the lower bound).
    Random,
    /// The shortest path to a view of the target (privileged: the true map).
    Oracle,
    /// The trained no-memory baseline (SAVN's A3C LSTM; default checkpoint weights/baseline.safetensors).
    Baseline,
    /// The equal-budget no-memory control: the baseline fine-tuned as many frames, at the same learning rate, as the memory policy, without hints (default checkpoint weights/baseline_control.safetensors).
    Control,
    /// The paper's method: the explorer explores 200 steps, the map memory is built, the memory policy navigates with its hints (default checkpoint weights/memory_start.safetensors; with --explore-from random weights/memory.safetensors).
    Memory,
    /// The map memory with a classical SPTM-style planner instead of the policy: relocalise, follow the route, replay the exploration's actions.
    Planner,
    /// The pose-aware map memory: the explorer explores 200 steps, odometry (its actions and their success) gives each node a pose, the agent walks the shortest route through the explored cells to S_o's node and says Done; where S_o is not confident the equal-budget no-memory control searches (default checkpoint weights/baseline_control.safetensors; the weights folder's baseline where it has no control).
    PoseMemory,
}

impl AgentKind {
    /// The agents an evaluation of this one plays on the same episodes and seeds: a map
    /// memory agent is judged against the baseline and random (the paper's Table 1)
    /// unless `alone`; every other agent plays alone.
    pub fn with_companions(self, alone: bool) -> Vec<AgentKind> {
        let mut kinds = vec![self];
        if matches!(
            self,
            AgentKind::Memory | AgentKind::Planner | AgentKind::PoseMemory
        ) && !alone
        {
            kinds.extend([AgentKind::Baseline, AgentKind::Random]);
        }
        kinds
    }

    /// The agent's name in reports.
    pub fn name(self) -> &'static str {
        match self {
            AgentKind::Random => "random",
            AgentKind::Oracle => "oracle",
            AgentKind::Baseline => "baseline",
            AgentKind::Control => "control",
            AgentKind::Memory => "memory",
            AgentKind::Planner => "planner",
            AgentKind::PoseMemory => "pose-memory",
        }
    }

    /// Whether the agent reads features (learned networks).
    pub fn learned(self) -> bool {
        matches!(
            self,
            AgentKind::Baseline
                | AgentKind::Control
                | AgentKind::Memory
                | AgentKind::Planner
                | AgentKind::PoseMemory
        )
    }
}

/// One of the agents of Table 1. The privileged ones (the oracle, and the memory agents with a
/// diagnostic that reads the simulator's truth) are wrapped in [`Privileged`].
#[derive(Clone)]
pub enum AnyAgent {
    /// Uniformly random actions.
    Random(Box<RandomAgent>),
    /// The shortest path on the true map (privileged).
    Oracle(Privileged<OracleAgent>),
    /// A trained policy without memory (the baseline).
    Policy(Box<PolicyAgent>),
    /// The paper's memory agent (observations only).
    Memory(Box<MemoryAgent>),
    /// The memory agent with a diagnostic that reads the simulator's truth.
    MemoryDiagnostic(Box<Privileged<Diagnostic<MemoryAgent>>>),
    /// The graph planner over the memory (observations only).
    Planner(Box<PlannerAgent>),
    /// The graph planner with a diagnostic that reads the simulator's truth.
    PlannerDiagnostic(Box<Privileged<Diagnostic<PlannerAgent>>>),
    /// The pose-aware memory agent (observations only).
    PoseMemory(Box<PoseMemoryAgent>),
    /// The pose-aware memory agent with a diagnostic that reads the simulator's truth.
    PoseMemoryDiagnostic(Box<Privileged<Diagnostic<PoseMemoryAgent>>>),
}

/// The runner plays whichever agent the value holds, as that agent's own type is played
/// (the plain agents ignore the truth; only the [`Privileged`] variants read it).
impl AsPlayer for AnyAgent {
    fn as_player(&self) -> &dyn Player {
        match self {
            AnyAgent::Random(a) => a.as_ref(),
            AnyAgent::Oracle(a) => a,
            AnyAgent::Policy(a) => a.as_ref(),
            AnyAgent::Memory(a) => a.as_ref(),
            AnyAgent::MemoryDiagnostic(a) => a.as_ref(),
            AnyAgent::Planner(a) => a.as_ref(),
            AnyAgent::PlannerDiagnostic(a) => a.as_ref(),
            AnyAgent::PoseMemory(a) => a.as_ref(),
            AnyAgent::PoseMemoryDiagnostic(a) => a.as_ref(),
        }
    }
    fn as_player_mut(&mut self) -> &mut dyn Player {
        match self {
            AnyAgent::Random(a) => a.as_mut(),
            AnyAgent::Oracle(a) => a,
            AnyAgent::Policy(a) => a.as_mut(),
            AnyAgent::Memory(a) => a.as_mut(),
            AnyAgent::MemoryDiagnostic(a) => a.as_mut(),
            AnyAgent::Planner(a) => a.as_mut(),
            AnyAgent::PlannerDiagnostic(a) => a.as_mut(),
            AnyAgent::PoseMemory(a) => a.as_mut(),
            AnyAgent::PoseMemoryDiagnostic(a) => a.as_mut(),
        }
    }
}

impl AnyAgent {
    /// The agent's name in reports (without the privileged settings: see
    /// [`played_name`]).
    pub fn name(&self) -> &str {
        self.as_player().name()
    }

    /// Exploration steps before the navigation (the memory agents).
    pub fn exploration_steps(&self) -> usize {
        self.as_player().exploration_steps()
    }

    /// Whether the agent reads the simulator's truth (the oracle and the diagnostics).
    pub fn is_privileged(&self) -> bool {
        matches!(
            self,
            AnyAgent::Oracle(_)
                | AnyAgent::MemoryDiagnostic(_)
                | AnyAgent::PlannerDiagnostic(_)
                | AnyAgent::PoseMemoryDiagnostic(_)
        )
    }

    /// The agent as an [`navmem_agent::Agent`] that acts on observations alone, step by
    /// step from outside the runner: the random and policy agents (those that neither
    /// explore first nor read the truth).
    pub fn observation_agent(&mut self) -> Option<&mut dyn navmem_agent::Agent> {
        self.plain_agent().filter(|a| a.exploration_steps() == 0)
    }

    /// The agent as an [`navmem_agent::Agent`] whenever it sees observations only (every
    /// agent but the privileged ones): what a driver of its own plays, exploration stage
    /// included ([`navmem_agent::Agent::exploration_steps`]). None for the oracle and the
    /// diagnostics, whose types are not agents of observations.
    pub fn plain_agent(&mut self) -> Option<&mut dyn navmem_agent::Agent> {
        match self {
            AnyAgent::Random(a) => Some(a.as_mut()),
            AnyAgent::Policy(a) => Some(a.as_mut()),
            AnyAgent::Memory(a) => Some(a.as_mut()),
            AnyAgent::Planner(a) => Some(a.as_mut()),
            AnyAgent::PoseMemory(a) => Some(a.as_mut()),
            AnyAgent::Oracle(_)
            | AnyAgent::MemoryDiagnostic(_)
            | AnyAgent::PlannerDiagnostic(_)
            | AnyAgent::PoseMemoryDiagnostic(_) => None,
        }
    }

    /// The trained policy that explores for the memory agents played on observations
    /// alone (None for the other agents, the diagnostics and the frontier explorer).
    pub fn exploration_policy(&self) -> Option<&PolicyAgent> {
        match self {
            AnyAgent::Memory(a) => a.stage().explorer(),
            AnyAgent::Planner(a) => a.stage().explorer(),
            AnyAgent::PoseMemory(a) => a.stage().explorer(),
            _ => None,
        }
    }

    /// Whether [`AnyAgent::memory_batch`] has a batch of this agent: the memory and
    /// pose-memory agents played on observations alone.
    pub fn navigates_in_batches(&self) -> bool {
        matches!(self, AnyAgent::Memory(_) | AnyAgent::PoseMemory(_))
    }

    /// The memory agent in `width` navigation episodes at once, adding its phases' times
    /// to `times` where given (None for the agents without such a batch).
    pub fn memory_batch(
        &self,
        width: usize,
        times: Option<Arc<PhaseTimes>>,
    ) -> Option<Box<dyn BatchAgent + Send>> {
        match self {
            AnyAgent::Memory(m) => Some(Box::new(m.batch(width).timed(times))),
            AnyAgent::PoseMemory(m) => Some(Box::new(m.batch(width).timed(times))),
            _ => None,
        }
    }

    /// The pose-aware memory agent, played plainly or as privileged.
    pub fn pose_agent(&self) -> Option<&PoseMemoryAgent> {
        match self {
            AnyAgent::PoseMemory(a) => Some(a),
            AnyAgent::PoseMemoryDiagnostic(a) => Some(a.0.agent()),
            _ => None,
        }
    }

    /// The memory agent, played plainly or as privileged.
    pub fn memory_agent(&self) -> Option<&MemoryAgent> {
        match self {
            AnyAgent::Memory(a) => Some(a),
            AnyAgent::MemoryDiagnostic(a) => Some(a.0.agent()),
            _ => None,
        }
    }
}

/// The memory agent with `tools`: the paper's agent, or its privileged diagnostic where
/// a setting of `tools` reads the simulator's truth.
fn memory_or_diagnostic(nav: PolicyAgent, stage: navmem_mapnav::MemoryStage) -> Result<AnyAgent> {
    Ok(if stage.tools().privileged_settings().is_empty() {
        AnyAgent::Memory(Box::new(MemoryAgent::new(nav, stage)?))
    } else {
        AnyAgent::MemoryDiagnostic(Box::new(Privileged(MemoryAgent::diagnostic(nav, stage)?)))
    })
}

/// Build an agent. Learned agents need `bank` (the scenes they will play) and read
/// `checkpoint` (default: the shipped weights of their policy).
pub fn make_agent(
    settings: &Settings,
    kind: AgentKind,
    bank: Option<&SceneBank>,
    checkpoint: Option<&Path>,
    greedy: bool,
) -> Result<AnyAgent> {
    check_settings(settings, kind)?;
    let choice = action_choice(greedy);
    let need_bank = || -> Result<&SceneBank> {
        bank.ok_or_else(|| anyhow::anyhow!("the {} agent needs cached features", kind.name()))
    };
    Ok(match kind {
        AgentKind::Random => AnyAgent::Random(Box::default()),
        AgentKind::Oracle => AnyAgent::Oracle(Privileged(OracleAgent::default())),
        AgentKind::Baseline | AgentKind::Control => {
            let agent = baseline_agent(settings, kind, checkpoint, choice)?;
            if let AnyAgent::Policy(p) = &agent {
                check_scene_shape(p.feature_shape(), &need_bank()?.scenes, kind.name())?;
            }
            agent
        }
        AgentKind::Memory => {
            let bank = need_bank()?;
            let nav = memory_policy_agent(settings, checkpoint, greedy)?;
            check_scene_shape(nav.feature_shape(), &bank.scenes, "memory")?;
            let ex = load_policy(settings, "explorer", None)?;
            check_scene_shape(ex.config.feature_shape, &bank.scenes, "explorer")?;
            let tools = Arc::new(memory_tools(settings, &bank.scenes, TargetScorer::So)?);
            memory_or_diagnostic(nav, memory_stage(ex, tools))?
        }
        AgentKind::Planner => {
            let bank = need_bank()?;
            let ex = load_policy(settings, "explorer", None)?;
            check_scene_shape(ex.config.feature_shape, &bank.scenes, "explorer")?;
            let tools = Arc::new(memory_tools(settings, &bank.scenes, TargetScorer::So)?);
            let stage = memory_stage(ex, tools.clone());
            if tools.privileged_settings().is_empty() {
                AnyAgent::Planner(Box::new(PlannerAgent::new(stage)?))
            } else {
                AnyAgent::PlannerDiagnostic(Box::new(Privileged(PlannerAgent::diagnostic(stage)?)))
            }
        }
        AgentKind::PoseMemory => {
            let bank = need_bank()?;
            // The equal-budget control where the weights have one (the shipped ones
            // do), else the baseline (e.g. `reproduce`'s weights).
            let name = if checkpoint.is_none() && !settings.has_control() {
                "baseline"
            } else {
                "baseline_control"
            };
            let search = load_policy(settings, name, checkpoint)?;
            if search.config.num_hints() > 0 {
                bail!("--agent pose-memory: its search policy takes no hints (a baseline or control checkpoint)");
            }
            check_scene_shape(
                search.config.feature_shape,
                &bank.scenes,
                "pose-memory search",
            )?;
            let words = policy_words(settings, &search, "pose-memory search")?;
            let search = PolicyAgent::new("search", search, Some(words), choice);
            let ex = load_policy(settings, "explorer", None)?;
            check_scene_shape(ex.config.feature_shape, &bank.scenes, "explorer")?;
            let scorer = pose_scorer(settings)?;
            let mut tools = memory_tools(settings, &bank.scenes, scorer)?;
            if tools.exploration == ExplorationPolicy::Learned
                && settings.memory.pose_explorer == crate::PoseExplorer::Map
            {
                if settings.dataset().is_some() {
                    bail!("--pose-explorer map maps the room from the built-in rooms' depth images; a dataset's rooms need --pose-explorer learned");
                }
                tools.exploration = ExplorationPolicy::Map;
            }
            let tools = Arc::new(tools);
            let stage = memory_stage(ex, tools.clone()).without_shortcuts();
            let rule = settings.memory.pose;
            if tools.privileged_settings().is_empty() {
                AnyAgent::PoseMemory(Box::new(PoseMemoryAgent::new(stage, search, rule)?))
            } else {
                let d = PoseMemoryAgent::diagnostic(stage, search, rule)?;
                AnyAgent::PoseMemoryDiagnostic(Box::new(Privileged(d)))
            }
        }
    })
}

/// The pose-aware agent's scorer by the settings: the detector (its categories from its
/// weights file; an error naming the file where it is missing or a dataset's rooms have no
/// depth for it), or S_o.
pub fn pose_scorer(settings: &Settings) -> Result<TargetScorer> {
    if settings.memory.pose_scorer == crate::PoseScorer::So {
        return Ok(TargetScorer::So);
    }
    if settings.dataset().is_some() {
        bail!("--pose-scorer detector reads the built-in rooms' RGB and depth renders; a dataset's rooms need --pose-scorer so");
    }
    let det = crate::detector::load_detector(settings)?;
    Ok(TargetScorer::Detector(det.categories().to_vec()))
}

/// Argmax actions when `greedy`, else sampled (as SAVN evaluates).
pub fn action_choice(greedy: bool) -> ActionChoice {
    if greedy {
        ActionChoice::Greedy
    } else {
        ActionChoice::Sample
    }
}

/// The baseline or the control (`kind`: a policy without hint inputs) from `checkpoint`
/// or the weights folder.
fn baseline_agent(
    settings: &Settings,
    kind: AgentKind,
    checkpoint: Option<&Path>,
    choice: ActionChoice,
) -> Result<AnyAgent> {
    let name = kind.name();
    let p = if kind == AgentKind::Control && checkpoint.is_none() {
        let path = settings.checkpoint("baseline_control");
        if !path.exists() {
            bail!(
                "no control checkpoint at {} (fine-tune one: `navmem train baseline --init-from {} \
                 --frames 300000 --lr 5e-4`, then pass --checkpoint OUT/last.safetensors)",
                path.display(),
                settings.checkpoint("baseline").display()
            );
        }
        navmem_rl::Checkpoint::load(&path)?.inference_policy()?
    } else {
        load_policy(settings, "baseline", checkpoint)?
    };
    if p.config.num_hints() > 0 {
        bail!(
            "--agent {name}: this checkpoint has hint inputs (a memory policy: use --agent memory)"
        );
    }
    let words = policy_words(settings, &p, name)?;
    Ok(AnyAgent::Policy(Box::new(PolicyAgent::new(
        name,
        p,
        Some(words),
        choice,
    ))))
}

/// An agent of `kind` that acts step by step on observations alone (random, baseline):
/// [`AnyAgent::observation_agent`] gives it. The others explore first or read the truth,
/// so they are played whole ([`crate::play`], [`crate::evaluate()`]).
pub fn make_observation_agent(
    settings: &Settings,
    kind: AgentKind,
    checkpoint: Option<&Path>,
    greedy: bool,
) -> Result<AnyAgent> {
    let choice = action_choice(greedy);
    match kind {
        AgentKind::Random => Ok(AnyAgent::Random(Box::default())),
        AgentKind::Baseline | AgentKind::Control => {
            baseline_agent(settings, kind, checkpoint, choice)
        }
        other => bail!(
            "the {} agent {}: play it whole (evaluate, play), not step by step",
            other.name(),
            if other == AgentKind::Oracle {
                "reads the simulator's truth"
            } else {
                "explores the room first"
            }
        ),
    }
}

/// The memory policy (the settings' shipped one for their exploration start, or
/// `checkpoint`) acting on a view and the memory's hints: the navigation half of the
/// memory agent, for drivers that run the memory themselves
/// ([`crate::env::MemoryNavEnv`]).
pub fn memory_policy_agent(
    settings: &Settings,
    checkpoint: Option<&Path>,
    greedy: bool,
) -> Result<PolicyAgent> {
    let p = load_policy(settings, settings.memory_policy_name(), checkpoint)?;
    if p.config.num_hints() == 0 {
        bail!("--agent memory: this checkpoint has no hint inputs (a baseline policy?)");
    }
    let words = policy_words(settings, &p, "memory")?;
    Ok(PolicyAgent::new(
        "memory",
        p,
        Some(words),
        action_choice(greedy),
    ))
}
